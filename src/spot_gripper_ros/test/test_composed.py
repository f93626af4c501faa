"""The suite composed in one process: same parameters as node processes, same loop, clean exit.

What a user of ``composed`` checks: every node gets exactly the parameter files and values of
the multi-process bring-up; the composed suite closes the loop on the mock in lockstep (one
command per measurement, stamped with the measurement it answers) and ends with status 0 when
the maneuver is complete; in real time the mock reports the loop's latency; SIGTERM stops
it cleanly.
"""

import argparse
import math
import signal
import socket

from diagnostic_msgs.msg import DiagnosticArray
import pytest
import rclpy
from rclpy.context import Context
from rclpy.qos import QoSProfile, QoSReliabilityPolicy
from sensor_msgs.msg import JointState, PointCloud2

from spot_gripper.config import flatten, load_yaml, node_parameters
from spot_gripper.dynamixel.emulator import Mx28BusEmulator
from spot_gripper.stamps import stamp_nanoseconds
from spot_gripper_ros.bringup import NodeSpec, add_arguments, bringup_nodes
from spot_gripper_ros.composed import ComposedSuite, composed_parser
from spot_gripper_ros.composed import main as composed_main
from spot_gripper_ros.processes import NodeProcess
from spot_gripper_ros.testing import Probe, wait_for

QOS = QoSProfile(depth=5000, reliability=QoSReliabilityPolicy.BEST_EFFORT)
DURATION_S = 25.0  # simulated; the controller switches ON at 20 s


def ns(msg) -> int:
    return stamp_nanoseconds(msg.header.stamp)


@pytest.fixture
def context():
    ctx = Context()
    rclpy.init(context=ctx)
    yield ctx
    ctx.try_shutdown()


def expected_parameters(spec: NodeSpec) -> dict:
    """Return what ``--params-file`` and ``-p`` give the node: files in order, then ``-p``."""
    values = {}
    for path in spec.params_files:
        values.update(flatten(node_parameters(load_yaml(path), spec.executable, str(path))))
    values.update(spec.parameters)
    return values


def same(actual, expected) -> bool:
    if isinstance(expected, list):
        return list(actual) == expected
    if isinstance(expected, float) and math.isnan(expected):
        return math.isnan(actual)
    return actual == expected


@pytest.mark.parametrize('controller', ['l1', 'indirect'])
def test_every_node_gets_its_parameter_files_and_values(context, controller):
    specs = bringup_nodes(controller, 'bent', 'sine', time_mode='lockstep', seed=7,
                          duration_s=42.0)
    with ComposedSuite(specs, context=context) as suite:
        assert [n.get_name() for n in suite.nodes] == [s.executable for s in specs]
        for spec, node in zip(specs, suite.nodes, strict=True):
            expected = expected_parameters(spec)
            assert expected, spec
            for name, value in expected.items():
                assert same(node.get_parameter(name).value, value), (spec.executable, name)
        assert suite.node('joint_controller').get_parameter('left_proximal.type').value \
            == controller
        assert suite.node('maneuver').get_parameter('duration_s').value == 42.0
        assert suite.node('mock_hardware').get_parameter('arm').value == 'bent'
        assert not suite.node('mock_hardware').get_parameter('use_sim_time').value
        assert suite.node('joint_estimator').get_parameter('use_sim_time').value


def test_a_node_that_cannot_start_fails_the_start_up_naming_its_key(context):
    specs = bringup_nodes('pid', time_mode='lockstep')
    specs[2].parameters['left_proximal.pid.no_such_gain'] = 1.0
    with pytest.raises(ValueError, match='no_such_gain'):
        ComposedSuite(specs, context=context)


def test_the_composed_suite_closes_the_loop_in_lockstep_and_exits_0_when_done(tmp_path):
    # The mock starts stepping once this probe subscribes to its markers too, so the probe
    # hears the run from its start (lockstep runs far faster than discovery on a quiet machine).
    params = tmp_path / 'wait_for_probe.yaml'
    params.write_text('mock_hardware:\n  ros__parameters:\n    lockstep.marker_subscribers: 2\n')
    with Probe() as probe:
        probe.subscribe('phasespace/markers', PointCloud2, QOS)
        states = probe.subscribe('joint_states', JointState, QOS)
        commands = probe.subscribe('actuator_bank/command', JointState, QOS)
        with NodeProcess('composed', ['--controller', 'pid', '--time-mode', 'lockstep',
                                      '--duration', str(DURATION_S),
                                      '--ros-args', '--params-file', str(params)],
                         log_dir=tmp_path) as composed:
            wait_for(lambda: composed.returncode is not None, 120.0,
                     'the composed suite to finish the maneuver')
            assert composed.returncode == 0, composed.output()
            assert 'the maneuver is complete; 4 nodes destroyed' in composed.output()
        # The last messages may still be on their way to the probe.
        wait_for(lambda: states and ns(states[-1]) >= (DURATION_S - 1.0) * 1e9, 10.0,
                 'joint states up to the end of the maneuver')
    measured = {ns(m) for m in states}
    answered = [ns(m) for m in commands]
    # Lockstep starts without waiting for the probe, which hears the run from discovery on
    # (and may miss a best-effort message): compare where it heard both topics.
    start = max(min(measured), min(answered))
    heard_s = (max(measured) - start) * 1e-9
    assert heard_s > 10.0, heard_s
    measured = {t for t in measured if t >= start}
    assert len(measured) > 0.95 * heard_s * 50, (len(measured), heard_s)
    # One command per measurement, stamped with that measurement's capture time.
    assert len(answered) == len(set(answered))
    answered = {t for t in answered if t >= start}
    assert len(answered ^ measured) < 0.01 * len(measured), sorted(answered ^ measured)[:10]
    assert all(t % 20_000_000 == 0 for t in answered)  # the mock's 50 Hz frame times


def mock_latency_ms(diagnostics: list) -> list[float]:
    for msg in reversed(diagnostics):
        for status in msg.status:
            values = {kv.key: kv.value for kv in status.values}
            if status.name.startswith('mock_hardware') and 'command_latency_ms' in values:
                return [float(v) for v in values['command_latency_ms'].split('/')]
    return []


def test_sigterm_stops_every_node_cleanly_in_real_time(tmp_path):
    with NodeProcess('composed', ['--executor', 'multi', '--duration', '120'],
                     log_dir=tmp_path) as composed:
        wait_for(lambda: 'Ctrl-C stops' in composed.output(), 60.0, 'the composed suite')
        with Probe() as probe:
            diagnostics = probe.subscribe('/diagnostics', DiagnosticArray, 50)
            probe.wait_publishers('actuator_bank/command')
            # In real time the mock reports capture -> command receipt: p50 / p99 / max.
            latency = wait_for(lambda: mock_latency_ms(diagnostics), 30.0,
                               "the mock's command latency")
            assert 0.0 < latency[0] <= latency[1] <= latency[2], latency
        composed.send_signal(signal.SIGTERM)
        assert composed.wait(30.0) == 0, composed.output()
    assert 'shutdown requested; 4 nodes destroyed' in composed.output()
    assert 'Traceback' not in composed.output()


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(('127.0.0.1', 0))
        return sock.getsockname()[1]


def test_a_users_params_file_overrides_what_a_nodes_own_file_sets(tmp_path):
    # The robot bring-up: the bank's own file says port /dev/ttyUSB0; the lab's file, given
    # last on the command line as with ros2 run, points it at the servo bus here.
    with Mx28BusEmulator(ids=[1, 2, 3, 4], protocol=2.0) as bus:
        lab = tmp_path / 'lab.yaml'
        lab.write_text(
            'actuator_bank:\n  ros__parameters:\n'
            f'    port: {bus.path}\n    latency_timer_ms: 16.0\n    bus_watchdog: 0.0\n'
            'phasespace_bridge:\n  ros__parameters:\n'
            f'    udp: {{port: {free_udp_port()}}}\n', encoding='utf-8')
        with Probe() as probe:
            diagnostics = probe.subscribe('/diagnostics', DiagnosticArray, 50)
            # on the robot the maneuver runs only recorded
            with NodeProcess('composed', ['--use-mock-hardware', 'false', '--duration', '600',
                                          '--record', str(tmp_path / 'bag'),
                                          '--ros-args', '--params-file', str(lab)],
                             log_dir=tmp_path) as composed:
                bus_status = wait_for(lambda: bank_bus_status(diagnostics, bus.path)
                                      or composed.returncode is not None, 60.0,
                                      'the bank to report its bus on the port of the lab file')
                assert bus_status is not True, composed.output()
                assert bus_status['connected'] == 'true', bus_status
                composed.send_signal(signal.SIGTERM)
                assert composed.wait(30.0) == 0, composed.output()
    assert 'on /dev/ttyUSB0' not in composed.output()
    assert 'Traceback' not in composed.output()


def bank_bus_status(diagnostics: list, port: str) -> dict | None:
    """Return the values of the bank's bus status once it reports ``port`` configured."""
    for msg in reversed(diagnostics):
        for status in msg.status:
            values = {kv.key: kv.value for kv in status.values}
            if status.name == 'actuator_bank: bus' and status.hardware_id == port \
                    and 'connected' in values:
                return values
    return None


def test_every_option_composed_adds_has_help_text(capsys):
    with pytest.raises(SystemExit) as status:
        composed_main(['--help'])
    assert status.value.code == 0
    shown = capsys.readouterr().out
    bringup = argparse.ArgumentParser()
    add_arguments(bringup)  # the bring-up's choices: their help text is the launcher's
    shared = {action.dest for action in bringup._actions}
    own = [action for action in composed_parser()._actions
           if action.option_strings and action.dest not in shared]
    assert {action.dest for action in own} >= {'executor', 'threads'}
    for action in own:
        assert action.help, action.dest
        assert action.option_strings[-1] in shown
