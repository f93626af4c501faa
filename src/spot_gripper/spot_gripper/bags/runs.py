"""Experiment runs in bags: the project's JointState topics as arrays, one joint's run.

Reading gives plain values:

- :func:`read_joint_states` gives ``{joint: JointSeries}`` of numpy arrays (header stamp =
  capture time, receive time, position, velocity, effort);
- :func:`read_stamps` gives the header stamps and receive times of any stamped topic;
- :func:`read_joint_run` gives one joint's measured angle, reference and command aligned as
  the controller saw them (:class:`JointRun`);

and :func:`write_joint_run` writes a run as the project's nodes publish it (synthetic data,
tests, simulated trials).

Two times are kept for every message: ``stamp`` is the message's ``header.stamp`` (for the
project's topics the PhaseSpace capture time carried through every hop), ``receive_time`` is
the bag's log time (when the recorder received it). Both are float seconds.
"""

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
import math
import os
from pathlib import Path
from typing import Any, Literal

import numpy as np

from spot_gripper.bags.reading import (
    BagSource,
    opened_bag,
)
from spot_gripper.bags.storage import (
    NODE_PUBLISHER_QOS,
    TYPESTORE,
    BagError,
    seconds_to_ns,
    stamp_seconds,
)
from spot_gripper.bags.writer import BagWriter
from spot_gripper.stamps import StampFields, from_nanoseconds, stamp_fields, to_seconds
from spot_gripper.topics import (
    COMMAND_TOPIC,
    HEADER_TYPE,
    JOINT_STATE_TYPE,
    JOINT_STATES_TOPIC,
    REFERENCE_TOPIC,
    TIME_TYPE,
)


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
    sec, nanosec = stamp_fields(stamp)
    header = types[HEADER_TYPE](stamp=types[TIME_TYPE](sec=sec, nanosec=nanosec),
                                frame_id=frame_id)
    return types[JOINT_STATE_TYPE](
        header=header, name=list(names), position=floats(position, 'position'),
        velocity=floats(velocity, 'velocity'), effort=floats(effort, 'effort'))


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
            if reader.topics[name] != JOINT_STATE_TYPE:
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


def read_joint_states(bag: BagSource, topic: str = JOINT_STATES_TOPIC,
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
    return first[0] == 'header' and first[1][1] == HEADER_TYPE


def cdr_header_stamp(data: bytes | memoryview) -> float:
    """Return the ``header.stamp`` (s) of a CDR message whose first field is a Header.

    The stamp is the first thing after the 4-byte encapsulation: ``int32 sec``, ``uint32
    nanosec``, in the byte order the encapsulation names. NaN when the bytes are too short.
    """
    if len(data) < 12:
        return math.nan
    order: Literal['little', 'big'] = 'little' if data[1] & 1 else 'big'
    return to_seconds(StampFields(sec=int.from_bytes(data[4:8], order, signed=True),
                                  nanosec=int.from_bytes(data[8:12], order)))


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
            received.append(from_nanoseconds(log_time_ns))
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


def read_joint_run(bag: BagSource, joint: str, measured_topic: str = JOINT_STATES_TOPIC,
                   reference_topic: str = REFERENCE_TOPIC,
                   command_topic: str = COMMAND_TOPIC) -> JointRun:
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


def write_joint_run(path: str | os.PathLike, joint: str, t: Sequence[float] | np.ndarray,
                    reference: Sequence[float] | np.ndarray,
                    measured: Sequence[float] | np.ndarray,
                    command: Sequence[float] | np.ndarray | None = None, *,
                    storage: str = 'mcap',
                    case: str = '', start_time_s: float = 1000.0,
                    estimate_delay_s: float = 0.0, command_delay_s: float = 0.0,
                    reference_lead_s: float = 1e-4) -> Path:
    """Write one joint's run as the project's nodes would publish it; return the bag path.

    For each sample ``k`` (capture time ``start_time_s + t[k]``): the reference, received
    ``reference_lead_s`` before the measurement is; the measurement on ``/joint_states``
    stamped with the capture time and received ``estimate_delay_s`` after it; the command
    (if given) on ``/actuator_bank/command`` stamped with the same capture time and received
    ``command_delay_s`` after the measurement. Each topic offers the QoS the project's nodes
    do (``NODE_PUBLISHER_QOS``), as a recording of them holds it. For synthetic data, tests and
    simulated trials (``spot-gripper campaign --bags``).
    """
    times = np.asarray(t, dtype=np.float64)
    columns = [np.asarray(reference, dtype=np.float64), np.asarray(measured, dtype=np.float64)]
    if command is not None:
        columns.append(np.asarray(command, dtype=np.float64))
    if any(len(c) != len(times) for c in columns):
        raise ValueError('t, reference, measured and command must have the same length')
    names = [joint]
    reference_topic, measured_topic, command_topic = (
        f'/{name}' for name in (REFERENCE_TOPIC, JOINT_STATES_TOPIC, COMMAND_TOPIC))
    with BagWriter(path, storage=storage, custom_data={'case': case} if case else None) as bag:
        for topic in (reference_topic, measured_topic) + ((command_topic,) if command is not None
                                                          else ()):
            bag.add_topic(topic, JOINT_STATE_TYPE, [NODE_PUBLISHER_QOS])
        for k, tk in enumerate(times.tolist()):
            capture = start_time_s + tk
            received = capture + estimate_delay_s
            bag.write(reference_topic, seconds_to_ns(received - reference_lead_s),
                      joint_state_message(names, [columns[0][k]], stamp=received -
                                          reference_lead_s))
            bag.write(measured_topic, seconds_to_ns(received),
                      joint_state_message(names, [columns[1][k]], stamp=capture))
            if command is not None:
                bag.write(command_topic, seconds_to_ns(received + command_delay_s),
                          joint_state_message(names, [columns[2][k]], stamp=capture))
    return Path(path)
