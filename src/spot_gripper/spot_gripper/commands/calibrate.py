"""``spot-gripper calibrate``: each servo's zero, direction and ratio from the markers.

With the markers streaming (bridge and estimator running) and the actuator bank configured,
the command activates the bank if it is not active (the operator confirms first, or
``--yes``), and steps each chosen servo in small moves through the span ``--span-deg LOW
HIGH`` (joint-equivalent degrees through the bank file; never outside the joint's
``min``/``max`` there, and stopped if the measured angle leaves that range): from where the
servo holds to ``LOW``, ``--steps`` steps up to ``HIGH`` and back down, each settled for
``--settle`` s and averaged. The fit (:func:`spot_gripper.commissioning.calibration.
fit_transmission`) gives zero, direction, ratio and play with the residual; the CSTM's own
gain and offset at rest come from the plant file (``--plant``, ``--arm``). The command
writes a calibrated copy of the bank file (``--out``, default
``actuator_bank.calibrated.yaml``; never a shipped file: :mod:`spot_gripper.commands.outputs`)
and leaves the bank as it found it (deactivated again if it activated it).

The command is the one commander on ``actuator_bank/command`` while it runs: stop the
controller first (the bank holds while two publish). A bank started with
``preflight.markers`` true refuses to activate on the very disagreement this fixes: start it
with ``-p preflight.markers:=false`` for the calibration.
"""

import argparse
import importlib
import json
import math
from pathlib import Path
import re
import sys
import time
from typing import Any

from spot_gripper.commands.options import CommandError, OptionError, number, whole
from spot_gripper.commands.outputs import FileKind, OutputFile, staged
from spot_gripper.commissioning.calibration import (
    CALIBRATED_HEADER,
    CalibrationSample,
    CstmStatics,
    TransmissionFit,
    calibrated_bank_text,
    fit_transmission,
    reachable_range,
    step_targets,
)
from spot_gripper.config import ConfigError, config_path, load_yaml, node_parameters, parse_yaml
from spot_gripper.dynamixel.bank_config import BankConfig, JointConfig
from spot_gripper.plant_parameters import load_plant_parameters

CALIBRATED_FILE = FileKind('calibrate', 'calibrated bank file',
                           first_line=re.compile(f'^{re.escape(CALIBRATED_HEADER)}$'))
#: Averaging window after each settle, s.
AVERAGE_S = 0.3


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the command's options."""
    parser.add_argument('--params', default=None,
                        help="the bank's parameter file (default config/actuator_bank.yaml)")
    parser.add_argument('--joint', action='append', default=None,
                        help='a joint to calibrate (repeat; default every joint of the file)')
    parser.add_argument('--span-deg', type=number(-180.0, 180.0), nargs=2, required=True,
                        metavar=('LOW', 'HIGH'),
                        help='joint-equivalent span to step through, deg (inside min..max)')
    parser.add_argument('--steps', type=whole(2, 50), default=6,
                        help='steps from LOW to HIGH (and as many back), 2..50 (6)')
    parser.add_argument('--settle', type=number(0.1, 10.0), default=0.8,
                        help='settling time at each step, s (0.8)')
    parser.add_argument('--rate-deg-s', type=number(1.0, 60.0), default=15.0,
                        help='command rate between steps, deg/s (15)')
    parser.add_argument('--plant', default=None,
                        help="plant file with the CSTM's parameters (default config/plant.yaml)")
    parser.add_argument('--arm', choices=('straight', 'bent'), default='straight',
                        help="the CSTM case of the arm's pose (straight)")
    parser.add_argument('--out', default='actuator_bank.calibrated.yaml',
                        help='calibrated copy to write (actuator_bank.calibrated.yaml)')
    parser.add_argument('--force', action='store_true', help='replace a file of another kind')
    parser.add_argument('--yes', action='store_true',
                        help='start without asking the operator (tests, scripts)')
    parser.add_argument('--timeout', type=number(1.0, 600.0), default=30.0,
                        help='longest wait for the nodes and each move, s (30)')


def run(args: argparse.Namespace) -> int:
    """Calibrate; return the exit status."""
    params = Path(args.params) if args.params else config_path('actuator_bank.yaml')
    bank = BankConfig.from_parameters(node_parameters(load_yaml(params), 'actuator_bank',
                                                      str(params)), where=str(params))
    joints = _chosen(bank, args.joint)
    low, high = (math.radians(v) for v in args.span_deg)
    if not low < high:
        raise OptionError(f'--span-deg: LOW ({args.span_deg[0]:g}) must be below HIGH '
                          f'({args.span_deg[1]:g})')
    for joint in joints:
        t = joint.transmission
        if low < t.min_rad or high > t.max_rad:
            raise OptionError(f'--span-deg {args.span_deg[0]:g} {args.span_deg[1]:g} leaves '
                              f"{joint.name}'s range {math.degrees(t.min_rad):.1f} .. "
                              f'{math.degrees(t.max_rad):.1f} deg in {params}')
    plant_file = Path(args.plant) if args.plant else config_path('plant.yaml')
    plant = load_plant_parameters(plant_file)
    case = getattr(plant, args.arm).cstm
    cstm = CstmStatics.of(case.alpha1, case.alpha2, case.nu, case.delta, plant.moment_arm_mm)
    out = OutputFile(args.out, CALIBRATED_FILE, option='--out', force=args.force,
                     reads=[params, plant_file])
    _confirm(args, joints)
    client = _ros_client()
    session = client.BankSession('spot_gripper_calibrate')
    try:
        fits = _calibrate(args, client, session, joints, low, high, cstm)
    finally:
        session.close()
    by_name = {j.name: j for j in joints}
    limits = {name: reachable_range(fit, by_name[name].transmission.min_rad,
                                    by_name[name].transmission.max_rad,
                                    by_name[name].transmission.tick_limits)
              for name, fit in fits.items()}
    text = calibrated_bank_text(params.read_text(encoding='utf-8'), fits, str(params), limits)
    try:  # what the bank would say of the copy, before it is written
        BankConfig.from_parameters(node_parameters(parse_yaml(text, str(out.target)),
                                                   'actuator_bank', str(out.target)))
    except ConfigError as error:
        raise CommandError(f'the calibrated copy would not start the bank: {error}; nothing '
                           'written') from None
    with staged(out):
        assert out.staging is not None
        out.staging.write_text(text, encoding='utf-8')
    if args.json:
        print(json.dumps({'out': str(args.out), 'joints': {
            name: {**_fit_record(fit, by_name[name]), 'min': limits[name][0],
                   'max': limits[name][1]} for name, fit in fits.items()}}, indent=2))
        return 0
    for name, fit in fits.items():
        t = by_name[name].transmission
        print(fit.line(t.ratio, t.zero))
        if limits[name] != (t.min_rad, t.max_rad):
            print(f'  {name}: range {t.min_rad:.3f} .. {t.max_rad:.3f} rad narrowed to '
                  f'{limits[name][0]:.3f} .. {limits[name][1]:.3f} rad (the servo\'s ticks '
                  'with the new zero and ratio)')
    print(f'wrote {args.out}: check it, then copy it over the bank file by hand')
    return 0


def _chosen(bank: BankConfig, names: list[str] | None) -> list[JointConfig]:
    known = {j.name: j for j in bank.joints}
    if not names:
        return list(bank.joints)
    unknown = [n for n in names if n not in known]
    if unknown:
        raise OptionError(f'--joint {unknown[0]}: not a joint of the bank file; one of '
                          f'{sorted(known)}')
    return [known[n] for n in dict.fromkeys(names)]


def _confirm(args: argparse.Namespace, joints: list[JointConfig]) -> None:
    what = (f'step {", ".join(j.name for j in joints)} between {args.span_deg[0]:g} and '
            f'{args.span_deg[1]:g} deg (joint-equivalent, through the bank file)')
    if args.yes:
        return
    if not sys.stdin.isatty():
        raise CommandError(f'{what}: confirm at a terminal, or give --yes')
    answer = input(f'{what}, torque on; hands clear? [y/N] ')
    if answer.strip().lower() not in ('y', 'yes'):
        raise CommandError('not confirmed: nothing moved')


def _ros_client() -> Any:
    try:
        return importlib.import_module('spot_gripper_ros.commissioning_client')
    except ModuleNotFoundError as error:
        raise CommandError(f'this command talks to the running nodes over ROS ({error.name} '
                           'is missing): source tools/env.sh in the built workspace') from None


def _calibrate(args: argparse.Namespace, client: Any, session: Any,
               joints: list[JointConfig], low: float, high: float,
               cstm: CstmStatics) -> dict[str, TransmissionFit]:
    timeout = args.timeout
    session.wait(lambda: any(math.isfinite(session.latest(j.name, 'measured'))
                             for j in joints), timeout, 'joint_states from the estimator')
    state = session.bank_state(timeout)
    if client.bank_is_unconfigured(state):
        raise CommandError('the bank is not configured: ros2 lifecycle set /actuator_bank '
                           'configure (nothing moved)')
    session.wait(lambda: session.commanders() >= 1, timeout, 'this command matched')
    if session.commanders() > 1:
        raise CommandError(f'{session.commanders() - 1} other publisher(s) of '
                           'actuator_bank/command (the controller?): stop them first, the '
                           'bank holds while two command (nothing moved)')
    activated = not client.bank_is_active(state)
    if activated:
        session.activate(timeout)
    try:
        return {joint.name: _one_joint(args, session, joint, low, high, cstm)
                for joint in joints}
    finally:
        session.release()
        if activated:
            session.deactivate(timeout)


def _one_joint(args: argparse.Namespace, session: Any, joint: JointConfig, low: float,
               high: float, cstm: CstmStatics) -> TransmissionFit:
    name, t = joint.name, joint.transmission
    (start,) = session.wait(lambda: _finite(session.latest(name, 'servo')), args.timeout,
                            f'{name} in actuator_bank/state (is the bank active?)')
    session.hold(name, start, math.radians(args.rate_deg_s))
    samples = []
    for target, rising in [*step_targets(low, high, args.steps), (start, None)]:
        session.ramp_to(name, target)
        _watch(session, joint, args.timeout, lambda: session.arrived(name))
        _dwell(session, joint, args.settle)
        since = time.monotonic()
        _dwell(session, joint, AVERAGE_S)
        # a loaded host delivers late: wait (holding) until the window has enough of both
        servo, measured = session.wait(
            lambda at=since: _both_finite(session.mean_since(name, at)), args.timeout,
            f'markers and servo state of {name} at its step (are its LEDs tracked?)')
        if rising is not None:
            samples.append(CalibrationSample(t.to_ticks(servo), measured, rising))
    try:
        return fit_transmission(name, samples, cstm)
    except ValueError as error:
        raise CommandError(str(error)) from None


def _watch(session: Any, joint: JointConfig, timeout_s: float, done: Any) -> None:
    """Wait for ``done``; stop (the session releases the servo) if the joint leaves its range."""
    t = joint.transmission

    def checked() -> bool:
        measured = session.latest(joint.name, 'measured')
        if math.isfinite(measured) and not t.min_rad <= measured <= t.max_rad:
            raise CommandError(f'{joint.name} measured at {math.degrees(measured):+.1f} deg, '
                               f'outside its range {math.degrees(t.min_rad):.1f} .. '
                               f'{math.degrees(t.max_rad):.1f} deg: stopped, holding')
        return bool(done())
    session.wait(checked, timeout_s, f'{joint.name} to reach its step')


def _dwell(session: Any, joint: JointConfig, duration_s: float) -> None:
    """Stay ``duration_s`` at the step, watching the joint's range."""
    until = time.monotonic() + duration_s
    _watch(session, joint, duration_s + 1.0, lambda: time.monotonic() >= until)


def _both_finite(pair: tuple[float, float]) -> tuple[float, float] | None:
    return pair if all(math.isfinite(v) for v in pair) else None


def _finite(value: float) -> tuple[float] | None:
    """Return ``(value,)`` if finite (a 0.0 is an answer too), else None."""
    return (value,) if math.isfinite(value) else None


def _fit_record(fit: TransmissionFit, joint: JointConfig) -> dict[str, Any]:
    t = joint.transmission
    return {'zero': fit.zero, 'zero_change_ticks': fit.zero - t.zero, 'ratio': fit.ratio,
            'direction': fit.direction, 'file_ratio': t.ratio, 'file_zero': t.zero,
            'play_deg': math.degrees(fit.play_rad),
            'residual_deg': math.degrees(fit.residual_rad), 'samples': fit.samples}
