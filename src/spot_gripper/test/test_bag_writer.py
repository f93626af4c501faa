"""A bag whose disk fills reads back; bags as rosbag2 Jazzy writes them (times, index, QoS).

The full disk is real: a tmpfs of 512 KiB mounted in a user and mount namespace of its own
(``unshare -rm``, where the kernel allows unprivileged ones; the test is skipped, saying why,
where it does not), or a file size limit (``RLIMIT_FSIZE``, SIGXFSZ ignored as Python does) on
the writing process, which needs no privilege: the kernel refuses the writes with ``ENOSPC``
or ``EFBIG``. The bags are read back with rosbags' reader and the project's.
"""

import json
import resource
import shutil
import signal
import struct
import subprocess
import sys

import pytest
from rosbags.interfaces import QosReliability
from rosbags.rosbag2 import Reader
import yaml

from spot_gripper.bags import STORAGES, BagError, BagReader, BagWriter
from spot_gripper.bags.storage import INFINITE_QOS_TIME, TYPESTORE
from spot_gripper.cli import main

TIMEOUT = 120.0
TMPFS_BYTES = 512 * 1024
FILE_LIMIT_BYTES = 300_000

# The writing process: 10 kB messages, flushed every 5, until the bag refuses one; then close
# and report. A copy of the bag is made for the test where the tmpfs vanishes with the process.
FILLER = r'''
import json, shutil, sys
from pathlib import Path
from spot_gripper.bags import BagError, BagWriter
from spot_gripper.bags.storage import TYPESTORE
path, storage, copy_to = Path(sys.argv[1]), sys.argv[2], sys.argv[3]
String = TYPESTORE.types['std_msgs/msg/String']
bag = BagWriter(path, storage=storage, custom_data={'case': 'full_disk'}).open()
bag.add_topic('/level', 'std_msgs/msg/String')
written, failure = 0, None
try:
    for i in range(100000):
        bag.write('/level', 1_000_000 + i, String(data=f'{i:08d}' + 'x' * 10000))
        written += 1
        if written % 5 == 0:
            bag.flush()
except BagError as error:
    failure = str(error)
kept = bag.kept['/level']
bag.close()
if copy_to != '-':
    shutil.copytree(path, copy_to)
print(json.dumps({'failure': failure, 'written': written, 'kept': kept}))
'''


def tmpfs_unavailable(tmp_path):
    """Return why a tmpfs cannot be mounted here (None when it can)."""
    if shutil.which('unshare') is None:
        return 'no unshare(1) on this machine'
    probe = tmp_path / 'probe'
    probe.mkdir()
    result = subprocess.run(['unshare', '-rm', 'sh', '-c', f'mount -t tmpfs tmpfs {probe}'],
                            capture_output=True, text=True, timeout=TIMEOUT)
    if result.returncode != 0:
        return f'cannot mount a tmpfs in a user namespace: {result.stderr.strip()}'
    return None


def _limit_file_size():
    resource.setrlimit(resource.RLIMIT_FSIZE, (FILE_LIMIT_BYTES, FILE_LIMIT_BYTES))
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)


def _fill(tmp_path, storage, condition):
    """Run the filler under ``condition``; return (its report, the bag written, the one read)."""
    if condition == 'tmpfs':
        reason = tmpfs_unavailable(tmp_path)
        if reason:
            pytest.skip(reason)
        mount = tmp_path / 'tmpfs'
        mount.mkdir()
        bag, copy = mount / 'bag', tmp_path / 'bag'
        command = ['unshare', '-rm', 'sh', '-c', f'mount -t tmpfs -o size={TMPFS_BYTES} tmpfs '
                   f'{mount} && exec "$@"', 'sh', sys.executable, '-c', FILLER, str(bag),
                   storage, str(copy)]
        result = subprocess.run(command, capture_output=True, text=True, timeout=TIMEOUT)
    else:
        bag = copy = tmp_path / 'bag'
        result = subprocess.run([sys.executable, '-c', FILLER, str(bag), storage, '-'],
                                capture_output=True, text=True, timeout=TIMEOUT,
                                preexec_fn=_limit_file_size)
    assert result.returncode == 0, result.stderr
    return json.loads(result.stdout), bag, copy


# What the kernel says, in the storage's words (sqlite3 names the error its own way).
REASONS = {('tmpfs', 'mcap'): 'No space left on device',
           ('tmpfs', 'sqlite3'): 'database or disk is full',
           ('file size limit', 'mcap'): 'File too large',
           ('file size limit', 'sqlite3'): 'disk I/O error'}


@pytest.mark.parametrize('storage', STORAGES)
@pytest.mark.parametrize('condition', ['tmpfs', 'file size limit'])
def test_a_bag_whose_disk_fills_reads_back_with_what_it_held(tmp_path, storage, condition):
    report, written, bag = _fill(tmp_path, storage, condition)
    assert report['failure'] == f'cannot write bag {written}: {REASONS[condition, storage]}'
    assert 0 < report['kept'] <= report['written']
    with Reader(bag) as reader:  # the independent reader: the metadata and the file agree
        data = [bytes(raw) for _, _, raw in reader.messages()]
        assert reader.message_count == len(data) == report['kept']
    texts = [TYPESTORE.deserialize_cdr(raw, 'std_msgs/msg/String').data for raw in data]
    assert [int(text[:8]) for text in texts] == list(range(report['kept']))
    assert all(len(text) == 10008 for text in texts)
    with BagReader(bag) as reader:
        assert reader.custom_data == {'case': 'full_disk'}
        assert reader.message_counts == {'/level': report['kept']}
    assert sorted(p.name for p in bag.iterdir()) == sorted(
        ['metadata.yaml', f'bag.{"mcap" if storage == "mcap" else "db3"}'])


@pytest.mark.parametrize('storage', STORAGES)
def test_a_bag_that_cannot_be_created_is_refused_and_leaves_nothing(tmp_path, storage):
    (tmp_path / 'taken').mkdir()
    (tmp_path / 'a_file').write_text('not a folder')
    for path, reason in [(tmp_path / 'taken', 'it exists already'),
                         (tmp_path / 'a_file' / 'bag', 'Not a directory')]:
        with pytest.raises(BagError, match=reason):
            BagWriter(path, storage=storage).open()
    # a disk that takes no byte: the folder is made, the storage file cannot be
    script = ('import sys; from spot_gripper.bags import BagError, BagWriter\n'
              'try:\n    BagWriter(sys.argv[1], storage=sys.argv[2]).open()\n'
              'except BagError as error:\n    print(error)\n')
    result = subprocess.run([sys.executable, '-c', script, str(tmp_path / 'none'), storage],
                            capture_output=True, text=True, timeout=TIMEOUT,
                            preexec_fn=lambda: resource.setrlimit(resource.RLIMIT_FSIZE, (0, 0)))
    assert result.stdout.startswith(f'cannot create bag {tmp_path / "none"}: '), result
    assert not (tmp_path / 'none').exists()


def _records(data, start, end):
    """Yield ``(opcode, offset, body)`` of the MCAP records in ``data[start:end]``."""
    offset = start
    while offset < end:
        opcode = data[offset]
        (length,) = struct.unpack_from('<Q', data, offset + 1)
        yield opcode, offset, data[offset + 9:offset + 9 + length]
        offset += 9 + length


def _string(body, offset):
    (length,) = struct.unpack_from('<I', body, offset)
    return body[offset + 4:offset + 4 + length].decode(), offset + 4 + length


def _metadata(data, offset):
    """Return ``(name, {key: value})`` of the MCAP Metadata record at ``offset`` (one pair)."""
    (length,) = struct.unpack_from('<Q', data, offset + 1)
    body = data[offset + 9:offset + 9 + length]
    name, at = _string(body, 0)
    key, at = _string(body, at + 4)  # after the map's byte length
    return name, {key: _string(body, at)[0]}


def test_an_mcap_bag_indexes_every_metadata_record_and_keeps_the_publish_time(tmp_path):
    path = tmp_path / 'run'
    with BagWriter(path, custom_data={'case': 'bent_sine_l1'}) as bag:
        bag.add_topic('/level', 'std_msgs/msg/Float64')
        level = TYPESTORE.types['std_msgs/msg/Float64']
        for i in range(3):
            bag.write_raw('/level', 2_000 + i, TYPESTORE.serialize_cdr(
                level(data=float(i)), 'std_msgs/msg/Float64'), publish_time_ns=1_000 + i)
    data = (path / 'run.mcap').read_bytes()
    # the Footer names the summary; its Metadata Index records name every Metadata record
    summary_start, summary_offsets = struct.unpack_from('<QQ', data, len(data) - 8 - 20)
    indexed, statistics = [], []
    for opcode, _, body in _records(data, summary_start, summary_offsets):
        if opcode == 0x0D:
            offset, length = struct.unpack_from('<QQ', body)
            indexed.append((offset, length, _string(body, 16)[0]))
        elif opcode == 0x0B:
            statistics.append(struct.unpack_from('<QHIIII', body))
    written = [(offset, 9 + len(body)) for opcode, offset, body in _records(
        data, 8, summary_start) if opcode == 0x0C]
    assert len(written) == 2  # at open, at close: as rosbag2 Jazzy writes them
    assert [(o, n) for o, n, _ in indexed] == written
    assert {name for _, _, name in indexed} == {'rosbag2'}
    (message_count, _, _, _, metadata_count, _), = statistics
    assert (message_count, metadata_count) == (3, 2)
    at_open, at_close = (yaml.safe_load(_metadata(data, o)[1]['serialized_metadata'])
                         for o, _ in written)
    assert at_open['custom_data'] == at_close['custom_data'] == {'case': 'bent_sine_l1'}
    assert (at_open['message_count'], at_close['message_count']) == (0, 3)
    # messages keep their log and publish times, also through bag-recover
    assert _message_times(data) == [(2_000 + i, 1_000 + i) for i in range(3)]
    with Reader(path) as reader:
        assert [t for _, t, _ in reader.messages()] == [2_000, 2_001, 2_002]
    cut = tmp_path / 'cut'
    shutil.copytree(path, cut)
    (cut / 'metadata.yaml').unlink()
    assert main(['bag-recover', str(cut)]) == 0
    recovered = (tmp_path / 'cut_recovered' / 'cut_recovered.mcap').read_bytes()
    assert _message_times(recovered) == [(2_000 + i, 1_000 + i) for i in range(3)]


def _message_times(data):
    """Return ``(log time, publish time)`` of every Message record in the file's chunks."""
    summary_start = struct.unpack_from('<Q', data, len(data) - 8 - 20)[0] or len(data)
    times = []
    for opcode, _, body in _records(data, 8, summary_start):
        if opcode == 0x06:
            (size,) = struct.unpack_from('<Q', body, 16)
            compression, at = _string(body, 28)
            assert compression == ''
            for inner, _, message in _records(body, at + 8, at + 8 + size):
                if inner == 0x05:
                    times.append(struct.unpack_from('<QQ', message, 6))
    return times


def test_campaign_bags_name_the_qos_the_nodes_offer(tmp_path):
    out = tmp_path / 'campaign'
    assert main(['campaign', '--trials', '1', '--duration', '31', '--arms', 'straight',
                 '--controllers', 'none', '--out', str(out), '--bags']) == 0
    (bag,) = sorted((out / 'bags').iterdir())
    with Reader(bag) as reader:
        offered = {c.topic: c.ext.offered_qos_profiles for c in reader.connections}
    assert set(offered) == {'/gripper/reference', '/joint_states', '/actuator_bank/command'}
    for profiles in offered.values():
        (qos,) = profiles
        assert qos.reliability == QosReliability.RELIABLE
        assert qos.deadline == qos.lifespan == INFINITE_QOS_TIME
    metadata = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    deadline = metadata['topics_with_message_count'][0]['topic_metadata'][
        'offered_qos_profiles'][0]['deadline']
    assert deadline == {'sec': 9223372036, 'nsec': 854775807}  # as rosbag2 Jazzy writes it


def test_a_metadata_yaml_alias_bomb_is_refused_before_rosbags_reads_it(tmp_path):
    with BagWriter(tmp_path / 'bag') as bag:
        bag.add_topic('/level', 'std_msgs/msg/Float64')
    metadata = tmp_path / 'bag' / 'metadata.yaml'
    lines = ['x0: &x0 [' + ', '.join(['1'] * 10) + ']']
    lines += [f'x{k}: &x{k} [' + ', '.join([f'*x{k - 1}'] * 10) + ']' for k in range(1, 9)]
    metadata.write_text(metadata.read_text() + '\n'.join(lines) + '\n')
    with pytest.raises(BagError, match=r'unreadable metadata.yaml \(.*line \d+: YAML aliases'):
        BagReader(tmp_path / 'bag').open()
