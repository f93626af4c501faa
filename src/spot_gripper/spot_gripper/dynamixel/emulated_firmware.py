"""What differs between the emulated firmwares: one object per servo, chosen by its protocol.

:class:`~spot_gripper.dynamixel.emulated_servo.EmulatedServo` models the motor, the heat,
the supply, the faults and the Bus Watchdog once; it asks its firmware (:func:`firmware_for`)
what only the control table of one firmware says, and the firmware reads what the servo's
model has (its operating modes, its effort register - Present Load or Present Current - and
their units) from the model (:class:`~spot_gripper.dynamixel.control_table.ServoModel`):

- :class:`Firmware2` (MX(2.0) and XM430, Protocol 2.0): Operating Mode, Profile Velocity,
  signed values, Hardware Error Status (70), a status error number plus the alert bit,
  EEPROM writable with torque off only, goal limits from the position limits;
- :class:`Firmware1` (legacy, Protocol 1.0): the mode follows the angle limits, Moving
  Speed, direction bits, an alarm shuts down by setting Torque Limit to 0 and restoring it
  clears the alarm, error bits in the status packet, EEPROM guarded by Lock.

The firmware sees its servo through :class:`ServoMemory` (the registers and the few model
states the rules need), so this module does not import the servo's.

Every method is called with the bus lock held.
"""

from typing import Protocol

from spot_gripper.dynamixel.control_table import (
    BUS_WATCHDOG_MAX_UNITS,
    EXTENDED_POSITION_TICKS,
    INPUT_VOLTAGE_BIT,
    OPERATING_MODE_VALUES,
    OVERHEATING_BIT,
    PROTOCOL_1,
    PROTOCOL_2,
    Register,
    ServoModel,
    from_direction_bit,
    to_direction_bit,
)

_LEGACY_MAX_SPEED_UNITS = 481  # Moving Speed 0 means "as fast as it goes": about 55 rpm


class ServoMemory(Protocol):
    """What a firmware reads and changes of its servo (an :class:`EmulatedServo`)."""

    model: ServoModel
    memory: bytearray
    latched: int  # latched (shutdown) hardware-error bits
    temperature_c: float
    overload_for: float
    watchdog_tripped: bool

    def get(self, name: str) -> int:
        """Return a register's stored value."""

    def put(self, name: str, value: int) -> None:
        """Store a register's value, no rules applied."""

    def voltage_ok(self) -> bool:
        """Return whether the input voltage is within the voltage limits."""


class Reject(Exception):  # noqa: N818 - a refused instruction, answered in the status packet
    """An instruction the servo refuses; ``kind`` names the error it answers with."""

    def __init__(self, kind: str) -> None:
        super().__init__(kind)
        self.kind = kind


class Firmware:
    """The rules of one firmware's control table, for one servo."""

    protocol: float
    # error kinds -> status error byte
    errors: dict[str, int]

    def __init__(self, servo: ServoMemory) -> None:
        self.servo = servo

    def torque_on(self) -> bool:
        """Return whether the motor is energised."""
        return self.servo.get('torque_enable') == 1

    def speed_limit_units(self) -> int:
        """Return the speed the position modes run at, velocity units."""
        raise NotImplementedError

    def mode(self) -> int:
        """Return the operating mode (:data:`OPERATING_MODE_VALUES` values)."""
        raise NotImplementedError

    def goal_velocity_units(self) -> int:
        """Return the goal of velocity mode, signed velocity units."""
        raise NotImplementedError

    def shut_down(self) -> None:
        """Record the latched error bits where the firmware shows them (torque is off)."""
        raise NotImplementedError

    def publish(self, position: int, velocity_units: int, load: float, voltage_units: int,
                temperature_c: int, moving: bool, now: float) -> None:
        """Write the measured values into the Present registers (``load``: a fraction)."""
        raise NotImplementedError

    def error_byte(self, kind: str | None) -> int:
        """Return the status packet error byte (``kind`` names a packet error)."""
        raise NotImplementedError

    def check_access(self, register: Register) -> None:
        """Raise :class:`Reject` if ``register`` cannot be written now."""

    def check_value(self, register: Register, value: int) -> None:
        """Raise :class:`Reject` if ``value`` is not accepted by ``register``."""
        if register.name == 'torque_enable' and value not in (0, 1):
            raise Reject('range')

    def refuse_torque_on(self) -> None:
        """Handle Torque Enable = 1 while an error is latched (the write is not applied)."""

    def written(self, name: str, value: int) -> None:
        """React to a register just written."""


class Firmware2(Firmware):
    """MX(2.0) firmware rules."""

    protocol = PROTOCOL_2
    errors = {'result': 1, 'instruction': 2, 'crc': 3, 'range': 4, 'length': 5, 'limit': 6,
              'access': 7}

    def speed_limit_units(self) -> int:  # noqa: D102 - see Firmware
        profile = self.servo.get('profile_velocity')
        limit = self.servo.get('velocity_limit')
        return min(profile, limit) if profile > 0 else limit

    def mode(self) -> int:  # noqa: D102 - see Firmware
        return self.servo.get('operating_mode')

    def goal_velocity_units(self) -> int:  # noqa: D102 - see Firmware
        return self.servo.get('goal_velocity')

    def shut_down(self) -> None:  # noqa: D102 - see Firmware
        self.servo.put('hardware_error_status', self.servo.latched)

    def publish(self, position: int, velocity_units: int, load: float,  # noqa: D102
                voltage_units: int, temperature_c: int, moving: bool, now: float) -> None:
        servo = self.servo
        servo.put('present_position', position)
        servo.put('present_velocity', velocity_units)
        effort = servo.model.effort
        servo.put(effort.register, effort.units(load))
        servo.put('present_pwm', int(round(load * 885)))
        servo.put('present_input_voltage', voltage_units)
        servo.put('present_temperature', temperature_c)
        servo.put('moving', int(moving))
        servo.put('realtime_tick', int(now * 1000.0) % 32768)
        servo.put('position_trajectory', servo.get('goal_position'))
        servo.put('velocity_trajectory',
                  min(abs(velocity_units), max(self.speed_limit_units(), 1)))

    def error_byte(self, kind: str | None) -> int:  # noqa: D102 - see Firmware
        number = self.errors[kind] if kind else 0
        return number | (0x80 if self.servo.latched else 0)

    def check_access(self, register: Register) -> None:  # noqa: D102 - see Firmware
        torque = self.servo.get('torque_enable') == 1
        if register.eeprom and torque:
            raise Reject('access')
        if register.name.startswith('indirect_address') and torque:
            raise Reject('access')
        if self.servo.watchdog_tripped and register.name.startswith('goal_'):
            raise Reject('range')  # the e-Manual: a tripped watchdog, a range error

    def check_value(self, register: Register, value: int) -> None:  # noqa: D102
        super().check_value(register, value)
        servo, name = self.servo, register.name
        if name == 'operating_mode' and value not in servo.model.operating_modes.values():
            raise Reject('range')
        if name == 'goal_position':
            if self.mode() in (OPERATING_MODE_VALUES['position'],
                               OPERATING_MODE_VALUES['current_based_position']):
                low, high = servo.get('min_position_limit'), servo.get('max_position_limit')
            else:
                low, high = EXTENDED_POSITION_TICKS
            if not low <= value <= high:
                raise Reject('limit')
        if name == 'goal_velocity' and abs(value) > servo.get('velocity_limit'):
            raise Reject('limit')
        if name == 'bus_watchdog' and not (value == 0 or 1 <= value <= BUS_WATCHDOG_MAX_UNITS):
            raise Reject('range')
        if name == 'return_delay_time' and value > 254:
            raise Reject('range')
        if name.startswith('indirect_address') and not 64 <= value < len(servo.memory):
            raise Reject('range')

    def refuse_torque_on(self) -> None:
        """Refuse: only REBOOT restores Torque Enable after a shutdown."""
        raise Reject('result')


class Firmware1(Firmware):
    """Legacy (Protocol 1.0) firmware rules."""

    protocol = PROTOCOL_1
    errors = {'result': 1 << 6, 'instruction': 1 << 6, 'crc': 1 << 4, 'range': 1 << 3,
              'length': 1 << 3, 'limit': 1 << 1, 'access': 1 << 3}

    def torque_on(self) -> bool:
        """Return whether Torque Enable is set and Torque Limit above 0."""
        return super().torque_on() and self.servo.get('torque_limit') > 0

    def speed_limit_units(self) -> int:  # noqa: D102 - see Firmware
        return self.servo.get('moving_speed') & 0x3FF or _LEGACY_MAX_SPEED_UNITS

    def mode(self) -> int:
        """Return the mode the angle limits select (both 0: wheel; both 4095: multi-turn)."""
        cw, ccw = self.servo.get('cw_angle_limit'), self.servo.get('ccw_angle_limit')
        if cw == 0 and ccw == 0:
            return OPERATING_MODE_VALUES['velocity']
        if cw == 4095 and ccw == 4095:
            return OPERATING_MODE_VALUES['extended_position']
        return OPERATING_MODE_VALUES['position']

    def goal_velocity_units(self) -> int:  # noqa: D102 - see Firmware
        return from_direction_bit(self.servo.get('moving_speed'))

    def shut_down(self) -> None:
        """Set Torque Limit to 0, as the alarm shutdown does."""
        self.servo.put('torque_limit', 0)

    def publish(self, position: int, velocity_units: int, load: float,  # noqa: D102
                voltage_units: int, temperature_c: int, moving: bool, now: float) -> None:
        servo = self.servo
        servo.put('present_position', max(0, min(4095, position)))
        servo.put('present_speed', to_direction_bit(velocity_units))
        load_units = servo.model.effort.units(load)
        servo.put('present_load', to_direction_bit(max(-1023, min(1023, load_units))))
        servo.put('present_voltage', voltage_units)
        servo.put('present_temperature', temperature_c)
        servo.put('moving', int(moving))

    def error_byte(self, kind: str | None) -> int:
        """Return the error bits: the packet error, an input voltage out of range, alarms."""
        bits = self.errors[kind] if kind else 0
        if not self.servo.voltage_ok():
            bits |= 1 << INPUT_VOLTAGE_BIT
        return bits | self.servo.latched

    def check_access(self, register: Register) -> None:  # noqa: D102 - see Firmware
        if register.eeprom and self.servo.get('lock') == 1:
            raise Reject('access')

    def check_value(self, register: Register, value: int) -> None:  # noqa: D102
        super().check_value(register, value)
        name = register.name
        if name in ('goal_position', 'cw_angle_limit', 'ccw_angle_limit') and value > 4095:
            raise Reject('range')
        if name == 'goal_position' and self.mode() == OPERATING_MODE_VALUES['position']:
            if not self.servo.get('cw_angle_limit') <= value <= self.servo.get('ccw_angle_limit'):
                raise Reject('limit')
        if name in ('torque_limit', 'max_torque') and value > 1023:
            raise Reject('range')

    def written(self, name: str, value: int) -> None:
        """Restoring Torque Limit clears the latched errors whose condition has gone."""
        if name != 'torque_limit' or value <= 0:
            return
        servo = self.servo
        still = 0
        if servo.latched & (1 << OVERHEATING_BIT) and \
                servo.temperature_c > servo.get('temperature_limit'):
            still |= 1 << OVERHEATING_BIT
        servo.latched = still
        servo.overload_for = 0.0
        if still:
            servo.put('torque_limit', 0)


def firmware_for(servo: ServoMemory) -> Firmware:
    """Return the firmware rules of ``servo``'s model's protocol."""
    return {PROTOCOL_2: Firmware2, PROTOCOL_1: Firmware1}[servo.model.protocol](servo)
