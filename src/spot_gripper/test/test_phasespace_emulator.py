"""The stream emulator: patterns, determinism, pushing frames, and sending over loopback."""

import numpy as np
import pytest

from spot_gripper.phasespace.datagram import MarkerFrame
from spot_gripper.phasespace.emulator import (
    FrameEmulator,
    PatternApplier,
    StreamEmulator,
    StreamPatterns,
    synthetic_markers,
)
from spot_gripper.phasespace.sources import UdpMarkerSource


def fixed_markers(count=6):
    ids = np.arange(count) + 20
    xyz = np.stack([np.arange(count) * 10.0, np.full(count, 5.0), np.zeros(count)], axis=1)

    def markers(frame_number, time_s):
        return ids, np.ones(count), xyz
    return markers


def frames_of(patterns, n=2000, count=6):
    emulator = FrameEmulator(fixed_markers(count), 240.0, patterns, time_origin_us=10**9)
    return emulator, [emulator.frame(i) for i in range(n)]


def test_clean_stream_has_consecutive_frames_and_capture_times():
    emulator, frames = frames_of(StreamPatterns(), n=10)
    assert [f.frame for f in frames] == list(range(10))
    assert [f.time_us for f in frames] == [10**9 + round(i * 1e6 / 240) for i in range(10)]
    assert emulator.stats.dropped == 0 and emulator.stats.occluded_markers == 0


def test_drop_bursts_remove_whole_runs_of_frame_numbers():
    emulator, frames = frames_of(StreamPatterns(drop_probability=0.02, drop_burst=3, seed=4))
    kept = [f.frame for f in frames if f is not None]
    gaps = np.diff(kept) - 1
    assert gaps.max() >= 3 and set(gaps[gaps > 0] % 3) == {0}  # bursts of 3 (maybe touching)
    assert emulator.stats.dropped == 2000 - len(kept) > 0


def test_drop_every_k_is_deterministic():
    _, frames = frames_of(StreamPatterns(drop_every=5), n=20)
    assert [i for i, f in enumerate(frames) if f is None] == [0, 5, 10, 15]


def test_occlusions_last_their_length_and_look_like_the_server_reports_them():
    _, frames = frames_of(StreamPatterns(occlusion_probability=0.01, occlusion_frames=7, seed=2))
    occluded = np.array([~(f.cond > 0) for f in frames])  # (frames, markers)
    assert occluded.any()
    for column in occluded.T:
        runs = np.diff(np.flatnonzero(np.diff(np.r_[0, column.astype(int), 0])))[::2]
        assert np.all(runs % 7 == 0)  # each run is one or more back-to-back occlusions
    lost = frames[int(np.argmax(occluded.any(axis=1)))]
    assert np.all(lost.xyz_mm[~(lost.cond > 0)] == 0.0)  # zeros, as the server sends


def test_noise_has_the_asked_spread_and_the_seed_repeats_the_stream():
    _, a = frames_of(StreamPatterns(noise_mm=0.5, seed=9), n=500)
    _, b = frames_of(StreamPatterns(noise_mm=0.5, seed=9), n=500)
    xyz = np.array([f.xyz_mm for f in a])
    assert np.std(xyz[:, :, 1] - 5.0) == pytest.approx(0.5, rel=0.1)
    np.testing.assert_array_equal(xyz, np.array([f.xyz_mm for f in b]))


def test_bad_patterns_are_refused():
    with pytest.raises(ValueError, match='drop_probability'):
        StreamPatterns(drop_probability=1.5)
    with pytest.raises(ValueError, match='occlusion_frames'):
        StreamPatterns(occlusion_frames=0)


def test_pushed_frames_get_the_patterns_too():
    applier = PatternApplier(StreamPatterns(drop_every=2))
    frame = MarkerFrame.build(4, 0, [1], [1.0], [[0, 0, 0]])
    assert applier.apply(frame) is None
    assert applier.apply(MarkerFrame.build(5, 0, [1], [1.0], [[0, 0, 0]])) is not None


def test_stream_emulator_sends_paced_frames_over_loopback():
    source = UdpMarkerSource(0, '127.0.0.1')
    source.open()
    try:
        with StreamEmulator([source.address], synthetic_markers(5), rate_hz=500.0,
                            patterns=StreamPatterns(drop_every=10),
                            clock_offset_s=3600.0) as emulator:
            emulator.start(frames=50)
            received = []
            for _ in range(100):
                received += source.read(0.05).frames
                if len(received) >= 45:
                    break
            emulator.stop()
        numbers = [r.frame.frame for r in received]
        assert numbers == [n for n in range(50) if n % 10]
        # the emulated server clock runs an hour ahead of this machine's clock
        ahead = received[0].frame.time_s - received[0].arrival_s
        assert ahead == pytest.approx(3600.0, abs=0.5)
        assert received[0].frame.count == 5
    finally:
        source.close()


def test_send_markers_pushes_one_frame_now():
    source = UdpMarkerSource(0, '127.0.0.1')
    source.open()
    try:
        with StreamEmulator([source.address]) as emulator:
            assert emulator.send_markers(12, 345, [1, 2], [1.0, 1.0], [[1, 2, 3], [4, 5, 6]])
            received = []
            for _ in range(100):
                received += source.read(0.05).frames
                if received:
                    break
        assert received[0].frame.frame == 12 and received[0].frame.time_us == 345
    finally:
        source.close()
