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
from spot_gripper.controllers import make_controller, read_controller_file, supervisor
from spot_gripper.cstm import DO_ET_AL
from spot_gripper.maneuvers import load_maneuver
from spot_gripper.plant_parameters import load_plant_parameters, plant_text_with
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
    extra = {round((p.measurement.latency_s - plant.measurement.latency_s) / 0.02) for p in drawn}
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
    assert tuner.on_a_cliff(paper, [Evaluation({**paper.gains, 'k': 1.2}, reason='oscillates',
                                               constraint='ripple')])
    worse = Evaluation({**paper.gains, 'gamma': 3.0}, objective=2.0 * paper.objective)
    assert 'gamma' in tuner.on_a_cliff(paper, [worse])
    fine = Evaluation({**paper.gains, 'gamma': 3.0}, objective=paper.objective)
    assert tuner.on_a_cliff(paper, [fine]) == ''


def test_tune_writes_a_file_that_loads_and_records_how_it_was_found(tmp_path, capsys):
    # a plant file as identify --plant-out writes it
    plant_file = tmp_path / 'robot_plant.yaml'
    plant_file.write_text(plant_text_with(config_path('plant.yaml'),
                                          {f'bent.{k}': v for k, v in DO_ET_AL.as_dict().items()},
                                          '# plant identified by `spot-gripper identify`\n'))
    out = tmp_path / 'tuned' / 'pid.yaml'
    assert main(['tune', '--controller', 'pid', '--plant', str(plant_file), '--seeds', '1',
                 '--validation-seeds', '1', '--rounds', '1', '--duration', '60',
                 '--validation-duration', '60', '--out', str(out)]) == 0
    captured = capsys.readouterr()
    for key in SEARCH_SPACES['pid']:
        assert f'{key.name} [{key.low:g}, {key.high:g}]' in captured.out
    assert 'round 1 of 1' in captured.err
    assert '| straight | paper |' in captured.out and '| moving | tuned |' in captured.out
    # the table names the plant it tuned and validated on (it said "nominal plant")
    assert any(line.startswith('validation') and str(plant_file) in line
               for line in captured.out.splitlines())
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


# ------------------------------------------------------------------ honest, reproducible
def noisy_plant_file(folder):
    """Return a plant file whose 3-degree marker noise makes every set 'oscillate'."""
    path = folder / 'noisy_plant.yaml'
    path.write_text(plant_text_with(config_path('plant.yaml'), {'measurement.noise_deg': 3.0}))
    return path


def test_tune_with_no_set_passing_writes_nothing_and_says_which_constraint_failed(
        tmp_path, capsys):
    # it wrote the starting (paper's) gains under the "tuned" header and exited 0
    out = tmp_path / 'l1.yaml'
    status = main(['tune', '--controller', 'l1', '--plant', str(noisy_plant_file(tmp_path)),
                   '--seeds', '1', '--rounds', '0', '--duration', '40',
                   '--validation-duration', '40', '--out', str(out)])
    error = capsys.readouterr().err
    assert status == 1
    assert not out.exists() and not list(tmp_path.glob('.l1.yaml.partial-*'))
    last = error.strip().splitlines()[-1]
    # the noisy plant makes every set oscillate: the supervisor trips first (or the ripple)
    assert 'no set passed' in last and ('supervisor trips' in last or 'ripple' in last), last
    assert '33 of 33' in last   # the starting set and the 32 first ones, every one


def test_the_neighbourhood_check_stays_in_the_searched_box():
    # input_gain_max x0.8 went below input_gain_initial 1.0: the law refused, a false cliff
    law, bypass = file_params('l1')
    tuner = Tuner('l1', law, bypass, duration_s=40.0)
    gains = {'gamma': 8.0, 'k': 10.0, 'settling_time': 1.3, 'input_gain_max': 1.1}
    neighbours = tuner.neighbours(gains)
    box = {key.name: (key.low, key.high) for key in SEARCH_SPACES['l1']}
    for neighbour in neighbours:
        for name, value in neighbour.items():
            assert box[name][0] <= value <= box[name][1], (name, value)
        make_controller('l1', tuner.params(neighbour))   # every one builds
    assert {n['input_gain_max'] for n in neighbours} == {1.1, 1.0, 1.32}


def fast_clock(monkeypatch):
    """Make every reading of tune's clock 100 s later than the last (a slow machine)."""
    import time as real_time

    from spot_gripper import tuning
    ticks = iter(range(0, 10 ** 9, 100))
    monkeypatch.setattr(tuning.time, 'perf_counter', lambda: float(next(ticks)))
    return real_time


def test_the_default_budget_is_rounds_whatever_the_machines_speed(tmp_path, monkeypatch,
                                                                 capsys):
    # without --rounds it ran as many rounds as 360 s allowed: 15 or 44 by the machine's load
    from spot_gripper import gain_search
    monkeypatch.setattr(gain_search, 'DEFAULT_ROUNDS', 2, raising=False)
    fast_clock(monkeypatch)
    out = tmp_path / 'pid.yaml'
    assert main(['tune', '--controller', 'pid', '--seeds', '1', '--validation-seeds', '1',
                 '--duration', '40', '--validation-duration', '40', '--out', str(out)]) == 0
    text = out.read_text()
    assert '--rounds 2 ' in text and 'cap' not in capsys.readouterr().err
    # a wall-time cap is only a cap, and says so where it stopped the search
    capped = tmp_path / 'capped.yaml'
    assert main(['tune', '--controller', 'pid', '--seeds', '1', '--validation-seeds', '1',
                 '--duration', '40', '--validation-duration', '40', '--budget-s', '150',
                 '--out', str(capped)]) == 0
    printed = capsys.readouterr()
    assert 'stopped by --budget-s 150' in printed.err + printed.out
    text = capped.read_text()
    assert 'stopped by --budget-s 150' in text and '--rounds 0 ' in text


def test_a_key_the_search_leaves_alone_is_set_for_both_sets_and_recorded(tmp_path, capsys):
    out = tmp_path / 'pid_ff.yaml'
    assert main(['tune', '--controller', 'pid', '--set', 'feedforward=true', '--seeds', '1',
                 '--validation-seeds', '1', '--rounds', '0', '--duration', '40',
                 '--validation-duration', '40', '--out', str(out)]) == 0
    printed = capsys.readouterr().out
    assert '| straight | start |' in printed   # the paper's gains with feedforward
    settings = read_controller_file(out).settings['left_proximal']
    assert settings.laws['pid']['feedforward'] is True
    assert '--set feedforward=true' in out.read_text()
    for bad, named in (('kp=1', 'searched'), ('colour=red', 'no key'),
                       ('feedforward=maybe', 'feedforward'), ('command_max=2', 'no key')):
        assert main(['tune', '--controller', 'pid', '--set', bad, '--out',
                     str(tmp_path / 'x.yaml')]) == 2
        error = capsys.readouterr().err
        assert named in error and len(error.strip().splitlines()) == 1
    assert not (tmp_path / 'x.yaml').exists()


def test_every_arm_counts_in_the_objective_not_only_the_worst_one():
    # the moving arm's sheath jitter made its max |error| the whole error term: a set worse on
    # both static arms scored the same as one better on them
    def scored(static_errors):
        result = Evaluation({})
        metrics = {'max_abs_error_deg': np.array([*static_errors, 2.0]),
                   'phase_lag_s': np.array([0.02, -0.03, 0.01]),
                   'rms_error_deg': np.array([0.2, 0.3, 0.5]),
                   'ripple_deg': np.array([0.1, 0.1, 0.2])}
        Tuner._score(result, metrics, np.zeros(3), np.zeros(3), np.zeros(3),
                     ['straight', 'bent', 'moving'], np.zeros(3))
        return result.objective
    good, worse = scored([0.5, 0.8]), scored([1.0, 1.2])
    assert good == pytest.approx((0.5 + 0.8 + 2.0) / 3 + 3.0 * 0.03 + 0.5)
    assert worse > good


def test_the_polish_walks_the_best_set_down_its_valley_one_key_at_a_time():
    from spot_gripper.gain_search import POLISH_BATCHES, polish

    class Bowl:
        """A law's search keys whose objective is a bowl with its bottom at known gains."""

        keys = SEARCH_SPACES['pid']
        bottom = {'kp': 0.3, 'ki': 5.0, 'kd': 0.2, 'derivative_tau': 0.05}

        def evaluate(self, candidates, cases):
            out = []
            for gains in candidates:
                e = Evaluation(dict(gains))
                e.objective = sum(math.log(gains[k] / v) ** 2 for k, v in self.bottom.items())
                out.append(e)
            return out

    bowl = Bowl()
    start = bowl.evaluate([{'kp': 0.36, 'ki': 4.5, 'kd': 0.2, 'derivative_tau': 0.05}], [])
    found = polish(bowl, [], start).scored
    best = min(found, key=lambda e: e.objective)
    assert best.objective < 0.1 * start[0].objective
    assert len(found) <= POLISH_BATCHES * 2 * len(bowl.keys)
    # a wall-time cap with no room left stops it before it scores anything, and says so
    capped = polish(bowl, [], start, fits=lambda count: False)
    assert capped.stopped and capped.scored == []
