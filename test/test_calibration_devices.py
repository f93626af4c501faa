"""Calibration from the markers on the devices mock: a gripper whose truth is not its file.

The mock's emulated left proximal servo sits 200 ticks off the bank file's zero, winds the
other way and turns 1.1 servo rad per joint-equivalent rad, where the file says zero 2048,
ratio +1.0. The real bridge, estimator and actuator bank run against the emulated devices
(no controller: the calibration is the one commander); ``spot-gripper calibrate`` runs as
its own process, activates the bank, steps the servo, fits, and writes a calibrated copy of
the bank file that holds the truth: zero within 0.5 deg, the direction, the ratio within 1 %.
About 20 s of real-time stepping: the servo must settle at each step, as on the robot.
"""

import json
import math
import os
import subprocess
import sys

from sensor_msgs.msg import JointState

from spot_gripper.config import config_dir, config_path, load_yaml, node_parameters
from spot_gripper.dynamixel.bank_config import BankConfig
from spot_gripper.dynamixel.control_table import RAD_PER_TICK
from spot_gripper_ros import suite_description as suite
from spot_gripper_ros.bringup import Bringup, NodeSpec
from spot_gripper_ros.lifecycle import change_state
from spot_gripper_ros.testing import Probe, wait_for

JOINT = 'left_proximal'
TRUTH = {'zero_offset_ticks': 200, 'direction': -1, 'ratio': 1.1}


def calibration_nodes(tmp_path) -> list[NodeSpec]:
    link, port = suite.devices_endpoints(str(tmp_path / 'mx28'))
    nodes = [NodeSpec(n.executable, list(n.params_files), dict(n.parameters))
             for n in suite.mock_nodes(config_dir(), 'none', mock_mode='devices',
                                       devices_link=link, devices_udp_port=port)
             if n.executable != 'joint_controller']
    names = [n.executable for n in nodes]
    mock = nodes[names.index('mock_hardware')].parameters
    mock.update({f'truth.{JOINT}.{key}': value for key, value in TRUTH.items()})
    bank = nodes[names.index('actuator_bank')].parameters
    bank.update({'autostart': False, 'preflight.markers': False})  # the check it fixes
    return nodes


def test_calibrate_finds_a_zero_200_ticks_off_a_reversed_direction_and_a_ratio_of_1_1(tmp_path):
    shipped = config_path('actuator_bank.yaml').read_text()
    out = tmp_path / 'actuator_bank.calibrated.yaml'
    nodes = calibration_nodes(tmp_path)
    with Probe('calibration_probe') as probe:
        measured = probe.subscribe('joint_states', JointState, 10)
        bringup = Bringup(nodes, log_dir=tmp_path).start()
        try:
            wait_for(lambda: len(measured) > 20, 60, 'joint states from the marker stream')
            change_state('actuator_bank', 'configure')  # port opened, torque off
            done = subprocess.run(
                [sys.executable, '-m', 'spot_gripper.cli', 'calibrate', '--joint', JOINT,
                 '--span-deg', '-20', '20', '--steps', '4', '--settle', '0.6', '--yes',
                 '--out', str(out), '--json'],
                capture_output=True, text=True, timeout=180, env=dict(os.environ),
                check=False)
        finally:
            statuses = bringup.stop()
    assert done.returncode == 0, done.stderr[-3000:]
    assert statuses['actuator_bank'] == 0
    fit = json.loads(done.stdout)['joints'][JOINT]
    true_zero = 2048 + TRUTH['zero_offset_ticks']
    zero_error_deg = math.degrees(abs(fit['zero'] - true_zero) * RAD_PER_TICK / TRUTH['ratio'])
    assert zero_error_deg <= 0.5, fit
    assert fit['direction'] == -1, fit
    assert abs(abs(fit['ratio']) / TRUTH['ratio'] - 1.0) <= 0.01, fit
    # the copy is a bank file the bank takes, with the fit in it; the shipped file untouched
    calibrated = BankConfig.from_parameters(
        node_parameters(load_yaml(out), 'actuator_bank', str(out)), where=str(out))
    joint = {j.name: j for j in calibrated.joints}[JOINT]
    assert joint.transmission.zero == fit['zero']
    assert joint.transmission.ratio == round(fit['ratio'], 4)
    assert {j.name: j for j in calibrated.joints}['left_distal'].transmission.zero == 2048
    assert config_path('actuator_bank.yaml').read_text() == shipped


def test_calibrate_without_the_nodes_is_one_line_and_exit_1(tmp_path):
    done = subprocess.run(
        [sys.executable, '-m', 'spot_gripper.cli', 'calibrate', '--span-deg', '-10', '10',
         '--yes', '--timeout', '2', '--out', str(tmp_path / 'out.yaml')],
        capture_output=True, text=True, timeout=120, env=dict(os.environ), check=False)
    assert done.returncode == 1, done.stderr
    assert done.stderr.strip() == ('spot-gripper calibrate: no joint_states from the '
                                   'estimator within 2 s'), done.stderr
    assert not (tmp_path / 'out.yaml').exists()
