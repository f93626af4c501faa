"""Reading and writing rosbag2 bags (MCAP and sqlite3) without a ROS install.

Bags are read and written with ``rosbags`` and the ROS 2 Jazzy type store, so a bag written
here is what ``ros2 bag play`` on Jazzy reads (metadata version 9), and a bag made by
``ros2 bag record`` (either storage) reads here the same.

Reading gives plain values:

- :func:`iter_messages` yields :class:`BagMessage` (topic, type, receive time, decoded message);
- :func:`read_joint_states` gives ``{joint: JointSeries}`` of numpy arrays (header stamp =
  capture time, receive time, position, velocity, effort);
- :func:`read_stamps` gives the header stamps and receive times of any stamped topic.

Two times are kept for every message: ``stamp`` is the message's ``header.stamp`` (for the
project's topics the PhaseSpace capture time carried through every hop), ``receive_time`` is
the bag's log time (when the recorder received it). Both are float seconds.

Decoding copes with other writers' bytes: a message whose CDR ends in an empty float64 array
(e.g. a ``JointState`` with an empty ``effort``, as rclpy serialises it) carries up to 7
trailing padding bytes that rosbags' strict decoder rejects; such a message is decoded again
without them and counted in :attr:`BagReader.repaired`. A message that still does not decode
is counted in :attr:`BagReader.dropped` and skipped, never guessed.
"""

from collections.abc import Iterable, Iterator, Mapping, Sequence
import contextlib
from dataclasses import dataclass
import math
import os
from pathlib import Path
import sqlite3
from typing import Any

import numpy as np
from rosbags.highlevel import AnyReader, AnyReaderError
from rosbags.interfaces import Qos
from rosbags.rosbag2 import StoragePlugin, Writer, WriterError
from rosbags.serde import SerdeError
from rosbags.typesys import Stores, get_typestore
import yaml

#: Storage plugins a bag can be written with (``ros2 bag record -s ...``).
STORAGES: tuple[str, ...] = ('mcap', 'sqlite3')

#: The ROS 2 Jazzy message types (definitions and RIHS01 hashes as Jazzy has them).
TYPESTORE = get_typestore(Stores.ROS2_JAZZY)

_PLUGINS = {'mcap': StoragePlugin.MCAP, 'sqlite3': StoragePlugin.SQLITE3}
_MAX_CDR_PADDING = 7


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


@dataclass(frozen=True)
class JointSeries:
    """One joint's samples from a ``JointState`` topic, in the order recorded.

    All arrays have the same length; a value missing from a message is NaN.
    """

    stamp: np.ndarray
    receive_time: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    effort: np.ndarray

    def __len__(self) -> int:
        return len(self.stamp)


def stamp_seconds(message: Any) -> float:
    """Return ``message.header.stamp`` as float seconds (NaN when it has no header)."""
    header = getattr(message, 'header', None)
    if header is None:
        return math.nan
    return header.stamp.sec + header.stamp.nanosec * 1e-9


def seconds_to_ns(seconds: float) -> int:
    """Return float seconds (>= 0) as integer nanoseconds, the bag's time unit."""
    nanoseconds = int(round(seconds * 1e9))
    if nanoseconds < 0:
        raise ValueError(f'a bag time cannot be negative: {seconds!r} s')
    return nanoseconds


# --- writing --------------------------------------------------------------------------------


class BagWriter:
    """Write a rosbag2 bag (metadata version 9), message by message.

    Use as a context manager, or :meth:`open` and :meth:`close`. Messages go to the storage as
    they are written; :meth:`flush` pushes what the storage still holds in memory (the open MCAP
    chunk, the open sqlite3 transaction) to the file. The bag's ``metadata.yaml`` and the MCAP
    summary are written by :meth:`close`.

    Parameters
    ----------
    path
        The bag directory to create; it must not exist.
    storage
        ``'mcap'`` (default) or ``'sqlite3'``.
    custom_data
        String key/value pairs stored in the bag's metadata (e.g. ``{'case': ...}``).

    """

    def __init__(self, path: str | os.PathLike, storage: str = 'mcap',
                 custom_data: Mapping[str, str] | None = None) -> None:
        if storage not in _PLUGINS:
            raise BagError(f'unknown bag storage {storage!r}; expected one of {STORAGES}')
        self.path = Path(path)
        self.storage = storage
        try:
            self._writer = Writer(self.path, version=9, storage_plugin=_PLUGINS[storage])
        except WriterError as error:
            raise BagError(f'cannot create bag {self.path}: {error}') from error
        for key, value in (custom_data or {}).items():
            self._writer.set_custom_data(str(key), str(value))
        self._connections: dict[str, Any] = {}
        self.counts: dict[str, int] = {}
        self._open = False

    @property
    def is_open(self) -> bool:
        """Return whether the bag is open for writing."""
        return self._open

    def open(self) -> 'BagWriter':
        """Create the bag directory and its storage file; return self."""
        try:
            self._writer.open()
        except WriterError as error:
            raise BagError(f'cannot create bag {self.path}: {error}') from error
        except OSError as error:
            raise BagError(f'cannot create bag {self.path}: {error.strerror}') from error
        self._open = True
        return self

    def add_topic(self, topic: str, msgtype: str, qos: Sequence[Qos] = ()) -> None:
        """Register ``topic`` with ``msgtype`` (e.g. ``sensor_msgs/msg/JointState``)."""
        self._check_open()
        if topic in self._connections:
            raise BagError(f'topic {topic!r} is already in bag {self.path}')
        if msgtype not in TYPESTORE.types:
            raise BagError(f'message type {msgtype!r} of {topic!r} is not a ROS 2 Jazzy type '
                           'known to the bag writer')
        self._connections[topic] = self._writer.add_connection(
            topic, msgtype, typestore=TYPESTORE, offered_qos_profiles=list(qos))
        self.counts[topic] = 0

    def has_topic(self, topic: str) -> bool:
        """Return whether ``topic`` is registered."""
        return topic in self._connections

    def write_raw(self, topic: str, log_time_ns: int, data: bytes | memoryview) -> None:
        """Write one serialised (CDR) message of ``topic`` received at ``log_time_ns``."""
        self._check_open()
        try:
            connection = self._connections[topic]
        except KeyError:
            raise BagError(f'topic {topic!r} was not added to bag {self.path}') from None
        self._writer.write(connection, int(log_time_ns), bytes(data))
        self.counts[topic] += 1

    def write(self, topic: str, log_time_ns: int, message: Any) -> None:
        """Serialise a ``rosbags`` message (e.g. :func:`joint_state_message`) and write it."""
        self._check_open()
        msgtype = self._connections[topic].msgtype if topic in self._connections else None
        if msgtype is None:
            raise BagError(f'topic {topic!r} was not added to bag {self.path}')
        self.write_raw(topic, log_time_ns, TYPESTORE.serialize_cdr(message, msgtype))

    def flush(self) -> None:
        """Push the messages the storage still holds in memory to the file."""
        self._check_open()
        storage = self._writer.storage
        # rosbags keeps an MCAP chunk (up to 1 MiB) in memory and one sqlite3 transaction
        # open until close(); both storage classes expose what is needed to end them early.
        chunk = getattr(storage, 'chunk', None)
        if chunk is not None and chunk.msgs and hasattr(storage, 'close_chunk'):
            storage.close_chunk()
            storage.bio.flush()
        connection = getattr(storage, 'conn', None)
        if connection is not None:
            connection.commit()

    def close(self) -> None:
        """Finish the bag: write the storage's index and ``metadata.yaml``."""
        if self._open:
            self._open = False
            self._writer.close()

    def _check_open(self) -> None:
        if not self._open:
            raise BagError(f'bag {self.path} is not open for writing')

    def __enter__(self) -> 'BagWriter':
        return self.open()

    def __exit__(self, *exc_info: object) -> None:
        self.close()


def joint_state_message(names: Sequence[str], position: Sequence[float],
                        velocity: Sequence[float] | None = None,
                        effort: Sequence[float] | None = None, stamp: float = 0.0,
                        frame_id: str = '') -> Any:
    """Return a ``sensor_msgs/msg/JointState`` object for :meth:`BagWriter.write`.

    Missing velocity or effort arrays are NaN-filled, as the project's nodes publish them.
    """
    count = len(names)

    def floats(values: Sequence[float] | None, field: str) -> np.ndarray:
        if values is None:
            return np.full(count, np.nan)
        array = np.asarray(values, dtype=np.float64).reshape(-1)
        if len(array) != count:
            raise ValueError(f'JointState {field}: {len(array)} values for {count} names')
        return array

    types = TYPESTORE.types
    sec, nanosec = divmod(seconds_to_ns(stamp), 1_000_000_000)
    header = types['std_msgs/msg/Header'](
        stamp=types['builtin_interfaces/msg/Time'](sec=sec, nanosec=nanosec), frame_id=frame_id)
    return types['sensor_msgs/msg/JointState'](
        header=header, name=list(names), position=floats(position, 'position'),
        velocity=floats(velocity, 'velocity'), effort=floats(effort, 'effort'))


# --- reading --------------------------------------------------------------------------------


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
        self.repaired: dict[str, int] = {}
        self.dropped: dict[str, int] = {}

    def open(self) -> 'BagReader':
        """Open the bag; return self."""
        if not (self.path / 'metadata.yaml').is_file():
            raise BagError(f'{self.path} is not a rosbag2 bag (no metadata.yaml): a bag is '
                           'complete only once its recorder has stopped')
        try:
            info = yaml.safe_load((self.path / 'metadata.yaml').read_text(encoding='utf-8'))
            info = info['rosbag2_bagfile_information']
        except (OSError, yaml.YAMLError, KeyError, TypeError) as error:
            raise BagError(f'{self.path}: unreadable metadata.yaml ({error})') from error
        self.storage = str(info.get('storage_identifier', ''))
        self.custom_data = {str(k): str(v) for k, v in (info.get('custom_data') or {}).items()}
        reader = AnyReader([self.path], default_typestore=TYPESTORE)
        try:
            reader.open()
        except (AnyReaderError, OSError) as error:
            raise BagError(f'cannot read bag {self.path}: {error}') from error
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
                yield BagMessage(topic, msgtype, log_time_ns * 1e-9, message)

    def _decode(self, reader: AnyReader, topic: str, msgtype: str, data: bytes) -> Any:
        typestore = reader.typestore
        try:
            return typestore.deserialize_cdr(data, msgtype)
        except SerdeError as error:
            if 'size mismatch' not in str(error):
                self.dropped[topic] = self.dropped.get(topic, 0) + 1
                return None
        # Trailing alignment padding after a final empty array: decode without it.
        for trim in range(1, _MAX_CDR_PADDING + 1):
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


def read_joint_topics(bag: BagSource, topics: Sequence[str],
                      joints: Iterable[str] | None = None
                      ) -> dict[str, dict[str, JointSeries]]:
    """Return ``{topic: {joint: JointSeries}}`` of several JointState topics in one pass.

    The keys are the topic names as given. Every joint named in any message (or only
    ``joints``) gets one sample per message that names it; a missing array value is NaN.
    """
    wanted = None if joints is None else set(joints)
    with opened_bag(bag) as reader:
        resolved = {}
        for topic in topics:
            name = reader.resolve(topic)
            if reader.topics[name] != 'sensor_msgs/msg/JointState':
                raise BagError(f'{name} is {reader.topics[name]}, not a JointState topic')
            resolved[name] = topic
        columns: dict[str, dict[str, list[list[float]]]] = {t: {} for t in topics}
        for item in reader.messages(list(resolved)):
            msg = item.message
            stamp = stamp_seconds(msg)
            arrays = (msg.position, msg.velocity, msg.effort)
            table = columns[resolved[item.topic]]
            for index, name in enumerate(msg.name):
                if wanted is not None and name not in wanted:
                    continue
                row = [stamp, item.receive_time] + [
                    float(a[index]) if index < len(a) else math.nan for a in arrays]
                table.setdefault(name, []).append(row)
    result: dict[str, dict[str, JointSeries]] = {}
    for topic, table in columns.items():
        result[topic] = {}
        for name, rows in table.items():
            values = np.asarray(rows, dtype=np.float64).reshape(-1, 5)
            result[topic][name] = JointSeries(*(values[:, i].copy() for i in range(5)))
    return result


def read_joint_states(bag: BagSource, topic: str = 'joint_states',
                      joints: Iterable[str] | None = None) -> dict[str, JointSeries]:
    """Return ``{joint: JointSeries}`` from a ``sensor_msgs/msg/JointState`` topic.

    Every joint named in any message (or only ``joints``) gets one sample per message that
    names it; a missing array value is NaN.
    """
    return read_joint_topics(bag, [topic], joints)[topic]


def _starts_with_header(msgtype: str) -> bool:
    try:
        first = TYPESTORE.get_msgdef(msgtype).fields[0]
    except (KeyError, IndexError):
        return False
    return first[0] == 'header' and first[1][1] == 'std_msgs/msg/Header'


def cdr_header_stamp(data: bytes | memoryview) -> float:
    """Return the ``header.stamp`` (s) of a CDR message whose first field is a Header.

    The stamp is the first thing after the 4-byte encapsulation: ``int32 sec``, ``uint32
    nanosec``, in the byte order the encapsulation names. NaN when the bytes are too short.
    """
    if len(data) < 12:
        return math.nan
    order = 'little' if data[1] & 1 else 'big'
    sec = int.from_bytes(data[4:8], order, signed=True)
    nanosec = int.from_bytes(data[8:12], order)
    return sec + nanosec * 1e-9


def read_stamp_topics(bag: BagSource, topics: Sequence[str]
                      ) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Return ``{topic: (stamp, receive_time)}`` (s) of several stamped topics in one pass.

    Messages that start with a ``std_msgs/Header`` (all stamped types) are not decoded: the
    stamp is read from the first bytes (:func:`cdr_header_stamp`).
    """
    with opened_bag(bag) as reader:
        resolved = {reader.resolve(topic): topic for topic in topics}
        columns: dict[str, tuple[list[float], list[float]]] = {t: ([], []) for t in topics}
        fast = {topic: _starts_with_header(reader.topics[topic]) for topic in resolved}
        slow = [topic for topic, header_first in fast.items() if not header_first]
        for topic, _, log_time_ns, data in reader.raw_messages(
                [t for t, header_first in fast.items() if header_first]):
            stamps, received = columns[resolved[topic]]
            stamps.append(cdr_header_stamp(data))
            received.append(log_time_ns * 1e-9)
        if slow:
            for item in reader.messages(slow):
                stamps, received = columns[resolved[item.topic]]
                stamps.append(stamp_seconds(item.message))
                received.append(item.receive_time)
    return {topic: (np.asarray(stamps, dtype=np.float64), np.asarray(received, np.float64))
            for topic, (stamps, received) in columns.items()}


def read_stamps(bag: BagSource, topic: str) -> tuple[np.ndarray, np.ndarray]:
    """Return ``(stamp, receive_time)`` arrays (s) of a topic whose messages have a header."""
    return read_stamp_topics(bag, [topic])[topic]


# --- one joint's run ------------------------------------------------------------------------


@dataclass(frozen=True)
class JointRun:
    """One joint's experiment from a bag, on the measurement samples.

    Attributes
    ----------
    joint
        The joint name.
    t
        Time of each measurement, s, from ``origin`` (the receive time of the first reference,
        i.e. the start of the maneuver; the first measurement when there is no reference).
        It is the capture stamp moved onto the receive clock by the median capture-to-receive
        delay, so samples keep their true spacing even when receive times are coarse (a
        simulated clock); the receive time itself when measurements are not stamped.
    stamp
        The measurements' header stamps (capture time), s.
    measured
        The measured joint angle, rad (NaN where it could not be computed).
    reference
        The reference in force when each measurement arrived, rad (NaN before the first).
    command
        The command in force at each measurement, rad: the last one answering an earlier
        measurement (NaN before the first, or without a command topic).
    origin
        The receive time that is ``t = 0``, s.

    """

    joint: str
    t: np.ndarray
    stamp: np.ndarray
    measured: np.ndarray
    reference: np.ndarray
    command: np.ndarray
    origin: float

    def __len__(self) -> int:
        return len(self.t)


def hold(source_times: np.ndarray, source_values: np.ndarray, query_times: np.ndarray,
         strict: bool = False) -> np.ndarray:
    """Return the zero-order hold of ``source_values`` at ``query_times``.

    The value at a query time is the last source value at or before it (strictly before
    when ``strict``); NaN before the first. Source times must be sorted.
    """
    source_times = np.asarray(source_times, dtype=np.float64)
    source_values = np.asarray(source_values, dtype=np.float64)
    index = np.searchsorted(source_times, np.asarray(query_times, dtype=np.float64),
                            side='left' if strict else 'right') - 1
    out = np.full(len(index), np.nan)
    valid = index >= 0
    out[valid] = source_values[index[valid]]
    return out


def read_joint_run(bag: BagSource, joint: str, measured_topic: str = 'joint_states',
                   reference_topic: str = 'gripper/reference',
                   command_topic: str = 'actuator_bank/command') -> JointRun:
    """Return one joint's measured angle, reference and command from a bag.

    The reference is taken as the controller sees it: the last one received before each
    measurement (receive times, one clock). The command answers the measurement whose stamp
    it carries, so the command in force at a measurement is the last one stamped strictly
    earlier (its receive time when commands are not stamped). A missing reference or command
    topic gives NaN.
    """
    with opened_bag(bag) as reader:
        topics = [measured_topic] + [t for t in (reference_topic, command_topic)
                                     if reader.find_topic(t) is not None]
        series = read_joint_topics(reader, topics, [joint])
        measured = series[measured_topic].get(joint)
        if measured is None or not len(measured):
            raise BagError(f'bag {reader.path}: no {joint!r} samples on {measured_topic}')
        order = np.argsort(measured.receive_time, kind='stable')
        measured = JointSeries(*(getattr(measured, f)[order] for f in (
            'stamp', 'receive_time', 'position', 'velocity', 'effort')))
        reference = series.get(reference_topic, {}).get(joint)
        command = series.get(command_topic, {}).get(joint)
    nan = np.full(len(measured), np.nan)
    if reference is not None and len(reference):
        reference_values = hold(reference.receive_time, reference.position,
                                measured.receive_time)
        origin = float(reference.receive_time[0])
    else:
        reference_values = nan
        origin = float(measured.receive_time[0])
    command_values = nan
    if command is not None and len(command):
        if np.all(np.isfinite(command.stamp)) and np.all(command.stamp > 0.0):
            by_stamp = np.argsort(command.stamp, kind='stable')
            command_values = hold(command.stamp[by_stamp], command.position[by_stamp],
                                  measured.stamp, strict=True)
        else:
            command_values = hold(command.receive_time, command.position,
                                  measured.receive_time, strict=True)
    delay = measured.receive_time - measured.stamp
    stamped = np.isfinite(delay) & (measured.stamp > 0.0)
    if stamped.all():
        times = measured.stamp + float(np.median(delay)) - origin
    else:
        times = measured.receive_time - origin
    order = np.argsort(times, kind='stable')  # capture order
    return JointRun(joint=joint, t=times[order], stamp=measured.stamp[order],
                    measured=measured.position[order], reference=reference_values[order],
                    command=command_values[order], origin=origin)


def write_joint_run(path: str | os.PathLike, joint: str, t: Sequence[float],
                    reference: Sequence[float], measured: Sequence[float],
                    command: Sequence[float] | None = None, *, storage: str = 'mcap',
                    case: str = '', start_time_s: float = 1000.0,
                    estimate_delay_s: float = 0.0, command_delay_s: float = 0.0,
                    reference_lead_s: float = 1e-4) -> Path:
    """Write one joint's run as the project's nodes would publish it; return the bag path.

    For each sample ``k`` (capture time ``start_time_s + t[k]``): the reference, received
    ``reference_lead_s`` before the measurement is; the measurement on ``/joint_states``
    stamped with the capture time and received ``estimate_delay_s`` after it; the command
    (if given) on ``/actuator_bank/command`` stamped with the same capture time and received
    ``command_delay_s`` after the measurement. For synthetic data, tests and simulated trials.
    """
    t = np.asarray(t, dtype=np.float64)
    columns = [np.asarray(reference, dtype=np.float64), np.asarray(measured, dtype=np.float64)]
    if command is not None:
        columns.append(np.asarray(command, dtype=np.float64))
    if any(len(c) != len(t) for c in columns):
        raise ValueError('t, reference, measured and command must have the same length')
    names = [joint]
    with BagWriter(path, storage=storage, custom_data={'case': case} if case else None) as bag:
        bag.add_topic('/gripper/reference', 'sensor_msgs/msg/JointState')
        bag.add_topic('/joint_states', 'sensor_msgs/msg/JointState')
        if command is not None:
            bag.add_topic('/actuator_bank/command', 'sensor_msgs/msg/JointState')
        for k, tk in enumerate(t.tolist()):
            capture = start_time_s + tk
            received = capture + estimate_delay_s
            bag.write('/gripper/reference', seconds_to_ns(received - reference_lead_s),
                      joint_state_message(names, [columns[0][k]], stamp=received -
                                          reference_lead_s))
            bag.write('/joint_states', seconds_to_ns(received),
                      joint_state_message(names, [columns[1][k]], stamp=capture))
            if command is not None:
                bag.write('/actuator_bank/command', seconds_to_ns(received + command_delay_s),
                          joint_state_message(names, [columns[2][k]], stamp=capture))
    return Path(path)


# --- recovering a bag whose writer died -----------------------------------------------------


def recover_bag(path: str | os.PathLike, output: str | os.PathLike | None = None
                ) -> tuple[Path, dict[str, int]]:
    """Rebuild a bag whose writer was killed before closing it; return (new bag, counts).

    A killed recorder leaves its storage file without ``metadata.yaml`` (and an MCAP file
    without its summary); everything it had flushed is still there. This reads the messages
    that are complete (MCAP: whole records up to the first truncated one; sqlite3: committed
    rows) and writes them into a new, complete bag at ``output`` (default ``<path>_recovered``)
    with the same storage. The original is left untouched.
    """
    path = Path(path)
    output = Path(output) if output is not None else path.with_name(path.name + '_recovered')
    files = sorted(path.glob('*.mcap')) + sorted(path.glob('*.db3'))
    if len(files) != 1:
        raise BagError(f'{path}: expected one .mcap or .db3 file, found {len(files)}')
    storage_file = files[0]
    if storage_file.suffix == '.mcap':
        topics, messages = _salvage_mcap(storage_file)
        storage = 'mcap'
    else:
        topics, messages = _salvage_sqlite3(storage_file)
        storage = 'sqlite3'
    with BagWriter(output, storage=storage) as bag:
        for topic, msgtype in topics.items():
            bag.add_topic(topic, msgtype)
        for topic, log_time_ns, data in sorted(messages, key=lambda m: m[1]):
            bag.write_raw(topic, log_time_ns, data)
        counts = dict(bag.counts)
    return output, counts


def _salvage_mcap(path: Path) -> tuple[dict[str, str], list[tuple[str, int, bytes]]]:
    data = path.read_bytes()
    magic = b'\x89MCAP0\r\n'
    if not data.startswith(magic):
        raise BagError(f'{path} is not an MCAP file')
    schemas: dict[int, str] = {}
    channels: dict[int, tuple[str, str]] = {}
    messages: list[tuple[int, int, bytes]] = []
    _mcap_records(memoryview(data)[len(magic):], schemas, channels, messages, path)
    topics = {topic: msgtype for topic, msgtype in channels.values()}
    return topics, [(channels[cid][0], log_time, payload) for cid, log_time, payload in messages
                    if cid in channels]


def _mcap_records(view: memoryview, schemas: dict[int, str],
                  channels: dict[int, tuple[str, str]],
                  messages: list[tuple[int, int, bytes]], path: Path) -> None:
    """Parse MCAP records until the data ends or a record is cut short."""
    offset = 0
    while offset + 9 <= len(view):
        opcode = view[offset]
        length = int.from_bytes(view[offset + 1:offset + 9], 'little')
        body = view[offset + 9:offset + 9 + length]
        if len(body) < length:
            break  # the record the writer was writing when it died
        offset += 9 + length
        if opcode == 0x03:  # schema: id, name, encoding, data
            schema_id = int.from_bytes(body[0:2], 'little')
            name, _ = _mcap_string(body, 2)
            schemas[schema_id] = name
        elif opcode == 0x04:  # channel: id, schema id, topic, encoding, metadata
            channel_id = int.from_bytes(body[0:2], 'little')
            schema_id = int.from_bytes(body[2:4], 'little')
            topic, _ = _mcap_string(body, 4)
            if schema_id in schemas:
                channels[channel_id] = (topic, schemas[schema_id])
        elif opcode == 0x05:  # message: channel, sequence, log time, publish time, data
            channel_id = int.from_bytes(body[0:2], 'little')
            log_time = int.from_bytes(body[6:14], 'little')
            messages.append((channel_id, log_time, bytes(body[22:])))
        elif opcode == 0x06:  # chunk: times, size, crc, compression, records
            compression, position = _mcap_string(body, 28)
            size = int.from_bytes(body[position:position + 8], 'little')
            records = body[position + 8:position + 8 + size]
            if compression:
                raise BagError(f'{path}: cannot recover {compression!r}-compressed chunks')
            _mcap_records(records, schemas, channels, messages, path)


def _mcap_string(view: memoryview, offset: int) -> tuple[str, int]:
    length = int.from_bytes(view[offset:offset + 4], 'little')
    end = offset + 4 + length
    return bytes(view[offset + 4:end]).decode('utf-8'), end


def _salvage_sqlite3(path: Path) -> tuple[dict[str, str], list[tuple[str, int, bytes]]]:
    try:
        connection = sqlite3.connect(f'file:{path}?mode=ro', uri=True)
        try:
            topics_by_id = {row[0]: (row[1], row[2]) for row in connection.execute(
                'SELECT id, name, type FROM topics')}
            rows = connection.execute('SELECT topic_id, timestamp, data FROM messages')
            messages = [(topics_by_id[tid][0], int(ts), bytes(blob)) for tid, ts, blob in rows
                        if tid in topics_by_id]
        finally:
            connection.close()
    except sqlite3.DatabaseError as error:
        raise BagError(f'{path}: cannot read the database: {error}') from error
    return {name: msgtype for name, msgtype in topics_by_id.values()}, messages
