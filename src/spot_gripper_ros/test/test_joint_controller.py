"""The joint_controller node in-process: measurements in, one command per measurement out."""

import math
import re

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
import numpy as np
import pytest
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import SetBool, Trigger

from spot_gripper.config import config_path, flatten, load_yaml, node_parameters
from spot_gripper_ros.joint_controller import JointController
from spot_gripper_ros.messages import joint_positions, joint_state, to_seconds, to_stamp
from spot_gripper_ros.processes import NodeProcess, ros_arguments
from spot_gripper_ros.testing import Probe, wait_for

TIMEOUT = 15.0
DT = 0.02
JOINT = 'left_proximal'


def file_parameters(kind: str) -> list[Parameter]:
    """Return the parameters of config/controllers/<kind>.yaml as --params-file gives them."""
    params = node_parameters(load_yaml(config_path(f'controllers/{kind}.yaml')),
                             'joint_controller')
    return [Parameter(name, value=value) for name, value in flatten(params).items()]


class Rig:
    """The controller node and a probe sharing one private context and executor."""

    def __init__(self, kind: str = 'pid', extra=()):
        self.probe = Probe('controller_test_probe')
        try:
            self.node = self.probe.host(
                JointController, parameter_overrides=file_parameters(kind) + list(extra))
        except BaseException:
            self.probe.close()
            raise
        self.commands = self.probe.subscribe('actuator_bank/command', JointState)
        self.diagnostics = self.probe.subscribe('/diagnostics', DiagnosticArray)
        self.measurements = self.probe.publisher('joint_states', JointState,
                                                 qos_profile_sensor_data, wait_subscribers=1)
        self.references = self.probe.publisher('gripper/reference', JointState,
                                               qos_profile_sensor_data, wait_subscribers=1)
        wait_for(lambda: self.node.count_subscribers('actuator_bank/command') >= 1, TIMEOUT,
                 'the probe to subscribe to the commands')
        self.parameters = AsyncParameterClient(self.probe.node, 'joint_controller')
        self.t = 100.0

    def reference(self, value: float) -> None:
        """Publish a reference and wait until the node has it."""
        self.references.publish(joint_state([JOINT], [value]))
        wait_for(lambda: self.node._references.get(JOINT) == value, TIMEOUT,
                 'the reference to arrive')

    def measure(self, value: float, dt: float = DT) -> float:
        """Publish one measurement (stamp advanced by ``dt``); return the command answering it."""
        msg = self.answer(value, dt)
        assert list(msg.name) == [JOINT]
        return joint_positions(msg)[JOINT]

    def answer(self, value: float, dt: float = DT) -> JointState:
        """Publish one measurement (stamp advanced by ``dt``); return the command message."""
        self.t += dt
        stamp = self.t
        self.measurements.publish(joint_state([JOINT], [value], stamp=to_stamp(stamp)))

        def answer():
            for msg in list(self.commands):
                if abs(to_seconds(msg.header.stamp) - stamp) < 1e-9:
                    return msg
            return None
        return wait_for(answer, TIMEOUT, f'the command stamped {stamp}')

    def servo(self, value: float) -> None:
        """Publish the servo's position on actuator_bank/state; wait until the node has it.

        Stamped with the last measurement's time, as the bank stamps its read.
        """
        if not hasattr(self, '_servo'):
            self._servo = self.probe.publisher('actuator_bank/state', JointState,
                                               qos_profile_sensor_data, wait_subscribers=1)
        self.node._holding.pop(JOINT, None)
        self._servo.publish(joint_state([JOINT], [value], stamp=to_stamp(self.t)))
        wait_for(lambda: self.node._holding.get(JOINT) == value, TIMEOUT, 'the servo state')

    def status(self, predicate, what: str) -> DiagnosticStatus:
        """Wait for a diagnostic status of the joint that ``predicate(status, values)`` takes."""
        def found():
            for array in reversed(list(self.diagnostics)):
                for status in array.status:
                    values = {kv.key: kv.value for kv in status.values}
                    if status.hardware_id == JOINT and predicate(status, values):
                        return status
            return None
        return wait_for(found, TIMEOUT, what)

    def set(self, **values):
        """Set parameters through the parameter service, as ``ros2 param set`` does."""
        wait_for(lambda: self.parameters.services_are_ready(), TIMEOUT, 'parameter services')
        params = [Parameter(name.replace('__', '.'), value=value)
                  for name, value in values.items()]
        future = self.parameters.set_parameters(params)
        wait_for(future.done, TIMEOUT, 'set_parameters')
        return future.result().results

    def close(self):
        self.probe.close()


@pytest.fixture
def rig():
    r = Rig('pid', [Parameter('diagnostics_period', value=0.1)])
    yield r
    r.close()


def test_one_command_per_measurement_with_the_measurements_stamp(rig):
    rig.reference(-0.8)
    stamps = []
    for i in range(20):
        rig.measure(-0.7 - 0.001 * i)
        stamps.append(rig.t)
    answered = [to_seconds(m.header.stamp) for m in rig.commands]
    assert answered == pytest.approx(stamps)  # exactly one each, in order
    assert all(math.isfinite(p) for m in rig.commands for p in m.position)


def test_no_joint_is_commanded_before_a_reference_arrives(rig):
    # the robot bring-up: markers and servo disagree (play, zero offset); no maneuver runs
    for _ in range(10):
        rig.servo(-0.35)  # the servo holds still, reporting at the frame rate
        msg = rig.answer(-0.17)  # still one command per measurement, naming no joint
        assert list(msg.name) == [] and list(msg.position) == []
    status = rig.status(lambda s, v: v['has_reference'] == 'False', 'a report without reference')
    assert status.level == DiagnosticStatus.OK and 'no reference yet' in status.message
    rig.references.publish(joint_state([JOINT], [math.nan]))  # not a reference: dropped
    wait_for(lambda: rig.node._dropped_references == 1, TIMEOUT, 'the NaN reference')
    assert list(rig.answer(-0.17).name) == []
    rig.reference(-0.8)
    commands = []
    for _ in range(20):
        rig.servo(commands[-1] if commands else -0.35)  # the servo follows
        commands.append(rig.measure(-0.17))
    assert commands[0] == pytest.approx(-0.35)  # where the servo holds, not the markers
    assert max(np.abs(np.diff(commands))) <= RATE_STEP + 1e-9


def test_the_papers_pid_runs_on_measurement_stamps(rig):
    rig.reference(-0.8)
    rig.measure(-0.7)
    u1 = rig.measure(-0.7, dt=0.02)
    u2 = rig.measure(-0.7, dt=0.04)
    # the integral grows by Ki e dt with dt from the stamps (0.04 s, not the wall clock)
    assert u2 - u1 == pytest.approx(0.9 * -0.1 * 0.04, rel=1e-6)


def test_a_nan_measurement_holds_the_last_command(rig):
    rig.reference(-0.8)
    for _ in range(5):
        last = rig.measure(-0.7)
    assert rig.measure(math.nan) == last


def test_law_switch_at_run_time_is_bumpless(rig):
    rig.reference(-0.8)
    for _ in range(100):
        before = rig.measure(-0.76)
    for kind in ('indirect', 'l1', 'none', 'pid'):
        (result,) = rig.set(left_proximal__type=kind)
        assert result.successful, result.reason
        assert rig.node.get_parameter('left_proximal.type').value == kind
        after = rig.measure(-0.76)
        assert after == pytest.approx(before, abs=0.01), kind
        assert rig.node._loops[JOINT].kind == kind
        before = after


def test_gains_change_at_run_time(rig):
    rig.reference(-0.8)
    rig.measure(-0.7)
    (result,) = rig.set(left_proximal__pid__ki=0.0)
    assert result.successful
    u1 = rig.measure(-0.7)
    u2 = rig.measure(-0.7)
    assert u2 == pytest.approx(u1)  # no more integral action


@pytest.mark.parametrize('name, value, says', [
    ('left_proximal__type', 'bang_bang', 'type'),
    ('left_proximal__limits__command_min', 1.0, 'command_min'),
    ('left_proximal__indirect__delta', [0.005, 0.005], 'delta'),
    ('joints', ['left_proximal', 'left_distal'], 'read-only'),
])
def test_an_invalid_change_is_rejected_with_a_reason(rig, name, value, says):
    (result,) = rig.set(**{name: value})
    assert not result.successful
    assert says in result.reason
    assert rig.node.get_parameter('left_proximal.type').value == 'pid'


def test_a_switch_to_an_l1_loop_failing_the_stability_condition_is_refused(rig):
    # an inactive l1 section may fail the condition (l1-check reports it) ...
    (result,) = rig.set(left_proximal__l1__theta_max=3.0)
    assert result.successful, result.reason
    # ... but the node does not switch to that L1 loop
    (result,) = rig.set(left_proximal__type='l1')
    assert not result.successful
    assert 'stability condition' in result.reason and 'allow_unstable' in result.reason
    assert rig.node._loops[JOINT].kind == 'pid'
    (result,) = rig.set(left_proximal__l1__allow_unstable=True)
    assert result.successful
    (result,) = rig.set(left_proximal__type='l1')
    assert result.successful, result.reason


def test_enable_service_switches_to_pass_through_and_back_bumplessly(rig):
    rig.reference(-0.8)
    for _ in range(50):
        on = rig.measure(-0.76)
    client = rig.probe.node.create_client(SetBool, 'joint_controller/enable')
    response = rig.probe.call(client, SetBool.Request(data=False))
    assert response.success
    assert rig.node.get_parameter('enabled').value is False
    # OFF: the pass-through fades from the last command to the reference (transfer_time)
    off = [rig.measure(-0.76) for _ in range(150)]
    assert off[0] == pytest.approx(on, abs=0.01)
    assert off[-1] == pytest.approx(-0.8, abs=1e-3)
    response = rig.probe.call(client, SetBool.Request(data=True))
    assert response.success
    assert rig.measure(-0.76) == pytest.approx(off[-1], abs=0.01)


def test_per_joint_enabled_parameter(rig):
    rig.reference(-0.8)
    rig.measure(-0.7)
    results = rig.set(left_proximal__none__transfer_time=0.0, left_proximal__enabled=False)
    assert all(r.successful for r in results)
    assert rig.measure(-0.7) == -0.8


def test_debug_topic_and_diagnostics():
    r = Rig('indirect', [Parameter('debug', value=True),
                         Parameter('diagnostics_period', value=0.1)])
    try:
        states = r.probe.subscribe(f'joint_controller/{JOINT}/state', Float64MultiArray)
        wait_for(lambda: r.node.count_subscribers(f'joint_controller/{JOINT}/state') >= 1,
                 TIMEOUT, 'the probe to subscribe to the state topic')
        r.reference(-0.8)
        r.measure(-0.7)
        msg = wait_for(lambda: states[-1] if states else None, TIMEOUT, 'a state message')
        fields = msg.layout.dim[0].label.split(',')
        assert 'chi1_hat' in fields and 'command' in fields
        assert len(msg.data) == len(fields)
        array = wait_for(lambda: next((a for a in reversed(r.diagnostics)
                                       if a.status and a.status[0].hardware_id == JOINT),
                                      None), TIMEOUT, 'diagnostics')
        values = {kv.key: kv.value for kv in array.status[0].values}
        assert values['type'] == 'indirect'
        assert {'loop_rate_hz', 'saturated', 'held'} <= set(values)
    finally:
        r.close()


def start_with_left_proximal(tmp_path, section: str) -> tuple[int | None, str]:
    """Start the executable on a file whose left_proximal is ``section``; (status, output)."""
    path = tmp_path / 'joint_controller.yaml'
    path.write_text('joint_controller:\n  ros__parameters:\n    joints: [left_proximal]\n'
                    f'    left_proximal:\n{section}')
    process = NodeProcess('joint_controller', ros_arguments(params_files=[path]),
                          log_dir=tmp_path).start()
    try:
        status = process.wait(TIMEOUT)
    finally:
        process.stop()
    return status, process.output()


def test_a_bad_parameter_file_fails_at_start_up_naming_the_key(tmp_path):
    status, output = start_with_left_proximal(
        tmp_path, '      type: pid\n      pid: {kp: 0.5, kpp: 1.0}\n')
    assert status == 1
    assert 'left_proximal.pid.kpp' in output


def test_a_parameter_file_failing_the_l1_condition_is_refused(tmp_path):
    status, output = start_with_left_proximal(
        tmp_path, '      type: l1\n      l1: {theta_max: 3.0}\n')
    assert status == 1
    assert 'allow_unstable' in output


def test_an_integer_is_accepted_for_a_float_parameter_at_start_up_and_at_run_time():
    r = Rig('l1', [Parameter('left_proximal.l1.k', value=2)])
    try:
        assert r.node.get_parameter('left_proximal.l1.k').value == 2.0
        assert r.node._loops[JOINT].law.params['k'] == 2.0
        (result,) = r.set(left_proximal__pid__kp=1)
        assert result.successful, result.reason
        assert r.node.get_parameter('left_proximal.pid.kp').value == 1.0
    finally:
        r.close()


RATE_STEP = 5.0 * DT  # config/controllers/pid.yaml: command_rate_max 5 rad/s


def test_the_first_command_is_the_measured_position_not_the_reference(rig):
    # a controller (re)started while a maneuver publishes a reference far from the joint
    rig.reference(-0.8)
    commands = [rig.measure(-0.3) for _ in range(30)]
    assert commands[0] == pytest.approx(-0.3)
    steps = np.abs(np.diff(commands))
    assert max(steps) <= RATE_STEP + 1e-9, max(steps)
    assert commands[-1] < -0.3  # and the law does drive the joint


def test_the_first_command_is_where_the_servo_holds(rig):
    rig.servo(-0.35)
    rig.reference(-0.8)
    first = rig.measure(-0.3)
    assert first == pytest.approx(-0.35)  # the goal the servo holds, not the joint angle
    assert abs(rig.measure(-0.3) - first) <= RATE_STEP + 1e-9


def test_a_reference_outside_the_limits_is_clipped_and_reported(rig):
    rig.reference(-0.8)
    for _ in range(5):
        rig.measure(-0.8)
    rig.reference(1e308)
    for _ in range(5):
        u = rig.measure(-0.8)
        assert -1.75 <= u <= 0.5
    loop = rig.node._loops[JOINT]
    assert loop.last_reference == 0.5  # command_max of config/controllers/pid.yaml

    def clipped_warning():
        for array in reversed(rig.diagnostics):
            for status in array.status:
                values = {kv.key: kv.value for kv in status.values}
                if status.hardware_id == JOINT and values.get('clipped_references') == '5':
                    return status
        return None
    status = wait_for(clipped_warning, TIMEOUT, 'diagnostics counting 5 clipped references')
    assert status.level == DiagnosticStatus.WARN
    assert 'clipped' in status.message


def test_commands_not_followed_stop_the_law_and_it_restarts_where_the_servo_holds(rig):
    rig.reference(-0.8)
    commands = []
    for _ in range(10):
        rig.servo(commands[-1] if commands else -0.3)
        commands.append(rig.measure(-0.3))
    # the bank freezes: no actuator_bank/state any more, the markers go on
    quiet = [rig.answer(-0.3) for _ in range(20)]
    named = [list(m.name) for m in quiet]
    assert named[0] == [JOINT] and named[-1] == []  # left out once the state is stale
    assert [n for n in named if n] == named[:len([n for n in named if n])]
    status = rig.status(lambda s, v: v['not_followed'] == '1' and s.level == DiagnosticStatus.WARN,
                        'the not-followed report')
    assert 'not followed' in status.message
    last = joint_positions(quiet[len([n for n in named if n]) - 1])[JOINT]
    # the bank resumes; its servo stopped short of the last goal
    rig.servo(last + 0.05)
    after = [rig.measure(-0.3)]
    for _ in range(10):
        rig.servo(after[-1])
        after.append(rig.measure(-0.3))
    assert after[0] == pytest.approx(last + 0.05)
    assert max(np.abs(np.diff(after))) <= RATE_STEP + 1e-9


def test_stamps_that_go_back_for_good_are_a_new_time_base_reported_and_recovered(rig):
    rig.reference(-0.8)
    rig.servo(-0.3)
    for _ in range(20):
        rig.servo(rig.measure(-0.3))
    held = rig.node._loops[JOINT].last_command
    rig.t = 0.0  # the mock restarted under the running suite: its time starts again
    back = []
    for _ in range(4):
        back.append(rig.measure(-0.3))
    assert back == [held] * 4  # stale stamps: held, never integrated
    rig.servo(-0.25)  # where the servo holds now
    restarted = [rig.measure(-0.3)]
    for _ in range(10):
        rig.servo(restarted[-1])
        restarted.append(rig.measure(-0.3))
    assert restarted[0] == pytest.approx(-0.25)  # the 5th in order: a new time base
    assert restarted[-1] < restarted[0]  # and the loop runs again
    assert max(np.abs(np.diff(restarted))) <= RATE_STEP + 1e-9
    status = rig.status(lambda s, v: v['time_base_changes'] == '1'
                        and s.level == DiagnosticStatus.WARN, 'the time base report')
    assert 'went back' in status.message
    assert int({kv.key: kv.value for kv in status.values}['stale_stamps']) >= 4


def test_a_stamp_that_is_not_a_time_is_held_and_counted(rig):
    rig.reference(-0.8)
    rig.servo(-0.3)
    last = rig.measure(-0.3)
    rig.measurements.publish(joint_state([JOINT], [-0.3], stamp=Time(sec=-5, nanosec=0)))
    answer = wait_for(lambda: next((m for m in list(rig.commands)
                                    if m.header.stamp.sec == -5), None), TIMEOUT,
                      'the answer to the stamp that is not a time')
    assert joint_positions(answer)[JOINT] == last
    rig.status(lambda s, v: v['bad_stamps'] == '1' and s.level == DiagnosticStatus.WARN,
               'the bad stamp reported as a warning')
    assert abs(rig.measure(-0.3) - last) <= RATE_STEP + 1e-9  # and the loop goes on


def test_a_law_that_cannot_be_built_refuses_the_set_and_the_node_runs_on(rig, monkeypatch):
    def fails(values, joints=None):
        raise ArithmeticError('overflow in the model')
    monkeypatch.setattr('spot_gripper_ros.joint_controller.controller_settings', fails)
    rig.reference(-0.8)
    before = rig.measure(-0.7)
    (result,) = rig.set(left_proximal__pid__kp=0.7)
    assert not result.successful and 'overflow in the model' in result.reason
    assert abs(rig.measure(-0.7) - before) <= RATE_STEP + 1e-9  # the loop goes on


def test_a_servo_state_stamped_long_before_the_measurement_starts_nothing(rig):
    # a state processed late (a backlog of callbacks) is judged by its stamp, not its arrival
    rig.servo(-0.35)
    rig.t += 1.0  # the measurements a second later: that state is no report of now
    rig.reference(-0.8)
    assert list(rig.answer(-0.3).name) == []
    rig.servo(-0.36)
    assert rig.measure(-0.3) == pytest.approx(-0.36)


def rearm(rig, joint: str = JOINT) -> Trigger.Response:
    """Call ``~/<joint>/rearm`` as ``ros2 service call`` does; return the response."""
    client = rig.probe.node.create_client(Trigger, f'/joint_controller/{joint}/rearm')
    wait_for(client.service_is_ready, TIMEOUT, 'the re-arm service')
    future = client.call_async(Trigger.Request())
    wait_for(future.done, TIMEOUT, 'the re-arm answer')
    return future.result()


def armed(rig) -> bool:
    wait_for(lambda: rig.parameters.services_are_ready(), TIMEOUT, 'parameter services')
    future = rig.parameters.get_parameters([f'{JOINT}.supervisor.armed'])
    wait_for(future.done, TIMEOUT, 'get_parameters')
    return future.result().values[0].bool_value


def test_a_tripped_law_falls_back_reports_error_and_rearms_on_the_service():
    rig = Rig('indirect', [Parameter('diagnostics_period', value=0.1)])
    try:
        rig.reference(-0.8)
        commands = [rig.measure(-0.8) for _ in range(10)]
        # the joint far outside its range (0.5 rad + 0.26 rad margin) for 0.2 s: a trip
        far = [rig.measure(1.0) for _ in range(12)]
        status = rig.status(lambda s, v: v['supervisor'] == 'tripped', 'the trip reported')
        values = {kv.key: kv.value for kv in status.values}
        assert status.level == DiagnosticStatus.ERROR
        # the stamp of the sample that ended 0.2 s beyond the range (the 10th or 11th far one)
        tripped_at = float(re.search(r'indirect TRIPPED by range at ([0-9.]+) s',
                                     status.message).group(1))
        assert 100.0 + 20 * DT - 1e-6 < tripped_at < 100.0 + 21 * DT + 1e-6
        assert 'measured 57.3 deg outside [-115.2, 43.5] deg' in status.message
        assert f'ros2 service call /joint_controller/{JOINT}/rearm' in status.message
        assert (values['type'], values['running'], values['trips'], values['trips_range']) == (
            'indirect', 'pid', '1', '1')
        assert not armed(rig)  # the trip is in the parameter too
        # the fallback PID took over from the command in force: no jump
        steps = np.abs(np.diff(commands + far + [rig.measure(-0.8) for _ in range(5)]))
        assert steps.max() <= RATE_STEP + 1e-9
        # latched: back in range, the fallback runs on until an operator re-arms
        for _ in range(5):
            rig.measure(-0.8)
        assert rig.node._loops[JOINT].kind == 'pid'
        response = rearm(rig)
        assert response.success and 'indirect running' in response.message, response
        assert armed(rig)
        before = rig.measure(-0.8)
        status = rig.status(lambda s, v: v['supervisor'] == 'armed' and v['trips'] == '1',
                            'the re-armed joint reported')
        assert status.level == DiagnosticStatus.OK
        values = {kv.key: kv.value for kv in status.values}
        assert values['running'] == 'indirect' and 'range at' in values['last_trip']
        assert abs(rig.measure(-0.8) - before) <= RATE_STEP + 1e-9
        assert rearm(rig).success  # nothing to re-arm: says so
    finally:
        rig.close()


def test_setting_armed_false_sends_the_joint_to_its_fallback_and_true_rearms(rig):
    rig.reference(-0.8)
    rig.measure(-0.75)
    (result,) = rig.set(left_proximal__supervisor__armed=False)
    assert result.successful
    rig.measure(-0.75)
    status = rig.status(lambda s, v: v['supervisor'] == 'tripped', 'the operator trip')
    assert status.level == DiagnosticStatus.ERROR and 'the operator' in status.message
    values = {kv.key: kv.value for kv in status.values}
    assert values['running'] == 'hold' and values['trips_operator'] == '1'  # a pid law holds
    (result,) = rig.set(left_proximal__supervisor__error_max=0.5)  # no re-arm by itself
    assert result.successful and rig.node._loops[JOINT].kind == 'hold'
    (result,) = rig.set(left_proximal__supervisor__armed=True)
    rig.measure(-0.75)
    rig.status(lambda s, v: v['supervisor'] == 'armed' and v['trips'] == '1'
               and s.level == DiagnosticStatus.OK, 'the re-armed joint')
