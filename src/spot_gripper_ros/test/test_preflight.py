"""The actuator bank's preflight: activation refused until every check passes.

The real bank node against the MX-28 emulator on a pseudo-terminal (the real dynamixel-sdk
between them); a probe stands in for the estimator (``joint_states``) and the controller
(one publisher on ``actuator_bank/command``). Each wrong setup a lab meets on the first day
is given to the emulator, and the activation is refused naming it, with torque left off;
``~/preflight`` answers the same checklist without activating.
"""

import math

from diagnostic_msgs.msg import DiagnosticArray
from lifecycle_msgs.msg import State, Transition
from lifecycle_msgs.srv import ChangeState, GetState
import pytest
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from spot_gripper.config import config_path, flatten, load_yaml, node_parameters
from spot_gripper.dynamixel.emulator import Mx28BusEmulator
from spot_gripper.joints import GRIPPER_JOINTS
from spot_gripper_ros.actuator_bank import ActuatorBankNode
from spot_gripper_ros.messages import joint_state
from spot_gripper_ros.testing import Probe, wait_for

TICK_RAD = 2.0 * math.pi / 4096.0
ZERO = 2048  # config/actuator_bank.yaml
TIMEOUT = 15.0


def bank_parameters(port: str, **overrides) -> list[Parameter]:
    params = flatten(node_parameters(load_yaml(config_path('actuator_bank.yaml')),
                                     'actuator_bank'))
    params.update({'port': port, 'latency_timer_ms': 16.0, 'diagnostics_period': 0.2,
                   'bus_watchdog': 0.0, 'reconnect_period': 0.1})
    params.update(overrides)
    return [Parameter(name, value=value) for name, value in params.items()]


class Rig:
    """The bank on an emulated bus, a probe publishing joint_states and one commander."""

    def __init__(self, probe: Probe, bus: Mx28BusEmulator, **overrides) -> None:
        self.probe, self.bus = probe, bus
        self.node = probe.host(ActuatorBankNode, parameter_overrides=bank_parameters(
            bus.path, **overrides))
        self.measured = {joint: 0.0 for joint in GRIPPER_JOINTS}
        self.estimating = True  # False: no estimator running
        self.joint_states = probe.publisher('joint_states', JointState, 10)
        self.commander = probe.publisher('actuator_bank/command', JointState, 10)
        self.probe.node.create_timer(0.01, self._publish)  # the estimator's 100 Hz
        self.diagnostics = probe.subscribe('/diagnostics', DiagnosticArray, 100)
        wait_for(lambda: self.node.command_publishers() == 1, TIMEOUT, 'the commander matched')

    def _publish(self) -> None:
        if self.estimating:
            self.joint_states.publish(joint_state(list(self.measured),
                                                  list(self.measured.values())))

    def transition(self, transition_id: int) -> bool:
        client = self.probe.node.create_client(ChangeState, '/actuator_bank/change_state')
        return self.probe.call(client, ChangeState.Request(
            transition=Transition(id=transition_id))).success

    def state(self) -> int:
        client = self.probe.node.create_client(GetState, '/actuator_bank/get_state')
        return self.probe.call(client, GetState.Request()).current_state.id

    def preflight(self) -> Trigger.Response:
        client = self.probe.node.create_client(Trigger, '/actuator_bank/preflight')
        return self.probe.call(client, Trigger.Request())

    def torques(self) -> list[bool]:
        return [self.bus.servo(i).torque_enabled for i in self.bus.ids]

    def configure(self) -> None:
        assert self.transition(Transition.TRANSITION_CONFIGURE)
        # joint_states heard for a second: the rate the preflight measures
        wait_for(lambda: self.node.preflight.markers(self.node._now()).rate_hz > 30, TIMEOUT,
                 'a second of joint_states at the bank')

    def preflight_status(self) -> str | None:
        for array in reversed(list(self.diagnostics)):
            for status in array.status:
                if status.name == 'actuator_bank: preflight':
                    return status.message
        return None


@pytest.fixture
def bus():
    with Mx28BusEmulator(ids=[1, 2, 3, 4], protocol=2.0) as emulator:
        yield emulator


@pytest.fixture
def probe():
    with Probe('preflight_probe') as p:
        yield p


def test_a_good_setup_passes_and_activates(bus, probe):
    rig = Rig(probe, bus)
    rig.configure()
    answer = rig.preflight()
    assert answer.success, answer.message
    assert 'preflight: all' in answer.message and 'checks passed' in answer.message
    assert not any(rig.torques())  # the service never activates
    assert rig.transition(Transition.TRANSITION_ACTIVATE)
    assert all(rig.torques())


def refused(rig: Rig, *words: str) -> str:
    """Activate; assert the refusal, torque off, and the words on the service's checklist."""
    assert not rig.transition(Transition.TRANSITION_ACTIVATE)
    assert rig.state() == State.PRIMARY_STATE_INACTIVE
    assert not any(rig.torques())
    answer = rig.preflight()
    assert not answer.success
    failed = [line for line in answer.message.splitlines() if line.startswith('[FAIL]')]
    assert failed and all(word in ' '.join(failed) for word in words), answer.message
    status = wait_for(lambda: (rig.preflight_status() or '').startswith('refused')
                      and rig.preflight_status(), TIMEOUT, 'the refusal on /diagnostics')
    return status


def test_a_zero_200_ticks_off_is_refused(bus, probe):
    bus.servo(1).set_present_position(ZERO + 200)  # the joint itself sits at 0 (markers)
    rig = Rig(probe, bus)
    rig.configure()
    status = refused(rig, 'left_proximal: markers agree with the servo', '17.6 deg apart',
                     'zero about +200 ticks off')
    assert 'left_proximal: markers agree with the servo' in status


def test_a_reversed_direction_is_refused(bus, probe):
    # the file says +20 deg at 2048 + 228 ticks; the markers see the joint at -20 deg
    bus.servo(3).set_present_position(ZERO + round(math.radians(20.0) / TICK_RAD))
    rig = Rig(probe, bus)
    rig.measured['right_proximal'] = math.radians(-20.0)
    rig.configure()
    refused(rig, 'right_proximal: markers agree with the servo', 'reversed direction')


def test_a_hot_servo_is_refused(bus, probe):
    rig = Rig(probe, bus)
    rig.configure()
    bus.inject_fault(2, 'overheating')  # 10 degC over its Temperature Limit
    refused(rig, 'left_distal (id 2)', 'temperature', 'at or over its limit')


def test_a_servo_outside_its_joint_range_is_refused(bus, probe):
    bus.servo(4).set_present_position(ZERO + round(math.radians(160.0) / TICK_RAD))
    rig = Rig(probe, bus)
    rig.measured['right_distal'] = math.radians(160.0)
    rig.configure()
    refused(rig, 'right_distal (id 4): position inside the joint range', '+160.0 deg')


def test_no_markers_or_two_commanders_are_refused(bus, probe):
    rig = Rig(probe, bus)
    rig.estimating = False
    assert rig.transition(Transition.TRANSITION_CONFIGURE)
    refused(rig, 'joint_states fresh', '0 Hz')
    with Probe('second_commander') as other:
        other.publisher('actuator_bank/command', JointState, 10)
        wait_for(lambda: rig.node.command_publishers() == 2, TIMEOUT, 'two commanders')
        refused(rig, 'one commander', '2 matched')


def test_the_override_activates_despite_failures_and_says_so(bus, probe):
    bus.servo(1).set_present_position(ZERO + 200)
    rig = Rig(probe, bus, **{'preflight.override': True})
    rig.configure()
    assert rig.transition(Transition.TRANSITION_ACTIVATE)  # bench work
    assert all(rig.torques())
    status = wait_for(lambda: (rig.preflight_status() or '').startswith('overridden')
                      and rig.preflight_status(), TIMEOUT, 'the override on /diagnostics')
    assert 'left_proximal: markers agree with the servo' in status
