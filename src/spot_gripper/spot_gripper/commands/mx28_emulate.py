"""``spot-gripper mx28-emulate``: an emulated MX-28 bus on a pseudo-terminal.

Prints the device path as soon as the bus answers (the first line of output, or one JSON
object with ``--json``), then serves until Ctrl-C, SIGTERM or ``--duration``. Point the
actuator bank at it::

    spot-gripper mx28-emulate --link /tmp/ttyMX28 &
    ros2 run spot_gripper_ros actuator_bank --ros-args
        --params-file config/actuator_bank.yaml -p port:=/tmp/ttyMX28 -p latency_timer_ms:=16.0

``--link PATH`` refuses (exit 1) if anything exists at PATH, and at exit removes only the
link it made, if it still points to its pseudo-terminal. ``--monitor S`` prints each servo's
goal, position, torque and errors every S seconds.
``--fault ID:KIND[@SECONDS]`` injects a fault (kinds: see
:data:`spot_gripper.dynamixel.emulator.FAULT_KINDS`) after that many seconds.
``--model N`` emulates another servo model (1020: XM430-W350; ``--model-of ID:N`` for one
servo), ``--baud BPS`` sets every servo's Baud Rate and answers only at that line rate (as a
real bus at the factory 57 600 bps), ``--set ID:REGISTER=VALUE`` writes a register before the
bus starts (a servo set up wrong: ``3:operating_mode=1``, ``2:max_position_limit=4095``).
"""

import argparse
import json
import signal
import sys
import threading
import time

from spot_gripper.commands.options import OptionError, number, whole
from spot_gripper.dynamixel import models
from spot_gripper.dynamixel.emulator import FAULT_KINDS, EmulatorError, Mx28BusEmulator


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the command's options."""
    parser.add_argument('--ids', type=whole(0, 252), nargs='+', default=[1, 2, 3, 4],
                        help='servo ids on the bus, distinct, 0..252 (default 1 2 3 4)')
    parser.add_argument('--protocol', type=float, choices=(1.0, 2.0), default=2.0,
                        help='2.0: MX(2.0) firmware (default); 1.0: legacy firmware')
    parser.add_argument('--link', help='also make this symlink to the device (stable path); '
                        'nothing may exist there (a file or another link is never replaced), '
                        'and only this link is removed at exit')
    parser.add_argument('--duration', type=number(0.0), default=0.0, metavar='S',
                        help='stop after this many seconds (default 0: run until Ctrl-C)')
    parser.add_argument('--monitor', type=number(0.0), default=0.0, metavar='S',
                        help='print the servos every S seconds (default 0: never)')
    parser.add_argument('--fault', action='append', type=_parse_fault, default=[],
                        metavar='ID:KIND[@S]',
                        help=f'inject a fault (repeatable); KIND one of {", ".join(FAULT_KINDS)}')
    known = ', '.join(f'{m.model_number} {m.name} (Protocol {m.protocol})' for m in models.MODELS)
    parser.add_argument('--model', type=whole(0, 65535), metavar='N',
                        help=f'model number of every servo (default: the MX-28 of --protocol; '
                        f'known: {known})')
    parser.add_argument('--model-of', action='append', type=_parse_pair, default=[],
                        metavar='ID:N', help='model number of one servo (repeatable)')
    parser.add_argument('--baud', type=whole(1), metavar='BPS',
                        help='set every servo\'s Baud Rate register and answer only at this '
                        'line rate (default: answer at any rate)')
    parser.add_argument('--set', action='append', type=_parse_setting, default=[],
                        dest='settings', metavar='ID:REGISTER=VALUE',
                        help='write a register of a servo before the bus starts (repeatable)')


def _parse_pair(text: str) -> tuple[int, int]:
    """Parse ``ID:NUMBER`` (an argparse type)."""
    servo_id, _, value = text.partition(':')
    try:
        return whole(0, 252)(servo_id), whole(0, 65535)(value)
    except argparse.ArgumentTypeError:
        raise argparse.ArgumentTypeError(f'expected ID:NUMBER, got {text!r}') from None


def _parse_setting(text: str) -> tuple[int, str, int]:
    """Parse ``ID:REGISTER=VALUE`` (an argparse type)."""
    target, _, value = text.partition('=')
    servo_id, _, register = target.partition(':')
    try:
        return whole(0, 252)(servo_id), register, whole()(value)
    except argparse.ArgumentTypeError:
        raise argparse.ArgumentTypeError(
            f'expected ID:REGISTER=VALUE with a whole VALUE, got {text!r}') from None


def _parse_fault(text: str) -> tuple[int, str, float]:
    """Parse ``ID:KIND[@SECONDS]`` (an argparse type)."""
    target, _, when = text.partition('@')
    servo_id, _, kind = target.partition(':')
    try:
        seconds = number(0.0)(when) if when else 0.0
        parsed = whole(0, 252)(servo_id), kind, seconds
    except argparse.ArgumentTypeError:
        parsed = None
    if parsed is None or kind not in FAULT_KINDS:
        raise argparse.ArgumentTypeError(
            f'expected ID:KIND[@SECONDS] with ID 0..252, KIND one of {", ".join(FAULT_KINDS)} '
            f'and SECONDS >= 0, got {text!r}')
    return parsed


def _servo_line(bus: Mx28BusEmulator, servo_id: int) -> str:
    servo = bus.servo(servo_id)
    return (f'id {servo_id}: goal {servo.goal_position:5d}  position '
            f'{servo.present_position:8.1f}  torque {"on " if servo.torque_enabled else "off"}'
            f'  error 0x{servo.hardware_error:02x}')


def run(args: argparse.Namespace) -> int:
    """Serve the emulated bus until interrupted; return the exit status."""
    if len(set(args.ids)) != len(args.ids):
        raise OptionError(f'--ids {" ".join(map(str, args.ids))}: each id once')
    faults = sorted(args.fault, key=lambda f: f[2])
    unknown = sorted({servo_id for servo_id, _, _ in faults} - set(args.ids))
    if unknown:
        raise OptionError(f'--fault names id {unknown[0]}, which is not on the bus (--ids)')
    unknown = sorted({servo_id for servo_id, _ in args.model_of}
                     | {servo_id for servo_id, _, _ in args.settings} - set(args.ids))
    if unknown:
        raise OptionError(f'--model-of/--set names id {unknown[0]}, which is not on the bus')
    try:
        bus = Mx28BusEmulator(ids=args.ids, protocol=args.protocol, link=args.link,
                              model=args.model, models=dict(args.model_of),
                              baud_rate=args.baud)
        for servo_id, register, value in args.settings:
            if register not in bus.servo(servo_id).table:
                raise EmulatorError(f'--set {servo_id}:{register}: the servo\'s model has no '
                                    f'register {register!r}')
            bus.servo(servo_id).set_register(register, value)
        path = bus.start()
    except (ValueError, EmulatorError, OSError) as error:
        print(f'spot-gripper mx28-emulate: {error}', file=sys.stderr)
        return 1
    stop = threading.Event()

    def on_signal(signum: int, frame: object) -> None:
        stop.set()

    previous = signal.signal(signal.SIGTERM, on_signal)
    if args.json:
        print(json.dumps({'path': path, 'ids': bus.ids, 'protocol': bus.protocol,
                          'models': {str(i): bus.servo(i).model.model_number for i in bus.ids},
                          'baud': args.baud}), flush=True)
    else:
        print(path, flush=True)
        names = sorted({bus.servo(i).model.name for i in bus.ids})
        rate = f'{args.baud} bps only' if args.baud else 'any rate'
        print(f'{"/".join(names)} bus emulator: ids {bus.ids}, Protocol {bus.protocol}, '
              f'{rate}; Ctrl-C stops', file=sys.stderr, flush=True)
    start = time.monotonic()
    next_monitor = start
    try:
        while not stop.is_set():
            elapsed = time.monotonic() - start
            while faults and faults[0][2] <= elapsed:
                servo_id, kind, _ = faults.pop(0)
                bus.inject_fault(servo_id, kind)
                print(f'injected {kind} into id {servo_id}', file=sys.stderr, flush=True)
            if args.duration and elapsed >= args.duration:
                break
            if args.monitor and time.monotonic() >= next_monitor:
                next_monitor += args.monitor
                for servo_id in bus.ids:
                    print(_servo_line(bus, servo_id), file=sys.stderr, flush=True)
            stop.wait(0.05)
    except KeyboardInterrupt:
        pass
    finally:
        bus.stop()
        signal.signal(signal.SIGTERM, previous)
    if bus.thread_error is not None:
        print(f'spot-gripper mx28-emulate: the bus thread failed: {bus.thread_error!r}',
              file=sys.stderr)
        return 1
    return 0
