"""Marker frames as PointCloud2: packed byte for byte as the layout says, unpacked exactly.

The reference packing here writes each field of a numpy structured array of the documented
layout (x, y, z float32 at 0/4/8, id uint32 at 12, cond float32 at 16, 20 bytes a point) by
name, the way the message was first packed; the conversion must give the same serialised
message and the same arrays back, through a real serialise/deserialise as a subscriber sees it.
"""

import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message
from rosbags.typesys import Stores, get_typestore
from sensor_msgs.msg import JointState, PointCloud2, PointField

from spot_gripper_ros.marker_messages import (
    SerializedMarkerCloud,
    marker_arrays,
    marker_cloud,
    marker_frame_from_cdr,
)
from spot_gripper_ros.messages import (
    SerializedJointState,
    joint_positions,
    joint_state,
    joint_state_fields,
    positions_by_name,
    to_stamp,
)

LAYOUT = np.dtype({'names': ['x', 'y', 'z', 'id', 'cond'],
                   'formats': ['<f4', '<f4', '<f4', '<u4', '<f4'],
                   'offsets': [0, 4, 8, 12, 16], 'itemsize': 20})


def reference_cloud(ids, cond, xyz, stamp, frame_id) -> PointCloud2:
    """Pack a frame field by field in the documented layout."""
    cond = np.asarray(cond, dtype=np.float32)
    xyz = np.asarray(xyz, dtype=np.float32).reshape(-1, 3)
    points = np.zeros(len(cond), dtype=LAYOUT)
    points['id'] = np.asarray(ids, dtype=np.uint32)
    points['cond'] = cond
    for axis, column in zip('xyz', xyz.T, strict=True):
        points[axis] = np.where(cond > 0, column, np.float32(np.nan))
    msg = PointCloud2()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.height, msg.width = 1, len(points)
    msg.fields = [PointField(name=name, offset=LAYOUT.fields[name][1],
                             datatype=PointField.UINT32 if name == 'id' else PointField.FLOAT32,
                             count=1) for name in LAYOUT.names]
    msg.is_bigendian = False
    msg.point_step, msg.row_step = 20, 20 * len(points)
    msg.is_dense = bool((cond > 0).all())
    msg.data = points.tobytes()
    return msg


def frames():
    rng = np.random.default_rng(11)
    for count in (0, 1, 11, 24):
        cond = rng.uniform(-1.0, 2.0, count)
        if count > 2:
            cond[1] = np.nan   # a NaN condition is untracked
            cond[2] = 0.0      # so is cond 0
        ids = rng.integers(0, 2**32, count, dtype=np.uint64).astype(np.uint32)
        ids[:2] = [0, 2**32 - 1][:count]  # the extremes of the id word
        yield ids, cond, rng.normal(0.0, 2.0, (count, 3))
    yield [3, 4], [1.0, 1.0], [[0.1, 0.2, 0.3], [1e-30, -1e30, np.inf]]  # all tracked


def cloud_fields(cloud: PointCloud2) -> tuple:
    """Return every field of ``cloud`` as plain values, the data as bytes."""
    layout = [(f.name, f.offset, f.datatype, f.count) for f in cloud.fields]
    return (cloud.header.stamp.sec, cloud.header.stamp.nanosec, cloud.header.frame_id,
            cloud.height, cloud.width, layout, cloud.is_bigendian, cloud.point_step,
            cloud.row_step, bytes(cloud.data), cloud.is_dense)


@pytest.mark.parametrize('frame', list(frames()), ids=lambda f: f'{len(f[0])}_markers')
def test_a_frame_packs_as_the_layout_and_unpacks_exactly(frame):
    ids, cond, xyz = frame
    stamp = to_stamp(1234.5678)
    packed = marker_cloud(ids, cond, xyz, stamp=stamp, frame_id='phasespace')
    expected = reference_cloud(ids, cond, xyz, stamp, 'phasespace')
    # field by field as read back (rclpy's CDR leaves its padding bytes uninitialised)
    ours, theirs = (deserialize_message(serialize_message(m), PointCloud2)
                    for m in (packed, expected))
    assert cloud_fields(ours) == cloud_fields(theirs)
    received = deserialize_message(serialize_message(packed), PointCloud2)
    for msg in (packed, received):
        got_ids, got_cond, got_xyz = marker_arrays(msg)
        assert got_ids.dtype == np.uint32 and got_cond.dtype == np.float32
        assert got_xyz.dtype == np.float64 and got_xyz.shape == (len(cond), 3)
        np.testing.assert_array_equal(got_ids, np.asarray(ids, dtype=np.uint32))
        np.testing.assert_array_equal(got_cond, np.asarray(cond, dtype=np.float32))
        tracked = np.asarray(cond, dtype=np.float32) > 0
        np.testing.assert_array_equal(
            got_xyz[tracked], np.asarray(xyz, dtype=np.float32).reshape(-1, 3)[tracked])
        assert np.isnan(got_xyz[~tracked]).all()


def test_untracked_markers_come_back_nan_whatever_the_message_carried():
    # a sender that left positions on untracked markers (cond 0, negative, NaN)
    xyz = [[1.0, 2.0, 3.0], [4.0, 5.0, 6.0], [7.0, 8.0, 9.0], [1.5, 2.5, 3.5]]
    msg = reference_cloud([1, 2, 3, 4], [1.0] * 4, xyz, to_stamp(1.0), 'phasespace')
    points = np.frombuffer(bytes(msg.data), dtype=LAYOUT).copy()
    points['cond'][1:] = [0.0, -1.0, np.nan]
    msg.data = points.tobytes()
    _, cond, got = marker_arrays(msg)
    assert cond[:3].tolist() == [1.0, 0.0, -1.0] and np.isnan(cond[3])
    assert got[0].tolist() == [1.0, 2.0, 3.0] and np.isnan(got[1:]).all()


def test_the_arrays_are_the_callers_own():
    msg = marker_cloud([7], [1.0], [[1.0, 2.0, 3.0]])
    ids, cond, xyz = marker_arrays(msg)
    ids[0], cond[0], xyz[0, 0] = 9, -1.0, 0.0
    assert marker_arrays(msg)[0][0] == 7 and marker_arrays(msg)[1][0] == 1.0
    assert marker_arrays(msg)[2][0, 0] == 1.0


def test_a_cloud_of_another_layout_or_size_is_refused():
    msg = marker_cloud([1, 2], [1.0, 1.0], np.zeros((2, 3)))
    short = deserialize_message(serialize_message(msg), PointCloud2)
    short.data = bytes(short.data)[:-4]
    with pytest.raises(ValueError, match='marker cloud: 36 bytes for 2 points'):
        marker_arrays(short)
    other = deserialize_message(serialize_message(msg), PointCloud2)
    other.fields[4].name = 'intensity'
    with pytest.raises(ValueError, match='not a marker cloud'):
        marker_arrays(other)
    with pytest.raises(ValueError, match='2 ids, 1 cond, 2 points'):
        marker_cloud([1, 2], [1.0], np.zeros((2, 3)))


def _same_arrays(left, right):
    for a, b in zip(left, right, strict=True):
        assert a.dtype == b.dtype
        np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize('frame_id', ['', 'p', 'ph', 'phasespace', 'phasespace_table_frame'])
@pytest.mark.parametrize('frame', list(frames()), ids=lambda f: f'{len(f[0])}_markers')
def test_a_serialized_frame_reads_as_the_deserialised_message(frame, frame_id):
    # every frame_id length puts the words at another padding of the CDR stream
    ids, cond, xyz = frame
    stamp = to_stamp(1234.5678)
    data = serialize_message(reference_cloud(ids, cond, xyz, stamp, frame_id))
    read_stamp, *arrays = marker_frame_from_cdr(data)
    assert (read_stamp.sec, read_stamp.nanosec) == (stamp.sec, stamp.nanosec)
    _same_arrays(arrays, marker_arrays(deserialize_message(data, PointCloud2)))


def test_a_serialized_cloud_of_another_encoding_reads_or_fails_as_the_message_does():
    msg = reference_cloud([1, 2], [1.0, 0.0], np.ones((2, 3)), to_stamp(3.0), 'phasespace')
    counted = deserialize_message(serialize_message(msg), PointCloud2)
    for field in counted.fields:
        field.count = 0  # some writers leave count 0: not the expected bytes, still markers
    stamp, *arrays = marker_frame_from_cdr(serialize_message(counted))
    assert stamp.sec == 3
    _same_arrays(arrays, marker_arrays(msg))
    for change, match in ((lambda m: setattr(m, 'is_bigendian', True), 'not a marker cloud'),
                          (lambda m: setattr(m.fields[4], 'name', 'intensity'),
                           'not a marker cloud'),
                          (lambda m: setattr(m, 'width', 3), '40 bytes for 3 points')):
        other = deserialize_message(serialize_message(msg), PointCloud2)
        change(other)
        with pytest.raises(ValueError, match=match):
            marker_arrays(other)
        with pytest.raises(ValueError, match=match):
            marker_frame_from_cdr(serialize_message(other))


@pytest.mark.parametrize('cut', [0, 3, 4, 20, 60, -30, -1])
def test_serialized_bytes_that_are_no_point_cloud_are_a_value_error(cut):
    data = serialize_message(marker_cloud([1, 2], [1.0, 1.0], np.zeros((2, 3))))
    with pytest.raises(ValueError):
        marker_frame_from_cdr(data[:cut])


def test_a_joint_state_serializes_as_one_built_from_lists():
    names = ['a', 'b', 'c']
    built = joint_state(names, [1, 2.5, -3.0], [0.0, float('nan'), 1e300], stamp=to_stamp(2.0))
    listed = JointState(name=names, position=[1.0, 2.5, -3.0],
                        velocity=[0.0, float('nan'), 1e300], effort=[float('nan')] * 3)
    listed.header.stamp = to_stamp(2.0)
    # compared as read back, not byte for byte: rclpy's CDR leaves its padding uninitialised
    ours, theirs = (deserialize_message(serialize_message(m), JointState) for m in (built, listed))
    assert ours.header == theirs.header
    assert list(ours.name) == list(theirs.name)
    for field in ('position', 'velocity', 'effort'):
        np.testing.assert_array_equal(getattr(ours, field), getattr(theirs, field), field)
    with pytest.raises(ValueError, match='position: 2 values for 3 names'):
        joint_state(names, [1.0, 2.0])


@pytest.mark.parametrize('names', [(), ('left_proximal',),
                                   ('left_proximal', 'left_distal', 'right_proximal',
                                    'right_distal'), ('a', 'bc', 'def', 'ghij', 'klmno')])
def test_a_serialized_joint_state_is_the_message_it_replaces(names):
    # every name length pads the float64 positions differently
    template = SerializedJointState(names)
    rng = np.random.default_rng(len(names))
    for seconds in (0.0, 1.5, 1797317409.816419239):
        stamp = to_stamp(seconds)
        positions = list(rng.normal(0.0, 1.0, len(names)))
        if names:
            positions[0] = float('nan')  # a NaN command goes through as NaN
        sent = deserialize_message(template.serialize(stamp, positions), JointState)
        built = joint_state(names, positions, stamp=stamp)
        # rclpy's own serialisation of the message, read back the same way
        expected = deserialize_message(serialize_message(built), JointState)
        assert sent.header == expected.header
        assert sent.name == expected.name == list(names)
        for field in ('position', 'velocity', 'effort'):
            np.testing.assert_array_equal(getattr(sent, field), getattr(expected, field))
        if names:
            assert len(template.serialize(stamp, positions)) == len(serialize_message(built))


@pytest.mark.parametrize('names', [(), ('left_proximal',), ('a', 'bc', 'def')])
def test_a_serialized_joint_state_reads_back_with_an_independent_reader(names):
    # a command naming no joint (nothing moves before a reference) is recorded in bags too;
    # rclpy's own bytes of such a message carry padding that rosbags refuses
    typestore = get_typestore(Stores.ROS2_JAZZY)
    data = SerializedJointState(names).serialize(to_stamp(12.5), [0.25] * len(names))
    msg = typestore.deserialize_cdr(data, 'sensor_msgs/msg/JointState')
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (12, 500_000_000)
    assert list(msg.name) == list(names) and list(msg.position) == [0.25] * len(names)
    assert joint_state_fields(data).name == tuple(names)


@pytest.mark.parametrize('with_velocities, with_efforts', [(True, False), (False, True),
                                                            (True, True)])
@pytest.mark.parametrize('names', [('left_proximal',),
                                   ('shoulder', 'elbow', 'wrist', 'left_proximal',
                                    'left_distal', 'right_proximal', 'right_distal'),
                                   ('a', 'bc', 'def', 'ghij', 'klmno')])
def test_a_serialized_joint_state_with_more_fields_is_the_message_it_replaces(
        names, with_velocities, with_efforts):
    template = SerializedJointState(names, with_velocities, with_efforts)
    rng = np.random.default_rng(len(names))
    for seconds in (0.25, 1797317409.816419239):
        stamp = to_stamp(seconds)
        positions, velocities, efforts = (list(rng.normal(0.0, 1.0, len(names)))
                                          for _ in range(3))
        positions[0] = velocities[-1] = float('nan')  # an untracked joint is NaN
        sent = deserialize_message(template.serialize(
            stamp, positions, velocities if with_velocities else None,
            efforts if with_efforts else None), JointState)
        expected = deserialize_message(serialize_message(joint_state(
            names, positions, velocities if with_velocities else None,
            efforts if with_efforts else None, stamp=stamp)), JointState)
        assert sent.header == expected.header
        assert sent.name == expected.name == list(names)
        for field in ('position', 'velocity', 'effort'):
            np.testing.assert_array_equal(getattr(sent, field), getattr(expected, field))
    with pytest.raises(ValueError, match='with_velocities'):
        template.serialize(stamp, positions)
    with pytest.raises(ValueError, match='with_velocities'):
        SerializedJointState(names).serialize(stamp, positions, velocities, efforts)


@pytest.mark.parametrize('frame_id', ['', 'p', 'phasespace', 'phasespace_table_frame'])
def test_a_serialized_marker_cloud_is_the_message_it_replaces(frame_id):
    clouds = SerializedMarkerCloud(frame_id)
    for number, (ids, cond, xyz) in enumerate(frames()):
        stamp = to_stamp(1000.0 + number / 3.0)
        sent = deserialize_message(clouds.serialize(ids, cond, xyz, stamp), PointCloud2)
        expected = deserialize_message(serialize_message(
            marker_cloud(ids, cond, xyz, stamp=stamp, frame_id=frame_id)), PointCloud2)
        assert cloud_fields(sent) == cloud_fields(expected)
    # the template of a count, used again, carries only this frame
    ids, cond, xyz = [5, 6], [1.0, -1.0], [[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]]
    first = clouds.serialize(ids, [1.0, 1.0], xyz, to_stamp(1.0))
    again = deserialize_message(clouds.serialize(ids, cond, xyz, to_stamp(2.0)), PointCloud2)
    assert deserialize_message(first, PointCloud2).is_dense and not again.is_dense
    assert cloud_fields(again) == cloud_fields(deserialize_message(serialize_message(
        marker_cloud(ids, cond, xyz, stamp=to_stamp(2.0), frame_id=frame_id)), PointCloud2))
    with pytest.raises(ValueError, match='2 ids, 1 cond, 2 points'):
        clouds.serialize([1, 2], [1.0], np.zeros((2, 3)), to_stamp(1.0))


@pytest.mark.parametrize('frame_id', ['', 'j', 'joints_frame'])
@pytest.mark.parametrize('names, positions', [
    ((), ()), (('left_proximal',), (0.5,)), (('a', 'bc', 'def', 'ghij'), (1.0, -2.0, 3.5, 4.25)),
    (('a', 'bc', 'def'), ()), (('a', 'bc'), (1.0, 2.0, 3.0))])
def test_the_fields_of_a_serialized_joint_state_are_the_messages(names, positions, frame_id):
    msg = JointState(name=list(names), position=list(positions))
    msg.header.stamp, msg.header.frame_id = to_stamp(17.125), frame_id
    msg.velocity = [float('nan')] * len(positions)
    data = serialize_message(msg)
    for _ in range(2):  # the names' bytes heard before come from the cache
        fields = joint_state_fields(data)
        back = deserialize_message(data, JointState)
        assert (fields.stamp.sec, fields.stamp.nanosec) == (back.header.stamp.sec,
                                                             back.header.stamp.nanosec)
        assert fields.name == tuple(back.name) == names
        assert fields.position == tuple(back.position) == positions
        by_name = positions_by_name(fields)
        assert by_name.keys() == joint_positions(back).keys()
        np.testing.assert_array_equal(list(by_name.values()),
                                      list(joint_positions(back).values()))


@pytest.mark.parametrize('cut', [0, 3, 10, 20, -9])
def test_serialized_bytes_that_are_no_joint_state_are_a_value_error(cut):
    data = serialize_message(joint_state(['left_proximal', 'left_distal'], [1.0, 2.0]))
    with pytest.raises(ValueError, match='not a serialized JointState'):
        joint_state_fields(data[:cut])
