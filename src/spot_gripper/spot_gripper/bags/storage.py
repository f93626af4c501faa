"""Bag storage: writing rosbag2 bags (MCAP and sqlite3) without a ROS install.

A bag written here is what ``ros2 bag record`` on Jazzy writes (metadata version 9): the
``metadata.yaml`` and the storage file's own copy of it name the ROS distribution
(:func:`bag_ros_distro`), and each topic carries its offered QoS and the RIHS01 hash of its
type's description, in ``metadata.yaml``, in the sqlite3 ``topics`` table and in the MCAP
channel's metadata (``offered_qos_profiles``, ``topic_type_hash``) as rosbag2_storage_mcap
writes them. The storage is ``rosbags``' (its MCAP chunks and sqlite3 tables); this module
writes the metadata.

What a bag's metadata holds is on disk from the moment it is known, not only at close: the
metadata known at open (storage, ``custom_data`` such as the ``case`` label, ROS
distribution) is written into the storage file itself (the MCAP ``rosbag2`` metadata record,
a row of the sqlite3 ``metadata`` table, where rosbag2 keeps the complete one), and each topic
with its QoS and type hash as soon as it is added (the MCAP schema and channel records go to
the file at once, outside the chunks; the sqlite3 rows are committed). A writer that is killed
therefore leaves everything :mod:`spot_gripper.bags.recovery` needs to rebuild the
``metadata.yaml`` it would have written.
"""

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
import math
import os
from pathlib import Path
from typing import Any

from rosbags.interfaces import (
    Connection,
    ConnectionExtRosbag2,
    MessageDefinition,
    MessageDefinitionFormat,
    Qos,
)
from rosbags.rosbag2 import CompressionMode
from rosbags.rosbag2.metadata import dump_qos_v9
from rosbags.rosbag2.storage_mcap import Channel, McapWriter, Schema, write_channel, write_schema
from rosbags.rosbag2.storage_sqlite3 import Sqlite3Writer
from rosbags.typesys import Stores, get_typestore
import yaml

from spot_gripper.bags import mcap
from spot_gripper.stamps import nanoseconds, to_seconds

#: Storage plugins a bag can be written with (``ros2 bag record -s ...``).
STORAGES: tuple[str, ...] = ('mcap', 'sqlite3')

#: The ROS 2 Jazzy message types (definitions and RIHS01 hashes as Jazzy has them).
TYPESTORE = get_typestore(Stores.ROS2_JAZZY)

#: The rosbag2 metadata version written (Jazzy's).
METADATA_VERSION = 9

#: The ROS distribution a bag names when ``ROS_DISTRO`` is not set: the one its types are.
DEFAULT_ROS_DISTRO = 'jazzy'

#: Name of the MCAP metadata record, and the key in it, that hold the bag's metadata.
MCAP_METADATA_NAME = 'rosbag2'
MCAP_METADATA_KEY = 'serialized_metadata'

class BagError(RuntimeError):
    """A bag cannot be opened, written, or lacks what was asked of it."""


@dataclass(frozen=True)
class BagMessage:
    """One decoded message of a bag.

    Attributes
    ----------
    topic
        Fully qualified topic name as recorded (e.g. ``/joint_states``).
    msgtype
        Message type, e.g. ``sensor_msgs/msg/JointState``.
    receive_time
        The bag's log time of the message, s (when the recorder received it).
    message
        The decoded message (a ``rosbags`` message object, fields as in ROS).

    """

    topic: str
    msgtype: str
    receive_time: float
    message: Any


def stamp_seconds(message: Any) -> float:
    """Return ``message.header.stamp`` as float seconds (NaN when it has no header)."""
    header = getattr(message, 'header', None)
    if header is None:
        return math.nan
    return to_seconds(header.stamp)


def seconds_to_ns(seconds: float) -> int:
    """Return float seconds (>= 0) as integer nanoseconds, the bag's time unit."""
    time_ns = nanoseconds(seconds)
    if time_ns < 0:
        raise ValueError(f'a bag time cannot be negative: {seconds!r} s')
    return time_ns


def bag_ros_distro() -> str:
    """Return the ROS distribution a new bag names: ``$ROS_DISTRO``, else ``jazzy``."""
    return os.environ.get('ROS_DISTRO', '').strip() or DEFAULT_ROS_DISTRO


def qos_text(qos: Sequence[Qos]) -> str:
    """Return offered QoS profiles as rosbag2 stores them in a storage file (a YAML list)."""
    return yaml.safe_dump(dump_qos_v9(list(qos)), sort_keys=False).strip()


def metadata_text(metadata: Mapping[str, Any]) -> str:
    """Return bag metadata (the body of ``rosbag2_bagfile_information``) as YAML."""
    return yaml.safe_dump(dict(metadata), sort_keys=False, default_flow_style=False)


def _offered_qos(connection: Connection) -> list[Qos]:
    """Return the QoS profiles of a connection the writer made (always a rosbag2 one)."""
    if not isinstance(connection.ext, ConnectionExtRosbag2):
        raise BagError(f'{connection.topic}: not a rosbag2 connection')
    return connection.ext.offered_qos_profiles


def one_line(error: Exception) -> str:
    """Return an error's message on one line (a YAML or reader error may span several)."""
    return ' '.join(str(error).split())


# --- writing --------------------------------------------------------------------------------


class _McapStorage(McapWriter):
    """rosbags' MCAP storage, with rosbag2's channel metadata and the metadata kept on disk.

    Schemas and channels are written to the file as they are added, outside the chunks (MCAP
    allows both; the summary repeats them); a channel's metadata holds
    ``offered_qos_profiles`` and ``topic_type_hash``.
    """

    def add_msgtype(self, connection: Connection) -> None:
        self.schemas.append(Schema(len(self.schemas) + 1, connection.msgtype, 'ros2msg',
                                   connection.msgdef.data))
        write_schema(self.bio, self.schemas[-1])

    def add_connection(self, connection: Connection, offered_qos_profiles: str) -> None:
        self.channels.append(Channel(
            connection.id, connection.msgtype, connection.topic, 'cdr',
            mcap.encode_pairs({'offered_qos_profiles': offered_qos_profiles,
                               'topic_type_hash': connection.digest})))
        self.channel_stats[connection.id] = 0
        write_channel(self.bio, self.channels[-1], self.schemas)
        self.bio.flush()

    def write_metadata(self, text: str) -> None:
        """Write the bag's metadata as known now into the file."""
        self.bio.write(mcap.metadata_record(MCAP_METADATA_NAME, {MCAP_METADATA_KEY: text}))
        self.bio.flush()

    def flush(self) -> None:
        """Write the open chunk (if it holds messages) and push the file's buffer to disk."""
        if self.chunk.msgs:
            self.close_chunk()
        self.bio.flush()


class _Sqlite3Storage(Sqlite3Writer):
    """rosbags' sqlite3 storage, naming the ROS distribution and committing what it learns."""

    def __init__(self, path: Path, ros_distro: str) -> None:
        super().__init__(path, CompressionMode.NONE)
        self.conn.execute('UPDATE schema SET ros_distro = ?', (ros_distro,))
        self.conn.commit()

    def add_msgtype(self, connection: Connection) -> None:
        super().add_msgtype(connection)
        self.conn.commit()

    def add_connection(self, connection: Connection, offered_qos_profiles: str) -> None:
        super().add_connection(connection, offered_qos_profiles)
        self.conn.commit()

    def write_metadata(self, text: str) -> None:
        """Add the bag's metadata as known now to the ``metadata`` table (the latest counts)."""
        self.conn.execute('INSERT INTO metadata(metadata_version, metadata) VALUES(?, ?)',
                          (METADATA_VERSION, text))
        self.conn.commit()

    def flush(self) -> None:
        """Commit the open transaction."""
        self.conn.commit()


class BagWriter:
    """Write a rosbag2 bag (metadata version 9), message by message.

    Use as a context manager, or :meth:`open` and :meth:`close`. Messages go to the storage as
    they are written; :meth:`flush` pushes what the storage still holds in memory (the open MCAP
    chunk, the open sqlite3 transaction) to the file. The complete ``metadata.yaml`` and the
    MCAP summary are written by :meth:`close`; what is known before (see the module) is on disk
    at once.

    Parameters
    ----------
    path
        The bag directory to create; it must not exist.
    storage
        ``'mcap'`` (default) or ``'sqlite3'``.
    custom_data
        String key/value pairs stored in the bag's metadata (e.g. ``{'case': ...}``).
    ros_distro
        The ROS distribution the metadata names (default :func:`bag_ros_distro`).

    """

    def __init__(self, path: str | os.PathLike, storage: str = 'mcap',
                 custom_data: Mapping[str, str] | None = None,
                 ros_distro: str | None = None) -> None:
        if storage not in STORAGES:
            raise BagError(f'unknown bag storage {storage!r}; expected one of {STORAGES}')
        self.path = Path(path)
        if self.path.exists():
            raise BagError(f'cannot create bag {self.path}: it exists already')
        self.storage = storage
        self.custom_data = {str(k): str(v) for k, v in (custom_data or {}).items()}
        self.ros_distro = ros_distro or bag_ros_distro()
        self._storage: _McapStorage | _Sqlite3Storage | None = None
        self._connections: dict[str, Connection] = {}
        self.counts: dict[str, int] = {}
        self._time_range_ns: tuple[int, int] | None = None

    @property
    def is_open(self) -> bool:
        """Return whether the bag is open for writing."""
        return self._storage is not None

    def open(self) -> 'BagWriter':
        """Create the bag directory and its storage file, with the metadata known; return self."""
        try:
            self.path.mkdir(mode=0o755, parents=True)
            if self.storage == 'mcap':
                self._storage = _McapStorage(self.path, CompressionMode.NONE)
            else:
                self._storage = _Sqlite3Storage(self.path, self.ros_distro)
        except FileExistsError:
            raise BagError(f'cannot create bag {self.path}: it exists already') from None
        except OSError as error:
            raise BagError(f'cannot create bag {self.path}: {error.strerror}') from error
        self._storage.write_metadata(metadata_text(self.metadata()))
        return self

    def add_topic(self, topic: str, msgtype: str, qos: Sequence[Qos] = ()) -> None:
        """Register ``topic`` with ``msgtype`` (e.g. ``sensor_msgs/msg/JointState``)."""
        storage = self._require_open()
        if topic in self._connections:
            raise BagError(f'topic {topic!r} is already in bag {self.path}')
        if msgtype not in TYPESTORE.types:
            raise BagError(f'message type {msgtype!r} of {topic!r} is not a ROS 2 Jazzy type '
                           'known to the bag writer')
        definition, _ = TYPESTORE.generate_msgdef(msgtype, ros_version=2)
        connection = Connection(
            id=len(self._connections) + 1, topic=topic, msgtype=msgtype,
            msgdef=MessageDefinition(MessageDefinitionFormat.MSG, definition),
            digest=TYPESTORE.hash_rihs01(msgtype), msgcount=0,
            ext=ConnectionExtRosbag2('cdr', list(qos)), owner=self)
        if all(c.msgtype != msgtype for c in self._connections.values()):
            storage.add_msgtype(connection)
        storage.add_connection(connection, qos_text(qos))
        self._connections[topic] = connection
        self.counts[topic] = 0

    def write_raw(self, topic: str, log_time_ns: int, data: bytes | memoryview) -> None:
        """Write one serialised (CDR) message of ``topic`` received at ``log_time_ns``."""
        storage = self._require_open()
        try:
            connection = self._connections[topic]
        except KeyError:
            raise BagError(f'topic {topic!r} was not added to bag {self.path}') from None
        log_time_ns = int(log_time_ns)
        storage.write(connection, log_time_ns, bytes(data))
        self.counts[topic] += 1
        first, last = self._time_range_ns or (log_time_ns, log_time_ns)
        self._time_range_ns = (min(first, log_time_ns), max(last, log_time_ns))

    def write(self, topic: str, log_time_ns: int, message: Any) -> None:
        """Serialise a ``rosbags`` message (e.g. :func:`joint_state_message`) and write it."""
        self._require_open()
        if topic not in self._connections:
            raise BagError(f'topic {topic!r} was not added to bag {self.path}')
        msgtype = self._connections[topic].msgtype
        self.write_raw(topic, log_time_ns, TYPESTORE.serialize_cdr(message, msgtype))

    def flush(self) -> None:
        """Push the messages the storage still holds in memory to the file."""
        self._require_open().flush()

    def metadata(self) -> dict[str, Any]:
        """Return the bag's metadata so far, as ``metadata.yaml`` holds it (version 9)."""
        file_name = f'{self.path.name}.{"mcap" if self.storage == "mcap" else "db3"}'
        first, last = self._time_range_ns or (0, 0)
        count = sum(self.counts.values())

        def times() -> dict[str, dict[str, int]]:  # fresh each time: YAML without aliases
            return {'starting_time': {'nanoseconds_since_epoch': first},
                    'duration': {'nanoseconds': last - first}}

        return {
            'version': METADATA_VERSION,
            'storage_identifier': self.storage,
            **times(),
            'message_count': count,
            'topics_with_message_count': [
                {'topic_metadata': {
                    'name': c.topic, 'type': c.msgtype, 'serialization_format': 'cdr',
                    'offered_qos_profiles': dump_qos_v9(_offered_qos(c)),
                    'type_description_hash': c.digest},
                 'message_count': self.counts[c.topic]}
                for c in self._connections.values()],
            'compression_format': '',
            'compression_mode': '',
            'relative_file_paths': [file_name],
            'files': [{'path': file_name, **times(), 'message_count': count}],
            'custom_data': dict(self.custom_data),
            'ros_distro': self.ros_distro,
        }

    def close(self) -> None:
        """Finish the bag: write the storage's index and ``metadata.yaml``."""
        storage, self._storage = self._storage, None
        if storage is None:
            return
        metadata = self.metadata()
        storage.close(METADATA_VERSION, metadata_text(metadata))
        staged = self.path / 'metadata.yaml.tmp'
        staged.write_text(metadata_text({'rosbag2_bagfile_information': metadata}),
                          encoding='utf-8')
        staged.replace(self.path / 'metadata.yaml')

    def _require_open(self) -> '_McapStorage | _Sqlite3Storage':
        if self._storage is None:
            raise BagError(f'bag {self.path} is not open for writing')
        return self._storage

    def __enter__(self) -> 'BagWriter':
        return self.open()

    def __exit__(self, *exc_info: object) -> None:
        self.close()
