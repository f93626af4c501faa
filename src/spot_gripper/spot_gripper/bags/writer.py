"""Writing rosbag2 bags (MCAP and sqlite3) without a ROS install: :class:`BagWriter`.

A bag written here is what ``ros2 bag record`` on Jazzy writes (metadata version 9): the
``metadata.yaml`` and the storage file's own copy of it name the ROS distribution
(:func:`~spot_gripper.bags.storage.bag_ros_distro`), and each topic carries its offered QoS
and the RIHS01 hash of its type's description, in ``metadata.yaml``, in the sqlite3
``topics`` table and in the MCAP channel's metadata (``offered_qos_profiles``,
``topic_type_hash``) as rosbag2_storage_mcap writes them. The MCAP file is the project's own
(:mod:`.mcap_writer`: messages with their log and publish times, every metadata record
indexed); the sqlite3 tables are ``rosbags``' with rosbag2's journal setting.

What a bag's metadata holds is on disk from the moment it is known, not only at close: the
metadata known at open (storage, ``custom_data`` such as the ``case`` label, ROS
distribution) is written into the storage file itself (the MCAP ``rosbag2`` metadata record,
a row of the sqlite3 ``metadata`` table, where rosbag2 keeps the complete one), and each topic
with its QoS and type hash as soon as it is added (the MCAP schema and channel records go to
the file at once, outside the chunks; the sqlite3 rows are committed). A writer that is killed
therefore leaves everything :mod:`spot_gripper.bags.recovery` needs to rebuild the
``metadata.yaml`` it would have written.

A writer that cannot write (a full disk, a file size limit) still leaves a bag that reads
back: see :class:`BagWriter`.
"""

from collections.abc import Iterator, Mapping, Sequence
import contextlib
import os
from pathlib import Path
import sqlite3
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
from rosbags.rosbag2.storage_sqlite3 import Sqlite3Writer

from spot_gripper.bags.mcap_writer import Committed, McapStorage
from spot_gripper.bags.storage import (
    MCAP_METADATA_KEY,
    MCAP_METADATA_NAME,
    METADATA_VERSION,
    STORAGES,
    TYPESTORE,
    BagError,
    bag_ros_distro,
    metadata_text,
    one_line,
    qos_text,
)

#: The staged ``metadata.yaml``, kept from the start as room for the final one.
STAGED_METADATA = 'metadata.yaml.tmp'
#: The least room kept for ``metadata.yaml`` (more once the topics need it: twice their text).
METADATA_ROOM_BYTES = 64 * 1024

#: The writing library a bag's MCAP Header names.
MCAP_LIBRARY = 'spot_gripper bags'


def _offered_qos(connection: Connection) -> list[Qos]:
    """Return the QoS profiles of a connection the writer made (always a rosbag2 one)."""
    if not isinstance(connection.ext, ConnectionExtRosbag2):
        raise BagError(f'{connection.topic}: not a rosbag2 connection')
    return connection.ext.offered_qos_profiles



class _McapBag(McapStorage):
    """The MCAP file of a bag (:mod:`.mcap_writer`), keyed by the bag's connections.

    A channel's metadata holds ``offered_qos_profiles`` and ``topic_type_hash``, as
    rosbag2_storage_mcap writes them; the bag's metadata goes into ``rosbag2`` Metadata records.
    """

    def __init__(self, path: Path) -> None:
        super().__init__(path / f'{path.name}.mcap', MCAP_LIBRARY)
        self._schema_ids: dict[str, int] = {}

    def add_topic(self, connection: Connection, offered_qos_profiles: str) -> None:
        if connection.msgtype not in self._schema_ids:
            self._schema_ids[connection.msgtype] = len(self._schema_ids) + 1
            self.add_schema(self._schema_ids[connection.msgtype], connection.msgtype,
                            connection.msgdef.data)
        self.add_channel(connection.id, self._schema_ids[connection.msgtype], connection.topic,
                         {'offered_qos_profiles': offered_qos_profiles,
                          'topic_type_hash': connection.digest})

    def write_message(self, connection: Connection, log_time_ns: int, publish_time_ns: int,
                      data: bytes) -> None:
        self.write(connection.id, log_time_ns, publish_time_ns, data)

    def write_bag_metadata(self, text: str) -> None:
        self.write_metadata(MCAP_METADATA_NAME, {MCAP_METADATA_KEY: text})

    def finish(self, text: str) -> None:
        self.close(MCAP_METADATA_NAME, {MCAP_METADATA_KEY: text})


class _Sqlite3Bag(Sqlite3Writer):
    """rosbags' sqlite3 storage as rosbag2 writes it (journal in memory), committing in steps.

    What is committed is what the file holds (:attr:`committed`); after a failed write,
    :meth:`salvage` rolls back to it. The file names the ROS distribution.
    """

    def __init__(self, path: Path, ros_distro: str) -> None:
        super().__init__(path, CompressionMode.NONE)
        try:
            # rosbag2's default for writing: no journal file to leave behind on a full disk
            self.conn.execute('PRAGMA journal_mode=MEMORY')
            self.conn.execute('PRAGMA synchronous=OFF')
            self.conn.execute('UPDATE schema SET ros_distro = ?', (ros_distro,))
            self.conn.commit()
        except sqlite3.Error:
            self.release()
            raise
        self.committed = Committed()
        self._pending = Committed()

    def add_topic(self, connection: Connection, offered_qos_profiles: str) -> None:
        known = self.conn.execute('SELECT 1 FROM message_definitions WHERE topic_type = ?',
                                  (connection.msgtype,)).fetchone()
        if known is None:
            self.add_msgtype(connection)
        self.add_connection(connection, offered_qos_profiles)
        self.flush()

    def write_message(self, connection: Connection, log_time_ns: int, publish_time_ns: int,
                      data: bytes) -> None:
        self.write(connection, log_time_ns, data)  # rosbag2's table has no publish time
        self._pending.add({connection.id: 1}, log_time_ns, log_time_ns)

    def write_bag_metadata(self, text: str) -> None:
        """Add the bag's metadata as known now to the ``metadata`` table (the latest counts)."""
        self.conn.execute('INSERT INTO metadata(metadata_version, metadata) VALUES(?, ?)',
                          (METADATA_VERSION, text))
        self.flush()

    def flush(self) -> None:
        """Commit the open transaction."""
        self.conn.commit()
        pending, self._pending = self._pending, Committed()
        if pending.start_ns is not None and pending.end_ns is not None:
            self.committed.add(pending.counts, pending.start_ns, pending.end_ns)

    def finish(self, text: str) -> None:
        self.write_bag_metadata(text)
        with contextlib.suppress(sqlite3.Error):
            self.conn.execute('PRAGMA optimize')
        self.conn.close()

    def salvage(self) -> None:
        """After a failed write: roll back to what was committed."""
        self._pending = Committed()
        with contextlib.suppress(sqlite3.Error):
            self.conn.rollback()

    def release(self) -> None:
        with contextlib.suppress(sqlite3.Error):
            self.conn.close()


_Storage = _McapBag | _Sqlite3Bag
#: Errors of a storage that cannot write (a full disk, a size limit, a lost folder).
_WRITE_ERRORS = (OSError, sqlite3.Error)


def _reason(error: Exception) -> str:
    """Return why a write failed, in the system's words (``No space left on device``)."""
    return getattr(error, 'strerror', None) or one_line(error)


class BagWriter:
    """Write a rosbag2 bag (metadata version 9), message by message.

    Use as a context manager, or :meth:`open` and :meth:`close`. Messages go to the storage as
    they are written; :meth:`flush` pushes what the storage still holds in memory (the open MCAP
    chunk, the open sqlite3 transaction) to the file. The complete ``metadata.yaml`` and the
    MCAP summary are written by :meth:`close`; what is known before (see the module) is on disk
    at once.

    A write that fails (a full disk, a file size limit) raises :class:`BagError` with the
    system's reason and sets :attr:`failure`; the bag then takes no more messages, and
    :meth:`close` still leaves it whole and readable: the storage file ends after what it held
    for sure (the last whole MCAP chunk, the last sqlite3 commit; :attr:`kept`), and
    ``metadata.yaml`` is written into room kept for it from the start
    (``metadata.yaml.tmp``, :data:`METADATA_ROOM_BYTES` or more), so it needs no free space.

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
        self._storage: _Storage | None = None
        self._committed = Committed()  # the storage's, kept after close
        self._connections: dict[str, Connection] = {}
        #: messages written per topic (to the storage; :attr:`kept` is what the file holds)
        self.counts: dict[str, int] = {}
        #: why the bag stopped taking messages, or None while it takes them
        self.failure: str | None = None
        self._room = 0  # bytes kept in metadata.yaml.tmp for metadata.yaml

    @property
    def is_open(self) -> bool:
        """Return whether the bag is open for writing."""
        return self._storage is not None

    @property
    def file_name(self) -> str:
        """Return the storage file's name (in the bag directory)."""
        return f'{self.path.name}.{"mcap" if self.storage == "mcap" else "db3"}'

    def open(self) -> 'BagWriter':
        """Create the bag directory and its storage file, with the metadata known; return self.

        Raises :class:`BagError` with the reason (it exists, no such folder, permission
        denied, no space); nothing is left behind then.
        """
        try:
            self.path.mkdir(mode=0o755, parents=True)
        except FileExistsError:
            raise BagError(f'cannot create bag {self.path}: it exists already') from None
        except OSError as error:
            raise BagError(f'cannot create bag {self.path}: {_reason(error)}') from error
        try:
            if self.storage == 'mcap':
                self._storage = _McapBag(self.path)
            else:
                self._storage = _Sqlite3Bag(self.path, self.ros_distro)
            self._committed = self._storage.committed
            self._keep_room(METADATA_ROOM_BYTES)
            self._storage.write_bag_metadata(metadata_text(self.metadata()))
        except _WRITE_ERRORS as error:
            self._remove_created()
            raise BagError(f'cannot create bag {self.path}: {_reason(error)}') from error
        return self

    def _remove_created(self) -> None:
        """Remove what a failed :meth:`open` made: the storage file, the room, the folder."""
        storage, self._storage = self._storage, None
        if storage is not None:
            storage.release()
        for name in (self.file_name, STAGED_METADATA):
            with contextlib.suppress(OSError):
                (self.path / name).unlink()
        with contextlib.suppress(OSError):
            self.path.rmdir()

    def _keep_room(self, size: int) -> None:
        """Keep at least ``size`` bytes in ``metadata.yaml.tmp`` for the final metadata."""
        if size > self._room:
            with (self.path / STAGED_METADATA).open('ab') as room:
                room.write(b'\n' * (size - self._room))
            self._room = size

    @contextlib.contextmanager
    def _writing(self) -> Iterator['_Storage']:
        """Yield the open storage; turn a failed write into :class:`BagError` and stop the bag."""
        storage = self._require_open()
        try:
            yield storage
        except _WRITE_ERRORS as error:
            self.failure = f'cannot write bag {self.path}: {_reason(error)}'
            raise BagError(self.failure) from error

    def add_topic(self, topic: str, msgtype: str, qos: Sequence[Qos] = ()) -> None:
        """Register ``topic`` with ``msgtype`` (e.g. ``sensor_msgs/msg/JointState``)."""
        self._require_open()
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
        with self._writing() as storage:
            storage.add_topic(connection, qos_text(qos))
            self._connections[topic] = connection
            self.counts[topic] = 0
            self._keep_room(2 * len(metadata_text(self.metadata())))

    def write_raw(self, topic: str, log_time_ns: int, data: bytes | memoryview,
                  publish_time_ns: int | None = None) -> None:
        """Write one serialised (CDR) message of ``topic`` received at ``log_time_ns``.

        ``publish_time_ns`` is when it was sent (the DDS source timestamp); default the log
        time. The MCAP storage keeps both; sqlite3, as rosbag2's, only the log time.
        """
        self._require_open()
        try:
            connection = self._connections[topic]
        except KeyError:
            raise BagError(f'topic {topic!r} was not added to bag {self.path}') from None
        log_time_ns = int(log_time_ns)
        publish = log_time_ns if publish_time_ns is None else int(publish_time_ns)
        with self._writing() as storage:
            storage.write_message(connection, log_time_ns, publish, bytes(data))
        self.counts[topic] += 1

    def write(self, topic: str, log_time_ns: int, message: Any) -> None:
        """Serialise a ``rosbags`` message (e.g. :func:`joint_state_message`) and write it."""
        self._require_open()
        if topic not in self._connections:
            raise BagError(f'topic {topic!r} was not added to bag {self.path}')
        msgtype = self._connections[topic].msgtype
        self.write_raw(topic, log_time_ns, TYPESTORE.serialize_cdr(message, msgtype))

    def flush(self) -> None:
        """Push the messages the storage still holds in memory to the file."""
        with self._writing() as storage:
            storage.flush()

    @property
    def kept(self) -> dict[str, int]:
        """Return the messages per topic the storage file holds for sure (flushed whole)."""
        counts = self._committed.counts
        return {c.topic: counts.get(c.id, 0) for c in self._connections.values()}

    def metadata(self) -> dict[str, Any]:
        """Return the bag's metadata as its file holds it, as ``metadata.yaml`` has it (v9)."""
        committed = self._committed
        first = committed.start_ns if committed.start_ns is not None else 0
        last = committed.end_ns if committed.end_ns is not None else first
        kept = self.kept
        count = sum(kept.values())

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
                 'message_count': kept[c.topic]}
                for c in self._connections.values()],
            'compression_format': '',
            'compression_mode': '',
            'relative_file_paths': [self.file_name],
            'files': [{'path': self.file_name, **times(), 'message_count': count}],
            'custom_data': dict(self.custom_data),
            'ros_distro': self.ros_distro,
        }

    def close(self) -> None:
        """Finish the bag: the storage's summary or last commit, then ``metadata.yaml``.

        After a failed write (:attr:`failure`) the storage file is first ended after what it
        held for sure; the bag then reads back with those messages. Raises :class:`BagError`
        only when ``metadata.yaml`` cannot be written (``spot-gripper bag-recover`` rebuilds
        the bag then).
        """
        storage = self._storage
        if storage is None:
            return
        if self.failure is None:
            with contextlib.suppress(BagError):
                self.flush()
        if self.failure is not None:
            try:
                storage.salvage()
            except _WRITE_ERRORS as error:
                storage.release()
                self._storage = None
                raise BagError(f'bag {self.path}: its storage file could not be ended after '
                               f'its data ({_reason(error)}); spot-gripper bag-recover '
                               f'{self.path} rebuilds what it holds') from error
        metadata = self.metadata()
        self._storage = None
        staged = self.path / STAGED_METADATA
        text = metadata_text({'rosbag2_bagfile_information': metadata}).encode('utf-8')
        try:
            with staged.open('r+b' if staged.exists() else 'wb') as room:
                room.write(text)  # over the room kept for it: no free space needed
                room.truncate()
        except OSError as error:
            storage.release()
            raise BagError(f'bag {self.path}: metadata.yaml not written ({_reason(error)}); '
                           f'spot-gripper bag-recover {self.path} rebuilds it') from error
        try:
            storage.finish(metadata_text(metadata))  # into the room just freed
        except _WRITE_ERRORS:
            with contextlib.suppress(*_WRITE_ERRORS):
                storage.salvage()  # the file ends after its data, without a summary
            storage.release()
        staged.replace(self.path / 'metadata.yaml')

    def _require_open(self) -> '_Storage':
        if self.failure is not None:
            raise BagError(f'{self.failure} (the bag takes no more messages)')
        if self._storage is None:
            raise BagError(f'bag {self.path} is not open for writing')
        return self._storage

    def __enter__(self) -> 'BagWriter':
        return self.open()

    def __exit__(self, *exc_info: object) -> None:
        self.close()
