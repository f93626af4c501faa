"""spot-gripper tune: the search, its constraints and checks, and the file it writes."""

from dataclasses import replace
import hashlib
import math
import re

import numpy as np
import pytest

from spot_gripper import batch
from spot_gripper.analysis.metrics import batch_error_metrics, tracking_metrics
from spot_gripper.batch import Trial, file_params, run_batch
from spot_gripper.cli import main
from spot_gripper.config import config_path
from spot_gripper.controllers import read_controller_file, supervisor
from spot_gripper.cstm import DO_ET_AL
from spot_gripper.maneuvers import load_maneuver
from spot_gripper.plant_parameters import load_plant_parameters, plant_text_with_cstm
from spot_gripper.tuning import (
    MAX_RIPPLE_DEG,
    SEARCH_SPACES,
    Evaluation,
    Tuner,
    perturbed_plant,
    scenarios,
    validate,
)


def test_the_metrics_of_many_runs_are_those_of_each_run():
    plant = load_plant_parameters()
    sine = load_maneuver(kind='sine', duration_s=80.0)
    law, bypass = file_params('pid')
    trials = [Trial('pid', {**law, 'kp': kp}, 'moving', seed, plant, sine, bypass=bypass)
              for kp, seed in ((0.5, 0), (1.2, 1), (3.0, 2))]
    batch = run_batch(trials, 80.0)
    found = batch_error_metrics(batch.t, batch.reference, batch.measured, 30.0, 80.0,
                                sine.transient_window())
    for i in range(len(trials)):
        one = tracking_metrics(batch.t, batch.reference[i], batch.measured[i], start_s=20.0,
                               settle_s=10.0, transient=sine.transient_window())
        for name in ('max_abs_error_deg', 'rms_error_deg'):
            assert found[name][i] == pytest.approx(one[name], rel=1e-12)
        assert found['phase_lag_s'][i] == pytest.approx(one['phase_lag_s'], abs=1e-9)
    # a 2 Hz oscillation of the loop shows as ripple; the slow tracking error does not
    wobble = batch.measured[0] + np.radians(3.0) * np.sin(2 * math.pi * 2.0 * batch.t)
    ripple = batch_error_metrics(batch.t, batch.reference[:1], np.stack([batch.measured[0],
                                                                          wobble]),
                                 30.0, 80.0, sine.transient_window())['ripple_deg']
    assert ripple[0] < MAX_RIPPLE_DEG < ripple[1]


def test_the_perturbed_plants_differ_by_seed_within_their_ranges():
    plant = load_plant_parameters()
    drawn = [perturbed_plant(plant, seed) for seed in range(30)]
    plays = {p.straight.play_rad / plant.straight.play_rad for p in drawn}
    speeds = [p.link.natural_frequency_rad_s / plant.link.natural_frequency_rad_s for p in drawn]
    extra = {p.measurement.latency_samples - plant.measurement.latency_samples for p in drawn}
    assert len(plays) == 30 and min(plays) >= 0.7 and max(plays) <= 1.3
    assert min(speeds) >= 0.7 and max(speeds) <= 1.3
    assert extra == {0, 1, 2}
    assert all(p.measurement.noise_rad == 2 * plant.measurement.noise_rad for p in drawn)
    assert perturbed_plant(plant, 4) == perturbed_plant(plant, 4)


def test_a_set_the_supervisor_trips_in_a_scenario_is_infeasible(monkeypatch):
    law, bypass = file_params('indirect')
    tuner = Tuner('indirect', law, bypass, duration_s=60.0)
    # the paper's gains limit-cycle on the plant of search seed 101 (2 extra samples)
    cases = scenarios(load_plant_parameters(), [100, 101])
    (paper,) = tuner.evaluate([tuner.starting_gains()], cases)
    assert not paper.feasible and 'supervisor tripped in' in paper.reason
    assert paper.worst['supervisor_trips'] >= 1
    # a set that meets every other constraint is infeasible once it trips: here the
    # tracking monitor made strict enough to trip at the switch-on
    l1_law, l1_bypass = file_params('l1')
    l1 = Tuner('l1', l1_law, l1_bypass, duration_s=60.0)
    one = scenarios(load_plant_parameters(), [100])
    (passing,) = l1.evaluate([l1.starting_gains()], one)
    assert passing.feasible and passing.worst['supervisor_trips'] == 0
    specs = supervisor.SUPERVISOR_SPECS
    monkeypatch.setitem(specs, 'error_time_s', replace(specs['error_time_s'], default=0.1))
    (tripped,) = l1.evaluate([l1.starting_gains()], one)
    assert not tripped.feasible and tripped.objective == math.inf
    assert tripped.reason == 'the supervisor tripped in 3 of 3 scenarios'


def test_sets_that_break_a_constraint_are_infeasible():
    law, bypass = file_params('l1')
    tuner = Tuner('l1', law, bypass, duration_s=60.0)
    cases = scenarios(load_plant_parameters(), [100])
    sampled, wild, paper = tuner.evaluate(
        [{'gamma': 2.5, 'k': 100.0, 'settling_time': 2.0, 'input_gain_max': 5.0},
         {'gamma': 200.0, 'k': 10.0, 'settling_time': 2.0, 'input_gain_max': 5.0},
         tuner.starting_gains()], cases)
    assert 'law refused' in sampled.reason and 'sampling' in sampled.reason
    assert not wild.feasible and wild.objective == math.inf
    assert paper.feasible and math.isfinite(paper.objective)
    # a neighbour that fails, or scores far worse, puts a set on a cliff
    assert tuner.on_a_cliff(paper, [Evaluation({**paper.gains, 'k': 1.2}, reason='oscillates')])
    worse = Evaluation({**paper.gains, 'gamma': 3.0}, objective=2.0 * paper.objective)
    assert 'gamma' in tuner.on_a_cliff(paper, [worse])
    fine = Evaluation({**paper.gains, 'gamma': 3.0}, objective=paper.objective)
    assert tuner.on_a_cliff(paper, [fine]) == ''


def test_tune_writes_a_file_that_loads_and_records_how_it_was_found(tmp_path, capsys):
    # a plant file as identify --plant-out writes it
    plant_file = tmp_path / 'robot_plant.yaml'
    plant_file.write_text(plant_text_with_cstm(config_path('plant.yaml'), 'bent', DO_ET_AL))
    out = tmp_path / 'tuned' / 'pid.yaml'
    assert main(['tune', '--controller', 'pid', '--plant', str(plant_file), '--seeds', '1',
                 '--validation-seeds', '1', '--rounds', '1', '--duration', '60',
                 '--validation-duration', '60', '--out', str(out)]) == 0
    captured = capsys.readouterr()
    for key in SEARCH_SPACES['pid']:
        assert f'{key.name} [{key.low:g}, {key.high:g}]' in captured.out
    assert 'round 1' in captured.err and 's left' in captured.err
    assert '| straight | paper |' in captured.out and '| moving | tuned |' in captured.out
    text = out.read_text()
    settings = read_controller_file(out).settings['left_proximal']
    assert settings.type == 'pid'
    tuned = re.search(r'tuned pid: (.*?)  \(paper', captured.out).group(1)
    for pair in tuned.split(', '):
        name, value = pair.split('=')
        assert settings.laws['pid'][name] == pytest.approx(float(value), rel=1e-3)
    assert hashlib.sha256(plant_file.read_bytes()).hexdigest()[:16] in text
    assert f'--plant {plant_file}' in text and '--rounds 1' in text
    assert 'search seeds 100-100' in text and 'seeds 1000-1000' in text
    assert 'starting point for the hardware, found on a model' in text
    # the same key form as the paper's file: everything else is unchanged
    paper = read_controller_file(config_path('controllers/pid.yaml')).settings['left_proximal']
    assert settings.limits == paper.limits and settings.laws['l1'] == paper.laws['l1']
    assert text.splitlines()[-1] == config_path('controllers/pid.yaml').read_text(
        ).splitlines()[-1]


def test_tune_never_writes_over_a_shipped_file(capsys):
    shipped = config_path('controllers/pid.yaml')
    before = shipped.read_bytes()
    assert main(['tune', '--controller', 'pid', '--budget-s', '1', '--out', str(shipped)]) == 1
    error = capsys.readouterr().err.strip()
    assert len(error.splitlines()) == 1 and 'shipped' in error
    assert shipped.read_bytes() == before


def test_scoring_and_validating_in_slices_gives_what_one_batch_gives(monkeypatch):
    # tune holds one slice of trials at a time (batch.BATCH_BYTES), whatever --seeds
    law, bypass = file_params('pid')
    tuner = Tuner('pid', law, bypass, duration_s=40.0)
    cases = scenarios(load_plant_parameters(), [100, 101])
    sets = [tuner.starting_gains(), {**tuner.starting_gains(), 'kp': 1.0}]
    plant = load_plant_parameters()
    whole = tuner.evaluate(sets, cases), validate('pid', {'a': law}, bypass, plant, [5, 6], 40.0)
    monkeypatch.setattr(batch, 'BATCH_BYTES', 3 * (600_000 + 2001 * 100))  # 3 trials a slice
    sliced = tuner.evaluate(sets, cases), validate('pid', {'a': law}, bypass, plant, [5, 6], 40.0)
    # the same to rounding (a slice's arrays have another layout, so sums run in another order)
    for one, other in zip(whole[0], sliced[0], strict=True):
        assert one.reason == other.reason
        assert one.objective == pytest.approx(other.objective, rel=1e-9)
        assert one.worst == pytest.approx(other.worst, rel=1e-9)
    assert flat(whole[1]) == pytest.approx(flat(sliced[1]), rel=1e-9, nan_ok=True)


def flat(tree, prefix=''):
    """Return a nested mapping's numbers as one ``{dotted key: float}``."""
    if isinstance(tree, dict):
        return {k: v for key, value in tree.items() for k, v in flat(value, f'{prefix}{key}.'
                                                                     ).items()}
    return {prefix: float(tree)}
