"""The joint_estimator node in-process: synthetic marker frames in, joint states out."""

import math

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PoseStamped
import numpy as np
import pytest
from rclpy.parameter import Parameter
from rclpy.qos import qos_profile_sensor_data
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState, PointCloud2, PointField

from spot_gripper.config import ConfigError, config_path, flatten, load_yaml, node_parameters
from spot_gripper.geometry import default_geometry
from spot_gripper.joints import ALL_JOINTS
from spot_gripper.kinematics import marker_frame, wrap_angle
from spot_gripper_ros.joint_estimator import JointEstimator
from spot_gripper_ros.marker_messages import marker_cloud
from spot_gripper_ros.messages import joint_field, joint_positions, to_seconds, to_stamp
from spot_gripper_ros.testing import Probe, wait_for

GEOMETRY = default_geometry()
BENT = {'shoulder': math.pi / 2, 'elbow': math.pi / 2, 'wrist': math.pi / 2,
        'left_proximal': 0.5, 'left_distal': 0.3, 'right_proximal': 0.4, 'right_distal': 0.2}
BASE = (1.7, 1.2, 0.4)
TIMEOUT = 15.0


class Rig:
    """The estimator and a probe sharing one private context and executor."""

    def __init__(self, overrides=()):
        self.probe = Probe('estimator_test_probe')
        try:
            self.node = self.probe.host(JointEstimator, parameter_overrides=list(overrides))
        except BaseException:
            self.probe.close()
            raise
        self.states = self.probe.subscribe('joint_states', JointState)
        self.poses = self.probe.subscribe('spot/base_pose', PoseStamped)
        self.diagnostics = self.probe.subscribe('/diagnostics', DiagnosticArray)
        self.markers = self.probe.publisher('phasespace/markers', PointCloud2,
                                            qos_profile_sensor_data, wait_subscribers=1)
        wait_for(lambda: self.node.count_subscribers('joint_states') >= 1
                 and self.node.count_subscribers('spot/base_pose') >= 1, TIMEOUT,
                 'the probe to subscribe to the estimator')

    def send(self, angles, stamp_s, base=BASE, untracked=()):
        ids, cond, xyz = marker_frame(angles, base, untracked=untracked)
        self.send_cloud(marker_cloud(ids, cond, xyz, to_stamp(stamp_s)))

    def send_cloud(self, cloud):
        self.markers.publish(cloud)

    def state_at(self, stamp_s):
        """Wait for the joint state stamped ``stamp_s``; return it."""
        def find():
            for msg in list(self.states):
                if abs(to_seconds(msg.header.stamp) - stamp_s) < 1e-9:
                    return msg
            return None
        return wait_for(find, TIMEOUT, f'joint_states stamped {stamp_s}')

    def close(self):
        self.probe.close()


@pytest.fixture
def rig():
    r = Rig([Parameter('diagnostics.period_s', value=0.1)])
    yield r
    r.close()


def test_joint_states_carry_the_angles_and_the_frame_stamp(rig):
    rig.send(BENT, 12.345678)
    msg = rig.state_at(12.345678)
    assert msg.header.stamp.sec == 12 and msg.header.stamp.nanosec == 345678000
    assert list(msg.name) == list(ALL_JOINTS)
    positions = joint_positions(msg)
    for name in ALL_JOINTS:
        # float32 marker positions: angles good to a few microradians
        assert abs(wrap_angle(positions[name] - BENT[name])) < 1e-4, name
    # one frame gives no velocity yet
    assert all(math.isnan(v) for v in msg.velocity)


def test_base_pose_is_published_with_the_frame_stamp_and_yaw_about_z(rig):
    rig.send(BENT, 3.5)
    pose = wait_for(lambda: rig.poses[-1] if rig.poses else None, TIMEOUT, 'a base pose')
    assert to_seconds(pose.header.stamp) == pytest.approx(3.5)
    assert pose.header.frame_id == 'phasespace'
    assert (pose.pose.position.x, pose.pose.position.y) == pytest.approx(BASE[:2], abs=1e-6)
    q = pose.pose.orientation
    assert q.x == 0.0 and q.y == 0.0
    assert 2.0 * math.atan2(q.z, q.w) == pytest.approx(BASE[2], abs=1e-6)


def test_velocities_converge_on_a_constant_rate_sweep_with_jittery_stamps(rig):
    rng = np.random.default_rng(5)
    rates = {name: 0.1 * (k + 1) * (-1) ** k for k, name in enumerate(ALL_JOINTS)}
    t = 20.0
    start = t
    for _ in range(60):
        t += 0.02 * (1.0 + rng.uniform(-0.4, 0.4))
        angles = {n: 0.2 + rates[n] * (t - start) for n in ALL_JOINTS}
        rig.send(angles, t)
        last = rig.state_at(t)  # lock-step: no frame is lost
    velocities = joint_field(last, 'velocity')
    for name in ALL_JOINTS:
        assert velocities[name] == pytest.approx(rates[name], abs=2e-3), name


def test_an_occluded_led_makes_only_its_dependent_joints_nan(rig):
    marker = GEOMETRY.marker_of_point[7]  # the left distal joint LED
    rig.send(BENT, 1.0)
    rig.send(BENT, 1.02, untracked={marker})
    msg = rig.state_at(1.02)
    positions = joint_positions(msg)
    velocities = joint_field(msg, 'velocity')
    lost = {n for n, v in positions.items() if math.isnan(v)}
    assert lost == {'left_proximal', 'left_distal'}
    assert {n for n, v in velocities.items() if math.isnan(v)} >= lost
    for name in set(ALL_JOINTS) - lost:
        assert velocities[name] == pytest.approx(0.0, abs=1e-3)


def test_a_malformed_cloud_is_dropped_and_counted_and_the_next_frame_works(rig):
    bad_layout = PointCloud2(height=1, width=1, point_step=12, row_step=12, data=bytes(12))
    bad_layout.fields = [PointField(name=n, offset=4 * i, datatype=PointField.FLOAT32, count=1)
                         for i, n in enumerate('xyz')]
    ids, cond, xyz = marker_frame(BENT, BASE)
    truncated = marker_cloud(ids, cond, xyz, to_stamp(4.0))
    truncated.data = bytes(truncated.data)[:-20]
    duplicated = marker_cloud(np.append(ids, ids[0]), np.append(cond, 1.0),
                              np.vstack([xyz, xyz[:1]]), to_stamp(4.5))
    for cloud in (bad_layout, truncated, duplicated):
        rig.send_cloud(cloud)
    wait_for(lambda: rig.node.counters['malformed'] == 3, TIMEOUT, 'three malformed frames')
    rig.send(BENT, 5.0)
    rig.state_at(5.0)
    assert len(rig.states) == 1
    assert rig.node.counters['frames'] == 1


def test_bytes_that_are_no_point_cloud_are_dropped_and_counted_and_the_next_frame_works(rig):
    # the node takes its markers serialized: a writer of garbage reaches it as bytes
    raw = rig.probe.node.create_publisher(PointCloud2, 'phasespace/markers',
                                          qos_profile_sensor_data)
    wait_for(lambda: raw.get_subscription_count() >= 1, TIMEOUT, 'the estimator to match')
    ids, cond, xyz = marker_frame(BENT, BASE)
    cut = serialize_message(marker_cloud(ids, cond, xyz, to_stamp(4.0)))[:40]
    for data in (b'\x00\x01\x00\x00', cut, bytes(range(200))):
        raw.publish(data)
    wait_for(lambda: rig.node.counters['malformed'] == 3, TIMEOUT, 'three malformed frames')
    rig.send(BENT, 5.0)
    assert joint_positions(rig.state_at(5.0))['elbow'] == pytest.approx(BENT['elbow'],
                                                                        abs=1e-4)
    assert rig.node.counters['frames'] == 1


def test_a_marker_cloud_serialized_another_way_is_read_the_same(rig):
    # the fields in their declared order but with count 0 (as some writers send them), and a
    # long frame_id: not the bytes the fast path expects, so the node deserialises it
    ids, cond, xyz = marker_frame(BENT, BASE)
    cloud = marker_cloud(ids, cond, xyz, to_stamp(7.25), frame_id='phasespace_server_table')
    cloud.fields = [PointField(name=f.name, offset=f.offset, datatype=f.datatype, count=0)
                    for f in cloud.fields]
    rig.send_cloud(cloud)
    positions = joint_positions(rig.state_at(7.25))
    for name in ALL_JOINTS:
        assert wrap_angle(positions[name] - BENT[name]) == pytest.approx(0.0, abs=1e-4)


def test_at_240_hz_the_base_pose_comes_at_its_rate_and_every_joint_state_comes():
    rig = Rig([Parameter('base_pose.rate_hz', value=50.0)])
    try:
        stamps = [10.0 + k / 240.0 for k in range(240)]
        for stamp in stamps:
            rig.send(BENT, stamp)
            rig.state_at(stamp)  # lock-step: no frame is lost
        assert len(rig.states) == 240
        wait_for(lambda: len(rig.poses) >= 49, TIMEOUT, 'the base poses of one second')
        pose_stamps = [to_seconds(m.header.stamp) for m in rig.poses]
        assert len(pose_stamps) in (50, 51)  # one second, both of its ends included
        assert pose_stamps[0] == pytest.approx(10.0)
        assert min(np.diff(pose_stamps)) >= 0.010
        frame_stamps = {round(stamp, 9) for stamp in stamps}
        assert {round(stamp, 9) for stamp in pose_stamps} <= frame_stamps  # frames' stamps
    finally:
        rig.close()


def test_a_frame_stamped_before_the_last_is_dropped_and_counted(rig):
    rig.send(BENT, 2.0)
    rig.state_at(2.0)
    rig.send(BENT, 1.5)
    wait_for(lambda: rig.node.counters['out_of_order'] == 1, TIMEOUT, 'an out-of-order frame')
    rig.send(BENT, 2.02)
    rig.state_at(2.02)
    assert [to_seconds(m.header.stamp) for m in rig.states] == pytest.approx([2.0, 2.02])


def test_after_one_frame_stamped_far_in_the_future_joint_states_resume_by_themselves(rig):
    rig.send(BENT, 2.0)
    rig.state_at(2.0)
    rig.send(BENT, 2_000_000_000.0)   # one frame from a lying source, 63 years ahead
    rig.state_at(2_000_000_000.0)
    for k in range(1, 5):  # older than it: dropped, as long as they could be the stray ones
        rig.send(BENT, 2.0 + 0.02 * k)
        wait_for(lambda k=k: rig.node.counters['out_of_order'] == k, TIMEOUT, f'drop {k}')
    for k in range(5, 30):  # the fifth in a row in order: the stream's time base again
        rig.send(BENT, 2.0 + 0.02 * k)
        rig.state_at(2.0 + 0.02 * k)
    assert rig.node.counters['out_of_order'] == 4
    assert rig.node.counters['time_base_changes'] == 1

    def reports_it():
        for array in list(rig.diagnostics):
            for status in array.status:
                values = {kv.key: kv.value for kv in status.values}
                if values.get('time_base_changes') == '1' and 'time base' in status.message:
                    return status
        return None

    assert wait_for(reports_it, TIMEOUT, 'diagnostics reporting the new time base').level \
        == DiagnosticStatus.WARN


def test_diagnostics_warn_naming_untracked_leds_and_counting_malformed_frames(rig):
    marker = GEOMETRY.marker_of_point[11]
    rig.send(BENT, 1.0, untracked={marker})
    rig.send_cloud(PointCloud2())
    wait_for(lambda: rig.node.counters['malformed'] == 1, TIMEOUT, 'the malformed frame')

    def warning():
        for array in list(rig.diagnostics):
            for status in array.status:
                values = {kv.key: kv.value for kv in status.values}
                if (status.name.startswith('joint_estimator')
                        and status.level == DiagnosticStatus.WARN
                        and values.get('malformed_frames') == '1'
                        and values.get(f'untracked_frames.{marker}') == '1'):
                    return status, values
        return None

    status, values = wait_for(warning, TIMEOUT, 'a WARN status')
    assert values['untracked_now'] == str(marker)
    assert values['frames_estimated'] == '1'
    assert values['frames_received'] == '2'


def test_diagnostics_are_ok_for_a_steady_stream_and_warn_when_it_stops(rig):
    rig.node.set_parameters([Parameter('diagnostics.min_rate_hz', value=0.0)])
    t = 1.0
    rig.send(BENT, t)
    rig.state_at(t)
    count = len(rig.diagnostics)

    def level_after(count, wanted, key=None):
        def find():
            for array in list(rig.diagnostics)[count:]:
                for status in array.status:
                    values = {kv.key: kv.value for kv in status.values}
                    if status.level == wanted and (key is None or values.get(key)):
                        return status
            return None
        return find

    # keep frames coming until an OK status arrives (every window then holds frames)
    def send_and_look():
        nonlocal t
        t += 0.02
        rig.send(BENT, t)
        return level_after(count, DiagnosticStatus.OK, 'capture_rate_hz')()

    ok = wait_for(send_and_look, TIMEOUT, 'an OK status', interval=0.01)
    assert 'frames/s' in ok.message
    values = {kv.key: kv.value for kv in ok.values}
    # frames are stamped 20 ms apart whatever their arrival times
    assert float(values['capture_rate_hz']) == pytest.approx(50.0, rel=1e-6)
    count = len(rig.diagnostics)
    silent = wait_for(level_after(count + 1, DiagnosticStatus.WARN), TIMEOUT,
                      'a WARN for the silent stream')
    assert 'no marker frames' in silent.message


def test_only_the_configured_joints_are_published():
    rig = Rig([Parameter('joints', value=['left_proximal', 'wrist'])])
    try:
        rig.send(BENT, 1.0)
        msg = rig.state_at(1.0)
        assert list(msg.name) == ['left_proximal', 'wrist']
        assert msg.position[0] == pytest.approx(BENT['left_proximal'], abs=1e-4)
        assert msg.position[1] == pytest.approx(BENT['wrist'], abs=1e-4)
    finally:
        rig.close()


def test_dynamic_parameters_are_range_checked_and_geometry_is_read_only(rig):
    node = rig.node
    ok = node.set_parameters([Parameter('velocity.cutoff_hz', value=12.5)])
    assert ok[0].successful
    assert node.get_parameter('velocity.cutoff_hz').value == 12.5
    for bad in (0.0, -3.0, 1e6):
        result = node.set_parameters([Parameter('velocity.cutoff_hz', value=bad)])
        assert not result[0].successful, bad
        assert result[0].reason
    assert node.get_parameter('velocity.cutoff_hz').value == 12.5
    result = node.set_parameters([Parameter('geometry.l0_mm', value=100.0)])
    assert not result[0].successful
    assert node.geometry.l0 == pytest.approx(0.2304)


@pytest.mark.parametrize(('overrides', 'message'), [
    ([Parameter('joints', value=['elbow', 'knee'])], 'knee'),
    ([Parameter('geometry.l2_mm', value=-4.0)], 'l2_mm'),
    ([Parameter('geometry.l2_mm', value='short')], 'l2_mm'),
    ([Parameter('geometry.l9_mm', value=4.0)], 'l9_mm'),
    ([Parameter('base_pose.min_markers', value=5)], 'min_markers'),
    ([Parameter('velocity.cutof_hz', value=5.0)], 'velocity.cutof_hz'),
])
def test_bad_parameters_fail_at_construction_naming_the_key(overrides, message):
    probe = Probe('estimator_bad_params')
    try:
        with pytest.raises(ConfigError, match=message):
            JointEstimator(context=probe.context, parameter_overrides=overrides)
    finally:
        probe.close()


def test_geometry_parameters_override_the_default_file():
    rig = Rig([Parameter('geometry.point_marker_ids.p2', value=42)])
    try:
        assert rig.node.geometry.marker_of_point[2] == 42
        assert rig.node.get_parameter('geometry.l1_mm').value == pytest.approx(38.35)
    finally:
        rig.close()


def test_the_shipped_parameter_file_sets_declared_parameters_only():
    """config/joint_estimator.yaml documents real parameters with the node's defaults."""
    path = config_path('joint_estimator.yaml')
    values = flatten(node_parameters(load_yaml(path), 'joint_estimator', str(path)))
    assert values
    rig = Rig([Parameter(name, value=value) for name, value in values.items()])
    try:
        for name, value in values.items():
            assert rig.node.get_parameter(name).value == value, name
    finally:
        rig.close()
    plain = Probe('estimator_defaults')
    try:
        node = JointEstimator(context=plain.context)
        for name, value in values.items():
            assert node.get_parameter(name).value == value, f'{name}: default differs'
        node.destroy_node()
    finally:
        plain.close()


def test_whole_numbers_are_accepted_for_float_parameters_at_start_up_and_at_run_time():
    rig = Rig([Parameter('velocity.cutoff_hz', value=8), Parameter('geometry.l0_mm', value=231)])
    try:
        node = rig.node
        assert node.get_parameter('velocity.cutoff_hz').value == 8.0
        assert node.geometry.l0 == pytest.approx(0.231)
        result = node.set_parameters([Parameter('velocity.max_gap_s', value=2)])
        assert result[0].successful, result[0].reason
        assert node.get_parameter('velocity.max_gap_s').value == 2.0
        assert node._core.max_gap_s == 2.0
    finally:
        rig.close()


def test_a_run_time_change_out_of_range_is_refused_naming_the_key_and_changes_nothing(rig):
    node = rig.node
    for name, bad in (('velocity.cutoff_hz', 0.0), ('velocity.max_gap_s', 0.0),
                      ('diagnostics.min_rate_hz', -1.0), ('diagnostics.min_rate_hz', 2000.0)):
        before = node.get_parameter(name).value
        result = node.set_parameters([Parameter(name, value=bad)])
        assert not result[0].successful, (name, bad)
        assert name in result[0].reason
        assert node.get_parameter(name).value == before
    assert node._core.cutoff_hz == 5.0 and node._core.max_gap_s == 0.5
    # the diagnostics threshold may be 0 (never WARN on the rate); the filter's may not
    assert node.set_parameters([Parameter('diagnostics.min_rate_hz', value=0.0)])[0].successful
    result = node.set_parameters([Parameter('base_pose.rate_hz', value=10.0)])
    assert not result[0].successful
