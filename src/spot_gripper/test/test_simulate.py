"""The offline closed loop: the paper's 12 cases in order, determinism, the command line."""

import json
import math

import numpy as np
import pytest

from spot_gripper.analysis.metrics import METRIC_NAMES
from spot_gripper.cli import main
from spot_gripper.config import config_path
from spot_gripper.plant_parameters import load_plant_parameters
from spot_gripper.simulation import finite_or_none, run_closed_loop, run_trials
from spot_gripper.topics import CONTROLLERS

#: The paper's cases (Sec. V.B.1): the static arms run the hold maneuver, the moving arm the sine.
CASES = (('straight', 'hold'), ('bent', 'hold'), ('moving', 'sine'))


@pytest.fixture(scope='module')
def table():
    plant = load_plant_parameters()
    return {(arm, kind): run_closed_loop(kind, arm, maneuver, plant=plant, seed=0).metrics
            for arm, maneuver in CASES for kind in CONTROLLERS}


@pytest.mark.parametrize('arm', ['straight', 'bent', 'moving'])
def test_no_control_is_worst(table, arm):
    for metric in ('max_abs_error_deg', 'rms_error_deg'):
        none = table[arm, 'none'][metric]
        for kind in ('pid', 'indirect', 'l1'):
            assert table[arm, kind][metric] < 0.5 * none, (kind, metric)


@pytest.mark.parametrize('arm', ['straight', 'bent'])
def test_adaptive_laws_beat_pid_in_static_arms(table, arm):
    pid = table[arm, 'pid']
    for kind in ('indirect', 'l1'):
        assert table[arm, kind]['rms_error_deg'] < pid['rms_error_deg'], kind
        assert table[arm, kind]['phase_lag_s'] < pid['phase_lag_s'], kind


@pytest.mark.parametrize('arm', ['straight', 'bent'])
def test_indirect_is_best_in_static_arms(table, arm):
    indirect = table[arm, 'indirect']
    for kind in ('pid', 'l1'):
        for metric in ('max_abs_error_deg', 'rms_error_deg', 'phase_lag_s'):
            assert indirect[metric] < table[arm, kind][metric], (kind, metric)


def test_an_adaptive_law_beats_pid_in_the_moving_arm(table):
    pid = table['moving', 'pid']['rms_error_deg']
    assert min(table['moving', k]['rms_error_deg'] for k in ('indirect', 'l1')) < pid


@pytest.mark.xfail(strict=True, reason='on the simulated plant the indirect law, not L1, '
                   'tracks best in the moving arm (the paper found L1 best there)')
def test_l1_is_best_in_the_moving_arm(table):
    l1 = table['moving', 'l1']['rms_error_deg']
    assert all(l1 < table['moving', k]['rms_error_deg'] for k in ('pid', 'indirect'))


def test_pid_matches_the_paper_lag(table):
    # paper Sec. V.B.3: 1.15 s straight, 1.22 s bent
    assert table['straight', 'pid']['phase_lag_s'] == pytest.approx(1.15, rel=0.3)
    assert table['bent', 'pid']['phase_lag_s'] == pytest.approx(1.22, rel=0.3)


def test_a_seed_reproduces_a_run_exactly():
    first = run_closed_loop('pid', 'moving', 'sine', duration=60.0, seed=5)
    again = run_closed_loop('pid', 'moving', 'sine', duration=60.0, seed=5)
    other = run_closed_loop('pid', 'moving', 'sine', duration=60.0, seed=6)
    assert np.array_equal(first.measured, again.measured)
    assert np.array_equal(first.command, again.command)
    assert first.metrics == again.metrics
    assert not np.array_equal(first.measured, other.measured)


def test_the_controller_is_off_until_20_s_and_the_result_holds_every_signal():
    run = run_closed_loop('pid', 'straight', 'hold', duration=40.0)
    before = run.t < 20.0
    assert np.all(run.command[before] == 0.0)
    assert np.any(run.command[~before] != run.reference[~before])
    n = run.t.size
    assert n == 2001 and run.t[-1] == pytest.approx(40.0)
    for array in (run.reference, run.measured, run.true_angle, run.command, run.arm_angle):
        assert array.shape == (n,) and np.all(np.isfinite(array))


def test_simulate_prints_json_metrics_matching_the_library(capsys):
    status = main(['simulate', '--controller', 'indirect', '--arm', 'bent', '--duration', '80',
                   '--seed', '3', '--json'])
    assert status == 0
    document = json.loads(capsys.readouterr().out)
    assert document['maneuver'] == 'hold'  # the paper's pairing for a static arm
    assert set(METRIC_NAMES) <= set(document['metrics'])
    expected = run_closed_loop('indirect', 'bent', 'hold', duration=80.0, seed=3).metrics
    for name in ('max_abs_error_deg', 'rms_error_deg', 'phase_lag_s'):
        assert document['metrics'][name] == pytest.approx(expected[name])


def test_simulate_reports_the_supervisors_trips_which_monitor_and_when(tmp_path, capsys):
    # the paper's indirect gains with 5 samples more measurement latency limit-cycle at 54
    # deg: the loop's supervisor trips and hands over to the PID
    text = config_path('plant.yaml').read_text()
    assert 'latency_s: 0.02 ' in text
    slow = tmp_path / 'slow.yaml'
    slow.write_text(text.replace('latency_s: 0.02 ', 'latency_s: 0.12 '))
    for arguments in ([], ['--plant', str(slow)]):
        assert main(['simulate', '--controller', 'indirect', '--duration', '60', '--trials',
                     '2', '--json', *arguments]) == 0
        document = json.loads(capsys.readouterr().out)
        trips = document['supervisor_trips']
        if not arguments:
            assert trips == []
            continue
        assert [(t['seed'], t['monitor'], t['law'], t['fallback']) for t in trips] == [
            (0, 'oscillation', 'indirect', 'pid'), (1, 'oscillation', 'indirect', 'pid')]
        assert all(21.0 < t['time_s'] < 22.0 and 'deg' in t['figures'] for t in trips)
        assert document['metrics']['max_abs_error_deg'] < 4.0
    assert main(['simulate', '--controller', 'indirect', '--duration', '60',
                 '--plant', str(slow)]) == 0
    assert 'supervisor trips: 1\n    seed 0: oscillation at 21.' in capsys.readouterr().out


def test_simulate_runs_trials_and_prints_a_table(capsys):
    status = main(['simulate', '--arm', 'moving', '--duration', '60', '--trials', '2'])
    assert status == 0
    out = capsys.readouterr().out
    assert 'maneuver sine' in out and '2 trial(s)' in out
    for name in METRIC_NAMES:
        assert name in out
    status = main(['simulate', '--arm', 'moving', '--duration', '60', '--trials', '2',
                   '--json'])
    document = json.loads(capsys.readouterr().out)
    assert [trial['seed'] for trial in document['per_trial']] == [0, 1]
    assert document['metrics_std']['rms_error_deg'] > 0.0
    assert document['metrics']['steady_state_error_deg'] is None  # sine: no steady phase


def test_simulate_runs_its_trials_one_at_a_time_and_says_how_far_it_is(monkeypatch, capsys):
    from spot_gripper.commands import simulate
    monkeypatch.setattr(simulate, 'PROGRESS_EVERY_S', 0.0)   # a line after every trial
    assert main(['simulate', '--controller', 'pid', '--duration', '40', '--trials', '3',
                 '--seed', '7', '--json']) == 0
    captured = capsys.readouterr()
    progress = captured.err.splitlines()
    assert [line.split(',')[0] for line in progress] == ['simulate: 1/3 trials',
                                                         'simulate: 2/3 trials']
    assert all(line.endswith(' s left') for line in progress)
    document = json.loads(captured.out)
    runs, summary = run_trials('pid', 'straight', 'hold', trials=3, seed=7, duration=40.0)
    assert document['mean_trajectory'] == finite_or_none(summary['mean_trajectory'])
    assert [trial['rms_error_deg'] for trial in document['per_trial']] == [
        run.metrics['rms_error_deg'] for run in runs]


def test_simulate_reports_a_bad_parameter_file(tmp_path, capsys):
    bad = tmp_path / 'pid.yaml'
    bad.write_text('joint_controller:\n  ros__parameters:\n    left_proximal:\n'
                   '      pid: {kp: fast}\n')
    assert main(['simulate', '--controller', 'pid', '--params', str(bad),
                 '--duration', '31']) == 1
    assert 'kp' in capsys.readouterr().err
    assert main(['simulate', '--plant', str(tmp_path / 'missing.yaml'),
                 '--duration', '31']) == 1
    assert 'missing.yaml' in capsys.readouterr().err


def test_a_short_run_is_scored_without_nan_in_the_error_metrics():
    metrics = run_closed_loop('l1', 'straight', 'hold', duration=60.0).metrics
    assert all(math.isfinite(metrics[k]) for k in ('max_abs_error_deg', 'rms_error_deg',
                                                   'phase_lag_s'))


def test_l1_with_twice_the_filter_gain_gives_the_paper_l1_lags():
    # with the printed k = 1 the simulated L1 lags ~0.6-0.8 s; k = 2 gives the paper's
    # 0.32 s (straight) and 0.39 s (bent), and L1 then lags less than the indirect law
    from spot_gripper.config import config_path
    from spot_gripper.controllers import make_controller, read_controller_file

    settings = read_controller_file(config_path('controllers/l1.yaml')).settings
    params = {**settings['left_proximal'].params('l1'), 'k': 2.0}
    plant = load_plant_parameters()
    lags = {arm: run_closed_loop('l1', arm, 'hold', plant=plant,
                                 controller=make_controller('l1', params)).metrics['phase_lag_s']
            for arm in ('straight', 'bent')}
    assert lags['straight'] == pytest.approx(0.32, rel=0.3)
    assert lags['bent'] == pytest.approx(0.39, rel=0.3)
    indirect = run_closed_loop('indirect', 'straight', 'hold', plant=plant).metrics
    assert lags['straight'] < indirect['phase_lag_s']
