"""``spot-gripper servo-audit``: check the settings the bank relies on in each servo, and fix them.

For every servo of the bank's parameter file (default ``config/actuator_bank.yaml``, or
``--params``), at the file's rate and protocol on ``--port``: reads its control table and
prints each register the bank relies on - operating mode, return delay, status return level,
position limits against the joint's range, direction and zero (Drive Mode, Homing Offset),
torque / current / velocity limits, temperature and voltage limits, baud, Bus Watchdog - with
its value, the expected value, and ``ok``, ``warn`` or ``unsafe`` with the reason
(:mod:`spot_gripper.dynamixel.audit`, the checks the bank's configure runs too), and the
servo's present temperature, voltage and hardware error. ``--json`` prints one object:
``servos`` (``joint``, ``id``, ``answered``, ``checks``: ``register``, ``value``,
``expected``, ``severity``, ``reason``, ``fix``; ``fixed``), ``unsafe``, ``warnings``, ``ok``.

Read-only by default. ``--fix`` writes the expected values of the EEPROM registers that
differ (torque off first), asking for each servo unless ``--yes``, then reads and audits the
servo again; never for a servo that is not the configured model. RAM settings (Status
Return Level on Protocol 2.0, the Bus Watchdog) are the bank's to write at configure.

Exit status: 0 when no servo has an unsafe finding, 1 when one has (or does not answer),
2 when the port cannot be used (absent, a directory, a regular file, busy).
"""

import argparse
import functools
import json
import sys

from spot_gripper.commands.options import CommandError
from spot_gripper.commands.servo_scan import add_file_options, port_refusal
from spot_gripper.dynamixel import audit
from spot_gripper.dynamixel.bank_config import BankConfig, JointConfig
from spot_gripper.dynamixel.codec import Codec, codec_for
from spot_gripper.dynamixel.port import BusPort
from spot_gripper.dynamixel.status import ServoStatus
from spot_gripper.dynamixel.transaction import BusError, ServoBus, ServoError

NAME = 'spot-gripper servo-audit'


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the command's options."""
    parser.add_argument('--port', required=True, help='serial device of the servo bus')
    add_file_options(parser)
    parser.add_argument('--fix', action='store_true', help='write the expected EEPROM values '
                        'that differ (torque off first; asks per servo)')
    parser.add_argument('--yes', action='store_true', help='with --fix: do not ask')


class _Servo:
    """One configured servo's audit: what it answered, its checks, what was fixed."""

    def __init__(self, joint: JointConfig) -> None:
        self.joint = joint
        self.status = ServoStatus(joint.name, joint.servo_id, transmission=joint.transmission)
        self.problem = ''  # why it could not be audited
        self.identified = False  # answered as the configured model
        self.checks: list[audit.Check] = []
        self.fixed: list[str] = []

    def as_dict(self) -> dict:
        return {'joint': self.joint.name, 'id': self.joint.servo_id,
                'answered': not self.problem, 'problem': self.problem,
                'checks': [{'register': c.register, 'value': c.value, 'expected': c.expected,
                            'severity': c.severity, 'reason': c.reason, 'fix': c.fix}
                           for c in self.checks], 'fixed': self.fixed}


def run(args: argparse.Namespace) -> int:
    """Audit (and fix) every configured servo; return the exit status."""
    if args.yes and not args.fix:
        print(f'{NAME}: --yes only goes with --fix', file=sys.stderr)
        return 2
    config = BankConfig.from_file(args.params, port=args.port)
    refused = port_refusal(NAME, args.port)
    if refused is not None:
        return refused
    latency = config.latency_timer_ms if args.latency_timer_ms is None else args.latency_timer_ms
    codec = codec_for(config)
    bus = ServoBus(args.port, config.baud_rate, codec,
                   functools.partial(BusPort, latency_timer_ms=latency), lambda *_: None)
    try:
        bus.open()
    except BusError as error:
        print(f'{NAME}: {error}', file=sys.stderr)
        return 2
    try:
        servos = [_Servo(joint) for joint in config.joints]
        for servo in servos:
            _audit_one(bus, codec, config, servo)
        if args.fix:
            for servo in servos:
                _fix_one(bus, codec, config, servo, args)
    finally:
        bus.close()
    unsafe = sum(len(audit.unsafe(s.checks)) + bool(s.problem) for s in servos)
    warnings = sum(1 for s in servos for c in s.checks if c.severity == audit.WARN)
    if args.json:
        print(json.dumps({'port': args.port, 'params': args.params,
                          'servos': [s.as_dict() for s in servos], 'unsafe': unsafe,
                          'warnings': warnings, 'ok': not unsafe}))
    else:
        for servo in servos:
            _print_servo(servo)
        hint = '; --fix writes the expected EEPROM values' if unsafe and not args.fix else ''
        print(f'{unsafe} unsafe, {warnings} warning(s){hint}')
    return 1 if unsafe else 0


def _audit_one(bus: ServoBus, codec: Codec, config: BankConfig, servo: _Servo) -> None:
    """Read and audit one servo; a servo that does not answer is noted, not raised."""
    status = servo.status
    try:
        number = bus.model_number(status)
    except ServoError as error:
        servo.problem = str(error)
        return
    model = config.model
    if number != model.model_number:
        servo.checks = audit.audit({'model_number': number},
                                   audit.expectation_for(config, servo.joint,
                                                         codec.shutdown_mask))
        return
    servo.identified = True
    try:
        values = bus.read_registers(status, audit.registers_read(model))
    except ServoError as error:
        servo.problem = (f'{error} (it answers pings but not reads: is its Status Return '
                         f'Level 0?)')
        return
    servo.checks = audit.audit(values, audit.expectation_for(config, servo.joint,
                                                             codec.shutdown_mask))


def _fix_one(bus: ServoBus, codec: Codec, config: BankConfig, servo: _Servo,
             args: argparse.Namespace) -> None:
    """Write the fixes of one identified servo (torque off first), then audit it again."""
    fixes = {c.register: c.fix for c in servo.checks if c.fix is not None}
    if not fixes:
        return
    if not servo.identified:
        return  # never write to a servo that is not the configured model
    label = servo.status.label
    writes = ', '.join(f'{name} = {value}' for name, value in fixes.items())
    if not args.yes and not _confirmed(f'{label}: torque off and write {writes}? [y/N] '):
        print(f'{label}: not fixed', file=sys.stderr)
        return
    try:
        bus.write(servo.status, 'torque_enable', 0)
        for name, value in fixes.items():
            bus.write(servo.status, name, value)
            servo.fixed.append(f'{name} = {value}')
    except ServoError as error:
        raise CommandError(f'{label}: fixing stopped: {error}; written so far: '
                           f'{", ".join(servo.fixed) or "nothing"}') from error
    _audit_one(bus, codec, config, servo)


def _confirmed(question: str) -> bool:
    """Ask at the terminal; refuse (CommandError) where no one can answer."""
    if not sys.stdin.isatty():
        raise CommandError('--fix asks before writing to each servo: run it at a terminal, '
                           'or add --yes')
    print(question, end='', file=sys.stderr, flush=True)
    return sys.stdin.readline().strip().lower() in ('y', 'yes')


def _print_servo(servo: _Servo) -> None:
    label = servo.status.label
    if servo.problem:
        print(f'{label}: unsafe: {servo.problem}')
        return
    print(f'{label}:')
    for check in servo.checks:
        shown = '-' if check.value is None else str(check.value)
        line = f'  {check.severity:<6} {check.register:<22} {shown:>8}  expected {check.expected}'
        print(f'{line}: {check.reason}' if check.reason else line)
    if servo.fixed:
        print(f'  fixed: {", ".join(servo.fixed)}')
