"""Recovering a bag whose writer was killed before it closed the bag.

A killed recorder leaves its storage file without ``metadata.yaml`` (and an MCAP file without
its summary). What it had flushed is still there, and so is everything the ``metadata.yaml``
would have held (see :mod:`spot_gripper.bags.storage`): each topic with its type, offered QoS
and type hash (MCAP channel records; the sqlite3 ``topics`` table), and the metadata known at
open, ``custom_data`` (the ``case`` label) and the ROS distribution (the MCAP ``rosbag2``
metadata record; the sqlite3 ``metadata`` table; the latest one wins, as in rosbag2). The
message counts and times follow from the messages themselves.
"""

from dataclasses import dataclass, field
import os
from pathlib import Path
import sqlite3
from typing import Any

from rosbags.interfaces import Qos
from rosbags.rosbag2.errors import ReaderError
from rosbags.rosbag2.metadata import parse_qos

from spot_gripper.bags import mcap
from spot_gripper.bags.storage import (
    MAX_METADATA_BYTES,
    MCAP_METADATA_KEY,
    MCAP_METADATA_NAME,
    BagError,
)
from spot_gripper.bags.writer import BagWriter
from spot_gripper.config import ConfigError, parse_yaml


@dataclass
class _Salvage:
    """What a storage file holds: topics, messages, and the latest metadata written."""

    topics: dict[str, tuple[str, list[Qos]]] = field(default_factory=dict)
    #: (topic, log time ns, publish time ns, data)
    messages: list[tuple[str, int, int, bytes]] = field(default_factory=list)
    metadata: dict[str, Any] = field(default_factory=dict)


def recover_bag(path: str | os.PathLike, output: str | os.PathLike | None = None
                ) -> tuple[Path, dict[str, int]]:
    """Rebuild a bag whose writer was killed before closing it; return (new bag, counts).

    Reads the messages that are complete (MCAP: whole records up to the first truncated one;
    sqlite3: committed rows), the topics with their offered QoS, and the bag's ``custom_data``
    and ROS distribution, and writes them into a new, complete bag at ``output`` (default
    ``<path>_recovered``) with the same storage. The original is left untouched.
    """
    path = Path(path)
    output = Path(output) if output is not None else path.with_name(path.name + '_recovered')
    if not path.exists():
        raise BagError(f'{path} does not exist')
    if not path.is_dir():
        raise BagError(f'{path} is not a directory: a bag is the directory its recorder made')
    files = sorted(path.glob('*.mcap')) + sorted(path.glob('*.db3'))
    if len(files) != 1:
        raise BagError(f'{path}: expected one .mcap or .db3 file, found {len(files)}')
    if output.exists():
        raise BagError(f'{output} exists already; name another output bag')
    storage_file = files[0]
    if storage_file.suffix == '.mcap':
        salvage, storage = _salvage_mcap(storage_file), 'mcap'
    else:
        salvage, storage = _salvage_sqlite3(storage_file), 'sqlite3'
    custom_data = salvage.metadata.get('custom_data')
    with BagWriter(output, storage=storage,
                   custom_data=custom_data if isinstance(custom_data, dict) else None,
                   ros_distro=str(salvage.metadata.get('ros_distro') or '') or None) as bag:
        for topic, (msgtype, qos) in salvage.topics.items():
            bag.add_topic(topic, msgtype, qos)
        for topic, log_time_ns, publish_time_ns, data in sorted(salvage.messages,
                                                                key=lambda m: m[1]):
            bag.write_raw(topic, log_time_ns, data, publish_time_ns)
        counts = dict(bag.counts)
    return output, counts


def _offered_qos(text: str) -> list[Qos]:
    """Return the QoS profiles of a storage's ``offered_qos_profiles`` (none if unreadable)."""
    try:
        return parse_qos(text)
    except (ReaderError, KeyError, TypeError, ValueError):
        return []


def _bag_metadata(text: str) -> dict[str, Any]:
    """Return serialised bag metadata as a mapping (empty if unreadable or out of bounds)."""
    try:
        metadata = parse_yaml(text, 'the bag metadata', MAX_METADATA_BYTES, rcl=False)
    except ConfigError:
        return {}
    return metadata if isinstance(metadata, dict) else {}


def _salvage_mcap(path: Path) -> _Salvage:
    data = memoryview(path.read_bytes())
    records = mcap.iter_records(data[len(mcap.MAGIC):])
    first = next(records, None) if bytes(data[:len(mcap.MAGIC)]) == mcap.MAGIC else None
    if first is None or first[0] != mcap.HEADER or _profile(first[1]) != 'ros2':
        raise BagError(f'{path} is not an MCAP file of a rosbag2 bag')
    salvage = _Salvage()
    schemas: dict[int, str] = {}
    channels: dict[int, tuple[str, str]] = {}
    try:
        _read_mcap_records(records, salvage, schemas, channels, path)
    except mcap.McapFormatError as error:
        raise BagError(f'{path}: {error}') from error
    return salvage


def _profile(body: memoryview) -> str:
    try:
        return mcap.header_profile(body)
    except mcap.McapFormatError:
        return ''


def _read_mcap_records(records, salvage: _Salvage, schemas: dict[int, str],
                       channels: dict[int, tuple[str, str]], path: Path) -> None:
    """Collect topics, messages and metadata from MCAP records (descending into chunks)."""
    for opcode, body in records:
        if opcode == mcap.SCHEMA:
            schema = mcap.parse_schema(body)
            schemas[schema.schema_id] = schema.name
        elif opcode == mcap.CHANNEL:
            channel = mcap.parse_channel(body)
            if channel.schema_id in schemas:
                msgtype = schemas[channel.schema_id]
                channels[channel.channel_id] = (channel.topic, msgtype)
                salvage.topics.setdefault(channel.topic, (msgtype, _offered_qos(
                    channel.metadata.get('offered_qos_profiles', ''))))
        elif opcode == mcap.MESSAGE:
            channel_id, log_time_ns, publish_time_ns, payload = mcap.parse_message(body)
            if channel_id in channels:
                salvage.messages.append((channels[channel_id][0], log_time_ns, publish_time_ns,
                                         payload))
        elif opcode == mcap.CHUNK:
            compression, inner = mcap.parse_chunk(body)
            if compression:
                raise BagError(f'{path}: cannot recover {compression!r}-compressed chunks')
            _read_mcap_records(mcap.iter_records(inner), salvage, schemas, channels, path)
        elif opcode == mcap.METADATA:
            name, pairs = mcap.parse_metadata(body)
            if name == MCAP_METADATA_NAME and MCAP_METADATA_KEY in pairs:
                salvage.metadata = _bag_metadata(pairs[MCAP_METADATA_KEY])


def _salvage_sqlite3(path: Path) -> _Salvage:
    salvage = _Salvage()
    try:
        connection = sqlite3.connect(f'file:{path}?mode=ro', uri=True)
        try:
            connection.row_factory = sqlite3.Row
            topics_by_id = {}
            for row in connection.execute('SELECT * FROM topics ORDER BY id'):
                keys = row.keys()
                qos = row['offered_qos_profiles'] if 'offered_qos_profiles' in keys else ''
                topics_by_id[row['id']] = row['name']
                salvage.topics[row['name']] = (row['type'], _offered_qos(qos or ''))
            tables = {row[0] for row in connection.execute(
                "SELECT name FROM sqlite_master WHERE type = 'table'")}
            if 'metadata' in tables:
                latest = connection.execute(
                    'SELECT metadata FROM metadata ORDER BY id DESC LIMIT 1').fetchone()
                if latest is not None:
                    salvage.metadata = _bag_metadata(latest[0])
            if 'ros_distro' not in salvage.metadata and 'schema' in tables:
                distro = connection.execute('SELECT * FROM schema').fetchone()
                if distro is not None and 'ros_distro' in distro.keys():
                    salvage.metadata['ros_distro'] = distro['ros_distro']
            rows = connection.execute('SELECT topic_id, timestamp, data FROM messages')
            salvage.messages = [(topics_by_id[tid], int(ts), int(ts), bytes(blob))
                                for tid, ts, blob in rows if tid in topics_by_id]
        finally:
            connection.close()
    except sqlite3.DatabaseError as error:
        raise BagError(f'{path}: cannot read the database: {error}') from error
    return salvage
