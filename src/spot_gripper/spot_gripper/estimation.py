"""Joint velocities from noisy, irregularly stamped joint angles.

Motion-capture angles are quantised (0.01 mm over a ~35 mm lever is about 0.02 deg) and their
frames arrive with jitter, so the velocity is a first-order low-pass of the backward difference,
both computed with the frames' own capture stamps (never arrival times)::

    v_raw = wrap(theta_k - theta_{k-1}) / dt_k
    v_k   = v_{k-1} + (1 - exp(-2 pi f_c dt_k)) (v_raw - v_{k-1})

The exponential gain is the exact discretisation of a first-order filter of cut-off ``f_c``
for the actual ``dt_k``, so the filter behaves the same at any frame rate. The difference is
wrapped, so a joint passing +-pi gives no spike. After a reset the first angle gives NaN (no
difference yet) and the second starts the filter at the raw difference.

Losing the angle (NaN) gives NaN velocity and resets that joint's filter, as does a gap in its
angles longer than ``max_gap_s``. A stamp that is not later than the previous one is rejected
with :class:`StampOrderError`, and the estimator's state is left as it was; but the guard never
wedges: when ``rebase_frames`` rejected frames in a row are in order among themselves (the
stamps stepped back for good: a restarted clock, or the one stamp before them was far in the
future), the last of them starts a new time base: the filters restart there and the change is
counted (:attr:`JointVelocityEstimator.time_base_changes`).
"""

from collections.abc import Iterable, Mapping
import math

from spot_gripper.jumps import JumpCandidate
from spot_gripper.kinematics import wrap_angle


class StampOrderError(ValueError):
    """A frame's stamp is not later than the previous frame's."""


def _check_cutoff(cutoff_hz: float) -> float:
    cutoff_hz = float(cutoff_hz)
    if not (math.isfinite(cutoff_hz) and cutoff_hz > 0.0):
        raise ValueError(f'velocity filter cut-off must be > 0 Hz, got {cutoff_hz!r}')
    return cutoff_hz


def _check_gap(max_gap_s: float) -> float:
    max_gap_s = float(max_gap_s)
    if not max_gap_s > 0.0:
        raise ValueError(f'max_gap_s must be > 0 s, got {max_gap_s!r}')
    return max_gap_s


class VelocityFilter:
    """Velocity of one angle: low-passed backward differences on capture stamps.

    Parameters
    ----------
    cutoff_hz
        Cut-off frequency of the first-order low-pass (Hz, > 0).
    max_gap_s
        A stamp gap longer than this (s) restarts the filter (``inf`` never does).

    """

    def __init__(self, cutoff_hz: float, max_gap_s: float = 0.5) -> None:
        self.cutoff_hz = cutoff_hz
        self.max_gap_s = max_gap_s
        self._stamp: float | None = None
        self._angle = math.nan
        self._velocity = math.nan

    @property
    def cutoff_hz(self) -> float:
        """Return the low-pass cut-off (Hz)."""
        return self._cutoff_hz

    @cutoff_hz.setter
    def cutoff_hz(self, value: float) -> None:
        self._cutoff_hz = _check_cutoff(value)

    @property
    def max_gap_s(self) -> float:
        """Return the longest stamp gap (s) the filter differentiates across."""
        return self._max_gap_s

    @max_gap_s.setter
    def max_gap_s(self, value: float) -> None:
        self._max_gap_s = _check_gap(value)

    @property
    def velocity(self) -> float:
        """Return the last velocity estimate (rad/s; NaN while unknown)."""
        return self._velocity

    def reset(self) -> None:
        """Forget the history: the next angle gives NaN velocity."""
        self._stamp = None
        self._angle = math.nan
        self._velocity = math.nan

    def update(self, stamp_s: float, angle: float) -> float:
        """Add the angle (rad) captured at ``stamp_s`` (s); return the velocity (rad/s).

        Raises :class:`StampOrderError` if ``stamp_s`` is not later than the last update's.
        """
        stamp_s = float(stamp_s)
        if not math.isfinite(stamp_s):
            raise StampOrderError(f'stamp {stamp_s!r} is not a finite time')
        if self._stamp is not None and not stamp_s > self._stamp:
            raise StampOrderError(f'stamp {stamp_s:.9f} s is not after {self._stamp:.9f} s')
        angle = float(angle)
        if math.isnan(angle):
            self.reset()
            self._stamp = stamp_s
            return math.nan
        previous_stamp, previous_angle = self._stamp, self._angle
        self._stamp, self._angle = stamp_s, angle
        if previous_stamp is None or math.isnan(previous_angle):
            self._velocity = math.nan
            return math.nan
        dt = stamp_s - previous_stamp
        if dt > self._max_gap_s:
            self._velocity = math.nan
            return math.nan
        raw = wrap_angle(angle - previous_angle) / dt
        if math.isnan(self._velocity):
            self._velocity = raw
        else:
            gain = -math.expm1(-2.0 * math.pi * self._cutoff_hz * dt)
            self._velocity += gain * (raw - self._velocity)
        return self._velocity


class JointVelocityEstimator:
    """A :class:`VelocityFilter` per joint, fed one frame of angles at a time.

    Parameters
    ----------
    names
        Joint names.
    cutoff_hz, max_gap_s
        As for :class:`VelocityFilter`, shared by every joint.
    rebase_frames
        How many out-of-order frames in a row, in order among themselves, are a new time base.

    """

    def __init__(self, names: Iterable[str], cutoff_hz: float, max_gap_s: float = 0.5,
                 rebase_frames: int = 5) -> None:
        self.names = tuple(names)
        self._filters = {name: VelocityFilter(cutoff_hz, max_gap_s) for name in self.names}
        self._cutoff_hz = _check_cutoff(cutoff_hz)
        self._max_gap_s = _check_gap(max_gap_s)
        try:
            self._rebase: JumpCandidate[float] = JumpCandidate(rebase_frames)
        except ValueError as error:
            raise ValueError(f'rebase_frames: {error}') from None
        self._stamp: float | None = None
        self.time_base_changes = 0

    @property
    def cutoff_hz(self) -> float:
        """Return the low-pass cut-off (Hz); setting it keeps the filters' state."""
        return self._cutoff_hz

    @cutoff_hz.setter
    def cutoff_hz(self, value: float) -> None:
        self._cutoff_hz = _check_cutoff(value)
        for velocity_filter in self._filters.values():
            velocity_filter.cutoff_hz = self._cutoff_hz

    @property
    def max_gap_s(self) -> float:
        """Return the longest stamp gap (s) the filters differentiate across."""
        return self._max_gap_s

    @max_gap_s.setter
    def max_gap_s(self, value: float) -> None:
        self._max_gap_s = _check_gap(value)
        for velocity_filter in self._filters.values():
            velocity_filter.max_gap_s = self._max_gap_s

    def reset(self) -> None:
        """Forget every joint's history and the last stamp."""
        self._stamp = None
        self._rebase.clear()
        for velocity_filter in self._filters.values():
            velocity_filter.reset()

    def update(self, stamp_s: float, angles: Mapping[str, float]) -> dict[str, float]:
        """Add one frame of angles (rad, a missing name counts as NaN); return velocities.

        Raises :class:`StampOrderError`, changing no estimate, when ``stamp_s`` is not later
        than the previous frame's, unless it is the ``rebase_frames``-th such frame in a row
        with the ones before it in order: then it starts a new time base.
        """
        stamp_s = float(stamp_s)
        if not math.isfinite(stamp_s):
            raise StampOrderError(f'stamp {stamp_s!r} is not a finite time')
        if self._stamp is not None and not stamp_s > self._stamp:
            if not self._rebase.offer(stamp_s, 0.0, lambda previous, stamp: stamp > previous):
                raise StampOrderError(f'stamp {stamp_s:.9f} s is not after {self._stamp:.9f} s')
            self.reset()
            self.time_base_changes += 1
        self._rebase.clear()
        self._stamp = stamp_s
        return {name: f.update(stamp_s, angles.get(name, math.nan))
                for name, f in self._filters.items()}
