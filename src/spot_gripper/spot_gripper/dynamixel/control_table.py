"""What every Dynamixel control table is made of, the shared units, and value decoding.

A servo model is data (:class:`ServoModel`): its model number, protocol and control table
(:class:`Register` by name), its units and what it has (an effort register of load or of
current, a Bus Watchdog, operating modes, the registers that limit its position, its baud
rates). The tables themselves are in :mod:`spot_gripper.dynamixel.models`, one module per
model, keyed by model number as DynamixelSDK's ``control_table/*.model`` files are. The
driver and the emulator ask the model, never the protocol number, what a servo has.

What stays here belongs to a protocol or to every model: the two protocols (2.0 and 1.0),
the status-packet error bytes, sign extension (Protocol 2.0 values are two's complement,
:func:`to_signed`; Protocol 1.0 speed and load carry the direction in bit 10,
:func:`from_direction_bit`), and the units the models here share (ROBOTIS e-Manual):
position 0.088 deg/tick (4096 ticks per revolution), voltage 0.1 V, temperature 1 degC,
Profile Acceleration 214.577 rev/min^2.
"""

from collections.abc import Mapping
from dataclasses import dataclass, field
import math

PROTOCOL_2 = 2.0
PROTOCOL_1 = 1.0
BROADCAST_ID = 0xFE
MAX_ID = 252

TICKS_PER_REV = 4096
RAD_PER_TICK = 2.0 * math.pi / TICKS_PER_REV
POSITION_MODE_TICKS = (0, 4095)
EXTENDED_POSITION_TICKS = (-1_048_575, 1_048_575)
VOLT_PER_UNIT = 0.1
ACCELERATION_RPM2_PER_UNIT = 214.577  # Protocol 2.0 Profile Acceleration, rev/min^2

# Bus Watchdog (Protocol 2.0, address 98): 1..127 x 20 ms arms it, 0 disarms it and clears a
# trip, -1 (0xFF) reads after a trip (the motor stopped, goal registers refuse writes).
BUS_WATCHDOG_UNIT_S = 0.020
BUS_WATCHDOG_MAX_UNITS = 127
BUS_WATCHDOG_TRIPPED = -1


def bus_watchdog_units(period_s: float) -> int:
    """Return the Bus Watchdog register value for ``period_s`` (0 = off; at least 20 ms)."""
    if not period_s:
        return 0
    return max(1, round(period_s / BUS_WATCHDOG_UNIT_S))


# Operating Mode values (address 11 in the Protocol 2.0 tables; each model lists its own).
OPERATING_MODE_VALUES = {'current': 0, 'velocity': 1, 'position': 3, 'extended_position': 4,
                         'current_based_position': 5, 'pwm': 16}

# Hardware Error Status (2.0, address 70) and Shutdown (63) bits.
HARDWARE_ERROR_BITS = {
    0: 'input_voltage',
    2: 'overheating',
    3: 'motor_encoder',
    4: 'electrical_shock',
    5: 'overload',
}
# Protocol 1.0 status-packet error byte (also the Alarm Shutdown bits, address 18).
PROTOCOL1_ERROR_BITS = {
    0: 'input_voltage',
    1: 'angle_limit',
    2: 'overheating',
    3: 'range',
    4: 'checksum',
    5: 'overload',
    6: 'instruction',
}
# The bits of the 1.0 error byte that are hardware conditions (the rest describe the packet).
PROTOCOL1_HARDWARE_MASK = 0b0010_0101
OVERLOAD_BIT = 5
OVERHEATING_BIT = 2
INPUT_VOLTAGE_BIT = 0

# Protocol 2.0 status-packet error byte: bit 7 is the hardware alert, bits 0-6 a number.
ALERT_BIT = 0x80
STATUS_ERRORS = {
    1: 'result fail',
    2: 'instruction error',
    3: 'CRC error',
    4: 'data range error',
    5: 'data length error',
    6: 'data limit error',
    7: 'access error',
}


@dataclass(frozen=True)
class Register:
    """One control-table entry.

    Attributes
    ----------
    name
        snake_case name (``goal_position``).
    address, size
        Byte address and width (1, 2 or 4 bytes, little-endian).
    writable
        False for read-only registers.
    eeprom
        EEPROM area: in Protocol 2.0 writable only with torque off.
    default
        Factory value (None for measured values).
    signed
        Two's complement value (Protocol 2.0).

    """

    name: str
    address: int
    size: int
    writable: bool
    eeprom: bool = False
    default: int | None = 0
    signed: bool = False


def table(entries: list[Register]) -> dict[str, Register]:
    """Return a control table, by register name, from its entries."""
    return {register.name: register for register in entries}


def reg(name: str, address: int, size: int, writable: bool, eeprom: bool = False,
        default: int | None = 0, signed: bool = False) -> Register:
    """Return one :class:`Register` (the short form the model tables are written in)."""
    return Register(name, address, size, writable, eeprom, default, signed)


INDIRECT_ADDRESS_START = 168
INDIRECT_DATA_START = 224
INDIRECT_COUNT = 28


def indirect_registers() -> list[Register]:
    """Return Indirect Address 1..28 (168..222) and Indirect Data 1..28 (224..251).

    The same in both Protocol 2.0 tables here (the e-Manual's X-series layout; the XM430's
    second bank, 29..56 at 578 and 634, is not described).
    """
    return [*[reg(f'indirect_address_{i + 1}', INDIRECT_ADDRESS_START + 2 * i, 2, True, False,
                  INDIRECT_DATA_START + i) for i in range(INDIRECT_COUNT)],
            *[reg(f'indirect_data_{i + 1}', INDIRECT_DATA_START + i, 1, True, False, 0)
              for i in range(INDIRECT_COUNT)]]


@dataclass(frozen=True)
class Effort:
    """What a model measures of its motor's effort, and in which unit.

    Attributes
    ----------
    register
        ``present_load`` (0.1 % of the maximum) or ``present_current``.
    quantity
        ``load`` or ``current``.
    unit
        One register unit: 0.001 of the maximum load, or amperes (2.69 mA on the XM430).
    full_scale
        Register units at the full effort the bank reports as 1.0: 1000 for a load, the
        Current Limit's factory value for a current.

    """

    register: str
    quantity: str
    unit: float
    full_scale: int

    def fraction(self, raw: int) -> float:
        """Return a signed register value as a fraction of the full effort."""
        return raw / self.full_scale

    def units(self, fraction: float) -> int:
        """Return a fraction of the full effort in register units (rounded)."""
        return int(round(fraction * self.full_scale))


@dataclass(frozen=True)
class ServoModel:
    """One servo model as its control table describes it.

    Attributes
    ----------
    name
        The product name (``MX-28``, ``XM430-W350``); one name may have a model per protocol.
    model_number
        What a ping answers (29 MX-28 legacy, 30 MX-28(2.0), 1020 XM430-W350).
    protocol
        The protocol its firmware speaks.
    table, table_size
        The control table by name, and the bytes of memory it spans.
    velocity_rpm_per_unit
        One velocity unit (Present Velocity, Profile Velocity, Moving Speed), rpm.
    effort
        The effort register and its unit (:class:`Effort`).
    operating_modes
        ``{name: Operating Mode value}``; empty for a table without that register (the legacy
        MX-28 chooses its mode by its angle limits).
    position_limits
        The (low, high) position limit registers, ticks.
    voltage_register
        The present input voltage register (0.1 V units).
    baud_rates
        ``{Baud Rate register value: bps}``, nominal rates as the e-Manual lists them.
    source
        What the table was written from, for the docs.

    """

    name: str
    model_number: int
    protocol: float
    table: Mapping[str, Register] = field(repr=False)
    table_size: int
    velocity_rpm_per_unit: float
    effort: Effort
    operating_modes: Mapping[str, int]
    position_limits: tuple[str, str]
    voltage_register: str
    baud_rates: Mapping[int, int]
    source: str = ''

    @property
    def label(self) -> str:
        """The model in words: ``XM430-W350 (model 1020, Protocol 2.0)``."""
        return f'{self.name} (model {self.model_number}, Protocol {self.protocol})'

    @property
    def has_bus_watchdog(self) -> bool:
        """Whether the model has a Bus Watchdog register."""
        return 'bus_watchdog' in self.table

    @property
    def has_indirect(self) -> bool:
        """Whether the model has indirect addresses (its state block in one read)."""
        return 'indirect_address_1' in self.table

    @property
    def has_profile_acceleration(self) -> bool:
        """Whether the model limits its acceleration (Profile Acceleration)."""
        return 'profile_acceleration' in self.table

    def default(self, name: str) -> int:
        """Return a register's factory value; ValueError if the table gives none."""
        value = self.table[name].default
        if value is None:
            raise ValueError(f'the {self.label} control table gives no factory value of '
                             f'{name}')
        return value

    def velocity_to_rad_s(self, raw: int) -> float:
        """Return servo rad/s for a signed velocity value."""
        return velocity_to_rad_s(raw, self.velocity_rpm_per_unit)

    def rad_s_to_velocity(self, speed_rad_s: float) -> int:
        """Return the (rounded) velocity value for servo rad/s."""
        return rad_s_to_velocity(speed_rad_s, self.velocity_rpm_per_unit)

    def velocity_limit_rad_s(self) -> float:
        """Return the factory Velocity Limit, servo rad/s (inf: the model has no such limit)."""
        if 'velocity_limit' not in self.table:
            return math.inf
        return self.velocity_to_rad_s(self.default('velocity_limit'))

    def baud_register(self, bps: int) -> int | None:
        """Return the Baud Rate register value of ``bps`` (None: the model has no such rate)."""
        return next((value for value, rate in self.baud_rates.items() if rate == bps), None)


def check_protocol(version: float) -> float:
    """Return ``version`` as 2.0 or 1.0; raise ``ValueError`` for anything else."""
    value = float(version)
    if value not in (PROTOCOL_2, PROTOCOL_1):
        raise ValueError(f'protocol version must be 2.0 or 1.0, got {version!r}')
    return value


def to_signed(value: int, size: int) -> int:
    """Sign-extend an unsigned ``size``-byte value (two's complement)."""
    bits = 8 * size
    value &= (1 << bits) - 1
    return value - (1 << bits) if value & (1 << (bits - 1)) else value


def to_unsigned(value: int, size: int) -> int:
    """Return a signed value as the unsigned ``size``-byte pattern the wire carries."""
    bits = 8 * size
    if not -(1 << (bits - 1)) <= value < (1 << bits):
        raise ValueError(f'{value} does not fit in {size} byte(s)')
    return value & ((1 << bits) - 1)


def from_direction_bit(value: int) -> int:
    """Decode a Protocol 1.0 speed or load: magnitude in bits 0-9, bit 10 set = CW (negative)."""
    magnitude = value & 0x3FF
    return -magnitude if value & 0x400 else magnitude


def to_direction_bit(value: int) -> int:
    """Encode a signed value as Protocol 1.0 magnitude plus direction bit 10 (CW negative)."""
    magnitude = min(abs(int(value)), 0x3FF)
    return magnitude | (0x400 if value < 0 else 0)


def velocity_to_rad_s(raw: int, rpm_per_unit: float) -> float:
    """Return servo rad/s for a signed velocity value in units of ``rpm_per_unit``."""
    return raw * rpm_per_unit * 2.0 * math.pi / 60.0


def rad_s_to_velocity(speed_rad_s: float, rpm_per_unit: float) -> int:
    """Return the (rounded) velocity value in units of ``rpm_per_unit`` for servo rad/s."""
    return int(round(speed_rad_s * 60.0 / (2.0 * math.pi) / rpm_per_unit))


def rad_s2_to_acceleration(accel_rad_s2: float) -> int:
    """Return the Protocol 2.0 Profile Acceleration value for servo rad/s^2."""
    rev_per_min2 = accel_rad_s2 / (2.0 * math.pi) * 3600.0
    return int(round(rev_per_min2 / ACCELERATION_RPM2_PER_UNIT))


def error_names(bits: int, protocol: float = PROTOCOL_2) -> list[str]:
    """Return the names of the set hardware-error bits (register 70, or the 1.0 error byte)."""
    names = HARDWARE_ERROR_BITS if protocol == PROTOCOL_2 else PROTOCOL1_ERROR_BITS
    return [name for bit, name in sorted(names.items()) if bits & (1 << bit)]


def status_error_text(error: int) -> str:
    """Describe a Protocol 2.0 status-packet error byte (alert bit and error number)."""
    parts = []
    number = error & 0x7F
    if number:
        parts.append(STATUS_ERRORS.get(number, f'error {number}'))
    if error & ALERT_BIT:
        parts.append('hardware alert')
    return ', '.join(parts) or 'no error'
