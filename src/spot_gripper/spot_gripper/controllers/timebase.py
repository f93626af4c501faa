"""The control loop's time: intervals from measurement stamps, and a new time base (no ROS).

The ``joint_controller`` steps its loops on the stamps of the measurements (capture times),
never on its own clock, so it behaves the same in real time, in simulated time and in
replay. :class:`SampleTimes` turns each stamp into the interval the loops step by:

- a stamp that is not a time (not finite, negative, or beyond the int32 seconds of a
  ``builtin_interfaces/Time``) has no interval and is counted (``bad``); it never becomes the
  last stamp;
- a stamp not after the last one has no interval (the loops hold their commands) and is
  counted (``stale``): a repeated or reordered message;
- but the stamps never wedge the loop: when ``rebase_samples`` stale stamps in a row are in
  order among themselves (the stamps went back for good: a restarted mock or clock, or the
  stamp before them was far in the future), the last of them starts a new time base, counted
  (``time_base_changes``): it has no interval either, and the caller restarts its loops from
  where the actuators hold (:meth:`spot_gripper.controllers.loop.JointLoop.restart`).

The estimator takes a new time base of marker stamps the same way
(:class:`spot_gripper.estimation.JointVelocityEstimator`, ``rebase_frames``).
"""

from dataclasses import dataclass
import math

from spot_gripper.jumps import JumpCandidate
from spot_gripper.stamps import STAMP_LIMIT_S

#: Stale stamps in a row, in order among themselves, that make a new time base (the
#: estimator's ``rebase_frames`` default).
REBASE_SAMPLES = 5


@dataclass(frozen=True)
class Interval:
    """What one stamp means for the loops.

    ``dt`` is the interval since the last stamp (s), None when the sample has none (the
    first, a bad or stale stamp, or the first of a new time base); ``new_base`` is True for
    the stamp that started a new time base, ``stale`` for a stamp that does not advance,
    ``bad`` for one that is not a time.
    """

    dt: float | None
    new_base: bool = False
    stale: bool = False
    bad: bool = False


class SampleTimes:
    """Consecutive measurement stamps -> the loops' intervals; a new base once it persists.

    Parameters
    ----------
    rebase_samples
        How many stale stamps in a row, in order among themselves, are a new time base.

    """

    def __init__(self, rebase_samples: int = REBASE_SAMPLES) -> None:
        self._rebase: JumpCandidate[float] = JumpCandidate(rebase_samples)
        self.last_s: float | None = None
        self.stale = 0
        self.bad = 0
        self.time_base_changes = 0
        #: the last stamp of the old base and the first of the new one at the last change (s)
        self.last_change: tuple[float, float] | None = None

    def advance(self, stamp_s: float) -> Interval:
        """Take the next measurement's stamp (s); return its interval."""
        if not (math.isfinite(stamp_s) and 0.0 <= stamp_s < STAMP_LIMIT_S):
            self.bad += 1
            return Interval(None, bad=True)
        last = self.last_s
        if last is not None and not stamp_s > last:
            if not self._rebase.offer(stamp_s, 0.0, lambda previous, s: s > previous):
                self.stale += 1
                return Interval(None, stale=True)
            self._rebase.clear()
            self.time_base_changes += 1
            self.last_change = (last, stamp_s)
            self.last_s = stamp_s
            return Interval(None, new_base=True)
        self._rebase.clear()
        self.last_s = stamp_s
        return Interval(None if last is None else stamp_s - last)
