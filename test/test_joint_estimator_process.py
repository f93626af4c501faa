"""The joint_estimator executable as its own process, fed marker frames over DDS."""

import math

from diagnostic_msgs.msg import DiagnosticArray
import pytest
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import JointState, PointCloud2
import yaml

from spot_gripper.config import config_path, load_yaml
from spot_gripper.geometry import default_geometry
from spot_gripper.joints import ALL_JOINTS
from spot_gripper.kinematics import marker_frame, wrap_angle
from spot_gripper_ros.marker_messages import marker_cloud
from spot_gripper_ros.messages import joint_field, joint_positions, to_seconds, to_stamp
from spot_gripper_ros.processes import NodeProcess, ros_arguments
from spot_gripper_ros.testing import Probe, wait_for

TIMEOUT = 20.0
BASE = (2.0, 1.5, -0.7)
BENT = {'shoulder': math.pi / 2, 'elbow': math.pi / 2, 'wrist': math.pi / 2,
        'left_proximal': 0.5, 'left_distal': 0.3, 'right_proximal': 0.4, 'right_distal': 0.2}


def frame(angles, stamp_s, untracked=()):
    ids, cond, xyz = marker_frame(angles, BASE, untracked=untracked)
    return marker_cloud(ids, cond, xyz, to_stamp(stamp_s))


def stamped(states, stamp_s):
    for msg in list(states):
        if abs(to_seconds(msg.header.stamp) - stamp_s) < 1e-9:
            return msg
    return None


def test_estimator_process_turns_marker_frames_into_joint_states(tmp_path):
    estimator = NodeProcess('joint_estimator', ros_arguments(
        params_files=[config_path('geometry.yaml'), config_path('joint_estimator.yaml')],
        parameters={'diagnostics.period_s': 0.2, 'velocity.cutoff_hz': 8.0}),
        log_dir=tmp_path)
    with estimator, Probe('estimator_process_probe') as probe:
        states = probe.subscribe('joint_states', JointState)
        diagnostics = probe.subscribe('/diagnostics', DiagnosticArray)
        markers = probe.publisher('phasespace/markers', PointCloud2, qos_profile_sensor_data,
                                  wait_subscribers=1, timeout=TIMEOUT)
        probe.wait_publishers('joint_states', timeout=TIMEOUT)

        # our subscription may match the estimator's publisher a little after discovery:
        # send fresh frames until one comes back
        t = 10.0

        def first_state():
            nonlocal t
            t += 0.02
            markers.publish(frame(BENT, t))
            return states[:] and states[-1]

        wait_for(first_state, TIMEOUT, 'the first joint state', interval=0.05)
        assert estimator.running, estimator.output()

        rate = 0.3  # rad/s on every joint
        start = t
        for _ in range(40):
            t += 0.02
            angles = {n: BENT[n] + rate * (t - start) for n in ALL_JOINTS}
            markers.publish(frame(angles, t))
            last = wait_for(lambda s=t: stamped(states, s), TIMEOUT, f'joint state at {t}')
        positions = joint_positions(last)
        velocities = joint_field(last, 'velocity')
        for name in ALL_JOINTS:
            assert abs(wrap_angle(positions[name] - (BENT[name] + rate * (t - start)))) < 1e-4
            assert velocities[name] == pytest.approx(rate, abs=0.01), name

        # an occluded fingertip LED: NaN for that distal joint only
        t += 0.02
        tip = default_geometry().marker_of_point[11]
        markers.publish(frame(BENT, t, untracked={tip}))
        occluded = joint_positions(wait_for(lambda: stamped(states, t), TIMEOUT, 'occluded'))
        assert {n for n, v in occluded.items() if math.isnan(v)} == {'right_distal'}

        def reports_untracked():
            for array in list(diagnostics):
                for status in array.status:
                    values = {kv.key: kv.value for kv in status.values}
                    if values.get(f'untracked_frames.{tip}') == '1':
                        return status
            return None

        status = wait_for(reports_untracked, TIMEOUT, 'diagnostics naming the untracked LED')
        assert status.name.startswith('joint_estimator')
    assert estimator.returncode == 0, estimator.output()


@pytest.mark.parametrize(('key', 'value'), [('l1_mm', 'long'), ('l3_mm', 1.0)])
def test_a_bad_geometry_file_stops_the_process_at_start_naming_the_key(tmp_path, key, value):
    document = load_yaml(config_path('geometry.yaml'))
    document['/**']['ros__parameters']['geometry'][key] = value
    path = tmp_path / 'geometry.yaml'
    path.write_text(yaml.safe_dump(document))
    estimator = NodeProcess('joint_estimator', ros_arguments(params_files=[path]),
                            log_dir=tmp_path).start()
    try:
        status = estimator.wait(TIMEOUT)
    finally:
        estimator.stop()
    assert status == 1, estimator.output()
    assert f'geometry.{key}' in estimator.output()
