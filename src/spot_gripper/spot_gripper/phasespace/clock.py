"""Mapping the PhaseSpace server's capture times onto the ROS clock.

A frame captured at server time ``c`` arrives at ROS time ``a = c + offset + delay``, where
``offset`` is the (slowly drifting) difference of the two clocks and ``delay >= 0`` is the
transport and scheduling delay, which jitters but has a floor. The smallest ``a - c`` seen over
a sliding window of recent frames is therefore the offset plus the floor delay: jitter only ever
adds, so the minimum ignores it. A frame's stamp is ``c + estimate``: the capture instant on the
ROS clock (late by the floor delay only), never its arrival time. Because the current frame is
part of the window, a stamp is never later than the frame's own arrival, except while a drop of
the estimate is being slewed in (``max_slew``), which keeps stamps increasing.

The tracker restarts when either clock jumps back by more than ``reset_threshold_s``: the
ROS clock (a simulation or bag restarted) or the capture time (the server restarted). A
forward ROS-clock jump longer than the window ages the old samples out by itself.
Times come in as arguments; nothing here reads a clock.
"""

from collections import deque
import math


class ClockOffsetTracker:
    """Sliding-window minimum of ``arrival - capture``.

    Parameters
    ----------
    window_s
        Length of the window, in seconds of arrival time. Longer windows find a lower delay
        floor under heavy jitter; shorter ones follow clock drift more closely.
    reset_threshold_s
        A capture time this much earlier than the latest one means the server restarted; an
        arrival time this much earlier means the ROS clock was set back.
    max_slew
        How fast the offset used for stamps may come down when the estimate drops, in seconds
        per second of capture time (0.1: a stamp interval shrinks by at most 10 %). Stamps
        therefore keep increasing with capture time even when the first frames were much
        later than the ones after them; an estimate that rises is followed at once.

    """

    def __init__(self, window_s: float = 5.0, reset_threshold_s: float = 1.0,
                 max_slew: float = 0.1) -> None:
        if not window_s > 0:
            raise ValueError(f'window_s must be > 0, got {window_s!r}')
        if not reset_threshold_s > 0:
            raise ValueError(f'reset_threshold_s must be > 0, got {reset_threshold_s!r}')
        if not 0 < max_slew < 1:
            raise ValueError(f'max_slew must be in (0, 1), got {max_slew!r}')
        self.window_s = float(window_s)
        self.reset_threshold_s = float(reset_threshold_s)
        self.max_slew = float(max_slew)
        self.resets = 0
        self._samples: deque[tuple[float, float]] = deque()  # (arrival, arrival - capture)
        self._last_arrival = -math.inf
        self._last_capture = -math.inf
        self._applied = math.nan         # the offset the last stamp used
        self._applied_capture = -math.inf

    def reset(self) -> None:
        """Forget every sample (the next frame starts a new estimate)."""
        self._samples.clear()
        self._last_arrival = -math.inf
        self._last_capture = -math.inf
        self._applied = math.nan
        self._applied_capture = -math.inf

    @property
    def offset_s(self) -> float:
        """Return the current estimate of ``ROS time - server time`` (NaN before any frame)."""
        return self._samples[0][1] if self._samples else math.nan

    def update(self, capture_s: float, arrival_s: float) -> float:
        """Add one frame's capture (server) and arrival (ROS) times; return the new estimate."""
        if not (math.isfinite(capture_s) and math.isfinite(arrival_s)):
            raise ValueError(f'times must be finite: capture {capture_s!r}, arrival {arrival_s!r}')
        threshold = self.reset_threshold_s
        if self._samples and (arrival_s < self._last_arrival - threshold
                              or capture_s < self._last_capture - threshold):
            self.reset()
            self.resets += 1
        self._last_arrival = max(self._last_arrival, arrival_s)
        self._last_capture = max(self._last_capture, capture_s)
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
        return samples[0][1]

    def stamp(self, capture_s: float) -> float:
        """Return ``capture_s`` (server clock) on the ROS clock; NaN before any frame.

        Call in capture order for the slew limit to apply (an earlier capture gets the
        current offset).
        """
        estimate = self.offset_s
        if math.isnan(self._applied) or estimate >= self._applied:
            applied = estimate
        else:
            step = max(0.0, capture_s - self._applied_capture) * self.max_slew
            applied = max(estimate, self._applied - step)
        if capture_s >= self._applied_capture:
            self._applied = applied
            self._applied_capture = capture_s
        return capture_s + applied

    @property
    def applied_offset_s(self) -> float:
        """Return the offset the last stamp used (NaN before any stamp)."""
        return self._applied
