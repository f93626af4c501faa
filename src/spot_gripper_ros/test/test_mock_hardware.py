"""The mock_hardware node in-process: its servo state at its own rate beside every frame."""

from diagnostic_msgs.msg import DiagnosticArray
import numpy as np
import pytest
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, QoSReliabilityPolicy
from sensor_msgs.msg import JointState, PointCloud2

from spot_gripper.config import ConfigError
from spot_gripper.stamps import stamp_nanoseconds
from spot_gripper_ros.mock_hardware import MockHardware
from spot_gripper_ros.testing import Probe, wait_for

QOS = QoSProfile(depth=1000, reliability=QoSReliabilityPolicy.BEST_EFFORT)
RELIABLE = QoSProfile(depth=1000, reliability=QoSReliabilityPolicy.RELIABLE)  # as published
TIMEOUT = 60.0
FRAME_PERIOD_NS = round(1e9 / 240.0)  # sim time: frame k is stamped k periods


def _run_at_240_hz(overrides):
    """Run the mock at 240 frames/s of sim time; return (marker stamps, servo state stamps)."""
    with Probe('mock_test_probe') as probe:
        markers = probe.subscribe('phasespace/markers', PointCloud2, QOS)
        states = probe.subscribe('actuator_bank/state', JointState, RELIABLE)
        probe.host(MockHardware, parameter_overrides=[
            Parameter('frame_rate', value=240.0), Parameter('time_mode', value='sim'),
            *overrides])
        # from the first frame both listeners heard: 2 s of simulated time
        wait_for(lambda: markers and states, TIMEOUT, 'the first frame and servo state')
        first_ns = max(stamp_nanoseconds(markers[0].header.stamp),
                       stamp_nanoseconds(states[0].header.stamp))
        wait_for(lambda: stamp_nanoseconds(markers[-1].header.stamp) > first_ns + 2 * 10**9,
                 TIMEOUT, 'two seconds of frames')
        frames = [stamp_nanoseconds(m.header.stamp) for m in list(markers)]
        servo = [stamp_nanoseconds(m.header.stamp) for m in list(states)]
    window = (first_ns, first_ns + 2 * 10**9)
    return ([t for t in frames if window[0] <= t < window[1]],
            [t for t in servo if window[0] <= t < window[1]])


def test_the_servo_state_comes_at_50_hz_of_frame_time_stamped_like_a_frame():
    frames, servo = _run_at_240_hz([])
    assert len(frames) >= 470  # the listener may miss a few best-effort frames
    assert len(servo) == pytest.approx(100, abs=2)
    assert all(t % FRAME_PERIOD_NS == 0 for t in servo)  # each one a frame's stamp
    assert min(np.diff(servo)) >= 10_000_000


def test_at_rate_zero_the_servo_state_comes_with_every_frame():
    frames, servo = _run_at_240_hz([Parameter('servo_state.rate_hz', value=0.0)])
    assert len(servo) == pytest.approx(480, abs=10)
    assert len(frames) >= 470


def test_the_diagnostics_of_a_sim_time_run_are_stamped_in_simulated_time():
    # a bag of a sim or lockstep run puts /diagnostics on the same time line as the frames
    with Probe('mock_test_probe') as probe:
        markers = probe.subscribe('phasespace/markers', PointCloud2, QOS)
        diagnostics = probe.subscribe('/diagnostics', DiagnosticArray, RELIABLE)
        probe.host(MockHardware, parameter_overrides=[
            Parameter('time_mode', value='sim'), Parameter('real_time_factor', value=2.0)])
        wait_for(lambda: len(diagnostics) >= 2 and markers, TIMEOUT, 'two diagnostics arrays')
        last_frame_ns = stamp_nanoseconds(markers[-1].header.stamp)
        stamps = [stamp_nanoseconds(d.header.stamp) for d in list(diagnostics)]
    # simulated seconds since the start, not the wall clock's 1.7e9 s; no later than the frames
    assert all(0 <= t <= last_frame_ns + 10**9 for t in stamps), (stamps, last_frame_ns)
    assert stamps == sorted(stamps)


def test_whole_numbers_are_accepted_for_float_parameters_and_occlusion_minus_one_is_every_led():
    with Probe('mock_params_probe') as probe:
        node = probe.host(MockHardware, parameter_overrides=[
            Parameter('frame_rate', value=100), Parameter('base_pose.x', value=2),
            Parameter('occlusion.probability', value=1)])
        assert node.get_parameter('frame_rate').value == 100.0
        assert node.robot.base_pose[0] == 2.0
        assert node.robot.occlusion.probability == 1.0
        assert node.robot.occlusion.markers == ()  # [-1]: every LED may be occluded
        result = node.set_parameters([Parameter('frame_rate', value=50.0)])[0]
        assert not result.successful  # every mock parameter is fixed once it runs


@pytest.mark.parametrize(('overrides', 'message'), [
    ([Parameter('arm', value='crooked')], "'arm'"),
    ([Parameter('time_mode', value='fast')], "'time_mode'"),
    ([Parameter('frame_rate', value=2000.0)], "'frame_rate'"),
    ([Parameter('occlusion.markers', value=['tip'])], r"'occlusion\.markers\[0\]'"),
    ([Parameter('mode', value='devices'), Parameter('time_mode', value='sim')],
     'devices mode runs in real time only'),
    ([Parameter('frame_rat', value=50.0)], 'frame_rat'),
    ([Parameter('truth.left_proximal.zero_offset_ticks', value=114)],
     'truth.left_proximal.zero_offset_ticks: .* devices mode only'),
])
def test_bad_parameters_fail_at_construction_naming_the_key(overrides, message):
    with Probe('mock_bad_params') as probe, pytest.raises(ConfigError, match=message):
        MockHardware(context=probe.context, parameter_overrides=overrides)
