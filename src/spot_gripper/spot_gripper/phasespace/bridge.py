"""The bridge's logic without ROS: frame bookkeeping, draining, stamping and counters.

:class:`MarkerBridge` takes the batches a marker source produced and returns at most one frame
to publish per call: the newest new frame, converted to metres on the ``phasespace`` axes and
stamped with its capture time on the ROS clock. Older frames received in the same call were
queued behind it and are counted as skipped (the consumer wants the latest state, not a growing
delay); frame numbers that never arrived are counted as dropped; a frame older than one already
handled (reordered or duplicated by the network) is counted as stale and ignored.
"""

from collections import Counter
from collections.abc import Iterable
from dataclasses import dataclass, field
import math

import numpy as np

from spot_gripper.phasespace.clock import ClockOffsetTracker
from spot_gripper.phasespace.sources import ReceivedFrame, SourceBatch
from spot_gripper.phasespace.transform import AxisMap, frame_to_metres


class FrameSequence:
    """Frame-number bookkeeping: gaps are drops, going back a little is staleness.

    Parameters
    ----------
    restart_frames
        Going back by more than this many frames means the server restarted its counter.
    max_gap
        A forward jump larger than this is a discontinuity (counted once), not that many drops.

    """

    NEW = 'new'
    STALE = 'stale'
    RESTART = 'restart'

    def __init__(self, restart_frames: int = 100, max_gap: int = 100_000) -> None:
        self.restart_frames = restart_frames
        self.max_gap = max_gap
        self.last: int | None = None
        self.dropped = 0
        self.stale = 0
        self.restarts = 0
        self.discontinuities = 0

    def observe(self, frame: int) -> str:
        """Classify frame number ``frame`` as :attr:`NEW`, :attr:`STALE` or :attr:`RESTART`."""
        if self.last is None:
            self.last = frame
            return self.NEW
        step = frame - self.last
        if step >= 1:
            missing = step - 1
            if missing > self.max_gap:
                self.discontinuities += 1
            else:
                self.dropped += missing
            self.last = frame
            return self.NEW
        if -step > self.restart_frames:
            self.restarts += 1
            self.last = frame
            return self.RESTART
        self.stale += 1
        return self.STALE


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

    """

    def __init__(self, axes: AxisMap | None = None, clock: ClockOffsetTracker | None = None,
                 sequence: FrameSequence | None = None) -> None:
        self.axes = axes or AxisMap()
        self.clock = clock or ClockOffsetTracker()
        self.sequence = sequence or FrameSequence()
        self.stats = BridgeStats()

    def process(self, batches: SourceBatch | Iterable[SourceBatch]) -> BridgeOutput | None:
        """Take one or more batches; return the newest new frame to publish, or None."""
        if isinstance(batches, SourceBatch):
            batches = [batches]
        stats = self.stats
        newest: ReceivedFrame | None = None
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
                verdict = self.sequence.observe(received.frame.frame)
                if verdict == FrameSequence.STALE:
                    continue
                if verdict == FrameSequence.RESTART:
                    self.clock.reset()
                    if newest is not None:
                        stats.skipped += 1
                        newest = None
                self.clock.update(received.frame.time_s, received.arrival_s)
                if newest is not None:
                    stats.skipped += 1
                newest = received
        stats.dropped = self.sequence.dropped
        stats.stale = self.sequence.stale
        stats.restarts = self.sequence.restarts
        stats.discontinuities = self.sequence.discontinuities
        if newest is None:
            return None
        ids, cond, xyz = frame_to_metres(newest.frame, self.axes)
        stamp = self.clock.stamp(newest.frame.time_s)
        if not math.isfinite(stamp):
            return None
        output = BridgeOutput(newest.frame.frame, max(stamp, 0.0), newest.arrival_s, ids, cond,
                              xyz)
        stats.published += 1
        stats.last_frame = output.frame
        stats.markers = len(ids)
        stats.untracked = output.untracked
        return output
