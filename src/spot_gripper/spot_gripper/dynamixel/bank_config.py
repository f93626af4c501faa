"""The actuator bank's configuration: the ``actuator_bank`` node's parameter schema and rules.

:data:`BANK_SCHEMA` names every parameter of the node with its type, default (the only place
the defaults live), range or choices, meaning and whether it may change at run time;
:func:`validate_bank` holds the rules that are not a range (an even return delay, a
``servo_model`` that speaks ``protocol_version``, what that model cannot do - read from its
control table, :mod:`spot_gripper.dynamixel.models` - and its baud rates, a Bus Watchdog long
enough for ``update_rate``, the joints' ids, ratios and limits). :meth:`BankConfig.from_parameters`
checks a parameter set with both and builds the joints; every error is a
:class:`~spot_gripper.config.ConfigError` that names the key.

Every number has a range the bank can live with, the read-only ones included (a servo speed
no faster than the MX-28's velocity limit, a latency timer the adapters have, a reboot that
times out within seconds, a transmission ratio between 0.1 and 10): a value out of range is
refused with the reason at start-up, and a run-time set (``command_timeout``,
``watchdog_action``, ``catch_up_rate``) is refused the same way. The command watchdog and the
catch-up after a stop cannot be switched off.
"""

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
import math
import os
from typing import Any

from spot_gripper.config import ConfigError, flatten, load_yaml, node_parameters
from spot_gripper.dynamixel import control_table as ct
from spot_gripper.dynamixel import models
from spot_gripper.dynamixel.supervisor import RECOVERY_ACTIONS, RecoveryPolicy
from spot_gripper.dynamixel.transmission import Transmission
from spot_gripper.dynamixel.watchdog import WATCHDOG_ACTIONS
from spot_gripper.joints import GRIPPER_JOINTS
from spot_gripper.schema import NodeSchema, ParamSpec, section

# The rates dynamixel-sdk's PortHandler opens a port at (4.5 Mbps is not among them).
SDK_BAUD_RATES = (9600, 19200, 38400, 57600, 115200, 230400, 460800, 500_000, 576_000,
                  921_600, 1_000_000, 1_152_000, 2_000_000, 2_500_000, 3_000_000, 3_500_000,
                  4_000_000)


def usable_baud_rates(model: ct.ServoModel) -> tuple[int, ...]:
    """Return the baud rates both the SDK and ``model`` have, ascending."""
    return tuple(sorted(set(model.baud_rates.values()) & set(SDK_BAUD_RATES)))


# Baud rates of the MX-28 on each protocol (the other models: usable_baud_rates).
BAUD_RATES = {model.protocol: usable_baud_rates(model)
              for model in (models.MX28_PROTOCOL2, models.MX28_PROTOCOL1)}
OPERATING_MODE_NAMES = ('position', 'extended_position')
_LONGEST_BUS_WATCHDOG_S = ct.BUS_WATCHDOG_MAX_UNITS * ct.BUS_WATCHDOG_UNIT_S
# The Bus Watchdog must span this many cycles of update_rate, or it trips between them.
BUS_WATCHDOG_MIN_CYCLES = 3
# The fastest factory Velocity Limit of the models (the MX-28(2.0)'s 230 x 0.229 rpm, about
# 5.5 rad/s): a Profile Velocity above a model's own is refused (validate_bank), as the
# servo would (the legacy firmware has no such limit).
VELOCITY_LIMIT_RAD_S = max(model.velocity_limit_rad_s() for model in models.MODELS
                           if model.velocity_limit_rad_s() < math.inf)
# Profile Acceleration's largest value (32767 x 214.577 rev/min^2, about 12 000 rad/s^2).
ACCELERATION_LIMIT_RAD_S2 = 32767 * ct.ACCELERATION_RPM2_PER_UNIT * 2.0 * math.pi / 3600.0
# |ratio| outside this is a typo, not a winch: ticks would be coarse or rad/s absurd.
RATIO_RANGE = (0.1, 10.0)


def _fixed(kind: Any, default: Any, description: str, **limits: Any) -> ParamSpec:
    """Return the spec of a parameter fixed once the node has started."""
    return ParamSpec(kind, default, description, read_only=True, **limits)


#: The ``actuator_bank`` node's parameters. ``command_timeout``, ``watchdog_action`` and
#: ``catch_up_rate`` may change at run time (within their ranges); the rest are read-only.
#: Per joint named in ``joints``: ``<joint>.id`` (required), ``.ratio``, ``.zero``, ``.min``,
#: ``.max``.
BANK_SCHEMA = NodeSchema('actuator_bank', {
    'port': _fixed(str, None, 'serial device of the servo bus (e.g. /dev/ttyUSB0 or a udev '
                   'symlink)'),
    'baud_rate': _fixed(int, 1_000_000, 'bus baud rate, bps (the servos must already use it)'),
    'protocol_version': _fixed(float, ct.PROTOCOL_2, '2.0 (MX(2.0) firmware, model 30) or 1.0 '
                               '(legacy firmware, model 29)', choices=(ct.PROTOCOL_2,
                                                                       ct.PROTOCOL_1)),
    'servo_model': _fixed(str, models.DEFAULT_NAME, 'the servos\' model (all alike): MX-28 '
                          '(model 30 on Protocol 2.0, 29 on 1.0) or XM430-W350 (model 1020, '
                          'Protocol 2.0)', choices=models.MODEL_NAMES),
    'joints': _fixed('strings', list(GRIPPER_JOINTS), 'joints driven by this bank, one servo '
                     'each', choices=GRIPPER_JOINTS, non_empty=True, unique=True),
    'operating_mode': _fixed(str, 'position', 'position (0..4095 ticks) or extended_position '
                             '(2.0 only, multi-turn)', choices=OPERATING_MODE_NAMES),
    'return_delay_us': _fixed(int, 0, 'servo Return Delay Time, us (even)', minimum=0,
                              maximum=508),
    'profile_velocity': _fixed(float, 0.0, 'servo speed limit, servo rad/s (0 = none; at most '
                               'the factory Velocity Limit)', minimum=0.0,
                               maximum=round(VELOCITY_LIMIT_RAD_S, 2)),
    'profile_acceleration': _fixed(float, 0.0, 'servo acceleration limit, servo rad/s^2 '
                                   '(0 = none; 2.0 only)', minimum=0.0,
                                   maximum=round(ACCELERATION_LIMIT_RAD_S2)),
    'bus_watchdog': _fixed(float, 0.0, 'servo Bus Watchdog, s (20 ms steps, at least '
                           f'{BUS_WATCHDOG_MIN_CYCLES} cycles of update_rate; 0 = off; '
                           'Protocol 2.0 only, 1.0 has none): armed with torque, a silent bus '
                           '(the node killed, the adapter unplugged) stops the motors',
                           minimum=0.0, maximum=_LONGEST_BUS_WATCHDOG_S),
    'latency_timer_ms': _fixed(float, 16.0, 'USB adapter latency timer, ms (sizes reply '
                               'timeouts; 1 with the udev rule; an FTDI adapter takes 1..255)',
                               minimum=0.0, maximum=255.0),
    'shutdown_on_overload': _fixed(bool, True, 'keep overload in the servos\' Shutdown '
                                   'conditions (false lets a sustained grasp keep torque)'),
    'command_timeout': ParamSpec(float, 0.5, 'command watchdog: allowed silence on '
                                 'actuator_bank/command, s (always on)', minimum=0.1,
                                 maximum=10.0),
    'watchdog_action': ParamSpec(str, 'hold', 'what the command watchdog does',
                                 choices=WATCHDOG_ACTIONS),
    'catch_up_rate': ParamSpec(float, 1.0, 'after a stop (activation, a watchdog hold or '
                               'trip, a stall, a reconnect, a recovery, a reset) a servo\'s '
                               'goal starts at its present position and moves towards the '
                               'commands at most this fast until it has caught up with them, '
                               'joint-equivalent rad/s', minimum=0.05, maximum=5.0),
    'recovery.action': _fixed(str, RecoveryPolicy.action, 'after a servo hardware error: '
                              'reboot (recover) or torque_off', choices=RECOVERY_ACTIONS),
    'recovery.max_attempts': _fixed(int, RecoveryPolicy.max_attempts, 'recoveries allowed per '
                                    'servo within recovery.reset_after', minimum=0,
                                    maximum=100),
    'recovery.reset_after': _fixed(float, RecoveryPolicy.reset_after_s, 'healthy time after '
                                   'which the recovery count restarts, s', minimum=0.0,
                                   min_open=True, maximum=3600.0),
    'recovery.boot_timeout': _fixed(float, RecoveryPolicy.boot_timeout_s, 'how long a rebooted '
                                    'servo may stay silent, s', minimum=0.0, min_open=True,
                                    maximum=10.0),
    # the node's own
    'update_rate': _fixed(float, 100.0, 'state read / watchdog cycle rate, Hz', minimum=1.0,
                          maximum=1000.0),
    'state_rate': _fixed(float, 50.0, 'most actuator_bank/state messages per second, Hz '
                         '(0 = every cycle)', minimum=0.0, maximum=1000.0),
    'diagnostics_period': _fixed(float, 1.0, 'period of /diagnostics, s', minimum=0.01,
                                 maximum=60.0),
    'autostart': _fixed(bool, False, 'configure and activate at start (retrying while the bus '
                        'is missing); false keeps the servos limp until activated'),
    'reconnect_period': _fixed(float, 1.0, 'retry period for a missing port or servos, s',
                               minimum=0.05, maximum=60.0),
    # the preflight before torque (spot_gripper.commissioning.preflight)
    'preflight.markers': _fixed(bool, False, 'the markers are part of the setup: activation '
                                'needs joint_states fresh, each joint\'s measured angle '
                                'within preflight.tolerance_deg of its servo, and exactly one '
                                'commander (false: a bench, at most one)'),
    'preflight.min_joint_state_rate': _fixed(float, 20.0, 'slowest joint_states rate the '
                                             'preflight accepts, Hz', minimum=1.0,
                                             maximum=1000.0),
    'preflight.tolerance_deg': _fixed(float, 5.0, 'largest disagreement between a measured '
                                      'joint angle and its servo\'s, deg', minimum=0.5,
                                      maximum=45.0),
    'preflight.override': _fixed(bool, False, 'bench work only: activate even when preflight '
                                 'checks fail (each failure logged as overridden)'),
}, per_joint={
    'id': _fixed(int, None, 'servo id on the bus', minimum=0, maximum=ct.MAX_ID),
    'ratio': _fixed(float, 1.0, 'servo rad per joint-equivalent rad (sign = winding '
                    f'direction; {RATIO_RANGE[0]:g} <= |ratio| <= {RATIO_RANGE[1]:g})'),
    'zero': _fixed(int, 2048, 'servo ticks at command 0'),
    'min': _fixed(float, -math.pi / 2, 'lowest command, joint-equivalent rad'),
    'max': _fixed(float, math.pi / 2, 'highest command, joint-equivalent rad'),
})

# parameter key -> BankConfig field, where the two differ
_FIELDS = {'bus_watchdog': 'bus_watchdog_s', 'command_timeout': 'command_timeout_s',
           'catch_up_rate': 'catch_up_rate_rad_s'}
# keys of the schema that are not BankConfig fields
_NOT_FIELDS = ('joints', 'update_rate', 'state_rate', 'diagnostics_period', 'autostart',
               'reconnect_period', 'preflight.markers', 'preflight.min_joint_state_rate',
               'preflight.tolerance_deg', 'preflight.override')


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
    baud_rate: int
    protocol_version: float
    servo_model: str
    operating_mode: str
    return_delay_us: int
    profile_velocity: float
    profile_acceleration: float
    bus_watchdog_s: float
    latency_timer_ms: float
    shutdown_on_overload: bool
    command_timeout_s: float
    watchdog_action: str
    catch_up_rate_rad_s: float
    recovery: RecoveryPolicy

    @classmethod
    def from_parameters(cls, params: Mapping, ignore: Sequence[str] = (),
                        where: str = '') -> 'BankConfig':
        """Check parameters (nested or dotted, as in ``config/actuator_bank.yaml``) and build.

        The node's own keys (``update_rate``...) are part of :data:`BANK_SCHEMA` and checked
        too; ``ignore`` names further keys that belong to someone else. Every other unknown
        key is an error naming it; ``where`` (a file or node name) prefixes the errors.
        Raises :class:`ConfigError`.
        """
        flat = {key: value for key, value in flatten(params).items()
                if key not in ignore or BANK_SCHEMA.spec_of(key) is not None}
        values = BANK_SCHEMA.check(flat, where)
        try:
            validate_bank(values)
        except ConfigError as error:
            raise ConfigError(f'{where}: {error}' if where else str(error)) from error
        return cls.from_values(values)

    @classmethod
    def from_values(cls, values: Mapping[str, Any]) -> 'BankConfig':
        """Build from values already checked by :data:`BANK_SCHEMA` and :func:`validate_bank`."""
        recovery = RecoveryPolicy(values['recovery.action'], values['recovery.max_attempts'],
                                  values['recovery.reset_after'],
                                  values['recovery.boot_timeout'])
        scalars = {_FIELDS.get(key, key): value for key, value in values.items()
                   if key in BANK_SCHEMA.specs and key not in _NOT_FIELDS
                   and not key.startswith('recovery.')}
        return cls(**scalars, joints=_joints(values), recovery=recovery)

    @classmethod
    def from_file(cls, path: str | os.PathLike, port: str | None = None) -> 'BankConfig':
        """Check and build the ``actuator_bank`` section of a parameter file.

        ``port`` replaces the file's. Raises :class:`ConfigError` naming the file and the key.
        """
        params = node_parameters(load_yaml(path), 'actuator_bank', str(path))
        if port is not None:
            params['port'] = port
        return cls.from_parameters(params, where=str(path))

    @property
    def model(self) -> ct.ServoModel:
        """The servos' model (``servo_model`` on ``protocol_version``)."""
        return models.find(self.servo_model, self.protocol_version)


def _model_requirements(model: ct.ServoModel) -> dict[str, tuple[Any, str]]:
    """Return what ``model`` cannot do: key -> (acceptable(value), requirement)."""
    requirements: dict[str, tuple[Any, str]] = {}
    if 'extended_position' not in model.operating_modes:
        requirements['operating_mode'] = (
            lambda v: v == 'position',
            f'the {model.label} is driven in position (joint) mode only')
    if not model.has_bus_watchdog:
        requirements['bus_watchdog'] = (
            lambda v: not v, f'the {model.label} has no bus watchdog; set it to 0')
    if not model.has_profile_acceleration:
        requirements['profile_acceleration'] = (
            lambda v: not v, f'the {model.label} has no Profile Acceleration; set it to 0')
    limit = model.velocity_limit_rad_s()
    if limit < math.inf:
        requirements['profile_velocity'] = (
            lambda v: v <= round(limit, 2),
            f'must be at most the {model.label} factory Velocity Limit, {limit:.2f} rad/s')
    return requirements


def validate_bank(values: Mapping[str, Any]) -> None:
    """Check the rules between keys that a range cannot say; raise :class:`ConfigError`.

    ``values`` are complete and checked by :data:`BANK_SCHEMA` (at start-up, or the values a
    run-time set would leave). Every error names the key.
    """
    if not values['port']:
        raise ConfigError(f"'port' must name a serial device, got {values['port']!r}")
    if values['return_delay_us'] % 2:
        raise ConfigError(f"'return_delay_us' must be an even number of microseconds, got "
                          f"{values['return_delay_us']!r}")
    protocol = values['protocol_version']
    try:
        model = models.find(values['servo_model'], protocol)
    except ValueError as error:
        raise ConfigError(f"'servo_model': {error}") from None
    for key, (acceptable, requirement) in _model_requirements(model).items():
        if not acceptable(values[key]):
            raise ConfigError(f'{key!r} {requirement}, got {values[key]!r}')
    rates = usable_baud_rates(model)
    if values['baud_rate'] not in rates:
        raise ConfigError(f"'baud_rate' = {values['baud_rate']} is not usable with the "
                          f'{model.label}; choose one of {rates}')
    _check_bus_watchdog(values['bus_watchdog'], values['update_rate'])
    _joints(values)


def _check_bus_watchdog(period_s: float, update_rate_hz: float) -> None:
    """Refuse a Bus Watchdog shorter than a few cycles: the servos would stop between them."""
    if not period_s:
        return
    armed_s = ct.bus_watchdog_units(period_s) * ct.BUS_WATCHDOG_UNIT_S
    shortest_s = BUS_WATCHDOG_MIN_CYCLES / update_rate_hz
    if armed_s < shortest_s - 1e-9:
        raise ConfigError(
            f'bus_watchdog = {period_s} s ({armed_s * 1e3:.0f} ms on the servos) is shorter '
            f'than {BUS_WATCHDOG_MIN_CYCLES} cycles at update_rate {update_rate_hz:g} Hz '
            f'({shortest_s * 1e3:.0f} ms): the servos would stop between cycles; make it '
            f'longer, or 0 to turn it off')


def _joints(values: Mapping[str, Any]) -> tuple[JointConfig, ...]:
    """Return the joints of checked ``values``; raise :class:`ConfigError` naming the key."""
    mode = values['operating_mode']
    limits = ct.POSITION_MODE_TICKS if mode == 'position' else ct.EXTENDED_POSITION_TICKS
    ids: dict[int, str] = {}
    joints = []
    for joint in values['joints']:
        own = section(values, joint)
        servo_id = own['id']
        if servo_id in ids:
            raise ConfigError(f"'{joint}.id' = {servo_id} is already used by {ids[servo_id]!r}")
        ids[servo_id] = joint
        if not RATIO_RANGE[0] <= abs(own['ratio']) <= RATIO_RANGE[1]:
            raise ConfigError(f"'{joint}.ratio' = {own['ratio']!r}: its size must be within "
                              f'{RATIO_RANGE} (servo rad per joint-equivalent rad)')
        if not own['min'] < own['max']:
            raise ConfigError(f"'{joint}.min' ({own['min']!r}) must be below '{joint}.max' "
                              f"({own['max']!r})")
        try:
            transmission = Transmission(own['ratio'], own['zero'], own['min'], own['max'],
                                        limits)
        except ValueError as error:
            raise ConfigError(f"'{joint}.ratio': {error}") from error
        ticks = {'zero': own['zero'], 'min': transmission.to_ticks(own['min']),
                 'max': transmission.to_ticks(own['max'])}
        for name, tick in ticks.items():
            if not limits[0] <= tick <= limits[1]:
                given = f'{tick} is' if name == 'zero' else \
                    f'{own[name]} rad maps to {tick:.0f} ticks,'
                raise ConfigError(f"'{joint}.{name}' = {given} outside the servo range "
                                  f'{limits} in {mode} mode; change zero/ratio or use '
                                  f'operating_mode extended_position')
        joints.append(JointConfig(joint, servo_id, transmission))
    return tuple(joints)
