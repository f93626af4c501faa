"""Mapping the PhaseSpace server's capture times onto the ROS clock.

A frame captured at server time ``c`` arrives at ROS time ``a = c + offset + delay``, where
``offset`` is the (slowly drifting) difference of the two clocks and ``delay >= 0`` is the
transport and scheduling delay, which jitters but has a floor. The smallest ``a - c`` seen over
a sliding window of recent frames is therefore the offset plus the floor delay: jitter only ever
adds, so the minimum ignores it. A frame's stamp is ``c + estimate``: the capture instant on the
ROS clock (late by the floor delay only), never its arrival time. Because the current frame is
part of the window, a stamp is never later than the frame's own arrival.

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

    """

    def __init__(self, window_s: float = 5.0, reset_threshold_s: float = 1.0) -> None:
        if not window_s > 0:
            raise ValueError(f'window_s must be > 0, got {window_s!r}')
        if not reset_threshold_s > 0:
            raise ValueError(f'reset_threshold_s must be > 0, got {reset_threshold_s!r}')
        self.window_s = float(window_s)
        self.reset_threshold_s = float(reset_threshold_s)
        self.resets = 0
        self._samples: deque[tuple[float, float]] = deque()  # (arrival, arrival - capture)
        self._last_arrival = -math.inf
        self._last_capture = -math.inf

    def reset(self) -> None:
        """Forget every sample (the next frame starts a new estimate)."""
        self._samples.clear()
        self._last_arrival = -math.inf
        self._last_capture = -math.inf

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
        """Return ``capture_s`` (server clock) on the ROS clock; NaN before any frame."""
        return capture_s + self.offset_s
