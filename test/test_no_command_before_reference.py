"""Activating the actuator bank moves no servo, and nothing moves before a reference arrives.

The robot bring-up on the devices mock: the real bridge, estimator, controller and actuator
bank against the emulated MX-28 bus and PhaseSpace stream, no maneuver. The mock's robot is
off its calibration as a real gripper is: the left proximal servo's true zero sits 114 ticks
(10 deg) from the bank file's, so the markers and the servo disagree by 10 deg. The bank is
configured, then activated; until a reference arrives the servo's goal stays where the servo
held (within a tick), then the first command starts there and slews at the rate limit.
"""

import math
import socket

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.qos import QoSProfile, QoSReliabilityPolicy
from sensor_msgs.msg import JointState

from spot_gripper.config import config_dir
from spot_gripper_ros import suite_description as suite
from spot_gripper_ros.bringup import Bringup, NodeSpec
from spot_gripper_ros.lifecycle import change_state
from spot_gripper_ros.messages import joint_state
from spot_gripper_ros.testing import Probe, wait_for

QOS = QoSProfile(depth=5000, reliability=QoSReliabilityPolicy.BEST_EFFORT)
JOINT = 'left_proximal'
TICK_RAD = 2.0 * math.pi / 4096.0
TEN_DEGREES_TICKS = 114
RATE_MAX = 5.0  # rad/s, config/controllers/pid.yaml


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(('127.0.0.1', 0))
        return sock.getsockname()[1]


def position(msg: JointState) -> float:
    names = list(msg.name)
    return msg.position[names.index(JOINT)] if JOINT in names else math.nan


def stamp(msg: JointState) -> float:
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


def servo_ticks(arrays: list) -> list[tuple[int, int | None]]:
    """Return (position, goal or None) ticks of the left proximal servo the bank reported."""
    found = []
    for array in list(arrays):
        for status in array.status:
            if status.name == f'actuator_bank: {JOINT}':
                values = {kv.key: kv.value for kv in status.values}
                if values.get('position_ticks') not in (None, '', 'nan'):
                    goal = values.get('goal_ticks')
                    found.append((round(float(values['position_ticks'])),
                                  int(goal) if goal else None))
    return found


def test_activating_the_bank_moves_no_servo_before_a_reference_arrives(tmp_path):
    link, port = str(tmp_path / 'mx28'), free_udp_port()
    nodes = [NodeSpec(n.executable, list(n.params_files), dict(n.parameters))
             for n in suite.mock_nodes(config_dir(), 'pid', mock_mode='devices',
                                       devices_link=link, devices_udp_port=port)]
    names = [n.executable for n in nodes]
    nodes[names.index('mock_hardware')].parameters[
        f'truth.{JOINT}.zero_offset_ticks'] = TEN_DEGREES_TICKS
    nodes[names.index('actuator_bank')].parameters['autostart'] = False  # as on the robot
    # the preflight refuses a gripper 10 deg off its calibration: activated here on the
    # bench override, to see that even then the activation moves nothing
    nodes[names.index('actuator_bank')].parameters['preflight.override'] = True
    with Probe('activation_probe') as probe:
        measured = probe.subscribe('joint_states', JointState, QOS)
        servo = probe.subscribe('actuator_bank/state', JointState, QOS)
        commands = probe.subscribe('actuator_bank/command', JointState, QOS)
        diagnostics = probe.subscribe('/diagnostics', DiagnosticArray, QOS)
        bringup = Bringup(nodes, log_dir=tmp_path).start()
        try:
            wait_for(lambda: len(measured) > 20, 60, 'joint states from the marker stream')
            change_state('actuator_bank', 'configure')  # port opened, torque off
            reports = wait_for(lambda: servo_ticks(diagnostics), 60, 'the configured bank')
            held_ticks = reports[-1][0]
            held = (held_ticks - 2048) * TICK_RAD  # config/actuator_bank.yaml: zero 2048
            # the disagreement the robot has: 10 deg between the markers and the servo
            assert abs(held - position(measured[-1])) > math.radians(8.0), (held, measured[-1])
            change_state('actuator_bank', 'activate')
            # three seconds of the active bank and the running controller, no maneuver
            wait_for(lambda: len(servo) > 150, 60, 'three seconds of servo states')
            after = [position(m) for m in list(servo)]
            assert max(abs(p - held) for p in after) <= 1.5 * TICK_RAD, (held, min(after),
                                                                          max(after))
            reported = len(servo_ticks(diagnostics))
            wait_for(lambda: len(servo_ticks(diagnostics)) > reported + 1, 60,
                     'the reports of the active bank')
            for present, goal in servo_ticks(diagnostics)[reported:]:
                assert goal is not None and abs(goal - held_ticks) <= 1, (held_ticks, goal)
                assert abs(present - held_ticks) <= 1, (held_ticks, present)
            assert commands and all(list(m.name) == [] for m in list(commands))

            # the first reference: the command starts where the servo holds, rate limited
            reference = probe.publisher('gripper/reference', JointState, 10,
                                        wait_subscribers=1)
            target = joint_state([JOINT], [held - 0.3])

            def followed() -> bool:  # said until heard: the controller's side of the match
                reference.publish(target)  # may come later than the probe's
                return sum(JOINT in m.name for m in list(commands)) > 30
            wait_for(followed, 60, 'commands after the reference', interval=0.05)
            sent = [(stamp(m), position(m)) for m in list(commands) if JOINT in m.name]
            assert abs(sent[0][1] - held) <= 1.5 * TICK_RAD, (sent[0], held)
            for (t0, a), (t1, b) in zip(sent, sent[1:], strict=False):
                assert abs(b - a) <= RATE_MAX * (t1 - t0) + 1e-9, (t0, a, t1, b)
            assert min(p for _, p in sent) < held - 0.05  # and the loop drives the joint
        finally:
            statuses = bringup.stop()
    assert statuses['actuator_bank'] == 0, bringup.processes[
        names.index('actuator_bank')].output()[-2000:]
