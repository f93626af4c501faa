"""The bridge's logic without ROS: units, axes, NaN for lost markers, drain, drops, stamps."""

from collections import Counter

import numpy as np
import pytest

from spot_gripper.config import ConfigError
from spot_gripper.phasespace.bridge import FrameSequence, MarkerBridge
from spot_gripper.phasespace.clock import ClockOffsetTracker
from spot_gripper.phasespace.datagram import MarkerFrame
from spot_gripper.phasespace.sources import ReceivedFrame, SourceBatch
from spot_gripper.phasespace.transform import AxisMap, frame_to_metres

RATE = 240.0


def frame(number, cond=(1.0, 1.0, -1.0), server_origin_s=1000.0):
    count = len(cond)
    xyz = [[1000.0 + i, 2000.0 + i, 300.0 + i] for i in range(count)]
    if count >= 3:
        xyz[2] = [0.0, 0.0, 0.0]  # what the server reports for a lost marker
    return MarkerFrame.build(number, round((server_origin_s + number / RATE) * 1e6),
                             list(range(10, 10 + count)), cond, xyz)


def batch(*numbers, arrival_offset_s=-900.0, delay_s=1e-3, **kwargs):
    frames = [frame(n, **kwargs) for n in numbers]
    return SourceBatch(frames=[ReceivedFrame(f, f.time_s + arrival_offset_s + delay_s)
                               for f in frames])


# --- axes and units --------------------------------------------------------------------

def test_axis_text_is_parsed_and_applied():
    y_up = AxisMap.parse('x,-z,y')
    out = y_up.apply(np.array([[1.0, 2.0, 3.0]]))
    np.testing.assert_array_equal(out, [[1.0, -3.0, 2.0]])
    np.testing.assert_array_equal(y_up.invert(out), [[1.0, 2.0, 3.0]])
    assert str(y_up) == 'x,-z,y'
    assert str(AxisMap.parse(' X, Y ,+Z')) == 'x,y,z'


@pytest.mark.parametrize('text, message', [
    ('x,y', 'three axes'),
    ('x,y,w', 'not one of'),
    ('x,x,z', 'exactly once'),
    ('--x,y,z', 'not one of'),
    ('x,z,y', 'mirror image'),
    ('-x,y,z', 'mirror image'),
])
def test_bad_axis_text_is_refused_with_the_reason(text, message):
    with pytest.raises(ConfigError, match=message):
        AxisMap.parse(text, 'axes')


def test_millimetres_become_metres_and_lost_markers_become_nan():
    ids, cond, xyz = frame_to_metres(frame(0), AxisMap.parse('x,-z,y'))
    np.testing.assert_array_equal(ids, [10, 11, 12])
    np.testing.assert_allclose(xyz[0], [1.0, -0.3, 2.0])
    np.testing.assert_allclose(xyz[1], [1.001, -0.301, 2.001])
    assert np.isnan(xyz[2]).all() and cond[2] <= 0  # not the server's zeros


def test_a_tracked_marker_without_a_finite_position_is_reported_untracked():
    bad = MarkerFrame.build(0, 0, [1, 2, 3], [5.0, np.nan, 5.0],
                            [[1, 2, 3], [4, 5, 6], [np.inf, 0, 0]])
    _, cond, xyz = frame_to_metres(bad, AxisMap())
    assert cond[0] > 0 and np.isfinite(xyz[0]).all()
    assert cond[1] <= 0 and cond[2] <= 0
    assert np.isnan(xyz[1:]).all()


# --- frame numbers ----------------------------------------------------------------------

def test_frame_sequence_counts_gaps_staleness_and_restarts():
    sequence = FrameSequence(restart_frames=100, max_gap=1000, confirm_frames=3, confirm_s=0.0)
    verdicts = [sequence.observe(n) for n in [5, 6, 9, 9, 8, 10, 5000, 11, 2, 3, 4, 5]]
    assert verdicts == ['new', 'new', 'new', 'stale', 'stale', 'new', 'outlier', 'new',
                        'stale', 'stale', 'restart', 'new']
    assert sequence.dropped == 2           # 7 and 8 never came (8 came late: stale)
    assert sequence.stale == 4             # 9 twice, 8, then 2 and 3 of the restarted counter
    assert sequence.outliers == 1          # 5000 alone is no discontinuity, nor 4989 drops
    assert sequence.restarts == 1          # 2, 3, 4: the counter restarted, for good
    assert sequence.discontinuities == 0


def test_a_frame_number_may_not_run_ahead_of_its_capture_time():
    sequence = FrameSequence(max_gap=1000)
    period = 1 / RATE
    assert sequence.observe(0, 0.0) == 'new'
    assert sequence.observe(1, period) == 'new'
    assert sequence.observe(4, 4 * period) == 'new'      # 2 and 3 lost: drops
    assert sequence.observe(54, 5 * period) == 'outlier'  # 50 ahead, a frame's time later
    assert sequence.observe(5, 5 * period) == 'new'
    assert sequence.observe(50_000, 50_000 * period) == 'new'  # a long outage: one gap
    assert sequence.dropped == 2 and sequence.discontinuities == 1 and sequence.outliers == 1


# --- the bridge -------------------------------------------------------------------------

def test_one_frame_in_one_frame_out_with_the_capture_stamp():
    bridge = MarkerBridge(AxisMap(), ClockOffsetTracker())
    [out] = bridge.process(batch(0))
    assert out.frame == 0
    # first frame: the offset is its own arrival - capture, so the stamp is its arrival
    assert out.stamp_s == pytest.approx(1000.0 - 900.0 + 1e-3)
    assert out.untracked == 1
    assert bridge.stats.published == 1 and bridge.stats.markers == 3


def test_when_behind_only_the_newest_frame_is_published_and_the_rest_counted():
    bridge = MarkerBridge(backlog_frames=0)
    [out] = bridge.process([batch(0, 1, 2), batch(3, 4)])
    assert out.frame == 4
    assert bridge.stats.skipped == 4 and bridge.stats.published == 1
    assert bridge.stats.dropped == 0


def test_a_short_bunch_is_published_whole_and_a_long_queue_is_cut_to_the_newest():
    bridge = MarkerBridge(backlog_frames=2)
    assert [o.frame for o in bridge.process(batch(0, 1))] == [0, 1]
    assert [o.frame for o in bridge.process(batch(2, 3, 4, 5, 6, 7))] == [5, 6, 7]
    assert bridge.stats.skipped == 3 and bridge.stats.published == 5
    stamps = [o.stamp_s for o in bridge.process(batch(8, 9, 10))]
    np.testing.assert_allclose(np.diff(stamps), 1 / RATE, atol=1e-6)
    with pytest.raises(ValueError, match='backlog_frames'):
        MarkerBridge(backlog_frames=-1)


def test_missing_frame_numbers_are_drops_and_late_frames_are_ignored():
    bridge = MarkerBridge()
    for numbers in [(0,), (1,), (4,), (3,), (5,)]:
        bridge.process(batch(*numbers))
    assert bridge.stats.dropped == 2       # 2 never came, 3 came too late
    assert bridge.stats.stale == 1
    assert bridge.stats.published == 4
    assert bridge.stats.last_frame == 5


def test_stamps_come_from_capture_times_not_arrival():
    bridge = MarkerBridge()
    rng = np.random.default_rng(3)
    stamps, captures = [], []
    for n in range(480):
        f = frame(n)
        arrival = f.time_s - 900.0 + 0.5e-3 + rng.exponential(3e-3)
        [out] = bridge.process(SourceBatch(frames=[ReceivedFrame(f, arrival)]))
        stamps.append(out.stamp_s)
        captures.append(f.time_s - 900.0)
    errors = np.array(stamps[240:]) - np.array(captures[240:])
    assert np.all(errors < 0.6e-3) and np.all(errors >= 0.5e-3 - 1e-9)
    # evenly spaced like the captures, not bunched like the arrivals
    np.testing.assert_allclose(np.diff(stamps[240:]), 1 / RATE, atol=1e-6)


def test_malformed_and_rejected_counts_add_up():
    bridge = MarkerBridge()
    assert bridge.process(SourceBatch(malformed=Counter(bad_magic=2), rejected_senders=1)) \
        == []
    bridge.process(SourceBatch(malformed=Counter(bad_magic=1, size_mismatch=4)))
    assert bridge.stats.malformed == Counter(bad_magic=3, size_mismatch=4)
    assert bridge.stats.malformed_total == 7
    assert bridge.stats.rejected_senders == 1


def test_frames_before_the_ros_clock_starts_are_held_back():
    bridge = MarkerBridge()
    f = frame(0)
    assert bridge.process(SourceBatch(frames=[ReceivedFrame(f, 0.0)])) == []
    assert bridge.stats.waiting_for_clock == 1 and bridge.stats.published == 0
    [out] = bridge.process(SourceBatch(frames=[ReceivedFrame(frame(1), 12.5)]))
    assert out.stamp_s == pytest.approx(12.5)


def test_a_server_restart_is_taken_once_its_frames_persist():
    bridge = MarkerBridge()
    for n in range(1000, 1010):
        bridge.process(batch(n))
    # the server restarts: numbers and capture times start again, at 240 frames a second
    outputs = []
    for n in range(3, 40):
        outputs += bridge.process(batch(n, server_origin_s=0.0, arrival_offset_s=150.0))
    first = outputs[0].frame
    assert [o.frame for o in outputs] == list(range(first, 40))
    assert first - 3 == bridge.stats.clock_outliers <= 13   # about 50 ms of frames dropped
    assert bridge.stats.restarts == 1 and bridge.clock.resets == 1
    for out in outputs:
        assert out.stamp_s == pytest.approx(out.frame / RATE + 150.0 + 1e-3)


# --- what a lying datagram does -----------------------------------------------------------

def stream(bridge, numbers, **kwargs):
    """Process frames one datagram at a time; return the frame numbers published."""
    published = []
    for number in numbers:
        published += [o.frame for o in bridge.process(batch(number, **kwargs))]
    return published


def lie(number, time_us, arrival_s=1000.0 + 100 / RATE - 900.0 + 1e-3):
    """One datagram numbered ``number`` captured at ``time_us``, arriving with frame 100."""
    f = MarkerFrame.build(number, time_us, [10, 11, 12], [1.0, 1.0, 1.0], np.zeros((3, 3)))
    return SourceBatch(frames=[ReceivedFrame(f, arrival_s)])


@pytest.mark.parametrize('number', [100, 0, 50_000])
def test_one_datagram_with_capture_time_0_is_dropped_and_the_stream_goes_on(number):
    bridge = MarkerBridge()
    assert stream(bridge, range(100)) == list(range(100))
    assert bridge.process(lie(number, 0)) == []
    assert bridge.stats.clock_outliers == 1
    outputs = []
    for n in range(100, 900):
        outputs += bridge.process(batch(n))
    assert [o.frame for o in outputs] == list(range(100, 900))
    for out in outputs:  # at the capture instant, not 1.6e9 s away
        assert out.stamp_s == pytest.approx(1000.0 + out.frame / RATE - 900.0 + 1e-3)
    assert bridge.stats.stale == 0 and bridge.clock.resets == 0


@pytest.mark.parametrize('ahead', [2, 50, 100, 5000])
def test_one_datagram_numbered_ahead_does_not_make_the_real_frames_stale(ahead):
    bridge = MarkerBridge()
    assert stream(bridge, range(100)) == list(range(100))
    # numbered ahead of the stream, captured as the next frame
    assert bridge.process(lie(99 + ahead, round((1000.0 + 100 / RATE) * 1e6))) == []
    assert stream(bridge, range(100, 300)) == list(range(100, 300))
    assert bridge.stats.stale == 0
    assert bridge.stats.frame_number_outliers == 1 and bridge.stats.dropped == 0


def test_a_stream_whose_clock_steps_5_s_back_is_followed_with_stamps_never_ahead():
    bridge = MarkerBridge()
    stream(bridge, range(100))
    outputs = []
    for n in range(100, 400):
        outputs += bridge.process(batch(n, server_origin_s=995.0, arrival_offset_s=-895.0))
    assert outputs and all(o.stamp_s <= o.arrival_s + 1e-9 for o in outputs)  # not 4.8 s
    assert [o.frame for o in outputs] == list(range(outputs[0].frame, 400))
    assert outputs[0].frame - 100 == bridge.stats.clock_outliers <= 13
    assert bridge.clock.resets == 1 and bridge.stats.stale == 0
