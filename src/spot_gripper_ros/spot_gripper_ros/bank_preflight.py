"""The actuator bank's preflight: the checks before torque, gathered from the bus and the graph.

:class:`BankPreflight` listens to ``joint_states`` (the estimator's measured angles and how
often they come, on the steady clock), reads each configured servo (one state read and its
fault conditions: no write, no torque, nothing moves) and runs the checks of
:mod:`spot_gripper.commissioning.preflight`. The node runs it at every activation and
refuses the activation while a check fails (unless ``preflight.override``, bench work, logs
each failure as overridden), answers ``~/preflight`` (``std_srvs/srv/Trigger``: the checklist
with its figures, ``success`` whether every check passed; it never activates) and reports
the last result on ``/diagnostics`` (``actuator_bank: preflight``).
"""

from collections import deque
from collections.abc import Callable
import math

from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.lifecycle import LifecycleNode
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from spot_gripper.commissioning.preflight import (
    Check,
    MarkerReading,
    PreflightSettings,
    ServoReading,
    audit_checks,
    checklist,
    commander_check,
    failures,
    marker_checks,
    servo_checks,
)
from spot_gripper.dynamixel.bank import GIVEN_UP, OK, ActuatorBank, BankError
from spot_gripper.topics import JOINT_STATES_TOPIC, PREFLIGHT_SERVICE
from spot_gripper_ros import endpoints
from spot_gripper_ros.bank_diagnostics import log_events
from spot_gripper_ros.diagnostics import diagnostic_status
from spot_gripper_ros.messages import joint_positions

# joint_states' rate is counted over this window of arrivals, s
RATE_WINDOW_S = 1.0


class BankPreflight:
    """The preflight of one bank node; ``now`` is the node's steady time in seconds."""

    def __init__(self, node: LifecycleNode, settings: PreflightSettings,
                 now: Callable[[], float], bank: Callable[[], ActuatorBank | None],
                 commanders: Callable[[], int]) -> None:
        self.settings = settings
        self._node = node
        self._now = now
        self._bank = bank
        self._commanders = commanders
        self._arrivals: deque[float] = deque(maxlen=2000)
        self._positions: dict[str, float] = {}
        self.last: list[Check] = []
        self.last_overridden = False
        self.refusals = 0
        self.refused_with = ''  # the last refusal logged, so that a retry does not repeat it
        endpoints.subscription(node, 'actuator_bank', JOINT_STATES_TOPIC, JointState,
                               self._on_joint_states)
        endpoints.service(node, 'actuator_bank', PREFLIGHT_SERVICE, Trigger, self._on_service)

    def _on_joint_states(self, msg: JointState) -> None:
        self._arrivals.append(self._now())
        self._positions.update(joint_positions(msg))

    def markers(self, now: float) -> MarkerReading:
        """Return ``joint_states`` as heard: the rate over the last second, the last angles."""
        recent = [t for t in self._arrivals if now - t <= RATE_WINDOW_S]
        age = now - self._arrivals[-1] if self._arrivals else math.inf
        return MarkerReading(len(recent) / RATE_WINDOW_S, age, dict(self._positions))

    def run(self) -> list[Check]:
        """Run every check now; keep and return them. Reads the bus, never writes it."""
        bank = self._bank()
        checks: list[Check]
        if bank is None or not bank.connected:
            checks = [Check('bank configured, port open', False,
                            'unconfigured' if bank is None else 'port lost',
                            'configure the bank: ros2 lifecycle set /actuator_bank configure')]
        else:
            servos = read_servos(bank, self._now())
            checks = [check for servo in servos for check in servo_checks(servo)]
            checks += audit_checks(getattr(bank, 'audit_findings', None))
            if self.settings.markers:
                checks += marker_checks(self.settings, servos, self.markers(self._now()))
        checks.append(commander_check(self._commanders(), self.settings.markers))
        self.last = checks
        if bank is not None:
            log_events(self._node.get_logger(), bank.drain_events())
        return checks

    def _on_service(self, request: Trigger.Request,
                    response: Trigger.Response) -> Trigger.Response:
        """Answer ``~/preflight``: the checklist with its figures; never activates."""
        checks = self.run()
        response.success = not failures(checks)
        response.message = checklist(checks)
        return response

    def allows_activation(self) -> bool:
        """Run the preflight for an activation; return whether it may go on, logging why not.

        Every failed check is one ERROR line (a WARN line naming the override when
        ``preflight.override`` is set, and the activation goes on); a refusal for the same
        checks as the last (an autostart retrying) is logged once.
        """
        logger = self._node.get_logger()
        failed = failures(self.run())
        self.last_overridden = bool(failed) and self.settings.override
        if not failed:
            self.refused_with = ''
            return True
        if self.settings.override:
            for check in failed:
                logger.warning(f'preflight override (bench work): activating despite '
                               f'{check.line()}')
            return True
        self.refusals += 1
        text = '; '.join(check.name for check in failed)  # the figures change every retry
        if text != self.refused_with:
            for check in failed:
                logger.error(f'activation refused by the preflight: {check.line()}')
            self.refused_with = text
        return False

    def status(self, name: str) -> DiagnosticStatus:
        """Return the last preflight as the status ``<name>: preflight``."""
        failed = failures(self.last)
        if not self.last:
            level, message = 'ok', 'not run yet (runs at activation and on ~/preflight)'
        elif failed and not self.last_overridden:
            level, message = 'error', 'refused: ' + '; '.join(c.name for c in failed)
        elif failed:
            level, message = 'warn', 'overridden (bench work): ' + '; '.join(
                c.name for c in failed)
        else:
            level, message = 'ok', f'all {len(self.last)} checks passed'
        values = {check.name: ('ok: ' if check.passed else 'FAIL: ') + check.figure
                  for check in self.last}
        values['refusals'] = str(self.refusals)
        values['markers'] = str(self.settings.markers).lower()
        values['override'] = str(self.settings.override).lower()
        return diagnostic_status(f'{name}: preflight', name, level, message, values)


def read_servos(bank: ActuatorBank, now: float) -> list[ServoReading]:
    """Read every servo (a state read, then its fault conditions); never writes.

    A servo the supervision is recovering or has given up is not in the state read: its
    fault conditions are read all the same. A servo given up whose cause has gone (no fault
    condition) is ``latched``, not an error: the activation reboots and re-arms it, the
    operator's act (:meth:`ActuatorBank.enable_torque`); a hardware error read, a servo
    being recovered and one whose cause lasts fail. A servo that answers neither reads
    silent.
    """
    try:
        bank.read_state(now)
    except BankError:
        return [ServoReading(s.joint, s.servo_id, answered=False) for s in bank.servos]
    readings = []
    for servo in bank.servos:
        transmission = servo.require_transmission()
        try:
            faults = tuple(bank.codec.fault_conditions(bank.bus, servo))
        except BankError:
            readings.append(ServoReading(servo.joint, servo.servo_id, answered=False))
            continue
        errors = servo.error_names(bank.protocol) if servo.answered else []
        latched = ''
        if servo.state == GIVEN_UP and not faults:
            # the activation is the operator's re-arm: it reboots the latched error with a
            # fresh budget (a servo whose cause lasts fails on its faults instead)
            latched, errors = f'given up: {servo.last_fault}', []
        elif servo.state != OK:
            errors.append(f'{servo.state.replace("_", " ")}: {servo.last_fault}')
        readings.append(ServoReading(
            servo.joint, servo.servo_id, answered=True, errors=tuple(errors), faults=faults,
            latched=latched,
            temperature_c=servo.temperature_c, voltage_v=servo.voltage_v,
            position_rad=transmission.to_joint(servo.position_ticks),
            ratio=transmission.ratio, min_rad=transmission.min_rad,
            max_rad=transmission.max_rad))
    return readings
