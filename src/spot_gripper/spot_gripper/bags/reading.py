"""Reading rosbag2 bags (MCAP or sqlite3, by this project or by ``ros2 bag record``).

:class:`BagReader` opens a bag through ``rosbags`` with the ROS 2 Jazzy type store
(:data:`~spot_gripper.bags.storage.TYPESTORE`) and yields its messages decoded
(:func:`iter_messages`, :class:`~spot_gripper.bags.storage.BagMessage`) or raw. A message whose
CDR ends in an empty float64 array carries up to 7 trailing padding bytes that rosbags' strict
decoder rejects; it is decoded again without them and counted in :attr:`BagReader.repaired`. A
message that still does not decode is counted in :attr:`BagReader.dropped` and skipped.
``metadata.yaml`` is read within bounds (``spot_gripper.config.parse_yaml``: at most
:data:`~spot_gripper.bags.storage.MAX_METADATA_BYTES`, no aliases) before rosbags reads it, so
a bad one fails at once.
"""

from collections.abc import Iterable, Iterator
import contextlib
import os
from pathlib import Path
import sqlite3
from typing import Any

from rosbags.highlevel import AnyReader, AnyReaderError
from rosbags.serde import SerdeError

from spot_gripper.bags.storage import (
    MAX_METADATA_BYTES,
    TYPESTORE,
    BagError,
    BagMessage,
    one_line,
)
from spot_gripper.config import ConfigError, parse_yaml, read_yaml_text
from spot_gripper.stamps import from_nanoseconds

#: the most padding bytes a CDR stream can end in (to the next 8-byte boundary)
MAX_CDR_PADDING = 7


class BagReader:
    """Read a rosbag2 bag (MCAP or sqlite3, by this project or by ``ros2 bag record``).

    Use as a context manager.

    Attributes
    ----------
    topics
        ``{topic: msgtype}`` of the bag.
    message_counts
        ``{topic: count}`` as the bag's index states it.
    custom_data
        The metadata's ``custom_data`` (empty when there is none).
    ros_distro
        The ROS distribution the metadata names (empty when it names none).
    repaired
        ``{topic: count}`` of messages decoded only after dropping trailing CDR padding.
    dropped
        ``{topic: count}`` of messages that could not be decoded and were skipped.

    """

    def __init__(self, path: str | os.PathLike) -> None:
        self.path = Path(path)
        self._reader: AnyReader | None = None
        self.topics: dict[str, str] = {}
        self.message_counts: dict[str, int] = {}
        self.custom_data: dict[str, str] = {}
        self.storage = ''
        self.ros_distro = ''
        self.repaired: dict[str, int] = {}
        self.dropped: dict[str, int] = {}

    def open(self) -> 'BagReader':
        """Open the bag; return self."""
        if not self.path.exists():
            raise BagError(f'{self.path} does not exist')
        if not self.path.is_dir():
            raise BagError(f'{self.path} is not a directory: a bag is the directory its '
                           'recorder made')
        if not (self.path / 'metadata.yaml').is_file():
            raise BagError(f'{self.path} is not a rosbag2 bag (no metadata.yaml): a bag is '
                           'complete only once its recorder has stopped (spot-gripper '
                           'bag-recover rebuilds one whose recorder was killed)')
        metadata = self.path / 'metadata.yaml'
        try:
            info = parse_yaml(read_yaml_text(metadata, MAX_METADATA_BYTES), str(metadata),
                              MAX_METADATA_BYTES, rcl=False)
            info = info['rosbag2_bagfile_information']
            if not isinstance(info, dict):
                raise TypeError('rosbag2_bagfile_information is not a mapping')
        except (ConfigError, KeyError, TypeError) as error:
            raise BagError(f'{self.path}: unreadable metadata.yaml ({one_line(error)})'
                           ) from error
        self.storage = str(info.get('storage_identifier', ''))
        self.custom_data = {str(k): str(v) for k, v in (info.get('custom_data') or {}).items()}
        self.ros_distro = str(info.get('ros_distro') or '')
        reader = AnyReader([self.path], default_typestore=TYPESTORE)
        try:
            reader.open()
        except (AnyReaderError, OSError, sqlite3.DatabaseError) as error:
            raise BagError(f'cannot read bag {self.path}: {one_line(error)}') from error
        self._reader = reader
        self.topics = {c.topic: c.msgtype for c in reader.connections}
        self.message_counts = {topic: 0 for topic in self.topics}
        for connection in reader.connections:
            self.message_counts[connection.topic] += connection.msgcount
        return self

    def close(self) -> None:
        """Close the bag."""
        if self._reader is not None:
            self._reader.close()
            self._reader = None

    def find_topic(self, name: str) -> str | None:
        """Return the bag topic ``name`` refers to, or None.

        ``name`` may be relative (``joint_states``): it matches ``/joint_states`` or a single
        namespaced ``/<ns>/joint_states``.
        """
        if name in self.topics:
            return name
        relative = name.lstrip('/')
        if '/' + relative in self.topics:
            return '/' + relative
        matches = [t for t in self.topics if t.endswith('/' + relative)]
        return matches[0] if len(matches) == 1 else None

    def resolve(self, name: str) -> str:
        """Return the bag topic ``name`` refers to; raise :class:`BagError` when there is none."""
        topic = self.find_topic(name)
        if topic is None:
            raise BagError(f'bag {self.path} has no (single) topic {name!r}; it has '
                           f'{sorted(self.topics)}')
        return topic

    def raw_messages(self, topics: Iterable[str] | None = None
                     ) -> Iterator[tuple[str, str, int, bytes]]:
        """Yield ``(topic, msgtype, log_time_ns, cdr_bytes)`` in log-time order."""
        reader = self._require_open()
        wanted = None if topics is None else {self.resolve(t) for t in topics}
        connections = [c for c in reader.connections if wanted is None or c.topic in wanted]
        if not connections:
            return
        for connection, log_time_ns, data in reader.messages(connections=connections):
            yield connection.topic, connection.msgtype, log_time_ns, data

    def messages(self, topics: Iterable[str] | None = None) -> Iterator[BagMessage]:
        """Yield the decoded messages of ``topics`` (default all) in log-time order."""
        reader = self._require_open()
        for topic, msgtype, log_time_ns, data in self.raw_messages(topics):
            message = self._decode(reader, topic, msgtype, data)
            if message is not None:
                yield BagMessage(topic, msgtype, from_nanoseconds(log_time_ns), message)

    def _decode(self, reader: AnyReader, topic: str, msgtype: str, data: bytes) -> Any:
        typestore = reader.typestore
        try:
            return typestore.deserialize_cdr(data, msgtype)
        except SerdeError as error:
            if 'size mismatch' not in str(error):
                self.dropped[topic] = self.dropped.get(topic, 0) + 1
                return None
        # Trailing alignment padding after a final empty array: decode without it.
        for trim in range(1, MAX_CDR_PADDING + 1):
            if len(data) - trim < 4:
                break
            with contextlib.suppress(SerdeError):
                message = typestore.deserialize_cdr(data[:-trim], msgtype)
                self.repaired[topic] = self.repaired.get(topic, 0) + 1
                return message
        self.dropped[topic] = self.dropped.get(topic, 0) + 1
        return None

    def _require_open(self) -> AnyReader:
        if self._reader is None:
            raise BagError(f'bag {self.path} is not open')
        return self._reader

    def __enter__(self) -> 'BagReader':
        return self.open()

    def __exit__(self, *exc_info: object) -> None:
        self.close()


BagSource = str | os.PathLike | BagReader


@contextlib.contextmanager
def opened_bag(bag: BagSource) -> Iterator[BagReader]:
    """Yield an open :class:`BagReader` for a path (closed afterwards) or an open reader."""
    if isinstance(bag, BagReader):
        yield bag
    else:
        with BagReader(bag) as reader:
            yield reader


def iter_messages(bag: BagSource, topics: Iterable[str] | None = None) -> Iterator[BagMessage]:
    """Yield the decoded messages of ``topics`` (default all) of a bag, in log-time order."""
    with opened_bag(bag) as reader:
        yield from reader.messages(topics)
