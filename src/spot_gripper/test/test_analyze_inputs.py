"""``analyze`` on what a user points it at: a folder of bags, a glob that also matches other files.

The folder ``experiment`` leaves holds each trial's bag beside its parameter file and the
report folder; a glob such as ``bags/l1_bent_*`` matches all of them. ``analyze`` takes the
bags, skips the rest saying so in one line each, and writes its report beside the bags when
no ``--out`` is given (``identify`` its plot too), never into the folder it is run from.
"""

import json
import math
import os
from pathlib import Path
import shutil
import subprocess

import numpy as np

from spot_gripper.bags import write_joint_run
from spot_gripper.maneuvers import Maneuver, ManeuverParameters


def spot_gripper(*arguments: str, cwd: Path) -> subprocess.CompletedProcess:
    exe = shutil.which('spot-gripper')
    assert exe, 'spot-gripper is not on PATH: source tools/env.sh'
    return subprocess.run([exe, *arguments], capture_output=True, text=True, timeout=300,
                          cwd=cwd)


def experiment_folder(folder: Path, case: str = 'l1_bent_hold', trials: int = 2) -> list[Path]:
    """Make what ``experiment`` leaves: bags, their parameter files, an earlier report."""
    maneuver = Maneuver(ManeuverParameters(kind='hold', duration_s=60.0))
    t = np.arange(0.0, 60.0, 0.02)
    bags = []
    for k in range(1, trials + 1):
        reference = maneuver.references(t)
        measured = maneuver.references(t - 0.5) + math.radians(0.3)
        bags.append(write_joint_run(folder / f'{case}_trial{k}', 'left_proximal', t, reference,
                                    measured, command=reference, case=case))
        (folder / f'{case}_trial{k}.yaml').write_text(f'case: {case}\nseed: {k - 1}\n')
    (folder / f'{case}_report').mkdir()
    (folder / f'{case}_report' / 'summary.json').write_text('{}\n')
    return bags


def test_a_glob_over_an_experiment_folder_and_the_folder_itself_are_analysed(tmp_path):
    bags = experiment_folder(tmp_path / 'bags')
    killed = tmp_path / 'bags' / 'l1_bent_hold_trial3'  # its recorder was killed
    killed.mkdir()
    shutil.copy(next(bags[0].glob('*.mcap')), killed / 'l1_bent_hold_trial3_0.mcap')
    # what the shell makes of `analyze bags/l1_bent_* --out bags/l1_bent_hold_report`
    matched = sorted(str(p.relative_to(tmp_path)) for p in (tmp_path / 'bags').glob('l1_bent_*'))
    assert len(matched) == 6
    result = spot_gripper('analyze', *matched, '--out', 'bags/l1_bent_hold_report',
                          '--no-figures', cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    skipped = [line for line in result.stderr.splitlines() if 'skipped' in line]
    assert len(skipped) == 4, result.stderr  # two parameter files, the report, the killed bag
    assert any('trial1.yaml' in line and 'not a bag' in line for line in skipped)
    assert any('l1_bent_hold_report' in line and 'report folder' in line for line in skipped)
    assert any('trial3' in line and 'bag-recover' in line for line in skipped)
    summary = json.loads((tmp_path / 'bags' / 'l1_bent_hold_report' / 'summary.json').read_text())
    assert summary['cases']['l1_bent_hold']['trials'] == 2

    # the folder: its bags, in name order; the report beside them
    elsewhere = tmp_path / 'elsewhere'
    elsewhere.mkdir()
    result = spot_gripper('analyze', str(tmp_path / 'bags'), '--no-figures', cwd=elsewhere)
    assert result.returncode == 0, result.stderr
    report = tmp_path / 'bags' / 'analysis' / 'summary.json'
    assert json.loads(report.read_text())['cases']['l1_bent_hold']['trials'] == 2
    assert 'bag-recover' in result.stderr  # the killed bag, said once
    assert os.listdir(elsewhere) == []  # nothing written where it was run


def test_a_failed_trial_is_never_taken_for_a_trial(tmp_path):
    bags = experiment_folder(tmp_path / 'bags')
    # what experiment leaves of a trial that failed: its bag renamed .failed
    bags[1].rename(bags[1].with_name(bags[1].name + '.failed'))
    for arguments in ([str(tmp_path / 'bags')], [str(p) for p in (tmp_path / 'bags').glob('*')]):
        result = spot_gripper('analyze', *arguments, '--out', str(tmp_path / 'report'),
                              '--no-figures', cwd=tmp_path)
        assert result.returncode == 0, result.stderr
        assert any('trial2.failed' in line and 'failed or was interrupted' in line
                   for line in result.stderr.splitlines()), result.stderr
        summary = json.loads((tmp_path / 'report' / 'summary.json').read_text())
        assert summary['cases']['l1_bent_hold']['trials'] == 1


def test_nothing_but_non_bags_is_one_line_and_exit_1(tmp_path):
    (tmp_path / 'notes.yaml').write_text('case: x\n')
    (tmp_path / 'empty').mkdir()
    result = spot_gripper('analyze', 'notes.yaml', 'empty', cwd=tmp_path)
    assert result.returncode == 1
    (line,) = result.stderr.strip().splitlines()
    assert 'no bag to analyze' in line and 'notes.yaml' in line and 'empty' in line
    assert 'Traceback' not in result.stderr


def test_identify_puts_its_plot_beside_the_bag_by_default(tmp_path):
    (bag,) = experiment_folder(tmp_path / 'bags', 'none_straight_hold', trials=1)
    elsewhere = tmp_path / 'elsewhere'
    elsewhere.mkdir()
    result = spot_gripper('identify', str(bag), '--joint', 'left_proximal', '--starts', '1',
                          cwd=elsewhere)
    assert result.returncode == 0, result.stderr
    plot = f'identify_left_proximal_{Path(bag).name}.png'
    assert (tmp_path / 'bags' / 'analysis' / plot).is_file()
    assert os.listdir(elsewhere) == []
