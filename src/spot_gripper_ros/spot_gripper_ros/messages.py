"""Every conversion between ROS messages and the plain values the core works with.

- Stamps: :func:`to_seconds`, :func:`to_stamp` (``builtin_interfaces/Time`` <-> float s).
- ``sensor_msgs/JointState``: :func:`joint_state`, :func:`joint_positions`.
- Marker frames (``sensor_msgs/PointCloud2``) are converted in
  :mod:`spot_gripper_ros.marker_messages`.

Float arrays are handed to messages as ``array.array('d')``: rclpy then checks the type once,
where a list is checked element by element (about 20 times slower for a 7-joint state).
"""

from array import array
from collections.abc import Sequence
import math
import struct
from typing import NamedTuple

from builtin_interfaces.msg import Time
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import JointState

from spot_gripper.stamps import stamp_fields, to_seconds  # noqa: F401 (re-exported)
from spot_gripper_ros.cdr import (
    CDR_LITTLE_ENDIAN,
    CDR_ORIGIN,
    STAMP_AND_NAME_LENGTH,
    UINT32,
    aligned,
    aligned8,
)

# --- stamps -----------------------------------------------------------------------------
# The arithmetic is the core's (spot_gripper.stamps): ``to_seconds`` takes a Time as it is.


def to_stamp(seconds: float) -> Time:
    """Return float seconds in [0, 2**31) as a ``builtin_interfaces/Time``.

    Raises ``ValueError`` for anything else (NaN included) rather than let the int32 seconds
    wrap into a negative or early stamp on the wire (:func:`spot_gripper.stamps.stamp_fields`).
    """
    sec, nanosec = stamp_fields(seconds)
    return Time(sec=sec, nanosec=nanosec)


# --- joint states -----------------------------------------------------------------------


def joint_state(names: Sequence[str], positions: Sequence[float],
                velocities: Sequence[float] | None = None,
                efforts: Sequence[float] | None = None,
                stamp: Time | None = None, frame_id: str = '') -> JointState:
    """Build a ``JointState``; missing velocity or effort arrays are filled with NaN.

    No array is left empty: rclpy serialises a message ending in an empty float64 array with
    trailing padding that strict CDR readers (rosbags) reject.
    """
    count = len(names)

    def floats(values: Sequence[float] | None, field: str) -> array:
        if values is None:
            return array('d', [math.nan]) * count
        values = array('d', values)
        if len(values) != count:
            raise ValueError(f'JointState {field}: {len(values)} values for {count} names')
        return values

    msg = JointState()
    if stamp is not None:
        msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.name = list(names)
    msg.position = floats(positions, 'position')
    msg.velocity = floats(velocities, 'velocity')
    msg.effort = floats(efforts, 'effort')
    return msg


class SerializedJointState:
    """A ``JointState`` of fixed names serialized once; each message patches stamp and values.

    :meth:`serialize` returns the CDR bytes of ``joint_state(names, positions, stamp=stamp)``
    (velocity and effort NaN, frame_id empty) for a ``publish(bytes)``, without building a
    message: the template's bytes with the stamp and the float64 positions written in place.
    A template of no names (an ``actuator_bank/command`` that moves nothing) is exactly the
    message's CDR, without the padding rclpy adds after empty arrays.
    Made ``with_velocities`` (``with_efforts``), the template also takes the velocities (the
    efforts) of each message, as ``joint_state(names, positions, velocities, efforts,
    stamp=stamp)`` has them; those it does not take stay NaN.
    """

    _STAMP = struct.Struct('<iI')

    def __init__(self, names: Sequence[str], with_velocities: bool = False,
                 with_efforts: bool = False) -> None:
        self.names = tuple(names)
        self.with_velocities = with_velocities
        self.with_efforts = with_efforts
        count = len(self.names)
        self._values = struct.Struct(f'<{count}d')
        template = serialize_message(joint_state(self.names, [math.nan] * count))
        self._bytes = bytearray(template)
        self._positions_at = self._walk_to_positions()
        if not count:
            # no names (a command that moves nothing): rclpy pads a message ending in empty
            # arrays past its end, which strict CDR readers (rosbags) refuse; it ends after
            # the velocities' and the efforts' counts (4 bytes each)
            del self._bytes[self._positions_at + 8:]
        self._velocities_at = aligned8(aligned(self._positions_at + 8 * count) + 4)
        self._efforts_at = aligned8(aligned(self._velocities_at + 8 * count) + 4)
        # the walk is checked once against a real deserialisation
        given = [[float(i) + 0.5 + field for i in range(count)] for field in range(3)]
        data = self.serialize(Time(sec=1, nanosec=2), given[0],
                              given[1] if with_velocities else None,
                              given[2] if with_efforts else None)
        msg = deserialize_message(data, JointState)
        expected = [given[0], given[1] if with_velocities else [math.nan] * count,
                    given[2] if with_efforts else [math.nan] * count]
        read = [list(msg.position), list(msg.velocity), list(msg.effort)]
        if (msg.header.stamp.sec, msg.header.stamp.nanosec) != (1, 2) or tuple(
                msg.name) != self.names or not all(
                len(got) == count and all(a == b or (math.isnan(a) and math.isnan(b))
                                          for a, b in zip(got, want, strict=True))
                for got, want in zip(read, expected, strict=True)):
            raise RuntimeError('the JointState template does not serialize as CDR expects')

    def _walk_to_positions(self) -> int:
        """Return where the position values start: after stamp, frame_id, names, the count."""
        data = self._bytes
        (frame_id_length,) = struct.unpack_from('<I', data, CDR_ORIGIN + self._STAMP.size)
        position = aligned(CDR_ORIGIN + self._STAMP.size + 4 + frame_id_length)
        (count,) = struct.unpack_from('<I', data, position)
        position += 4
        for _ in range(count):
            (length,) = struct.unpack_from('<I', data, position)
            position = aligned(position + 4 + length)
        position += 4  # the number of positions
        return aligned8(position) if count else position

    def serialize(self, stamp: Time, positions: Sequence[float],
                  velocities: Sequence[float] | None = None,
                  efforts: Sequence[float] | None = None) -> bytes:
        """Return the serialized message stamped ``stamp`` with ``positions`` (rad).

        ``velocities`` and ``efforts``: given exactly when the template is made to take them.
        """
        if (velocities is not None) != self.with_velocities or (
                efforts is not None) != self.with_efforts:
            raise ValueError('velocities (efforts) are given exactly when the template is '
                             'made with_velocities (with_efforts)')
        self._STAMP.pack_into(self._bytes, CDR_ORIGIN, stamp.sec, stamp.nanosec)
        self._values.pack_into(self._bytes, self._positions_at, *positions)
        if velocities is not None:
            self._values.pack_into(self._bytes, self._velocities_at, *velocities)
        if efforts is not None:
            self._values.pack_into(self._bytes, self._efforts_at, *efforts)
        return bytes(self._bytes)


class JointStateFields(NamedTuple):
    """What a loop node reads of a ``JointState``: the stamp, the names, the positions."""

    stamp: Time
    name: tuple[str, ...]
    position: tuple[float, ...]


def positions_by_name(fields: JointStateFields) -> dict[str, float]:
    """Return ``{name: position}``, NaN where a position is missing (as ``joint_positions``)."""
    positions = fields.position
    count = len(positions)
    return {name: positions[i] if i < count else math.nan for i, name in enumerate(fields.name)}


def joint_state_fields(data: bytes) -> JointStateFields:
    """Return the stamp, names and positions of a serialized ``JointState``.

    Read straight from little-endian CDR (names of bytes seen before come from a cache);
    anything else is deserialised, so the result is that of the message either way. Bytes
    that do not deserialise raise ``ValueError``.
    """
    fields = _joint_state_fields_of_cdr(data)
    if fields is not None:
        return fields
    try:
        msg = deserialize_message(data, JointState)
    except Exception as error:  # noqa: BLE001 - rclpy raises several kinds here
        raise ValueError(f'not a serialized JointState ({len(data)} bytes): {error}') from None
    return JointStateFields(msg.header.stamp, tuple(msg.name), tuple(msg.position))


_NAMES_CACHE_SIZE = 64
_names_of_bytes: dict[bytes, tuple[str, ...]] = {}


def _joint_state_fields_of_cdr(data: bytes) -> JointStateFields | None:
    """Return the fields of a JointState in little-endian CDR, else None."""
    if data[:2] != CDR_LITTLE_ENDIAN:
        return None
    try:
        sec, nanosec, frame_id_length = STAMP_AND_NAME_LENGTH.unpack_from(data, CDR_ORIGIN)
        start = aligned(CDR_ORIGIN + STAMP_AND_NAME_LENGTH.size + frame_id_length)
        (count,) = UINT32.unpack_from(data, start)
        position = start + 4
        for _ in range(count):
            (length,) = UINT32.unpack_from(data, position)
            position = aligned(position + 4 + length)
        key = data[start:position]
        names = _names_of_bytes.get(key)
        if names is None:
            names = _names_of_cdr(data, start + 4, count, position)
            if names is None:
                return None
            if len(_names_of_bytes) >= _NAMES_CACHE_SIZE:
                _names_of_bytes.clear()
            _names_of_bytes[key] = names
        (values,) = UINT32.unpack_from(data, position)
        position += 4
        if values:
            position = aligned8(position)
            positions = struct.unpack_from(f'<{values}d', data, position)
            position += 8 * values
        else:
            positions = ()
        for _ in range(2):  # velocity and effort: only their sizes are checked
            (values,) = UINT32.unpack_from(data, aligned(position))
            position = aligned(position) + 4
            if values:
                position = aligned8(position) + 8 * values
    except struct.error:
        return None
    if len(data) < position:
        return None
    return JointStateFields(Time(sec=sec, nanosec=nanosec), names, positions)


def _names_of_cdr(data: bytes, position: int, count: int, end: int) -> tuple[str, ...] | None:
    """Return ``count`` CDR strings from ``position`` (None unless each ends in NUL)."""
    names = []
    for _ in range(count):
        (length,) = UINT32.unpack_from(data, position)
        text = data[position + 4:position + 4 + length]
        if length == 0 or text[-1:] != b'\x00':
            return None
        try:
            names.append(text[:-1].decode())
        except UnicodeDecodeError:
            return None
        position = aligned(position + 4 + length)
    return tuple(names) if position == end else None


def joint_positions(msg: JointState) -> dict[str, float]:
    """Return ``{name: position}`` of a ``JointState`` (NaN where a position is missing)."""
    positions = list(msg.position)
    return {name: positions[i] if i < len(positions) else math.nan
            for i, name in enumerate(msg.name)}


def joint_field(msg: JointState, field: str) -> dict[str, float]:
    """Return ``{name: value}`` of one array field (``position``/``velocity``/``effort``)."""
    values = list(getattr(msg, field))
    return {name: values[i] if i < len(values) else math.nan
            for i, name in enumerate(msg.name)}
