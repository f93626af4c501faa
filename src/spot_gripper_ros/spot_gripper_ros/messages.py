"""Every conversion between ROS messages and the plain values the core works with.

- Stamps: :func:`to_seconds`, :func:`to_stamp` (``builtin_interfaces/Time`` <-> float s).
- ``sensor_msgs/JointState``: :func:`joint_state`, :func:`joint_positions`.
- ``sensor_msgs/PointCloud2`` marker frames (fields x, y, z float32 m, id uint32,
  cond float32; an untracked marker has cond <= 0 and NaN x, y, z): :func:`marker_cloud`,
  :func:`marker_arrays`, and :func:`marker_frame_from_cdr` for a frame taken serialized (a
  ``raw=True`` subscription). ``sensor_msgs_py`` is not among the Jazzy wheels, so packing is
  done with a numpy view of five 4-byte words per marker.

Float arrays are handed to messages as ``array.array('d')``: rclpy then checks the type once,
where a list is checked element by element (about 20 times slower for a 7-joint state).
"""

from array import array
from collections.abc import Iterable, Mapping, Sequence
import math
import struct
from typing import NamedTuple

from builtin_interfaces.msg import Time
import numpy as np
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import JointState, PointCloud2, PointField

from spot_gripper.stamps import stamp_fields, to_seconds  # noqa: F401 (re-exported)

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
        self._velocities_at = _aligned8(_aligned(self._positions_at + 8 * count) + 4)
        self._efforts_at = _aligned8(_aligned(self._velocities_at + 8 * count) + 4)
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
        (frame_id_length,) = struct.unpack_from('<I', data, _CDR_ORIGIN + self._STAMP.size)
        position = _aligned(_CDR_ORIGIN + self._STAMP.size + 4 + frame_id_length)
        (count,) = struct.unpack_from('<I', data, position)
        position += 4
        for _ in range(count):
            (length,) = struct.unpack_from('<I', data, position)
            position = _aligned(position + 4 + length)
        position += 4  # the number of positions
        return _aligned8(position)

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
        self._STAMP.pack_into(self._bytes, _CDR_ORIGIN, stamp.sec, stamp.nanosec)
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
    if data[:2] != _CDR_LITTLE_ENDIAN:
        return None
    try:
        sec, nanosec, frame_id_length = _STAMP_AND_NAME_LENGTH.unpack_from(data, _CDR_ORIGIN)
        start = _aligned(_CDR_ORIGIN + _STAMP_AND_NAME_LENGTH.size + frame_id_length)
        (count,) = _UINT32.unpack_from(data, start)
        position = start + 4
        for _ in range(count):
            (length,) = _UINT32.unpack_from(data, position)
            position = _aligned(position + 4 + length)
        key = data[start:position]
        names = _names_of_bytes.get(key)
        if names is None:
            names = _names_of_cdr(data, start + 4, count, position)
            if names is None:
                return None
            if len(_names_of_bytes) >= _NAMES_CACHE_SIZE:
                _names_of_bytes.clear()
            _names_of_bytes[key] = names
        (values,) = _UINT32.unpack_from(data, position)
        position += 4
        if values:
            position = _aligned8(position)
            positions = struct.unpack_from(f'<{values}d', data, position)
            position += 8 * values
        else:
            positions = ()
        for _ in range(2):  # velocity and effort: only their sizes are checked
            (values,) = _UINT32.unpack_from(data, _aligned(position))
            position = _aligned(position) + 4
            if values:
                position = _aligned8(position) + 8 * values
    except struct.error:
        return None
    if len(data) < position:
        return None
    return JointStateFields(Time(sec=sec, nanosec=nanosec), names, positions)


def _names_of_cdr(data: bytes, position: int, count: int, end: int) -> tuple[str, ...] | None:
    """Return ``count`` CDR strings from ``position`` (None unless each ends in NUL)."""
    names = []
    for _ in range(count):
        (length,) = _UINT32.unpack_from(data, position)
        text = data[position + 4:position + 4 + length]
        if length == 0 or text[-1:] != b'\x00':
            return None
        try:
            names.append(text[:-1].decode())
        except UnicodeDecodeError:
            return None
        position = _aligned(position + 4 + length)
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


def joint_state_from_mapping(values: Mapping[str, float], stamp: Time | None = None,
                             names: Iterable[str] | None = None) -> JointState:
    """Build a ``JointState`` of positions from ``{name: position}`` (in ``names`` order)."""
    order = list(names) if names is not None else list(values)
    return joint_state(order, [values.get(n, math.nan) for n in order], stamp=stamp)


# --- marker frames ----------------------------------------------------------------------

MARKER_FIELDS: tuple[tuple[str, int, int], ...] = (
    # name, offset, datatype
    ('x', 0, PointField.FLOAT32),
    ('y', 4, PointField.FLOAT32),
    ('z', 8, PointField.FLOAT32),
    ('id', 12, PointField.UINT32),
    ('cond', 16, PointField.FLOAT32),
)
#: LED ids and per-LED values of one frame: sequences or arrays.
Ids = Sequence[int] | np.ndarray
Values = Sequence[float] | np.ndarray

MARKER_DTYPE = np.dtype({
    'names': ['x', 'y', 'z', 'id', 'cond'],
    'formats': ['<f4', '<f4', '<f4', '<u4', '<f4'],
    'offsets': [0, 4, 8, 12, 16],
    'itemsize': 20,
})
# The same layout as five little-endian 4-byte words per point (x, y, z, id, cond): packing
# and unpacking are whole-array operations on a (N, 5) view, with no loop over fields.
_WORDS_PER_MARKER = MARKER_DTYPE.itemsize // 4
_ID_WORD, _COND_WORD = 3, 4
_FLOAT_WORD = np.dtype('<f4')
_UINT_WORD = np.dtype('<u4')
_MARKER_POINT_FIELDS = tuple(PointField(name=n, offset=o, datatype=t, count=1)
                             for n, o, t in MARKER_FIELDS)


def marker_cloud(ids: Ids, cond: Values, xyz_m: np.ndarray,
                 stamp: Time | None = None, frame_id: str = 'phasespace') -> PointCloud2:
    """Pack one PhaseSpace frame as a ``PointCloud2``; untracked markers get NaN positions.

    The message's ``fields`` are shared ``PointField`` objects of the marker layout (built
    once); do not modify them in place.
    """
    words, dense = _marker_words(ids, cond, xyz_m)
    msg = PointCloud2()
    if stamp is not None:
        msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.height = 1
    msg.width = len(words)
    msg.fields = list(_MARKER_POINT_FIELDS)
    msg.is_bigendian = False
    msg.point_step = MARKER_DTYPE.itemsize
    msg.row_step = msg.point_step * msg.width
    msg.is_dense = dense
    msg.data = words.tobytes()
    return msg


def _marker_words(ids: Ids, cond: Values, xyz_m: np.ndarray) -> tuple[np.ndarray, bool]:
    """Return the (N, 5) float32 words of a marker frame and whether every marker is tracked."""
    id_words = np.asarray(ids, dtype=np.uint32)
    cond_words = np.asarray(cond, dtype=np.float32)
    xyz = np.asarray(xyz_m, dtype=np.float32).reshape(-1, 3)
    if not (len(id_words) == len(cond_words) == len(xyz)):
        raise ValueError(f'marker frame: {len(id_words)} ids, {len(cond_words)} cond, '
                         f'{len(xyz)} points')
    words = np.empty((len(id_words), _WORDS_PER_MARKER), dtype=_FLOAT_WORD)
    tracked = cond_words > 0
    np.copyto(words[:, :3], xyz)
    words[~tracked, :3] = np.nan
    words[:, _ID_WORD].view(_UINT_WORD)[:] = id_words
    words[:, _COND_WORD] = cond_words
    return words, bool(tracked.all())


class SerializedMarkerCloud:
    """Marker clouds of one ``frame_id`` serialized without building a message.

    :meth:`serialize` returns the CDR bytes of ``marker_cloud(ids, cond, xyz_m, stamp,
    frame_id)`` for a ``publish(bytes)``: a template per marker count (serialized once, and
    checked once against a real deserialisation) with the stamp, the data and ``is_dense``
    written in place.
    """

    _STAMP = struct.Struct('<iI')

    def __init__(self, frame_id: str = 'phasespace') -> None:
        self.frame_id = frame_id
        self._templates: dict[int, tuple[bytearray, int, int]] = {}

    def serialize(self, ids: Ids, cond: Values, xyz_m: np.ndarray, stamp: Time) -> bytes:
        """Return the serialized marker cloud of one frame (see :func:`marker_cloud`)."""
        words, dense = _marker_words(ids, cond, xyz_m)
        data, offset, size = self._template(len(words))
        self._STAMP.pack_into(data, _CDR_ORIGIN, stamp.sec, stamp.nanosec)
        data[offset:offset + size] = words.tobytes()
        data[offset + size] = dense
        return bytes(data)

    def _template(self, count: int) -> tuple[bytearray, int, int]:
        """Return (bytes, data offset, data size) of the template for ``count`` markers."""
        template = self._templates.get(count)
        if template is None:
            template = self._templates[count] = self._made(count)
        return template

    def _made(self, count: int) -> tuple[bytearray, int, int]:
        words = np.arange(count * 3, dtype=np.float64).reshape(count, 3)
        ids = np.arange(count, dtype=np.uint32) + 1
        sample = marker_cloud(ids, np.ones(count), words, frame_id=self.frame_id)
        data = bytearray(serialize_message(sample))
        found = _marker_data_of_cdr(bytes(data))
        if found is None:
            raise RuntimeError('the PointCloud2 template is not the marker layout')
        size, offset = count * MARKER_DTYPE.itemsize, found[3]  # the data, then is_dense
        # the walk is checked once against a real deserialisation
        check_ids, check_cond = ids[::-1].copy(), np.where(ids % 2 == 0, 1.0, -1.0)
        self._STAMP.pack_into(data, _CDR_ORIGIN, 3, 4)
        check_words, dense = _marker_words(check_ids, check_cond, words + 0.5)
        data[offset:offset + size] = check_words.tobytes()
        data[offset + size] = dense
        msg = deserialize_message(bytes(data), PointCloud2)
        expected = marker_cloud(check_ids, check_cond, words + 0.5, frame_id=self.frame_id)
        if (msg.header.stamp.sec, msg.header.stamp.nanosec) != (3, 4) or (
                msg.header.frame_id != self.frame_id or bytes(msg.data) != bytes(expected.data)
                or msg.is_dense != expected.is_dense or msg.width != count):
            raise RuntimeError('the PointCloud2 template does not serialize as CDR expects')
        return data, offset, size


def _marker_arrays_of_words(words: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Return ``(ids, cond, xyz)`` of a (N, 5) float32 word view; NaN where untracked."""
    cond = words[:, _COND_WORD].copy()
    xyz = words[:, :3].astype(np.float64)
    xyz[~(cond > 0)] = np.nan
    return words[:, _ID_WORD].view(_UINT_WORD).copy(), cond, xyz


def marker_arrays(msg: PointCloud2) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Unpack a marker ``PointCloud2``: ``(ids uint32, cond float32, xyz float64 (N, 3) m)``.

    Raises ``ValueError`` when the fields are not the marker layout. Untracked markers
    (cond <= 0) come back with NaN positions whatever the message carried. The arrays are
    new (they do not share the message's buffer).
    """
    layout = tuple((f.name, f.offset, f.datatype) for f in msg.fields)
    if layout != MARKER_FIELDS or msg.point_step != MARKER_DTYPE.itemsize or msg.is_bigendian:
        raise ValueError(f'not a marker cloud: fields {[f.name for f in msg.fields]}, '
                         f'point_step {msg.point_step}')
    count = msg.width * msg.height
    data = msg.data  # array.array('B') from rclpy, or any bytes-like object: no copy
    if len(data) != count * MARKER_DTYPE.itemsize:
        raise ValueError(f'marker cloud: {len(data)} bytes for {count} points')
    words = np.frombuffer(data, dtype=_FLOAT_WORD).reshape(count, _WORDS_PER_MARKER)
    return _marker_arrays_of_words(words)


# --- marker frames taken serialized ---------------------------------------------------------
# A PointCloud2 in CDR (little-endian, as every rmw of the suite writes it): the 4-byte
# encapsulation header, then header.stamp (int32 sec, uint32 nanosec), header.frame_id
# (uint32 length with the NUL, the bytes), height and width (uint32, 4-aligned), fields,
# is_bigendian (uint8), point_step, row_step (uint32, 4-aligned), data (uint32 length, the
# bytes), is_dense. Alignment counts from the end of the encapsulation header. From ``fields``
# to ``point_step`` a marker cloud's bytes are always the same but for the padding (which
# writers leave uninitialised): they are compared under a mask that ignores the padding.

_CDR_LITTLE_ENDIAN = b'\x00\x01'
_CDR_ORIGIN = 4
_STAMP_AND_NAME_LENGTH = struct.Struct('<iII')
_TWO_UINT32 = struct.Struct('<II')
_UINT32 = struct.Struct('<I')


def _aligned(position: int) -> int:
    """Return ``position`` moved up to the next 4-byte boundary of the CDR stream."""
    return position + (-(position - _CDR_ORIGIN)) % 4


def _aligned8(position: int) -> int:
    """Return ``position`` moved up to the next 8-byte boundary of the CDR stream."""
    return position + (-(position - _CDR_ORIGIN)) % 8


def _marker_layout() -> tuple[int, int, int]:
    """Return (size, bits, mask) of the serialized marker layout, fields to point_step.

    Walked once over the serialization of an empty marker cloud; ``mask`` keeps every byte of
    a value and drops the padding between them.
    """
    data = serialize_message(marker_cloud([], [], np.empty((0, 3)), frame_id=''))
    start = _aligned(_STAMP_AND_NAME_LENGTH.size + _CDR_ORIGIN + 1) + _TWO_UINT32.size
    values = [(start, 4)]                                   # the number of fields
    position = start + 4
    for _ in _MARKER_POINT_FIELDS:
        (name_length,) = struct.unpack_from('<I', data, position)
        values.append((position, 4 + name_length))          # the name
        position = _aligned(position + 4 + name_length)
        values += [(position, 4), (position + 4, 1)]        # offset, datatype
        position = _aligned(position + 5)
        values.append((position, 4))                        # count
        position += 4
    values.append((position, 1))                            # is_bigendian
    position = _aligned(position + 1)
    values.append((position, 4))                            # point_step
    end = position + 4
    mask = bytearray(end - start)
    for offset, size in values:
        mask[offset - start:offset - start + size] = b'\xff' * size
    bits = int.from_bytes(data[start:end], 'little')
    mask_bits = int.from_bytes(mask, 'little')
    return end - start, bits & mask_bits, mask_bits


_LAYOUT_SIZE, _LAYOUT_BITS, _LAYOUT_MASK = _marker_layout()


def marker_frame_from_cdr(data: bytes) -> tuple[Time, np.ndarray, np.ndarray, np.ndarray]:
    """Unpack a serialized marker ``PointCloud2``: ``(stamp, ids, cond, xyz)``.

    The stamp and the (N, 5) words are read straight from the CDR bytes when they hold the
    marker layout in little-endian CDR; anything else is deserialised and read as
    :func:`marker_arrays` reads a message, so the result (or the ``ValueError``) is the same
    either way. Bytes that do not deserialise raise ``ValueError``.
    """
    found = _marker_words_of_cdr(data)
    if found is None:
        try:
            msg = deserialize_message(data, PointCloud2)
        except Exception as error:  # noqa: BLE001 - rclpy raises several kinds here
            raise ValueError(f'not a serialized PointCloud2 ({len(data)} bytes): '
                             f'{error}') from None
        return msg.header.stamp, *marker_arrays(msg)
    sec, nanosec, words = found
    return Time(sec=sec, nanosec=nanosec), *_marker_arrays_of_words(words)


def _marker_words_of_cdr(data: bytes) -> tuple[int, int, np.ndarray] | None:
    """Return (sec, nanosec, words) of a marker cloud in the expected CDR, else None."""
    found = _marker_data_of_cdr(data)
    if found is None:
        return None
    sec, nanosec, count, offset = found
    words = np.frombuffer(data, dtype=_FLOAT_WORD, count=count * _WORDS_PER_MARKER,
                          offset=offset).reshape(count, _WORDS_PER_MARKER)
    return sec, nanosec, words


def _marker_data_of_cdr(data: bytes) -> tuple[int, int, int, int] | None:
    """Return (sec, nanosec, markers, data offset) of a marker cloud in the expected CDR."""
    if data[:2] != _CDR_LITTLE_ENDIAN:
        return None
    try:
        sec, nanosec, name_length = _STAMP_AND_NAME_LENGTH.unpack_from(data, _CDR_ORIGIN)
        start = _aligned(_CDR_ORIGIN + _STAMP_AND_NAME_LENGTH.size + name_length)
        height, width = _TWO_UINT32.unpack_from(data, start)
        layout = start + _TWO_UINT32.size
        end = layout + _LAYOUT_SIZE
        if int.from_bytes(data[layout:end], 'little') & _LAYOUT_MASK != _LAYOUT_BITS:
            return None
        _, size = _TWO_UINT32.unpack_from(data, end)
    except struct.error:
        return None
    count = width * height
    offset = end + _TWO_UINT32.size
    if size != count * MARKER_DTYPE.itemsize or len(data) < offset + size + 1:
        return None
    return sec, nanosec, count, offset
