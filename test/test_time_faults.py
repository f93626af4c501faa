"""Bad time is dropped and counted, and time that goes back never stalls the loop silently.

Real node processes on simulated time. A ``/clock`` publisher that sends negative seconds
(another process's Probe, as a broken or foreign clock source would) must not kill the nodes
that read the clock; a mock restarted under the running suite (its time starts again at 0)
must not leave the controller holding forever while its diagnostics say OK.
"""

import socket

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rcl_interfaces.msg import Log
from rclpy.qos import QoSProfile, QoSReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from spot_gripper.config import config_dir
from spot_gripper_ros import suite_description as suite
from spot_gripper_ros.processes import NodeProcess, ros_arguments
from spot_gripper_ros.testing import Probe, wait_for

QOS = QoSProfile(depth=5000, reliability=QoSReliabilityPolicy.BEST_EFFORT)
TIMEOUT = 60.0
JOINT = 'left_proximal'


def process(spec: suite.NodeSpec, log_dir, **parameters) -> NodeProcess:
    """Return the process of a suite node, its parameters updated."""
    return NodeProcess(spec.executable, ros_arguments(
        parameters={**spec.parameters, **parameters}, params_files=spec.params_files),
        log_dir=log_dir)


def seconds(stamp) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


def values_of(arrays: list, name_start: str, key: str) -> list[tuple[DiagnosticStatus, str]]:
    """Return (status, value of ``key``) of every status whose name starts with ``name_start``."""
    found = []
    for array in list(arrays):
        for status in array.status:
            values = {kv.key: kv.value for kv in status.values}
            if status.name.startswith(name_start) and key in values:
                found.append((status, values[key]))
    return found


def test_a_negative_clock_is_dropped_and_counted_by_every_node_that_reads_the_clock(tmp_path):
    loop = suite.mock_nodes(config_dir(), 'pid', time_mode='sim')[1:]  # estimator, controller
    maneuver = suite.maneuver_node(config_dir(), 'hold', use_sim_time=True)
    processes = [process(spec, tmp_path) for spec in loop]
    processes.append(process(maneuver, tmp_path, start_s=1.0, duration_s=100.0,
                             exit_when_done=False))
    with Probe('clock_source') as probe:
        references = probe.subscribe('gripper/reference', JointState, QOS)
        diagnostics = probe.subscribe('/diagnostics', DiagnosticArray, QOS)
        logs = probe.subscribe('/rosout', Log, 1000)
        clock = probe.publisher('/clock', Clock, 10)
        for p in processes:
            p.start()
        try:
            # the three nodes' time sources and the maneuver's own clock subscription
            wait_for(lambda: clock.get_subscription_count() >= 4, TIMEOUT, 'the clock readers')

            def tick(t: float) -> None:
                # said until heard: the first messages of a new match may be lost
                msg = Clock(clock=Time(sec=int(t), nanosec=round(t % 1 * 1e9)))
                wait_for(lambda: clock.publish(msg) or (
                    references and seconds(references[-1].header.stamp) >= t - 1e-9),
                    TIMEOUT, f'the reference of t = {t:g} s', interval=0.05)
            for k in range(41):
                tick(k * 0.05)
            # a broken clock source, until each node has said it dropped it
            negative = Clock(clock=Time(sec=-5, nanosec=0))
            for node in ('joint_estimator', 'joint_controller', 'maneuver'):
                wait_for(lambda node=node: clock.publish(negative) or any(
                    m.name == node and 'not a time' in m.msg for m in list(logs)),
                    TIMEOUT, f'{node} dropping the negative clock', interval=0.05)
            for k in range(41, 81):
                tick(k * 0.05)
            assert [p.name for p in processes if p.returncode is not None] == []
            for node in ('joint_controller', 'joint_estimator'):
                dropped = wait_for(lambda node=node: [(s, v) for s, v in values_of(
                    diagnostics, node, 'dropped_clock') if v != '0'], TIMEOUT,
                    f'{node} counting the dropped clocks')
                assert any(s.level == DiagnosticStatus.WARN and '/clock' in s.message
                           for s, _ in dropped), node
            # the maneuver never published a reference for the bad time
            assert all(m.header.stamp.sec >= 0 for m in list(references))
        finally:
            statuses = {p.name: p.stop() for p in processes}
    assert statuses == dict.fromkeys(statuses, 0), {p.name: p.output()[-1500:]
                                                    for p in processes}
    for p in processes:
        assert 'Traceback' not in p.output(), p.output()[-3000:]


def test_a_mock_restarted_under_the_suite_is_a_new_time_base_reported_and_recovered(tmp_path):
    mock, *loop = suite.mock_nodes(config_dir(), 'pid', time_mode='sim', real_time_factor=2.0)
    maneuver = suite.maneuver_node(config_dir(), 'hold', use_sim_time=True)
    processes = [process(spec, tmp_path) for spec in loop]
    processes.append(process(maneuver, tmp_path, start_s=1.0, duration_s=100.0))
    first_mock = process(mock, tmp_path / 'first')
    second_mock = process(mock, tmp_path / 'second')
    with Probe('restart_listener') as probe:
        commands = probe.subscribe('actuator_bank/command', JointState, QOS)
        diagnostics = probe.subscribe('/diagnostics', DiagnosticArray, QOS)
        for p in processes + [first_mock]:
            p.start()
        try:
            # long enough that the restarted mock's time stays below it for seconds after a
            # slow discovery of its publishers on a loaded host (it runs at twice real time)
            wait_for(lambda: [m for m in list(commands) if JOINT in m.name
                              and seconds(m.header.stamp) > 10.0], TIMEOUT,
                     'ten seconds of the loop')
            assert first_mock.stop() == 0
            restarted_at = len(commands)
            last_s = max(seconds(m.header.stamp) for m in list(commands))
            second_mock.start()
            # the controller takes the new time base and controls again
            def new_base() -> list[JointState]:
                return [m for m in list(commands)[restarted_at:]
                        if JOINT in m.name and seconds(m.header.stamp) < last_s]
            wait_for(lambda: len(new_base()) > 50, TIMEOUT, 'commands on the new time base')
            positions = [m.position[list(m.name).index(JOINT)] for m in new_base()]
            assert max(positions) - min(positions) > 1e-4, positions  # not held forever
            status, _ = wait_for(lambda: [(s, v) for s, v in values_of(
                diagnostics, 'joint_controller', 'time_base_changes') if v != '0'], TIMEOUT,
                'the controller reporting the new time base')[0]
            assert status.level == DiagnosticStatus.WARN and 'went back' in status.message
            # the maneuver's trial is broken: it stops and says so
            assert processes[-1].wait(TIMEOUT) == 1, processes[-1].output()[-2000:]
            assert 'the clock went back' in processes[-1].output()
        finally:
            statuses = {p.name: p.stop() for p in processes[:-1] + [second_mock]}
            processes[-1].stop()
    assert statuses == dict.fromkeys(statuses, 0), statuses


def test_a_negative_clock_leaves_the_recorder_the_bank_and_the_bridge_running(tmp_path):
    # each on simulated time, as a user may run any node: the bank unconfigured (no port),
    # the bridge listening on a port of its own, the recorder writing its bag
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(('127.0.0.1', 0))
        udp_port = s.getsockname()[1]
    nodes = [
        suite.recorder_node(config_dir(), str(tmp_path / 'bag'), use_sim_time=True),
        suite.NodeSpec('actuator_bank', [config_dir() / 'actuator_bank.yaml'],
                       {'use_sim_time': True, 'autostart': False}),
        suite.NodeSpec('phasespace_bridge', [config_dir() / 'phasespace_bridge.yaml'],
                       {'use_sim_time': True, 'source': 'udp', 'udp.port': udp_port,
                        'udp.bind_address': '127.0.0.1'}),
    ]
    processes = [process(spec, tmp_path) for spec in nodes]
    with Probe('clock_source') as probe:
        logs = probe.subscribe('/rosout', Log, 1000)
        clock = probe.publisher('/clock', Clock, 10)
        for p in processes:
            p.start()
        try:
            wait_for(lambda: clock.get_subscription_count() >= 3, TIMEOUT, 'the clock readers')
            negative = Clock(clock=Time(sec=-5, nanosec=0))
            for node in ('recorder', 'actuator_bank', 'phasespace_bridge'):
                wait_for(lambda node=node: clock.publish(negative) or any(
                    m.name == node and 'not a time' in m.msg for m in list(logs)),
                    TIMEOUT, f'{node} dropping the negative clock', interval=0.05)
            good = Clock(clock=Time(sec=3, nanosec=0))
            for _ in range(5):
                clock.publish(good)
            assert [p.name for p in processes if p.returncode is not None] == []
        finally:
            statuses = {p.name: p.stop() for p in processes}
    assert statuses == dict.fromkeys(statuses, 0), {p.name: p.output()[-1500:]
                                                    for p in processes}
    for p in processes:
        assert 'Traceback' not in p.output(), p.output()[-3000:]
