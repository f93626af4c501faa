"""The bridge's logic without ROS: frame bookkeeping, draining, stamping and counters.

:class:`MarkerBridge` takes the batches a marker source produced and returns the frames to
publish, converted to metres on the ``phasespace`` axes and stamped with their capture time on
the ROS clock: the newest new frame and at most ``backlog_frames`` queued right behind it.
Anything older in the same call is counted as skipped (the consumer wants the latest state,
not a growing delay); frame numbers that never arrived are counted as dropped; a frame older
than one already handled (reordered or duplicated by the network) is counted as stale and
ignored. A capture time or frame number that jumps (:class:`ClockOffsetTracker`,
:class:`FrameSequence`) is dropped and counted as an outlier until it persists; then it is
the new time base or numbering, and the frames of the old one still queued are skipped.
"""

from collections import Counter
from collections.abc import Iterable
from dataclasses import dataclass, field
import math

import numpy as np

from spot_gripper.jumps import JumpCandidate
from spot_gripper.phasespace.clock import ClockOffsetTracker
from spot_gripper.phasespace.sources import ReceivedFrame, SourceBatch
from spot_gripper.phasespace.transform import AxisMap, frame_to_metres


class FrameSequence:
    """Frame-number bookkeeping: gaps are drops, going back a little is staleness.

    A frame number comes from the network, so it is bounded before it is trusted, like the
    capture time: it may run ahead of the last one by at most what its capture time allows (a
    frame period each, the period learnt from the stream), or by ``max_gap`` frames when no
    capture time is given. A frame beyond that, or more than ``restart_frames`` behind, has
    jumped: alone it is an outlier, dropped and counted, and the real stream goes on as if it
    never came; a jump that persists (``confirm_frames`` frames that continue one another over
    ``confirm_s``, nothing of the old numbering in between) is adopted as the new numbering
    (a counter restart, or a forward discontinuity counted once). A run of stale frames that
    persists is adopted the same way, so no lone frame can hold the stream back.

    Parameters
    ----------
    restart_frames
        Going back by more than this many frames is a jump (a server restart once it persists);
        less is a late or repeated frame (stale).
    max_gap
        Without capture times, a forward step larger than this is a jump; with them, a step the
        capture time allows but larger than this is a discontinuity (counted once), not that
        many drops.
    confirm_frames, confirm_s
        How many frames, over how long (s of arrival time), confirm a jump.

    """

    NEW = 'new'
    STALE = 'stale'
    RESTART = 'restart'
    OUTLIER = 'outlier'

    def __init__(self, restart_frames: int = 100, max_gap: int = 100_000,
                 confirm_frames: int = 5, confirm_s: float = 0.05) -> None:
        self.restart_frames = restart_frames
        self.max_gap = max_gap
        self.last: int | None = None
        self.dropped = 0
        self.stale = 0
        self.restarts = 0
        self.discontinuities = 0
        self.outliers = 0
        self._last_capture: float | None = None
        self._period_s = math.inf   # the shortest capture time per frame number seen
        self._jump: JumpCandidate[tuple[int, float | None]] = JumpCandidate(confirm_frames,
                                                                            confirm_s)

    def observe(self, frame: int, capture_s: float | None = None,
                arrival_s: float = 0.0) -> str:
        """Classify frame number ``frame`` (captured at ``capture_s``, arrived at ``arrival_s``).

        Returns :attr:`NEW`, :attr:`STALE`, :attr:`RESTART` (a new numbering, adopted) or
        :attr:`OUTLIER` (a jump not confirmed yet: do not use the frame).
        """
        if self.last is None:
            self._take(frame, capture_s)
            return self.NEW
        step = frame - self.last
        if self._follows((self.last, self._last_capture), (frame, capture_s)):
            self._jump.clear()
            missing = step - 1
            if missing > self.max_gap:
                self.discontinuities += 1
            else:
                self.dropped += missing
            self._take(frame, capture_s)
            return self.NEW
        if self._jump.offer((frame, capture_s), arrival_s, self._follows):
            self.adopt(frame, capture_s)
            return self.RESTART if step < 0 else self.NEW
        if -self.restart_frames <= step <= 0:
            self.stale += 1
            return self.STALE
        self.outliers += 1
        return self.OUTLIER

    def adopt(self, frame: int, capture_s: float | None = None) -> None:
        """Take ``frame`` as the new last frame (a numbering or time base that persisted)."""
        if self.last is not None:
            if frame < self.last:
                self.restarts += 1
            elif frame - self.last > 1:
                self.discontinuities += 1
        self._jump.clear()
        self._take(frame, capture_s)

    def _take(self, frame: int, capture_s: float | None) -> None:
        if capture_s is not None and self._last_capture is not None and self.last is not None:
            step, elapsed = frame - self.last, capture_s - self._last_capture
            if step >= 1 and elapsed > 0:
                self._period_s = min(self._period_s, elapsed / step)
        self.last = frame
        self._last_capture = capture_s

    def _follows(self, previous: tuple[int, float | None],
                 current: tuple[int, float | None]) -> bool:
        """Whether ``current`` may come after ``previous``: ahead, but not ahead of its time."""
        (frame0, capture0), (frame1, capture1) = previous, current
        step = frame1 - frame0
        if step < 1:
            return False
        if step == 1:
            return True
        if capture0 is None or capture1 is None or not math.isfinite(self._period_s):
            return step - 1 <= self.max_gap
        # the frames in between took a period each: the number cannot outrun the capture time
        # (by more than half a frame)
        return (step - 0.5) * self._period_s <= capture1 - capture0


@dataclass(frozen=True)
class BridgeOutput:
    """One frame to publish: arrays for ``marker_cloud`` and the stamp in ROS seconds."""

    frame: int
    stamp_s: float
    arrival_s: float
    ids: np.ndarray
    cond: np.ndarray
    xyz_m: np.ndarray

    @property
    def untracked(self) -> int:
        """Return the number of untracked markers (cond <= 0) in this frame."""
        return int(np.count_nonzero(~(self.cond > 0)))


@dataclass
class BridgeStats:
    """Running totals since start-up (the node reports them and their rates)."""

    received: int = 0
    published: int = 0
    dropped: int = 0
    skipped: int = 0
    stale: int = 0
    restarts: int = 0
    discontinuities: int = 0
    frame_number_outliers: int = 0
    clock_outliers: int = 0
    waiting_for_clock: int = 0
    rejected_senders: int = 0
    malformed: Counter = field(default_factory=Counter)
    source_errors: int = 0
    last_frame: int | None = None
    markers: int = 0
    untracked: int = 0

    @property
    def malformed_total(self) -> int:
        """Return the number of malformed datagrams of every kind."""
        return sum(self.malformed.values())


class MarkerBridge:
    """Turns source batches into frames to publish.

    Parameters
    ----------
    axes
        Server axes -> ``phasespace`` axes.
    clock
        The capture-time -> ROS-time tracker.
    sequence
        Frame-number bookkeeping.
    backlog_frames
        How many frames queued behind the newest are still published (oldest first) when a
        call finds several; older ones are skipped. 0 publishes only the newest. A small
        backlog keeps frames that a network delivered in a bunch; a large queue (the bridge
        fell behind) is cut to the newest frames instead of growing the delay.

    """

    def __init__(self, axes: AxisMap | None = None, clock: ClockOffsetTracker | None = None,
                 sequence: FrameSequence | None = None, backlog_frames: int = 2) -> None:
        if backlog_frames < 0:
            raise ValueError(f'backlog_frames must be >= 0, got {backlog_frames!r}')
        self.axes = axes or AxisMap()
        self.clock = clock or ClockOffsetTracker()
        self.sequence = sequence or FrameSequence()
        self.backlog_frames = int(backlog_frames)
        self.stats = BridgeStats()

    def process(self, batches: SourceBatch | Iterable[SourceBatch]) -> list[BridgeOutput]:
        """Take one or more batches; return the frames to publish, oldest first (maybe none)."""
        if isinstance(batches, SourceBatch):
            batches = [batches]
        stats = self.stats
        accepted: list[ReceivedFrame] = []
        for batch in batches:
            stats.malformed.update(batch.malformed)
            stats.rejected_senders += batch.rejected_senders
            stats.source_errors += len(batch.errors)
            for received in batch.frames:
                stats.received += 1
                if not received.arrival_s > 0:
                    # a simulated clock that has not started: no stamp can be trusted
                    stats.waiting_for_clock += 1
                    continue
                frame = received.frame
                timing = self.clock.update(frame.time_s, received.arrival_s)
                if timing == ClockOffsetTracker.OUTLIER:
                    continue
                if timing == ClockOffsetTracker.REBASED:
                    # a new time base persisted: its frame numbers are the stream's now, and
                    # frames of the old one still queued have no clock any more
                    self.sequence.adopt(frame.frame, frame.time_s)
                    verdict = FrameSequence.RESTART
                else:
                    verdict = self.sequence.observe(frame.frame, frame.time_s,
                                                    received.arrival_s)
                if verdict in (FrameSequence.STALE, FrameSequence.OUTLIER):
                    continue
                if verdict == FrameSequence.RESTART:
                    stats.skipped += len(accepted)
                    accepted.clear()
                accepted.append(received)
        stats.dropped = self.sequence.dropped
        stats.stale = self.sequence.stale
        stats.restarts = self.sequence.restarts
        stats.discontinuities = self.sequence.discontinuities
        stats.frame_number_outliers = self.sequence.outliers
        stats.clock_outliers = self.clock.outliers
        keep = self.backlog_frames + 1
        if len(accepted) > keep:
            stats.skipped += len(accepted) - keep
            accepted = accepted[-keep:]
        outputs = []
        for received in accepted:
            stamp = self.clock.stamp(received.frame.time_s, received.arrival_s)
            if not math.isfinite(stamp):
                continue
            ids, cond, xyz = frame_to_metres(received.frame, self.axes)
            outputs.append(BridgeOutput(received.frame.frame, stamp, received.arrival_s, ids,
                                        cond, xyz))
        if outputs:
            newest = outputs[-1]
            stats.published += len(outputs)
            stats.last_frame = newest.frame
            stats.markers = len(newest.ids)
            stats.untracked = newest.untracked
        return outputs
