"""Joint velocity estimation from noisy angles with jittery capture stamps."""

import math

import numpy as np
import pytest

from spot_gripper.estimation import JointVelocityEstimator, StampOrderError, VelocityFilter
from spot_gripper.kinematics import wrap_angle


def jittery_stamps(rng, count, rate_hz=50.0, jitter=0.3):
    """Capture stamps at about ``rate_hz`` with +-``jitter`` of a period of jitter."""
    period = 1.0 / rate_hz
    steps = period * (1.0 + rng.uniform(-jitter, jitter, count))
    return 100.0 + np.cumsum(steps)


def test_constant_rate_sweep_gives_the_rate_despite_stamp_jitter():
    rng = np.random.default_rng(1)
    rate = math.radians(5.0)  # the paper's 5 deg/s
    velocity = VelocityFilter(cutoff_hz=2.0)
    stamps = jittery_stamps(rng, 200)
    out = [velocity.update(t, 0.3 + rate * (t - stamps[0])) for t in stamps]
    assert math.isnan(out[0])
    assert out[-1] == pytest.approx(rate, rel=1e-9)


def test_the_response_to_a_rate_step_follows_the_first_order_law_at_any_stamps():
    rng = np.random.default_rng(2)
    cutoff = 3.0
    tau = 1.0 / (2 * math.pi * cutoff)
    velocity = VelocityFilter(cutoff_hz=cutoff)
    stamps = jittery_stamps(rng, 120, jitter=0.45)
    t0 = stamps[20]
    rate = 0.8

    def angle(t):
        return 0.1 + rate * max(0.0, t - t0)

    for k, t in enumerate(stamps):
        v = velocity.update(t, angle(t))
        if 1 <= k <= 20:
            assert v == pytest.approx(0.0, abs=1e-12)
        elif k > 20:
            # exact discretisation: the error decays as exp(-(t - t0) / tau)
            assert v == pytest.approx(rate * (1.0 - math.exp(-(t - t0) / tau)), rel=1e-9)


def test_filtering_reduces_quantisation_noise_of_the_raw_difference():
    rng = np.random.default_rng(3)
    lsb = math.radians(0.02)
    stamps = jittery_stamps(rng, 2000)
    angles = np.round((0.2 + 0.05 * (stamps - stamps[0])) / lsb) * lsb
    angles += rng.normal(0.0, lsb, len(angles))
    velocity = VelocityFilter(cutoff_hz=2.0)
    filtered = np.array([velocity.update(t, a) for t, a in zip(stamps, angles, strict=True)])
    raw = np.diff(angles) / np.diff(stamps)
    settled = filtered[200:]
    assert abs(settled.mean() - 0.05) < 0.005
    assert settled.std() < raw[200:].std() / 3


def test_a_sweep_through_plus_minus_pi_gives_no_spike():
    velocity = VelocityFilter(cutoff_hz=5.0)
    stamps = np.arange(1.0, 3.0, 0.02)
    out = [velocity.update(t, wrap_angle(3.0 + 1.0 * (t - 1.0))) for t in stamps]
    assert max(abs(v - 1.0) for v in out[1:]) < 1e-9


def test_a_nan_angle_gives_nan_velocity_and_restarts_the_filter():
    velocity = VelocityFilter(cutoff_hz=2.0)
    for k in range(10):
        velocity.update(0.02 * k, 0.5 * 0.02 * k)
    assert velocity.velocity == pytest.approx(0.5)
    assert math.isnan(velocity.update(0.20, math.nan))
    assert math.isnan(velocity.update(0.22, 1.0))      # no previous angle: unknown
    # the filter restarts at the raw difference, not blended with the old estimate
    assert velocity.update(0.24, 1.0 - 0.02 * 3.0) == pytest.approx(-3.0)


def test_a_gap_longer_than_max_gap_restarts_the_filter():
    velocity = VelocityFilter(cutoff_hz=2.0, max_gap_s=0.1)
    velocity.update(0.0, 0.0)
    assert velocity.update(0.05, 0.05) == pytest.approx(1.0)
    assert math.isnan(velocity.update(1.0, 0.3))
    assert velocity.update(1.05, 0.4) == pytest.approx(2.0)


def test_non_increasing_stamps_are_rejected_and_change_nothing():
    velocity = VelocityFilter(cutoff_hz=2.0)
    velocity.update(1.0, 0.0)
    velocity.update(1.1, 0.1)
    before = velocity.velocity
    with pytest.raises(StampOrderError):
        velocity.update(1.1, 5.0)
    with pytest.raises(StampOrderError):
        velocity.update(1.05, 5.0)
    with pytest.raises(StampOrderError):
        velocity.update(math.nan, 5.0)
    assert velocity.velocity == before
    assert velocity.update(1.2, 0.2) == pytest.approx(1.0)


@pytest.mark.parametrize('cutoff', [0.0, -1.0, math.nan, math.inf])
def test_a_bad_cutoff_is_rejected(cutoff):
    with pytest.raises(ValueError, match='cut-off'):
        VelocityFilter(cutoff_hz=cutoff)
    estimator = JointVelocityEstimator(['elbow'], cutoff_hz=1.0)
    with pytest.raises(ValueError, match='cut-off'):
        estimator.cutoff_hz = cutoff
    assert estimator.cutoff_hz == 1.0


def test_joint_estimator_keeps_joints_independent():
    estimator = JointVelocityEstimator(['elbow', 'left_proximal'], cutoff_hz=5.0)
    for k in range(20):
        t = 0.02 * k
        lp = math.nan if k == 15 else -0.4 * t
        out = estimator.update(t, {'elbow': 0.2 * t, 'left_proximal': lp})
    assert out['elbow'] == pytest.approx(0.2)
    assert out['left_proximal'] == pytest.approx(-0.4)  # restarted after k=15, back by k=17
    missing = estimator.update(0.5, {'elbow': 0.1})
    assert math.isnan(missing['left_proximal'])
    with pytest.raises(StampOrderError):
        estimator.update(0.5, {'elbow': 0.1})


def test_changing_the_cutoff_keeps_the_estimate():
    estimator = JointVelocityEstimator(['wrist'], cutoff_hz=1.0)
    for k in range(50):
        estimator.update(0.02 * k, {'wrist': 0.3 * 0.02 * k})
    estimator.cutoff_hz = 10.0
    assert estimator.update(1.0, {'wrist': 0.3})['wrist'] == pytest.approx(0.3)


# --- stamps that jump: the order guard recovers by itself -----------------------------------

def sweep(estimator, stamps, rate=0.2):
    """Feed a constant-rate sweep at ``stamps``; return the outcomes (velocity or 'rejected')."""
    out = []
    for t in stamps:
        try:
            out.append(estimator.update(t, {'elbow': rate * (t % 100.0)})['elbow'])
        except StampOrderError:
            out.append('rejected')
    return out


def test_a_lone_frame_from_the_past_is_rejected_and_the_stream_goes_on():
    estimator = JointVelocityEstimator(['elbow'], cutoff_hz=5.0, rebase_frames=5)
    sweep(estimator, 10.0 + 0.02 * np.arange(50))
    assert sweep(estimator, [1.0]) == ['rejected']
    out = sweep(estimator, 11.0 + 0.02 * np.arange(50))
    assert out[-1] == pytest.approx(0.2) and 'rejected' not in out
    assert estimator.time_base_changes == 0


def test_after_one_stamp_far_in_the_future_the_stream_is_taken_back_within_a_few_frames():
    estimator = JointVelocityEstimator(['elbow'], cutoff_hz=5.0, rebase_frames=5)
    sweep(estimator, 10.0 + 0.02 * np.arange(50))
    sweep(estimator, [10.0 + 1.6e9])            # accepted: nothing says it is wrong yet
    out = sweep(estimator, 11.0 + 0.02 * np.arange(200))
    # the next four are older than it; the fifth in a row confirms the stream's time base
    assert out[:4] == ['rejected'] * 4
    assert math.isnan(out[4])                    # the filter restarts there
    assert 'rejected' not in out[5:] and out[-1] == pytest.approx(0.2)
    assert estimator.time_base_changes == 1


def test_stamps_that_step_back_for_good_are_a_new_time_base():
    estimator = JointVelocityEstimator(['elbow'], cutoff_hz=5.0, rebase_frames=3)
    sweep(estimator, 100.0 + 0.02 * np.arange(50))
    out = sweep(estimator, 5.0 + 0.02 * np.arange(50))   # e.g. a simulation restarted
    assert out[:2] == ['rejected'] * 2 and 'rejected' not in out[2:]
    assert out[-1] == pytest.approx(0.2)
    assert estimator.time_base_changes == 1


def test_repeated_frames_are_rejected_and_never_taken_for_a_new_time_base():
    estimator = JointVelocityEstimator(['elbow'], cutoff_hz=5.0, rebase_frames=2)
    stamps = 10.0 + 0.02 * np.arange(100)
    out = sweep(estimator, np.repeat(stamps, 2))     # every frame twice
    assert out[1::2] == ['rejected'] * 100
    assert out[-2] == pytest.approx(0.2) and estimator.time_base_changes == 0
    with pytest.raises(ValueError, match='rebase_frames'):
        JointVelocityEstimator(['elbow'], cutoff_hz=5.0, rebase_frames=0)
