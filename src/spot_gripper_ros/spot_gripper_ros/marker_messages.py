"""Marker frames as ``sensor_msgs/PointCloud2``: packing, unpacking, and taken serialized.

A frame's fields are x, y, z (float32, m), id (uint32) and cond (float32); an untracked
marker has cond <= 0 and NaN x, y, z. :func:`marker_cloud` packs a frame,
:func:`marker_arrays` unpacks one, :class:`SerializedMarkerCloud` writes one straight to CDR
bytes from a template and :func:`marker_frame_from_cdr` reads a frame taken serialized (a
``raw=True`` subscription). ``sensor_msgs_py`` is not among the Jazzy wheels, so packing is
done with a numpy view of five 4-byte words per marker.
"""

from collections.abc import Sequence
import struct

from builtin_interfaces.msg import Time
import numpy as np
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import PointCloud2, PointField

from spot_gripper_ros.cdr import (
    CDR_LITTLE_ENDIAN,
    CDR_ORIGIN,
    STAMP_AND_NAME_LENGTH,
    TWO_UINT32,
    aligned,
)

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
        self._STAMP.pack_into(data, CDR_ORIGIN, stamp.sec, stamp.nanosec)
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
        self._STAMP.pack_into(data, CDR_ORIGIN, 3, 4)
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

def _marker_layout() -> tuple[int, int, int]:
    """Return (size, bits, mask) of the serialized marker layout, fields to point_step.

    Walked once over the serialization of an empty marker cloud; ``mask`` keeps every byte of
    a value and drops the padding between them.
    """
    data = serialize_message(marker_cloud([], [], np.empty((0, 3)), frame_id=''))
    start = aligned(STAMP_AND_NAME_LENGTH.size + CDR_ORIGIN + 1) + TWO_UINT32.size
    values = [(start, 4)]                                   # the number of fields
    position = start + 4
    for _ in _MARKER_POINT_FIELDS:
        (name_length,) = struct.unpack_from('<I', data, position)
        values.append((position, 4 + name_length))          # the name
        position = aligned(position + 4 + name_length)
        values += [(position, 4), (position + 4, 1)]        # offset, datatype
        position = aligned(position + 5)
        values.append((position, 4))                        # count
        position += 4
    values.append((position, 1))                            # is_bigendian
    position = aligned(position + 1)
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
    if data[:2] != CDR_LITTLE_ENDIAN:
        return None
    try:
        sec, nanosec, name_length = STAMP_AND_NAME_LENGTH.unpack_from(data, CDR_ORIGIN)
        start = aligned(CDR_ORIGIN + STAMP_AND_NAME_LENGTH.size + name_length)
        height, width = TWO_UINT32.unpack_from(data, start)
        layout = start + TWO_UINT32.size
        end = layout + _LAYOUT_SIZE
        if int.from_bytes(data[layout:end], 'little') & _LAYOUT_MASK != _LAYOUT_BITS:
            return None
        _, size = TWO_UINT32.unpack_from(data, end)
    except struct.error:
        return None
    count = width * height
    offset = end + TWO_UINT32.size
    if size != count * MARKER_DTYPE.itemsize or len(data) < offset + size + 1:
        return None
    return sec, nanosec, count, offset
