"""What the actuator bank knows and reports: per-servo status, the joint state, events.

:class:`ServoStatus` is one servo's record (identity, the last measurement, counters, and its
:class:`~spot_gripper.dynamixel.supervisor.ServoSupervisor`); a codec decodes a state read
into a :class:`Measurement`, which :meth:`ServoStatus.record` takes in. A servo that does not
answer reads NaN (:meth:`ServoStatus.no_answer`), never a stale value.
"""

from dataclasses import dataclass, field
import math

from spot_gripper.dynamixel import control_table as ct
from spot_gripper.dynamixel.supervisor import RecoveryPolicy, ServoSupervisor
from spot_gripper.dynamixel.transmission import Transmission


@dataclass(frozen=True)
class Measurement:
    """One servo's state read, in SI units (servo shaft), whatever the protocol."""

    hardware_error: int
    torque_enabled: bool
    position_ticks: float
    velocity_rad_s: float
    load_fraction: float
    voltage_v: float
    temperature_c: float
    bus_watchdog_tripped: bool = False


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
    goal_ticks: int | None = None  # the goal in force (sent while torque is wanted)
    goal_exact: float = math.nan  # the same, unrounded: where a catch-up has got to
    catching_up: bool = False  # after a stop, until the goal has met the commands
    goal_set_s: float | None = None  # steady time of the last commanded goal; None: seeded
    answered: bool = False
    timeouts: int = 0
    crc_errors: int = 0
    status_errors: int = 0
    consecutive_failures: int = 0
    saturated_commands: int = 0
    bus_watchdog_tripped: bool = False  # Protocol 2.0: register 98 read -1 at the last read
    transmission: Transmission | None = None

    @property
    def label(self) -> str:
        """The servo in words, for messages: ``left_distal (id 2)``."""
        return f'{self.joint} (id {self.servo_id})'

    def require_transmission(self) -> Transmission:
        """Return the transmission; a :class:`ValueError` if the servo was given none."""
        if self.transmission is None:
            raise ValueError(f'{self.label} has no transmission (joint radians <-> ticks)')
        return self.transmission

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

    def seed_goal(self, ticks: int) -> None:
        """Set the goal in force after a stop (``ticks``: the present position).

        The goal then catches up with the commands at the bank's catch-up rate.
        """
        self.goal_ticks = ticks
        self.goal_exact = float(ticks)
        self.catching_up = True
        self.goal_set_s = None

    def error_names(self, protocol: float) -> list[str]:
        """Return the names of the hardware-error bits last read."""
        return ct.error_names(self.hardware_error, protocol)

    def record(self, measurement: Measurement) -> None:
        """Take in a state read the servo answered."""
        self.answered = True
        self.consecutive_failures = 0
        self.hardware_error = measurement.hardware_error
        self.torque_enabled = measurement.torque_enabled
        self.position_ticks = measurement.position_ticks
        self.velocity_rad_s = measurement.velocity_rad_s
        self.load_fraction = measurement.load_fraction
        self.voltage_v = measurement.voltage_v
        self.temperature_c = measurement.temperature_c
        self.bus_watchdog_tripped = measurement.bus_watchdog_tripped

    def no_answer(self) -> int:
        """Record a state read the servo did not answer; return the reads missed in a row."""
        self.answered = False
        self.consecutive_failures += 1
        self.position_ticks = math.nan
        self.velocity_rad_s = math.nan
        self.load_fraction = math.nan
        self.voltage_v = math.nan
        self.temperature_c = math.nan
        return self.consecutive_failures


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
