"""MX-28 control tables, units and value decoding for both firmwares.

Two firmwares exist for the MX-28: the MX(2.0) firmware speaks Protocol 2.0 (model number 30,
X-series style table) and the legacy firmware speaks Protocol 1.0 only (model number 29).
This module describes both tables as data (:class:`Register`, :data:`PROTOCOL2_TABLE`,
:data:`PROTOCOL1_TABLE`) and converts register values to SI units and back.

Units (ROBOTIS e-Manual): position 0.088 deg/tick (4096 ticks per revolution); velocity
0.229 rpm (2.0) or 0.114 rpm (1.0); load 0.1 % of the maximum; voltage 0.1 V; temperature
1 degC. The SDK hands every value over unsigned: Protocol 2.0 values are two's complement
(:func:`to_signed`), Protocol 1.0 speed and load carry the direction in bit 10
(:func:`from_direction_bit`).
"""

from dataclasses import dataclass
import math

PROTOCOL_2 = 2.0
PROTOCOL_1 = 1.0
MODEL_NUMBER = {PROTOCOL_2: 30, PROTOCOL_1: 29}
BROADCAST_ID = 0xFE
MAX_ID = 252

TICKS_PER_REV = 4096
RAD_PER_TICK = 2.0 * math.pi / TICKS_PER_REV
POSITION_MODE_TICKS = (0, 4095)
EXTENDED_POSITION_TICKS = (-1_048_575, 1_048_575)
RPM_PER_VELOCITY_UNIT = {PROTOCOL_2: 0.229, PROTOCOL_1: 0.114}
LOAD_FRACTION_PER_UNIT = 0.001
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

# Operating Mode (Protocol 2.0, address 11)
OPERATING_MODES = {'velocity': 1, 'position': 3, 'extended_position': 4, 'pwm': 16}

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


def _table(entries: list[Register]) -> dict[str, Register]:
    return {register.name: register for register in entries}


def _r(name: str, address: int, size: int, writable: bool, eeprom: bool = False,
       default: int | None = 0, signed: bool = False) -> Register:
    return Register(name, address, size, writable, eeprom, default, signed)


INDIRECT_ADDRESS_START = 168
INDIRECT_DATA_START = 224
INDIRECT_COUNT = 28

PROTOCOL2_TABLE: dict[str, Register] = _table([
    _r('model_number', 0, 2, False, True, 30),
    _r('model_information', 2, 4, False, True, 0),
    _r('firmware_version', 6, 1, False, True, 41),
    _r('id', 7, 1, True, True, 1),
    _r('baud_rate', 8, 1, True, True, 1),
    _r('return_delay_time', 9, 1, True, True, 250),
    _r('drive_mode', 10, 1, True, True, 0),
    _r('operating_mode', 11, 1, True, True, 3),
    _r('secondary_id', 12, 1, True, True, 255),
    _r('protocol_type', 13, 1, True, True, 2),
    _r('homing_offset', 20, 4, True, True, 0, signed=True),
    _r('moving_threshold', 24, 4, True, True, 10),
    _r('temperature_limit', 31, 1, True, True, 80),
    _r('max_voltage_limit', 32, 2, True, True, 160),
    _r('min_voltage_limit', 34, 2, True, True, 95),
    _r('pwm_limit', 36, 2, True, True, 885),
    _r('velocity_limit', 44, 4, True, True, 230),
    _r('max_position_limit', 48, 4, True, True, 4095),
    _r('min_position_limit', 52, 4, True, True, 0),
    _r('shutdown', 63, 1, True, True, 0x34),
    _r('torque_enable', 64, 1, True, False, 0),
    _r('led', 65, 1, True, False, 0),
    _r('status_return_level', 68, 1, True, False, 2),
    _r('registered_instruction', 69, 1, False, False, 0),
    _r('hardware_error_status', 70, 1, False, False, 0),
    _r('velocity_i_gain', 76, 2, True, False, 1920),
    _r('velocity_p_gain', 78, 2, True, False, 100),
    _r('position_d_gain', 80, 2, True, False, 0),
    _r('position_i_gain', 82, 2, True, False, 0),
    _r('position_p_gain', 84, 2, True, False, 850),
    _r('feedforward_2nd_gain', 88, 2, True, False, 0),
    _r('feedforward_1st_gain', 90, 2, True, False, 0),
    _r('bus_watchdog', 98, 1, True, False, 0, signed=True),
    _r('goal_pwm', 100, 2, True, False, 885, signed=True),
    _r('goal_velocity', 104, 4, True, False, 0, signed=True),
    _r('profile_acceleration', 108, 4, True, False, 0),
    _r('profile_velocity', 112, 4, True, False, 0),
    _r('goal_position', 116, 4, True, False, None, signed=True),
    _r('realtime_tick', 120, 2, False, False, None),
    _r('moving', 122, 1, False, False, None),
    _r('moving_status', 123, 1, False, False, None),
    _r('present_pwm', 124, 2, False, False, None, signed=True),
    _r('present_load', 126, 2, False, False, None, signed=True),
    _r('present_velocity', 128, 4, False, False, None, signed=True),
    _r('present_position', 132, 4, False, False, None, signed=True),
    _r('velocity_trajectory', 136, 4, False, False, None, signed=True),
    _r('position_trajectory', 140, 4, False, False, None, signed=True),
    _r('present_input_voltage', 144, 2, False, False, None),
    _r('present_temperature', 146, 1, False, False, None),
    *[_r(f'indirect_address_{i + 1}', INDIRECT_ADDRESS_START + 2 * i, 2, True, False,
         INDIRECT_DATA_START + i) for i in range(INDIRECT_COUNT)],
    *[_r(f'indirect_data_{i + 1}', INDIRECT_DATA_START + i, 1, True, False, 0)
      for i in range(INDIRECT_COUNT)],
])

PROTOCOL1_TABLE: dict[str, Register] = _table([
    _r('model_number', 0, 2, False, True, 29),
    _r('firmware_version', 2, 1, False, True, 36),
    _r('id', 3, 1, True, True, 1),
    _r('baud_rate', 4, 1, True, True, 34),
    _r('return_delay_time', 5, 1, True, True, 250),
    _r('cw_angle_limit', 6, 2, True, True, 0),
    _r('ccw_angle_limit', 8, 2, True, True, 4095),
    _r('temperature_limit', 11, 1, True, True, 80),
    _r('min_voltage_limit', 12, 1, True, True, 60),
    _r('max_voltage_limit', 13, 1, True, True, 160),
    _r('max_torque', 14, 2, True, True, 1023),
    _r('status_return_level', 16, 1, True, True, 2),
    _r('alarm_led', 17, 1, True, True, 0x24),
    _r('shutdown', 18, 1, True, True, 0x24),
    _r('multi_turn_offset', 20, 2, True, True, 0),
    _r('resolution_divider', 22, 1, True, True, 1),
    _r('torque_enable', 24, 1, True, False, 0),
    _r('led', 25, 1, True, False, 0),
    _r('d_gain', 26, 1, True, False, 0),
    _r('i_gain', 27, 1, True, False, 0),
    _r('p_gain', 28, 1, True, False, 32),
    _r('goal_position', 30, 2, True, False, None),
    _r('moving_speed', 32, 2, True, False, 0),
    _r('torque_limit', 34, 2, True, False, 1023),
    _r('present_position', 36, 2, False, False, None),
    _r('present_speed', 38, 2, False, False, None),
    _r('present_load', 40, 2, False, False, None),
    _r('present_voltage', 42, 1, False, False, None),
    _r('present_temperature', 43, 1, False, False, None),
    _r('registered', 44, 1, False, False, 0),
    _r('moving', 46, 1, False, False, None),
    _r('lock', 47, 1, True, False, 0),
    _r('punch', 48, 2, True, False, 0),
    _r('goal_acceleration', 73, 1, True, False, 0),
])

TABLES = {PROTOCOL_2: PROTOCOL2_TABLE, PROTOCOL_1: PROTOCOL1_TABLE}
TABLE_SIZE = {PROTOCOL_2: 256, PROTOCOL_1: 74}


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


def ticks_to_rad(ticks: float) -> float:
    """Return servo shaft radians for a position in ticks (0 ticks = 0 rad)."""
    return ticks * RAD_PER_TICK


def rad_to_ticks(angle_rad: float) -> float:
    """Return (fractional) ticks for servo shaft radians."""
    return angle_rad / RAD_PER_TICK


def velocity_to_rad_s(raw: int, protocol: float) -> float:
    """Return servo rad/s for a signed velocity value of ``protocol``'s unit."""
    return raw * RPM_PER_VELOCITY_UNIT[protocol] * 2.0 * math.pi / 60.0


def rad_s_to_velocity(speed_rad_s: float, protocol: float) -> int:
    """Return the (rounded) velocity value of ``protocol``'s unit for servo rad/s."""
    return int(round(speed_rad_s * 60.0 / (2.0 * math.pi) / RPM_PER_VELOCITY_UNIT[protocol]))


def rad_s2_to_acceleration(accel_rad_s2: float) -> int:
    """Return the Protocol 2.0 Profile Acceleration value for servo rad/s^2."""
    rev_per_min2 = accel_rad_s2 / (2.0 * math.pi) * 3600.0
    return int(round(rev_per_min2 / ACCELERATION_RPM2_PER_UNIT))


def load_to_fraction(raw: int) -> float:
    """Return a signed load value (0.1 % units) as a fraction of the maximum."""
    return raw * LOAD_FRACTION_PER_UNIT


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
