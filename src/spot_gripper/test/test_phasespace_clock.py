"""Capture time -> ROS time: the offset tracker under clock offset, jitter, drift and jumps."""

import math

import numpy as np
import pytest

from spot_gripper.phasespace.clock import ClockOffsetTracker

RATE = 240.0


def stream(seconds, floor_s=0.3e-3, jitter_s=2e-3, drift=0.0, seed=1,
           server_start_s=5_000.0):
    """Yield (capture on the server clock, arrival on the ROS clock, true ROS capture time)."""
    rng = np.random.default_rng(seed)
    arrival = -math.inf
    for n in range(int(seconds * RATE)):
        true_ros = 100.0 + n / RATE                      # capture instant, ROS clock
        capture = server_start_s + (true_ros - 100.0) * (1 + drift)  # server clock
        # one path, first in first out: a frame cannot overtake the one before
        arrival = max(arrival, true_ros + floor_s + rng.exponential(jitter_s))
        yield capture, arrival, true_ros


@pytest.mark.parametrize('server_ahead_s', [-4_900.0, 0.0, 1_234_567.0])
def test_stamps_recover_capture_time_under_offset_and_jitter(server_ahead_s):
    tracker = ClockOffsetTracker(window_s=5.0)
    errors, naive = [], []
    for capture, arrival, true_ros in stream(20.0, server_start_s=5_000.0 + server_ahead_s):
        tracker.update(capture, arrival)
        stamp = tracker.stamp(capture)
        if arrival > 102.0:              # after a couple of seconds of samples
            assert stamp <= arrival + 1e-9  # never later than its own arrival (float rounding)
            errors.append(stamp - true_ros)
            naive.append(arrival - true_ros)
    errors = np.array(errors)
    # late by the floor delay (0.3 ms) and hardly more; the 2 ms jitter is gone
    assert np.all(errors >= 0.3e-3 - 1e-9)
    assert np.all(errors < 0.3e-3 + 0.1e-3)
    assert errors.std() < 0.05 * np.std(naive)
    assert tracker.offset_s == pytest.approx(100.0 - 5_000.0 - server_ahead_s + 0.3e-3,
                                             abs=0.1e-3)


def test_clock_drift_is_followed_within_the_window():
    tracker = ClockOffsetTracker(window_s=2.0)
    worst = 0.0
    for capture, arrival, true_ros in stream(60.0, drift=100e-6):
        tracker.update(capture, arrival)
        if arrival > 103.0:
            worst = max(worst, abs(tracker.stamp(capture) - true_ros))
    # the estimate lags the drift by at most the window: 100 ppm * 2 s = 0.2 ms (+ floor)
    assert worst < 0.3e-3 + 0.25e-3


def test_a_server_restart_is_adopted_once_its_new_clock_persists():
    tracker = ClockOffsetTracker(window_s=10.0, reset_threshold_s=1.0, confirm_frames=5,
                                 confirm_s=0.049)
    for n in range(100):
        tracker.update(5_000.0 + n / RATE, 100.0 + n / RATE + 1e-3)
    assert tracker.offset_s == pytest.approx(100.0 - 5_000.0 + 1e-3)
    # the server restarts its clock near zero and keeps streaming
    verdicts = []
    for n in range(40):
        arrival = 101.0 + n / RATE + 1e-3
        verdicts.append(tracker.update(0.01 + n / RATE, arrival))
        if verdicts[-1] != ClockOffsetTracker.OUTLIER:
            break
    adopted = len(verdicts) - 1
    # at least five frames over 49 ms (13 at 240 Hz), then the new clock is the stream's
    assert verdicts[-1] == ClockOffsetTracker.REBASED
    assert adopted == 12
    assert tracker.resets == 1 and tracker.outliers == adopted
    assert tracker.stamp(0.01 + adopted / RATE, arrival) == pytest.approx(arrival)


def test_a_reordered_frame_is_not_a_restart():
    tracker = ClockOffsetTracker(reset_threshold_s=1.0)
    tracker.update(10.0, 20.0)
    tracker.update(9.99, 20.001)  # an older frame arriving late
    assert tracker.resets == 0
    assert tracker.offset_s == pytest.approx(10.0)


def test_unordered_arrival_times_are_not_a_clock_jump():
    tracker = ClockOffsetTracker(reset_threshold_s=1.0)
    tracker.update(10.0, 20.004)
    tracker.update(10.004, 20.003)
    assert tracker.resets == 0
    assert tracker.offset_s == pytest.approx(9.999)


def test_the_ros_clock_going_back_restarts_the_estimate():
    tracker = ClockOffsetTracker()
    tracker.update(10.0, 50.0)
    tracker.update(10.1, 50.1)
    tracker.update(10.2, 5.0)  # e.g. a simulation restarted /clock
    assert tracker.resets == 1
    assert tracker.offset_s == pytest.approx(5.0 - 10.2)


def test_old_minima_age_out_of_the_window():
    tracker = ClockOffsetTracker(window_s=1.0)
    tracker.update(0.0, 10.0)          # offset 10.0
    tracker.update(0.5, 10.6)          # 10.1: larger, the minimum stays
    assert tracker.offset_s == pytest.approx(10.0)
    tracker.update(1.2, 11.3)          # 10.1; the first sample is now outside the window
    assert tracker.offset_s == pytest.approx(10.1)


def test_stamps_keep_increasing_when_the_first_frames_were_very_late():
    # A slow start: the first 8 frames wait 30 ms in the socket and are read in a bunch (first
    # in, first out), then every frame comes at the floor delay. The estimate drops at once;
    # stamps keep increasing, at 90 % of the capture spacing where that does not put them
    # more than a frame after their arrival.
    tracker = ClockOffsetTracker(max_slew=0.1)
    period = 1 / RATE
    stamps, arrivals = [], []
    for n in range(400):
        capture = 50.0 + n * period
        arrival = max(50.0 + 7.0 + 0.030 + n * 1e-5, capture + 7.0005)
        assert tracker.update(capture, arrival) == ClockOffsetTracker.ACCEPTED
        stamps.append(tracker.stamp(capture, arrival))
        arrivals.append(arrival)
    stamps, arrivals = np.array(stamps), np.array(arrivals)
    assert np.all(np.diff(stamps) > 0)
    assert np.all(stamps <= arrivals + period + 1e-9)
    assert tracker.offset_s == pytest.approx(7.0005)     # the estimate dropped at once...
    spacing = np.diff(stamps[-100:])
    assert np.all(spacing >= 0.9 * period - 1e-9)        # ...stamps follow the captures
    assert stamps[-1] == pytest.approx(50.0 + 399 * period + 7.0005)  # ...and caught up


# --- capture times that jump ------------------------------------------------------------

SERVER_S = 1_700_000_000.0   # a server clock on the Unix epoch, as OWL servers run


def steady(tracker, frames, start=0, offset_s=-SERVER_S + 200.0, delay_s=0.5e-3):
    """Feed ``frames`` frames from ``start`` at the floor delay; return the last (c, a)."""
    for n in range(start, start + frames):
        capture = SERVER_S + n / RATE
        arrival = capture + offset_s + delay_s
        assert tracker.update(capture, arrival) == ClockOffsetTracker.ACCEPTED, n
    return capture, arrival


@pytest.mark.parametrize('lie_s', [-SERVER_S, -5.0, -1.5, 0.05, 3600.0, 2.0 ** 40])
def test_one_capture_time_that_jumps_is_dropped_and_counted(lie_s):
    tracker = ClockOffsetTracker(window_s=5.0, reset_threshold_s=1.0)
    capture, arrival = steady(tracker, 300)
    offset = tracker.offset_s
    # one datagram, next in line, whose capture time jumped (0 is SERVER_S behind)
    assert tracker.update(capture + 1 / RATE + lie_s, arrival + 1 / RATE) \
        == ClockOffsetTracker.OUTLIER
    assert tracker.outliers == 1 and tracker.resets == 0
    assert tracker.offset_s == offset
    # the stream goes on as if it never came: every stamp at its capture instant
    for n in range(301, 600):
        capture = SERVER_S + n / RATE
        arrival = capture + offset
        assert tracker.update(capture, arrival) == ClockOffsetTracker.ACCEPTED
        assert tracker.stamp(capture, arrival) == pytest.approx(arrival, abs=1e-6)
    assert tracker.outliers == 1 and tracker.resets == 0


def test_a_sender_5_s_behind_for_good_is_followed_once_it_persists():
    tracker = ClockOffsetTracker(window_s=5.0, confirm_frames=5, confirm_s=0.049)
    steady(tracker, 300)
    worst_ahead, verdicts = -math.inf, []
    for n in range(300, 1500):
        capture = SERVER_S - 5.0 + n / RATE     # the same stream, its clock 5 s back
        arrival = SERVER_S + n / RATE - SERVER_S + 200.0 + 0.5e-3
        verdicts.append(tracker.update(capture, arrival))
        if verdicts[-1] != ClockOffsetTracker.OUTLIER:
            worst_ahead = max(worst_ahead, tracker.stamp(capture, arrival) - arrival)
    dropped = verdicts.index(ClockOffsetTracker.REBASED)
    assert dropped == 12                                # 49 ms of frames, then adopted
    assert verdicts[dropped + 1:] == [ClockOffsetTracker.ACCEPTED] * (len(verdicts) - dropped - 1)
    assert tracker.resets == 1 and tracker.outliers == dropped
    assert worst_ahead <= 1e-9                          # never in the future (not 4.8 s)
    assert tracker.offset_s == pytest.approx(-SERVER_S + 205.0 + 0.5e-3)


def test_a_liar_between_the_frames_of_the_stream_is_never_adopted():
    tracker = ClockOffsetTracker(confirm_frames=2, confirm_s=0.0)
    steady(tracker, 100)
    for n in range(100, 400):
        capture = SERVER_S + n / RATE
        arrival = capture - SERVER_S + 200.0 + 0.5e-3
        assert tracker.update(capture - 5.0, arrival) == ClockOffsetTracker.OUTLIER
        assert tracker.update(capture, arrival + 1e-5) == ClockOffsetTracker.ACCEPTED
    assert tracker.resets == 0 and tracker.outliers == 300


def test_a_burst_of_lies_cannot_confirm_a_time_base_on_its_own():
    tracker = ClockOffsetTracker(confirm_frames=5, confirm_s=0.05)
    capture, arrival = steady(tracker, 100)
    for k in range(50):  # 50 consistent lies within 5 ms of arrival time
        verdict = tracker.update(k / RATE, arrival + k * 1e-4)
        assert verdict == ClockOffsetTracker.OUTLIER
    steady(tracker, 100, start=100)
    assert tracker.resets == 0


def test_stamps_are_never_negative_nor_more_than_a_frame_after_arrival():
    rng = np.random.default_rng(7)
    tracker = ClockOffsetTracker(window_s=2.0)
    arrival = 0.0005
    for n in range(20_000):
        arrival += 1 / RATE
        capture = 10.0 + n / RATE + rng.choice([0.0, 0.0, 0.0, -0.02, 0.02, -30.0, 1e6])
        delay = rng.exponential(2e-3)
        if tracker.update(capture, arrival + delay) != ClockOffsetTracker.OUTLIER:
            stamp = tracker.stamp(capture, arrival + delay)
            assert 0.0 <= stamp <= arrival + delay + tracker.frame_period_s + 1e-9


def test_bad_arguments_are_refused():
    with pytest.raises(ValueError, match='window_s'):
        ClockOffsetTracker(window_s=0.0)
    with pytest.raises(ValueError, match='max_slew'):
        ClockOffsetTracker(max_slew=1.0)
    with pytest.raises(ValueError, match='finite'):
        ClockOffsetTracker().update(math.nan, 1.0)
    with pytest.raises(ValueError, match='window_s'):
        ClockOffsetTracker(window_s=math.nan)
    with pytest.raises(ValueError, match='confirm_s'):
        ClockOffsetTracker(window_s=1.0, confirm_s=2.0)
    assert math.isnan(ClockOffsetTracker().offset_s)
