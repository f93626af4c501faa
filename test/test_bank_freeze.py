"""A frozen actuator bank: the controller learns its commands are not followed, and stops.

The devices mock under the real bridge, estimator, PID controller and actuator bank; the bank
is stopped (SIGSTOP, as a stalled process or a stuck USB read stops it) across the
reference step, and the servos' Bus Watchdog stops them. The controller must not integrate
against the stopped servo (it wound up to the -1.75 rad limit), and once the bank reports
again it starts where the servo holds, not where its integrator went.
"""

import math
import signal
import socket
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.qos import QoSProfile, QoSReliabilityPolicy
from sensor_msgs.msg import JointState

from spot_gripper_ros.bringup import Bringup, bringup_nodes
from spot_gripper_ros.testing import Probe, wait_for

QOS = QoSProfile(depth=5000, reliability=QoSReliabilityPolicy.BEST_EFFORT)
JOINT = 'left_proximal'
STEP_S = 4.0     # the maneuver's step (its start_s)
FREEZE_S = 2.0   # the bank stopped from STEP_S - 1 s to STEP_S + 1 s


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(('127.0.0.1', 0))
        return sock.getsockname()[1]


def stamp(msg: JointState) -> float:
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


def position(msg: JointState) -> float:
    names = list(msg.name)
    return msg.position[names.index(JOINT)] if JOINT in names else math.nan


def test_a_frozen_bank_stops_the_law_and_the_loop_restarts_where_the_servo_holds(tmp_path):
    nodes = bringup_nodes('pid', 'straight', 'hold', use_mock_hardware=True, time_mode='real',
                          mock_mode='devices', devices_link=str(tmp_path / 'mx28'),
                          devices_udp_port=free_udp_port())
    names = [n.executable for n in nodes]
    nodes[names.index('maneuver')].parameters.update({'start_s': STEP_S, 'duration_s': 60.0})
    with Probe('freeze_probe') as probe:
        references = probe.subscribe('gripper/reference', JointState, QOS)
        commands = probe.subscribe('actuator_bank/command', JointState, QOS)
        servo = probe.subscribe('actuator_bank/state', JointState, QOS)
        diagnostics = probe.subscribe('/diagnostics', DiagnosticArray, QOS)
        bringup = Bringup(nodes, log_dir=tmp_path).start()
        bank = bringup.processes[names.index('actuator_bank')]
        try:
            wait_for(lambda: references and [m for m in list(commands) if JOINT in m.name],
                     60, 'the loop through the devices')
            # the maneuver's clock: its references are stamped with the time they are for
            first = stamp(references[0])

            def maneuver_time() -> float:
                return stamp(references[-1]) - first
            wait_for(lambda: maneuver_time() >= STEP_S - FREEZE_S / 2, 60, 'the freeze')
            bank.send_signal(signal.SIGSTOP)
            quiet_from = time.time() + 0.5  # the servo state stale by then (0.25 s)

            def quiet() -> list[JointState]:  # commands of measurements since then
                return [m for m in list(commands) if stamp(m) >= quiet_from]
            try:
                wait_for(lambda: maneuver_time() >= STEP_S + FREEZE_S / 2
                         and len(quiet()) >= 5, 60, 'the step, the bank frozen')
                during = quiet()
            finally:
                bank.send_signal(signal.SIGCONT)
            resumed_at, states_at = len(commands), len(servo)
            wait_for(lambda: [m for m in list(commands)[resumed_at:] if JOINT in m.name], 60,
                     'the loop after the bank resumed')
            wait_for(lambda: maneuver_time() >= STEP_S + FREEZE_S / 2 + 3.0, 60,
                     'three seconds after the freeze')
            sent = [position(m) for m in list(commands) if JOINT in m.name]
            # the law stopped: the stale servo state left the joint out of the commands
            assert all(list(m.name) == [] for m in during), [list(m.name) for m in during]
            assert min(sent) > -1.3, min(sent)  # no wind-up to the -1.75 rad limit
            restart = next(position(m) for m in list(commands)[resumed_at:] if JOINT in m.name)
            reported = [position(m) for m in list(servo)[states_at:states_at + 5]]
            assert min(abs(restart - p) for p in reported) < 0.03, (restart, reported)
            status = wait_for(lambda: next((s for a in list(diagnostics) for s in a.status
                                            if s.name.startswith('joint_controller')
                                            and 'not followed' in s.message), None), 60,
                              'the controller reporting commands not followed')
            assert status.level == DiagnosticStatus.WARN
        finally:
            bank.send_signal(signal.SIGCONT)
            statuses = bringup.stop()
    assert statuses['actuator_bank'] == 0, bank.output()[-2000:]
