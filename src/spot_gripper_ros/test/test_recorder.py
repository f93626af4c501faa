"""The recorder executable leaves a whole bag behind when stopped by SIGTERM or SIGINT."""

import io
import json
import signal

from diagnostic_msgs.msg import DiagnosticArray
import pytest
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from rclpy.serialization import deserialize_message
from rosbags.interfaces import QosDurability, QosReliability
from rosbags.rosbag2 import Reader
from rosbags.rosbag2.storage_mcap import McapReader, read_string
from sensor_msgs.msg import JointState, PointCloud2
from std_msgs.msg import Float64
import yaml

from spot_gripper.bags import BagReader, read_joint_states, recover_bag
from spot_gripper.cli import main as spot_gripper
from spot_gripper.config import ConfigError, config_path
from spot_gripper_ros.marker_messages import marker_cloud
from spot_gripper_ros.messages import joint_state, to_stamp
from spot_gripper_ros.processes import NodeProcess, ros_arguments
from spot_gripper_ros.recorder import Recorder
from spot_gripper_ros.suite_description import RECORDED_TOPICS
from spot_gripper_ros.testing import Probe, wait_for

# A reliable publisher keeps only its history depth for late acknowledgements: deep enough
# for every message a test sends.
DEPTH = 100
TIMEOUT = 60.0  # bounded waits, generous for a loaded machine; they end when met
ROS_TYPES = {'/joint_states': JointState, '/actuator_bank/command': JointState,
             '/phasespace/markers': PointCloud2, '/extra/level': Float64,
             '/diagnostics': DiagnosticArray}


def _recorder(bag, **parameters):
    parameters = {'output': str(bag), 'diagnostics_period': 0.1, 'discovery_period': 0.05,
                  **parameters}
    return NodeProcess('recorder', ros_arguments(
        parameters=parameters, params_files=[config_path('recorder.yaml')]),
        log_dir=bag.parent).start()


def _recorded_counts(diagnostics):
    """Return the latest {topic: count} the recorder reported on /diagnostics."""
    for array in reversed(list(diagnostics)):
        for status in array.status:
            if status.name == 'recorder: bag':
                return {kv.key: int(kv.value) for kv in status.values}
    return {}


def _settled_count(diagnostics, topic, timeout=TIMEOUT):
    """Return the recorder's count for ``topic`` once two more reports leave it unchanged."""
    seen = []

    def settled():
        latest = _recorded_counts(diagnostics).get(topic, 0)
        if not seen or seen[-1][1] != latest:
            seen.append((len(diagnostics), latest))
        return latest > 0 and len(diagnostics) >= seen[-1][0] + 2

    wait_for(settled, timeout, f'the count of {topic} to settle')
    return seen[-1][1]


def _assert_clean_exit(recorder):
    """Check that the recorder exits 0 after a signal, having closed its bag."""
    status = recorder.wait(TIMEOUT)
    output = recorder.output()
    assert status == 0, output
    assert 'closed' in output, output

def _read_all(bag):
    """Read every message with rosbags' reader and decode it with rclpy; return per topic."""
    decoded: dict[str, list] = {}
    with Reader(bag) as reader:
        for connection, _, data in reader.messages():
            msg = deserialize_message(bytes(data), ROS_TYPES[connection.topic])
            decoded.setdefault(connection.topic, []).append(msg)
        counts = {c.topic: c.msgcount for c in reader.connections}
    return decoded, counts


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_sigterm_leaves_a_whole_bag_of_everything_received(tmp_path, storage):
    bag = tmp_path / 'run'
    topics = list(RECORDED_TOPICS) + ['extra/level']  # type discovered from the graph
    recorder = _recorder(bag, storage=storage, topics=topics, case='straight_hold_pid')
    count = 20
    try:
        with Probe() as probe:
            diagnostics = probe.subscribe('/diagnostics', DiagnosticArray)
            states = probe.publisher('joint_states', JointState, DEPTH, wait_subscribers=1,
                                     timeout=TIMEOUT)
            commands = probe.publisher('actuator_bank/command', JointState, DEPTH,
                                       wait_subscribers=1, timeout=TIMEOUT)
            markers = probe.publisher('phasespace/markers', PointCloud2,
                                      qos_profile_sensor_data, wait_subscribers=1,
                                      timeout=TIMEOUT)
            level = probe.publisher('extra/level', Float64, DEPTH, wait_subscribers=1,
                                    timeout=TIMEOUT)
            for i in range(count):
                stamp = to_stamp(50.0 + 0.02 * i)
                states.publish(joint_state(['left_proximal'], [0.01 * i], [0.1], stamp=stamp))
                command = JointState(name=['left_proximal'], position=[-0.01 * i])
                command.header.stamp = stamp  # velocity and effort left empty, as others do
                commands.publish(command)
                markers.publish(marker_cloud([1, 2], [1.0, 0.0], [[0.1, 0.2, 0.3]] * 2,
                                             stamp=stamp))
                level.publish(Float64(data=float(i)))
            reliable = ['/joint_states', '/actuator_bank/command', '/extra/level']
            wait_for(lambda: all(_recorded_counts(diagnostics).get(t) == count
                                 for t in reliable), TIMEOUT,
                     f'the recorder to report {count} messages on each reliable topic')
            # best-effort markers may lose a message under load: take what was reported
            markers_recorded = _settled_count(diagnostics, '/phasespace/markers')
        recorder.send_signal(signal.SIGTERM)
        _assert_clean_exit(recorder)
    finally:
        recorder.stop()

    decoded, counts = _read_all(bag)
    for topic in reliable:
        assert counts[topic] == count
    assert counts['/phasespace/markers'] == markers_recorded > 0
    with Reader(bag) as reader:  # the publishers' QoS, for ros2 bag play
        offered = {c.topic: c.ext.offered_qos_profiles for c in reader.connections}
    assert offered['/phasespace/markers'][0].reliability == QosReliability.BEST_EFFORT
    assert offered['/joint_states'][0].reliability == QosReliability.RELIABLE
    assert [m.position[0] for m in decoded['/joint_states']] == pytest.approx(
        [0.01 * i for i in range(count)])
    assert [m.data for m in decoded['/extra/level']] == [float(i) for i in range(count)]
    assert decoded['/phasespace/markers'][0].width == 2
    # The core's reader copes with the empty trailing arrays of the command messages.
    with BagReader(bag) as reader:
        commands = read_joint_states(reader, 'actuator_bank/command')['left_proximal']
        assert not reader.dropped
        assert reader.custom_data == {'case': 'straight_hold_pid'}
    assert commands.position == pytest.approx([-0.01 * i for i in range(count)])
    assert commands.stamp == pytest.approx([50.0 + 0.02 * i for i in range(count)])


@pytest.mark.parametrize(('signum', 'reliability'), [(signal.SIGTERM, 'auto'),
                                                     (signal.SIGINT, 'best_effort')])
def test_a_bag_cut_by_a_signal_mid_stream_still_reads(tmp_path, signum, reliability):
    bag = tmp_path / 'cut'
    recorder = _recorder(bag, storage='mcap', flush_period=0.05, reliability=reliability)
    try:
        with Probe() as probe:
            diagnostics = probe.subscribe('/diagnostics', DiagnosticArray)
            states = probe.publisher('joint_states', JointState, DEPTH, wait_subscribers=1,
                                     timeout=TIMEOUT)
            sent = []

            def publish() -> None:
                sent.append(len(sent))
                states.publish(joint_state(['left_distal'], [float(sent[-1])],
                                           stamp=to_stamp(1.0 + 0.005 * len(sent))))

            probe.node.create_timer(0.005, publish)
            wait_for(lambda: _recorded_counts(diagnostics).get('/joint_states', 0) > 20, TIMEOUT,
                     'the recorder to write messages')
            recorder.send_signal(signum)  # while messages keep coming
            _assert_clean_exit(recorder)
    finally:
        recorder.stop()
    decoded, counts = _read_all(bag)
    positions = [m.position[0] for m in decoded['/joint_states']]
    assert counts['/joint_states'] == len(positions) > 20
    assert positions == sorted(positions)  # in order, none garbled


def test_bad_parameters_fail_at_start_up_naming_them(tmp_path):
    (tmp_path / 'taken').mkdir()
    cases = [(_recorder(tmp_path / 'bad', storage='zip'), 'storage'),
             (_recorder(tmp_path / 'unreliable', reliability='sometimes'), 'reliability'),
             (_recorder(tmp_path / 'typo', stroage='sqlite3'), 'stroage'),
             (_recorder(tmp_path / 'taken'), 'exists')]  # started together: one wait
    for process, reason in cases:
        assert process.wait(TIMEOUT) == 1
        assert reason in process.output()

def test_a_killed_recorder_leaves_what_it_flushed_recoverable(tmp_path):
    bag = tmp_path / 'killed'
    recorder = _recorder(bag, storage='mcap', flush_period=0.05)
    try:
        with Probe() as probe:
            diagnostics = probe.subscribe('/diagnostics', DiagnosticArray)
            states = probe.publisher('joint_states', JointState, DEPTH, wait_subscribers=1,
                                     timeout=TIMEOUT)
            for i in range(30):
                states.publish(joint_state(['left_distal'], [float(i)], stamp=to_stamp(1.0)))
            wait_for(lambda: _recorded_counts(diagnostics).get('/joint_states') == 30, TIMEOUT,
                     'the recorder to write 30 messages')
            reports = len(diagnostics)
            # two status periods later, at least four flush periods have passed
            wait_for(lambda: len(diagnostics) >= reports + 2, TIMEOUT, 'two more status reports')
        recorder.send_signal(signal.SIGKILL)
        assert recorder.wait(TIMEOUT) == -signal.SIGKILL
    finally:
        recorder.stop()
    recovered, counts = recover_bag(bag)
    assert counts['/joint_states'] == 30
    decoded, _ = _read_all(recovered)
    assert [m.position[0] for m in decoded['/joint_states']] == [float(i) for i in range(30)]


def _channel_metadata(bag):
    """Return ``{topic: {key: value}}`` of the MCAP channel records, read by rosbags."""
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


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_a_recorded_bag_carries_the_distro_and_the_publishers_type_hashes(
        tmp_path, storage, monkeypatch):
    monkeypatch.delenv('ROS_DISTRO', raising=False)  # the recorder falls back to jazzy
    bag = tmp_path / 'hashes'
    recorder = _recorder(bag, storage=storage)
    try:
        with Probe() as probe:
            diagnostics = probe.subscribe('/diagnostics', DiagnosticArray)
            states = probe.publisher('joint_states', JointState, DEPTH, wait_subscribers=1,
                                     timeout=TIMEOUT)
            markers = probe.publisher('phasespace/markers', PointCloud2,
                                      qos_profile_sensor_data, wait_subscribers=1,
                                      timeout=TIMEOUT)
            # the hash each publisher announces on the graph, as rosbag2 records it
            announced = {topic: str(probe.node.get_publishers_info_by_topic(topic)[0]
                                    .topic_type_hash)
                         for topic in ('/joint_states', '/phasespace/markers')}
            states.publish(joint_state(['left_proximal'], [0.1], stamp=to_stamp(1.0)))
            markers.publish(marker_cloud([1], [1.0], [[0.1, 0.2, 0.3]], stamp=to_stamp(1.0)))
            wait_for(lambda: _recorded_counts(diagnostics).get('/joint_states') == 1, TIMEOUT,
                     'the recorder to write a joint state')
        recorder.send_signal(signal.SIGINT)
        _assert_clean_exit(recorder)
    finally:
        recorder.stop()
    assert all(h.startswith('RIHS01_') and len(h) == 71 for h in announced.values()), announced
    with Reader(bag) as reader:
        assert reader.ros_distro == 'jazzy'
        digests = {c.topic: c.digest for c in reader.connections}
    for topic, type_hash in announced.items():
        assert digests[topic] == type_hash
    if storage == 'mcap':  # the channel records, as rosbag2_storage_mcap writes them
        channels = _channel_metadata(bag)
        for topic, type_hash in announced.items():
            assert channels[topic]['topic_type_hash'] == type_hash
            assert 'offered_qos_profiles' in channels[topic]


# Each kill: (storage, flush period). A long flush period kills the recorder with messages
# still in memory; what metadata.yaml would have held must be recoverable all the same.
KILLS = [('mcap', 0.05), ('sqlite3', 0.05), ('mcap', 0.5)]


@pytest.mark.parametrize(('storage', 'flush_period'), KILLS)
def test_a_killed_recording_keeps_its_case_and_offered_qos_through_bag_recover(
        tmp_path, storage, flush_period, capsys):
    bag = tmp_path / 'killed'
    recorder = _recorder(bag, storage=storage, flush_period=flush_period,
                         topics=['joint_states', 'gripper/reference', 'phasespace/markers'],
                         case='bent_sine_l1')
    latched = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
    try:
        with Probe() as probe:
            diagnostics = probe.subscribe('/diagnostics', DiagnosticArray)
            states = probe.publisher('joint_states', JointState, DEPTH, wait_subscribers=1,
                                     timeout=TIMEOUT)
            references = probe.publisher('gripper/reference', JointState, latched,
                                         wait_subscribers=1, timeout=TIMEOUT)
            markers = probe.publisher('phasespace/markers', PointCloud2,
                                      qos_profile_sensor_data, wait_subscribers=1,
                                      timeout=TIMEOUT)
            sent = []

            def publish() -> None:  # a reference that steps away, and the joint following it
                k = len(sent)
                sent.append(k)
                stamp = to_stamp(10.0 + 0.02 * k)
                target = 0.0 if k < 10 else -0.3
                references.publish(joint_state(['left_proximal'], [target], stamp=stamp))
                states.publish(joint_state(['left_proximal'], [target + 0.01], stamp=stamp))
                markers.publish(marker_cloud([1], [1.0], [[0.1, 0.2, 0.3]], stamp=stamp))

            probe.node.create_timer(0.01, publish)
            wait_for(lambda: _recorded_counts(diagnostics).get('/joint_states', 0) > 60,
                     TIMEOUT, 'the recorder to write messages')
            reports = len(diagnostics)
            wait_for(lambda: len(diagnostics) >= reports + 2, TIMEOUT, 'two more status reports')
            recorder.send_signal(signal.SIGKILL)  # mid-recording, messages still coming
            assert recorder.wait(TIMEOUT) == -signal.SIGKILL
    finally:
        recorder.stop()
    assert not (bag / 'metadata.yaml').exists()

    assert spot_gripper(['bag-recover', str(bag)]) == 0
    recovered = tmp_path / 'killed_recovered'
    metadata = yaml.safe_load((recovered / 'metadata.yaml').read_text(encoding='utf-8'))
    assert metadata['rosbag2_bagfile_information']['custom_data'] == {'case': 'bent_sine_l1'}
    with Reader(recovered) as reader:  # the independent reader
        assert reader.ros_distro == 'jazzy'
        offered = {c.topic: c.ext.offered_qos_profiles for c in reader.connections}
        assert reader.message_count > 0
    reference_qos, = offered['/gripper/reference']
    assert reference_qos.reliability == QosReliability.RELIABLE
    assert reference_qos.durability == QosDurability.TRANSIENT_LOCAL
    assert offered['/joint_states'][0].reliability == QosReliability.RELIABLE
    assert offered['/phasespace/markers'][0].reliability == QosReliability.BEST_EFFORT

    capsys.readouterr()
    assert spot_gripper(['analyze', str(recovered), '--out', str(tmp_path / 'report'),
                         '--no-figures', '--min-steady', '0.1', '--json']) == 0
    report = json.loads(capsys.readouterr().out)
    assert list(report['cases']) == ['bent_sine_l1']


def test_whole_numbers_are_accepted_for_the_periods_and_every_parameter_is_fixed(tmp_path):
    bag = tmp_path / 'in_process'
    with Probe('recorder_params_probe') as probe:
        node = probe.host(Recorder, parameter_overrides=[
            Parameter('output', value=str(bag)), Parameter('flush_period', value=2),
            Parameter('diagnostics_period', value=0), Parameter('topics', value=['level'])])
        assert node.get_parameter('flush_period').value == 2.0
        assert node.get_parameter('diagnostics_period').value == 0.0
        result = node.set_parameters([Parameter('case', value='later')])[0]
        assert not result.successful
        # the bag is made once the node spins
        wait_for(lambda: (bag / 'in_process.mcap').exists(), TIMEOUT, 'the bag to be made')
    assert (bag / 'metadata.yaml').is_file()


@pytest.mark.parametrize(('name', 'value', 'message'), [
    ('queue_depth', 0, "'queue_depth' = 0 is out of range: must be >= 1"),
    ('flush_period', 0.001, "'flush_period' = 0.001 is out of range: must be >= 0.01"),
    ('storage', 'zip', "'storage' must be one of"),
    ('topics', [1, 2], r"'topics\[0\]' must be a string"),
])
def test_a_bad_value_fails_in_process_naming_the_key(tmp_path, name, value, message):
    with Probe('recorder_bad_probe') as probe, pytest.raises(ConfigError, match=message):
        probe.host(Recorder, parameter_overrides=[
            Parameter('output', value=str(tmp_path / 'never')), Parameter(name, value=value)])
    assert not (tmp_path / 'never').exists()
