"""The simulated plant's parameters: the dataclasses and how they are read from a file.

:class:`PlantParameters` (and its parts) holds every constant of :mod:`spot_gripper.plant`;
:func:`load_plant_parameters` reads ``config/plant.yaml`` (``mock_hardware: ros__parameters:
plant:``), checked against :data:`PLANT_SPECS` (the same schema as the nodes' parameters):
every key but the two CSTMs optional, unknown keys and bad values raising
:class:`~spot_gripper.config.ConfigError` naming the key. Radians and seconds inside;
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
    flatten,
    load_yaml,
    node_parameters,
    parse_yaml,
    read_yaml_text,
)
from spot_gripper.cstm import BoucWenParameters
from spot_gripper.schema import ParamSpec, check_params, section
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


def _spec(default: Any, description: str, unit: str = '') -> ParamSpec:
    kind = int if isinstance(default, int) and not isinstance(default, bool) else float
    return ParamSpec(kind, default, description, unit=unit)


def _cstm_specs(arm: str) -> dict[str, ParamSpec]:
    shape = {key: ParamSpec(float, None, f'Bouc-Wen {key} of the {arm} arm (Eqs. 1-3)')
             for key in ('alpha1', 'alpha2', 'A', 'nu', 'delta')}
    return {**{f'{arm}.{key}': spec for key, spec in shape.items()},
            f'{arm}.play_deg': ParamSpec(float, None, f'output dead band of the {arm} arm, '
                                         'total width (deg)', unit='deg')}


#: The ``plant`` section, by its keys in the file (``servo.min_deg``...): defaults (the
#: dataclasses'; ``straight`` and ``bent`` have none, a file must give them) and units
#: (``*_deg`` keys converted to radians by the spec: the dataclass field is ``*_rad``). The
#: ranges and relations are the dataclasses' own checks.
PLANT_SPECS: dict[str, ParamSpec] = {
    'seed': _spec(0, 'default seed of the noise and trial variation'),
    'moment_arm_mm': _spec(10.0, 'tendon mm per joint radian'),
    'bent_arm_deg': _spec(90.0, 'shoulder = elbow = wrist angle of the bent arm', 'deg'),
    'servo.time_constant_s': _spec(0.03, 'servo position loop time constant (s)'),
    'servo.rate_limit_deg_s': _spec(300.0, 'servo rate limit (deg/s)', 'deg/s'),
    'servo.min_deg': _spec(-150.0, 'servo lower limit (deg)', 'deg'),
    'servo.max_deg': _spec(150.0, 'servo upper limit (deg)', 'deg'),
    'link.natural_frequency_rad_s': _spec(10.0, "link's natural frequency (rad/s)"),
    'link.damping_ratio': _spec(0.7, "link's damping ratio"),
    **_cstm_specs('straight'),
    **_cstm_specs('bent'),
    'moving.low_deg': _spec(0.0, 'low end of the sweep (deg)', 'deg'),
    'moving.high_deg': _spec(90.0, 'high end of the sweep (deg)', 'deg'),
    'moving.period_s': _spec(40.0, 'period of the sweep (s)'),
    'moving.start_s': _spec(20.0, 'start of the sweep (s)'),
    'moving.path_length_mm_per_rad': _spec(0.0, 'tendon released per rad of total bend'),
    'moving.play_reduction': _spec(0.0, 'how far the dead zones shrink while moving (0..1)'),
    'moving.jitter_deg': _spec(0.0, 'link jitter at full sweep speed, std (deg)', 'deg'),
    'moving.jitter_bandwidth_hz': _spec(2.0, 'bandwidth of the jitter (Hz)'),
    'measurement.noise_deg': _spec(0.1, 'joint angle noise, std (deg)', 'deg'),
    'measurement.latency_s': _spec(0.02, 'measurement latency (s): a time, the same delay '
                                   'at any sample period'),
    'variation.play_fraction': _spec(0.0, 'relative std of the play between trials'),
    'variation.zeta0_mm': _spec(0.0, 'initial hysteresis state, uniform in +-this (mm)'),
    'variation.zero_offset_deg': _spec(0.0, "std of the joint's zero after start-up (deg)",
                                       'deg'),
    'spring.rest_deg': _spec(-90.0, 'where the spring is relaxed (deg)', 'deg'),
    'spring.load_per_rad': _spec(0.3, 'servo load per rad'),
    'spring.nominal_deg': _spec(-57.5, 'where the play is as given (deg)', 'deg'),
    'spring.play_exponent': _spec(0.0, 'dead band ~ (spring torque)^-exponent'),
}

#: each sub-section and the frozen dataclass that holds it
_SECTIONS: dict[str, Any] = {
    'servo': ServoParameters, 'link': LinkParameters, 'moving': MovingArmParameters,
    'measurement': MeasurementParameters, 'variation': TrialVariation,
    'spring': SpringParameters,
}


def _field(key: str) -> str:
    """Return the dataclass field of a file key: ``min_deg`` -> ``min_rad`` (SI inside)."""
    return key.replace('_deg', '_rad')


def _built(kind: Any, values: Mapping[str, Any], where: str) -> Any:
    try:
        return kind(**{_field(key): value for key, value in values.items()})
    except ValueError as error:
        raise ConfigError(f'{where}: {error}') from error


def plant_parameters_from_mapping(params: Mapping[str, Any], where: str = 'plant'
                                  ) -> PlantParameters:
    """Build :class:`PlantParameters` from the ``plant`` mapping of a parameter file.

    Checked against :data:`PLANT_SPECS`: ``straight`` and ``bent`` are required, everything
    else has a default. Unknown keys and bad values raise
    :class:`~spot_gripper.config.ConfigError` naming the key path.
    """
    if not isinstance(params, Mapping):
        raise ConfigError(f'{where!r} must be a mapping, got {params!r}')
    flat = flatten(params)
    if 'measurement.latency_samples' in flat:
        raise ConfigError(f"key {where}.measurement.'latency_samples' is now "
                          f'{where}.measurement.latency_s, in seconds (one sample at 50 Hz is '
                          '0.02), so the delay does not change with the sample period')
    checked = check_params(PLANT_SPECS, flat, where)
    si = {key: PLANT_SPECS[key].si(value) for key, value in checked.items()}
    parts = {name: _built(kind, section(si, name), f'{where}.{name}')
             for name, kind in _SECTIONS.items()}
    for arm in ('straight', 'bent'):
        values = section(si, arm)
        play = values.pop('play_deg')
        parts[arm] = _built(FrictionCase, {'cstm': _built(BoucWenParameters, values,
                                                          f'{where}.{arm}'),
                                           'play_deg': play}, f'{where}.{arm}')
    return _built(PlantParameters, {**parts, 'moment_arm_mm': si['moment_arm_mm'],
                                    'bent_arm_deg': si['bent_arm_deg'], 'seed': si['seed']},
                  where)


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
