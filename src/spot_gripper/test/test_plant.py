"""The simulated gripper: its chain of parts, and its calibration to the paper's plant.

The calibration targets are the paper's uncontrolled left-proximal joint (Sec. V.B.2,
Figs. 11-13), within +-30 %: straight arm, hold: max error ~5 deg, lag 2.48 s; bent arm,
hold: ~9 deg, 3.85 s; moving arm, sine: mean error up to ~18 deg.
"""

from dataclasses import replace
import math

import numpy as np
import pytest

from spot_gripper.config import ConfigError, flatten, load_yaml, node_parameters
from spot_gripper.cstm import BoucWenParameters, CstmModel
from spot_gripper.joints import ARM_JOINTS, GRIPPER_JOINTS
from spot_gripper.plant import GripperPlant
from spot_gripper.plant_parameters import (
    PLANT_SPECS,
    FrictionCase,
    MeasurementParameters,
    ServoParameters,
    TrialVariation,
    load_plant_parameters,
    plant_parameters_from_mapping,
)
from spot_gripper.simulation import run_closed_loop, run_trials

DEG = math.pi / 180.0
DT = 0.02


@pytest.fixture(scope='module')
def params():
    return load_plant_parameters()


def quiet(params, **changes):
    """Return the configured plant without noise or trial variation (and ``changes``)."""
    return replace(params, measurement=MeasurementParameters(noise_rad=0.0, latency_s=0.02),
                   variation=TrialVariation(), **changes)


def frictionless(params):
    ideal = FrictionCase(BoucWenParameters(alpha1=1.0, alpha2=1.0, A=0.0, nu=1.0, delta=0.0),
                         0.0)
    return quiet(params, straight=ideal, bent=ideal)


# ------------------------------------------------------------------------ calibration
@pytest.fixture(scope='module')
def uncontrolled(params):
    return {
        'straight': run_closed_loop('none', 'straight', 'hold', plant=params, seed=0),
        'bent': run_closed_loop('none', 'bent', 'hold', plant=params, seed=0),
        'moving': run_trials('none', 'moving', 'sine', trials=3, plant=params, seed=0),
    }


@pytest.mark.parametrize('arm, max_error_deg, lag_s', [
    ('straight', 5.0, 2.48),
    ('bent', 9.0, 3.85),
])
def test_uncontrolled_static_arm_matches_the_paper(uncontrolled, arm, max_error_deg, lag_s):
    metrics = uncontrolled[arm].metrics
    assert metrics['max_abs_error_deg'] == pytest.approx(max_error_deg, rel=0.3)
    assert metrics['phase_lag_s'] == pytest.approx(lag_s, rel=0.3)


def test_bent_arm_trajectory_stays_above_the_reference(uncontrolled):
    # paper: "the mean trajectory is entirely above the reference signal" (the springs cannot
    # open the gripper as far as commanded against the friction)
    run = uncontrolled['bent']
    start, end = run.transient
    window = (run.t > start + 10.0) & (run.t < end)
    error = run.measured[window] - run.reference[window]
    assert np.mean(error > 0.0) > 0.97
    bent_error = uncontrolled['bent'].metrics['max_abs_error_deg']
    assert bent_error > uncontrolled['straight'].metrics['max_abs_error_deg'] + 2.0


def test_uncontrolled_moving_arm_falls_far_below_the_reference(uncontrolled):
    runs, summary = uncontrolled['moving']
    mean_trajectory = summary['mean_trajectory']
    assert mean_trajectory['max_abs_error_deg'] == pytest.approx(18.0, rel=0.3)
    # below the reference, much further than in either static arm
    assert mean_trajectory['mean_error_deg'] < -3.0
    window = runs[0].t > 30.0
    assert np.min(runs[0].measured[window] - runs[0].reference[window]) < -12.0 * DEG


def test_the_hysteresis_loop_has_flat_dead_zones_at_reversals(params, uncontrolled):
    def dead_zone_deg(run):
        # at the trough of the reference (-70 deg) the output stays put while the reference
        # turns back: how far the reference has risen when the output has risen by 0.2 deg
        trough = run.transient[0] + 36.0 * 3  # the third trough of the 72 s cycle
        after = run.t >= trough
        y = run.true_angle[after]
        r = run.reference[after]
        low = np.argmin(y[:500])
        moved = low + np.argmax(y[low:] > y[low] + 0.2 * DEG)
        return (r[moved] - r[0]) / DEG

    with_play = dead_zone_deg(uncontrolled['straight'])
    no_play = replace(params, straight=replace(params.straight, play_rad=0.0))
    without = dead_zone_deg(run_closed_loop('none', 'straight', 'hold', plant=no_play,
                                            duration=300.0))
    assert with_play > 1.5
    assert without < 0.6 * with_play


# ------------------------------------------------------------------------ the chain
def test_a_frictionless_plant_follows_the_command(params):
    plant = GripperPlant(frictionless(params), 'straight', joints=('left_proximal',))
    for _ in range(200):
        plant.step({'left_proximal': -0.5}, DT)
    assert plant.angles()['left_proximal'] == pytest.approx(-0.5, abs=1e-4)


def test_the_transmission_is_the_cstm_model_through_the_moment_arm(params):
    # no play, a fast servo and link: the joint angle is the CSTM output over the moment arm
    p = quiet(params, straight=replace(params.straight, play_rad=0.0),
              servo=replace(params.servo, time_constant_s=1e-4),
              link=replace(params.link, natural_frequency_rad_s=2000.0, damping_ratio=1.0))
    plant = GripperPlant(p, 'straight', joints=('left_proximal',))
    model = CstmModel(p.straight.cstm)
    arm_mm = p.moment_arm_mm
    for k in range(1, 400):
        u = -0.6 * math.sin(k * DT * 1.3)
        plant.step({'left_proximal': u}, DT)
        expected = model.step(arm_mm * u, DT) / arm_mm
        assert plant.angles()['left_proximal'] == pytest.approx(expected, abs=1e-6)


def test_servo_rate_limit_and_saturation(params):
    p = quiet(params)
    plant = GripperPlant(p, 'straight', joints=('left_proximal',))
    plant.step({'left_proximal': -10.0}, DT)
    position, velocity, _ = plant.servo_state()['left_proximal']
    assert position == pytest.approx(-p.servo.rate_limit_rad_s * DT)
    assert velocity == pytest.approx(-p.servo.rate_limit_rad_s)
    for _ in range(300):
        plant.step({'left_proximal': -10.0}, DT)
    assert plant.servo_state()['left_proximal'][0] == pytest.approx(p.servo.min_rad)


def test_the_servo_responds_as_a_first_order_lag(params):
    p = quiet(params)
    plant = GripperPlant(p, 'straight', joints=('left_proximal',))
    plant.step({'left_proximal': -0.05}, DT)  # small: no rate limit
    fraction = plant.servo_state()['left_proximal'][0] / -0.05
    assert fraction == pytest.approx(1.0 - math.exp(-DT / p.servo.time_constant_s))


def test_the_measurement_is_one_sample_late(params):
    plant = GripperPlant(quiet(params), 'straight', joints=('left_proximal',))
    truth = [plant.angles()['left_proximal']]
    for k in range(50):
        plant.step({'left_proximal': -0.01 * k}, DT)
        truth.append(plant.angles()['left_proximal'])
        # now, at t_k, the measurement shows the angle at t_(k-1)
        assert plant.measure_joint('left_proximal') == truth[-2]
    assert truth[-1] != truth[-2]


@pytest.mark.parametrize('dt', [0.02, 0.01, 0.005])
def test_the_measurement_delay_is_a_time_whatever_the_sample_period(params, dt):
    # simulate --dt 0.005 keeps the robot's 20 ms, not one sample of 5 ms
    plant = GripperPlant(quiet(params), 'straight', joints=('left_proximal',))
    assert params.measurement.latency_s == pytest.approx(0.02)
    late = round(0.02 / dt)
    truth = [plant.angles()['left_proximal']]
    for k in range(int(1.0 / dt)):
        plant.step({'left_proximal': -0.5 * k * dt}, dt)
        truth.append(plant.angles()['left_proximal'])
        assert plant.measure_joint('left_proximal') == truth[max(0, len(truth) - 1 - late)]
    assert truth[-1] != truth[-2]


def test_a_plant_file_with_the_latency_in_samples_is_refused_naming_the_new_key():
    section = plant_section()
    section['measurement'] = {'noise_deg': 0.1, 'latency_samples': 1}
    with pytest.raises(ConfigError, match='latency_s, in seconds'):
        plant_parameters_from_mapping(section)


def test_measurement_noise_has_the_configured_size(params):
    plant = GripperPlant(params, 'straight', seed=4, joints=('left_proximal',))
    errors = []
    for _ in range(2000):
        truth = plant.angles()['left_proximal']
        plant.step({}, DT)
        errors.append(plant.measure()['left_proximal'] - truth)
    assert np.std(errors) == pytest.approx(params.measurement.noise_rad, rel=0.1)
    assert abs(np.mean(errors)) < 0.1 * params.measurement.noise_rad


def test_the_same_seed_gives_the_same_trial_and_another_seed_another(params):
    def trace(seed):
        plant = GripperPlant(params, 'moving', seed=seed)
        out = []
        for k in range(1500):
            plant.step({j: -0.8 + 0.2 * math.sin(0.05 * k) for j in GRIPPER_JOINTS}, DT)
            out.append(list(plant.measure().values()))
        return np.array(out)

    first = trace(11)
    assert np.array_equal(first, trace(11))
    assert not np.allclose(first, trace(12))


def test_arm_configurations_expose_the_arm_joint_angles(params):
    assert GripperPlant(params, 'straight').arm_angles() == {j: 0.0 for j in ARM_JOINTS}
    bent = GripperPlant(params, 'bent').arm_angles()
    assert bent == {j: pytest.approx(90.0 * DEG) for j in ARM_JOINTS}
    moving = GripperPlant(params, 'moving')
    m = params.moving
    assert moving.arm_angles(0.0)['shoulder'] == pytest.approx(m.low_rad)
    assert moving.arm_angles(m.start_s + m.period_s / 2)['elbow'] == pytest.approx(m.high_rad)
    samples = [moving.arm_angles(t)['wrist'] for t in np.arange(0.0, 200.0, 0.5)]
    assert min(samples) >= m.low_rad - 1e-12 and max(samples) <= m.high_rad + 1e-12
    moving.step({}, DT)
    angles = moving.angles()
    assert set(angles) == set(ARM_JOINTS) | set(GRIPPER_JOINTS)


def test_the_moving_arm_sweeps_the_cstm_between_straight_and_bent(params):
    plant = GripperPlant(params, 'moving')
    m = params.moving
    assert plant.cstm_parameters(0.0) == params.straight.cstm
    at_bent = plant.cstm_parameters(m.start_s + m.period_s / 2)
    for key, value in params.bent.cstm.as_dict().items():
        assert at_bent.as_dict()[key] == pytest.approx(value)
    middle = plant.cstm_parameters(m.start_s + m.period_s / 4).alpha1
    assert middle == pytest.approx(0.5 * (params.straight.cstm.alpha1
                                          + params.bent.cstm.alpha1))


def test_joints_not_simulated_read_nan(params):
    plant = GripperPlant(params, 'straight', joints=('left_proximal',))
    plant.step({'left_proximal': -0.2}, DT)
    assert math.isnan(plant.measure()['right_distal'])
    assert set(plant.servo_state()) == {'left_proximal'}


# ------------------------------------------------------------------------ parameters
def plant_section():
    from spot_gripper.config import config_path
    return node_parameters(load_yaml(config_path('plant.yaml')), 'mock_hardware')['plant']


@pytest.mark.parametrize('edit, key', [
    (lambda p: p.pop('straight'), 'straight'),
    (lambda p: p['bent'].update(play_deg=-1.0), 'plant.bent'),
    (lambda p: p['bent'].update(nu='stiff'), 'plant.bent.nu'),
    (lambda p: p['servo'].update(speed=3.0), 'plant.servo.speed'),
    (lambda p: p['moving'].update(play_reduction=2.0), 'play_reduction'),
    (lambda p: p.update(colour='red'), 'plant.colour'),
])
def test_bad_plant_parameters_are_rejected_naming_the_key(edit, key):
    section = plant_section()
    edit(section)
    with pytest.raises(ConfigError, match=key.replace('.', r'\.')):
        plant_parameters_from_mapping(section)


def test_a_file_without_a_plant_section_is_rejected(tmp_path):
    path = tmp_path / 'plant.yaml'
    path.write_text('mock_hardware:\n  ros__parameters:\n    rate_hz: 50.0\n')
    with pytest.raises(ConfigError, match='plant'):
        load_plant_parameters(path)


def test_bad_arm_and_dt_are_rejected(params):
    with pytest.raises(ValueError, match='arm'):
        GripperPlant(params, 'twisted')
    with pytest.raises(ValueError, match='dt'):
        GripperPlant(params).step({}, 0.0)


def test_a_missing_or_nan_command_keeps_the_last_goal(params):
    plant = GripperPlant(quiet(params), 'straight', joints=('left_proximal',))
    plant.step({'left_proximal': -0.8}, DT)
    for command in ({}, {'left_proximal': math.nan}):
        for _ in range(100):
            plant.step(command, DT)
    assert plant.servo_state()['left_proximal'][0] == pytest.approx(-0.8, abs=1e-6)


def test_the_plant_does_not_depend_on_the_sample_time(params):
    # exact updates for the CSTM, servo and link: halving dt changes nothing that matters
    coarse = run_closed_loop('none', 'bent', 'hold', plant=params, duration=200.0, dt=0.02)
    fine = run_closed_loop('none', 'bent', 'hold', plant=params, duration=200.0, dt=0.01)
    for name in ('max_abs_error_deg', 'rms_error_deg', 'phase_lag_s'):
        assert fine.metrics[name] == pytest.approx(coarse.metrics[name], rel=0.05), name


def test_the_plant_schema_knows_every_key_of_the_shipped_file_and_converts_its_units():
    assert set(flatten(plant_section())) == set(PLANT_SPECS)
    plant = plant_parameters_from_mapping(plant_section())
    assert plant.servo.rate_limit_rad_s == pytest.approx(math.radians(300.0))
    assert plant.bent.play_rad == pytest.approx(math.radians(5.0))
    assert plant.moment_arm_mm == 10.0  # kept in mm, as its name says


def test_only_the_two_cstms_are_required():
    minimal = {arm: plant_section()[arm] for arm in ('straight', 'bent')}
    plant = plant_parameters_from_mapping(minimal)
    assert plant.servo == ServoParameters() and plant.measurement.latency_s == 0.02
