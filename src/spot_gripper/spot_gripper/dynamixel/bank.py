"""The MX-28 actuator bank: the driver for the servos that wind the gripper's cables.

:class:`ActuatorBank` owns one bus (a :class:`~spot_gripper.dynamixel.port.BusPort` of
dynamixel-sdk) and the servos on it, one per joint:

- :meth:`~ActuatorBank.open` / :meth:`~ActuatorBank.configure`: open the port, ping every id,
  check the model number (30 for the MX(2.0) firmware, 29 for the legacy one), report the
  firmware, and set return delay, operating mode, position limits, shutdown conditions,
  profile and bus watchdog as configured. EEPROM is written only where it differs, and only
  with torque off.
- :meth:`~ActuatorBank.enable_torque`: seed each goal at the present position, then torque on
  (no jump); off is a broadcast write followed by a confirmed write per servo.
- :meth:`~ActuatorBank.command`: joint-equivalent radians -> clamped goal ticks -> one sync
  write for all servos.
- :meth:`~ActuatorBank.read_state`: one sync read per cycle (2.0: position, velocity, load,
  voltage, temperature, torque, bus watchdog and the Hardware Error Status register, mapped
  together through indirect addresses because the SDK's group read drops the error byte);
  Protocol 1.0 has no sync read and the SDK's bulk read is broken there, so it reads per servo.
  A servo that does not answer gives NaN, never a stale value.
- Faults, per :class:`~spot_gripper.dynamixel.supervisor.RecoveryPolicy` and decided by
  one :class:`~spot_gripper.dynamixel.supervisor.ServoSupervisor` per servo: a hardware error
  (or lost torque) is reported and either recovered (2.0: REBOOT,
  wait until it answers, restore the RAM settings, re-seed the goal at the present position,
  torque on; 1.0: restore Torque Limit, which clears the alarm) at most ``max_attempts``
  times within ``reset_after_s``, or the servo is given up: left with torque off until an
  operator action (:meth:`~ActuatorBank.reset_servo`, or :meth:`~ActuatorBank.enable_torque`
  at activation). Timeouts and CRC errors are counted per servo; a port that vanishes raises
  :class:`PortLost`, and :meth:`~ActuatorBank.reconnect` brings the bank back, and with it
  torque on every servo that was driven, never on one given up.
- Bus Watchdog (2.0 only, ``bus_watchdog``): armed at torque on, so the servos stop by
  themselves a few cycles after the driver stops talking (a killed process, an unplugged
  adapter); cleared at configure and before re-arming a tripped servo. A trip seen while the
  bank runs (it stalled longer than the period) is reported and cleared with the goal at the
  present position; it spends no recovery budget, since the servo is not at fault.

Time is an argument (``now``, seconds on a monotonic clock); the driver never sleeps. The
SDK's ``PortHandler`` is not thread safe: every bus transaction here holds one lock, and the
node calls the bank from its executor thread only.
"""

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
import functools
import inspect
import math
import termios
import threading

import dynamixel_sdk as sdk
import serial

from spot_gripper.config import ConfigError, flatten, reject_unknown, require
from spot_gripper.dynamixel import control_table as ct
from spot_gripper.dynamixel.port import BusPort
from spot_gripper.dynamixel.supervisor import (
    BUS_SILENCE,
    GIVEN_UP,
    OK,
    RECOVERING,
    RecoveryPolicy,
    ServoSupervisor,
)
from spot_gripper.dynamixel.transmission import Transmission
from spot_gripper.dynamixel.watchdog import WATCHDOG_ACTIONS
from spot_gripper.joints import GRIPPER_JOINTS

# Baud rates both the SDK's PortHandler and the MX-28 accept (4.5 Mbps: the SDK refuses it).
BAUD_RATES = {
    ct.PROTOCOL_2: (9600, 57600, 115200, 1_000_000, 2_000_000, 3_000_000, 4_000_000),
    ct.PROTOCOL_1: (9600, 19200, 57600, 115200, 500_000, 1_000_000),
}
PING_ATTEMPTS = 3  # at configure: a servo must miss three pings to count as missing
TRANSACTION_ATTEMPTS = 2  # a single-register read/write is repeated once after a lost reply
_RETRY_RESULTS = (sdk.COMM_RX_TIMEOUT, sdk.COMM_RX_CORRUPT)
OPERATING_MODE_NAMES = ('position', 'extended_position')

# The 2.0 state block, mapped into Indirect Data 1.. in this order (16 bytes).
STATE_LAYOUT2: tuple[str, ...] = (
    'hardware_error_status', 'torque_enable', 'bus_watchdog', 'present_load',
    'present_velocity', 'present_position', 'present_input_voltage', 'present_temperature',
)
# The 1.0 per-servo read: Torque Enable (24) ... Present Temperature (43), 20 bytes.
STATE_START1 = 24
STATE_LENGTH1 = 20

_PORT_ERRORS = (serial.SerialException, OSError, termios.error)
UNTIL_RESET = 'until an operator resets it'


class BankError(RuntimeError):
    """Base of the actuator bank's errors."""


class BusError(BankError):
    """The port cannot be opened or used."""


class PortLost(BusError):  # noqa: N818 - it names the event, like ConnectionRefused
    """The port went away while in use (adapter unplugged, emulator stopped)."""


class ServoError(BankError):
    """A servo is missing, is not an MX-28 of the expected firmware, or refused a setting."""


# --- configuration ----------------------------------------------------------------------

@dataclass(frozen=True)
class JointConfig:
    """One joint's servo and transmission."""

    name: str
    servo_id: int
    transmission: Transmission


@dataclass(frozen=True)
class BankConfig:
    """Everything the bank needs; build it with :meth:`from_parameters`."""

    port: str
    joints: tuple[JointConfig, ...]
    baud_rate: int = 1_000_000
    protocol_version: float = ct.PROTOCOL_2
    operating_mode: str = 'position'
    return_delay_us: int = 0
    profile_velocity: float = 0.0
    profile_acceleration: float = 0.0
    bus_watchdog_s: float = 0.0
    latency_timer_ms: float = 16.0
    shutdown_on_overload: bool = True
    command_timeout_s: float = 0.5
    watchdog_action: str = 'hold'
    recovery: RecoveryPolicy = field(default_factory=RecoveryPolicy)

    # parameter name -> (kind, default); per-joint keys are '<joint>.<key>'
    PARAMETERS = {
        'port': (str, None),
        'baud_rate': (int, 1_000_000),
        'protocol_version': (float, 2.0),
        'joints': (list, list(GRIPPER_JOINTS)),
        'operating_mode': (str, 'position'),
        'return_delay_us': (int, 0),
        'profile_velocity': (float, 0.0),
        'profile_acceleration': (float, 0.0),
        'bus_watchdog': (float, 0.0),
        'latency_timer_ms': (float, 16.0),
        'shutdown_on_overload': (bool, True),
        'command_timeout': (float, 0.5),
        'watchdog_action': (str, 'hold'),
        'recovery.action': (str, 'reboot'),
        'recovery.max_attempts': (int, 3),
        'recovery.reset_after': (float, 60.0),
        'recovery.boot_timeout': (float, 0.5),
    }
    JOINT_PARAMETERS = {
        'id': (int, None),
        'ratio': (float, 1.0),
        'zero': (int, 2048),
        'min': (float, -math.pi / 2),
        'max': (float, math.pi / 2),
    }

    @classmethod
    def from_parameters(cls, params: Mapping, ignore: Sequence[str] = (),
                        where: str = '') -> 'BankConfig':
        """Validate parameters (nested or dotted, as in ``config/actuator_bank.yaml``).

        ``ignore`` names keys that belong to someone else (the node's own); every other
        unknown key is an error naming it. Raises :class:`ConfigError`.
        """
        flat = flatten(params)
        values = {}
        for key, (kind, default) in cls.PARAMETERS.items():
            if key in flat:
                values[key] = require(flat, key, kind, where)
            elif default is None:
                raise ConfigError(f'missing key {_name(where, key)!r}')
            else:
                values[key] = default
        joints = values['joints']
        if not joints or not all(isinstance(j, str) for j in joints) \
                or len(set(joints)) != len(joints):
            raise ConfigError(f'{_name(where, "joints")!r} must be a non-empty list of '
                              f'distinct joint names, got {joints!r}')
        allowed = set(cls.PARAMETERS) | set(ignore)
        allowed |= {f'{j}.{k}' for j in joints for k in cls.JOINT_PARAMETERS}
        reject_unknown(flat, allowed, where)
        protocol = _checked(lambda: ct.check_protocol(values['protocol_version']),
                            where, 'protocol_version')
        baud = values['baud_rate']
        if baud not in BAUD_RATES[protocol]:
            raise ConfigError(f'{_name(where, "baud_rate")!r} = {baud} is not usable with '
                              f'Protocol {protocol}; choose one of {BAUD_RATES[protocol]}')
        mode = values['operating_mode']
        if mode not in OPERATING_MODE_NAMES:
            raise ConfigError(f'{_name(where, "operating_mode")!r} must be one of '
                              f'{OPERATING_MODE_NAMES}, got {mode!r}')
        if protocol == ct.PROTOCOL_1 and mode != 'position':
            raise ConfigError(f'{_name(where, "operating_mode")!r}: the legacy firmware '
                              f'(Protocol 1.0) is driven in position (joint) mode only')
        tick_limits = (ct.POSITION_MODE_TICKS if mode == 'position'
                       else ct.EXTENDED_POSITION_TICKS)
        joint_configs = []
        ids = {}
        for joint in joints:
            jflat = {k: flat[f'{joint}.{k}'] for k in cls.JOINT_PARAMETERS
                     if f'{joint}.{k}' in flat}
            jwhere = _name(where, joint)
            jvalues = {}
            for key, (kind, default) in cls.JOINT_PARAMETERS.items():
                if key in jflat:
                    jvalues[key] = require(jflat, key, kind, jwhere)
                elif default is None:
                    raise ConfigError(f'missing key {_name(jwhere, key)!r}')
                else:
                    jvalues[key] = default
            servo_id = jvalues['id']
            if not 0 <= servo_id <= ct.MAX_ID:
                raise ConfigError(f'{_name(jwhere, "id")!r} must be in 0..{ct.MAX_ID}, '
                                  f'got {servo_id}')
            if servo_id in ids:
                raise ConfigError(f'{_name(jwhere, "id")!r} = {servo_id} is already used by '
                                  f'{ids[servo_id]!r}')
            ids[servo_id] = joint
            transmission = _checked(lambda jv=jvalues: Transmission(
                jv['ratio'], jv['zero'], jv['min'], jv['max'], tick_limits), jwhere, 'ratio')
            if not tick_limits[0] <= jvalues['zero'] <= tick_limits[1]:
                raise ConfigError(f'{_name(jwhere, "zero")!r} = {jvalues["zero"]} is outside '
                                  f'the servo range {tick_limits} in {mode} mode')
            for key in ('min', 'max'):
                ticks = transmission.to_ticks(jvalues[key])
                if not tick_limits[0] <= ticks <= tick_limits[1]:
                    raise ConfigError(
                        f'{_name(jwhere, key)!r} = {jvalues[key]} rad maps to {ticks:.0f} '
                        f'ticks, outside the servo range {tick_limits} in {mode} mode; '
                        f'change zero/ratio or use operating_mode extended_position')
            joint_configs.append(JointConfig(joint, servo_id, transmission))
        return_delay = values['return_delay_us']
        if not 0 <= return_delay <= 508 or return_delay % 2:
            raise ConfigError(f'{_name(where, "return_delay_us")!r} must be an even number '
                              f'of microseconds in 0..508, got {return_delay}')
        for key in ('profile_velocity', 'profile_acceleration', 'latency_timer_ms',
                    'command_timeout'):
            if not values[key] >= 0.0 or not math.isfinite(values[key]):
                raise ConfigError(f'{_name(where, key)!r} must be >= 0, got {values[key]}')
        watchdog = values['bus_watchdog']
        longest = ct.BUS_WATCHDOG_MAX_UNITS * ct.BUS_WATCHDOG_UNIT_S
        if not 0.0 <= watchdog <= longest + 1e-9:
            raise ConfigError(f'{_name(where, "bus_watchdog")!r} must be in 0..{longest:.2f} s '
                              f'(20 ms steps; 0 = off), got {watchdog}')
        if watchdog and protocol == ct.PROTOCOL_1:
            raise ConfigError(f'{_name(where, "bus_watchdog")!r}: the legacy firmware '
                              f'(Protocol 1.0) has no bus watchdog; set it to 0')
        if values['watchdog_action'] not in WATCHDOG_ACTIONS:
            raise ConfigError(f'{_name(where, "watchdog_action")!r} must be one of '
                              f'{WATCHDOG_ACTIONS}, got {values["watchdog_action"]!r}')
        if not values['port']:
            raise ConfigError(f'{_name(where, "port")!r} must name a serial device')
        recovery = RecoveryPolicy(values['recovery.action'], values['recovery.max_attempts'],
                                  values['recovery.reset_after'],
                                  values['recovery.boot_timeout'])
        return cls(
            port=values['port'], joints=tuple(joint_configs), baud_rate=baud,
            protocol_version=protocol, operating_mode=mode, return_delay_us=return_delay,
            profile_velocity=values['profile_velocity'],
            profile_acceleration=values['profile_acceleration'], bus_watchdog_s=watchdog,
            latency_timer_ms=values['latency_timer_ms'],
            shutdown_on_overload=values['shutdown_on_overload'],
            command_timeout_s=values['command_timeout'],
            watchdog_action=values['watchdog_action'], recovery=recovery)


def _name(where: str, key: str) -> str:
    return f'{where}.{key}' if where else key


def _checked(build: Callable, where: str, key: str):
    try:
        return build()
    except ConfigError:
        raise
    except ValueError as error:
        raise ConfigError(f'{_name(where, key)!r}: {error}') from error


# --- run-time state ---------------------------------------------------------------------

@dataclass
class ServoStatus:
    """What the bank knows about one servo; counters only grow.

    ``health`` holds the fault state (:class:`ServoSupervisor`); ``state``, ``faults``,
    ``recoveries``, ``attempts`` and ``last_fault`` read it.
    """

    joint: str
    servo_id: int
    health: ServoSupervisor = field(default_factory=lambda: ServoSupervisor(RecoveryPolicy()))
    model_number: int = 0
    firmware: int = 0
    position_ticks: float = math.nan
    velocity_rad_s: float = math.nan  # servo shaft
    load_fraction: float = math.nan
    voltage_v: float = math.nan
    temperature_c: float = math.nan
    hardware_error: int = 0
    torque_enabled: bool = False
    goal_ticks: int | None = None
    answered: bool = False
    timeouts: int = 0
    crc_errors: int = 0
    status_errors: int = 0
    consecutive_failures: int = 0
    saturated_commands: int = 0

    @property
    def state(self) -> str:
        """The fault state: ``ok``, ``recovering`` or ``given_up``."""
        return self.health.state

    @property
    def faults(self) -> int:
        """Faults seen."""
        return self.health.faults

    @property
    def recoveries(self) -> int:
        """Recoveries completed."""
        return self.health.recoveries

    @property
    def attempts(self) -> int:
        """Recoveries used from the current budget."""
        return self.health.attempts

    @property
    def bus_watchdog_trips(self) -> int:
        """Bus Watchdog trips seen (the bus went silent; not a servo fault)."""
        return self.health.bus_watchdog_trips

    @property
    def last_fault(self) -> str:
        """The last fault, in words."""
        return self.health.last_fault

    def error_names(self, protocol: float) -> list[str]:
        """Return the names of the hardware-error bits last read."""
        return ct.error_names(self.hardware_error, protocol)


@dataclass(frozen=True)
class BankState:
    """One cycle's measurement, in joint order; NaN where a servo did not answer.

    Positions in joint-equivalent rad, velocities in joint-equivalent rad/s, efforts the
    servo load as a fraction of its maximum, signed in the joint's sense (a negative ratio
    flips it, as it flips position and velocity).
    """

    names: tuple[str, ...]
    positions: tuple[float, ...]
    velocities: tuple[float, ...]
    efforts: tuple[float, ...]


@dataclass(frozen=True)
class CommandResult:
    """What a command did."""

    written: int
    saturated: tuple[str, ...] = ()
    unknown: tuple[str, ...] = ()
    invalid: tuple[str, ...] = ()


@dataclass(frozen=True)
class Event:
    """A state change worth a log line (``level``: ``info``, ``warn`` or ``error``)."""

    level: str
    message: str


class ActuatorBank:
    """The MX-28 servos of the actuator bank on one bus.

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
        self.table = ct.TABLES[self.protocol]
        self._port_factory = port_factory or functools.partial(
            BusPort, latency_timer_ms=config.latency_timer_ms)
        self._lock = threading.RLock()
        self.port: sdk.PortHandler | None = None
        self.packets = sdk.PacketHandler(self.protocol)
        self.servos = [ServoStatus(j.name, j.servo_id, ServoSupervisor(config.recovery))
                       for j in config.joints]
        self._by_joint = {s.joint: s for s in self.servos}
        self._joint = {j.name: j for j in config.joints}
        self.torque_wanted = False
        self.connected = False
        self.events: list[Event] = []
        self.bus_crc_errors = 0
        self.sync_writes = 0
        self.state_reads = 0
        self.reconnects = 0
        self.port_losses = 0
        self._watchdog_tripped: dict[int, bool] = {}
        parameters = inspect.signature(self.packets.rxPacket).parameters
        self._rx_takes_fast_option = len(parameters) >= 2

    # --- events ------------------------------------------------------------------------

    def _event(self, level: str, message: str) -> None:
        self.events.append(Event(level, message))

    def drain_events(self) -> list[Event]:
        """Return and forget the events since the last call."""
        events, self.events = self.events, []
        return events

    def _label(self, servo: ServoStatus) -> str:
        return f'{servo.joint} (id {servo.servo_id})'

    # --- low-level transactions --------------------------------------------------------

    def _io(self, call: Callable, *args):
        """Run one SDK transaction under the bus lock; a vanished port raises PortLost."""
        if self.port is None or not self.connected:
            raise PortLost(f'port {self.config.port} is not open')
        try:
            return call(self.port, *args)
        except _PORT_ERRORS as error:
            self._lose_port(error)
            raise PortLost(f'port {self.config.port} went away: {error}') from error

    def _lose_port(self, error: BaseException) -> None:
        self.connected = False
        self.port_losses += 1
        self._event('error', f'port {self.config.port} lost ({error}); will reconnect')
        if self.port is not None:
            _close_quietly(self.port)

    def _result_text(self, result: int, error: int) -> str:
        if result != sdk.COMM_SUCCESS:
            return self.packets.getTxRxResult(result)
        if self.protocol == ct.PROTOCOL_2:
            return ct.status_error_text(error)
        return ', '.join(ct.error_names(error, self.protocol)) or 'no error'

    def _count(self, servo: ServoStatus, result: int) -> None:
        if result == sdk.COMM_RX_TIMEOUT:
            servo.timeouts += 1
        elif result == sdk.COMM_RX_CORRUPT:
            servo.crc_errors += 1

    def _write(self, servo: ServoStatus, name: str, value: int, check: bool = True) -> bool:
        """Write one register and wait for the status; raise ServoError if refused."""
        register = self.table[name]
        raw = ct.to_unsigned(int(value), register.size) if register.signed else int(value)
        method = {1: self.packets.write1ByteTxRx, 2: self.packets.write2ByteTxRx,
                  4: self.packets.write4ByteTxRx}[register.size]
        for _ in range(TRANSACTION_ATTEMPTS):
            with self._lock:
                result, error = self._io(method, servo.servo_id, register.address, raw)
            self._count(servo, result)
            if result not in _RETRY_RESULTS:
                break
        refused = self._refused(error)
        if result != sdk.COMM_SUCCESS or refused:
            if check:
                raise ServoError(f'{self._label(servo)}: writing {name} = {value} failed: '
                                 f'{self._result_text(result, error)}')
            return False
        return True

    def _refused(self, error: int) -> bool:
        if self.protocol == ct.PROTOCOL_2:
            return bool(error & 0x7F)  # the alert bit alone is not a refusal
        return bool(error & ~ct.PROTOCOL1_HARDWARE_MASK & 0x7F)

    def _read(self, servo: ServoStatus, name: str) -> int:
        """Read one register (sign-extended); raise ServoError on failure."""
        register = self.table[name]
        method = {1: self.packets.read1ByteTxRx, 2: self.packets.read2ByteTxRx,
                  4: self.packets.read4ByteTxRx}[register.size]
        for _ in range(TRANSACTION_ATTEMPTS):
            with self._lock:
                value, result, error = self._io(method, servo.servo_id, register.address)
            self._count(servo, result)
            if result not in _RETRY_RESULTS:
                break
        if result != sdk.COMM_SUCCESS or self._refused(error):
            raise ServoError(f'{self._label(servo)}: reading {name} failed: '
                             f'{self._result_text(result, error)}')
        return ct.to_signed(value, register.size) if register.signed else value

    def _read_block(self, servo: ServoStatus, address: int, length: int) -> bytes:
        for _ in range(TRANSACTION_ATTEMPTS):
            with self._lock:
                data, result, error = self._io(self.packets.readTxRx, servo.servo_id, address,
                                               length)
            self._count(servo, result)
            if result not in _RETRY_RESULTS:
                break
        if result != sdk.COMM_SUCCESS or self._refused(error):
            raise ServoError(f'{self._label(servo)}: reading {length} bytes at {address} '
                             f'failed: {self._result_text(result, error)}')
        return bytes(data)

    # --- open / configure / close ------------------------------------------------------

    def open(self) -> None:
        """Open the port at the configured baud rate; raise :class:`BusError` if impossible."""
        with self._lock:
            if self.port is not None:
                _close_quietly(self.port)
            port = self._port_factory(self.config.port)
            try:
                opened = port.setBaudRate(self.config.baud_rate)
            except _PORT_ERRORS as error:
                raise BusError(f'cannot open {self.config.port}: {error}') from error
            if not opened:
                raise BusError(f'cannot open {self.config.port} at {self.config.baud_rate} '
                               f'baud (rate not supported by the port driver)')
            self.port = port
            self.connected = True

    def configure(self) -> list[str]:
        """Ping and check every servo, then apply the configured settings.

        Returns one line per servo (model, firmware). Raises :class:`ServoError` naming every
        missing or wrong servo, :class:`PortLost` if the port goes away.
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
                lines.append(f'{self._label(servo)}: MX-28 model {servo.model_number}, '
                             f'firmware {servo.firmware}, Protocol {self.protocol}')
            return lines

    def _identify(self, servo: ServoStatus) -> None:
        for _ in range(PING_ATTEMPTS):
            with self._lock:
                model, result, error = self._io(self.packets.ping, servo.servo_id)
            self._count(servo, result)
            if result == sdk.COMM_SUCCESS:
                break
        if result != sdk.COMM_SUCCESS:
            raise ServoError(f'{self._label(servo)} does not answer on {self.config.port} '
                             f'at {self.config.baud_rate} baud, Protocol {self.protocol}: '
                             f'{self._result_text(result, error)}')
        expected = ct.MODEL_NUMBER[self.protocol]
        if model != expected:
            raise ServoError(f'{self._label(servo)}: model number {model}, expected {expected} '
                             f'(MX-28, Protocol {self.protocol})')
        servo.model_number = model
        servo.firmware = self._read(servo, 'firmware_version')

    def _eeprom_settings(self, servo: ServoStatus) -> dict[str, int]:
        cfg = self.config
        low, high = self._joint[servo.joint].transmission.tick_range()
        settings = {'return_delay_time': cfg.return_delay_us // 2}
        shutdown_default = self.table['shutdown'].default
        overload = 1 << ct.OVERLOAD_BIT
        settings['shutdown'] = (shutdown_default | overload if cfg.shutdown_on_overload
                                else shutdown_default & ~overload)
        if self.protocol == ct.PROTOCOL_2:
            settings['operating_mode'] = ct.OPERATING_MODES[cfg.operating_mode]
            if cfg.operating_mode == 'position':
                settings['min_position_limit'] = low
                settings['max_position_limit'] = high
        else:
            settings['cw_angle_limit'] = low
            settings['ccw_angle_limit'] = high
            settings['status_return_level'] = 2
        return settings

    def _setup(self, servo: ServoStatus) -> None:
        """Apply EEPROM (only what differs, torque off first) and RAM settings."""
        wanted = self._eeprom_settings(servo)
        changes = {name: value for name, value in wanted.items()
                   if self._read(servo, name) != value}
        remap = self._needs_remap(servo)
        if (changes or remap) and self._read(servo, 'torque_enable'):
            self._event('warn', f'{self._label(servo)}: torque off to write its settings')
            self._write(servo, 'torque_enable', 0)
        for name, value in changes.items():
            self._write(servo, name, value)
            self._event('info', f'{self._label(servo)}: {name} set to {value}')
        self._setup_ram(servo, remap=remap)

    def _needs_remap(self, servo: ServoStatus) -> bool:
        """Return whether the indirect addresses (2.0) do not hold the state layout."""
        if self.protocol != ct.PROTOCOL_2:
            return False
        indirect = self._indirect_map()
        current = self._read_block(servo, ct.INDIRECT_ADDRESS_START, 2 * len(indirect))
        return [int.from_bytes(current[2 * i:2 * i + 2], 'little')
                for i in range(len(indirect))] != indirect

    def _indirect_map(self) -> list[int]:
        addresses = []
        for name in STATE_LAYOUT2:
            register = self.table[name]
            addresses.extend(register.address + k for k in range(register.size))
        return addresses

    def _setup_ram(self, servo: ServoStatus, remap: bool) -> None:
        """RAM settings: lost at every reboot, so also part of a recovery."""
        cfg = self.config
        if self.protocol == ct.PROTOCOL_2:
            self._write(servo, 'status_return_level', 2)
            if remap:
                for slot, address in enumerate(self._indirect_map()):
                    self._write(servo, f'indirect_address_{slot + 1}', address)
            self._write(servo, 'profile_acceleration',
                        ct.rad_s2_to_acceleration(cfg.profile_acceleration))
            self._write(servo, 'profile_velocity',
                        ct.rad_s_to_velocity(cfg.profile_velocity, self.protocol))
            self._write(servo, 'bus_watchdog', 0)  # cleared (a trip too); armed with torque
        else:
            self._write(servo, 'moving_speed',
                        min(1023, ct.rad_s_to_velocity(cfg.profile_velocity, self.protocol)))
            self._write(servo, 'torque_limit', self._read(servo, 'max_torque'))

    def close(self) -> None:
        """Torque off (best effort) and close the port; safe to call more than once."""
        with self._lock:
            if self.port is not None and self.connected:
                try:
                    self.enable_torque(False)
                except BankError as error:
                    self._event('error', f'torque off before closing failed: {error}')
            if self.port is not None:
                _close_quietly(self.port)
            self.port = None
            self.connected = False
            self.torque_wanted = False

    # --- torque ------------------------------------------------------------------------

    def enable_torque(self, on: bool, now: float | None = None) -> list[str]:
        """Torque on at activation (an operator action) or off.

        On: every servo gets a fresh recovery budget and is re-armed (goal seeded at the
        present position, then torque on), a servo given up included; one with a latched
        hardware error is rebooted first (2.0) and re-armed once it answers. Raises
        :class:`ServoError` if a servo refuses. To turn torque back on without re-arming what
        was given up (after a command-watchdog torque off), use :meth:`resume_torque`.
        Off: a broadcast write, then a confirmed write per servo; returns the servos that did
        not confirm (never raises for a servo; :class:`PortLost` if the port is gone).
        """
        with self._lock:
            if on:
                self.torque_wanted = True
                for servo in self.servos:
                    self._operator_rearm(servo, -math.inf if now is None else now,
                                         'at activation')
                return []
            self.torque_wanted = False
            address = self.table['torque_enable'].address
            with self._lock:
                self._io(self.packets.write1ByteTxOnly, ct.BROADCAST_ID, address, 0)
            unconfirmed = []
            for servo in self.servos:
                if not self._write(servo, 'torque_enable', 0, check=False) and \
                        not self._write(servo, 'torque_enable', 0, check=False):
                    unconfirmed.append(self._label(servo))
                else:
                    servo.torque_enabled = False
            if unconfirmed:
                self._event('error', f'torque off not confirmed by {", ".join(unconfirmed)}')
            return unconfirmed

    def resume_torque(self) -> list[str]:
        """Torque back on for the servos still driven; return the ones left off.

        Not an operator action: a servo given up stays torque-off, a recovery under way
        continues, and no recovery budget changes. A driven servo found with a latched
        hardware error is left for supervision (the next :meth:`read_state` counts the fault
        against its budget). Used after a command-watchdog torque off and after a reconnect.
        """
        with self._lock:
            self.torque_wanted = True
            left_off = []
            for servo in self.servos:
                if servo.state != OK or self._shut_down(servo):
                    left_off.append(self._label(servo))
                    continue
                self._arm(servo)
            return left_off

    def reset_servo(self, joint: str, now: float) -> str:
        """Operator reset of a servo given up: a fresh budget, and re-armed if torque is wanted.

        A latched hardware error (2.0) is rebooted first; supervision re-arms the servo once
        it answers, and a fault that persists is handled by the policy with the new budget.
        Returns what was done. Raises :class:`ServoError` for an unknown joint or a servo
        that is not given up, :class:`PortLost` if the port is gone.
        """
        with self._lock:
            servo = self._by_joint.get(joint)
            if servo is None:
                raise ServoError(f'no joint {joint!r} in this bank '
                                 f'({", ".join(self._by_joint)})')
            if servo.state != GIVEN_UP:
                raise ServoError(f'{self._label(servo)} is not given up (state {servo.state}): '
                                 f'nothing to reset')
            if not self.torque_wanted:
                servo.health.operator_reset(now)
                self._event('info', f'{self._label(servo)}: reset by the operator; torque on '
                                    f'at the next activation')
                return 'reset; the bank is inactive: torque on at activation'
            self._operator_rearm(servo, now, 'at its reset')
            self._event('info', f'{self._label(servo)}: reset by the operator')
            if servo.state == RECOVERING:
                return 'reset; rebooting it, torque on once it answers'
            return 'reset; torque on'

    def _operator_rearm(self, servo: ServoStatus, now: float, when: str) -> None:
        """Give a fresh budget, then torque on (a latched 2.0 hardware error: reboot first)."""
        if self.protocol == ct.PROTOCOL_2 and self._shut_down(servo):
            self._event('warn', f'{self._label(servo)}: hardware error {when}; rebooting it')
            servo.health.operator_reset(now, reboot=True)
            self._reboot_now(servo)  # supervision re-arms it once it answers
            return
        servo.health.operator_reset(now)
        self._arm(servo)

    def _shut_down(self, servo: ServoStatus) -> bool:
        """Return whether the servo has cut its torque for a hardware error.

        2.0: Hardware Error Status (70) is not 0; 1.0: Torque Limit is 0 (the alarm shutdown).
        """
        if self.protocol == ct.PROTOCOL_2:
            return bool(self._read(servo, 'hardware_error_status'))
        return self._read(servo, 'torque_limit') == 0

    def _arm(self, servo: ServoStatus) -> None:
        """Arm the Bus Watchdog, seed the goal at the present position and turn torque on.

        A tripped Bus Watchdog keeps the goal registers read-only until it is written 0, so
        it is cleared first.
        """
        if self.protocol == ct.PROTOCOL_2:
            if self._read(servo, 'bus_watchdog') < 0:
                self._write(servo, 'bus_watchdog', 0)
            self._write(servo, 'bus_watchdog', ct.bus_watchdog_units(self.config.bus_watchdog_s))
        present = self._read(servo, 'present_position')
        goal = wire_safe_goal(self._joint[servo.joint].transmission.clamp_ticks(present),
                              self.table['goal_position'].size)
        self._write(servo, 'goal_position', goal)
        servo.goal_ticks = goal
        if self.protocol == ct.PROTOCOL_1:
            self._write(servo, 'torque_limit', self._read(servo, 'max_torque'))
        self._write(servo, 'torque_enable', 1)
        servo.torque_enabled = True

    def _reboot_now(self, servo: ServoStatus) -> None:
        with self._lock:
            result, error = self._io(self.packets.reboot, servo.servo_id)
        self._count(servo, result)

    # --- commands ----------------------------------------------------------------------

    def command(self, positions: Mapping[str, float]) -> CommandResult:
        """Set goals from joint-equivalent angles (rad) and send one sync write for all.

        Joints not in ``positions`` keep their goal; unknown names and non-finite values are
        ignored (and reported in the result). Servos being recovered or left failed get no
        goal. Nothing is sent while torque is off.
        """
        saturated, unknown, invalid = [], [], []
        for name, angle in positions.items():
            servo = self._by_joint.get(name)
            if servo is None:
                unknown.append(name)
                continue
            if not math.isfinite(angle):
                invalid.append(name)
                continue
            ticks, clipped = self._joint[name].transmission.command_ticks(angle)
            if clipped:
                servo.saturated_commands += 1
                saturated.append(name)
            servo.goal_ticks = ticks
        written = self._send_goals()
        return CommandResult(written, tuple(saturated), tuple(unknown), tuple(invalid))

    def hold(self) -> int:
        """Set every goal to the last measured position and send it (the watchdog's hold)."""
        for servo in self.servos:
            if math.isfinite(servo.position_ticks):
                servo.goal_ticks = self._joint[servo.joint].transmission.clamp_ticks(
                    servo.position_ticks)
        return self._send_goals()

    def _send_goals(self) -> int:
        if not self.torque_wanted or not self.connected:
            return 0
        register = self.table['goal_position']
        with self._lock:
            group = sdk.GroupSyncWrite(self.port, self.packets, register.address, register.size)
            count = 0
            for servo in self.servos:
                if servo.state != OK or servo.goal_ticks is None:
                    continue
                servo.goal_ticks = wire_safe_goal(servo.goal_ticks, register.size)
                raw = ct.to_unsigned(servo.goal_ticks, register.size)
                group.addParam(servo.servo_id, list(raw.to_bytes(register.size, 'little')))
                count += 1
            if not count:
                return 0
            result = self._io(lambda _port: group.txPacket())
            if result != sdk.COMM_SUCCESS:
                raise BusError(f'sync write of goals failed: '
                               f'{self.packets.getTxRxResult(result)}')
            self.sync_writes += 1
            return count

    # --- state -------------------------------------------------------------------------

    def read_state(self, now: float) -> BankState:
        """Read every servo once, advance fault handling; return the joint-space state.

        Raises :class:`PortLost` if the port went away.
        """
        with self._lock:
            for servo in self.servos:
                servo.answered = False
            if self.protocol == ct.PROTOCOL_2:
                self._sync_read2()
            else:
                for servo in self.servos:
                    if servo.state != RECOVERING:
                        self._read_servo1(servo)
            self.state_reads += 1
            for servo in self.servos:
                self._supervise(servo, now)
            return self._joint_state()

    def _sync_read2(self) -> None:
        length = len(self._indirect_map())
        group = sdk.GroupSyncRead(self.port, self.packets, ct.INDIRECT_DATA_START, length)
        wanted = {s.servo_id: s for s in self.servos if s.state != RECOVERING}
        if not wanted:
            return
        for servo_id in wanted:
            group.addParam(servo_id)
        result = self._io(lambda _port: group.txPacket())
        if result != sdk.COMM_SUCCESS:
            raise BusError(f'sync read failed to send: {self.packets.getTxRxResult(result)}')
        pending = dict(wanted)
        while pending:
            packet, result = self._io(self._rx)
            if result == sdk.COMM_SUCCESS:
                servo = pending.pop(packet[4], None)
                if servo is None:
                    continue
                if len(packet) >= 9 + length + 2:
                    self._parse2(servo, bytes(packet[9:9 + length]), packet[8])
                else:  # an error status without data (e.g. a refused read)
                    servo.status_errors += 1
                    self._no_answer(servo)
                continue
            if result == sdk.COMM_RX_CORRUPT:
                servo = pending.get(packet[4]) if len(packet) > 4 else None
                if servo is not None:
                    servo.crc_errors += 1
                    pending.pop(servo.servo_id)
                    self._no_answer(servo)
                else:
                    self.bus_crc_errors += 1
                continue
            break  # timeout: whoever is still pending did not answer
        for servo in pending.values():
            servo.timeouts += 1
            self._no_answer(servo)

    def _rx(self, port: sdk.PortHandler):
        if self._rx_takes_fast_option:
            return self.packets.rxPacket(port, False)
        return self.packets.rxPacket(port)

    def _parse2(self, servo: ServoStatus, block: bytes, error: int) -> None:
        values = {}
        offset = 0
        for name in STATE_LAYOUT2:
            register = self.table[name]
            raw = int.from_bytes(block[offset:offset + register.size], 'little')
            values[name] = ct.to_signed(raw, register.size) if register.signed else raw
            offset += register.size
        if error & 0x7F:
            servo.status_errors += 1
        servo.answered = True
        servo.consecutive_failures = 0
        servo.hardware_error = values['hardware_error_status']
        servo.torque_enabled = values['torque_enable'] == 1
        servo.position_ticks = float(values['present_position'])
        servo.velocity_rad_s = ct.velocity_to_rad_s(values['present_velocity'], self.protocol)
        servo.load_fraction = ct.load_to_fraction(values['present_load'])
        servo.voltage_v = values['present_input_voltage'] * ct.VOLT_PER_UNIT
        servo.temperature_c = float(values['present_temperature'])
        self._watchdog_tripped[servo.servo_id] = values['bus_watchdog'] < 0

    def _read_servo1(self, servo: ServoStatus) -> None:
        with self._lock:
            data, result, error = self._io(self.packets.readTxRx, servo.servo_id,
                                           STATE_START1, STATE_LENGTH1)
        self._count(servo, result)
        if result != sdk.COMM_SUCCESS or len(data) < STATE_LENGTH1:
            self._no_answer(servo)
            return

        def word(address: int) -> int:
            index = address - STATE_START1
            return data[index] | data[index + 1] << 8

        servo.answered = True
        servo.consecutive_failures = 0
        if error & ~ct.PROTOCOL1_HARDWARE_MASK & 0x7F:
            servo.status_errors += 1
        torque_limit = word(34)
        servo.hardware_error = error & ct.PROTOCOL1_HARDWARE_MASK
        servo.torque_enabled = data[0] == 1 and torque_limit > 0
        servo.position_ticks = float(word(36))
        servo.velocity_rad_s = ct.velocity_to_rad_s(ct.from_direction_bit(word(38)),
                                                    self.protocol)
        servo.load_fraction = ct.load_to_fraction(ct.from_direction_bit(word(40)))
        servo.voltage_v = data[42 - STATE_START1] * ct.VOLT_PER_UNIT
        servo.temperature_c = float(data[43 - STATE_START1])

    def _no_answer(self, servo: ServoStatus) -> None:
        servo.answered = False
        servo.consecutive_failures += 1
        servo.position_ticks = math.nan
        servo.velocity_rad_s = math.nan
        servo.load_fraction = math.nan
        servo.voltage_v = math.nan
        servo.temperature_c = math.nan
        if servo.consecutive_failures == 5:
            self._event('error', f'{self._label(servo)} has not answered 5 reads in a row')

    def _joint_state(self) -> BankState:
        positions, velocities, efforts = [], [], []
        for servo in self.servos:
            transmission = self._joint[servo.joint].transmission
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

    # --- fault handling ----------------------------------------------------------------

    def _fault_of(self, servo: ServoStatus) -> str:
        """Return what is wrong with an answering servo ('' if nothing)."""
        if self.protocol == ct.PROTOCOL_2:
            if servo.hardware_error:
                return 'hardware error ' + ', '.join(servo.error_names(self.protocol))
        else:
            shutdown = servo.hardware_error & self._eeprom_settings(servo)['shutdown']
            if shutdown:
                return 'alarm ' + ', '.join(ct.error_names(shutdown, self.protocol))
        if self._watchdog_tripped.get(servo.servo_id):
            return BUS_SILENCE
        if self.torque_wanted and not servo.torque_enabled:
            return 'torque lost'
        return ''

    def _supervise(self, servo: ServoStatus, now: float) -> None:
        health = servo.health
        if health.state == RECOVERING:
            self._continue_reboot(servo, now)
            return
        if not servo.answered:
            return
        label = self._label(servo)
        if health.state == GIVEN_UP:
            if servo.torque_enabled:  # something else turned it on: it stays off
                self._leave_safe(servo, f'{label}: torque found on while given up; torque off '
                                        f'again ({UNTIL_RESET})')
            return
        fault = self._fault_of(servo)
        if not fault:
            return
        if not self.torque_wanted and not servo.hardware_error:
            return
        if fault == BUS_SILENCE:
            health.bus_silence(now)
            self._event('warn', f'{label}: bus watchdog tripped (no packet for '
                                f'{self.config.bus_watchdog_s:g} s: the driver stalled or the '
                                f'bus dropped out); clearing it, goal at the present position')
            try:
                self._restore(servo)
            except ServoError as error:
                self._event('warn', f'{label}: clearing the bus watchdog failed: {error}')
            return
        if not health.fault(fault, now):
            self._leave_safe(servo, f'{label}: {fault}; left with torque off '
                                    f'({health.given_up_reason}; {UNTIL_RESET})')
            return
        policy = self.config.recovery
        self._event('warn', f'{label}: {fault}; recovering (attempt {health.attempts} of '
                            f'{policy.max_attempts})')
        try:
            if self.protocol == ct.PROTOCOL_2 and servo.hardware_error:
                self._reboot_now(servo)
                health.begin_recovery(now)
                return
            self._restore(servo)
        except ServoError as error:
            self._event('warn', f'{label}: recovery attempt failed: {error}')

    def _continue_reboot(self, servo: ServoStatus, now: float) -> None:
        label = self._label(servo)
        with self._lock:
            _, result, _ = self._io(self.packets.ping, servo.servo_id)
        if result != sdk.COMM_SUCCESS:
            if servo.health.boot_overdue(now) and servo.health.boot_timed_out():
                self._leave_safe(servo, f'{label}: did not come back after a reboot; left '
                                        f'with torque off ({UNTIL_RESET})')
            return
        try:
            self._restore(servo)
        except ServoError as error:
            servo.health.recovery_failed()
            self._event('warn', f'{label}: restore after reboot failed: {error}')

    def _restore(self, servo: ServoStatus) -> None:
        """Put the settings back, re-seed the goal at the present position, torque on."""
        self._setup_ram(servo, remap=self._needs_remap(servo))
        self._watchdog_tripped[servo.servo_id] = False
        if self.torque_wanted:
            self._arm(servo)
        servo.health.recovered()
        self._event('info', f'{self._label(servo)}: recovered (recovery {servo.recoveries})')

    def _leave_safe(self, servo: ServoStatus, message: str) -> None:
        """Torque off a servo the supervisor has given up, and report it."""
        self._write(servo, 'torque_enable', 0, check=False)
        servo.torque_enabled = False
        self._event('error', message)

    # --- reconnecting ------------------------------------------------------------------

    def reconnect(self) -> list[str]:
        """Reopen the port and check the servos again; torque back on if it was wanted.

        Not an operator action (see :meth:`resume_torque`): a servo given up stays torque-off
        and no recovery budget is restored. Raises :class:`BusError` / :class:`ServoError`
        while the bus is not back.
        """
        with self._lock:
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
                _close_quietly(self.port)
                self.connected = False
                raise
            self.reconnects += 1
            self._event('info', f'port {self.config.port} back; servos checked')
            return lines


def wire_safe_goal(ticks: int, size: int) -> int:
    """Return ``ticks``, moved by one tick if its bytes would contain ``FF FF FD``.

    dynamixel-sdk 4.1.0 does not byte-stuff outgoing packets (its ``addStuffing`` result is
    discarded), so a parameter holding the header pattern would be sent unescaped and
    misread by the servos. Among goal positions only -131073 (extended position mode) has
    the pattern; one tick (0.088 deg) away is harmless.
    """
    while b'\xff\xff\xfd' in ct.to_unsigned(ticks, size).to_bytes(size, 'little'):
        ticks += 1
    return ticks


def _close_quietly(port: sdk.PortHandler) -> None:
    if isinstance(port, BusPort):
        port.close()
        return
    try:
        port.closePort()
    except (AttributeError, *_PORT_ERRORS):
        pass
    port.is_using = False
