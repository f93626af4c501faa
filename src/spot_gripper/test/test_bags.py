"""Bags written by spot_gripper.bags read back whole, also with rosbags' own reader."""

import io
import math
import shutil
import sqlite3

import numpy as np
import pytest
from rosbags.interfaces import (
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)
from rosbags.rosbag2 import CompressionFormat, CompressionMode, Reader, StoragePlugin, Writer
from rosbags.rosbag2.storage_mcap import McapReader, read_string
import yaml

from spot_gripper.bags import (
    STORAGES,
    BagError,
    BagReader,
    BagWriter,
    iter_messages,
    joint_state_message,
    read_joint_run,
    read_joint_states,
    read_stamp_topics,
    read_stamps,
    write_joint_run,
)
from spot_gripper.bags.runs import cdr_header_stamp, hold
from spot_gripper.bags.storage import TYPESTORE
from spot_gripper.cli import main

JOINTS = ['left_proximal', 'left_distal']


def _write_run(path, storage, count=50, flush_every=0):
    with BagWriter(path, storage=storage, custom_data={'case': 'straight_hold_pid'}) as bag:
        bag.add_topic('/joint_states', 'sensor_msgs/msg/JointState')
        bag.add_topic('/gripper/reference', 'sensor_msgs/msg/JointState')
        for i in range(count):
            stamp = 100.0 + 0.02 * i
            bag.write('/joint_states', int((stamp + 0.001) * 1e9), joint_state_message(
                JOINTS, [0.01 * i, -0.01 * i], velocity=[0.5, -0.5], stamp=stamp))
            bag.write('/gripper/reference', int((stamp + 0.002) * 1e9),
                      joint_state_message(JOINTS[:1], [0.02 * i], stamp=stamp))
            if flush_every and i % flush_every == 0:
                bag.flush()
    return path


@pytest.mark.parametrize('storage', STORAGES)
def test_round_trip_reads_back_whole_with_the_independent_reader(tmp_path, storage):
    path = _write_run(tmp_path / 'run', storage, flush_every=7)
    with Reader(path) as reader:
        assert reader.message_count == 100
        assert {c.topic: c.msgtype for c in reader.connections} == {
            '/joint_states': 'sensor_msgs/msg/JointState',
            '/gripper/reference': 'sensor_msgs/msg/JointState'}
        positions = []
        for connection, _, data in reader.messages():
            msg = TYPESTORE.deserialize_cdr(data, connection.msgtype)
            if connection.topic == '/joint_states':
                positions.append(msg.position[0])
    np.testing.assert_allclose(positions, 0.01 * np.arange(50))
    with BagReader(path) as bag:
        assert bag.storage == storage
        assert bag.custom_data == {'case': 'straight_hold_pid'}


@pytest.mark.parametrize('storage', STORAGES)
def test_read_joint_states_gives_arrays_per_joint_with_both_times(tmp_path, storage):
    path = _write_run(tmp_path / 'run', storage)
    series = read_joint_states(path, 'joint_states')
    assert set(series) == set(JOINTS)
    distal = series['left_distal']
    assert len(distal) == 50
    np.testing.assert_allclose(distal.position, -0.01 * np.arange(50))
    np.testing.assert_allclose(distal.velocity, -0.5)
    assert np.isnan(distal.effort).all()
    np.testing.assert_allclose(distal.stamp, 100.0 + 0.02 * np.arange(50), atol=1e-9)
    np.testing.assert_allclose(distal.receive_time - distal.stamp, 0.001, atol=1e-6)
    reference = read_joint_states(path, '/gripper/reference', joints=['left_proximal'])
    np.testing.assert_allclose(reference['left_proximal'].position, 0.02 * np.arange(50))


def test_read_stamps_and_the_generic_iterator(tmp_path):
    path = _write_run(tmp_path / 'run', 'mcap', count=5)
    stamps, received = read_stamps(path, 'gripper/reference')
    np.testing.assert_allclose(received - stamps, 0.002, atol=1e-6)
    items = list(iter_messages(path))
    assert [m.topic for m in items[:2]] == ['/joint_states', '/gripper/reference']
    assert all(items[i].receive_time <= items[i + 1].receive_time for i in range(9))


def test_trailing_cdr_padding_from_other_writers_is_repaired_and_counted(tmp_path):
    # A JointState ending in an empty float64 array, as rclpy serialises it: 4 bytes of
    # alignment padding after the last length that rosbags' strict reader rejects.
    message = joint_state_message(['left_proximal'], [0.25])
    message.effort = np.zeros(0)
    exact = bytes(TYPESTORE.serialize_cdr(message, 'sensor_msgs/msg/JointState'))
    with BagWriter(tmp_path / 'padded', storage='sqlite3') as bag:
        bag.add_topic('/joint_states', 'sensor_msgs/msg/JointState')
        bag.write_raw('/joint_states', 1, exact + b'\x00' * 4)
        bag.write_raw('/joint_states', 2, exact)
        bag.write_raw('/joint_states', 3, b'\x00\x01\x00\x00' + b'\xff' * 3)  # garbage
    with BagReader(tmp_path / 'padded') as reader:
        series = read_joint_states(reader)
        assert reader.repaired == {'/joint_states': 1}
        assert reader.dropped == {'/joint_states': 1}
    np.testing.assert_allclose(series['left_proximal'].position, [0.25, 0.25])
    assert np.isnan(series['left_proximal'].effort).all()


def test_relative_topic_names_resolve_and_missing_ones_are_named(tmp_path):
    with BagWriter(tmp_path / 'ns', storage='mcap') as bag:
        bag.add_topic('/robot1/joint_states', 'sensor_msgs/msg/JointState')
        bag.write('/robot1/joint_states', 5, joint_state_message(['elbow'], [1.0]))
    with BagReader(tmp_path / 'ns') as reader:
        assert reader.resolve('joint_states') == '/robot1/joint_states'
        assert reader.find_topic('phasespace/markers') is None
        with pytest.raises(BagError, match='phasespace/markers'):
            read_stamps(reader, 'phasespace/markers')


def test_bad_uses_fail_clearly(tmp_path):
    with pytest.raises(BagError, match='storage'):
        BagWriter(tmp_path / 'x', storage='rosbag1')
    with BagWriter(tmp_path / 'once') as bag:
        with pytest.raises(BagError, match='not a ROS 2 Jazzy type'):
            bag.add_topic('/t', 'my_msgs/msg/Nothing')
        with pytest.raises(BagError, match='was not added'):
            bag.write_raw('/t', 0, b'')
    with pytest.raises(BagError, match='cannot create'):
        BagWriter(tmp_path / 'once').open()
    (tmp_path / 'empty').mkdir()
    with pytest.raises(BagError, match='metadata.yaml'):
        BagReader(tmp_path / 'empty').open()
    with pytest.raises(ValueError, match='2 names'):
        joint_state_message(['a', 'b'], [1.0])
    assert math.isnan(joint_state_message(['a'], [1.0]).velocity[0])


def test_hold_is_a_zero_order_hold_optionally_strict():
    times, values = np.array([1.0, 2.0, 3.0]), np.array([10.0, 20.0, 30.0])
    np.testing.assert_array_equal(hold(times, values, [0.5, 1.0, 2.5, 9.0]),
                                  [np.nan, 10.0, 20.0, 30.0])
    np.testing.assert_array_equal(hold(times, values, [1.0, 2.0, 2.5], strict=True),
                                  [np.nan, 10.0, 20.0])


def test_a_joint_run_aligns_reference_and_command_as_the_controller_saw_them(tmp_path):
    t = 0.02 * np.arange(6)
    reference = np.array([0.0, 0.0, -0.1, -0.2, -0.3, -0.4])
    measured = reference + 0.01
    command = reference - 0.05
    bag = write_joint_run(tmp_path / 'run', 'left_proximal', t, reference, measured,
                          command=command, storage='sqlite3', start_time_s=50.0,
                          estimate_delay_s=0.004, command_delay_s=0.002)
    run = read_joint_run(bag, 'left_proximal')
    # t = 0 is the first reference's receipt, just before the first measurement's
    np.testing.assert_allclose(run.t, t + 1e-4, atol=1e-7)
    np.testing.assert_allclose(run.stamp, 50.0 + t, atol=1e-7)
    np.testing.assert_allclose(run.measured, measured)
    np.testing.assert_allclose(run.reference, reference)
    # the command in force at sample k answered sample k - 1
    np.testing.assert_allclose(run.command[1:], command[:-1])
    assert np.isnan(run.command[0])
    bare = read_joint_run(write_joint_run(tmp_path / 'bare', 'left_proximal', t, reference,
                                          measured), 'left_proximal')
    assert np.isnan(bare.command).all()


@pytest.mark.parametrize(('version', 'storage', 'compression'), [
    (8, StoragePlugin.SQLITE3, None),                # Humble/Iron-era metadata
    (9, StoragePlugin.MCAP, CompressionMode.STORAGE),  # zstd-compressed MCAP chunks
    (9, StoragePlugin.SQLITE3, CompressionMode.MESSAGE),  # --compression-mode message
    (9, StoragePlugin.MCAP, CompressionMode.FILE),
])
def test_bags_as_other_writers_make_them_read_the_same(tmp_path, version, storage, compression):
    writer = Writer(tmp_path / 'other', version=version, storage_plugin=storage)
    if compression is not None:
        writer.set_compression(compression, CompressionFormat.ZSTD)
    with writer:
        connection = writer.add_connection('/joint_states', 'sensor_msgs/msg/JointState',
                                           typestore=TYPESTORE)
        for i in range(5):
            message = joint_state_message(['left_proximal'], [0.1 * i], stamp=10.0 + i)
            writer.write(connection, int((10.0 + i) * 1e9),
                         TYPESTORE.serialize_cdr(message, 'sensor_msgs/msg/JointState'))
    series = read_joint_states(tmp_path / 'other')['left_proximal']
    np.testing.assert_allclose(series.position, 0.1 * np.arange(5))
    np.testing.assert_allclose(series.stamp, series.receive_time)


@pytest.mark.parametrize('storage', STORAGES)
def test_a_bag_whose_writer_died_is_recovered_up_to_its_last_flush(tmp_path, storage):
    cut = tmp_path / 'cut'
    with BagWriter(tmp_path / 'live', storage=storage) as bag:
        bag.add_topic('/joint_states', 'sensor_msgs/msg/JointState')
        for i in range(30):
            bag.write('/joint_states', 1000 + i, joint_state_message(['wrist'], [float(i)]))
            if i == 19:
                bag.flush()
                # what a kill at this moment leaves on disk: the storage file, no metadata
                shutil.copytree(tmp_path / 'live', cut)
    storage_file = next(cut.iterdir())
    if storage == 'mcap':
        with storage_file.open('ab') as stream:  # and a record cut short
            stream.write(b'\x05' + (500).to_bytes(8, 'little') + b'\x00' * 40)
    with pytest.raises(BagError, match='metadata.yaml'):
        BagReader(cut).open()
    assert main(['bag-recover', str(cut), '--json']) == 0
    recovered = tmp_path / 'cut_recovered'
    with Reader(recovered) as reader:
        assert reader.message_count == 20
    np.testing.assert_allclose(read_joint_states(recovered)['wrist'].position, np.arange(20))
    assert main(['bag-recover', str(tmp_path / 'nothing')]) == 1


def test_a_joint_run_keeps_the_capture_spacing_when_receive_times_are_coarse(tmp_path):
    # A simulated clock that ticks every 0.1 s: five 50 Hz frames share each receive time.
    with BagWriter(tmp_path / 'coarse') as bag:
        bag.add_topic('/joint_states', 'sensor_msgs/msg/JointState')
        for k in range(50):
            capture = 10.0 + 0.02 * k
            received = math.ceil(capture / 0.1 + 1e-9) * 0.1
            bag.write('/joint_states', int(round(received * 1e9)),
                      joint_state_message(['elbow'], [0.01 * k], stamp=capture))
    run = read_joint_run(tmp_path / 'coarse', 'elbow')
    np.testing.assert_allclose(np.diff(run.t), 0.02, atol=1e-9)
    np.testing.assert_allclose(run.measured, 0.01 * np.arange(50))


@pytest.mark.parametrize('little_endian', [True, False])
def test_the_header_stamp_is_read_from_the_bytes_without_decoding(little_endian):
    message = joint_state_message(['elbow'], [1.0], stamp=1234.000056789)
    data = TYPESTORE.serialize_cdr(message, 'sensor_msgs/msg/JointState',
                                   little_endian=little_endian)
    assert cdr_header_stamp(data) == pytest.approx(1234.000056789, abs=1e-9)
    assert math.isnan(cdr_header_stamp(b'\x00\x01\x00\x00'))


def test_stamps_of_a_topic_without_header_are_nan(tmp_path):
    types = TYPESTORE.types
    with BagWriter(tmp_path / 'plain') as bag:
        bag.add_topic('/level', 'std_msgs/msg/Float64')
        bag.add_topic('/joint_states', 'sensor_msgs/msg/JointState')
        bag.write('/level', 5_000_000_000, types['std_msgs/msg/Float64'](data=1.0))
        bag.write('/joint_states', 6_000_000_000, joint_state_message(['a'], [0.0], stamp=2.5))
    series = read_stamp_topics(tmp_path / 'plain', ['level', 'joint_states'])
    assert np.isnan(series['level'][0]).all() and list(series['level'][1]) == [5.0]
    assert list(series['joint_states'][0]) == [2.5]


def _mcap_channel_metadata(bag):
    """Return ``{topic: {key: value}}`` of a closed MCAP file's channels, read by rosbags."""
    reader = McapReader(next(bag.glob('*.mcap')))
    reader.open()
    try:
        result = {}
        for channel in reader.channels.values():
            stream, pairs = io.BytesIO(channel.metadata), {}
            while stream.tell() < len(channel.metadata):
                key = read_string(stream)
                pairs[key] = read_string(stream)
            result[channel.topic] = pairs
        return result
    finally:
        reader.close()


LATCHED = Qos(QosHistory.KEEP_LAST, 1, QosReliability.RELIABLE, QosDurability.TRANSIENT_LOCAL,
              QosTime(2147483647, 4294967295), QosTime(2147483647, 4294967295),
              QosLiveliness.AUTOMATIC, QosTime(2147483647, 4294967295), False)


@pytest.mark.parametrize(('environment', 'distro'), [(None, 'jazzy'), ('kilted', 'kilted')])
@pytest.mark.parametrize('storage', STORAGES)
def test_a_bag_names_its_distro_and_type_hashes_as_rosbag2_jazzy_does(
        tmp_path, monkeypatch, storage, environment, distro):
    if environment is None:
        monkeypatch.delenv('ROS_DISTRO', raising=False)
    else:
        monkeypatch.setenv('ROS_DISTRO', environment)
    path = tmp_path / 'run'
    with BagWriter(path, storage=storage) as bag:
        bag.add_topic('/gripper/reference', 'sensor_msgs/msg/JointState', [LATCHED])
        bag.add_topic('/level', 'std_msgs/msg/Float64')
        bag.write('/gripper/reference', 1, joint_state_message(['a'], [0.5]))
    with Reader(path) as reader:  # the independent reader, from metadata.yaml
        assert reader.ros_distro == distro
        digests = {c.topic: c.digest for c in reader.connections}
        qos = {c.topic: c.ext.offered_qos_profiles for c in reader.connections}
    # RIHS01: sha256 of the type description, as Jazzy's rosidl computes it for the type
    assert digests == {'/gripper/reference': TYPESTORE.hash_rihs01('sensor_msgs/msg/JointState'),
                       '/level': TYPESTORE.hash_rihs01('std_msgs/msg/Float64')}
    assert digests['/level'].startswith('RIHS01_') and len(digests['/level']) == 71
    assert qos == {'/gripper/reference': [LATCHED], '/level': []}
    assert '&id' not in (path / 'metadata.yaml').read_text(encoding='utf-8')  # plain YAML
    if storage == 'mcap':
        channels = _mcap_channel_metadata(path)
        for topic, type_hash in digests.items():
            assert set(channels[topic]) == {'offered_qos_profiles', 'topic_type_hash'}
            assert channels[topic]['topic_type_hash'] == type_hash
        assert yaml.safe_load(channels['/gripper/reference']['offered_qos_profiles'])[0][
            'durability'] == 'transient_local'
    else:
        connection = sqlite3.connect(next(path.glob('*.db3')))
        try:
            assert connection.execute('SELECT ros_distro FROM schema').fetchone() == (distro,)
        finally:
            connection.close()


@pytest.mark.parametrize('storage', STORAGES)
def test_what_the_metadata_would_hold_is_on_disk_before_close(tmp_path, storage, monkeypatch):
    # A bag whose writer dies before it closed it: topics added, a few messages flushed.
    monkeypatch.setenv('ROS_DISTRO', 'jazzy')
    cut = tmp_path / 'cut'
    with BagWriter(tmp_path / 'live', storage=storage,
                   custom_data={'case': 'bent_sine_l1'}) as bag:
        bag.add_topic('/gripper/reference', 'sensor_msgs/msg/JointState', [LATCHED])
        bag.add_topic('/joint_states', 'sensor_msgs/msg/JointState')
        bag.write('/joint_states', 5, joint_state_message(['a'], [0.5]))
        bag.flush()
        bag.add_topic('/level', 'std_msgs/msg/Float64')  # added after the last flush
        shutil.copytree(tmp_path / 'live', cut)
    assert main(['bag-recover', str(cut)]) == 0
    recovered = tmp_path / 'cut_recovered'
    info = yaml.safe_load((recovered / 'metadata.yaml').read_text(encoding='utf-8'))
    info = info['rosbag2_bagfile_information']
    assert info['custom_data'] == {'case': 'bent_sine_l1'}
    assert info['ros_distro'] == 'jazzy'
    assert info['storage_identifier'] == storage
    topics = {t['topic_metadata']['name']: t for t in info['topics_with_message_count']}
    assert {name: t['message_count'] for name, t in topics.items()} == {
        '/gripper/reference': 0, '/joint_states': 1, '/level': 0}
    with Reader(recovered) as reader:
        qos = {c.topic: c.ext.offered_qos_profiles for c in reader.connections}
        assert reader.message_count == 1
    assert qos['/gripper/reference'] == [LATCHED]
    with BagReader(recovered) as reader:
        assert reader.custom_data == {'case': 'bent_sine_l1'}
