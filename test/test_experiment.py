"""The experiment runner: one case x N trials on the mock, each a bag plus its parameters."""

import json
import os
from pathlib import Path
import subprocess

import yaml

from spot_gripper.bags import BagReader
from spot_gripper.config import config_dir
from spot_gripper_ros.processes import executable_path
from spot_gripper_ros.testing import isolated_domain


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
    # lockstep: receipt and stamp are the same simulated instant, so no latency is reported
    assert 'latency' not in result.stdout
    for item in summary['cases']['pid_straight_hold']['bags']:
        assert item['latency'] == {}


def test_a_rehearsal_on_another_plant_file_runs_that_plant(tmp_path):
    # an "identified" plant with five times the output play of config/plant.yaml's straight arm
    plant = tmp_path / 'identified_plant.yaml'
    text = (config_dir() / 'plant.yaml').read_text()
    assert 'play_deg: 2.5 ' in text
    plant.write_text(text.replace('play_deg: 2.5 ', 'play_deg: 12.5'))
    runs = {}
    for name, extra in (('shipped', []), ('identified', ['--plant', str(plant)])):
        env = dict(os.environ, ROS_DOMAIN_ID=isolated_domain()['ROS_DOMAIN_ID'])
        runs[name] = subprocess.Popen(
            [str(executable_path('experiment')), '--controller', 'none', '--trials', '1',
             '--duration', '40', '--seed', '3', '--out', str(tmp_path / name), *extra],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    errors = {}
    for name, process in runs.items():
        stdout, stderr = process.communicate(timeout=600)
        assert process.returncode == 0, stdout[-3000:] + stderr[-3000:]
        summary = json.loads((tmp_path / name / 'none_straight_hold_report'
                              / 'summary.json').read_text())
        case = summary['cases']['none_straight_hold']
        errors[name] = case['per_trial']['rms_error_deg']['mean']
        saved = yaml.safe_load((tmp_path / name / 'none_straight_hold_trial1.yaml').read_text())
        plant_file = saved['nodes']['mock_hardware']['parameters']['plant_file']
        assert Path(plant_file) == (plant if name == 'identified' else config_dir() / 'plant.yaml')
    print(f'uncontrolled RMS error: shipped plant {errors["shipped"]:.2f} deg, identified '
          f'plant {errors["identified"]:.2f} deg')
    # the run on the identified plant is that plant's: its wider dead band holds the joint
    # further from the reference
    assert errors['identified'] > errors['shipped'] + 1.0, errors
