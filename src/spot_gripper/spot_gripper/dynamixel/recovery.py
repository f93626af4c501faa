"""Fault handling on the bus: what each servo's supervisor decides, done through the codec.

:class:`ServoRecovery` sees every servo once per state read (:meth:`~ServoRecovery.supervise`)
and carries out the decisions of its :class:`~spot_gripper.dynamixel.supervisor.ServoSupervisor`,
which holds the rules:

- a fault of a driven servo is reported and recovered (REBOOT where the codec says the
  firmware needs it, then: wait until it answers, restore the RAM settings, re-seed the goal
  at the present position, torque on) while the policy allows, else the servo is left safe
  with torque off until an operator resets it;
- a servo given up and found with torque on is turned off again;
- a tripped Bus Watchdog is reported and cleared with the goal at the present position; it
  spends no recovery budget and is not a recovery (reported as a trip cleared).

Arming (:meth:`~ServoRecovery.arm`: Bus Watchdog, goal seeded at the present position so the
commands are caught up with at the bank's catch-up rate, torque on) and the operator's re-arm
live here too, as recoveries end in them. An operator's re-arm first reads the servo's own
fault conditions (:meth:`~spot_gripper.dynamixel.codec.Codec.fault_conditions`): a servo that
is still faulted is left given up with torque off and the reason, and nothing changes if the
bus fails on the way.
"""

from collections.abc import Callable

from spot_gripper.dynamixel.codec import Codec
from spot_gripper.dynamixel.status import ServoStatus
from spot_gripper.dynamixel.supervisor import BUS_SILENCE, GIVEN_UP, RECOVERING
from spot_gripper.dynamixel.transaction import ServoBus, ServoError, wire_safe_goal

UNTIL_RESET = 'until an operator resets it'


class ServoRecovery:
    """The bus side of fault supervision for the servos of one bank.

    Parameters
    ----------
    bus, codec
        The transactions and the protocol's differences.
    report
        ``report(level, message)``: where state changes are told.

    """

    def __init__(self, bus: ServoBus, codec: Codec, report: Callable[[str, str], None]) -> None:
        self.bus = bus
        self.codec = codec
        self._report = report

    # --- arming ------------------------------------------------------------------------

    def arm(self, servo: ServoStatus) -> None:
        """Arm the Bus Watchdog, seed the goal at the present position and turn torque on."""
        self.codec.arm_watchdog(self.bus, servo)
        present = self.bus.read(servo, 'present_position')
        goal = wire_safe_goal(servo.require_transmission().clamp_ticks(present),
                              self.codec.table['goal_position'].size)
        self.bus.write(servo, 'goal_position', goal)
        servo.seed_goal(goal)
        self.codec.restore_torque_limit(self.bus, servo)
        self.bus.write(servo, 'torque_enable', 1)
        servo.torque_enabled = True

    def lasting_fault(self, servo: ServoStatus) -> str:
        """Return the servo's fault conditions that last, in words ('' if none)."""
        return '; '.join(self.codec.fault_conditions(self.bus, servo))

    def operator_rearm(self, servo: ServoStatus, now: float, when: str) -> str:
        """Re-arm a servo for an operator: a fresh budget, torque on; return '' or the refusal.

        A servo whose fault lasts (too hot, a bad supply, an error that a restored Torque
        Limit does not clear) is left given up with torque off, and why is returned. A latched
        error that REBOOT clears (2.0) is rebooted; supervision re-arms the servo once it
        answers. The budget is renewed only once the bus work has succeeded: a bus error
        (:class:`ServoError`, :class:`~.transaction.PortLost`) leaves the servo as it was.
        """
        lasting = self.lasting_fault(servo)
        if lasting:
            return self._still_faulted(servo, lasting, when)
        if self.codec.recovers_by_reboot and self.codec.shut_down(self.bus, servo):
            self.bus.reboot(servo)  # supervision re-arms it once it answers
            servo.health.operator_reset(now, reboot=True)
            self._report('warn', f'{servo.label}: hardware error {when}; rebooting it')
            return ''
        self.arm(servo)
        if self.codec.shut_down(self.bus, servo):  # the error came back at once
            fault = self.codec.hardware_fault(servo) or 'a hardware error'
            return self._still_faulted(servo, f'{fault} still set with torque on: wait for '
                                              f'its cause to clear', when)
        servo.health.operator_reset(now)
        return ''

    def _still_faulted(self, servo: ServoStatus, lasting: str, when: str) -> str:
        servo.health.still_faulted(lasting)
        self._leave_safe(servo, f'{servo.label}: still faulted {when} ({lasting}); left with '
                                f'torque off ({UNTIL_RESET})')
        return lasting

    # --- supervision -------------------------------------------------------------------

    def supervise(self, servo: ServoStatus, now: float, torque_wanted: bool) -> None:
        """Advance one servo's fault handling after a state read."""
        health = servo.health
        if health.state == RECOVERING:
            self._continue_reboot(servo, now, torque_wanted)
            return
        if not servo.answered:
            return
        if health.state == GIVEN_UP:
            if servo.torque_enabled:  # something else turned it on: it stays off
                self._leave_safe(servo, f'{servo.label}: torque found on while given up; '
                                        f'torque off again ({UNTIL_RESET})')
            return
        fault = self._fault_of(servo, torque_wanted)
        if not fault or (not torque_wanted and not servo.hardware_error):
            return
        if fault == BUS_SILENCE:
            health.bus_silence(now)
            self._report('warn', f'{servo.label}: bus watchdog tripped (trip '
                                 f'{health.bus_watchdog_trips}: no packet for '
                                 f'{self.codec.config.bus_watchdog_s:g} s, the driver stalled '
                                 f'or the bus dropped out); clearing it, goal at the present '
                                 f'position')
            self._restore_or_report(servo, torque_wanted, 'clearing the bus watchdog failed',
                                    trip=True)
            return
        if not health.fault(fault, now):
            self._leave_safe(servo, f'{servo.label}: {fault}; left with torque off '
                                    f'({health.given_up_reason}; {UNTIL_RESET})')
            return
        self._report('warn', f'{servo.label}: {fault}; recovering (attempt {health.attempts} '
                             f'of {health.policy.max_attempts})')
        if self.codec.recovers_by_reboot and servo.hardware_error:
            self.bus.reboot(servo)
            health.begin_recovery(now)
        else:
            self._restore_or_report(servo, torque_wanted, 'recovery attempt failed')

    def _fault_of(self, servo: ServoStatus, torque_wanted: bool) -> str:
        """Return what is wrong with an answering servo ('' if nothing)."""
        fault = self.codec.hardware_fault(servo)
        if fault:
            return fault
        if servo.bus_watchdog_tripped:
            return BUS_SILENCE
        if torque_wanted and not servo.torque_enabled:
            return 'torque lost'
        return ''

    def _continue_reboot(self, servo: ServoStatus, now: float, torque_wanted: bool) -> None:
        if not self.bus.answers(servo):
            if servo.health.boot_overdue(now) and servo.health.boot_timed_out():
                self._leave_safe(servo, f'{servo.label}: did not come back after a reboot; '
                                        f'left with torque off ({UNTIL_RESET})')
            return
        if not self._restore_or_report(servo, torque_wanted, 'restore after reboot failed'):
            servo.health.recovery_failed()

    def _restore(self, servo: ServoStatus, torque_wanted: bool, trip: bool = False) -> None:
        """Put the settings back, re-seed the goal at the present position, torque on.

        ``trip``: clearing a tripped Bus Watchdog, which is not a recovery (none is counted).
        """
        self.codec.setup_ram(self.bus, servo, remap=self.codec.needs_remap(self.bus, servo))
        servo.bus_watchdog_tripped = False
        if torque_wanted:
            self.arm(servo)
        held = 'holding at the present position' if torque_wanted else 'torque off'
        if trip:
            self._report('info', f'{servo.label}: bus watchdog cleared (trip '
                                 f'{servo.bus_watchdog_trips}); {held}')
            return
        servo.health.recovered()
        self._report('info', f'{servo.label}: recovered (recovery {servo.recoveries}); {held}')

    def _leave_safe(self, servo: ServoStatus, message: str) -> None:
        """Torque off a servo the supervisor has given up, and report it."""
        self.bus.write(servo, 'torque_enable', 0, check=False)
        servo.torque_enabled = False
        self._report('error', message)

    def _restore_or_report(self, servo: ServoStatus, torque_wanted: bool, failed: str,
                           trip: bool = False) -> bool:
        """Restore; a servo refusing it is reported as ``failed`` (the next cycle sees it)."""
        try:
            self._restore(servo, torque_wanted, trip)
        except ServoError as error:
            self._report('warn', f'{servo.label}: {failed}: {error}')
            return False
        return True
