"""Every conversion between ROS messages and the plain values the core works with.

- Stamps: :func:`to_seconds`, :func:`to_stamp` (``builtin_interfaces/Time`` <-> float s).
- ``sensor_msgs/JointState``: :func:`joint_state`, :func:`joint_positions`.
- ``sensor_msgs/PointCloud2`` marker frames (fields x, y, z float32 m, id uint32,
  cond float32; an untracked marker has cond <= 0 and NaN x, y, z): :func:`marker_cloud`,
  :func:`marker_arrays`. ``sensor_msgs_py`` is not among the Jazzy wheels, so packing is done
  with a numpy structured dtype built from the ``PointField`` list.
"""

from collections.abc import Iterable, Mapping, Sequence
import math

from builtin_interfaces.msg import Time
import numpy as np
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
    nan = [math.nan] * count

    def floats(values: Sequence[float] | None, field: str) -> list[float]:
        if values is None:
            return list(nan)
        values = [float(v) for v in values]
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


def marker_cloud(ids: Sequence[int], cond: Sequence[float], xyz_m: np.ndarray,
                 stamp: Time | None = None, frame_id: str = 'phasespace') -> PointCloud2:
    """Pack one PhaseSpace frame as a ``PointCloud2``; untracked markers get NaN positions.

    The message's ``fields`` are shared ``PointField`` objects of the marker layout (built
    once); do not modify them in place.
    """
    ids = np.asarray(ids, dtype=np.uint32)
    cond = np.asarray(cond, dtype=np.float32)
    xyz = np.asarray(xyz_m, dtype=np.float32).reshape(-1, 3)
    if not (len(ids) == len(cond) == len(xyz)):
        raise ValueError(f'marker frame: {len(ids)} ids, {len(cond)} cond, {len(xyz)} points')
    words = np.empty((len(ids), _WORDS_PER_MARKER), dtype=_FLOAT_WORD)
    tracked = cond > 0
    np.copyto(words[:, :3], xyz)
    words[~tracked, :3] = np.nan
    words[:, _ID_WORD].view(_UINT_WORD)[:] = ids
    words[:, _COND_WORD] = cond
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
    msg.is_dense = bool(tracked.all())
    msg.data = words.tobytes()
    return msg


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
    cond = words[:, _COND_WORD].copy()
    xyz = words[:, :3].astype(np.float64)
    xyz[~(cond > 0)] = np.nan
    return words[:, _ID_WORD].view(_UINT_WORD).copy(), cond, xyz
