"""The servo audit: what the bank relies on in a servo's control table, checked from a read.

:func:`audit` is pure: it takes the register values read from one servo (``{name: value}``,
signed where the register is) and what the configuration expects of it
(:class:`Expectation`, from :func:`expectation_for`), and returns one :class:`Check` per
register it looked at - the value, the expected value in words, a severity (``ok``,
``warn`` or ``unsafe``), why it matters, and the value ``servo-audit --fix`` would write
(EEPROM registers only). The command ``spot-gripper servo-audit`` prints every check; the
bank's configure (:meth:`~spot_gripper.dynamixel.bank.ActuatorBank.configure`) audits each
servo after writing its own settings and refuses one with an ``unsafe`` finding.

What is unsafe is what makes the loop move a joint the wrong way or out of its range, or
leaves the bank blind: a servo that is not the configured model; an operating mode other
than the configured one; position limits that do not contain the joint's range, or are wide
open where the bank relies on them (position mode); a reversed direction (Drive Mode bit 0)
or a shifted zero (Homing Offset, Multi Turn Offset, Resolution Divider); a Secondary ID
that is another joint's id (its goals would move two servos); a status return level that
withholds replies; a velocity limit below the configured profile velocity; a torque limit
of 0; a Bus Watchdog the configuration wants on a model without one. With ``conditions``
also the servo's present state: a temperature at or over its limit (a hot servo), a supply
outside the voltage limits, a latched hardware error. Factory values that differ and do not
endanger the loop (a lower current limit, a temperature limit above the factory's, the
return delay the bank writes anyway) are ``warn``.

Which registers a model has, their factory values and units come from its control table
(:mod:`spot_gripper.dynamixel.models`); a register a model does not have is not checked.
"""

from collections.abc import Iterable, Mapping
from dataclasses import dataclass

from spot_gripper.dynamixel import control_table as ct
from spot_gripper.dynamixel.bank_config import BankConfig, JointConfig

OK, WARN, UNSAFE = 'ok', 'warn', 'unsafe'
# A servo this close to its Temperature Limit is reported (it shuts down at the limit).
TEMPERATURE_MARGIN_C = 5
# Drive Mode bits (Protocol 2.0, address 10): 0 reverse direction, 2 time-based profile.
DRIVE_REVERSE_BIT = 0x01
DRIVE_TIME_PROFILE_BIT = 0x04


@dataclass(frozen=True)
class Expectation:
    """What the configuration expects of one servo (see :func:`expectation_for`)."""

    model: ct.ServoModel
    operating_mode: str  # 'position' or 'extended_position'
    tick_range: tuple[int, int]  # the joint's range, servo ticks
    return_delay_units: int
    shutdown_mask: int
    baud_rate: int
    bus_watchdog: bool  # the configuration arms the servos' Bus Watchdog
    profile_velocity_units: int
    other_ids: tuple[int, ...] = ()  # the bank's other servos


@dataclass(frozen=True)
class Check:
    """One register checked: its value, what was expected, and how bad a difference is."""

    register: str
    value: int | None  # None: not read (the model lacks it)
    expected: str
    severity: str = OK
    reason: str = ''
    fix: int | None = None  # what --fix writes (an EEPROM register), None: nothing

    @property
    def text(self) -> str:
        """The check in one line: ``drive_mode = 1, expected 0 (unsafe: ...)``."""
        shown = 'absent' if self.value is None else str(self.value)
        line = f'{self.register} = {shown}, expected {self.expected}'
        return f'{line} ({self.severity}: {self.reason})' if self.reason else line


def expectation_for(config: BankConfig, joint: JointConfig, shutdown_mask: int) -> Expectation:
    """Return what ``config`` expects of ``joint``'s servo (``shutdown_mask``: the codec's)."""
    model = config.model
    return Expectation(
        model=model, operating_mode=config.operating_mode,
        tick_range=joint.transmission.tick_range(),
        return_delay_units=config.return_delay_us // 2, shutdown_mask=shutdown_mask,
        baud_rate=config.baud_rate, bus_watchdog=bool(config.bus_watchdog_s),
        profile_velocity_units=model.rad_s_to_velocity(config.profile_velocity),
        other_ids=tuple(j.servo_id for j in config.joints if j is not joint))


def registers_read(model: ct.ServoModel, conditions: bool = True) -> tuple[str, ...]:
    """Return the registers :func:`audit` needs from a servo of ``model``."""
    wanted = ['model_number', 'firmware_version', 'return_delay_time',
              'operating_mode', 'drive_mode', 'homing_offset', 'multi_turn_offset',
              'resolution_divider', 'secondary_id', *model.position_limits,
              'status_return_level', 'shutdown', 'temperature_limit', 'min_voltage_limit',
              'max_voltage_limit', 'max_torque', 'pwm_limit', 'current_limit',
              'velocity_limit', 'bus_watchdog']
    if conditions:
        wanted += ['baud_rate', 'present_temperature', model.voltage_register,
                   'hardware_error_status', 'torque_enable']
    return tuple(name for name in dict.fromkeys(wanted) if name in model.table)


def audit(values: Mapping[str, int], expected: Expectation,
          conditions: bool = True) -> list[Check]:
    """Return the checks of one servo's registers (see the module docstring).

    ``values`` holds at least :func:`registers_read`; ``conditions`` adds the present
    temperature, voltage, hardware error and torque, and the Baud Rate register (a servo
    that answers at the configured rate is at it: only an emulator can say otherwise).
    """
    model = expected.model
    checks = [_model_check(values, model)]
    if checks[0].severity != OK:
        return checks  # not the model whose table the rest would be read by
    checks.append(Check('firmware_version', values['firmware_version'], 'any'))
    checks.append(_factory(values, model, 'return_delay_time', expected.return_delay_units,
                           'the bank writes it at configure; replies come later'))
    checks += _mode_checks(values, expected)
    checks += _direction_checks(values, expected)
    checks.append(_secondary_id_check(values, expected))
    checks.append(_status_return_check(values, model))
    checks.append(_factory(values, model, 'shutdown', expected.shutdown_mask,
                           'the bank writes it at configure'))
    checks += _limit_checks(values, expected)
    checks.append(_watchdog_check(values, expected))
    if conditions:
        checks.append(_baud_check(values, expected))
        checks += _condition_checks(values, model)
    return checks


def findings(checks: Iterable[Check]) -> list[Check]:
    """Return the checks that are not ``ok``."""
    return [check for check in checks if check.severity != OK]


def unsafe(checks: Iterable[Check]) -> list[Check]:
    """Return the ``unsafe`` checks."""
    return [check for check in checks if check.severity == UNSAFE]


# --- the checks --------------------------------------------------------------------------

def _eeprom_fix(model: ct.ServoModel, name: str, value: int) -> int | None:
    """Return ``value`` as a fix if ``name`` is an EEPROM register (RAM: the bank's job)."""
    return value if model.table[name].eeprom else None


def _factory(values: Mapping[str, int], model: ct.ServoModel, name: str, wanted: int,
             why: str, severity: str = WARN) -> Check:
    """Check that ``name`` holds ``wanted``; a difference is ``severity`` for reason ``why``."""
    if name not in values:
        return Check(name, None, str(wanted))
    value = values[name]
    if value == wanted:
        return Check(name, value, str(wanted))
    return Check(name, value, str(wanted), severity, why, _eeprom_fix(model, name, wanted))


def _model_check(values: Mapping[str, int], model: ct.ServoModel) -> Check:
    value = values['model_number']
    if value == model.model_number:
        return Check('model_number', value, f'{model.model_number} ({model.name})')
    return Check('model_number', value, f'{model.model_number} ({model.name})', UNSAFE,
                 f'not a {model.label}: its control table is not the one the bank uses; '
                 f'nothing else is checked or fixed')


def _baud_check(values: Mapping[str, int], expected: Expectation) -> Check:
    model, value = expected.model, values['baud_rate']
    wanted = model.baud_register(expected.baud_rate)
    words = f'{wanted} ({expected.baud_rate} bps)'
    if value == wanted:
        return Check('baud_rate', value, words)
    rate = model.baud_rates.get(value)
    shown = f'{rate} bps' if rate else 'not a listed rate'
    return Check('baud_rate', value, words, WARN,
                 f'{shown}: the servo is not at the configured rate (servo-scan finds it); '
                 f'change baud_rate in the file or the servo with another tool')


def _mode_checks(values: Mapping[str, int], expected: Expectation) -> list[Check]:
    model = expected.model
    if 'operating_mode' not in values:  # the legacy MX-28: the angle limits choose the mode
        return []
    wanted = model.operating_modes[expected.operating_mode]
    names = {number: name for name, number in model.operating_modes.items()}
    value = values['operating_mode']
    words = f'{wanted} ({expected.operating_mode})'
    if value == wanted:
        return [Check('operating_mode', value, words)]
    return [Check('operating_mode', value, words, UNSAFE,
                  f'the servo is in {names.get(value, "an unknown")} mode; the bank sends '
                  f'{expected.operating_mode} goals', wanted)]


def _direction_checks(values: Mapping[str, int], expected: Expectation) -> list[Check]:
    model = expected.model
    checks = []
    if 'drive_mode' in values:
        value = values['drive_mode']
        if value & DRIVE_REVERSE_BIT:
            checks.append(Check('drive_mode', value, '0', UNSAFE,
                                'bit 0 reverses the direction: the joint would move against '
                                'its command (the ratio\'s sign says the winding)', 0))
        elif value & DRIVE_TIME_PROFILE_BIT and expected.profile_velocity_units:
            checks.append(Check('drive_mode', value, '0', UNSAFE,
                                'bit 2 makes profile_velocity a time, not a speed', 0))
        elif value:
            checks.append(Check('drive_mode', value, '0', WARN, 'not the factory value', 0))
        else:
            checks.append(Check('drive_mode', value, '0'))
    for name, why in (('homing_offset', 'shifts every position: the zero in the file is '
                       'off by this many ticks'),
                      ('multi_turn_offset', 'shifts every position: the zero in the file is '
                       'off by this many ticks')):
        if name in values:
            checks.append(_factory(values, model, name, 0, why, UNSAFE))
    if 'resolution_divider' in values:
        checks.append(_factory(values, model, 'resolution_divider', 1,
                               'scales every position: the ratio in the file would be wrong',
                               UNSAFE))
    return checks


def _secondary_id_check(values: Mapping[str, int], expected: Expectation) -> Check:
    if 'secondary_id' not in values:
        return Check('secondary_id', None, 'none')
    value = values['secondary_id']
    if value > ct.MAX_ID:
        return Check('secondary_id', value, f'255 (off, any value over {ct.MAX_ID})')
    fix = _eeprom_fix(expected.model, 'secondary_id', 255)
    if value in expected.other_ids:
        return Check('secondary_id', value, '255 (off)', UNSAFE,
                     f'id {value} is another joint\'s: its goals would move this servo too',
                     fix)
    return Check('secondary_id', value, '255 (off)', WARN,
                 'the servo also obeys a group id', fix)


def _status_return_check(values: Mapping[str, int], model: ct.ServoModel) -> Check:
    value = values['status_return_level']
    if value == 2:
        return Check('status_return_level', value, '2 (reply to everything)')
    return Check('status_return_level', value, '2 (reply to everything)', UNSAFE,
                 'writes go unconfirmed (a torque off could not be confirmed)'
                 + ('' if model.table['status_return_level'].eeprom else
                    '; RAM: the bank sets it at configure'),
                 _eeprom_fix(model, 'status_return_level', 2))


def _limit_checks(values: Mapping[str, int], expected: Expectation) -> list[Check]:
    model = expected.model
    checks = _position_limits(values, expected)
    limit = model.default('temperature_limit')
    value = values['temperature_limit']
    if value > limit:
        checks.append(Check('temperature_limit', value, f'<= {limit} degC', WARN,
                            'above the factory limit: the motor may be damaged before it '
                            'shuts down', limit))
    else:
        checks.append(Check('temperature_limit', value, f'<= {limit} degC'))
    low, high = model.default('min_voltage_limit'), model.default('max_voltage_limit')
    if values['min_voltage_limit'] < low or values['max_voltage_limit'] > high:
        for name, factory in (('min_voltage_limit', low), ('max_voltage_limit', high)):
            checks.append(Check(name, values[name], f'{low}..{high} (x 0.1 V)', WARN,
                                f'{values["min_voltage_limit"]}..{values["max_voltage_limit"]} '
                                f'is wider than the factory range', factory))
    else:
        checks += [Check(name, values[name], f'{low}..{high} (x 0.1 V)')
                   for name in ('min_voltage_limit', 'max_voltage_limit')]
    for name in ('max_torque', 'pwm_limit', 'current_limit'):
        if name in values:
            checks.append(_strength_check(values, model, name))
    if 'velocity_limit' in values:
        checks.append(_velocity_limit_check(values, expected))
    return checks


def _position_limits(values: Mapping[str, int], expected: Expectation) -> list[Check]:
    """Check the position limits against the joint's range: one check per register."""
    model = expected.model
    names = model.position_limits
    low, high = (values[name] for name in names)
    wanted = expected.tick_range
    words = f'{wanted[0]}..{wanted[1]} (the joint range, ticks)'
    shown = f'{low}..{high}'
    full = ct.POSITION_MODE_TICKS

    def both(severity: str = OK, reason: str = '', fix: bool = True) -> list[Check]:
        return [Check(name, value, words, severity, reason,
                      _eeprom_fix(model, name, limit) if severity != OK and fix else None)
                for name, value, limit in zip(names, (low, high), wanted, strict=True)]

    if not model.operating_modes and (low, high) in ((0, 0), (full[1], full[1])):
        mode = 'wheel' if low == 0 else 'multi-turn'
        return both(UNSAFE, f'{shown} puts the servo in {mode} mode')
    if expected.operating_mode != 'position':
        return [Check(name, value, 'not used in extended position mode')
                for name, value in zip(names, (low, high), strict=True)]
    if (low, high) == wanted:
        return both()
    if low > wanted[0] or high < wanted[1]:
        return both(UNSAFE, f'{shown} does not contain the joint\'s range: goals inside it '
                    f'would be refused')
    if (low, high) == full:
        return both(UNSAFE, f'{shown} is wide open: nothing in the servo stops a goal beyond '
                    f'the joint\'s range')
    return both(WARN, f'{shown} is wider than the joint\'s range')


def _strength_check(values: Mapping[str, int], model: ct.ServoModel, name: str) -> Check:
    value, factory = values[name], model.default(name)
    if value == factory:
        return Check(name, value, str(factory))
    if value == 0:
        return Check(name, value, str(factory), UNSAFE, 'the motor has no torque: the loop '
                     'would wind up', factory)
    return Check(name, value, str(factory), WARN, 'below the factory value: the servo is '
                 'weaker than the identified plant', factory)


def _velocity_limit_check(values: Mapping[str, int], expected: Expectation) -> Check:
    model = expected.model
    value, factory = values['velocity_limit'], model.default('velocity_limit')
    if expected.profile_velocity_units > value:
        return Check('velocity_limit', value, f'>= {expected.profile_velocity_units} '
                     f'(profile_velocity)', UNSAFE, 'the servo refuses the configured '
                     'profile velocity', factory)
    if value < factory:
        return Check('velocity_limit', value, str(factory), WARN,
                     'below the factory value: moves are slower', factory)
    return Check('velocity_limit', value, str(factory))


def _watchdog_check(values: Mapping[str, int], expected: Expectation) -> Check:
    model = expected.model
    if not model.has_bus_watchdog:
        if expected.bus_watchdog:
            return Check('bus_watchdog', None, 'supported', UNSAFE,
                         f'the {model.label} has none; set bus_watchdog: 0')
        return Check('bus_watchdog', None, 'none (not configured)')
    value = values['bus_watchdog']
    if value == ct.BUS_WATCHDOG_TRIPPED:
        return Check('bus_watchdog', value, 'supported (98), not tripped', WARN,
                     'tripped: the bank clears it at configure')
    return Check('bus_watchdog', value, 'supported (98)')


def _condition_checks(values: Mapping[str, int], model: ct.ServoModel) -> list[Check]:
    checks = []
    temperature, limit = values['present_temperature'], values['temperature_limit']
    words = f'< {limit} degC (its limit)'
    if temperature >= limit:
        checks.append(Check('present_temperature', temperature, words, UNSAFE,
                            f'hot: at or over its limit of {limit} degC; it shuts down'))
    elif temperature >= limit - TEMPERATURE_MARGIN_C:
        checks.append(Check('present_temperature', temperature, words, WARN,
                            f'within {TEMPERATURE_MARGIN_C} degC of its limit'))
    else:
        checks.append(Check('present_temperature', temperature, words))
    volts = values[model.voltage_register]
    low, high = values['min_voltage_limit'], values['max_voltage_limit']
    if low <= volts <= high:
        checks.append(Check(model.voltage_register, volts, f'{low}..{high} (x 0.1 V)'))
    else:
        checks.append(Check(model.voltage_register, volts, f'{low}..{high} (x 0.1 V)', UNSAFE,
                            'the supply is outside the voltage limits'))
    if 'hardware_error_status' in values:
        error = values['hardware_error_status']
        names = ', '.join(ct.error_names(error, model.protocol))
        checks.append(Check('hardware_error_status', error, '0') if not error else
                      Check('hardware_error_status', error, '0', UNSAFE,
                            f'{names} latched: REBOOT clears it once the cause has gone'))
    if values['torque_enable']:
        checks.append(Check('torque_enable', 1, '0', WARN,
                            'torque is on; the bank turns it off at configure'))
    return checks
