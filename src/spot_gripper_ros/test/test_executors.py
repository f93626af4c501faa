"""Every node of the suite on the events executor: timers, topics, services, lifecycle, shutdown.

The nodes under test are built exactly as the composed suite builds them (its
:func:`~spot_gripper_ros.composed.build_node` with the bring-up's parameter files), in a
private context spun by :func:`~spot_gripper_ros.executors.spin_until_shutdown` on a thread;
a :class:`~spot_gripper_ros.testing.Probe` in its own context (the default executor) talks to
them over DDS, as another process would.
"""

import math
import signal
import socket
import subprocess
import sys
import textwrap
import threading

from diagnostic_msgs.msg import DiagnosticArray
from lifecycle_msgs.msg import State, Transition
from lifecycle_msgs.srv import ChangeState, GetState
import pytest
import rclpy
from rclpy.context import Context
from rclpy.node import Node
from rclpy.parameter import Parameter, parameter_value_to_python
from rclpy.parameter_client import AsyncParameterClient
from rclpy.qos import QoSProfile, QoSReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState, PointCloud2
from std_msgs.msg import String
from std_srvs.srv import SetBool

from spot_gripper.config import config_path, flatten, load_yaml, node_parameters
from spot_gripper.dynamixel.emulator import Mx28BusEmulator
from spot_gripper_ros.actuator_bank import ActuatorBankNode
from spot_gripper_ros.bringup import bringup_nodes
from spot_gripper_ros.composed import build_node
from spot_gripper_ros.executors import (
    EXECUTOR_ENVIRONMENT,
    EventsExecutor,
    executor_kind,
    make_executor,
    spin_until_shutdown,
)
from spot_gripper_ros.testing import Probe, wait_for

QOS = QoSProfile(depth=200, reliability=QoSReliabilityPolicy.BEST_EFFORT)


class Host:
    """Nodes in a private context on an executor of ``kind``, spun by a background thread.

    ``close()`` shuts the executor down, destroys the nodes (hardware owners last, while the
    context still works) and then the context.
    """

    def __init__(self, kind: str = 'events') -> None:
        self.context = Context()
        rclpy.init(context=self.context)
        self.executor = make_executor(kind, self.context)
        self.nodes: list[Node] = []
        self.spin_error: BaseException | None = None
        self.thread = threading.Thread(target=self._spin, daemon=True)

    def add(self, node: Node) -> Node:
        self.nodes.append(node)
        self.executor.add_node(node)
        return node

    def start(self) -> 'Host':
        self.thread.start()
        return self

    def _spin(self) -> None:
        try:
            spin_until_shutdown(self.executor)
        except BaseException as error:  # noqa: BLE001 - the test reports it
            self.spin_error = error

    def close(self) -> None:
        self.executor.shutdown(timeout_sec=10.0)
        if self.thread.ident is not None:
            self.thread.join(timeout=10.0)
        for node in reversed(self.nodes):
            node.destroy_node()
        self.context.try_shutdown()
        assert not self.thread.is_alive(), 'the spin did not end at shutdown'
        assert self.spin_error is None, repr(self.spin_error)


@pytest.fixture
def probe():
    with Probe('executors_probe') as p:
        yield p


def statuses(arrays: list, prefix: str) -> list:
    """Return the diagnostic statuses whose name starts with ``prefix``."""
    return [s for a in list(arrays) for s in a.status if s.name.startswith(prefix)]


def get_parameter(probe: Probe, node: str, name: str):
    client = AsyncParameterClient(probe.node, node)
    wait_for(lambda: client.wait_for_services(timeout_sec=0.1), 15.0, f'{node} parameters')
    future = client.get_parameters([name])
    wait_for(future.done, 10.0, f'{node} get_parameters')
    return parameter_value_to_python(future.result().values[0])


def set_parameter(probe: Probe, node: str, name: str, value) -> bool:
    client = AsyncParameterClient(probe.node, node)
    wait_for(lambda: client.wait_for_services(timeout_sec=0.1), 15.0, f'{node} parameters')
    future = client.set_parameters([Parameter(name, value=value)])
    wait_for(future.done, 10.0, f'{node} set_parameters')
    return future.result().results[0].successful


# --- the executor itself ------------------------------------------------------------------


@pytest.mark.parametrize('kind', ['events', 'single'])
def test_spin_runs_timers_subscriptions_and_services_and_ends_at_shutdown(probe, kind):
    host = Host(kind)
    node = host.add(Node('executor_subject', context=host.context))
    ticks, heard = [], []
    node.create_timer(0.01, lambda: ticks.append(1))
    echo = node.create_publisher(String, 'echoed', 10)

    def on_text(msg: String) -> None:
        heard.append(msg.data)
        echo.publish(String(data=msg.data.upper()))

    node.create_subscription(String, 'said', on_text, 10)

    def on_enable(request, response):
        response.success = request.data
        response.message = 'enabled' if request.data else 'disabled'
        return response

    node.create_service(SetBool, 'subject/enable', on_enable)
    host.start()
    try:
        wait_for(lambda: len(ticks) >= 20, 15.0, 'twenty timer ticks')
        echoed = probe.subscribe('echoed', String)
        said = probe.publisher('said', String, wait_subscribers=1)
        probe.wait_publishers('echoed')
        wait_for(lambda: said.publish(String(data='hello')) or echoed, 15.0, 'the echo')
        assert echoed[0].data == 'HELLO'
        response = probe.call(probe.node.create_client(SetBool, 'subject/enable'),
                              SetBool.Request(data=True))
        assert response.success and response.message == 'enabled'
        # the context's shutdown (what Ctrl-C, SIGTERM and the maneuver's end do) ends the spin
        host.context.try_shutdown()
        host.thread.join(timeout=10.0)
        assert not host.thread.is_alive()
    finally:
        host.close()


def test_executor_kind_is_the_callers_else_the_environments_else_events(monkeypatch):
    monkeypatch.delenv(EXECUTOR_ENVIRONMENT, raising=False)
    assert executor_kind() == 'events'
    monkeypatch.setenv(EXECUTOR_ENVIRONMENT, 'single')
    assert executor_kind() == 'single'
    assert executor_kind('events') == 'events'
    monkeypatch.setenv(EXECUTOR_ENVIRONMENT, 'fast')
    with pytest.raises(ValueError, match=r'\$SPOT_GRIPPER_EXECUTOR must be one of events, '
                                         r"single, got 'fast'"):
        make_executor()
    with pytest.raises(ValueError, match="executor kind must be one of events, single"):
        make_executor('multi')


def test_a_node_with_a_guard_condition_is_refused_naming_it():
    context = Context()
    rclpy.init(context=context)
    try:
        executor = EventsExecutor(context=context)
        node = Node('guarded', context=context)
        node.create_guard_condition(lambda: None)
        with pytest.raises(ValueError, match="node 'guarded' has guard conditions"):
            executor.add_node(node)
        executor.shutdown(timeout_sec=5.0)
        node.destroy_node()
    finally:
        context.try_shutdown()


def test_ctrl_c_and_sigterm_end_the_spin_and_destroy_the_node(tmp_path):
    script = tmp_path / 'node.py'
    script.write_text(textwrap.dedent('''
        import rclpy
        from rclpy.node import Node
        from spot_gripper_ros.executors import make_executor, spin_until_shutdown
        rclpy.init()
        node = Node('signalled')
        ticks = []
        def tick():
            if not ticks:
                print('spinning', flush=True)
            ticks.append(1)
        node.create_timer(0.01, tick)
        executor = make_executor('events')
        executor.add_node(node)
        spin_until_shutdown(executor)
        executor.shutdown(timeout_sec=5.0)
        node.destroy_node()
        rclpy.try_shutdown()
        print('destroyed', flush=True)
    '''))
    for sent in (signal.SIGINT, signal.SIGTERM):
        process = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE,
                                   stderr=subprocess.STDOUT, text=True)
        try:
            assert process.stdout.readline().strip() == 'spinning'
            process.send_signal(sent)
            output, _ = process.communicate(timeout=30.0)
        finally:
            process.kill()
        assert process.returncode == 0, (sent, output)
        # A signal that lands inside a callback interrupts it (rclpy's handler raises
        # KeyboardInterrupt there, and the events executor logs it); the spin still ends and
        # the node is still destroyed, last.
        assert output.strip().splitlines()[-1] == 'destroyed', (sent, output)
        assert 'Traceback' not in output, (sent, output)


# --- the nodes of the suite on the events executor ---------------------------------------


def test_the_suite_on_the_mock_answers_its_topics_timers_and_services(probe, tmp_path):
    bag = tmp_path / 'bag'
    specs = bringup_nodes('pid', time_mode='real', duration_s=3600.0, record=str(bag))
    diagnostics = probe.subscribe('/diagnostics', DiagnosticArray, 100)
    markers = probe.subscribe('phasespace/markers', PointCloud2, QOS)
    states = probe.subscribe('joint_states', JointState, QOS)
    commands = probe.subscribe('actuator_bank/command', JointState, QOS)
    references = probe.subscribe('gripper/reference', JointState, QOS)
    host = Host('events')
    try:
        for spec in specs:
            host.add(build_node(spec, host.context))
        host.start()
        # subscriptions and timers: the loop closes, each node's diagnostics timer reports
        wait_for(lambda: markers and states and commands and references, 60.0,
                 'markers, joint states, commands and references')
        for prefix in ('mock_hardware', 'joint_estimator', 'joint_controller'):
            wait_for(lambda p=prefix: statuses(diagnostics, p), 30.0, f'{prefix} diagnostics')
        # every node answers its parameter services (what `ros2 param` uses)
        for spec in specs:
            assert get_parameter(probe, spec.executable, 'use_sim_time') is False
        assert set_parameter(probe, 'joint_controller', 'left_proximal.pid.kp', 0.6)
        assert get_parameter(probe, 'joint_controller', 'left_proximal.pid.kp') == 0.6
        assert not set_parameter(probe, 'joint_controller', 'left_proximal.type', 'fuzzy')
        # the controller's enable service (the maneuver's client uses it too)
        enable = probe.node.create_client(SetBool, '/joint_controller/enable')
        assert probe.call(enable, SetBool.Request(data=False)).success
        assert probe.call(enable, SetBool.Request(data=True)).success
    finally:
        host.close()
    assert any(bag.iterdir()), 'the recorder wrote nothing'


def test_the_suite_in_lockstep_completes_the_maneuver_and_the_spin_ends(probe, tmp_path):
    # sim time: the ROS-time timers follow /clock through clock jumps; the maneuver's end shuts
    # the context down, which ends the spin as in the composed executable
    specs = bringup_nodes('l1', time_mode='lockstep', duration_s=4.0)
    specs[0].parameters['lockstep.marker_subscribers'] = 2
    specs[-1].parameters['start_s'] = 1.0  # the controller ON (the enable service) at 1 s
    clock = probe.subscribe('/clock', Clock, QOS)
    states = probe.subscribe('joint_states', JointState, QOS)
    commands = probe.subscribe('actuator_bank/command', JointState, QOS)
    probe.subscribe('phasespace/markers', PointCloud2, QOS)
    host = Host('events')
    try:
        nodes = [host.add(build_node(spec, host.context)) for spec in specs]
        host.start()
        host.thread.join(timeout=120.0)
        assert not host.thread.is_alive(), 'the maneuver did not end the spin'
        assert nodes[-1].done
    finally:
        host.close()
    wait_for(lambda: clock and clock[-1].clock.sec >= 3, 10.0, 'the clock to the end')
    answered = [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in commands]
    measured = {m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in states}
    assert len(answered) == len(set(answered)), 'a measurement answered twice'
    assert len(measured) > 100 and set(answered) <= measured


def bank_parameters(port: str, autostart: bool) -> list[Parameter]:
    document = load_yaml(config_path('actuator_bank.yaml'))
    params = flatten(node_parameters(document, 'actuator_bank'))
    params.update({'port': port, 'latency_timer_ms': 16.0, 'autostart': autostart,
                   'diagnostics_period': 0.1, 'bus_watchdog': 0.0, 'update_rate': 100.0,
                   'preflight.markers': False})  # a bench: no markers, no controller
    return [Parameter(name, value=value) for name, value in params.items()]


def test_the_actuator_bank_lifecycle_on_the_events_executor(probe):
    bus = Mx28BusEmulator(ids=[1, 2, 3, 4], protocol=2.0)
    bus.start()
    host = Host('events')
    try:
        host.add(ActuatorBankNode(context=host.context,
                                  parameter_overrides=bank_parameters(bus.path, False)))
        host.start()
        change = probe.node.create_client(ChangeState, '/actuator_bank/change_state')
        get = probe.node.create_client(GetState, '/actuator_bank/get_state')

        def transition(transition_id: int) -> bool:
            request = ChangeState.Request(transition=Transition(id=transition_id))
            return probe.call(change, request).success

        def state() -> int:
            return probe.call(get, GetState.Request()).current_state.id

        servo_states = probe.subscribe('actuator_bank/state', JointState, QOS)
        assert state() == State.PRIMARY_STATE_UNCONFIGURED
        assert transition(Transition.TRANSITION_CONFIGURE)
        assert state() == State.PRIMARY_STATE_INACTIVE
        assert not any(bus.servo(i).torque_enabled for i in bus.ids)
        assert transition(Transition.TRANSITION_ACTIVATE)
        assert state() == State.PRIMARY_STATE_ACTIVE
        # torque goes out in one sync write, which the servos do not answer: the emulated bus
        # takes it on its own thread
        wait_for(lambda: all(bus.servo(i).torque_enabled for i in bus.ids), 5.0, 'torque on')
        # the cycle timer (steady clock) reads the servos
        state_msg = wait_for(lambda: servo_states and servo_states[-1], 15.0, 'servo state')
        assert not any(math.isnan(p) for p in state_msg.position)
        assert transition(Transition.TRANSITION_DEACTIVATE)
        assert state() == State.PRIMARY_STATE_INACTIVE
        wait_for(lambda: not any(bus.servo(i).torque_enabled for i in bus.ids), 5.0,
                 'torque off')
    finally:
        host.close()
        bus.stop()


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as udp:
        udp.bind(('127.0.0.1', 0))
        return udp.getsockname()[1]


def test_the_bridge_and_the_bank_in_devices_mode_on_the_events_executor(probe, tmp_path):
    specs = bringup_nodes('pid', time_mode='real', duration_s=3600.0, mock_mode='devices',
                          devices_link=str(tmp_path / 'mx28'), devices_udp_port=free_udp_port())
    diagnostics = probe.subscribe('/diagnostics', DiagnosticArray, 100)
    markers = probe.subscribe('phasespace/markers', PointCloud2, QOS)
    servo_states = probe.subscribe('actuator_bank/state', JointState, QOS)
    commands = probe.subscribe('actuator_bank/command', JointState, QOS)
    host = Host('events')
    try:
        for spec in specs:
            host.add(build_node(spec, host.context))
        host.start()
        wait_for(lambda: markers and servo_states and commands, 60.0,
                 'markers from the bridge, servo state from the bank, commands')
        for prefix in ('phasespace_bridge', 'actuator_bank'):
            wait_for(lambda p=prefix: statuses(diagnostics, p), 30.0, f'{prefix} diagnostics')
        get = probe.node.create_client(GetState, '/actuator_bank/get_state')
        assert probe.call(get, GetState.Request()).current_state.id == \
            State.PRIMARY_STATE_ACTIVE  # autostart: configure and activate on the executor
        assert get_parameter(probe, 'phasespace_bridge', 'source') == 'udp'
    finally:
        host.close()
