"""The bridge's logic without ROS: frame bookkeeping, draining, stamping and counters.

:class:`MarkerBridge` takes the batches a marker source produced and returns the frames to
publish, converted to metres on the ``phasespace`` axes and stamped with their capture time on
the ROS clock: the newest new frame and at most ``backlog_frames`` queued right behind it.
Anything older in the same call is counted as skipped (the consumer wants the latest state,
not a growing delay); frame numbers that never arrived are counted as dropped; a frame older
than one already handled (reordered or duplicated by the network) is counted as stale and
ignored.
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
                verdict = self.sequence.observe(received.frame.frame)
                if verdict == FrameSequence.STALE:
                    continue
                if verdict == FrameSequence.RESTART:
                    # frames of the server's previous run: their clock is gone
                    self.clock.reset()
                    stats.skipped += len(accepted)
                    accepted.clear()
                self.clock.update(received.frame.time_s, received.arrival_s)
                accepted.append(received)
        stats.dropped = self.sequence.dropped
        stats.stale = self.sequence.stale
        stats.restarts = self.sequence.restarts
        stats.discontinuities = self.sequence.discontinuities
        keep = self.backlog_frames + 1
        if len(accepted) > keep:
            stats.skipped += len(accepted) - keep
            accepted = accepted[-keep:]
        outputs = []
        for received in accepted:
            stamp = self.clock.stamp(received.frame.time_s)
            if not math.isfinite(stamp):
                continue
            ids, cond, xyz = frame_to_metres(received.frame, self.axes)
            outputs.append(BridgeOutput(received.frame.frame, max(stamp, 0.0),
                                        received.arrival_s, ids, cond, xyz))
        if outputs:
            newest = outputs[-1]
            stats.published += len(outputs)
            stats.last_frame = newest.frame
            stats.markers = len(newest.ids)
            stats.untracked = newest.untracked
        return outputs
