"""The joint estimator's logic without ROS: marker frames in, joint estimates and counters out.

:class:`MarkerEstimator` takes one PhaseSpace frame as plain arrays (LED ids, condition,
positions in metres) and its capture stamp, fits the base pose to the base LEDs, evaluates
paper Eqs. 54-64 (:mod:`spot_gripper.kinematics`) and filters the joint velocities on the
capture stamps (:mod:`spot_gripper.estimation`). It returns a :class:`JointEstimate`, or
raises :class:`MalformedFrameError` (the frame does not fit the geometry: an LED id twice, a shape
mismatch) or :class:`~spot_gripper.estimation.StampOrderError` (a stamp not after the last
one's); either way the frame is counted and changes nothing else. A joint whose LEDs are
untracked is NaN, never a stale value; a base pose that cannot be fitted is counted.

:meth:`MarkerEstimator.take_window` closes one reporting window (arrivals, the capture stamps
of the estimated frames, the problems of the window) and :func:`window_health` turns it into
the level, message and values the node's ``/diagnostics`` carries.

:data:`JOINT_ESTIMATOR_SCHEMA` is the ``joint_estimator`` node's parameters (the read-only
``geometry.*`` keys of ``config/geometry.yaml``, whose defaults are that file's, and the
estimator's own); :func:`estimator_from_parameters` builds the estimator from them.
"""

from collections import Counter
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field, replace
import math
from typing import Any

from numpy.typing import ArrayLike

from spot_gripper.config import ConfigError
from spot_gripper.estimation import JointVelocityEstimator, StampOrderError
from spot_gripper.geometry import GEOMETRY_SPECS, Geometry, geometry_from_values
from spot_gripper.joints import ALL_JOINTS
from spot_gripper.kinematics import BasePose, joint_angles, marker_frame_points
from spot_gripper.schema import NodeSchema, ParamSpec, section
from spot_gripper.topics import BASE_POSE_TOPIC, JOINT_STATES_TOPIC

__all__ = ['JOINT_ESTIMATOR_SCHEMA', 'EstimationCounts', 'EstimationWindow', 'Health',
           'JointEstimate', 'MalformedFrameError', 'MarkerEstimator', 'StampOrderError',
           'check_joints', 'estimator_from_parameters', 'estimator_from_values', 'window_health']


class MalformedFrameError(ValueError):
    """A marker frame that cannot be read as the geometry's LEDs."""


@dataclass(frozen=True)
class JointEstimate:
    """One frame's estimate: angles (rad) and velocities (rad/s) of the chosen joints.

    ``new_time_base`` is true for the frame that started a new time base of the stamps
    (the velocity filters restarted there).
    """

    stamp_s: float
    positions: dict[str, float]
    velocities: dict[str, float]
    base: BasePose
    untracked: tuple[int, ...]
    new_time_base: bool = False


@dataclass
class EstimationCounts:
    """Frames by fate: estimated, malformed, out of order; base pose lost; untracked LEDs.

    ``untracked`` counts, per LED id, the estimated frames in which it was untracked.
    """

    frames: int = 0
    malformed: int = 0
    out_of_order: int = 0
    base_lost: int = 0
    time_base_changes: int = 0
    untracked: Counter[int] = field(default_factory=Counter)

    @property
    def received(self) -> int:
        """Return every frame handed to the estimator, whatever became of it."""
        return self.frames + self.malformed + self.out_of_order


@dataclass
class EstimationWindow:
    """One reporting window: from ``start_s`` to ``end_s`` of the caller's clock."""

    start_s: float
    end_s: float = math.nan
    counts: EstimationCounts = field(default_factory=EstimationCounts)
    #: capture stamps of the frames estimated since the last new time base in the window
    stamps: list[float] = field(default_factory=list)

    @property
    def arrival_rate_hz(self) -> float:
        """Return the frames received per second of the caller's clock (0 for no time)."""
        elapsed = self.end_s - self.start_s
        return self.counts.received / elapsed if elapsed > 0.0 else 0.0

    @property
    def capture_rate_hz(self) -> float:
        """Return the frame rate from the capture stamps (NaN with fewer than two)."""
        stamps = self.stamps
        span = stamps[-1] - stamps[0] if len(stamps) > 1 else 0.0
        return (len(stamps) - 1) / span if span > 0.0 else math.nan


@dataclass(frozen=True)
class Health:
    """A status to report: ``level`` ``ok``, ``warn`` or ``error``, a message, values."""

    level: str
    message: str
    values: dict[str, object]


def check_joints(names: Iterable[str]) -> tuple[str, ...]:
    """Return ``names`` as a tuple of distinct known joints; raise ConfigError otherwise."""
    names = tuple(names)
    unknown = [n for n in names if n not in ALL_JOINTS]
    if unknown:
        raise ConfigError(f"parameter 'joints': unknown joint(s) {unknown}; expected "
                          f'some of {list(ALL_JOINTS)}')
    if not names or len(set(names)) != len(names):
        raise ConfigError(f"parameter 'joints' must list distinct joints, got {list(names)}")
    return names


class MarkerEstimator:
    """Joint angles (Eqs. 54-64) and filtered velocities from marker frames.

    Parameters
    ----------
    geometry
        The LED map and link lengths.
    joints
        The joints to estimate, in order (see :func:`check_joints`).
    cutoff_hz, max_gap_s
        The velocity filter's cut-off (Hz) and longest stamp gap (s) it differentiates across.
    min_base_markers, max_base_residual_m
        Fewest base LEDs to fit the base pose from, and the largest RMS residual (m) accepted.
    start_s
        The caller's clock at the start of the first reporting window.

    """

    def __init__(self, geometry: Geometry, joints: Iterable[str] = ALL_JOINTS,
                 cutoff_hz: float = 5.0, max_gap_s: float = 0.5, min_base_markers: int = 3,
                 max_base_residual_m: float = math.inf, start_s: float = 0.0) -> None:
        self.geometry = geometry
        self.joints = check_joints(joints)
        if min_base_markers > len(geometry.base_markers):
            raise ConfigError(
                f"parameter 'base_pose.min_markers' is {min_base_markers}, but the "
                f'geometry has only {len(geometry.base_markers)} base LEDs')
        self.min_base_markers = min_base_markers
        self.max_base_residual_m = max_base_residual_m
        self._velocity = JointVelocityEstimator(self.joints, cutoff_hz, max_gap_s)
        self.totals = EstimationCounts()
        self.last_untracked: tuple[int, ...] = ()
        self._window = EstimationWindow(start_s)

    @property
    def cutoff_hz(self) -> float:
        """Return the velocity low-pass cut-off (Hz); setting it keeps the filters' state."""
        return self._velocity.cutoff_hz

    @cutoff_hz.setter
    def cutoff_hz(self, value: float) -> None:
        self._velocity.cutoff_hz = value

    @property
    def max_gap_s(self) -> float:
        """Return the longest stamp gap (s) the velocity filters differentiate across."""
        return self._velocity.max_gap_s

    @max_gap_s.setter
    def max_gap_s(self, value: float) -> None:
        self._velocity.max_gap_s = value

    def _count(self, name: str) -> None:
        for counts in (self.totals, self._window.counts):
            setattr(counts, name, getattr(counts, name) + 1)

    def reject_malformed(self) -> None:
        """Count a frame the caller could not even unpack as malformed."""
        self._count('malformed')

    def estimate(self, stamp_s: float, ids: ArrayLike, cond: ArrayLike,
                 xyz_m: ArrayLike) -> JointEstimate:
        """Estimate the joints from one frame captured at ``stamp_s`` (s).

        ``ids``, ``cond``, ``xyz_m``: LED ids, condition (<= 0 untracked), positions (N, 3)
        in metres. Raises :class:`MalformedFrameError` or :class:`StampOrderError`, counted.
        """
        try:
            points, base, untracked = marker_frame_points(
                ids, cond, xyz_m, self.geometry, self.min_base_markers,
                self.max_base_residual_m)
        except ValueError as error:
            self._count('malformed')
            raise MalformedFrameError(str(error)) from error
        angles = joint_angles(points, base.yaw, self.geometry)
        changes = self._velocity.time_base_changes
        try:
            velocities = self._velocity.update(stamp_s, angles)
        except StampOrderError:
            self._count('out_of_order')
            raise
        new_time_base = self._velocity.time_base_changes != changes
        if new_time_base:
            self.totals.time_base_changes = self._velocity.time_base_changes
            self._window.counts.time_base_changes += 1
            self._window.stamps.clear()
        self._count('frames')
        self._window.stamps.append(stamp_s)
        if not base.valid:
            self._count('base_lost')
        self.last_untracked = untracked
        if untracked:
            self.totals.untracked.update(untracked)
            self._window.counts.untracked.update(untracked)
        return JointEstimate(stamp_s, {n: angles[n] for n in self.joints},
                             {n: velocities[n] for n in self.joints}, base,
                             untracked, new_time_base)

    def take_window(self, now_s: float) -> EstimationWindow:
        """Close the reporting window at ``now_s`` (the caller's clock); start the next."""
        window, self._window = self._window, EstimationWindow(now_s)
        window.end_s = now_s
        return window


def window_health(estimator: MarkerEstimator, window: EstimationWindow, min_rate_hz: float,
                  source: str) -> Health:
    """Return the estimator's status over ``window``: WARN naming each problem, else OK.

    Problems: no frames from ``source`` (a topic name), an arrival rate below
    ``min_rate_hz``, untracked LEDs, malformed or out-of-order frames, a new time base of the
    stamps, a lost base pose. The values add the totals since start.
    """
    counts, totals = window.counts, estimator.totals
    rate = window.arrival_rate_hz
    problems = []
    if counts.received == 0:
        problems.append(f'no marker frames on {source}')
    elif rate < min_rate_hz:
        problems.append(f'frame rate {rate:.1f} Hz below {min_rate_hz:g} Hz')
    if counts.untracked:
        problems.append(f'untracked LED(s) {sorted(counts.untracked)}')
    if counts.malformed:
        problems.append(f'{counts.malformed} malformed frame(s) dropped')
    if counts.out_of_order:
        problems.append(f'{counts.out_of_order} out-of-order frame(s) dropped')
    if counts.time_base_changes:
        problems.append(f'{counts.time_base_changes} new time base(s) of the stamps')
    if counts.base_lost:
        problems.append(f'base pose lost in {counts.base_lost} frame(s)')
    capture_rate = window.capture_rate_hz
    values: dict[str, object] = {
        'frame_rate_hz': f'{rate:.2f}',
        'capture_rate_hz': '' if math.isnan(capture_rate) else f'{capture_rate:.2f}',
        'frames_received': totals.received,
        'frames_estimated': totals.frames,
        'malformed_frames': totals.malformed,
        'out_of_order_frames': totals.out_of_order,
        'time_base_changes': totals.time_base_changes,
        'base_pose_lost_frames': totals.base_lost,
        'untracked_now': ' '.join(str(i) for i in estimator.last_untracked),
    }
    for marker in estimator.geometry.marker_ids:
        values[f'untracked_frames.{marker}'] = totals.untracked[marker]
    if problems:
        return Health('warn', '; '.join(problems), values)
    return Health('ok', f'{rate:.1f} frames/s', values)


# --- the joint_estimator node's parameters ------------------------------------------------

#: the read-only ``geometry.*`` keys (:data:`spot_gripper.geometry.GEOMETRY_SPECS`, read at
#: start-up from ``config/geometry.yaml`` through ``--params-file``)
_GEOMETRY = {f'geometry.{key}': replace(spec, description=f'{spec.description} '
                                        '(config/geometry.yaml)')
             for key, spec in GEOMETRY_SPECS.items()}


#: The ``joint_estimator`` node's parameters; ``velocity.*`` and ``diagnostics.min_rate_hz``
#: may change at run time.
JOINT_ESTIMATOR_SCHEMA = NodeSchema('joint_estimator', {
    **_GEOMETRY,
    'joints': ParamSpec('strings', list(ALL_JOINTS), f'joints to publish on '
                        f'{JOINT_STATES_TOPIC}, in order', choices=ALL_JOINTS, non_empty=True,
                        unique=True, read_only=True),
    'frame_id': ParamSpec(str, 'phasespace', f'frame_id of {BASE_POSE_TOPIC} (the PhaseSpace '
                          'table frame)', read_only=True),
    'velocity.cutoff_hz': ParamSpec(float, 5.0, 'cut-off of the first-order low-pass on the '
                                    'joint velocity (Hz)', minimum=0.01, maximum=200.0),
    'velocity.max_gap_s': ParamSpec(float, 0.5, 'a gap between frames longer than this (s) '
                                    'restarts the velocity filter', minimum=0.001, maximum=60.0),
    'base_pose.min_markers': ParamSpec(int, 3, 'fewest tracked base LEDs to fit the base pose '
                                       'from (3 of 4 tolerates one lost LED)', minimum=2,
                                       maximum=64, read_only=True),
    'base_pose.max_residual_m': ParamSpec(float, 0.01, 'reject a base pose fit whose RMS LED '
                                          'residual exceeds this (m)', minimum=0.0,
                                          maximum=10.0, read_only=True),
    'base_pose.rate_hz': ParamSpec(float, 50.0, f'most {BASE_POSE_TOPIC} messages per second '
                                   'of capture time (0 = every frame)', minimum=0.0,
                                   maximum=1000.0, read_only=True),
    'diagnostics.period_s': ParamSpec(float, 1.0, 'seconds between status messages on '
                                      '/diagnostics', minimum=0.01, maximum=3600.0,
                                      read_only=True),
    'diagnostics.min_rate_hz': ParamSpec(float, 20.0, 'WARN on /diagnostics when marker frames '
                                         'arrive slower than this (Hz)', minimum=0.0,
                                         maximum=1000.0),
})


def estimator_from_parameters(params: Mapping[str, Any], start_s: float = 0.0,
                              where: str = 'joint_estimator') -> MarkerEstimator:
    """Build the :class:`MarkerEstimator` of a ``joint_estimator`` node's flat parameters.

    ``params`` is checked against :data:`JOINT_ESTIMATOR_SCHEMA` (missing keys take their
    defaults); a bad geometry, unknown keys and bad values raise
    :class:`~spot_gripper.config.ConfigError` naming the key.
    """
    return estimator_from_values(JOINT_ESTIMATOR_SCHEMA.check(params, where), start_s)


def estimator_from_values(values: Mapping[str, Any], start_s: float = 0.0) -> MarkerEstimator:
    """Build the :class:`MarkerEstimator` of values :data:`JOINT_ESTIMATOR_SCHEMA` has checked.

    The geometry's own rules still apply (:func:`geometry_from_values`); a bad geometry
    raises :class:`~spot_gripper.config.ConfigError` naming the key.
    """
    geometry = geometry_from_values(section(values, 'geometry'), 'geometry')
    return MarkerEstimator(geometry, values['joints'], values['velocity.cutoff_hz'],
                           values['velocity.max_gap_s'], values['base_pose.min_markers'],
                           values['base_pose.max_residual_m'], start_s)
