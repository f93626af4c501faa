"""The preflight checks before torque: what must hold before the actuator bank may activate.

Each check is a :class:`Check`: a name, whether it passed, the figure it was judged on and,
when it failed, what to do. The actuator bank runs them at every activation (lifecycle
``activate``, ``activate:=true``, ``experiment --robot``, its autostart) and on its
``~/preflight`` service, and refuses the activation while any fails:

- every configured servo answers, with no hardware error;
- its temperature and input voltage inside the servo's own limits (read from the servo);
- its present position inside the joint's configured range;
- the configuration audit found nothing that makes the loop unsafe;
- one commander on ``actuator_bank/command``: exactly one where the markers are part of the
  setup (the controller of the robot bring-up), at most one on a bench;
- where the markers are part of the setup (``preflight.markers``): ``joint_states`` arriving
  at ``preflight.min_joint_state_rate`` or faster, and every joint's measured angle within
  ``preflight.tolerance_deg`` of the angle its servo's position gives through the bank file
  (a zero off, a reversed direction, a wrong ratio show here before anything moves).

Nothing here reads a bus or a clock: the bank node gathers the readings
(:class:`ServoReading`, :class:`MarkerReading`) and passes them in.
"""

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
import math

from spot_gripper.dynamixel.control_table import RAD_PER_TICK


@dataclass(frozen=True)
class Check:
    """One preflight check: ``name``, ``passed``, the ``figure`` and, if failed, a ``remedy``."""

    name: str
    passed: bool
    figure: str
    remedy: str = ''

    def line(self) -> str:
        """Return the check as one line of the checklist: ``[ok] name: figure``."""
        text = f'[{"ok" if self.passed else "FAIL"}] {self.name}: {self.figure}'
        return f'{text} ({self.remedy})' if self.remedy and not self.passed else text


@dataclass(frozen=True)
class PreflightSettings:
    """The bank's ``preflight.*`` parameters."""

    markers: bool = False
    min_joint_state_rate_hz: float = 20.0
    tolerance_deg: float = 5.0
    override: bool = False

    @classmethod
    def from_values(cls, values: Mapping) -> 'PreflightSettings':
        """Build from the bank's checked parameter values (``preflight.*`` keys)."""
        return cls(bool(values['preflight.markers']),
                   float(values['preflight.min_joint_state_rate']),
                   float(values['preflight.tolerance_deg']),
                   bool(values['preflight.override']))


@dataclass(frozen=True)
class ServoReading:
    """One servo as the bank read it for the preflight (joint-equivalent rad through the file).

    ``faults``: the conditions read from the servo that keep it faulted (temperature at or
    over its limit, supply outside its limits), each a sentence; ``errors``: the hardware
    errors that refuse the activation; ``latched``: an error (or a servo given up) whose
    cause has gone, which the activation's reboot clears (the operator's re-arm);
    ``answered`` False when it did not reply.
    """

    joint: str
    servo_id: int
    answered: bool
    errors: tuple[str, ...] = ()
    faults: tuple[str, ...] = ()
    latched: str = ''
    temperature_c: float = math.nan
    voltage_v: float = math.nan
    position_rad: float = math.nan
    ratio: float = 1.0
    min_rad: float = -math.pi
    max_rad: float = math.pi

    @property
    def label(self) -> str:
        """The servo in words: ``left_distal (id 2)``."""
        return f'{self.joint} (id {self.servo_id})'


@dataclass(frozen=True)
class MarkerReading:
    """``joint_states`` as the bank heard it: rate over the last second, the last angles."""

    rate_hz: float
    age_s: float
    positions: Mapping[str, float]


def servo_checks(servo: ServoReading) -> list[Check]:
    """Return the checks of one servo: answers, no hardware error, limits, range."""
    name = servo.label
    if not servo.answered:
        return [Check(f'{name}: answers', False, 'no reply to the state read',
                      'check its cable, power and id: spot-gripper servo-scan')]
    if servo.errors:
        error = ', '.join(servo.errors)
    elif servo.latched:
        error = f'none lasting ({servo.latched}; its cause has gone: the activation reboots it)'
    else:
        error = 'none'
    checks = [Check(f'{name}: answers', True, 'replied'),
              Check(f'{name}: hardware error', not servo.errors, error,
                    'find the cause, then reboot it (power cycle or the reset service)')]
    checks.append(Check(f'{name}: temperature and voltage', not servo.faults,
                        '; '.join(servo.faults) or
                        f'{servo.temperature_c:.0f} degC, {servo.voltage_v:.1f} V, '
                        'inside its limits'))
    degrees = math.degrees(servo.position_rad)
    inside = servo.min_rad <= servo.position_rad <= servo.max_rad
    checks.append(Check(
        f'{name}: position inside the joint range', inside,
        f'{degrees:+.1f} deg, range {math.degrees(servo.min_rad):+.1f} .. '
        f'{math.degrees(servo.max_rad):+.1f} deg',
        'move the joint into its range by hand with torque off, or check the zero'))
    return checks


def audit_checks(findings: Mapping[str, Iterable[object]] | None) -> list[Check]:
    """Return the audit's check from the bank's last configure (None: the bank has no audit).

    ``findings``: per joint the registers the audit did not find as expected
    (:attr:`spot_gripper.dynamixel.bank.ActuatorBank.audit_findings`), each with a
    ``severity`` (``warn`` or ``unsafe``) and a ``text``. An unsafe one fails the check (the
    configure refuses it too); warnings pass, named in the figure.
    """
    if findings is None:
        return [Check('configuration audit', True, 'not run: this bank has no audit')]
    unsafe: list[str] = []
    warned: list[str] = []
    for joint, checks in findings.items():
        for check in checks:
            text = f'{joint}: {getattr(check, "text", check)}'
            (unsafe if getattr(check, 'severity', 'unsafe') == 'unsafe' else warned).append(text)
    figure = '; '.join(unsafe) or ('passed' + (f', with warnings: {"; ".join(warned)}'
                                             if warned else ''))
    return [Check('configuration audit', not unsafe, figure,
                  'spot-gripper servo-audit --port PORT --fix')]


def commander_check(publishers: int, loop: bool) -> Check:
    """Return the one-commander check: exactly one in the loop (``loop``), else at most one."""
    wanted = 'exactly one' if loop else 'at most one'
    ok = publishers == 1 if loop else publishers <= 1
    remedy = ('start the controller (the robot bring-up), and only one'
              if publishers == 0 else 'stop every other publisher of actuator_bank/command')
    return Check('one commander on actuator_bank/command', ok,
                 f'{publishers} matched, {wanted} wanted', remedy)


def marker_checks(settings: PreflightSettings, servos: Sequence[ServoReading],
                  markers: MarkerReading) -> list[Check]:
    """Return the checks of the markers: ``joint_states`` fresh, angles consistent."""
    rate_ok = markers.rate_hz >= settings.min_joint_state_rate_hz
    age = 'none yet' if not math.isfinite(markers.age_s) else f'last {markers.age_s:.2f} s ago'
    checks = [Check('joint_states fresh', rate_ok,
                    f'{markers.rate_hz:.0f} Hz over the last second ({age}), at least '
                    f'{settings.min_joint_state_rate_hz:g} Hz wanted',
                    'start the bridge and the estimator; check the LEDs: spot-gripper '
                    'led-check')]
    if not rate_ok:
        return checks
    tolerance = math.radians(settings.tolerance_deg)
    for servo in servos:
        if not servo.answered:
            continue
        checks.append(consistency_check(servo, markers.positions.get(servo.joint, math.nan),
                                        tolerance))
    return checks


def consistency_check(servo: ServoReading, measured_rad: float, tolerance_rad: float) -> Check:
    """Return whether a joint's measured angle agrees with its servo through the bank file."""
    name = f'{servo.joint}: markers agree with the servo'
    if not math.isfinite(measured_rad):
        return Check(name, False, 'no measured angle (an LED of the joint is not tracked)',
                     'spot-gripper led-check')
    apart = measured_rad - servo.position_rad
    figure = (f'markers {math.degrees(measured_rad):+.1f} deg, servo '
              f'{math.degrees(servo.position_rad):+.1f} deg: {math.degrees(abs(apart)):.1f} '
              f'deg apart, tolerance {math.degrees(tolerance_rad):.1f} deg')
    if abs(apart) <= tolerance_rad:
        return Check(name, True, figure)
    if abs(measured_rad + servo.position_rad) <= tolerance_rad:
        remedy = (f'a reversed direction: the sign of {servo.joint}.ratio; '
                  'spot-gripper calibrate')
    else:
        ticks = (servo.position_rad - measured_rad) * servo.ratio / RAD_PER_TICK
        remedy = (f'the zero about {ticks:+.0f} ticks off, or a wrong ratio or direction; '
                  'spot-gripper calibrate')
    return Check(name, False, figure, remedy)


def failures(checks: Iterable[Check]) -> list[Check]:
    """Return the checks that failed."""
    return [check for check in checks if not check.passed]


def checklist(checks: Sequence[Check]) -> str:
    """Return the checks as lines, then a verdict line."""
    failed = failures(checks)
    verdict = (f'preflight: {len(failed)} of {len(checks)} checks failed'
               if failed else f'preflight: all {len(checks)} checks passed')
    return '\n'.join([check.line() for check in checks] + [verdict])
