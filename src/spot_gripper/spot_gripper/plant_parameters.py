"""The simulated plant's parameters: the dataclasses and how they are read from a file.

:class:`PlantParameters` (and its parts) holds every constant of :mod:`spot_gripper.plant`;
:func:`load_plant_parameters` reads ``config/plant.yaml`` (``mock_hardware: ros__parameters:
plant:``), every key optional (the defaults are the dataclasses'), unknown keys and bad values
raising :class:`~spot_gripper.config.ConfigError` naming the key. Radians and seconds inside;
``*_deg`` and ``*_mm`` keys are named.
"""

from collections.abc import Mapping
from dataclasses import dataclass, field
import math
import os
from typing import Any

from spot_gripper.config import (
    ConfigError,
    config_path,
    load_yaml,
    node_parameters,
    parse_yaml,
    read_yaml_text,
    reject_unknown,
    require,
)
from spot_gripper.cstm import BoucWenParameters
from spot_gripper.yaml_text import replace_values


@dataclass(frozen=True)
class ServoParameters:
    """The MX-28 position loop, in joint-equivalent radians."""

    time_constant_s: float = 0.03
    rate_limit_rad_s: float = math.radians(300.0)
    min_rad: float = math.radians(-150.0)
    max_rad: float = math.radians(150.0)

    def __post_init__(self) -> None:
        _positive(self, 'time_constant_s', 'rate_limit_rad_s')
        if not self.max_rad > self.min_rad:
            raise ValueError('servo max must be greater than servo min')


@dataclass(frozen=True)
class LinkParameters:
    """The link's response to the tendon, a second-order system."""

    natural_frequency_rad_s: float = 10.0
    damping_ratio: float = 0.7

    def __post_init__(self) -> None:
        _positive(self, 'natural_frequency_rad_s', 'damping_ratio')


@dataclass(frozen=True)
class FrictionCase:
    """The CSTM and the output play in one static arm configuration."""

    cstm: BoucWenParameters
    play_rad: float

    def __post_init__(self) -> None:
        if not (math.isfinite(self.play_rad) and self.play_rad >= 0.0):
            raise ValueError(f'play must be >= 0, got {self.play_rad!r}')


@dataclass(frozen=True)
class MovingArmParameters:
    """How the arm sweeps in the ``moving`` configuration, and what the motion does."""

    low_rad: float = 0.0
    high_rad: float = math.radians(90.0)
    period_s: float = 40.0
    start_s: float = 20.0
    path_length_mm_per_rad: float = 0.0
    play_reduction: float = 0.0
    jitter_rad: float = 0.0
    jitter_bandwidth_hz: float = 2.0

    def __post_init__(self) -> None:
        _positive(self, 'period_s', 'jitter_bandwidth_hz')
        if not 0.0 <= self.play_reduction <= 1.0:
            raise ValueError('moving.play_reduction must be within [0, 1]')
        if not self.jitter_rad >= 0.0:
            raise ValueError('moving.jitter must be >= 0')


@dataclass(frozen=True)
class MeasurementParameters:
    """PhaseSpace-like measurement of the joint angles.

    ``latency_s`` is a time, so the physical delay is the same at any sample period: a plant
    sampled at ``dt`` measures the state :meth:`latency_samples` samples old (the nearest
    whole number; one sample at the paper's 50 Hz by default).
    """

    noise_rad: float = math.radians(0.1)
    latency_s: float = 0.02

    def __post_init__(self) -> None:
        if not self.noise_rad >= 0.0:
            raise ValueError('measurement noise must be >= 0')
        if not (math.isfinite(self.latency_s) and 0.0 <= self.latency_s <= MAX_LATENCY_S):
            raise ValueError(f'measurement latency_s must be within [0, {MAX_LATENCY_S:g}] s, '
                             f'got {self.latency_s!r}')

    def latency_samples(self, dt: float) -> int:
        """Return the latency in samples of ``dt`` s: the nearest whole number (halves up)."""
        return int(math.floor(self.latency_s / dt + 0.5 + 1e-9))


#: The longest measurement latency a plant file may state (s).
MAX_LATENCY_S = 1.0


@dataclass(frozen=True)
class TrialVariation:
    """What differs between trials (each drawn once per reset).

    ``play_fraction``: relative std of the play; ``zeta0_mm``: the initial hysteresis state,
    uniform in +-this; ``zero_offset_rad``: std of the joint's zero after the start-up (the
    tendon's pretension differs from one power-up to the next), which stays for the trial.
    """

    play_fraction: float = 0.0
    zeta0_mm: float = 0.0
    zero_offset_rad: float = 0.0

    def __post_init__(self) -> None:
        if not (self.play_fraction >= 0.0 and self.zeta0_mm >= 0.0
                and self.zero_offset_rad >= 0.0):
            raise ValueError('variation values must be >= 0')


@dataclass(frozen=True)
class SpringParameters:
    """The joint's torsion spring: its pull on the servo, and how it sizes the dead band.

    The spring opens the joint against the friction; the further open, the weaker its torque
    (``angle - rest_rad``), so the dead band grows: the play is scaled by
    ``((nominal_rad - rest_rad) / (angle - rest_rad)) ** play_exponent`` (0: no effect).
    """

    rest_rad: float = math.radians(-90.0)
    load_per_rad: float = 0.3
    nominal_rad: float = math.radians(-57.5)
    play_exponent: float = 0.0

    def __post_init__(self) -> None:
        if not self.nominal_rad > self.rest_rad:
            raise ValueError('spring nominal angle must be above its rest angle')
        if not self.play_exponent >= 0.0:
            raise ValueError('spring play_exponent must be >= 0')


@dataclass(frozen=True)
class PlantParameters:
    """Everything the simulated gripper needs (shared by the four gripper joints)."""

    straight: FrictionCase
    bent: FrictionCase
    moment_arm_mm: float = 10.0
    servo: ServoParameters = field(default_factory=ServoParameters)
    link: LinkParameters = field(default_factory=LinkParameters)
    bent_arm_rad: float = math.radians(90.0)
    moving: MovingArmParameters = field(default_factory=MovingArmParameters)
    measurement: MeasurementParameters = field(default_factory=MeasurementParameters)
    variation: TrialVariation = field(default_factory=TrialVariation)
    spring: SpringParameters = field(default_factory=SpringParameters)
    seed: int = 0

    def __post_init__(self) -> None:
        _positive(self, 'moment_arm_mm', 'bent_arm_rad')


def _positive(obj: Any, *names: str) -> None:
    for name in names:
        value = getattr(obj, name)
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0.0):
            raise ValueError(f'{name} must be > 0, got {value!r}')


def _deg(params: Mapping[str, Any], key: str, where: str, default: float) -> float:
    return math.radians(require(params, key, float, where)) if key in params else default


def _float(params: Mapping[str, Any], key: str, where: str, default: float) -> float:
    return require(params, key, float, where) if key in params else default


def _section(params: Mapping[str, Any], key: str, where: str) -> Mapping[str, Any]:
    if key not in params:
        return {}
    value = params[key]
    if not isinstance(value, Mapping):
        raise ConfigError(f'key {where}.{key!r} must be a mapping')
    return value


def _friction_case(params: Mapping[str, Any], where: str) -> FrictionCase:
    reject_unknown(params, {'alpha1', 'alpha2', 'A', 'nu', 'delta', 'play_deg'}, where)
    try:
        cstm = BoucWenParameters(**{k: require(params, k, float, where)
                                    for k in ('alpha1', 'alpha2', 'A', 'nu', 'delta')})
        return FrictionCase(cstm, math.radians(require(params, 'play_deg', float, where)))
    except ValueError as error:
        if isinstance(error, ConfigError):
            raise
        raise ConfigError(f'{where}: {error}') from error


_PLANT_KEYS = frozenset({'seed', 'moment_arm_mm', 'servo', 'link', 'straight', 'bent',
                         'bent_arm_deg', 'moving', 'measurement', 'variation', 'spring'})


def plant_parameters_from_mapping(params: Mapping[str, Any], where: str = 'plant'
                                  ) -> PlantParameters:
    """Build :class:`PlantParameters` from the ``plant`` mapping of a parameter file.

    ``straight`` and ``bent`` are required; everything else has a default. Unknown keys and
    bad values raise :class:`~spot_gripper.config.ConfigError` naming the key path.
    """
    reject_unknown(params, _PLANT_KEYS, where)
    for key in ('straight', 'bent'):
        if key not in params:
            raise ConfigError(f'missing key {where}.{key!r}')
    try:
        servo_p = _section(params, 'servo', where)
        w = f'{where}.servo'
        reject_unknown(servo_p, {'time_constant_s', 'rate_limit_deg_s', 'min_deg', 'max_deg'}, w)
        d = ServoParameters()
        servo = ServoParameters(
            time_constant_s=_float(servo_p, 'time_constant_s', w, d.time_constant_s),
            rate_limit_rad_s=_deg(servo_p, 'rate_limit_deg_s', w, d.rate_limit_rad_s),
            min_rad=_deg(servo_p, 'min_deg', w, d.min_rad),
            max_rad=_deg(servo_p, 'max_deg', w, d.max_rad))
        link_p = _section(params, 'link', where)
        w = f'{where}.link'
        reject_unknown(link_p, {'natural_frequency_rad_s', 'damping_ratio'}, w)
        dl = LinkParameters()
        link = LinkParameters(
            natural_frequency_rad_s=_float(link_p, 'natural_frequency_rad_s', w,
                                           dl.natural_frequency_rad_s),
            damping_ratio=_float(link_p, 'damping_ratio', w, dl.damping_ratio))
        mov_p = _section(params, 'moving', where)
        w = f'{where}.moving'
        reject_unknown(mov_p, {'low_deg', 'high_deg', 'period_s', 'start_s',
                               'path_length_mm_per_rad', 'play_reduction', 'jitter_deg',
                               'jitter_bandwidth_hz'}, w)
        dm = MovingArmParameters()
        moving = MovingArmParameters(
            low_rad=_deg(mov_p, 'low_deg', w, dm.low_rad),
            high_rad=_deg(mov_p, 'high_deg', w, dm.high_rad),
            period_s=_float(mov_p, 'period_s', w, dm.period_s),
            start_s=_float(mov_p, 'start_s', w, dm.start_s),
            path_length_mm_per_rad=_float(mov_p, 'path_length_mm_per_rad', w,
                                          dm.path_length_mm_per_rad),
            play_reduction=_float(mov_p, 'play_reduction', w, dm.play_reduction),
            jitter_rad=_deg(mov_p, 'jitter_deg', w, dm.jitter_rad),
            jitter_bandwidth_hz=_float(mov_p, 'jitter_bandwidth_hz', w,
                                       dm.jitter_bandwidth_hz))
        meas_p = _section(params, 'measurement', where)
        w = f'{where}.measurement'
        if 'latency_samples' in meas_p:
            raise ConfigError(f"key {w}.'latency_samples' is now {w}.latency_s, in seconds (one "
                              'sample at 50 Hz is 0.02), so the delay does not change with the '
                              'sample period')
        reject_unknown(meas_p, {'noise_deg', 'latency_s'}, w)
        dme = MeasurementParameters()
        measurement = MeasurementParameters(
            noise_rad=_deg(meas_p, 'noise_deg', w, dme.noise_rad),
            latency_s=_float(meas_p, 'latency_s', w, dme.latency_s))
        var_p = _section(params, 'variation', where)
        w = f'{where}.variation'
        reject_unknown(var_p, {'play_fraction', 'zeta0_mm', 'zero_offset_deg'}, w)
        variation = TrialVariation(
            play_fraction=_float(var_p, 'play_fraction', w, 0.0),
            zeta0_mm=_float(var_p, 'zeta0_mm', w, 0.0),
            zero_offset_rad=_deg(var_p, 'zero_offset_deg', w, 0.0))
        spring_p = _section(params, 'spring', where)
        w = f'{where}.spring'
        reject_unknown(spring_p, {'rest_deg', 'load_per_rad', 'nominal_deg', 'play_exponent'},
                       w)
        ds = SpringParameters()
        spring = SpringParameters(
            rest_rad=_deg(spring_p, 'rest_deg', w, ds.rest_rad),
            load_per_rad=_float(spring_p, 'load_per_rad', w, ds.load_per_rad),
            nominal_rad=_deg(spring_p, 'nominal_deg', w, ds.nominal_rad),
            play_exponent=_float(spring_p, 'play_exponent', w, ds.play_exponent))
        return PlantParameters(
            straight=_friction_case(_section(params, 'straight', where), f'{where}.straight'),
            bent=_friction_case(_section(params, 'bent', where), f'{where}.bent'),
            moment_arm_mm=_float(params, 'moment_arm_mm', where, 10.0),
            servo=servo, link=link,
            bent_arm_rad=_deg(params, 'bent_arm_deg', where, math.radians(90.0)),
            moving=moving, measurement=measurement, variation=variation,
            spring=spring,
            seed=require(params, 'seed', int, where) if 'seed' in params else 0)
    except ConfigError:
        raise
    except ValueError as error:
        raise ConfigError(f'{where}: {error}') from error


def load_plant_parameters(path: str | os.PathLike | None = None,
                          node_name: str = 'mock_hardware') -> PlantParameters:
    """Load the plant from a parameter file (default ``config/plant.yaml``).

    The file holds ``<node_name>: ros__parameters: plant: {...}``.
    """
    source = path if path is not None else config_path('plant.yaml')
    section = node_parameters(load_yaml(source), node_name, str(source))
    if 'plant' not in section:
        raise ConfigError(f'{source}: missing key {node_name}.ros__parameters.plant')
    plant = section['plant']
    if not isinstance(plant, Mapping):
        raise ConfigError(f'{source}: key plant must be a mapping')
    return plant_parameters_from_mapping(plant)


def plant_text_with(path: str | os.PathLike, values: Mapping[str, float], header: str = '',
                    node_name: str = 'mock_hardware') -> str:
    """Return the text of the plant file ``path`` with some of its values replaced.

    ``values`` maps ``'<section>.<key>'`` under ``plant`` to the value in the file's unit
    (``'straight.nu'``, ``'bent.play_deg'``, ``'link.damping_ratio'``,
    ``'measurement.latency_s'``). Each value is replaced on its own line, so every other key,
    the comments and the file's node key stay as they are; ``header`` (comment lines) takes
    the place of the file's own leading comments (they describe the file copied, not the
    copy). The result is checked by loading it: :class:`ConfigError` if the file's layout
    does not allow the edit.
    """
    sections: dict[str, dict[str, float]] = {}
    for name, value in values.items():
        section, _, key = name.partition('.')
        if not key:
            raise ConfigError(f'{name!r}: a plant value is named <section>.<key>')
        sections.setdefault(section, {})[key] = float(value)
    lines = read_yaml_text(path).splitlines(keepends=True)
    while lines and lines[0].startswith('#'):
        lines.pop(0)
    text = ''.join(lines)
    for section, keys in sections.items():
        text = replace_values(text, ('plant', section), keys, str(path))
    document = parse_yaml(header + text, str(path))
    section_params = node_parameters(document, node_name, str(path))
    plant = section_params.get('plant', {})
    plant_parameters_from_mapping(plant)
    for section, keys in sections.items():
        for key, value in keys.items():
            if plant.get(section, {}).get(key) != value:
                raise ConfigError(f'{path}: {section}.{key} could not be replaced in place')
    return header + text
