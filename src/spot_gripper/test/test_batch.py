"""The batch simulation is the single-trial closed loop, trial for trial, for the same seed."""

from dataclasses import replace

import numpy as np
import pytest

from spot_gripper.batch import Trial, file_params, run_batch
from spot_gripper.controllers import make_controller
from spot_gripper.maneuvers import load_maneuver
from spot_gripper.plant_parameters import load_plant_parameters
from spot_gripper.simulation import run_closed_loop

KINDS = ('none', 'pid', 'indirect', 'l1')
MANEUVER = {'straight': 'hold', 'bent': 'hold', 'moving': 'sine'}


def paper_params(kind: str) -> dict:
    return file_params(kind)[0]


def test_every_case_of_a_batch_equals_its_single_trial_run():
    plant = load_plant_parameters()
    duration = 90.0
    maneuvers = {name: load_maneuver(kind=name, duration_s=duration) for name in ('hold', 'sine')}
    trials = [Trial(kind, paper_params(kind), arm, seed, plant, maneuvers[MANEUVER[arm]])
              for kind in KINDS for arm in MANEUVER for seed in (0, 7)]
    batch = run_batch(trials, duration)
    for i, trial in enumerate(trials):
        single = run_closed_loop(trial.controller, trial.arm, MANEUVER[trial.arm],
                                 duration=duration, seed=trial.seed, plant=plant)
        np.testing.assert_allclose(batch.reference[i], single.reference, rtol=0, atol=0)
        np.testing.assert_allclose(batch.measured[i], single.measured, rtol=0, atol=1e-9,
                                   err_msg=f'{trial.controller} {trial.arm} {trial.seed}')
        np.testing.assert_allclose(batch.command[i], single.command, rtol=0, atol=1e-9)
        np.testing.assert_allclose(batch.true_angle[i], single.true_angle, rtol=0, atol=1e-9)


def test_a_batch_at_another_period_keeps_the_latency_in_seconds_as_the_single_run():
    plant = load_plant_parameters()
    plant = replace(plant, measurement=replace(plant.measurement, latency_s=0.04))
    hold = load_maneuver(kind='hold', duration_s=40.0)
    trials = [Trial('pid', paper_params('pid'), 'straight', 2, plant, hold)]
    batch = run_batch(trials, 40.0, dt=0.01)
    single = run_closed_loop('pid', 'straight', 'hold', duration=40.0, seed=2, plant=plant,
                             dt=0.01)
    np.testing.assert_allclose(batch.measured[0], single.measured, rtol=0, atol=1e-9)
    # four samples of 10 ms late: the measurement at t shows the angle at t - 0.04 s
    np.testing.assert_allclose(single.measured[4:] - single.true_angle[:-4], 0.0,
                               atol=6 * plant.measurement.noise_rad)


def test_perturbed_plants_and_other_gains_in_one_batch_equal_their_single_runs():
    plant = load_plant_parameters()
    slow = replace(plant, link=replace(plant.link, natural_frequency_rad_s=7.0),
                   measurement=replace(plant.measurement, latency_s=0.06,
                                       noise_rad=2.0 * plant.measurement.noise_rad))
    hold = load_maneuver(kind='hold', duration_s=60.0)
    pid = {**paper_params('pid'), 'kp': 1.1, 'ki': 2.0}
    l1 = {**paper_params('l1'), 'gamma': 40.0, 'k': 8.0}
    trials = [Trial('pid', pid, 'bent', 3, slow, hold),
              Trial('l1', l1, 'straight', 4, plant, hold),
              Trial('l1', l1, 'bent', 5, slow, hold)]
    batch = run_batch(trials, 60.0)
    for i, trial in enumerate(trials):
        law = make_controller(trial.controller, trial.params)
        single = run_closed_loop(trial.controller, trial.arm, 'hold', duration=60.0,
                                 seed=trial.seed, plant=trial.plant, controller=law)
        np.testing.assert_allclose(batch.measured[i], single.measured, rtol=0, atol=1e-9)
        assert batch.counters['rate_limited'][i] == law.counters.rate_limited
        assert batch.counters['saturated'][i] == law.counters.saturated


def test_the_loop_rules_hold_in_a_batch_as_in_the_single_trial_loop():
    # a reference off zero before the switch-on and outside the joint's limits: the loop
    # starts where the servo holds (0), passes the clipped reference through at the rate
    # limit while OFF, and the law starts from the command in force at the switch-on
    plant = load_plant_parameters()
    odd = load_maneuver(kind='hold', duration_s=40.0, initial_rad=0.8, lower_rad=-2.0,
                        start_s=5.0)
    trials = [Trial(kind, paper_params(kind), arm, 2, plant, odd)
              for kind in KINDS for arm in ('straight', 'moving')]
    batch = run_batch(trials, 40.0)
    for i, trial in enumerate(trials):
        law = make_controller(trial.controller, trial.params)
        single = run_closed_loop(trial.controller, trial.arm, odd, duration=40.0,
                                 seed=trial.seed, plant=plant, controller=law)
        assert single.command[0] == 0.0
        np.testing.assert_allclose(batch.command[i], single.command, rtol=0, atol=1e-9,
                                   err_msg=f'{trial.controller} {trial.arm}')
        np.testing.assert_allclose(batch.measured[i], single.measured, rtol=0, atol=1e-9)
        assert batch.counters['rate_limited'][i] == law.counters.rate_limited
        assert batch.counters['saturated'][i] == law.counters.saturated
    # the pass-through fades from the held 0 to the clipped 0.5 rad, never past the limits
    assert 0.49 < np.max(batch.command) <= 0.5 and np.min(batch.command) >= -1.75
    assert np.all(batch.counters['reference_clipped'] > 0)


def test_a_batch_refuses_what_it_does_not_run():
    plant = load_plant_parameters()
    hold = load_maneuver(kind='hold')
    with pytest.raises(ValueError, match='order 1'):
        run_batch([Trial('l1', {**paper_params('l1'), 'order': 2}, 'straight', 0, plant,
                         hold)], 10.0)
    with pytest.raises(ValueError, match='switch-on'):
        late = load_maneuver(kind='hold', start_s=30.0)
        run_batch([Trial('pid', paper_params('pid'), 'straight', 0, plant, hold),
                   Trial('pid', paper_params('pid'), 'straight', 0, plant, late)], 10.0)
