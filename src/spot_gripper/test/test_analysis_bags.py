"""spot-gripper analyze: metrics, windows and figures from bags of a run with known lag/error."""

import csv
import json
import math

import numpy as np
import pytest

from spot_gripper.bags import write_joint_run
from spot_gripper.cli import main
from spot_gripper.commands.analyze import maneuver_windows
from spot_gripper.maneuvers import Maneuver, ManeuverParameters

DT = 0.05
LAG_S = 0.6
OFFSET_DEG = 0.5


def _synthetic_bags(tmp_path, maneuver, storages=('mcap', 'sqlite3'), case='straight_sine_x'):
    """Trials whose output is the reference delayed by LAG_S plus OFFSET_DEG, with noise."""
    t = np.arange(0.0, maneuver.duration_s + 1e-9, DT)
    reference = maneuver.references(t)
    paths = []
    for trial, storage in enumerate(storages):
        noise = np.random.default_rng(trial).normal(0.0, math.radians(0.05), len(t))
        measured = maneuver.references(t - LAG_S) + math.radians(OFFSET_DEG) + noise
        measured[100 + trial] = np.nan  # a lost marker
        paths.append(write_joint_run(tmp_path / f'trial{trial}', 'left_proximal', t, reference,
                                     measured, command=reference, storage=storage, case=case,
                                     estimate_delay_s=0.004, command_delay_s=0.003))
    return paths


def _analyze(capsys, *argv):
    assert main(['analyze', *map(str, argv), '--json']) == 0
    return json.loads(capsys.readouterr().out)


def test_sine_run_gives_back_its_lag_and_offset_and_a_figure(tmp_path, capsys):
    maneuver = Maneuver(ManeuverParameters(kind='sine', duration_s=20.0 + 2 * 72.0))
    bags = _synthetic_bags(tmp_path, maneuver)
    report = _analyze(capsys, *bags, '--out', tmp_path / 'out')
    case = report['cases']['straight_sine_x']
    assert case['trials'] == 2
    assert case['windows']['start_s'] == pytest.approx(20.0, abs=DT)
    assert case['windows']['steady'] is None
    for item in case['bags']:
        assert item['metrics']['phase_lag_s'] == pytest.approx(LAG_S, abs=0.05)
        assert item['latency']['capture_to_joint_states']['median_s'] == pytest.approx(0.004)
        assert item['latency']['joint_states_to_command']['median_s'] == pytest.approx(0.003)
    mean = case['mean_trajectory']
    assert mean['phase_lag_s'] == pytest.approx(LAG_S, abs=0.05)
    # a pure delay of a 12.5 deg sine at 5 deg/s: |e| <= 12.5 * 0.0873 * 0.6 + offset + noise
    assert mean['max_abs_error_deg'] == pytest.approx(
        math.degrees(math.radians(12.5) * math.radians(5.0) * LAG_S) + OFFSET_DEG, abs=0.1)
    figure = tmp_path / 'out' / 'straight_sine_x.png'
    assert case['figure'] == str(figure)
    assert figure.stat().st_size > 20_000
    with (tmp_path / 'out' / 'metrics.csv').open() as stream:
        rows = list(csv.DictReader(stream))
    assert [row['case'] for row in rows] == ['straight_sine_x'] * 2
    assert float(rows[0]['phase_lag_s']) == pytest.approx(LAG_S, abs=0.05)


def test_hold_run_finds_the_steady_phase_and_its_error(tmp_path, capsys):
    maneuver = Maneuver(ManeuverParameters(kind='hold', duration_s=200.0, transient_cycles=1))
    bags = _synthetic_bags(tmp_path, maneuver, storages=('mcap',), case='')
    report = _analyze(capsys, *bags, '--out', tmp_path / 'out', '--case', 'labelled_here')
    case = report['cases']['labelled_here']
    steady_start, steady_end = maneuver.steady_window()
    assert case['windows']['steady'][0] == pytest.approx(steady_start, abs=2 * DT)
    assert case['bags'][0]['metrics']['steady_state_error_deg'] == pytest.approx(
        OFFSET_DEG, abs=0.02)


@pytest.mark.parametrize('kind', ['hold', 'sine'])
def test_windows_read_off_the_reference_match_the_maneuver(kind):
    maneuver = Maneuver(ManeuverParameters(kind=kind, duration_s=400.0, transient_cycles=2))
    t = np.arange(0.0, 400.0, 0.02)
    windows = maneuver_windows(t, maneuver.references(t))
    assert windows.start_s == pytest.approx(maneuver.start_s, abs=0.02)
    assert windows.transient[1] == pytest.approx(maneuver.transient_window()[1], abs=0.05)
    if kind == 'hold':
        assert windows.steady[0] == pytest.approx(maneuver.steady_window()[0], abs=0.05)
    else:
        assert windows.steady is None


def test_a_bag_without_the_joint_fails_with_the_reason(tmp_path, capsys):
    bag = write_joint_run(tmp_path / 'other', 'right_distal', [0.0, 0.1], [0.0, 0.0],
                          [0.0, 0.0])
    assert main(['analyze', str(bag), '--out', str(tmp_path / 'out')]) == 1
    assert 'left_proximal' in capsys.readouterr().err


def test_a_trial_recorded_late_is_shifted_to_the_switch_on(tmp_path, capsys):
    maneuver = Maneuver(ManeuverParameters(kind='sine', duration_s=120.0))
    t = np.arange(7.0, 120.0, DT)  # the recorder missed the first 7 s of the maneuver
    reference = maneuver.references(t)
    bag = write_joint_run(tmp_path / 'late', 'left_proximal', t - t[0], reference,
                          maneuver.references(t - LAG_S))
    report = _analyze(capsys, bag, '--out', tmp_path / 'out', '--no-figures')
    case = report['cases']['bags']
    assert case['windows']['start_s'] == pytest.approx(20.0)
    assert case['bags'][0]['metrics']['phase_lag_s'] == pytest.approx(LAG_S, abs=0.05)
    unshifted = _analyze(capsys, bag, '--out', tmp_path / 'out', '--no-figures',
                         '--switch-on', '-1')
    assert unshifted['cases']['bags']['windows']['start_s'] == pytest.approx(13.0, abs=1.5 * DT)
