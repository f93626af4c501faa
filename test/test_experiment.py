"""The experiment runner: one case x N trials on the mock, each a bag plus its parameters."""

import json
import subprocess

import yaml

from spot_gripper.bags import BagReader
from spot_gripper_ros.processes import executable_path


def test_two_trials_give_two_bags_their_parameters_and_an_analysis(tmp_path):
    out = tmp_path / 'bags'
    result = subprocess.run(
        [str(executable_path('experiment')), '--controller', 'pid', '--trials', '2',
         '--duration', '40', '--out', str(out)],
        capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    # progress: simulated time done of the total, per trial
    progress = [part for part in result.stdout.split('\r') if ': simulated' in part]
    assert any('of 40 s' in part and 'trial2' in part for part in progress), result.stdout
    for k in (1, 2):
        bag = out / f'pid_straight_hold_trial{k}'
        with BagReader(bag) as reader:
            topics = set(reader.topics)
        assert {'/joint_states', '/gripper/reference', '/actuator_bank/command'} <= topics
        saved = yaml.safe_load((out / f'pid_straight_hold_trial{k}.yaml').read_text())
        assert saved['case'] == 'pid_straight_hold'
        assert saved['seed'] == k - 1
        controller_files = saved['nodes']['joint_controller']['params_files']
        (contents,) = controller_files.values()
        assert contents['/**']['ros__parameters']['left_proximal']['type'] == 'pid'
    summary = json.loads((out / 'pid_straight_hold_report' / 'summary.json').read_text())
    assert 'pid_straight_hold' in json.dumps(summary)
