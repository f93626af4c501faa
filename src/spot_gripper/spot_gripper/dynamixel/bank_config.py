"""The actuator bank's configuration, validated from parameters against tables.

:attr:`BankConfig.PARAMETERS` and :attr:`BankConfig.JOINT_PARAMETERS` name every key with its
type and default (the only place the defaults live); :data:`_REQUIREMENTS` and
:data:`_LEGACY_REQUIREMENTS` say what a value must be. :meth:`BankConfig.from_parameters`
reads the keys, checks them against those tables and builds the joints; every error is a
:class:`~spot_gripper.config.ConfigError` that names the key.
"""

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
import math
from typing import Any

from spot_gripper.config import ConfigError, flatten, reject_unknown, require
from spot_gripper.dynamixel import control_table as ct
from spot_gripper.dynamixel.supervisor import RecoveryPolicy
from spot_gripper.dynamixel.transmission import Transmission
from spot_gripper.dynamixel.watchdog import WATCHDOG_ACTIONS
from spot_gripper.joints import GRIPPER_JOINTS

# Baud rates both the SDK's PortHandler and the MX-28 accept (4.5 Mbps: the SDK refuses it).
BAUD_RATES = {
    ct.PROTOCOL_2: (9600, 57600, 115200, 1_000_000, 2_000_000, 3_000_000, 4_000_000),
    ct.PROTOCOL_1: (9600, 19200, 57600, 115200, 500_000, 1_000_000),
}
OPERATING_MODE_NAMES = ('position', 'extended_position')
_LONGEST_BUS_WATCHDOG_S = ct.BUS_WATCHDOG_MAX_UNITS * ct.BUS_WATCHDOG_UNIT_S


def _at_least_zero(value: float) -> bool:
    return value >= 0.0 and math.isfinite(value)


# key -> (the test its value must pass, what it must be), checked in this order
_REQUIREMENTS: dict[str, tuple[Callable[[Any], bool], str]] = {
    'operating_mode': (OPERATING_MODE_NAMES.__contains__,
                       f'must be one of {OPERATING_MODE_NAMES}'),
    'return_delay_us': (lambda v: 0 <= v <= 508 and not v % 2,
                        'must be an even number of microseconds in 0..508'),
    'profile_velocity': (_at_least_zero, 'must be >= 0'),
    'profile_acceleration': (_at_least_zero, 'must be >= 0'),
    'latency_timer_ms': (_at_least_zero, 'must be >= 0'),
    'command_timeout': (_at_least_zero, 'must be >= 0'),
    'bus_watchdog': (lambda v: 0.0 <= v <= _LONGEST_BUS_WATCHDOG_S + 1e-9,
                     f'must be in 0..{_LONGEST_BUS_WATCHDOG_S:.2f} s (20 ms steps; 0 = off)'),
    'watchdog_action': (WATCHDOG_ACTIONS.__contains__, f'must be one of {WATCHDOG_ACTIONS}'),
    'port': (bool, 'must name a serial device'),
}
# what the legacy firmware (Protocol 1.0) cannot do
_LEGACY_REQUIREMENTS: dict[str, tuple[Callable[[Any], bool], str]] = {
    'operating_mode': (lambda v: v == 'position',
                       'the legacy firmware (Protocol 1.0) is driven in position (joint) '
                       'mode only'),
    'bus_watchdog': (lambda v: not v,
                     'the legacy firmware (Protocol 1.0) has no bus watchdog; set it to 0'),
}
# parameter key -> BankConfig field, where the two differ
_FIELDS = {'bus_watchdog': 'bus_watchdog_s', 'command_timeout': 'command_timeout_s'}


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
    operating_mode: str
    return_delay_us: int
    profile_velocity: float
    profile_acceleration: float
    bus_watchdog_s: float
    latency_timer_ms: float
    shutdown_on_overload: bool
    command_timeout_s: float
    watchdog_action: str
    recovery: RecoveryPolicy

    # parameter name -> (kind, default; None: required); per-joint keys are '<joint>.<key>'
    PARAMETERS = {
        'port': (str, None),
        'baud_rate': (int, 1_000_000),
        'protocol_version': (float, ct.PROTOCOL_2),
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
        'recovery.action': (str, RecoveryPolicy.action),
        'recovery.max_attempts': (int, RecoveryPolicy.max_attempts),
        'recovery.reset_after': (float, RecoveryPolicy.reset_after_s),
        'recovery.boot_timeout': (float, RecoveryPolicy.boot_timeout_s),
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
        values = _read(flat, cls.PARAMETERS, where)
        joints = values['joints']
        if not joints or not all(isinstance(j, str) for j in joints) \
                or len(set(joints)) != len(joints):
            raise ConfigError(f'{_name(where, "joints")!r} must be a non-empty list of '
                              f'distinct joint names, got {joints!r}')
        reject_unknown(flat, set(cls.PARAMETERS) | set(ignore)
                       | {f'{j}.{k}' for j in joints for k in cls.JOINT_PARAMETERS}, where)
        protocol = _checked(lambda: ct.check_protocol(values['protocol_version']),
                            where, 'protocol_version')
        _require(values, _REQUIREMENTS, where)
        if protocol == ct.PROTOCOL_1:
            _require(values, _LEGACY_REQUIREMENTS, where)
        if values['baud_rate'] not in BAUD_RATES[protocol]:
            raise ConfigError(f'{_name(where, "baud_rate")!r} = {values["baud_rate"]} is not '
                              f'usable with Protocol {protocol}; choose one of '
                              f'{BAUD_RATES[protocol]}')
        mode = values['operating_mode']
        ids: dict[int, str] = {}
        joint_configs = tuple(_joint(flat, joint, mode, ids, where) for joint in joints)
        recovery = RecoveryPolicy(values['recovery.action'], values['recovery.max_attempts'],
                                  values['recovery.reset_after'],
                                  values['recovery.boot_timeout'])
        scalars = {_FIELDS.get(key, key): value for key, value in values.items()
                   if key != 'joints' and not key.startswith('recovery.')}
        return cls(**{**scalars, 'protocol_version': protocol}, joints=joint_configs,
                   recovery=recovery)


def _joint(flat: Mapping[str, Any], joint: str, mode: str, ids: dict[int, str],
           where: str) -> JointConfig:
    """Read and check one joint's keys; ``ids`` collects the ids used so far."""
    jwhere = _name(where, joint)
    prefix = f'{joint}.'
    values = _read({k[len(prefix):]: v for k, v in flat.items() if k.startswith(prefix)},
                   BankConfig.JOINT_PARAMETERS, jwhere)
    servo_id = values['id']
    if not 0 <= servo_id <= ct.MAX_ID:
        raise ConfigError(f'{_name(jwhere, "id")!r} must be in 0..{ct.MAX_ID}, got {servo_id}')
    if servo_id in ids:
        raise ConfigError(f'{_name(jwhere, "id")!r} = {servo_id} is already used by '
                          f'{ids[servo_id]!r}')
    ids[servo_id] = joint
    limits = ct.POSITION_MODE_TICKS if mode == 'position' else ct.EXTENDED_POSITION_TICKS
    transmission = _checked(lambda: Transmission(values['ratio'], values['zero'], values['min'],
                                                 values['max'], limits), jwhere, 'ratio')
    ticks = {'zero': values['zero'], 'min': transmission.to_ticks(values['min']),
             'max': transmission.to_ticks(values['max'])}
    for key, tick in ticks.items():
        if not limits[0] <= tick <= limits[1]:
            given = f'{tick} is' if key == 'zero' else \
                f'{values[key]} rad maps to {tick:.0f} ticks,'
            raise ConfigError(f'{_name(jwhere, key)!r} = {given} outside the servo range '
                              f'{limits} in {mode} mode; change zero/ratio or use '
                              f'operating_mode extended_position')
    return JointConfig(joint, servo_id, transmission)


def _read(flat: Mapping[str, Any], spec: Mapping[str, tuple[type, Any]],
          where: str) -> dict[str, Any]:
    """Return every key of ``spec``, checked for its kind, or its default; None: required."""
    values = {}
    for key, (kind, default) in spec.items():
        if key in flat:
            values[key] = require(flat, key, kind, where)
        elif default is None:
            raise ConfigError(f'missing key {_name(where, key)!r}')
        else:
            values[key] = default
    return values


def _require(values: Mapping[str, Any],
             requirements: Mapping[str, tuple[Callable[[Any], bool], str]], where: str) -> None:
    for key, (acceptable, requirement) in requirements.items():
        if not acceptable(values[key]):
            raise ConfigError(f'{_name(where, key)!r} {requirement}, got {values[key]!r}')


def _name(where: str, key: str) -> str:
    return f'{where}.{key}' if where else key


def _checked(build: Callable[[], Any], where: str, key: str) -> Any:
    try:
        return build()
    except ConfigError:
        raise
    except ValueError as error:
        raise ConfigError(f'{_name(where, key)!r}: {error}') from error
