"""The files generated from the suite's description are what it gives now: none is stale.

The README's topic, service and launch-argument tables and the SROS2 policy are written by
``python -m spot_gripper_ros.generated`` from ``spot_gripper_ros/interface.py`` and
``launch_arguments.py``. A change to the description that is not regenerated fails here, with
the command to run.
"""

import dataclasses
from pathlib import Path
import shutil
import subprocess
import sys

from spot_gripper_ros import generated, interface

WORKSPACE = Path(__file__).resolve().parents[1]


def test_no_generated_file_is_stale():
    stale = generated.stale_files(WORKSPACE)
    assert stale == [], f'stale: {[str(p) for p in stale]}; run {generated.COMMAND}'


def test_a_changed_qos_makes_the_readme_stale_and_a_new_topic_the_policy_too(monkeypatch):
    # the check sees a change of the description: a deeper queue shows in the README's table;
    # a new topic in the table and in the node's enclave
    estimator = interface.NODES['joint_estimator']
    deeper = dataclasses.replace(estimator.subscribes[0], qos=interface.Qos('best effort', 31))
    monkeypatch.setitem(interface.NODES, 'joint_estimator', dataclasses.replace(
        estimator, subscribes=(deeper, *estimator.subscribes[1:])))
    assert generated.stale_files(WORKSPACE) == [WORKSPACE / generated.README]
    added = interface.Topic('gripper/extra', 'std_msgs/msg/Float64', interface.RELIABLE_10)
    monkeypatch.setitem(interface.NODES, 'joint_estimator', dataclasses.replace(
        estimator, publishes=(*estimator.publishes, added)))
    assert generated.stale_files(WORKSPACE) == [WORKSPACE / generated.README,
                                               WORKSPACE / generated.POLICY]


def command(workspace: Path, *arguments: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, '-m', 'spot_gripper_ros.generated', *arguments],
                          cwd=workspace, capture_output=True, text=True, timeout=60)


def test_the_command_names_a_stale_file_in_one_line_and_rewrites_only_the_generated_part(
        tmp_path):
    (tmp_path / 'docs' / 'sros2').mkdir(parents=True)
    shutil.copy(WORKSPACE / generated.POLICY, tmp_path / generated.POLICY)
    readme = (WORKSPACE / generated.README).read_text(encoding='utf-8')
    edited = readme.replace('| `joint_states` | `sensor_msgs/msg/JointState` |',
                            '| `joint_states` | `sensor_msgs/msg/Float64` |')
    assert edited != readme
    (tmp_path / generated.README).write_text(edited + '\nhand-written tail\n', encoding='utf-8')

    check = command(tmp_path, '--check')
    assert check.returncode == 1 and check.stdout == ''
    assert check.stderr.splitlines() == [f'{generated.COMMAND}: {tmp_path / "README.md"} is '
                                         f'stale: run {generated.COMMAND}']
    assert (tmp_path / generated.README).read_text(encoding='utf-8') == (
        edited + '\nhand-written tail\n')  # --check writes nothing

    write = command(tmp_path)
    assert write.returncode == 0, write.stderr
    assert (tmp_path / generated.README).read_text(encoding='utf-8') == (
        readme + '\nhand-written tail\n')
    assert command(tmp_path, '--check').returncode == 0


def test_the_command_refuses_a_folder_that_is_not_the_checkout(tmp_path):
    result = command(tmp_path, '--check')
    assert result.returncode == 2 and len(result.stderr.splitlines()) == 1, result.stderr
    assert 'not the checkout' in result.stderr
