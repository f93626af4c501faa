"""The reference trajectories of the paper's experiments (Table 2, Sec. V.B.1).

Both maneuvers hold ``r = 0`` for ``0 <= t < start_s`` (20 s: the ground-truth system boots and
the controller is switched on at ``start_s``), then run a transient phase that oscillates
between ``upper`` (-45 deg) and ``lower`` (-70 deg), and end at ``duration_s`` (500 s).

- ``sine``: the transient phase lasts to the end.
- ``hold``: the transient phase lasts ``transient_cycles`` whole cycles, then the reference
  holds ``steady`` (-45 deg) to the end (the steady-state phase).

Signs: gripper angles are positive in the closing direction (paper Sec. V.A.2), and the
paper's Table 2 values are already in that convention: -45 deg and -70 deg are *opened*
positions, and going from -45 deg towards -70 deg opens the gripper further (the torsion
springs drive that direction, the tendons the other). The values are used as printed.

"Oscillations ... at a frequency of 5 deg/s" is read by default as a sinusoid whose angular
frequency is 5 deg/s (period 72 s), starting at the upper limit::

    r(t) = m + a cos(w (t - start_s)),  m = (upper + lower) / 2,  a = (upper - lower) / 2

(``speed_meaning: angular_frequency``). The alternative reading, ``ramp_rate``, is a triangle
wave moving at 5 deg/s between the limits (a 10 s cycle for 25 deg). Only the first reading
gives the paper's PID lag and error; the choice is a parameter.

Angles are radians inside; the parameter file uses ``*_deg`` keys.
"""

from collections.abc import Mapping
from dataclasses import dataclass, replace
import math
import os
from typing import Any

import numpy as np

from spot_gripper.config import ConfigError, config_path, flatten, load_yaml, node_parameters
from spot_gripper.joints import GRIPPER_JOINTS, check_gripper_joint
from spot_gripper.schema import NodeSchema, ParamSpec
from spot_gripper.topics import ENABLE_SERVICE
from spot_gripper.topics import MANEUVERS as MANEUVER_KINDS

SPEED_MEANINGS: tuple[str, ...] = ('angular_frequency', 'ramp_rate')


@dataclass(frozen=True)
class ManeuverParameters:
    """The timing and angles of one maneuver (radians, seconds).

    Attributes
    ----------
    kind
        ``'hold'`` or ``'sine'``.
    start_s
        End of the initial zero hold; the controller is switched on here.
    duration_s
        End of the experiment.
    initial_rad
        Reference before ``start_s``.
    upper_rad, lower_rad
        The limits of the transient phase (``upper_rad > lower_rad``).
    speed_rad_s
        The "5 deg/s" of the paper, in rad/s.
    speed_meaning
        ``'angular_frequency'`` (sinusoid) or ``'ramp_rate'`` (triangle wave).
    transient_cycles
        Whole cycles of the transient phase in the hold maneuver.
    steady_rad
        The hold maneuver's steady-state reference.
    joints
        The gripper joints that follow the maneuver; the others hold ``initial_rad``.
    publish_rate_hz
        How often a node publishes the reference (not used by the core).

    """

    kind: str = 'hold'
    start_s: float = 20.0
    duration_s: float = 500.0
    initial_rad: float = 0.0
    upper_rad: float = math.radians(-45.0)
    lower_rad: float = math.radians(-70.0)
    speed_rad_s: float = math.radians(5.0)
    speed_meaning: str = 'angular_frequency'
    transient_cycles: int = 4
    steady_rad: float = math.radians(-45.0)
    joints: tuple[str, ...] = ('left_proximal',)
    publish_rate_hz: float = 50.0

    def __post_init__(self) -> None:
        if self.kind not in MANEUVER_KINDS:
            raise ValueError(f'maneuver kind must be one of {MANEUVER_KINDS}, got {self.kind!r}')
        if self.speed_meaning not in SPEED_MEANINGS:
            raise ValueError(
                f'speed_meaning must be one of {SPEED_MEANINGS}, got {self.speed_meaning!r}')
        if not self.start_s >= 0.0:
            raise ValueError(f'start_s must be >= 0, got {self.start_s!r}')
        if not self.duration_s > self.start_s:
            raise ValueError('duration_s must be greater than start_s')
        if not self.upper_rad > self.lower_rad:
            raise ValueError('upper must be greater than lower')
        if not self.speed_rad_s > 0.0:
            raise ValueError(f'speed must be > 0, got {self.speed_rad_s!r}')
        if self.transient_cycles < 1:
            raise ValueError('transient_cycles must be >= 1')
        if not self.publish_rate_hz > 0.0:
            raise ValueError('publish_rate_hz must be > 0')
        for joint in self.joints:
            check_gripper_joint(joint)


class Maneuver:
    """A reference trajectory ``r(t)`` of Table 2.

    Parameters
    ----------
    params
        The maneuver's timing and angles.

    """

    def __init__(self, params: ManeuverParameters | None = None) -> None:
        self.params = params if params is not None else ManeuverParameters()
        p = self.params
        self._mean = 0.5 * (p.upper_rad + p.lower_rad)
        self._amplitude = 0.5 * (p.upper_rad - p.lower_rad)
        if p.speed_meaning == 'angular_frequency':
            self.period_s = 2.0 * math.pi / p.speed_rad_s
        else:
            self.period_s = 2.0 * (p.upper_rad - p.lower_rad) / p.speed_rad_s

    @property
    def kind(self) -> str:
        """The maneuver's kind, ``'hold'`` or ``'sine'``."""
        return self.params.kind

    @property
    def start_s(self) -> float:
        """When the controller is switched on and the transient phase starts (s)."""
        return self.params.start_s

    @property
    def duration_s(self) -> float:
        """When the experiment ends (s)."""
        return self.params.duration_s

    def transient_window(self) -> tuple[float, float]:
        """Return ``(t_start, t_end)`` of the transient (oscillating) phase, seconds.

        A maneuver cut short (``duration_s`` before the last cycle ends) ends inside it.
        """
        p = self.params
        return p.start_s, min(p.duration_s, self._transient_end())

    def _transient_end(self) -> float:
        """Return when the oscillation gives way to the steady phase (inf for ``sine``)."""
        p = self.params
        if p.kind == 'sine':
            return math.inf
        return p.start_s + p.transient_cycles * self.period_s

    def steady_window(self) -> tuple[float, float] | None:
        """Return ``(t_start, t_end)`` of the steady-state phase, or None if there is none."""
        if self.params.kind == 'sine':
            return None
        _, end = self.transient_window()
        if end >= self.params.duration_s:
            return None
        return end, self.params.duration_s

    def controller_on(self, t: float) -> bool:
        """Return True once the controller is switched on (``t >= start_s``)."""
        return t >= self.params.start_s

    def reference(self, t: float) -> float:
        """Return the reference angle (rad) of the maneuver's joints at time ``t`` (s)."""
        return float(self.references(np.asarray([t], dtype=float))[0])

    def references(self, t: np.ndarray) -> np.ndarray:
        """Return the reference angles (rad) at the times ``t`` (s), vectorised."""
        p = self.params
        t = np.asarray(t, dtype=float)
        tau = t - p.start_s
        w = 2.0 * math.pi / self.period_s
        if p.speed_meaning == 'angular_frequency':
            wave = self._mean + self._amplitude * np.cos(w * tau)
        else:
            # triangle wave: upper at tau = 0, lower at half a cycle
            phase = np.mod(tau / self.period_s, 1.0)
            wave = p.upper_rad - 2.0 * self._amplitude * (1.0 - np.abs(1.0 - 2.0 * phase))
        r = np.where(tau < 0.0, p.initial_rad, wave)
        if p.kind == 'hold':
            # the phase boundary of the whole maneuver, not the end of a shortened one: a
            # run cut short must not end on a jump to the steady reference
            r = np.where(t >= self._transient_end(), p.steady_rad, r)
        return r

    def joint_references(self, t: float,
                         joints: tuple[str, ...] = GRIPPER_JOINTS) -> dict[str, float]:
        """Return ``{joint: reference}`` at ``t``: the maneuver's joints move, the rest hold."""
        value = self.reference(t)
        return {j: (value if j in self.params.joints else self.params.initial_rad)
                for j in joints}


_DEFAULTS = ManeuverParameters()
# file key -> ManeuverParameters field, for the keys given in degrees
_DEG_KEYS = {'initial_deg': 'initial_rad', 'upper_deg': 'upper_rad', 'lower_deg': 'lower_rad',
             'speed_deg_s': 'speed_rad_s', 'steady_deg': 'steady_rad'}


def _degrees(key: str) -> float:
    return math.degrees(getattr(_DEFAULTS, _DEG_KEYS[key]))


#: The ``maneuver`` node's parameters (every one read-only; the defaults are the paper's, from
#: :class:`ManeuverParameters`). ``config/maneuver.yaml`` writes the first group; the last
#: three are the node's own.
MANEUVER_SCHEMA = NodeSchema('maneuver', {
    'kind': ParamSpec(str, _DEFAULTS.kind, 'Table 2 maneuver', choices=MANEUVER_KINDS,
                      read_only=True),
    'joints': ParamSpec('strings', list(_DEFAULTS.joints), 'gripper joints that follow the '
                        'maneuver; the others hold initial_deg', choices=GRIPPER_JOINTS,
                        unique=True, read_only=True),
    'publish_rate_hz': ParamSpec(float, _DEFAULTS.publish_rate_hz, 'reference rate in real '
                                 'time, Hz', minimum=0.0, min_open=True, read_only=True),
    'start_s': ParamSpec(float, _DEFAULTS.start_s, 'end of the zero hold; controller ON here, s',
                         minimum=0.0, read_only=True),
    'duration_s': ParamSpec(float, _DEFAULTS.duration_s, 'end of the experiment, s',
                            read_only=True),
    'initial_deg': ParamSpec(float, _degrees('initial_deg'), 'reference before start_s, deg',
                             read_only=True),
    'upper_deg': ParamSpec(float, _degrees('upper_deg'), 'upper limit of the transient, deg',
                           read_only=True),
    'lower_deg': ParamSpec(float, _degrees('lower_deg'), 'lower limit of the transient, deg',
                           read_only=True),
    'speed_deg_s': ParamSpec(float, _degrees('speed_deg_s'), 'the paper\'s "5 deg/s", deg/s',
                             minimum=0.0, min_open=True, read_only=True),
    'speed_meaning': ParamSpec(str, _DEFAULTS.speed_meaning, 'how "5 deg/s" is read: a '
                               'sinusoid\'s angular frequency or a triangle wave\'s rate',
                               choices=SPEED_MEANINGS, read_only=True),
    'transient_cycles': ParamSpec(int, _DEFAULTS.transient_cycles, 'hold: cycles before the '
                                  'steady state', minimum=1, read_only=True),
    'steady_deg': ParamSpec(float, _degrees('steady_deg'), 'hold: steady-state reference, deg',
                            read_only=True),
    'switch_controller': ParamSpec(bool, True, 'switch the controller OFF before start_s and '
                                   'ON at start_s', read_only=True),
    'controller_enable_service': ParamSpec(str, ENABLE_SERVICE, 'std_srvs/SetBool service of '
                                           'the controller ON/OFF switch', read_only=True),
    'exit_when_done': ParamSpec(bool, True, 'exit once duration_s is reached', read_only=True),
})


def maneuver_from_parameters(params: Mapping[str, Any], where: str = 'maneuver'
                             ) -> ManeuverParameters:
    """Build :class:`ManeuverParameters` from a ``maneuver`` node's parameters.

    ``params`` is flat (dotted names) and checked against :data:`MANEUVER_SCHEMA`: every key
    is optional (the defaults are the paper's); unknown keys and bad values raise
    :class:`~spot_gripper.config.ConfigError` naming the key.
    """
    return maneuver_from_values(MANEUVER_SCHEMA.check(params, where), where)


def maneuver_from_values(values: Mapping[str, Any], where: str = 'maneuver'
                         ) -> ManeuverParameters:
    """Build :class:`ManeuverParameters` from values :data:`MANEUVER_SCHEMA` has checked.

    Raises :class:`~spot_gripper.config.ConfigError` for values that do not make a maneuver
    together (e.g. ``duration_s`` not after ``start_s``).
    """
    fields: dict[str, Any] = {target: math.radians(values[key])
                              for key, target in _DEG_KEYS.items()}
    for key in ('kind', 'speed_meaning', 'transient_cycles', 'start_s', 'duration_s',
                'publish_rate_hz'):
        fields[key] = values[key]
    fields['joints'] = tuple(values['joints'])
    try:
        return ManeuverParameters(**fields)
    except ValueError as error:
        raise ConfigError(f'{where}: {error}') from error


def load_maneuver(path: str | os.PathLike | None = None, kind: str | None = None,
                  **overrides: Any) -> Maneuver:
    """Load a maneuver from a parameter file (default ``config/maneuver.yaml``).

    Parameters
    ----------
    path
        A file with a ``maneuver: ros__parameters:`` section.
    kind
        Override the file's ``kind`` (``'hold'`` or ``'sine'``).
    **overrides
        Further :class:`ManeuverParameters` fields to replace (e.g. ``duration_s=100.0``).

    """
    source = path if path is not None else config_path('maneuver.yaml')
    section = node_parameters(load_yaml(source), 'maneuver', str(source))
    params = maneuver_from_parameters(flatten(section), str(source))
    if kind is not None:
        overrides['kind'] = kind
    if overrides:
        try:
            params = replace(params, **overrides)
        except ValueError as error:
            raise ConfigError(str(error)) from error
    return Maneuver(params)


__all__ = ['MANEUVER_KINDS', 'MANEUVER_SCHEMA', 'SPEED_MEANINGS', 'Maneuver', 'ManeuverParameters',
           'load_maneuver', 'maneuver_from_parameters', 'maneuver_from_values']
