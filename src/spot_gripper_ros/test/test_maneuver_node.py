"""The maneuver node on simulated time: a switch of the controller takes effect at its step."""

import threading

from builtin_interfaces.msg import Time
import pytest
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, QoSReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_srvs.srv import SetBool

from spot_gripper.topics import CLOCK_TOPIC, ENABLE_SERVICE, REFERENCE_TOPIC
from spot_gripper_ros.maneuver import ManeuverNode
from spot_gripper_ros.testing import Probe, wait_for


class SlowController:
    """A ``joint_controller/enable`` service in its own context that answers when released."""

    def __init__(self) -> None:
        self.probe = Probe('slow_controller')
        self.requests: list[bool] = []
        self.answered: list[bool] = []
        self.release = threading.Event()
        self.probe.node.create_service(SetBool, ENABLE_SERVICE, self._on_enable)

    def _on_enable(self, request: SetBool.Request, response: SetBool.Response):
        self.requests.append(request.data)
        self.release.wait(timeout=10.0)
        self.answered.append(request.data)
        response.success = True
        return response


@pytest.fixture
def rig():
    controller = SlowController()
    probe = Probe('maneuver_listener')
    try:
        yield probe, controller
    finally:
        controller.release.set()
        probe.close()
        controller.probe.close()


def test_a_step_reference_is_held_until_the_controller_switch_is_answered(rig):
    probe, controller = rig
    references = probe.subscribe(REFERENCE_TOPIC, JointState)
    clock = probe.publisher(CLOCK_TOPIC, Clock, QoSProfile(
        depth=10, reliability=QoSReliabilityPolicy.BEST_EFFORT))
    probe.host(ManeuverNode, parameter_overrides=[
        Parameter('use_sim_time', value=True), Parameter('start_s', value=1.0),
        Parameter('duration_s', value=3.0), Parameter('exit_when_done', value=False)])
    wait_for(lambda: clock.get_subscription_count() >= 1, 15.0, 'the maneuver on /clock')
    probe.wait_publishers(REFERENCE_TOPIC)
    wait_for(lambda: probe.node.count_subscribers(REFERENCE_TOPIC) >= 1, 15.0, 'listener')

    clock.publish(Clock(clock=Time(sec=0)))
    wait_for(lambda: controller.requests, 15.0, 'the OFF request before start_s')
    assert controller.requests == [False]
    with pytest.raises(TimeoutError):  # the reference of t = 0 waits for the answer
        wait_for(lambda: references, 1.0, 'a reference')
    controller.release.set()
    wait_for(lambda: references, 15.0, 'the reference of t = 0 once answered')
    assert controller.answered == [False]
    assert references[0].header.stamp.sec == 0

    # at start_s the ON switch is answered before the reference of that step goes out
    controller.release.clear()
    clock.publish(Clock(clock=Time(sec=1)))
    wait_for(lambda: len(controller.requests) == 2, 15.0, 'the ON request at start_s')
    assert controller.requests == [False, True]
    assert len(references) == 1
    controller.release.set()
    wait_for(lambda: len(references) == 2, 15.0, 'the reference of t = 1 s')
    assert references[1].header.stamp.sec == 1 and controller.answered == [False, True]


def test_a_clock_that_is_not_a_time_or_goes_back_never_publishes_an_earlier_reference():
    with Probe('maneuver_clock') as probe:
        references = probe.subscribe(REFERENCE_TOPIC, JointState)
        clock = probe.publisher(CLOCK_TOPIC, Clock, QoSProfile(
            depth=10, reliability=QoSReliabilityPolicy.BEST_EFFORT))
        node = probe.host(ManeuverNode, parameter_overrides=[
            Parameter('use_sim_time', value=True), Parameter('switch_controller', value=False),
            Parameter('duration_s', value=100.0), Parameter('exit_when_done', value=False)])
        wait_for(lambda: clock.get_subscription_count() >= 1, 15.0, 'the maneuver on /clock')
        probe.wait_publishers(REFERENCE_TOPIC)

        def tick(sec: int, nanosec: int = 0) -> None:
            clock.publish(Clock(clock=Time(sec=sec, nanosec=nanosec)))

        wait_for(lambda: tick(10) or references, 15.0, 'the reference of t = 10 s', 0.05)
        for sec in (-5, -5, -5, 3):  # not a time, then a lone time from the past
            tick(sec)
        wait_for(lambda: tick(11) or references[-1].header.stamp.sec == 11, 15.0,
                 'the reference of t = 11 s', 0.05)
        assert node.dropped_times >= 4 and node.failure is None
        assert [m.header.stamp.sec for m in list(references)] == [10] * (
            len(references) - 1) + [11]  # never a stamp before one already published
        # the clock source restarted: its time goes back for good
        for sec in range(5):
            tick(sec)
        # done is set after the failure: once done, the reason is there to read
        wait_for(lambda: node.done, 15.0, 'the maneuver to stop')
        assert node.failure is not None and 'went back from 11.000 s' in node.failure
        assert all(m.header.stamp.sec >= 10 for m in list(references))
