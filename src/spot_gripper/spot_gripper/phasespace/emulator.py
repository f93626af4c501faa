"""A PhaseSpace stream emulator: marker datagrams from simulated markers.

Markers come from a callable ``markers(frame_number, time_s) -> (ids, cond, xyz_mm)`` (the mock
hardware passes its plant's markers; the command line uses a fixed or slowly moving marker set).
:class:`StreamPatterns` adds what a real stream does to them: measurement noise, occlusions
(a marker untracked for a few frames, reported as cond -1 and position 0 as the server does)
and dropped frames (a frame number that is never sent). :class:`FrameEmulator` is the
deterministic, time-free part; :class:`StreamEmulator` sends its frames over UDP in real time
(or sends frames the caller pushes with :meth:`StreamEmulator.send_markers`).
"""

from collections.abc import Callable, Sequence
from dataclasses import dataclass
import math
import threading
import time

import numpy as np
from numpy.typing import ArrayLike

from spot_gripper.phasespace.datagram import MarkerFrame, encode
from spot_gripper.phasespace.sender import DatagramSender

MarkerFunction = Callable[[int, float], tuple[Sequence[int], Sequence[float], np.ndarray]]


@dataclass(frozen=True)
class StreamPatterns:
    """What happens to the emulated stream.

    Attributes
    ----------
    noise_mm
        Standard deviation of Gaussian noise added to each coordinate of tracked markers.
    occlusion_probability
        Per frame and visible marker, the chance that an occlusion starts.
    occlusion_frames
        How many frames an occlusion lasts.
    drop_probability
        Per frame, the chance that a burst of dropped frames starts.
    drop_burst
        How many consecutive frames a drop burst loses.
    drop_every
        If > 0, additionally drop every ``drop_every``-th frame (deterministic pattern).
    seed
        Random seed: the same seed gives the same stream.

    """

    noise_mm: float = 0.0
    occlusion_probability: float = 0.0
    occlusion_frames: int = 1
    drop_probability: float = 0.0
    drop_burst: int = 1
    drop_every: int = 0
    seed: int = 0

    def __post_init__(self) -> None:
        if not self.noise_mm >= 0:
            raise ValueError(f'noise_mm must be >= 0, got {self.noise_mm!r}')
        for name in ('occlusion_probability', 'drop_probability'):
            value = getattr(self, name)
            if not 0 <= value <= 1:
                raise ValueError(f'{name} must be in [0, 1], got {value!r}')
        for name in ('occlusion_frames', 'drop_burst'):
            if getattr(self, name) < 1:
                raise ValueError(f'{name} must be >= 1, got {getattr(self, name)!r}')
        if self.drop_every < 0:
            raise ValueError(f'drop_every must be >= 0, got {self.drop_every!r}')


@dataclass
class EmulatorStats:
    """Counts of what the emulator produced."""

    frames: int = 0
    sent: int = 0
    dropped: int = 0
    occluded_markers: int = 0


class PatternApplier:
    """Applies :class:`StreamPatterns` to frames, in frame order (occlusions last over frames)."""

    def __init__(self, patterns: StreamPatterns | None = None) -> None:
        self.patterns = patterns or StreamPatterns()
        self.rng = np.random.default_rng(self.patterns.seed)
        self.stats = EmulatorStats()
        self._occluded_until: dict[int, int] = {}
        self._drop_until = -1

    def apply(self, frame: MarkerFrame) -> MarkerFrame | None:
        """Return ``frame`` with noise and occlusions, or None when it is dropped."""
        patterns = self.patterns
        self.stats.frames += 1
        number = frame.frame
        if number > self._drop_until and patterns.drop_probability > 0 \
                and self.rng.random() < patterns.drop_probability:
            self._drop_until = number + patterns.drop_burst - 1
        if number <= self._drop_until or (patterns.drop_every > 0
                                          and number % patterns.drop_every == 0):
            self.stats.dropped += 1
            return None
        cond = frame.cond.copy()
        xyz = frame.xyz_mm.astype(np.float32, copy=True)
        if patterns.occlusion_probability > 0:
            starts = self.rng.random(frame.count) < patterns.occlusion_probability
            for index, marker_id in enumerate(frame.ids.tolist()):
                if number > self._occluded_until.get(marker_id, -1) and starts[index]:
                    self._occluded_until[marker_id] = number + patterns.occlusion_frames - 1
        occluded = np.array([number <= self._occluded_until.get(i, -1)
                             for i in frame.ids.tolist()], dtype=bool)
        occluded |= ~(cond > 0)
        if patterns.noise_mm > 0:
            xyz += self.rng.normal(0.0, patterns.noise_mm, xyz.shape).astype(np.float32)
        cond[occluded] = -1.0
        xyz[occluded] = 0.0
        self.stats.occluded_markers += int(np.count_nonzero(occluded))
        self.stats.sent += 1
        return MarkerFrame(frame.frame, frame.time_us, frame.ids, cond, xyz)


class FrameEmulator:
    """Frame ``n`` of a stream at ``rate_hz``: markers from ``markers``, patterns applied.

    Parameters
    ----------
    markers
        ``markers(frame_number, time_s) -> (ids, cond, xyz_mm)``; ``time_s = n / rate_hz``.
    rate_hz
        Frame rate.
    patterns
        Noise, occlusion and drop patterns.
    time_origin_us
        Server clock at frame 0, microseconds.
    first_frame
        The first frame number.

    """

    def __init__(self, markers: MarkerFunction, rate_hz: float,
                 patterns: StreamPatterns | None = None, time_origin_us: int = 0,
                 first_frame: int = 0) -> None:
        if not rate_hz > 0:
            raise ValueError(f'rate_hz must be > 0, got {rate_hz!r}')
        self.markers = markers
        self.rate_hz = float(rate_hz)
        self.time_origin_us = int(time_origin_us)
        self.first_frame = int(first_frame)
        self.applier = PatternApplier(patterns)

    @property
    def stats(self) -> EmulatorStats:
        """Return the counts so far."""
        return self.applier.stats

    def frame(self, index: int) -> MarkerFrame | None:
        """Return the ``index``-th frame (0-based, call in order), or None when dropped."""
        time_s = index / self.rate_hz
        ids, cond, xyz = self.markers(self.first_frame + index, time_s)
        frame = MarkerFrame.build(self.first_frame + index,
                                  self.time_origin_us + round(time_s * 1e6), ids, cond, xyz)
        return self.applier.apply(frame)


def synthetic_markers(count: int = 8, center_mm: Sequence[float] = (1750.0, 1200.0, 100.0),
                      radius_mm: float = 100.0, speed_rad_s: float = 0.5) -> MarkerFunction:
    """Return a marker function: ``count`` markers on a circle turning at ``speed_rad_s``.

    Ids are 0 .. count - 1; positions in millimetres, table plane x-y, z up. A speed of 0
    gives a fixed pose.
    """
    if count < 1:
        raise ValueError(f'count must be >= 1, got {count!r}')
    center = np.asarray(center_mm, dtype=float).reshape(3)
    ids = np.arange(count, dtype=np.uint32)
    cond = np.full(count, 10.0, dtype=np.float32)
    phases = 2 * math.pi * np.arange(count) / count

    def markers(frame_number: int, time_s: float):
        angle = phases + speed_rad_s * time_s
        xyz = np.stack([center[0] + radius_mm * np.cos(angle),
                        center[1] + radius_mm * np.sin(angle),
                        np.full(count, center[2])], axis=1)
        return ids, cond, xyz

    return markers


class StreamEmulator:
    """Sends marker datagrams over UDP: a paced stream, or frames the caller pushes.

    Parameters
    ----------
    destinations
        ``(host, port)`` pairs every datagram goes to.
    markers
        Marker function for :meth:`run`; not needed for :meth:`send_markers`.
    rate_hz
        Frame rate of :meth:`run`.
    patterns
        Noise, occlusion and drop patterns (applied to pushed frames too).
    clock_offset_s
        The emulated server clock runs this far ahead of this machine's clock.
    first_frame
        The first frame number of :meth:`run`.

    """

    def __init__(self, destinations: Sequence[tuple[str, int]],
                 markers: MarkerFunction | None = None, rate_hz: float = 240.0,
                 patterns: StreamPatterns | None = None, clock_offset_s: float = 0.0,
                 first_frame: int = 0) -> None:
        if not rate_hz > 0:
            raise ValueError(f'rate_hz must be > 0, got {rate_hz!r}')
        self.markers = markers
        self.rate_hz = float(rate_hz)
        self.patterns = patterns or StreamPatterns()
        self.clock_offset_s = float(clock_offset_s)
        self.first_frame = int(first_frame)
        self.applier = PatternApplier(self.patterns)
        self.sender = DatagramSender(destinations)
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    @property
    def stats(self) -> EmulatorStats:
        """Return the counts so far."""
        return self.applier.stats

    def server_time_us(self) -> int:
        """Return the emulated server clock now (this machine's clock + the offset), in us."""
        return round((time.time() + self.clock_offset_s) * 1e6)

    def send_frame(self, frame: MarkerFrame) -> bool:
        """Apply the patterns to ``frame`` and send it; return whether it was sent."""
        out = self.applier.apply(frame)
        if out is None:
            return False
        self.send_datagram(encode(out))
        return True

    def send_markers(self, frame_number: int, time_us: int, ids: ArrayLike, cond: ArrayLike,
                     xyz_mm: ArrayLike) -> bool:
        """Send one frame of markers the caller computed; return whether it was sent."""
        return self.send_frame(MarkerFrame.build(frame_number, time_us, ids, cond, xyz_mm))

    def send_datagram(self, data: bytes) -> None:
        """Send raw bytes to every destination (also used to inject malformed datagrams)."""
        self.sender.send_datagram(data)

    def run(self, frames: int | None = None, duration_s: float | None = None) -> EmulatorStats:
        """Send frames paced at ``rate_hz`` until ``frames`` / ``duration_s`` or :meth:`stop`.

        Frame ``n`` is due ``n / rate_hz`` after the start, and carries that capture time on
        the emulated server clock. A late frame is sent at once (like a queued stream).
        """
        if self.markers is None:
            raise ValueError('run() needs a marker function')
        emulator = FrameEmulator(self.markers, self.rate_hz, None, self.server_time_us(),
                                 self.first_frame)
        start = time.monotonic()
        index = 0
        while not self._stop.is_set():
            if frames is not None and index >= frames:
                break
            due = start + index / self.rate_hz
            if duration_s is not None and due - start > duration_s:
                break
            delay = due - time.monotonic()
            if delay > 0 and self._stop.wait(delay):
                break
            frame = emulator.frame(index)
            if frame is not None:
                self.send_frame(frame)
            index += 1
        return self.stats

    def start(self, frames: int | None = None,
              duration_s: float | None = None) -> 'StreamEmulator':
        """Run :meth:`run` on a background thread; return self."""
        self._stop.clear()
        self._thread = threading.Thread(target=self.run, args=(frames, duration_s),
                                        name='phasespace-emulator', daemon=True)
        self._thread.start()
        return self

    def stop(self, timeout_s: float = 2.0) -> None:
        """Stop a running stream."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout_s)
            self._thread = None

    def close(self) -> None:
        """Stop and close the socket."""
        self.stop()
        self.sender.close()

    def __enter__(self) -> 'StreamEmulator':
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()
