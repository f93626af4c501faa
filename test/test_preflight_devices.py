"""The preflight on the devices mock: the robot bring-up's activation refused on a wrong zero.

The real bridge, estimator, controller and actuator bank against the emulated MX-28 bus and
PhaseSpace stream; the mock's left proximal servo sits 200 ticks (17.6 deg) off the bank
file's zero. The lifecycle activation is refused (torque stays off), and ``spot-gripper
preflight`` prints the checklist with the failed check and its figures, exit 1, without
activating.
"""

import os
import re
import subprocess
import sys

from diagnostic_msgs.msg import DiagnosticArray
import pytest
from sensor_msgs.msg import JointState

from spot_gripper.config import config_dir
from spot_gripper_ros import suite_description as suite
from spot_gripper_ros.bringup import Bringup, NodeSpec
from spot_gripper_ros.lifecycle import LifecycleError, change_state
from spot_gripper_ros.testing import Probe, wait_for

JOINT = 'left_proximal'


def torque_reported(arrays: list) -> list[str]:
    """Return the torque_enabled values the bank reported for its servos, in order."""
    return [kv.value for array in list(arrays) for status in array.status
            if status.name.startswith('actuator_bank: ') for kv in status.values
            if kv.key == 'torque_enabled']


def test_a_zero_200_ticks_off_refuses_the_activation_and_preflight_names_it(tmp_path):
    link, port = suite.devices_endpoints(str(tmp_path / 'mx28'))
    nodes = [NodeSpec(n.executable, list(n.params_files), dict(n.parameters))
             for n in suite.mock_nodes(config_dir(), 'pid', mock_mode='devices',
                                       devices_link=link, devices_udp_port=port)]
    names = [n.executable for n in nodes]
    nodes[names.index('mock_hardware')].parameters[f'truth.{JOINT}.zero_offset_ticks'] = 200
    nodes[names.index('actuator_bank')].parameters['autostart'] = False  # as on the robot
    with Probe('preflight_probe') as probe:
        measured = probe.subscribe('joint_states', JointState, 10)
        diagnostics = probe.subscribe('/diagnostics', DiagnosticArray, 100)
        bringup = Bringup(nodes, log_dir=tmp_path).start()
        try:
            wait_for(lambda: len(measured) > 50, 60, 'joint states from the marker stream')
            probe.wait_publishers('actuator_bank/command', 1, 60)  # the controller
            change_state('actuator_bank', 'configure')
            with pytest.raises(LifecycleError, match='actuator_bank refused activate'):
                change_state('actuator_bank', 'activate')
            done = subprocess.run([sys.executable, '-m', 'spot_gripper.cli', 'preflight'],
                                  capture_output=True, text=True, timeout=60,
                                  env=dict(os.environ), check=False)
            wait_for(lambda: len(torque_reported(diagnostics)) > 8, 30, 'servo reports')
            assert set(torque_reported(diagnostics)) == {'false'}  # nothing energised
        finally:
            statuses = bringup.stop()
    assert done.returncode == 1, done.stderr
    failed = [line for line in done.stdout.splitlines() if line.startswith('[FAIL]')]
    assert len(failed) == 1, done.stdout
    assert failed[0].startswith(f'[FAIL] {JOINT}: markers agree with the servo: markers')
    found = re.search(r'the zero about \+(\d+) ticks off', failed[0])
    # 200 ticks, within the plant's own zero at start-up (0.3 deg std: 3 to 4 ticks)
    assert found and abs(int(found.group(1)) - 200) <= 6, failed[0]
    assert done.stdout.splitlines()[-1].startswith('preflight: 1 of ')
    log = bringup.processes[names.index('actuator_bank')].output()
    assert f'activation refused by the preflight: [FAIL] {JOINT}: markers agree' in log
    assert statuses['actuator_bank'] == 0
