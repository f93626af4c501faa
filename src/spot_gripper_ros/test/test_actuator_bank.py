"""The actuator_bank node end to end against the MX-28 bus emulator.

The node runs in-process in a private context (its lifecycle driven through the
lifecycle_msgs services from a Probe), or as its own process for the signal test. The
emulator is the same pseudo-terminal bus the SDK would see on the robot.
"""

import math
import signal
import threading
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
import dynamixel_sdk as sdk
from lifecycle_msgs.msg import State, Transition
from lifecycle_msgs.srv import ChangeState, GetState
import numpy as np
import pytest
import rclpy
from rclpy.context import Context
from rclpy.lifecycle import TransitionCallbackReturn
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from spot_gripper.config import ConfigError, config_path, flatten, load_yaml, node_parameters
from spot_gripper.dynamixel.bank import PortLost
from spot_gripper.dynamixel.control_table import RAD_PER_TICK
from spot_gripper.dynamixel.emulator import Mx28BusEmulator
from spot_gripper.dynamixel.port import BusPort
from spot_gripper_ros.actuator_bank import ActuatorBankNode
from spot_gripper_ros.executors import make_executor
from spot_gripper_ros.messages import joint_state, to_seconds
from spot_gripper_ros.processes import NodeProcess, ros_arguments
from spot_gripper_ros.testing import Probe, wait_for

JOINTS = ('left_proximal', 'left_distal', 'right_proximal', 'right_distal')
TEST_SETTINGS = {
    'latency_timer_ms': 16.0,   # the SDK's own timeouts (34 ms): in-process replies jitter
    'autostart': False,
    'diagnostics_period': 0.1,
    'reconnect_period': 0.1,
    'bus_watchdog': 0.0,
    'update_rate': 100.0,
    'catch_up_rate': 5.0,       # fast catch-ups after activation, where they are not tested
    'preflight.markers': False,  # the bank alone on a bench: no markers, no controller
}


def robot_parameters(**overrides) -> dict:
    """Return the robot's parameter file with the test's overrides (port etc.)."""
    document = load_yaml(config_path('actuator_bank.yaml'))
    params = flatten(node_parameters(document, 'actuator_bank'))
    params.update(TEST_SETTINGS)
    params.update(overrides)
    return params


class RunningNode:
    """The node in its own context, spun by a background thread."""

    def __init__(self, params: dict) -> None:
        self.context = Context()
        rclpy.init(context=self.context)
        overrides = [Parameter(name, value=value) for name, value in params.items()]
        try:
            self.node = ActuatorBankNode(context=self.context, parameter_overrides=overrides)
        except BaseException:
            rclpy.shutdown(context=self.context)
            raise
        self.executor = make_executor(context=self.context)  # the suite's executor
        self.executor.add_node(self.node)
        self._running = True
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _spin(self) -> None:
        while self._running and self.context.ok():
            self.executor.spin_once(timeout_sec=0.05)

    def close(self) -> None:
        self._running = False
        self.thread.join(timeout=5.0)
        self.node.destroy_node()  # torque off while the context still works
        rclpy.shutdown(context=self.context)


@pytest.fixture
def bus():
    emulator = Mx28BusEmulator(ids=[1, 2, 3, 4], protocol=2.0)
    emulator.start()
    yield emulator
    emulator.stop()


@pytest.fixture
def probe():
    with Probe('actuator_bank_probe') as p:
        yield p


def start(bus, **overrides) -> RunningNode:
    return RunningNode(robot_parameters(port=bus.path, **overrides))


def change(probe, transition_id: int) -> bool:
    client = probe.node.create_client(ChangeState, '/actuator_bank/change_state')
    request = ChangeState.Request()
    request.transition = Transition(id=transition_id)
    return probe.call(client, request).success


def lifecycle_state(probe) -> int:
    client = probe.node.create_client(GetState, '/actuator_bank/get_state')
    return probe.call(client, GetState.Request()).current_state.id


def send_until(publisher, msg, predicate, timeout: float, what: str):
    """Publish ``msg`` every 50 ms until ``predicate()`` holds (the first may be lost)."""
    def sent_and_checked():
        if predicate():
            return True
        publisher.publish(msg)
        return wait_or_none(predicate, 0.05)
    return wait_for(sent_and_checked, timeout, what)


def wait_or_none(predicate, timeout: float):
    try:
        return wait_for(predicate, timeout, 'a short while')
    except TimeoutError:
        return None


def torques(bus) -> list[bool]:
    return [bus.servo(i).torque_enabled for i in bus.ids]


def servo_diagnostics(messages: list, joint: str) -> list[dict]:
    found = []
    for array in list(messages):
        for status in array.status:
            if status.name == f'actuator_bank: {joint}':
                found.append({'level': status.level, 'message': status.message,
                              **{kv.key: kv.value for kv in status.values}})
    return found


def test_the_servo_state_comes_at_state_rate_while_the_cycle_runs_faster(bus, probe):
    # cycles at 200 Hz, the state at 50 Hz
    node = start(bus, update_rate=200.0, state_rate=50.0, autostart=True)
    try:
        states = probe.subscribe('actuator_bank/state', JointState)
        wait_for(lambda: len(states) >= 150, 30.0, '150 servo states')
        reads = node.node.bank.state_reads
    finally:
        node.close()
    # stamped when published, after the cycle's bus read: a gap may be shorter than the
    # gate's, the rate over the run is not
    stamps = np.array([to_seconds(m.header.stamp) for m in states])
    assert (len(stamps) - 1) / (stamps[-1] - stamps[0]) < 60.0
    assert np.median(np.diff(stamps)) > 0.015
    assert reads > len(states)  # the state is read every cycle, published at its rate


@pytest.mark.parametrize('protocol', [2.0, 1.0], ids=['protocol2', 'protocol1'])
def test_lifecycle_configure_activate_command_state_deactivate(probe, protocol):
    bus = Mx28BusEmulator(ids=[1, 2, 3, 4], protocol=protocol)
    bus.start()
    node = start(bus, protocol_version=protocol)
    try:
        assert lifecycle_state(probe) == State.PRIMARY_STATE_UNCONFIGURED
        assert change(probe, Transition.TRANSITION_CONFIGURE)
        assert lifecycle_state(probe) == State.PRIMARY_STATE_INACTIVE
        assert torques(bus) == [False] * 4
        # configure applied the settings: return delay 0, limits = the command range
        servo = bus.servo(1)
        assert servo.register('return_delay_time') == 0
        low = 2048 - round(2.618 / RAD_PER_TICK)
        limit = 'min_position_limit' if protocol == 2.0 else 'cw_angle_limit'
        assert servo.register(limit) == low

        bus.servo(3).set_present_position(2300)
        assert change(probe, Transition.TRANSITION_ACTIVATE)
        assert lifecycle_state(probe) == State.PRIMARY_STATE_ACTIVE
        assert torques(bus) == [True] * 4
        assert bus.servo(3).goal_position == 2300  # seeded: no jump at torque on

        states = probe.subscribe('actuator_bank/state', JointState)
        commands = probe.publisher('actuator_bank/command', JointState, wait_subscribers=1)
        expected = 2048 + round(0.5 / RAD_PER_TICK)
        send_until(commands, joint_state(['left_proximal', 'right_distal'], [0.5, -0.25]),
                   lambda: bus.servo(1).goal_position == expected, 5.0, 'goal of servo 1')
        assert bus.servo(4).goal_position == 2048 + round(-0.25 / RAD_PER_TICK)
        assert bus.servo(3).goal_position == 2300  # not commanded: unchanged

        def reached():
            for msg in list(states)[-3:]:
                position = dict(zip(msg.name, msg.position, strict=True))
                if abs(position['left_proximal'] - 0.5) < 0.005:
                    return msg
            return None

        msg = wait_for(reached, 5.0, 'left_proximal state near 0.5 rad')
        assert list(msg.name) == list(JOINTS)
        assert len(msg.effort) == 4 and all(math.isfinite(e) for e in msg.effort)

        assert change(probe, Transition.TRANSITION_DEACTIVATE)
        assert torques(bus) == [False] * 4
        assert change(probe, Transition.TRANSITION_CLEANUP)
        assert lifecycle_state(probe) == State.PRIMARY_STATE_UNCONFIGURED
    finally:
        node.close()
        bus.stop()
    assert torques(bus) == [False] * 4


def test_configure_fails_cleanly_when_a_servo_is_missing(probe):
    with Mx28BusEmulator(ids=[1, 2, 3], protocol=2.0) as three:
        node = start(three)
        try:
            assert not change(probe, Transition.TRANSITION_CONFIGURE)
            assert lifecycle_state(probe) == State.PRIMARY_STATE_UNCONFIGURED
        finally:
            node.close()


def test_a_fault_mid_run_is_reported_and_recovered(bus, probe):
    diagnostics = probe.subscribe('/diagnostics', DiagnosticArray)
    node = start(bus, autostart=True)
    try:
        wait_for(lambda: all(torques(bus)), 5.0, 'autostart: torque on')
        bus.inject_fault(2, 'overload')
        wait_for(lambda: any(d['faults'] == '1' and d['recoveries'] == '1'
                             for d in servo_diagnostics(diagnostics, 'left_distal')),
                 5.0, 'left_distal fault and recovery in /diagnostics')
        assert bus.servo(2).reboots == 1
        wait_for(lambda: all(torques(bus)), 2.0, 'torque back on after the recovery')
        last = servo_diagnostics(diagnostics, 'left_distal')[-1]
        assert 'overload' in last['last_fault']
    finally:
        node.close()


def test_a_persistent_fault_leaves_the_servo_safe(bus, probe):
    diagnostics = probe.subscribe('/diagnostics', DiagnosticArray)
    node = start(bus, autostart=True, **{'recovery.action': 'torque_off'})
    try:
        wait_for(lambda: all(torques(bus)), 5.0, 'autostart: torque on')
        bus.inject_fault(3, 'overheating')
        found = wait_for(lambda: [d for d in servo_diagnostics(diagnostics, 'right_proximal')
                                  if d['state'] == 'given_up'], 5.0, 'right_proximal given up')
        assert found[-1]['level'] == DiagnosticStatus.ERROR
        assert 'overheating' in found[-1]['message']
        assert torques(bus) == [True, True, False, True]
        assert bus.servo(3).reboots == 0
    finally:
        node.close()


def test_command_watchdog_turns_torque_off_and_the_next_command_restores_it(bus, probe):
    node = start(bus, autostart=True, command_timeout=0.2, watchdog_action='torque_off')
    try:
        wait_for(lambda: all(torques(bus)), 5.0, 'autostart: torque on')
        commands = probe.publisher('actuator_bank/command', JointState, wait_subscribers=1)
        send_until(commands, joint_state(['left_proximal'], [0.1]),
                   lambda: bus.servo(1).goal_position != 2048, 5.0, 'first command')
        wait_for(lambda: not any(torques(bus)), 5.0, 'watchdog: torque off')
        expected = 2048 + round(0.2 / RAD_PER_TICK)
        send_until(commands, joint_state(['left_proximal'], [0.2]),
                   lambda: all(torques(bus)) and bus.servo(1).goal_position == expected,
                   5.0, 'torque on and the goal with the next command')
    finally:
        node.close()


def test_a_vanished_port_is_reconnected(tmp_path, probe):
    emulator = Mx28BusEmulator(ids=[1, 2, 3, 4], protocol=2.0, link=tmp_path / 'ttyMX28')
    emulator.start()
    diagnostics = probe.subscribe('/diagnostics', DiagnosticArray)
    node = start(emulator, autostart=True)
    try:
        wait_for(lambda: all(torques(emulator)), 5.0, 'autostart: torque on')
        emulator.disconnect()

        def bus_status(message: str, reconnects: str):
            for array in list(diagnostics)[-5:]:
                for status in array.status:
                    values = {kv.key: kv.value for kv in status.values}
                    if status.name == 'actuator_bank: bus' and message in status.message \
                            and values.get('reconnects') == reconnects:
                        return status
            return None

        wait_for(lambda: bus_status('port lost', '0'), 5.0, 'port lost in /diagnostics')
        emulator.reconnect()
        wait_for(lambda: bus_status('active', '1'), 10.0, 'bank active again')
        assert all(torques(emulator))
    finally:
        node.close()
        emulator.stop()


def test_run_time_parameters_are_validated(bus):
    node = start(bus)
    try:
        results = node.node.set_parameters([Parameter('command_timeout', value=2)])
        assert results[0].successful and node.node.watchdog.timeout_s == 2.0
        results = node.node.set_parameters([Parameter('command_timeout', value=-1.0)])
        assert not results[0].successful
        results = node.node.set_parameters([Parameter('watchdog_action', value='panic')])
        assert not results[0].successful and 'watchdog_action' in results[0].reason
        results = node.node.set_parameters([Parameter('port', value='/dev/null')])
        assert not results[0].successful  # structural: read-only
    finally:
        node.close()


def test_run_time_sets_apply_and_refusals_give_the_reason(bus):
    node = start(bus, command_timeout=0.5)
    try:
        results = node.node.set_parameters([Parameter('command_timeout', value=1)])
        assert results[0].successful
        assert node.node.get_parameter('command_timeout').value == 1.0
        assert node.node.watchdog.timeout_s == 1.0
        results = node.node.set_parameters([Parameter('command_timeout', value=-0.5)])
        assert not results[0].successful and 'command_timeout' in results[0].reason
        assert node.node.watchdog.timeout_s == 1.0  # unchanged
        results = node.node.set_parameters([Parameter('watchdog_action', value='torque_off')])
        assert results[0].successful
        assert node.node.get_parameter('watchdog_action').value == 'torque_off'
        results = node.node.set_parameters([Parameter('watchdog_action', value='panic')])
        assert not results[0].successful and 'hold' in results[0].reason  # the choices
        results = node.node.set_parameters([Parameter('state_rate', value=10.0)])
        assert not results[0].successful and 'read-only' in results[0].reason
    finally:
        node.close()


def test_parameters_are_described_with_their_range(bus):
    node = start(bus)
    try:
        rate, port, timeout, servo_id = node.node.describe_parameters(
            ['state_rate', 'port', 'command_timeout', 'left_distal.id'])
        assert rate.read_only and 'actuator_bank/state' in rate.description
        assert (rate.floating_point_range[0].from_value,
                rate.floating_point_range[0].to_value) == (0.0, 1000.0)
        assert port.read_only and 'serial device' in port.description
        assert not timeout.read_only
        assert (timeout.floating_point_range[0].from_value,
                timeout.floating_point_range[0].to_value) == (0.1, 10.0)
        assert (servo_id.integer_range[0].from_value,
                servo_id.integer_range[0].to_value) == (0, 252)
    finally:
        node.close()


@pytest.mark.parametrize('change, key', [
    ({'protocol_version': 1.0, 'bus_watchdog': 0.1}, 'bus_watchdog'),
    ({'protocol_version': 1.0, 'operating_mode': 'extended_position'}, 'operating_mode'),
    ({'state_rate': 2000.0}, 'state_rate'),
    ({'update_rate': 100}, None),  # a whole number is taken for a float
], ids=['protocol1-bus-watchdog', 'protocol1-mode', 'state-rate-range', 'integer-rate'])
def test_start_up_values_are_checked_as_a_whole(bus, change, key):
    params = robot_parameters(port=bus.path, **change)
    if key is None:
        RunningNode(params).close()
        return
    with pytest.raises(ConfigError, match=key):
        RunningNode(params)


def test_a_bad_parameter_fails_at_start_naming_the_key(bus):
    params = robot_parameters(port=bus.path)
    del params['left_distal.id']
    with pytest.raises(ConfigError, match='left_distal.id'):
        RunningNode(params)
    with pytest.raises(ConfigError, match='left_proximal.typo'):
        RunningNode({**robot_parameters(port=bus.path), 'left_proximal.typo': 1})


@pytest.mark.parametrize('signum', [signal.SIGINT, signal.SIGTERM], ids=['SIGINT', 'SIGTERM'])
def test_a_signal_leaves_torque_off(bus, tmp_path, signum):
    arguments = ros_arguments(params_files=[config_path('actuator_bank.yaml')],
                              parameters={**TEST_SETTINGS, 'port': bus.path, 'autostart': True})
    process = NodeProcess('actuator_bank', arguments, log_dir=tmp_path)
    process.start()
    try:
        wait_for(lambda: all(torques(bus)) or not process.running, 20.0, 'torque on')
        assert process.running, process.output()
        process.send_signal(signum)
        assert process.wait(10.0) == 0, process.output()
    finally:
        process.stop()
    assert torques(bus) == [False] * 4, process.output()
    assert 'torque off' in process.output()


def test_autostart_waits_for_a_port_that_appears_later(tmp_path, probe):
    link = tmp_path / 'ttyMX28'
    node = RunningNode(robot_parameters(port=str(link), autostart=True))
    emulator = Mx28BusEmulator(ids=[1, 2, 3, 4], protocol=2.0, link=link)
    try:
        wait_for(lambda: node.node._last_configure_error, 5.0, 'a failed configure attempt')
        assert 'cannot configure' in node.node._last_configure_error
        emulator.start()
        wait_for(lambda: all(torques(emulator)), 10.0, 'configured and active')
        assert lifecycle_state(probe) == State.PRIMARY_STATE_ACTIVE
    finally:
        node.close()
        emulator.stop()


def give_up_on_left_proximal(bus, diagnostics, recoveries: int = 3) -> None:
    """Overload id 1 until ``recoveries`` reboots are used and the policy gives up on it."""
    before = bus.servo(1).reboots
    for recovery in range(1, recoveries + 1):
        bus.inject_fault(1, 'overload')
        wait_for(lambda r=before + recovery: bus.servo(1).reboots == r
                 and bus.servo(1).torque_enabled, 5.0, f'recovery {recovery} of left_proximal')
    seen = len(diagnostics)
    bus.inject_fault(1, 'overload')
    wait_for(lambda: [d for d in servo_diagnostics(list(diagnostics)[seen:], 'left_proximal')
                      if d['state'] == 'given_up'], 5.0, 'left_proximal given up')
    assert torques(bus) == [False, True, True, True]


def given_up_reported(diagnostics) -> dict:
    """Return the latest left_proximal diagnostics, checking that it reports an ERROR."""
    last = servo_diagnostics(diagnostics, 'left_proximal')[-1]
    assert last['state'] == 'given_up' and last['level'] == DiagnosticStatus.ERROR, last
    return last


def test_a_given_up_servo_stays_off_when_the_port_returns(tmp_path, probe):
    emulator = Mx28BusEmulator(ids=[1, 2, 3, 4], protocol=2.0, link=tmp_path / 'ttyMX28')
    emulator.start()
    diagnostics = probe.subscribe('/diagnostics', DiagnosticArray)
    node = start(emulator, autostart=True)
    try:
        wait_for(lambda: all(torques(emulator)), 5.0, 'autostart: torque on')
        give_up_on_left_proximal(emulator, diagnostics)
        emulator.disconnect()
        wait_for(lambda: node.node.bank.port_losses == 1, 5.0, 'the port loss noticed')
        emulator.reconnect()
        wait_for(lambda: node.node.bank.reconnects == 1 and node.node.bank.connected, 10.0,
                 'the port back')
        count = len(diagnostics)
        wait_for(lambda: len(diagnostics) > count + 2, 5.0, 'diagnostics after the return')
        assert torques(emulator) == [False, True, True, True]
        assert emulator.servo(1).reboots == 3  # no fresh budget
        given_up_reported(diagnostics)
    finally:
        node.close()
        emulator.stop()


def test_a_given_up_servo_stays_off_when_commands_resume(bus, probe):
    diagnostics = probe.subscribe('/diagnostics', DiagnosticArray)
    node = start(bus, autostart=True, command_timeout=0.2, watchdog_action='torque_off')
    try:
        wait_for(lambda: all(torques(bus)), 5.0, 'autostart: torque on')
        give_up_on_left_proximal(bus, diagnostics)
        commands = probe.publisher('actuator_bank/command', JointState, wait_subscribers=1)
        goal = 2048 + round(0.1 / RAD_PER_TICK)
        send_until(commands, joint_state(['left_distal'], [0.1]),
                   lambda: bus.servo(2).goal_position == goal, 5.0, 'first command')
        wait_for(lambda: not any(torques(bus)), 5.0, 'watchdog: torque off')
        goal = 2048 + round(0.2 / RAD_PER_TICK)
        send_until(commands, joint_state(['left_proximal', 'left_distal'], [0.2, 0.2]),
                   lambda: torques(bus)[1:] == [True] * 3
                   and bus.servo(2).goal_position == goal, 5.0, 'torque on with the command')
        count = len(diagnostics)
        send_until(commands, joint_state(['left_proximal', 'left_distal'], [0.2, 0.2]),
                   lambda: len(diagnostics) > count + 2, 5.0, 'diagnostics while commanded')
        assert not bus.servo(1).torque_enabled
        assert bus.servo(1).reboots == 3
        given_up_reported(diagnostics)
    finally:
        node.close()


def test_an_operator_reset_or_reactivation_re_energises_a_given_up_servo(bus, probe):
    diagnostics = probe.subscribe('/diagnostics', DiagnosticArray)
    node = start(bus, autostart=True)
    try:
        wait_for(lambda: all(torques(bus)), 5.0, 'autostart: torque on')
        give_up_on_left_proximal(bus, diagnostics)
        assert 'left_proximal/reset' in given_up_reported(diagnostics)['message']
        reset = probe.node.create_client(Trigger, '/actuator_bank/left_distal/reset')
        answer = probe.call(reset, Trigger.Request())
        assert not answer.success and 'not given up' in answer.message
        reset = probe.node.create_client(Trigger, '/actuator_bank/left_proximal/reset')
        answer = probe.call(reset, Trigger.Request())
        assert answer.success, answer.message
        wait_for(lambda: all(torques(bus)), 5.0, 'left_proximal re-armed by the reset')
        # the reset's reboot is the first of a fresh budget of three; two more, then given up
        assert bus.servo(1).reboots == 4
        give_up_on_left_proximal(bus, diagnostics, recoveries=2)
        assert bus.servo(1).reboots == 6
        assert change(probe, Transition.TRANSITION_DEACTIVATE)
        assert change(probe, Transition.TRANSITION_ACTIVATE)
        wait_for(lambda: all(torques(bus)), 5.0, 're-armed by deactivate/activate')
    finally:
        node.close()


def test_a_killed_bank_leaves_servos_that_stop_by_themselves(bus, tmp_path, probe):
    """SIGKILL: no clean shutdown runs; the servos' Bus Watchdog must stop them."""
    robot = flatten(node_parameters(load_yaml(config_path('actuator_bank.yaml')),
                                    'actuator_bank'))
    assert robot['bus_watchdog'] > 0  # the robot's file arms it
    arguments = ros_arguments(params_files=[config_path('actuator_bank.yaml')], parameters={
        **TEST_SETTINGS, 'port': bus.path, 'autostart': True,
        'bus_watchdog': robot['bus_watchdog'], 'profile_velocity': 0.5})  # slow: in motion
    process = NodeProcess('actuator_bank', arguments, log_dir=tmp_path)
    process.start()
    try:
        wait_for(lambda: all(torques(bus)) or not process.running, 20.0, 'torque on')
        assert process.running, process.output()
        units = round(robot['bus_watchdog'] / 0.020)
        wait_for(lambda: [bus.servo(i).register('bus_watchdog') for i in bus.ids]
                 == [units] * 4, 5.0, 'every Bus Watchdog armed')
        commands = probe.publisher('actuator_bank/command', JointState, wait_subscribers=1)
        goal = 2048 + round(2.0 / RAD_PER_TICK)
        send_until(commands, joint_state(['left_proximal'], [2.0]),
                   lambda: bus.servo(1).goal_position == goal
                   and bus.servo(1).present_position > 2048 + 50, 5.0, 'servo 1 moving')
        trips = bus.servo(1).watchdog_trips
        killed_at = time.monotonic()
        process.send_signal(signal.SIGKILL)
        assert process.wait(10.0) == -signal.SIGKILL
        wait_for(lambda: all(bus.servo(i).register('bus_watchdog') == -1 for i in bus.ids),
                 5.0, 'every Bus Watchdog tripped')
    finally:
        process.stop()
    assert bus.servo(1).watchdog_trips == trips + 1
    print(f'servo 1 stopped {bus.servo(1).watchdog_tripped_at - killed_at:.3f} s after SIGKILL '
          f'(Bus Watchdog {robot["bus_watchdog"]} s)')
    servo = bus.servo(1)
    stopped_at = servo.present_position
    assert stopped_at < goal - 100  # stopped on its way, not at the last goal
    assert servo.register('present_velocity') == 0 and servo.register('moving') == 0
    assert torques(bus) == [True] * 4  # torque on but stopped: the servos hold where they are
    # the last goal is no longer followed, and a new one is refused until the watchdog is 0
    assert servo.goal_position != goal
    port = BusPort(bus.path, latency_timer_ms=16.0)
    assert port.setBaudRate(1_000_000)
    try:
        handler = sdk.PacketHandler(2.0)
        result, error = handler.write4ByteTxRx(port, 1, 116, goal)
        assert result == sdk.COMM_SUCCESS and error & 0x7F == 4  # data range error
        assert servo.present_position == pytest.approx(stopped_at, abs=1.0)
        assert handler.write1ByteTxRx(port, 1, 98, 0) == (sdk.COMM_SUCCESS, 0)
        assert handler.write4ByteTxRx(port, 1, 116, goal) == (sdk.COMM_SUCCESS, 0)
    finally:
        port.close()


def test_a_bus_watchdog_shorter_than_three_cycles_is_refused(bus):
    with pytest.raises(ConfigError, match='bus_watchdog = 0.04 s .* shorter than 3 cycles'):
        RunningNode(robot_parameters(port=bus.path, bus_watchdog=0.04, update_rate=50.0))


@pytest.mark.parametrize('protocol, period, expected', [
    (2.0, 0.1, '0.10 s: the servos stop if the bus goes silent'),
    (2.0, 0.0, 'off'),
    (1.0, 0.0, 'none: Protocol 1.0 (legacy firmware) has no Bus Watchdog'),
], ids=['armed', 'off', 'protocol1'])
def test_diagnostics_say_whether_the_servos_stop_on_a_silent_bus(probe, protocol, period,
                                                                 expected):
    diagnostics = probe.subscribe('/diagnostics', DiagnosticArray)
    with Mx28BusEmulator(protocol=protocol) as emulator:
        node = start(emulator, protocol_version=protocol, bus_watchdog=period, autostart=True)
        try:
            def bus_watchdog():
                for array in list(diagnostics):
                    for status in array.status:
                        if status.name == 'actuator_bank: bus':
                            return {kv.key: kv.value for kv in status.values}['bus_watchdog']
                return None
            assert wait_for(bus_watchdog, 5.0, 'the bus status').startswith(expected)
            if protocol == 2.0:
                wait_for(lambda: all(torques(emulator)), 5.0, 'torque on')
                assert emulator.servo(2).register('bus_watchdog') == round(period / 0.020)
        finally:
            node.close()


def bus_status(diagnostics: list) -> dict | None:
    """Return the latest bank status of /diagnostics (level, message and values)."""
    for array in reversed(list(diagnostics)):
        for status in array.status:
            if status.name == 'actuator_bank: bus':
                return {'level': status.level, 'message': status.message,
                        **{kv.key: kv.value for kv in status.values}}
    return None


def test_a_second_commander_makes_the_bank_hold_until_it_is_gone(bus, probe, tmp_path):
    diagnostics = probe.subscribe('/diagnostics', DiagnosticArray)
    node = start(bus, autostart=True)
    try:
        wait_for(lambda: all(torques(bus)), 5.0, 'autostart: torque on')
        commander = probe.publisher('actuator_bank/command', JointState, wait_subscribers=1)
        first = 2048 + round(0.3 / RAD_PER_TICK)
        send_until(commander, joint_state(['left_proximal'], [0.3]),
                   lambda: abs(bus.servo(1).present_position - first) < 1.0, 5.0,
                   'one commander drives servo 1')
        wait_for(lambda: (bus_status(diagnostics) or {}).get('command_publishers') == '1',
                 5.0, 'one commander in /diagnostics')
        # a second commander: another controller, started as its own process
        intruder = NodeProcess('joint_controller', ros_arguments(
            params_files=[config_path('controllers/pid.yaml')]), log_dir=tmp_path).start()
        try:
            status = wait_for(lambda: (s := bus_status(diagnostics)) and
                              s['command_publishers'] == '2' and s, 20.0,
                              'two commanders in /diagnostics')
            assert status['level'] == DiagnosticStatus.ERROR
            assert 'holding position' in status['message']
            held = bus.servo(1).goal_position
            assert abs(held - first) <= 1  # held where it was
            refused = int(status['commands_refused_second_commander'])
            send_until(commander, joint_state(['left_proximal'], [0.6]),
                       lambda: int((bus_status(diagnostics) or {}).get(
                           'commands_refused_second_commander', 0)) >= refused + 5,
                       10.0, 'commands refused while two commanders are matched')
            assert bus.servo(1).goal_position == held
            assert all(torques(bus))
        finally:
            intruder.stop()
        wait_for(lambda: (s := bus_status(diagnostics)) and s['command_publishers'] == '1'
                 and s['level'] != DiagnosticStatus.ERROR, 20.0, 'one commander again')
        second = 2048 + round(0.6 / RAD_PER_TICK)
        send_until(commander, joint_state(['left_proximal'], [0.6]),
                   lambda: bus.servo(1).goal_position == second, 5.0, 'commands resume')
    finally:
        node.close()


@pytest.mark.parametrize('case', ['deactivated', 'activation failed'])
def test_a_bank_that_is_not_active_never_turns_torque_on_when_its_port_returns(tmp_path, probe,
                                                                              case):
    """The port goes; a deactivate is answered, an activation refused; the port comes back."""
    emulator = Mx28BusEmulator(ids=[1, 2, 3, 4], protocol=2.0, link=tmp_path / 'ttyMX28')
    emulator.start()
    node = start(emulator)
    try:
        assert change(probe, Transition.TRANSITION_CONFIGURE)
        if case == 'deactivated':
            assert change(probe, Transition.TRANSITION_ACTIVATE)
            assert all(torques(emulator))
        emulator.disconnect()
        wait_for(lambda: node.node.bank.port_losses == 1, 5.0, 'the port loss noticed')
        if case == 'deactivated':
            assert change(probe, Transition.TRANSITION_DEACTIVATE)  # a deactivate stays one
            # the servos it could not reach keep their torque: the bank stays to see to them
            assert not change(probe, Transition.TRANSITION_CLEANUP)
        else:
            assert not change(probe, Transition.TRANSITION_ACTIVATE)
        assert lifecycle_state(probe) == State.PRIMARY_STATE_INACTIVE
        emulator.reconnect()
        wait_for(lambda: node.node.bank.reconnects == 1 and node.node.bank.connected, 10.0,
                 'the port back')
        reads = node.node.bank.state_reads
        seen_on = []
        wait_for(lambda: seen_on.append(any(torques(emulator))) or
                 node.node.bank.state_reads > reads + 50, 10.0, '50 cycles after the return')
        assert not any(seen_on), f'torque on in {sum(seen_on)} of {len(seen_on)} samples'
        assert lifecycle_state(probe) == State.PRIMARY_STATE_INACTIVE
        assert change(probe, Transition.TRANSITION_CLEANUP)
    finally:
        node.close()
        emulator.stop()


def reset(probe, joint: str) -> Trigger.Response:
    client = probe.node.create_client(Trigger, f'/actuator_bank/{joint}/reset')
    return probe.call(client, Trigger.Request())


@pytest.mark.parametrize('protocol', [2.0, 1.0], ids=['protocol2', 'protocol1'])
def test_a_reset_of_a_servo_still_too_hot_is_refused_until_it_has_cooled(probe, protocol):
    with Mx28BusEmulator(protocol=protocol) as bus:
        node = start(bus, protocol_version=protocol, autostart=True,
                     **{'recovery.action': 'torque_off'})
        try:
            wait_for(lambda: all(torques(bus)), 5.0, 'autostart: torque on')
            bus.inject_fault(1, 'overheating')  # it stays over its limit for about 11 s
            servo = node.node.bank.servos[0]
            wait_for(lambda: servo.state == 'given_up', 5.0, 'left_proximal given up')
            reboots = bus.servo(1).reboots
            for _ in range(3):
                answer = reset(probe, 'left_proximal')
                assert not answer.success, answer.message
                assert 'still faulted: temperature' in answer.message, answer.message
                assert 'wait until it has cooled below 80 degC' in answer.message
            reads = node.node.bank.state_reads
            wait_for(lambda: node.node.bank.state_reads > reads + 20, 5.0, '20 cycles')
            assert servo.state == 'given_up' and not bus.servo(1).torque_enabled
            assert bus.servo(1).reboots == reboots  # refused: nothing rebooted it
            bus.clear_fault(1, 'overheating')  # cooled down
            answer = reset(probe, 'left_proximal')
            assert answer.success, answer.message
            wait_for(lambda: all(torques(bus)) and servo.state == 'ok', 5.0, 're-armed')
        finally:
            node.close()


def test_run_time_sets_are_bounded_to_what_the_bank_can_live_with(bus, probe):
    node = start(bus)
    try:
        for name, value, bound in [('command_timeout', 1e308, '10'),
                                   ('command_timeout', 0.0, '0.1'),
                                   ('catch_up_rate', 0.0, '0.05'),
                                   ('catch_up_rate', 1e308, '5')]:
            result = node.node.set_parameters([Parameter(name, value=value)])[0]
            assert not result.successful, (name, value)  # the range, in rclpy's words
            assert name in result.reason and bound in result.reason, result.reason
        assert node.node.watchdog.timeout_s == 0.5
        assert node.node.set_parameters([Parameter('catch_up_rate', value=2.5)])[0].successful
        assert change(probe, Transition.TRANSITION_CONFIGURE)  # a bank built after the set
        assert node.node.bank.catch_up_rate_rad_s == 2.5
    finally:
        node.close()


def test_an_autostart_whose_activation_lost_the_port_reconnects_then_activates(tmp_path):
    """The port goes between the autostart's configure and its activation (a USB glitch).

    The node is not spun: the test runs its cycle, so the order of events is the test's.
    """
    emulator = Mx28BusEmulator(ids=[1, 2, 3, 4], protocol=2.0, link=tmp_path / 'ttyMX28')
    emulator.start()
    context = Context()
    rclpy.init(context=context)
    try:
        node = ActuatorBankNode(context=context, parameter_overrides=[
            Parameter(name, value=value) for name, value in
            robot_parameters(port=emulator.path, autostart=True).items()])
        assert node.trigger_configure() == TransitionCallbackReturn.SUCCESS
        emulator.disconnect()
        with pytest.raises(PortLost):  # the cycle's read finds the port gone
            node.bank.read_state(time.monotonic())
        emulator.reconnect()

        def cycled_until_active():
            node._cycle()
            return node.active
        wait_for(cycled_until_active, 10.0, 'reconnected, then activated by the autostart')
        assert node.bank.reconnects == 1 and all(torques(emulator))
        node.destroy_node()
    finally:
        rclpy.shutdown(context=context)
        emulator.stop()
    assert not any(torques(emulator))
