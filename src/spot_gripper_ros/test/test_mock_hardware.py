"""The mock_hardware node in-process: its servo state at its own rate beside every frame."""

import numpy as np
import pytest
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, QoSReliabilityPolicy
from sensor_msgs.msg import JointState, PointCloud2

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
