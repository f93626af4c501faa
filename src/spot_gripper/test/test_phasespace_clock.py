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


def test_a_server_restart_starts_a_new_estimate_at_once():
    tracker = ClockOffsetTracker(window_s=10.0, reset_threshold_s=1.0)
    for n in range(100):
        tracker.update(5_000.0 + n / RATE, 100.0 + n / RATE + 1e-3)
    assert tracker.offset_s == pytest.approx(100.0 - 5_000.0 + 1e-3)
    # the server restarts its clock near zero
    tracker.update(0.01, 101.0 + 1e-3)
    assert tracker.resets == 1
    assert tracker.stamp(0.01) == pytest.approx(101.0 + 1e-3)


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
    tracker = ClockOffsetTracker(max_slew=0.1)
    period = 1 / RATE
    delays = [0.030, 0.020, 0.012] + [0.0005] * 200  # a slow start, then the floor
    stamps = []
    for n, delay in enumerate(delays):
        capture = 50.0 + n * period
        tracker.update(capture, capture + 7.0 + delay)
        stamps.append(tracker.stamp(capture))
    spacing = np.diff(stamps)
    assert np.all(spacing >= 0.9 * period - 1e-9)       # shrinks by at most 10 %
    assert tracker.offset_s == pytest.approx(7.0005)     # the estimate dropped at once...
    assert stamps[-1] == pytest.approx(50.0 + 202 * period + 7.0005)  # ...and stamps caught up


def test_bad_arguments_are_refused():
    with pytest.raises(ValueError, match='window_s'):
        ClockOffsetTracker(window_s=0.0)
    with pytest.raises(ValueError, match='max_slew'):
        ClockOffsetTracker(max_slew=1.0)
    with pytest.raises(ValueError, match='finite'):
        ClockOffsetTracker().update(math.nan, 1.0)
    assert math.isnan(ClockOffsetTracker().offset_s)
