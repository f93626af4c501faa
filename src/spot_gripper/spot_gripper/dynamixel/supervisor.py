"""Fault supervision of one servo: the recovery policy as a small state machine.

The bank does the bus work (reboot, restore, torque off); :class:`ServoSupervisor` decides,
from the faults it is told about and the time, what state a servo is in and whether one more
recovery is allowed. The rules live here and nowhere else:

- ``OK``: the servo is driven. A fault is counted; if the policy allows a recovery (action
  ``reboot`` and fewer than ``max_attempts`` used within ``reset_after_s``), the bank
  recovers it, else the servo is ``GIVEN_UP``.
- ``RECOVERING``: a recovery is under way (Protocol 2.0: rebooted, waiting for it to answer
  for at most ``boot_timeout_s``). It ends in ``OK`` when the servo is back and re-armed, or,
  if it does not come back and the budget is used, in ``GIVEN_UP``.
- A tripped Bus Watchdog is not a servo fault: the bus went silent (the driver stalled or the
  adapter dropped out) and the servo stopped by itself, torque on. It is counted and reported
  (:meth:`ServoSupervisor.bus_silence`) and the bank clears it with the goal at the present
  position, without spending the budget: a loaded host must not give up healthy servos.
- ``GIVEN_UP``: left with torque off and reported as an error. Nothing the bus or the
  command stream does (a port that drops and returns, commands after a command-watchdog
  torque off, healthy reads) leaves this state or restores the budget: only
  :meth:`ServoSupervisor.operator_reset` does (the node's per-servo reset service, or a
  lifecycle activation), and only once the servo's own fault conditions have gone (a servo
  still too hot or on a bad supply stays ``GIVEN_UP``: :meth:`ServoSupervisor.still_faulted`).

Time is an argument (seconds on a monotonic clock); nothing here touches the bus.
"""

from dataclasses import dataclass
import math

from spot_gripper.config import ConfigError

OK = 'ok'
RECOVERING = 'recovering'
GIVEN_UP = 'given_up'
STATES = (OK, RECOVERING, GIVEN_UP)
BUS_SILENCE = 'bus watchdog tripped'
RECOVERY_ACTIONS = ('reboot', 'torque_off')


@dataclass(frozen=True)
class RecoveryPolicy:
    """What to do about a servo hardware error.

    Attributes
    ----------
    action
        ``reboot``: recover (2.0 REBOOT / 1.0 Torque Limit restore, then restore settings,
        re-seed the goal at the present position, torque on); ``torque_off``: leave the servo
        safe with torque off, and report it.
    max_attempts
        Recoveries allowed within ``reset_after_s``; past that the servo is given up: torque
        off until an operator resets it (reset service or lifecycle activation).
    reset_after_s
        Time without a fault after which the attempt count of a servo that is still driven
        starts again (never for a servo given up).
    boot_timeout_s
        How long a rebooted servo may stay silent before the attempt counts as failed.

    """

    action: str = 'reboot'
    max_attempts: int = 3
    reset_after_s: float = 60.0
    boot_timeout_s: float = 0.5

    def __post_init__(self) -> None:
        if self.action not in RECOVERY_ACTIONS:
            raise ConfigError(f'recovery.action must be one of {RECOVERY_ACTIONS}, '
                              f'got {self.action!r}')
        if self.max_attempts < 0:
            raise ConfigError(f'recovery.max_attempts must be >= 0, got {self.max_attempts}')
        if not self.reset_after_s > 0 or not self.boot_timeout_s > 0:
            raise ConfigError('recovery.reset_after and recovery.boot_timeout must be > 0 s')


class ServoSupervisor:
    """The fault state of one servo under a :class:`RecoveryPolicy`; counters only grow.

    Attributes
    ----------
    state
        One of :data:`STATES`.
    attempts
        Recoveries used from the current budget.
    faults, recoveries
        Faults seen and recoveries completed since the bank was built.
    bus_watchdog_trips
        Of the faults, Bus Watchdog trips (the bus went silent).
    last_fault
        What the last fault was, for the diagnostics.
    given_up_reason
        Why the servo was given up ('' unless ``GIVEN_UP``).

    """

    def __init__(self, policy: RecoveryPolicy) -> None:
        self.policy = policy
        self.state = OK
        self.attempts = 0
        self.faults = 0
        self.recoveries = 0
        self.bus_watchdog_trips = 0
        self.last_fault = ''
        self.given_up_reason = ''
        self._fault_time = -math.inf
        self._recovery_since = -math.inf

    def fault(self, description: str, now: float) -> bool:
        """Record a fault of a driven servo; return True if a recovery is allowed.

        When it is not, the servo is ``GIVEN_UP`` (:attr:`given_up_reason` says why) and the
        caller must leave it with torque off. A fault of a servo already given up is not
        counted again.
        """
        if self.state == GIVEN_UP:
            return False
        if self.state == OK and now - self._fault_time > self.policy.reset_after_s:
            self.attempts = 0
        self.faults += 1
        self.last_fault = description
        self._fault_time = now
        if self.policy.action == 'torque_off':
            self._give_up('policy is torque_off')
            return False
        if self.attempts >= self.policy.max_attempts:
            self._give_up(f'{self.policy.max_attempts} recoveries used')
            return False
        self.attempts += 1
        return True

    def bus_silence(self, now: float) -> None:
        """Record a tripped Bus Watchdog: counted and reported, no budget spent, no recovery."""
        self.faults += 1
        self.bus_watchdog_trips += 1
        self.last_fault = BUS_SILENCE

    def still_faulted(self, description: str) -> None:
        """Record that an operator's re-arm found the fault lasting: ``GIVEN_UP``, no budget.

        ``description`` (the condition and what to wait for) becomes the last fault, which
        the diagnostics show; a servo already given up is not counted again.
        """
        if self.state != GIVEN_UP:
            self.faults += 1
        self.last_fault = description
        self._give_up('its fault lasts')

    def begin_recovery(self, now: float) -> None:
        """Record that a recovery that takes time (a reboot) has started."""
        self.state = RECOVERING
        self._recovery_since = now

    def boot_overdue(self, now: float) -> bool:
        """Return whether a servo ``RECOVERING`` has been silent longer than allowed."""
        return self.state == RECOVERING and \
            now - self._recovery_since > self.policy.boot_timeout_s

    def recovered(self) -> None:
        """Record that the servo is back: settings restored, goal re-seeded, torque as wanted."""
        self.state = OK
        self.recoveries += 1

    def recovery_failed(self) -> None:
        """Record a failed recovery attempt of a servo that answers: ``OK`` again.

        The next cycle then sees the fault and the policy decides (another attempt, or give
        up once the budget is used).
        """
        self.state = OK

    def boot_timed_out(self) -> bool:
        """Record a reboot the servo did not answer after; return True if it is given up.

        With budget left the servo is ``OK`` (the next cycles see it as absent, or faulty once
        it answers); without, it is ``GIVEN_UP``: a servo that never answers again would
        otherwise never be seen as faulty.
        """
        if self.attempts >= self.policy.max_attempts:
            self._give_up('did not come back after its last reboot')
            return True
        self.state = OK
        return False

    def operator_reset(self, now: float, reboot: bool = False) -> None:
        """Re-arm the servo for an operator: a fresh budget; ``reboot``: it is being rebooted.

        A reboot the operator asks for (a latched error at activation or reset) counts as the
        first attempt of the new budget, whatever the policy's action.
        """
        self.state = OK
        self.attempts = 0
        self.given_up_reason = ''
        if reboot:
            self.attempts = 1
            self.begin_recovery(now)

    def _give_up(self, reason: str) -> None:
        self.state = GIVEN_UP
        self.given_up_reason = reason
