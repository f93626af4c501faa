"""``spot-gripper analyze`` and ``bag-recover`` on bad paths: one line naming it, exit 1.

What a user types at the command line: a bag that is not there, a file where a bag directory
belongs, a directory that is no bag, a storage file that is garbage, and an ``--out`` that
names an existing file. Each must end in one line on stderr naming the problem, exit status
1, and no traceback.
"""

import shutil
import subprocess

import numpy as np
import pytest

from spot_gripper.bags import write_joint_run


def spot_gripper(*arguments: str) -> subprocess.CompletedProcess:
    """Run the installed ``spot-gripper`` command line."""
    exe = shutil.which('spot-gripper')
    assert exe, 'spot-gripper is not on PATH: source tools/env.sh'
    return subprocess.run([exe, *arguments], capture_output=True, text=True, timeout=120)


def assert_one_line_error(result: subprocess.CompletedProcess, *named: str) -> None:
    assert result.returncode == 1, (result.returncode, result.stdout, result.stderr)
    assert 'Traceback' not in result.stderr, result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    for text in named:
        assert text in lines[0], lines[0]


@pytest.fixture
def good_bag(tmp_path):
    t = 0.02 * np.arange(200)
    reference = np.where(t < 1.0, 0.0, -0.3)
    return write_joint_run(tmp_path / 'good', 'left_proximal', t, reference, reference + 0.01,
                           case='straight_hold_pid')


def test_analyze_out_naming_an_existing_file_is_one_line(tmp_path, good_bag):
    taken = tmp_path / 'report.txt'
    taken.write_text('an earlier report\n', encoding='utf-8')
    result = spot_gripper('analyze', str(good_bag), '--out', str(taken), '--no-figures')
    assert_one_line_error(result, str(taken), 'not a directory')
    assert taken.read_text(encoding='utf-8') == 'an earlier report\n'  # left alone
    below = spot_gripper('analyze', str(good_bag), '--out', str(taken / 'sub'), '--no-figures')
    assert_one_line_error(below, str(taken))


@pytest.mark.parametrize('command', ['analyze', 'bag-recover'])
def test_a_bag_path_that_is_no_bag_is_one_line(tmp_path, command):
    (tmp_path / 'empty').mkdir()
    (tmp_path / 'plain.txt').write_text('not a bag\n', encoding='utf-8')
    garbage = tmp_path / 'garbage'
    garbage.mkdir()
    (garbage / 'garbage.mcap').write_bytes(b'\x89MCAP0\r\n' + b'\xff' * 64)
    (garbage / 'metadata.yaml').write_text('rosbag2_bagfile_information: [', encoding='utf-8')
    bad_db = tmp_path / 'bad_db'
    bad_db.mkdir()
    (bad_db / 'bad_db.db3').write_bytes(b'this is not a database' * 10)
    cases = {'missing': 'does not exist', 'plain.txt': 'not a directory', 'empty': '',
             'garbage': '', 'bad_db': ''}
    for name, reason in cases.items():
        result = spot_gripper(command, str(tmp_path / name),
                              *(['--out', str(tmp_path / f'out_{name}')]
                                if command == 'analyze' else []))
        assert_one_line_error(result, str(tmp_path / name), reason)


def test_bag_recover_output_that_exists_is_one_line(tmp_path, good_bag):
    killed = tmp_path / 'killed'
    killed.mkdir()
    shutil.copy(next(good_bag.glob('*.mcap')), killed / 'killed.mcap')
    result = spot_gripper('bag-recover', str(killed), '--output', str(good_bag))
    assert_one_line_error(result, str(good_bag), 'exists')
