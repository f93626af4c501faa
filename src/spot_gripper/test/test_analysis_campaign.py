"""spot-gripper campaign: the cases' table beside the paper's, CSVs, figures and bags."""

import csv
import json

from spot_gripper.cli import main
from spot_gripper.commands.campaign import PAPER_FIGURES, PAPER_MANEUVER


def test_all_twelve_cases_are_reported_beside_the_paper(tmp_path, capsys):
    out = tmp_path / 'campaign'
    assert main(['campaign', '--trials', '1', '--duration', '35', '--no-figures',
                 '--jobs', '2', '--out', str(out)]) == 0
    report = (out / 'report.md').read_text()
    rows = [line.split('|')[1:4] for line in report.splitlines()
            if line.startswith('| ') and not line.startswith('| arm')]
    assert [tuple(c.strip() for c in row) for row in rows] == [
        (arm, PAPER_MANEUVER[arm], controller) for arm, controller in PAPER_FIGURES]
    for paper in PAPER_FIGURES.values():
        assert paper.note in report
    assert report in capsys.readouterr().out
    with (out / 'campaign.csv').open() as stream:
        in_parallel = list(csv.DictReader(stream))
    assert len(in_parallel) == 12
    # one process gives the same numbers
    assert main(['campaign', '--trials', '1', '--duration', '35', '--no-figures',
                 '--arms', 'bent', '--controllers', 'indirect', '--out', str(out / 'one')]) == 0
    with (out / 'one' / 'campaign.csv').open() as stream:
        (alone,) = list(csv.DictReader(stream))
    assert alone == next(row for row in in_parallel
                         if (row['arm'], row['controller']) == ('bent', 'indirect'))


def test_a_case_writes_its_figure_and_bags_that_analyze_reads_the_same(tmp_path, capsys):
    out = tmp_path / 'campaign'
    assert main(['campaign', '--trials', '2', '--duration', '60', '--arms', 'straight',
                 '--controllers', 'pid', '--out', str(out), '--bags', '--json']) == 0
    document = json.loads(capsys.readouterr().out)
    (case,) = document['cases']
    assert (case['arm'], case['maneuver'], case['controller']) == ('straight', 'hold', 'pid')
    assert (out / 'straight_hold_pid.png').stat().st_size > 20_000
    with (out / 'trials.csv').open() as stream:
        trials = list(csv.DictReader(stream))
    assert [int(row['seed']) for row in trials] == [0, 1]

    bags = sorted((out / 'bags').glob('straight_hold_pid_*'))
    assert len(bags) == 2
    assert main(['analyze', *map(str, bags), '--out', str(tmp_path / 'analysis'),
                 '--no-figures', '--json']) == 0
    analysed = json.loads(capsys.readouterr().out)['cases']['straight_hold_pid']
    for row, item in zip(trials, analysed['bags'], strict=True):
        assert abs(item['metrics']['rms_error_deg'] - float(row['rms_error_deg'])) < 0.02


def test_the_batched_campaign_reports_what_the_trials_run_one_by_one_give():
    import math

    from spot_gripper.commands.campaign import run_campaign
    from spot_gripper.simulation import run_trials
    cases = run_campaign(['straight', 'moving'], ['pid', 'l1'], 2, seed=4, duration=60.0)
    for case in cases:
        runs, summary = run_trials(case.controller, case.arm, case.maneuver, trials=2, seed=4,
                                   duration=60.0)
        assert [r.seed for r in case.runs] == [4, 5]
        for name, value in summary['mean_trajectory'].items():
            got = case.summary['mean_trajectory'][name]
            assert (math.isnan(value) and math.isnan(got)) or math.isclose(
                got, value, rel_tol=1e-6, abs_tol=1e-9), (case.name, name)
        for single, batched in zip(runs, case.runs, strict=True):
            assert math.isclose(batched.metrics['max_abs_error_deg'],
                                single.metrics['max_abs_error_deg'], rel_tol=1e-6)
