"""Metrics on synthetic signals whose lag, error and overshoot are known."""

import math

import numpy as np
import pytest

from spot_gripper.analysis.metrics import (
    max_abs_error_deg,
    overshoot_deg,
    phase_lag_s,
    rms_error_deg,
    tracking_metrics,
)

DEG = math.pi / 180.0
W = 5.0 * DEG  # the paper's angular frequency, rad/s


def sine(t, lag=0.0, offset_deg=0.0):
    return (-57.5 + offset_deg) * DEG + 12.5 * DEG * np.cos(W * (t - lag))


@pytest.mark.parametrize('lag', [0.0, 0.37, 1.15, 2.48, 3.85, -0.5])
def test_phase_lag_finds_a_known_delay_to_a_fraction_of_a_sample(lag):
    t = np.arange(0.0, 500.0, 0.02)
    assert phase_lag_s(t, sine(t), sine(t, lag, offset_deg=4.0), 30.0, 500.0) == \
        pytest.approx(lag, abs=0.01)


def test_phase_lag_copes_with_noise_nan_and_uneven_sampling():
    rng = np.random.default_rng(3)
    t = np.sort(rng.uniform(0.0, 400.0, 16000))
    y = sine(t, 1.5) + rng.normal(0.0, 0.1 * DEG, t.size)
    y[rng.integers(0, t.size, 400)] = np.nan
    assert phase_lag_s(t, sine(t), y, 20.0, 400.0) == pytest.approx(1.5, abs=0.05)


def test_error_metrics_of_a_known_offset_and_lag():
    t = np.arange(0.0, 720.0, 0.02)
    r = sine(t)
    y = r + 2.0 * DEG
    assert max_abs_error_deg(t, r, y) == pytest.approx(2.0)
    assert rms_error_deg(t, r, y) == pytest.approx(2.0)
    # a pure lag L on amplitude a: error amplitude 2 a sin(w L / 2), RMS that over sqrt 2
    lag = 3.0
    y = sine(t, lag)
    amplitude = 2.0 * 12.5 * math.sin(W * lag / 2.0)
    assert max_abs_error_deg(t, r, y, 100.0) == pytest.approx(amplitude, rel=1e-3)
    assert rms_error_deg(t, r, y, 0.0, 720.0 - 0.02) == pytest.approx(amplitude / math.sqrt(2),
                                                                       rel=1e-3)


def test_overshoot_is_how_far_the_output_leaves_the_reference_range():
    t = np.arange(0.0, 200.0, 0.02)
    r = sine(t)
    y = r.copy()
    assert overshoot_deg(t, r, y) == 0.0
    y[5000] = -71.5 * DEG  # past -70 deg by 1.5 deg
    assert overshoot_deg(t, r, y) == pytest.approx(1.5)
    y[6000] = -42.0 * DEG  # past -45 deg by 3 deg
    assert overshoot_deg(t, r, y) == pytest.approx(3.0)


def test_tracking_metrics_skip_the_initial_transient_and_score_the_steady_phase():
    t = np.arange(0.0, 500.0, 0.02)
    r = np.where(t < 20.0, 0.0, sine(t))
    r = np.where(t >= 308.0, -45.0 * DEG, r)
    y = np.where(t < 20.0, 0.0, sine(t, 1.0))
    y = np.where(t >= 308.0, -44.5 * DEG, y)
    y[(t > 20.0) & (t < 25.0)] = 0.0  # the plant has not moved yet: not scored
    metrics = tracking_metrics(t, r, y, start_s=20.0, settle_s=10.0,
                               transient=(20.0, 308.0), steady=(308.0, 500.0))
    assert metrics['phase_lag_s'] == pytest.approx(1.0, abs=0.02)
    assert metrics['steady_state_error_deg'] == pytest.approx(0.5)
    assert metrics['max_abs_error_deg'] < 1.5
    assert metrics['overshoot_deg'] == pytest.approx(0.5)
    no_steady = tracking_metrics(t, r, y, start_s=20.0)
    assert math.isnan(no_steady['steady_state_error_deg'])


def test_an_empty_window_gives_nan_not_an_error():
    t = np.arange(0.0, 10.0, 0.02)
    assert math.isnan(max_abs_error_deg(t, t, t, 20.0, 30.0))
    assert math.isnan(phase_lag_s(t, t, t, 20.0, 30.0))


def test_a_periodic_reference_gives_the_smallest_lag_not_one_a_period_off():
    # a 10 s triangle wave (the ramp reading of "5 deg/s"): lags 0.6 s and 0.6 - 10 s
    # correlate alike; the meaningful one is 0.6 s
    t = np.arange(0.0, 300.0, 0.02)

    def triangle(time):
        phase = np.mod(time / 10.0, 1.0)
        return (-45.0 - 25.0 * (1.0 - np.abs(1.0 - 2.0 * phase))) * DEG

    assert phase_lag_s(t, triangle(t), triangle(t - 0.6), 30.0, 300.0) == \
        pytest.approx(0.6, abs=0.02)
