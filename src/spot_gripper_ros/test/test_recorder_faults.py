"""The recorder on a full disk, on a bag it cannot make, and on one or two signals.

A failed recording is a failed exit: ERROR on ``/diagnostics``, the bag closed with what it
held (read back with rosbags' reader), exit 1 with one line. The full disk is real: a file
size limit set on the running recorder (``prlimit``, ``RLIMIT_FSIZE``; Python ignores
SIGXFSZ, so the kernel refuses the writes with ``EFBIG``), which needs no privilege, or a
tmpfs of 1 MiB in a user and mount namespace of the recorder's own (``unshare -rm``, where the
kernel allows it; skipped, saying why, where not), which the kernel fills (``ENOSPC``).
"""

import contextlib
import resource
import shutil
import signal
import subprocess

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
import pytest
from rclpy.impl.implementation_singleton import rclpy_implementation
from rclpy.qos import qos_profile_sensor_data
from rclpy.serialization import deserialize_message
from rosbags.rosbag2 import Reader
from sensor_msgs.msg import JointState, PointCloud2
import yaml

from spot_gripper.bags import BagReader
from spot_gripper.bags.mcap import CHUNK, MAGIC, MESSAGE, iter_records, parse_chunk, parse_message
from spot_gripper.config import config_path
from spot_gripper_ros.marker_messages import marker_cloud
from spot_gripper_ros.messages import joint_state, to_stamp
from spot_gripper_ros.processes import NodeProcess, executable_path, ros_arguments
from spot_gripper_ros.testing import Probe, wait_for

TIMEOUT = 60.0
DEPTH = 100
TMPFS = '1m'
STORAGE_FILES = {'mcap': 'mcap', 'sqlite3': 'db3'}
#: what a publish raises once the probe has closed under its timer
CLOSED = rclpy_implementation.InvalidHandle
# What the kernel says, in each storage's words.
REASONS = {('file size limit', 'mcap'): 'File too large',
           ('file size limit', 'sqlite3'): 'disk I/O error',
           ('tmpfs', 'mcap'): 'No space left on device',
           ('tmpfs', 'sqlite3'): 'database or disk is full'}


def _arguments(bag, **parameters):
    parameters = {'output': str(bag), 'diagnostics_period': 0.1, 'discovery_period': 0.05,
                  'flush_period': 0.05, 'topics': ['phasespace/markers'], **parameters}
    return ros_arguments(parameters=parameters, params_files=[config_path('recorder.yaml')])


def _tmpfs_unavailable(tmp_path):
    if shutil.which('unshare') is None:
        return 'no unshare(1) on this machine'
    probe = tmp_path / 'probe'
    probe.mkdir()
    result = subprocess.run(['unshare', '-rm', 'sh', '-c', f'mount -t tmpfs tmpfs {probe}'],
                            capture_output=True, text=True, timeout=TIMEOUT)
    if result.returncode != 0:
        return f'cannot mount a tmpfs in a user namespace: {result.stderr.strip()}'
    return None


def _in_tmpfs(mount, options, bag=None, copy=None, fill=False):
    """Return the command that runs the recorder on a tmpfs of its own mounted at ``mount``.

    ``fill``: a file first takes all of its room. ``bag`` is copied to ``copy`` as it is once
    the recorder exits (the tmpfs goes with it).
    """
    script = f'mount -t tmpfs -o {options} tmpfs {mount} && '
    if fill:
        script += f'(cat /dev/zero > {mount}/filler 2>/dev/null; true) && '
    script += '"$@"; status=$?; '
    if bag is not None:
        script += f'cp -a {bag} {copy}; '
    return ['unshare', '-rm', 'sh', '-c', script + 'exit $status', 'sh',
            str(executable_path('recorder'))]


def _recorder_on(tmp_path, condition, storage):
    """Start a recorder whose disk will fill; return (process, bag written, bag to read)."""
    if condition == 'tmpfs':
        reason = _tmpfs_unavailable(tmp_path)
        if reason:
            pytest.skip(reason)
        mount, copy = tmp_path / 'tmpfs', tmp_path / 'bag'
        mount.mkdir()
        bag = mount / 'bag'
        process = NodeProcess('recorder', _arguments(bag, storage=storage), log_dir=tmp_path,
                              command=_in_tmpfs(mount, f'size={TMPFS}', bag, copy))
        return process.start(), bag, copy
    bag = tmp_path / 'bag'
    process = NodeProcess('recorder', _arguments(bag, storage=storage), log_dir=tmp_path)
    return process.start(), bag, bag


def _bag_status(diagnostics):
    return [s for a in list(diagnostics) for s in a.status if s.name == 'recorder: bag']


def _recorded(diagnostics):
    statuses = _bag_status(diagnostics)
    return {kv.key: int(kv.value) for kv in statuses[-1].values} if statuses else {}


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
@pytest.mark.parametrize('condition', ['file size limit', 'tmpfs'])
def test_a_full_disk_is_an_error_a_closed_bag_and_a_failed_exit(tmp_path, condition, storage):
    recorder, written, bag = _recorder_on(tmp_path, condition, storage)
    sent = []
    try:
        with Probe() as probe:
            diagnostics = probe.subscribe('/diagnostics', DiagnosticArray)
            markers = probe.publisher('phasespace/markers', PointCloud2, DEPTH,
                                      wait_subscribers=1, timeout=TIMEOUT)

            def publish() -> None:  # about 20 kB a cloud
                sent.append(len(sent))
                with contextlib.suppress(CLOSED):  # the probe closing under the timer
                    markers.publish(marker_cloud(list(range(1000)), [float(len(sent))] * 1000,
                                                 [[0.1, 0.2, 0.3]] * 1000, stamp=to_stamp(1.0)))

            clouds_timer = probe.node.create_timer(0.01, publish)
            wait_for(lambda: _recorded(diagnostics).get('/phasespace/markers', 0) > 10,
                     TIMEOUT, 'the recorder to write clouds')
            if condition == 'file size limit':  # from now on, about 200 kB more per file
                size = (written / f'bag.{STORAGE_FILES[storage]}').stat().st_size
                limit = size + 200_000
                resource.prlimit(recorder.process.pid, resource.RLIMIT_FSIZE, (limit, limit))
            status = recorder.wait(TIMEOUT)
            wait_for(lambda: any(s.level == DiagnosticStatus.ERROR
                                 for s in _bag_status(diagnostics)), TIMEOUT, 'the ERROR')
            error = next(s for s in _bag_status(diagnostics) if s.level == DiagnosticStatus.ERROR)
            clouds_timer.cancel()
    finally:
        recorder.stop()
    output = recorder.output()
    assert status == 1, output
    assert 'Traceback' not in output and 'Failed to publish' not in output, output
    with Reader(bag) as reader:  # the independent reader; the metadata and the file agree
        clouds = [deserialize_message(bytes(raw), PointCloud2) for _, _, raw in reader.messages()]
        assert reader.message_count == len(clouds) > 10
    line = (f'[recorder] recording failed: cannot write bag {written}: '
            f'{REASONS[condition, storage]}; the bag {written} holds the {len(clouds)} messages '
            'written before and reads back')
    assert output.rstrip().splitlines()[-1] == line, output
    assert error.message == line.removeprefix('[recorder] ')
    first = [cloud.width for cloud in clouds[:1]]
    assert first == [1000] and len(clouds) < len(sent)
    with BagReader(bag) as reader:
        assert reader.message_counts == {'/phasespace/markers': len(clouds)}


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_a_bag_that_cannot_be_made_is_an_error_and_a_failed_exit(tmp_path, storage):
    (tmp_path / 'taken').mkdir()
    (tmp_path / 'a_file').write_text('not a folder')
    cases = [  # (output, command, what the one line says)
        (tmp_path / 'taken', None, f'cannot start: cannot create bag {tmp_path / "taken"}: it '
         'exists already'),
        (tmp_path / 'a_file' / 'bag', None, 'recording failed: cannot create bag '
         f'{tmp_path / "a_file" / "bag"}: Not a directory; no bag was made'),
    ]
    if _tmpfs_unavailable(tmp_path) is None:  # a full disk and a read-only one, at start
        for name, options, fill, reason in (('full', 'size=64k', True, REASONS['tmpfs', storage]),
                                            ('read_only', 'ro', False, 'Read-only file system')):
            mount = tmp_path / name
            mount.mkdir()
            cases.append((mount / 'bag', _in_tmpfs(mount, options, fill=fill),
                          f'recording failed: cannot create bag {mount / "bag"}: {reason}; no '
                          'bag was made'))
    with Probe() as probe:
        diagnostics = probe.subscribe('/diagnostics', DiagnosticArray)
        processes = [NodeProcess('recorder', _arguments(output, storage=storage),
                                 log_dir=tmp_path / str(i), command=command).start()
                     for i, (output, command, _) in enumerate(cases)]
        try:
            statuses = [process.wait(TIMEOUT) for process in processes]
            wait_for(lambda: len([s for s in _bag_status(diagnostics)
                                  if s.level == DiagnosticStatus.ERROR]) == len(cases),
                     TIMEOUT, 'an ERROR from each recorder')
        finally:
            for process in processes:
                process.stop()
    errors = {s.message for s in _bag_status(diagnostics) if s.level == DiagnosticStatus.ERROR}
    for process, status, (_, _, line) in zip(processes, statuses, cases, strict=True):
        log = process.output()
        assert status == 1, log
        assert log.rstrip().splitlines()[-1] == f'[recorder] {line}', log
        assert line.removeprefix('cannot start: ') in errors
        assert 'Traceback' not in log
    assert not (tmp_path / 'a_file' / 'bag').exists()
    assert list((tmp_path / 'taken').iterdir()) == []


@pytest.mark.parametrize(('storage', 'signals'), [
    ('mcap', (signal.SIGINT, signal.SIGINT)), ('sqlite3', (signal.SIGINT, signal.SIGINT)),
    ('mcap', (signal.SIGTERM, signal.SIGINT)), ('mcap', (signal.SIGINT,))])
def test_one_or_two_signals_end_the_recording_cleanly(tmp_path, storage, signals):
    bag = tmp_path / 'bag'
    recorder = NodeProcess('recorder', _arguments(bag, storage=storage,
                                                  topics=['joint_states']),
                           log_dir=tmp_path).start()
    try:
        with Probe() as probe:
            diagnostics = probe.subscribe('/diagnostics', DiagnosticArray)
            states = probe.publisher('joint_states', JointState, DEPTH, wait_subscribers=1,
                                     timeout=TIMEOUT)
            sent = []

            def publish() -> None:
                sent.append(len(sent))
                with contextlib.suppress(CLOSED):  # the probe closing under the timer
                    states.publish(joint_state(['left_distal'], [float(sent[-1])],
                                               stamp=to_stamp(1.0 + 0.005 * len(sent))))

            states_timer = probe.node.create_timer(0.005, publish)
            wait_for(lambda: _recorded(diagnostics).get('/joint_states', 0) > 20, TIMEOUT,
                     'the recorder to write messages')
            for signum in signals:  # as a terminal and a launcher both send one
                recorder.send_signal(signum)
            status = recorder.wait(TIMEOUT)
            states_timer.cancel()
    finally:
        recorder.stop()
    output = recorder.output()
    assert status == 0, output
    assert 'Traceback' not in output and 'Failed to publish' not in output, output
    assert 'closed' in output
    with Reader(bag) as reader:
        positions = [deserialize_message(bytes(raw), JointState).position[0]
                     for _, _, raw in reader.messages()]
        assert reader.message_count == len(positions) > 20
    assert positions == sorted(positions)


def test_publish_time_is_the_source_timestamp_and_infinite_qos_is_written_as_jazzy_does(
        tmp_path):
    bag = tmp_path / 'bag'
    recorder = NodeProcess('recorder', _arguments(bag), log_dir=tmp_path).start()
    try:
        with Probe() as probe:
            diagnostics = probe.subscribe('/diagnostics', DiagnosticArray)
            markers = probe.publisher('phasespace/markers', PointCloud2,
                                      qos_profile_sensor_data, wait_subscribers=1,
                                      timeout=TIMEOUT)
            before = probe.node.get_clock().now().nanoseconds
            for i in range(5):
                markers.publish(marker_cloud([1], [1.0], [[0.1, 0.2, float(i)]],
                                             stamp=to_stamp(1.0)))
            wait_for(lambda: _recorded(diagnostics).get('/phasespace/markers', 0) >= 1,
                     TIMEOUT, 'the recorder to write clouds')
            recorder.send_signal(signal.SIGINT)
            assert recorder.wait(TIMEOUT) == 0, recorder.output()
    finally:
        recorder.stop()
    data = memoryview((bag / 'bag.mcap').read_bytes())  # the project's own MCAP reading
    times = []
    for opcode, body in iter_records(data[len(MAGIC):]):
        if opcode == CHUNK:
            for inner, message in iter_records(parse_chunk(body)[1]):
                if inner == MESSAGE:
                    times.append(parse_message(message)[1:3])
    assert times
    for log_time, publish_time in times:  # sent after `before`, received later
        assert before <= publish_time < log_time < publish_time + 10**9
    metadata = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    (qos,) = metadata['topics_with_message_count'][0]['topic_metadata']['offered_qos_profiles']
    for duration in ('deadline', 'lifespan', 'liveliness_lease_duration'):
        assert qos[duration] == {'sec': 9223372036, 'nsec': 854775807}
    with Reader(bag) as reader:
        assert reader.message_count == len(times)
