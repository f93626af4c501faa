"""The actuator bank: the driver for the servos (MX-28, or XM430-W350) that wind the cables.

:class:`ActuatorBank` owns one bus and the servos on it, one per joint. It is a thin facade
over the layers that do the work:

- :mod:`.bank_config`: :class:`BankConfig`, validated from parameters;
- :mod:`.transaction`: :class:`~.transaction.ServoBus`, every SDK transaction under one lock,
  with the retry and the typed errors (:class:`BusError`, :class:`PortLost`,
  :class:`ServoError`);
- :mod:`.codec`: what differs between Protocol 2.0 (indirect-address sync read with
  register 70, the Bus Watchdog) and 1.0 (a read per servo, by the control table's names),
  one codec chosen at construction;
- :mod:`.recovery` and :mod:`.supervisor`: fault handling, the recovery policy and its
  safety rules (a servo given up stays torque-off until an operator resets it; a tripped
  Bus Watchdog spends no budget).

The bank's own work: :meth:`~ActuatorBank.open` / :meth:`~ActuatorBank.configure` (ping
every id, check the model number against the configured model's - 30 for the MX(2.0)
firmware, 29 for the legacy one, 1020 for the XM430-W350 - report the firmware, and write the
settings; EEPROM only where it differs, and only with torque off; then audit each servo,
:mod:`.audit`, and refuse one whose settings make the loop unsafe, torque off; a servo found
with torque on while none is wanted is turned off);
:meth:`~ActuatorBank.enable_torque` (goals seeded at the present position, then torque on;
off is a broadcast write followed by a confirmed write per servo);
:meth:`~ActuatorBank.command` (joint-equivalent radians -> clamped goal ticks -> one sync
write); :meth:`~ActuatorBank.read_state` (one state read per cycle, NaN for a servo that
does not answer, then supervision); :meth:`~ActuatorBank.reconnect` after a
:class:`PortLost` (torque back on every servo that was driven, only for an active bank, never
on one given up).

What the software wants follows the node's lifecycle: :attr:`~ActuatorBank.torque_wanted`
is set by an activation that succeeds and cleared by a deactivation, a failed activation, a
command-watchdog torque off and a close, whether or not the bus could be reached; only a
bank that wants torque ever turns it on.

The bank never jumps. After every stop, each servo's goal is seeded at its present position
(:meth:`~spot_gripper.dynamixel.status.ServoStatus.seed_goal`: activation, a reconnect, a
recovery, a Bus Watchdog cleared, an operator's reset, the command watchdog's or a second
commander's hold, a stall of the node's cycle) and then moves towards the commands at most
``catch_up_rate`` (joint-equivalent rad/s: each command moves it the rate times the time
since the one before, the first :data:`CATCH_UP_STEP_S` of it), until it meets them; then
commands pass as they are (the controller limits their rate). A servo whose goal has not
been commanded for more than :data:`STOP_GAP_S` (the commands or the bank stalled) catches up
again from the goal in force, so no command queued behind a stall becomes a jump.

Time is an argument (``now``, seconds on a monotonic clock); the driver never sleeps. The
node calls the bank from its executor thread only.
"""

from collections.abc import Callable, Mapping
import functools
import math

import dynamixel_sdk as sdk

from spot_gripper.dynamixel import audit
from spot_gripper.dynamixel.bank_config import (
    BAUD_RATES,
    OPERATING_MODE_NAMES,
    BankConfig,
    JointConfig,
)
from spot_gripper.dynamixel.codec import STATE_LAYOUT2, codec_for
from spot_gripper.dynamixel.control_table import RAD_PER_TICK
from spot_gripper.dynamixel.port import BusPort
from spot_gripper.dynamixel.recovery import UNTIL_RESET, ServoRecovery
from spot_gripper.dynamixel.status import BankState, CommandResult, Event, ServoStatus
from spot_gripper.dynamixel.supervisor import (
    BUS_SILENCE,
    GIVEN_UP,
    OK,
    RECOVERING,
    RecoveryPolicy,
    ServoSupervisor,
)
from spot_gripper.dynamixel.transaction import (
    PING_ATTEMPTS,
    TRANSACTION_ATTEMPTS,
    BankError,
    BusError,
    PortLost,
    ServoBus,
    ServoError,
    wire_safe_goal,
)

__all__ = [
    'BAUD_RATES', 'BUS_SILENCE', 'CATCH_UP_STEP_S', 'GIVEN_UP', 'OK', 'OPERATING_MODE_NAMES',
    'PING_ATTEMPTS', 'RECOVERING', 'STATE_LAYOUT2', 'STOP_GAP_S', 'TRANSACTION_ATTEMPTS',
    'UNTIL_RESET', 'ActuatorBank', 'BankConfig', 'BankError', 'BankState', 'BusError',
    'CommandResult', 'Event', 'JointConfig', 'PortLost', 'RecoveryPolicy', 'ServoError',
    'ServoStatus', 'ServoSupervisor', 'wire_safe_goal',
]

# A catching-up goal moves at most catch_up_rate x the time since its goal before, and the
# first goal after a stop this much of it (a command at 50 Hz, about the servos' own 30 ms
# response); commands at a lower rate move further each, never faster than the rate.
CATCH_UP_STEP_S = 0.02
# A servo goal not commanded for longer than this has stopped: it catches up again.
STOP_GAP_S = 0.1


class ActuatorBank:
    """The servos of the actuator bank on one bus.

    Parameters
    ----------
    config
        From :meth:`BankConfig.from_parameters`.
    port_factory
        Builds the port (default :class:`BusPort` with the configured latency timer).

    """

    def __init__(self, config: BankConfig,
                 port_factory: Callable[[str], sdk.PortHandler] | None = None) -> None:
        self.config = config
        self.protocol = config.protocol_version
        self.codec = codec_for(config)
        self.table = self.codec.table
        self.bus = ServoBus(config.port, config.baud_rate, self.codec, port_factory or
                            functools.partial(BusPort, latency_timer_ms=config.latency_timer_ms),
                            self._event)
        self._lock = self.bus.lock
        self.recovery = ServoRecovery(self.bus, self.codec, self._event)
        self.servos = [ServoStatus(j.name, j.servo_id, ServoSupervisor(config.recovery),
                                   transmission=j.transmission) for j in config.joints]
        self._by_joint = {s.joint: s for s in self.servos}
        self.torque_wanted = False
        self.torque_off_pending = False  # a torque off has not reached every servo yet
        self.catch_up_rate_rad_s = config.catch_up_rate_rad_s  # a run-time set changes it
        self.events: list[Event] = []
        # the last configure's audit: joint -> the checks that were not ok (warn or unsafe)
        self.audit_findings: dict[str, list[audit.Check]] = {}
        self.sync_writes = 0
        self.state_reads = 0
        self.reconnects = 0

    @property
    def connected(self) -> bool:
        """Whether the port is open and in use."""
        return self.bus.connected

    @property
    def port_losses(self) -> int:
        """How often the port went away."""
        return self.bus.port_losses

    @property
    def bus_crc_errors(self) -> int:
        """Corrupt replies no servo could be blamed for."""
        return self.bus.bus_crc_errors

    # --- events ------------------------------------------------------------------------

    def _event(self, level: str, message: str) -> None:
        self.events.append(Event(level, message))

    def drain_events(self) -> list[Event]:
        """Return and forget the events since the last call."""
        events, self.events = self.events, []
        return events

    # --- open / configure / close ------------------------------------------------------

    def open(self) -> None:
        """Open the port at the configured baud rate; raise :class:`BusError` if impossible."""
        self.bus.open()

    def configure(self) -> list[str]:
        """Ping and check every servo, apply the configured settings, then audit each.

        Returns one line per servo (model, firmware). Raises :class:`ServoError` naming every
        missing or wrong servo, and every unsafe register and its value the audit finds
        (torque is then off on every servo and none is wanted: software never re-energises
        what it declared unsafe), :class:`PortLost` if the port goes away. The findings
        (unsafe and warnings) stay in :attr:`audit_findings`.
        """
        with self._lock:
            problems = []
            for servo in self.servos:
                try:
                    self._identify(servo)
                except ServoError as error:
                    problems.append(str(error))
            if problems:
                raise ServoError('; '.join(problems))
            lines = []
            for servo in self.servos:
                self._setup(servo)
                lines.append(f'{servo.label}: {self.codec.model.name} model '
                             f'{servo.model_number}, firmware {servo.firmware}, Protocol '
                             f'{self.protocol}')
            self._audit()
            if not self.torque_wanted:
                self._torque_off_where_on()
            return lines

    def _audit(self) -> None:
        """Audit every servo's settings as written; refuse (torque off) any that is unsafe."""
        self.audit_findings = {}
        problems = []
        for joint, servo in zip(self.config.joints, self.servos, strict=True):
            expected = audit.expectation_for(self.config, joint, self.codec.shutdown_mask)
            values = self.bus.read_registers(
                servo, audit.registers_read(self.codec.model, conditions=False))
            found = audit.findings(audit.audit(values, expected, conditions=False))
            self.audit_findings[joint.name] = found
            for check in found:
                level = 'error' if check.severity == audit.UNSAFE else 'warn'
                self._event(level, f'{servo.label}: {check.text}')
            problems += [f'{servo.label}: {check.text}' for check in audit.unsafe(found)]
        if problems:
            self.torque_wanted = False
            self._torque_off_where_on()
            raise ServoError('unsafe servo settings, refused (torque off; spot-gripper '
                             'servo-audit --fix writes them): ' + '; '.join(problems))

    def _torque_off_where_on(self) -> None:
        """Turn off every servo found with torque on (none is wanted: a bank left inactive)."""
        for servo in self.servos:
            if self.bus.read(servo, 'torque_enable'):
                self._event('warn', f'{servo.label}: torque found on with none wanted; '
                                    f'torque off')
                self.bus.write(servo, 'torque_enable', 0)
            servo.torque_enabled = False
        self.torque_off_pending = False

    def _identify(self, servo: ServoStatus) -> None:
        model = self.bus.model_number(servo)
        expected = self.codec.model
        if model != expected.model_number:
            raise ServoError(f'{servo.label}: model number {model}, expected '
                             f'{expected.model_number} ({expected.name}, Protocol '
                             f'{expected.protocol})')
        servo.model_number = model
        servo.firmware = self.bus.read(servo, 'firmware_version')

    def _setup(self, servo: ServoStatus) -> None:
        """Apply EEPROM (only what differs, torque off first) and RAM settings."""
        wanted = self.codec.eeprom_settings(servo)
        changes = {name: value for name, value in wanted.items()
                   if self.bus.read(servo, name) != value}
        remap = self.codec.needs_remap(self.bus, servo)
        if (changes or remap) and self.bus.read(servo, 'torque_enable'):
            self._event('warn', f'{servo.label}: torque off to write its settings')
            self.bus.write(servo, 'torque_enable', 0)
        for name, value in changes.items():
            self.bus.write(servo, name, value)
            self._event('info', f'{servo.label}: {name} set to {value}')
        self.codec.setup_ram(self.bus, servo, remap=remap)

    def close(self) -> None:
        """Torque off (best effort) and close the port; safe to call more than once."""
        with self._lock:
            if self.bus.connected:
                try:
                    self.enable_torque(False)
                except BankError as error:
                    self._event('error', f'torque off before closing failed: {error}')
            self.bus.close()
            self.torque_wanted = False

    # --- torque ------------------------------------------------------------------------

    def enable_torque(self, on: bool, now: float | None = None) -> list[str]:
        """Torque on at activation (an operator action) or off.

        On: every servo gets a fresh recovery budget and is re-armed (goal seeded at the
        present position, then torque on), a servo given up included; one with a latched
        hardware error is rebooted first (2.0) and re-armed once it answers; one whose fault
        lasts (still too hot, a bad supply) is left given up with torque off and the reason.
        Returns the servos so left. Raises :class:`ServoError` if a servo refuses, and
        :class:`PortLost` if the port is gone; either way nothing is wanted afterwards (the
        caller turns torque off). To turn torque back on without re-arming what was given up
        (after a command-watchdog torque off), use :meth:`resume_torque`.
        Off: nothing is wanted from here on, then a broadcast write and a confirmed write per
        servo; returns the servos that did not confirm (never raises for a servo). With the
        port gone it raises :class:`PortLost`: :attr:`torque_off_pending` stays True until the
        port returns and :meth:`configure` turns off what it finds on (none is wanted).
        """
        with self._lock:
            if on:
                self.torque_wanted = True
                left_off = []
                try:
                    for servo in self.servos:
                        if self.recovery.operator_rearm(
                                servo, -math.inf if now is None else now, 'at activation'):
                            left_off.append(servo.label)
                except BankError:
                    self.torque_wanted = False
                    raise
                self.torque_off_pending = False
                return left_off
            self.torque_wanted = False
            self.torque_off_pending = True
            self.bus.broadcast_write('torque_enable', 0)
            unconfirmed = []
            for servo in self.servos:
                if not self.bus.write(servo, 'torque_enable', 0, check=False) and \
                        not self.bus.write(servo, 'torque_enable', 0, check=False):
                    unconfirmed.append(servo.label)
                else:
                    servo.torque_enabled = False
            if unconfirmed:
                self._event('error', f'torque off not confirmed by {", ".join(unconfirmed)}')
            self.torque_off_pending = bool(unconfirmed)
            return unconfirmed

    def resume_torque(self) -> list[str]:
        """Torque back on for the servos still driven; return the ones left off.

        Not an operator action: a servo given up stays torque-off, a recovery under way
        continues, and no recovery budget changes. A driven servo found with a latched
        hardware error is left for supervision (the next :meth:`read_state` counts the fault
        against its budget). Used, for an active bank only, after a command-watchdog torque
        off and after a reconnect.
        """
        with self._lock:
            self.torque_wanted = True
            left_off = []
            for servo in self.servos:
                if servo.state != OK or self.codec.shut_down(self.bus, servo):
                    left_off.append(servo.label)
                    continue
                self.recovery.arm(servo)
            return left_off

    def reset_servo(self, joint: str, now: float) -> str:
        """Operator reset of a servo given up: a fresh budget, and re-armed if torque is wanted.

        The servo's fault conditions are read from it first: while one lasts (temperature at
        or over its limit, the supply outside the voltage limits, an error that comes back
        with torque on) the reset is refused, saying which and what to wait for, and the
        servo stays given up with torque off. A latched hardware error (2.0) is rebooted
        first; supervision re-arms the servo once it answers. Returns what was done. Raises
        :class:`ServoError` for an unknown joint, a servo that is not given up, one still
        faulted or one that does not answer, :class:`PortLost` if the port is gone; a reset
        that raises changes nothing.
        """
        with self._lock:
            servo = self._by_joint.get(joint)
            if servo is None:
                raise ServoError(f'no joint {joint!r} in this bank '
                                 f'({", ".join(self._by_joint)})')
            if servo.state != GIVEN_UP:
                raise ServoError(f'{servo.label} is not given up (state {servo.state}): '
                                 f'nothing to reset')
            if not self.torque_wanted:
                lasting = self.recovery.lasting_fault(servo)
                if lasting:
                    servo.health.still_faulted(lasting)
                    raise ServoError(f'{servo.label} is still faulted: {lasting}; not reset, '
                                     f'torque stays off')
                servo.health.operator_reset(now)
                self._event('info', f'{servo.label}: reset by the operator; torque on '
                                    f'at the next activation')
                return 'reset; the bank is inactive: torque on at activation'
            lasting = self.recovery.operator_rearm(servo, now, 'at its reset')
            if lasting:
                raise ServoError(f'{servo.label} is still faulted: {lasting}; not reset, '
                                 f'torque stays off')
            self._event('info', f'{servo.label}: reset by the operator')
            if servo.state == RECOVERING:
                return 'reset; rebooting it, torque on once it answers'
            return 'reset; torque on'

    # --- commands ----------------------------------------------------------------------

    def command(self, positions: Mapping[str, float], now: float) -> CommandResult:
        """Set goals from joint-equivalent angles (rad) and send one sync write for all.

        ``now`` is the steady time (s). Each goal is clamped to the joint's range; a servo
        catching up after a stop moves at most ``catch_up_rate`` towards it (see the module
        docstring). Joints not in ``positions`` keep their goal; unknown names and non-finite
        values are ignored (and reported in the result). Servos being recovered or left
        failed get no goal; nothing changes and nothing is sent while torque is not wanted.
        """
        driving = self.torque_wanted and self.bus.connected
        saturated, unknown, invalid = [], [], []
        for name, angle in positions.items():
            servo = self._by_joint.get(name)
            if servo is None:
                unknown.append(name)
                continue
            if not math.isfinite(angle):
                invalid.append(name)
                continue
            ticks, clipped = servo.require_transmission().command_ticks(angle)
            if clipped:
                servo.saturated_commands += 1
                saturated.append(name)
            if driving and servo.state == OK and servo.goal_ticks is not None:
                servo.goal_ticks = self._towards(servo, ticks, now)
        written = self._send_goals() if driving else 0
        return CommandResult(written, tuple(saturated), tuple(unknown), tuple(invalid))

    def _towards(self, servo: ServoStatus, target: int, now: float) -> int:
        """Return the next goal of ``servo`` for a commanded ``target`` (ticks) at ``now``."""
        last, servo.goal_set_s = servo.goal_set_s, now
        if last is not None and now - last > STOP_GAP_S:
            servo.catching_up = True  # no goal for a while: start again from the one in force
            last = None
        if not servo.catching_up:
            servo.goal_exact = float(target)
            return target
        step_s = CATCH_UP_STEP_S if last is None else max(now - last, 0.0)
        ticks_per_rad = abs(servo.require_transmission().ratio) / RAD_PER_TICK
        step = self.catch_up_rate_rad_s * ticks_per_rad * step_s
        gap = target - servo.goal_exact
        if abs(gap) <= step:
            servo.catching_up = False
            servo.goal_exact = float(target)
            return target
        servo.goal_exact += math.copysign(step, gap)
        return int(round(servo.goal_exact))

    def hold(self) -> int:
        """Seed every goal at the last measured position and send it (a stop: watchdog, stall).

        From there the goals catch up with the commands at ``catch_up_rate``.
        """
        for servo in self.servos:
            if math.isfinite(servo.position_ticks):
                servo.seed_goal(servo.require_transmission().clamp_ticks(servo.position_ticks))
        return self._send_goals()

    def _send_goals(self) -> int:
        if not self.torque_wanted or not self.bus.connected:
            return 0
        size = self.table['goal_position'].size
        with self._lock:
            goals = {}
            for servo in self.servos:
                if servo.state == OK and servo.goal_ticks is not None:
                    servo.goal_ticks = wire_safe_goal(servo.goal_ticks, size)
                    goals[servo.servo_id] = servo.goal_ticks
            if not goals:
                return 0
            self.bus.sync_write('goal_position', goals)
            self.sync_writes += 1
            return len(goals)

    # --- state -------------------------------------------------------------------------

    def read_state(self, now: float) -> BankState:
        """Read every servo once, advance fault handling; return the joint-space state.

        Raises :class:`PortLost` if the port went away.
        """
        with self._lock:
            for servo in self.servos:
                servo.answered = False
            wanted = [servo for servo in self.servos if servo.state != RECOVERING]
            replies = self.codec.fetch_states(self.bus, wanted) if wanted else {}
            for servo in wanted:
                reply = replies.get(servo.servo_id)
                if reply is None:
                    if servo.no_answer() == 5:
                        self._event('error', f'{servo.label} has not answered 5 reads in a row')
                    continue
                block, error = reply
                if self.codec.refused(error):
                    servo.status_errors += 1
                servo.record(self.codec.decode(block, error))
            self.state_reads += 1
            for servo in self.servos:
                self.recovery.supervise(servo, now, self.torque_wanted)
            return self._joint_state()

    def _joint_state(self) -> BankState:
        positions, velocities, efforts = [], [], []
        for servo in self.servos:
            transmission = servo.require_transmission()
            if servo.answered:
                positions.append(transmission.to_joint(servo.position_ticks))
                velocities.append(transmission.velocity_to_joint(servo.velocity_rad_s))
                # load in the joint's sense: a reversed winding flips its sign too
                efforts.append(math.copysign(1.0, transmission.ratio) * servo.load_fraction)
            else:
                positions.append(math.nan)
                velocities.append(math.nan)
                efforts.append(math.nan)
        return BankState(tuple(s.joint for s in self.servos), tuple(positions),
                         tuple(velocities), tuple(efforts))

    # --- reconnecting ------------------------------------------------------------------

    def reconnect(self, active: bool) -> list[str]:
        """Reopen the port and check the servos again; torque back on if it is wanted.

        ``active``: whether the node is in its active state; only an active bank that still
        wants torque turns it back on (a bank that is not active wants none from here on, and
        :meth:`configure` turns off whatever it finds on). Not an operator action (see
        :meth:`resume_torque`): a servo given up stays torque-off and no recovery budget is
        restored. Raises :class:`BusError` / :class:`ServoError` while the bus is not back.
        """
        with self._lock:
            if not active:
                self.torque_wanted = False
            wanted = self.torque_wanted
            self.open()
            try:
                lines = self.configure()
                if wanted:
                    left_off = self.resume_torque()
                    if left_off:
                        self._event('warn', f'torque left off after the reconnect: '
                                            f'{", ".join(left_off)}')
            except BankError:
                self.bus.drop()
                raise
            self.reconnects += 1
            self._event('info', f'port {self.config.port} back; servos checked')
            return lines
