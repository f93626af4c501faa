"""Mapping the PhaseSpace server's capture times onto the ROS clock.

A frame captured at server time ``c`` arrives at ROS time ``a = c + offset + delay``, where
``offset`` is the (slowly drifting) difference of the two clocks and ``delay >= 0`` is the
transport and scheduling delay, which jitters but has a floor. The smallest ``a - c`` seen over
a sliding window of recent frames is therefore the offset plus the floor delay: jitter only ever
adds, so the minimum ignores it. A frame's stamp is ``c + estimate``: the capture instant on the
ROS clock (late by the floor delay only), never its arrival time.

A capture time comes from the network, so it is bounded before it is trusted. A frame whose
``a - c`` is more than ``reset_threshold_s`` above the estimate (captured long before it could
have been: a server clock set back, a stray sender) or more than ``max_early_s`` below it
(captured after it arrived: a clock set forward) has jumped. A lone jump is an outlier: dropped
and counted (:attr:`ClockOffsetTracker.outliers`), the estimate untouched. A jump that persists
(``confirm_frames`` frames that agree with one another over at least ``confirm_s``, with no frame
of the old clock in between) is a new time base: the estimate restarts from those frames
(:attr:`ClockOffsetTracker.resets`). The ROS clock going back by more than the threshold (a
simulation or bag restarted) restarts the estimate at once: it is this machine's own clock. A
forward ROS-clock jump is a jump like any other.

A stamp is never negative and never more than one frame period (the shortest capture interval
seen) after its frame's arrival. Drops of the estimate are slewed in (``max_slew``) so that
stamps keep increasing, as far as that bound allows. Times come in as arguments; nothing here
reads a clock.
"""

from collections import deque
import math

from spot_gripper.jumps import JumpCandidate


class ClockOffsetTracker:
    """Sliding-window minimum of ``arrival - capture``, with capture times that jump bounded.

    Parameters
    ----------
    window_s
        Length of the window, in seconds of arrival time. Longer windows find a lower delay
        floor under heavy jitter; shorter ones follow clock drift more closely.
    reset_threshold_s
        A frame whose ``arrival - capture`` is this much above the estimate (its capture time
        is behind the stream's) has jumped; an arrival time this much earlier than the latest
        means the ROS clock was set back.
    max_slew
        How fast the offset used for stamps may come down when the estimate drops, in seconds
        per second of capture time (0.1: a stamp interval shrinks by at most 10 %), as long as
        stamps stay within a frame of their arrival; an estimate that rises is followed at once.
    max_early_s
        A frame whose ``arrival - capture`` is this much below the estimate (captured later
        than its arrival allows) has jumped. Small: only clock drift and a lower delay floor
        make a frame early, and the early part shifts every stamp of the window.
    confirm_frames, confirm_s
        A jump becomes the new time base when this many frames in a row, spanning at least
        this many seconds of arrival time, agree with one another.

    """

    ACCEPTED = 'accepted'
    OUTLIER = 'outlier'
    REBASED = 'rebased'

    def __init__(self, window_s: float = 5.0, reset_threshold_s: float = 1.0,
                 max_slew: float = 0.1, max_early_s: float = 0.01, confirm_frames: int = 5,
                 confirm_s: float = 0.05) -> None:
        for name, value in (('window_s', window_s), ('reset_threshold_s', reset_threshold_s),
                            ('max_early_s', max_early_s)):
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f'{name} must be a finite number > 0, got {value!r}')
        if not 0 < max_slew < 1:
            raise ValueError(f'max_slew must be in (0, 1), got {max_slew!r}')
        if not (math.isfinite(confirm_s) and confirm_s < window_s):
            raise ValueError(f'confirm_s must be shorter than window_s ({window_s!r} s), '
                             f'got {confirm_s!r}')
        self.window_s = float(window_s)
        self.reset_threshold_s = float(reset_threshold_s)
        self.max_slew = float(max_slew)
        self.max_early_s = float(max_early_s)
        self.resets = 0
        self.outliers = 0
        self._jump: JumpCandidate[tuple[float, float]] = JumpCandidate(confirm_frames,
                                                                       confirm_s)
        self._samples: deque[tuple[float, float]] = deque()  # (arrival, arrival - capture)
        self.reset()

    def reset(self) -> None:
        """Forget every sample (the next frame starts a new estimate)."""
        self._samples.clear()
        self._jump.clear()
        self._last_arrival = -math.inf
        self._last_capture = -math.inf
        self._period_s = math.inf        # the shortest capture interval seen
        self._applied = math.nan         # the offset the last stamp used
        self._applied_capture = -math.inf

    @property
    def offset_s(self) -> float:
        """Return the current estimate of ``ROS time - server time`` (NaN before any frame)."""
        return self._samples[0][1] if self._samples else math.nan

    @property
    def frame_period_s(self) -> float:
        """Return the shortest capture interval between frames since the estimate started."""
        return self._period_s if math.isfinite(self._period_s) else 0.0

    def update(self, capture_s: float, arrival_s: float) -> str:
        """Add one frame's capture (server) and arrival (ROS) times.

        Returns :attr:`ACCEPTED`, :attr:`OUTLIER` (a capture time that jumped: do not use the
        frame) or :attr:`REBASED` (the frame confirmed a new time base and is the first of it).
        """
        if not (math.isfinite(capture_s) and math.isfinite(arrival_s)):
            raise ValueError(f'times must be finite: capture {capture_s!r}, arrival {arrival_s!r}')
        if self._samples and arrival_s < self._last_arrival - self.reset_threshold_s:
            self.reset()
            self.resets += 1
        sample = arrival_s - capture_s
        if not self._samples or self._agrees(self.offset_s, sample):
            self._jump.clear()
            self._add(capture_s, arrival_s)
            return self.ACCEPTED
        if self._jump.offer((capture_s, arrival_s), arrival_s, self._continues):
            frames = self._jump.values
            self.reset()
            self.resets += 1
            for capture, arrival in frames:
                self._add(capture, arrival)
            return self.REBASED
        self.outliers += 1
        return self.OUTLIER

    def _agrees(self, reference: float, sample: float) -> bool:
        return -self.max_early_s <= sample - reference <= self.reset_threshold_s

    def _continues(self, previous: tuple[float, float], frame: tuple[float, float]) -> bool:
        (capture0, arrival0), (capture1, arrival1) = previous, frame
        return capture1 > capture0 and self._agrees(arrival0 - capture0, arrival1 - capture1)

    def _add(self, capture_s: float, arrival_s: float) -> None:
        if capture_s > self._last_capture:
            self._period_s = min(self._period_s, capture_s - self._last_capture)
            self._last_capture = capture_s
        self._last_arrival = max(self._last_arrival, arrival_s)
        sample = arrival_s - capture_s
        samples = self._samples
        # Monotonic deque: the samples kept increase from front to back, so the front is the
        # minimum of the window.
        while samples and samples[-1][1] >= sample:
            samples.pop()
        samples.append((arrival_s, sample))
        horizon = arrival_s - self.window_s
        while samples[0][0] < horizon:
            samples.popleft()

    def stamp(self, capture_s: float, arrival_s: float | None = None) -> float:
        """Return ``capture_s`` (server clock) on the ROS clock; NaN before any frame.

        ``arrival_s`` is that frame's arrival (default: the latest accepted arrival); the stamp
        is at most one frame period after it, and never negative. Call in capture order for
        the slew limit to apply (an earlier capture gets the current offset).
        """
        estimate = self.offset_s
        if math.isnan(estimate):
            return math.nan
        if arrival_s is None:
            arrival_s = self._last_arrival
        if math.isnan(self._applied) or estimate >= self._applied:
            applied = estimate
        else:
            step = max(0.0, capture_s - self._applied_capture) * self.max_slew
            applied = max(estimate, self._applied - step)
        applied = min(applied, arrival_s - capture_s + self.frame_period_s)
        if capture_s >= self._applied_capture:
            self._applied = applied
            self._applied_capture = capture_s
        return max(capture_s + applied, 0.0)

    @property
    def applied_offset_s(self) -> float:
        """Return the offset the last stamp used (NaN before any stamp)."""
        return self._applied
