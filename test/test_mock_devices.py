"""The mock in devices mode: the real bridge and actuator bank on emulated devices.

The mock drives an emulated MX-28 bus on a pseudo-terminal and a PhaseSpace datagram stream
on loopback; the real `phasespace_bridge` and `actuator_bank` run unchanged against them, and
the suite closes the loop through them in real time.
"""

import math
import socket

from rclpy.qos import QoSProfile, QoSReliabilityPolicy
from sensor_msgs.msg import JointState

from spot_gripper_ros.bringup import Bringup, bringup_nodes
from spot_gripper_ros.processes import NodeProcess, ros_arguments
from spot_gripper_ros.testing import Probe, wait_for

QOS = QoSProfile(depth=1000, reliability=QoSReliabilityPolicy.BEST_EFFORT)


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(('127.0.0.1', 0))
        return sock.getsockname()[1]


def position(msg: JointState, joint: str = 'left_proximal') -> float:
    return msg.position[list(msg.name).index(joint)]


def test_the_real_bridge_and_actuator_bank_close_the_loop_on_emulated_devices(tmp_path):
    nodes = bringup_nodes('pid', 'straight', 'hold', use_mock_hardware=True, time_mode='real',
                          mock_mode='devices', devices_link=str(tmp_path / 'mx28'),
                          devices_udp_port=free_udp_port())
    names = [n.executable for n in nodes]
    assert {'mock_hardware', 'phasespace_bridge', 'actuator_bank'} <= set(names)
    maneuver = nodes[names.index('maneuver')]
    # switch on after 3 s instead of 20 s: the reference steps to -45 deg then
    maneuver.parameters.update({'start_s': 3.0, 'duration_s': 60.0})
    with Probe() as probe:
        markers_seen = probe.subscribe('joint_states', JointState, QOS)
        servo = probe.subscribe('actuator_bank/state', JointState, QOS)
        bringup = Bringup(nodes, log_dir=tmp_path).start()
        try:
            wait_for(lambda: len(markers_seen) > 50, 60,
                     'joint states from the bridged marker stream')
            wait_for(lambda: len(servo) > 20, 60, 'servo states from the actuator bank')
            # the loop closes through the devices: the joint opens towards -45 deg
            wait_for(lambda: markers_seen and position(markers_seen[-1]) < math.radians(-30),
                     60, 'the left proximal joint to follow the reference through the devices')
            assert position(servo[-1]) < math.radians(-20)
        finally:
            statuses = bringup.stop()
    assert statuses['actuator_bank'] == 0, bringup.processes[2].output()[-2000:]


def test_the_mock_refuses_a_serial_link_over_a_file_it_did_not_make(tmp_path):
    regular = tmp_path / 'ttyUSB0'
    regular.write_text('not the emulator\n')
    arguments = ros_arguments(parameters={
        'mode': 'devices', 'time_mode': 'real', 'devices.serial_link': str(regular),
        'devices.udp_port': free_udp_port()})
    process = NodeProcess('mock_hardware', arguments, log_dir=tmp_path).start()
    try:
        assert process.wait(60.0) == 1, process.output()
    finally:
        process.stop()
    assert 'cannot start' in process.output() and str(regular) in process.output()
    assert 'Traceback' not in process.output()
    assert regular.read_text() == 'not the emulator\n' and not regular.is_symlink()
