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

# --- stamps -----------------------------------------------------------------------------


#: Stamps are earlier than this (s): ``builtin_interfaces/Time.sec`` is an int32 (2038).
STAMP_LIMIT_S = 2.0 ** 31


def to_seconds(stamp: Time) -> float:
    """Return a ``builtin_interfaces/Time`` as float seconds."""
    return stamp.sec + stamp.nanosec * 1e-9


def to_stamp(seconds: float) -> Time:
    """Return float seconds in [0, :data:`STAMP_LIMIT_S`) as a ``builtin_interfaces/Time``.

    Raises ``ValueError`` for anything else (NaN included) rather than let the int32 seconds
    wrap into a negative or early stamp on the wire.
    """
    if not 0.0 <= seconds < STAMP_LIMIT_S:
        raise ValueError(f'a stamp must be a time in [0, {STAMP_LIMIT_S:.0f}) s, '
                         f'got {seconds!r}')
    sec, nanosec = divmod(int(round(seconds * 1e9)), 1_000_000_000)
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


def marker_cloud(ids: Sequence[int], cond: Sequence[float], xyz_m: np.ndarray,
                 stamp: Time | None = None, frame_id: str = 'phasespace') -> PointCloud2:
    """Pack one PhaseSpace frame as a ``PointCloud2``; untracked markers get NaN positions."""
    ids = np.asarray(ids, dtype=np.uint32)
    cond = np.asarray(cond, dtype=np.float32)
    xyz = np.asarray(xyz_m, dtype=np.float32).reshape(-1, 3)
    if not (len(ids) == len(cond) == len(xyz)):
        raise ValueError(f'marker frame: {len(ids)} ids, {len(cond)} cond, {len(xyz)} points')
    points = np.zeros(len(ids), dtype=MARKER_DTYPE)
    points['id'] = ids
    points['cond'] = cond
    tracked = cond > 0
    for axis, column in zip('xyz', xyz.T, strict=True):
        points[axis] = np.where(tracked, column, np.float32(np.nan))
    msg = PointCloud2()
    if stamp is not None:
        msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.height = 1
    msg.width = len(points)
    msg.fields = [PointField(name=n, offset=o, datatype=t, count=1) for n, o, t in MARKER_FIELDS]
    msg.is_bigendian = False
    msg.point_step = MARKER_DTYPE.itemsize
    msg.row_step = msg.point_step * msg.width
    msg.is_dense = bool(tracked.all())
    msg.data = points.tobytes()
    return msg


def marker_arrays(msg: PointCloud2) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Unpack a marker ``PointCloud2``: ``(ids uint32, cond float32, xyz float64 (N, 3) m)``.

    Raises ``ValueError`` when the fields are not the marker layout. Untracked markers
    (cond <= 0) come back with NaN positions whatever the message carried.
    """
    layout = tuple((f.name, f.offset, f.datatype) for f in msg.fields)
    if layout != MARKER_FIELDS or msg.point_step != MARKER_DTYPE.itemsize or msg.is_bigendian:
        raise ValueError(f'not a marker cloud: fields {[f.name for f in msg.fields]}, '
                         f'point_step {msg.point_step}')
    count = msg.width * msg.height
    data = bytes(msg.data)
    if len(data) != count * MARKER_DTYPE.itemsize:
        raise ValueError(f'marker cloud: {len(data)} bytes for {count} points')
    points = np.frombuffer(data, dtype=MARKER_DTYPE)
    xyz = np.stack([points[a].astype(np.float64) for a in 'xyz'], axis=1)
    cond = points['cond'].copy()
    xyz[~(cond > 0)] = np.nan
    return points['id'].copy(), cond, xyz
