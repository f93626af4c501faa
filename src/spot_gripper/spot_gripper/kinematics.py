"""Joint angles from PhaseSpace markers and the forward map back (paper Sec. V.A.2).

Inverse (:func:`joint_angles`, Eqs. 54-64). Each link has an absolute direction in the table
plane; every joint angle is the difference between its link's direction and the link before,
so the chain is evaluated base to tip::

    p1 = p0 + l0 u(theta_B + beta0)                         (61)
    phi_S = atan2(p2 - p1)     theta_S = phi_S - (pi/2 + theta_B)             (54)
    phi_E = atan2(p3 - p2)     theta_E = phi_E - phi_S                        (55)
    p4 = p3 + l1 u(phi_E)                                   (62)
    phi_W = atan2(p5 - p4)     theta_W = phi_W - phi_E                        (56)
    p6 = p5 + l2 u(phi_W + beta1)    p9 = p5 + l2 u(phi_W - beta1)            (63, 64)
    theta_LP = -(atan2(p7 - p6) - phi_W)                                      (57)
    theta_LD = -(atan2(p8 - p7) - (phi_W - theta_LP - beta2))                 (58)
    theta_RP = atan2(p10 - p9) - phi_W                                        (59)
    theta_RD = atan2(p11 - p10) - (phi_W + theta_RP + beta2)                  (60)

with ``u(a) = (cos a, sin a)`` and every angle wrapped to (-pi, pi]. Since
``phi_S = pi/2 + theta_B + theta_S``, ``phi_E = phi_S + theta_E`` and
``phi_W = phi_E + theta_W`` (mod 2 pi), these are the paper's sequential equations written
with the link directions they sum to. The left finger's angles are negated so that closing is
positive on both fingers; at zero distal angle a distal link is bent inward by ``beta2``.

Deviation from the printed paper. The paper prints Eqs. 58, 60, 63 and 64 without theta_W::

    (58) theta_LD = -(atan(...) - (pi/2 + theta_B + theta_S + theta_E - theta_LP - beta2))
    (60) theta_RD = atan(...) - (pi/2 + theta_B + theta_S + theta_E + theta_RP + beta2)
    (63) p6 = p5 + l2 [cos, sin](pi/2 + theta_B + theta_S + theta_E + beta1)
    (64) p9 = p5 + l2 [cos, sin](pi/2 + theta_B + theta_S + theta_E - beta1)

while Eqs. 57 and 59 include it (``pi/2 + theta_B + theta_S + theta_E + theta_W``). The finger
bases and the distal links ride on the wrist link, so the reference direction of all six is
the wrist link's, ``phi_W``, which includes theta_W; the printed forms are right only when
theta_W = 0 (the straight arm) and give wrong proximal joint positions and distal angles
otherwise (the bent arm has theta_W = 90 deg). This module uses the consistent form; the
round trip through :func:`marker_points` checks it for any arm pose.

Missing data. A point that is absent or NaN (an untracked LED), or a NaN base pose, makes
exactly the angles that depend on it NaN (point 0 stands for the base pose):

==============  =================================
joint           depends on points
==============  =================================
shoulder        0, 2
elbow           0, 2, 3
wrist           2, 3, 5
left_proximal   2, 3, 5, 7
left_distal     2, 3, 5, 7, 8
right_proximal  2, 3, 5, 10
right_distal    2, 3, 5, 10, 11
==============  =================================

So the wrist and gripper angles survive the loss of the base pose.

Forward (:func:`chain_points`, :func:`marker_points`, :func:`marker_frame`): positions of all
points and LEDs from joint angles and the base pose, for the mock hardware and the tests.
:func:`fit_base_pose` fits the base pose to the base LEDs; :func:`points_from_markers` turns a
marker frame (ids, cond, xyz) into the points :func:`joint_angles` takes.
"""

from collections.abc import Collection, Mapping, Sequence
from dataclasses import dataclass
import math
from typing import TypeAlias

import numpy as np
from numpy.typing import ArrayLike

from spot_gripper.geometry import MEASURED_POINTS, Geometry, default_geometry
from spot_gripper.joints import ALL_JOINTS

#: Points :func:`joint_angles` takes: 0 (the base reference point) and the measured ones.
INPUT_POINTS: tuple[int, ...] = (0, *MEASURED_POINTS)

#: One point: (x, y) or (x, y, z), a sequence or an array (only x and y are read).
Point: TypeAlias = Sequence[float] | np.ndarray

_TWO_PI = 2.0 * math.pi
_NAN_XY = (math.nan, math.nan)
_NAN_XYZ = (math.nan, math.nan, math.nan)

# The per-frame work uses plain floats: numpy's per-call overhead on 2-vectors would cost
# several times the arithmetic.
XY = tuple[float, float]


def wrap_angle(angle: float) -> float:
    """Return ``angle`` wrapped to (-pi, pi]; NaN stays NaN."""
    wrapped = math.pi - (math.pi - angle) % _TWO_PI
    if wrapped <= -math.pi:  # rounding at the lower edge
        wrapped += _TWO_PI
    return wrapped


def _along(start: XY, length: float, angle: float) -> XY:
    """Return the point ``length`` from ``start`` in direction ``angle`` (NaN propagates)."""
    return start[0] + length * math.cos(angle), start[1] + length * math.sin(angle)


def _direction(start: XY, end: XY) -> float:
    """Return the direction of ``start -> end`` (NaN when either point is NaN)."""
    return math.atan2(end[1] - start[1], end[0] - start[0])


def _xy(points: Mapping[int, Point], number: int) -> XY:
    """Return point ``number`` as (x, y); NaN for an absent or non-finite point."""
    if number not in points:
        return _NAN_XY
    value = points[number]
    try:
        x, y = float(value[0]), float(value[1])
    except (TypeError, IndexError, ValueError) as error:
        raise ValueError(f'point {number}: expected (x, y), got {value!r}') from error
    if not (math.isfinite(x) and math.isfinite(y)):
        return _NAN_XY
    return x, y


def joint_angles(points: Mapping[int, Point], base_yaw: float,
                 geometry: Geometry | None = None) -> dict[str, float]:
    """Return the seven joint angles (rad, wrapped to (-pi, pi]) from marker points.

    Parameters
    ----------
    points
        ``{paper point number: (x, y)}`` in metres for points 0 (base reference point), 2, 3,
        5, 7, 8, 10, 11; extra coordinates (z) are ignored, other point numbers are ignored.
        An absent or NaN point makes the angles that depend on it NaN.
    base_yaw
        Base yaw theta_B (rad); NaN makes shoulder and elbow NaN.
    geometry
        Default :func:`spot_gripper.geometry.default_geometry`.

    Returns
    -------
    dict
        ``{joint name: angle}`` for every name of :data:`spot_gripper.joints.ALL_JOINTS`.

    """
    g = default_geometry() if geometry is None else geometry
    p = {n: _xy(points, n) for n in INPUT_POINTS}
    yaw = float(base_yaw)
    p1 = _along(p[0], g.l0, yaw + g.beta0)                          # Eq. 61
    phi_s = _direction(p1, p[2])
    phi_e = _direction(p[2], p[3])
    p4 = _along(p[3], g.l1, phi_e)                                  # Eq. 62
    phi_w = _direction(p4, p[5])
    p6 = _along(p[5], g.l2, phi_w + g.beta1)                        # Eq. 63, with theta_W
    p9 = _along(p[5], g.l2, phi_w - g.beta1)                        # Eq. 64, with theta_W
    phi_lp = _direction(p6, p[7])
    phi_rp = _direction(p9, p[10])
    left_proximal = wrap_angle(-(phi_lp - phi_w))                   # Eq. 57
    right_proximal = wrap_angle(phi_rp - phi_w)                     # Eq. 59
    angles = {
        'shoulder': wrap_angle(phi_s - (math.pi / 2.0 + yaw)),      # Eq. 54
        'elbow': wrap_angle(phi_e - phi_s),                         # Eq. 55
        'wrist': wrap_angle(phi_w - phi_e),                         # Eq. 56
        'left_proximal': left_proximal,
        # Eq. 58 with theta_W: the reference is phi_W - theta_LP - beta2
        'left_distal': wrap_angle(
            -(_direction(p[7], p[8]) - (phi_w - left_proximal - g.beta2))),
        'right_proximal': right_proximal,
        # Eq. 60 with theta_W: the reference is phi_W + theta_RP + beta2
        'right_distal': wrap_angle(
            _direction(p[10], p[11]) - (phi_w + right_proximal + g.beta2)),
    }
    return {name: angles[name] for name in ALL_JOINTS}


# --- forward map ------------------------------------------------------------------------


def _angles(angles: Mapping[str, float]) -> dict[str, float]:
    missing = [name for name in ALL_JOINTS if name not in angles]
    if missing:
        raise ValueError(f'joint angles missing for {missing}')
    return {name: float(angles[name]) for name in ALL_JOINTS}


def _base(base_pose: Sequence[float]) -> tuple[float, float, float]:
    if len(base_pose) != 3:
        raise ValueError(f'base pose must be (x, y, yaw), got {base_pose!r}')
    x, y, yaw = (float(v) for v in base_pose)
    return x, y, yaw


def chain_points(angles: Mapping[str, float], base_pose: Sequence[float],
                 geometry: Geometry | None = None) -> dict[int, np.ndarray]:
    """Return all points p0..p11 of the model, ``{point number: (x, y)}`` in metres.

    Parameters
    ----------
    angles
        ``{joint name: angle (rad)}`` for all seven joints (gripper angles positive closing).
    base_pose
        ``(x0, y0, theta_B)``: base reference point (m) and yaw (rad).
    geometry
        Default :func:`spot_gripper.geometry.default_geometry`.

    """
    g = default_geometry() if geometry is None else geometry
    return {n: np.array(xy) for n, xy in _chain_xy(_angles(angles), _base(base_pose), g).items()}


def _chain_xy(a: Mapping[str, float], base: tuple[float, float, float],
              g: Geometry) -> dict[int, XY]:
    """Return the points of :func:`chain_points` as plain (x, y) floats."""
    x0, y0, yaw = base
    p: dict[int, XY] = {0: (x0, y0)}
    p[1] = _along(p[0], g.l0, yaw + g.beta0)
    phi_s = math.pi / 2.0 + yaw + a['shoulder']
    p[2] = _along(p[1], g.upper_arm, phi_s)
    phi_e = phi_s + a['elbow']
    p[3] = _along(p[2], g.forearm, phi_e)
    p[4] = _along(p[3], g.l1, phi_e)
    phi_w = phi_e + a['wrist']
    p[5] = _along(p[4], g.wrist_link, phi_w)
    p[6] = _along(p[5], g.l2, phi_w + g.beta1)
    phi_lp = phi_w - a['left_proximal']
    p[7] = _along(p[6], g.proximal_link, phi_lp)
    p[8] = _along(p[7], g.distal_link, phi_lp - g.beta2 - a['left_distal'])
    p[9] = _along(p[5], g.l2, phi_w - g.beta1)
    phi_rp = phi_w + a['right_proximal']
    p[10] = _along(p[9], g.proximal_link, phi_rp)
    p[11] = _along(p[10], g.distal_link, phi_rp + g.beta2 + a['right_distal'])
    return p


def base_marker_points(base_pose: Sequence[float],
                       geometry: Geometry | None = None) -> dict[int, np.ndarray]:
    """Return ``{LED id: (x, y)}`` of the base LEDs for base pose ``(x0, y0, theta_B)``."""
    g = default_geometry() if geometry is None else geometry
    return {marker: np.array(xy) for marker, xy in _base_marker_xy(_base(base_pose), g).items()}


def _base_marker_xy(base: tuple[float, float, float], g: Geometry) -> dict[int, XY]:
    """Return the points of :func:`base_marker_points` as plain (x, y) floats."""
    x0, y0, yaw = base
    c, s = math.cos(yaw), math.sin(yaw)
    return {marker: (x0 + c * bx - s * by, y0 + s * bx + c * by)
            for marker, bx, by in g.base_markers}


def marker_points(angles: Mapping[str, float], base_pose: Sequence[float],
                  geometry: Geometry | None = None) -> dict[int, np.ndarray]:
    """Return ``{LED id: (x, y)}`` in metres of every LED: the measured points and the base.

    The forward map of :func:`joint_angles`: what the PhaseSpace cameras would report for
    these joint angles and base pose ``(x0, y0, theta_B)``. LED ids are the geometry's
    (``point_marker_ids``, ``base_marker_ids``).
    """
    g = default_geometry() if geometry is None else geometry
    return {marker: np.array(xy) for marker, xy in _marker_xy(angles, base_pose, g).items()}


def _marker_xy(angles: Mapping[str, float], base_pose: Sequence[float],
               g: Geometry) -> dict[int, XY]:
    """Return the LEDs of :func:`marker_points` as plain (x, y) floats."""
    a = _angles(angles)
    base = _base(base_pose)
    points = _chain_xy(a, base, g)
    leds = {marker: points[point] for point, marker in g.point_marker_ids}
    leds.update(_base_marker_xy(base, g))
    return leds


def marker_frame(angles: Mapping[str, float], base_pose: Sequence[float],
                 geometry: Geometry | None = None, z_m: float = 0.0,
                 untracked: Collection[int] = ()) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Return one synthetic marker frame ``(ids, cond, xyz)`` as a PhaseSpace frame carries it.

    ``ids`` (uint32) in the geometry's order (:attr:`Geometry.marker_ids`), ``cond`` 1.0 for a
    tracked LED and -1.0 for the LED ids in ``untracked`` (whose positions are NaN), ``xyz``
    (N, 3) metres at height ``z_m``. The arrays fit ``marker_cloud`` of the ROS package.
    """
    g = default_geometry() if geometry is None else geometry
    leds = _marker_xy(angles, base_pose, g)
    order = g.marker_ids
    z = float(z_m)
    rows = []
    for marker in order:
        if marker in untracked:
            rows.append(_NAN_XYZ)
        else:
            x, y = leds[marker]
            rows.append((x, y, z))
    ids = np.array(order, dtype=np.uint32)
    cond = np.array([-1.0 if marker in untracked else 1.0 for marker in order],
                    dtype=np.float32)
    return ids, cond, np.array(rows, dtype=float).reshape(len(order), 3)


# --- base pose and marker frames --------------------------------------------------------


@dataclass(frozen=True)
class BasePose:
    """The base pose fitted to the base LEDs: p0 = (x, y) (m), yaw theta_B (rad).

    All NaN when too few base LEDs were tracked (or the fit was rejected).
    ``rms_residual`` (m) is the root-mean-square distance between the fitted and the measured
    LED positions; ``markers_used`` the number of base LEDs that entered the fit.
    """

    x: float
    y: float
    yaw: float
    rms_residual: float
    markers_used: int

    @property
    def valid(self) -> bool:
        """Return whether the pose is known (not NaN)."""
        return not (math.isnan(self.x) or math.isnan(self.y) or math.isnan(self.yaw))


def fit_base_pose(markers: Mapping[int, Point], geometry: Geometry | None = None,
                  min_markers: int = 3,
                  max_rms_residual: float = math.inf) -> BasePose:
    """Fit the base pose (x0, y0, theta_B) to the tracked base LEDs (2-D least squares).

    The rigid transform minimising the squared distances between the geometry's base LED
    positions (base frame) and the measured ones (Procrustes without scale).

    Parameters
    ----------
    markers
        ``{LED id: (x, y[, z])}`` metres; ids other than the base LEDs, and NaN positions, are
        ignored.
    geometry
        Default :func:`spot_gripper.geometry.default_geometry`.
    min_markers
        Fewest base LEDs to fit from (>= 2; the default 3 tolerates one lost LED of four and
        still over-determines the fit).
    max_rms_residual
        Reject the fit (NaN pose) when the RMS residual exceeds this (m), e.g. a reflection
        taken for an LED.

    """
    if min_markers < 2:
        raise ValueError(f'min_markers must be >= 2, got {min_markers}')
    g = default_geometry() if geometry is None else geometry
    pairs = []  # (model x, model y, measured x, measured y)
    for marker, bx, by in g.base_markers:
        if marker in markers:
            mx, my = _xy(markers, marker)
            if not math.isnan(mx):
                pairs.append((bx, by, mx, my))
    count = len(pairs)
    lost = BasePose(math.nan, math.nan, math.nan, math.nan, count)
    if count < min_markers:
        return lost
    bxm, bym, mxm, mym = (sum(column) / count for column in zip(*pairs, strict=True))
    sine = cosine = 0.0
    for bx, by, mx, my in pairs:
        bx, by, mx, my = bx - bxm, by - bym, mx - mxm, my - mym
        sine += bx * my - by * mx
        cosine += bx * mx + by * my
    if math.hypot(sine, cosine) < 1e-12:
        return lost
    yaw = math.atan2(sine, cosine)
    c, s = math.cos(yaw), math.sin(yaw)
    x0 = mxm - (c * bxm - s * bym)
    y0 = mym - (s * bxm + c * bym)
    squared = sum((x0 + c * bx - s * by - mx) ** 2 + (y0 + s * bx + c * by - my) ** 2
                  for bx, by, mx, my in pairs)
    residual = math.sqrt(squared / count)
    if not residual <= max_rms_residual:
        return BasePose(math.nan, math.nan, math.nan, residual, count)
    return BasePose(x0, y0, yaw, residual, count)


@dataclass(frozen=True)
class MarkerPoints:
    """One marker frame in model terms.

    Attributes
    ----------
    points
        ``{point number: (x, y)}`` for 0 (the fitted base point) and every measured point;
        NaN where unknown.
    base
        The fitted :class:`BasePose`.
    untracked
        LED ids of the geometry that were missing or untracked (cond <= 0) in the frame.

    """

    points: dict[int, np.ndarray]
    base: BasePose
    untracked: tuple[int, ...]


def tracked_markers(ids: ArrayLike, cond: ArrayLike, xyz: ArrayLike) -> dict[int, np.ndarray]:
    """Return ``{LED id: (x, y, z)}`` of the tracked markers (cond > 0, finite position).

    Raises ``ValueError`` for arrays of different lengths or an id appearing twice.
    """
    return {marker: np.array(row) for marker, row in _tracked_rows(ids, cond, xyz).items()}


def _tracked_rows(ids: ArrayLike, cond: ArrayLike, xyz: ArrayLike) -> dict[int, list[float]]:
    """Return the markers of :func:`tracked_markers` as plain [x, y, z] floats."""
    ids = np.asarray(ids).reshape(-1).tolist()
    cond = np.asarray(cond, dtype=float).reshape(-1).tolist()
    rows = np.asarray(xyz, dtype=float).reshape(-1, 3).tolist()
    if not len(ids) == len(cond) == len(rows):
        raise ValueError(f'marker frame: {len(ids)} ids, {len(cond)} cond, {len(rows)} points')
    if len(set(ids)) != len(ids):
        twice = sorted({int(i) for i in ids if ids.count(i) > 1})
        raise ValueError(f'marker frame: LED id(s) {twice} appear twice')
    finite = math.isfinite
    return {int(i): row for i, c, row in zip(ids, cond, rows, strict=True)
            if c > 0 and finite(row[0]) and finite(row[1]) and finite(row[2])}


def points_from_markers(ids: ArrayLike, cond: ArrayLike, xyz: ArrayLike,
                        geometry: Geometry | None = None, min_base_markers: int = 3,
                        max_base_residual: float = math.inf) -> MarkerPoints:
    """Turn a marker frame into model points via the geometry's LED id map.

    Parameters
    ----------
    ids, cond, xyz
        The frame as ``marker_arrays`` of the ROS package returns it: LED ids, condition
        (<= 0 untracked), positions (N, 3) in metres. LEDs the geometry does not know are
        ignored.
    geometry
        Default :func:`spot_gripper.geometry.default_geometry`.
    min_base_markers, max_base_residual
        Passed to :func:`fit_base_pose`.

    Returns
    -------
    MarkerPoints
        Feed ``result.points`` and ``result.base.yaw`` to :func:`joint_angles`.

    """
    g = default_geometry() if geometry is None else geometry
    points, base, untracked = marker_frame_points(ids, cond, xyz, g, min_base_markers,
                                                  max_base_residual)
    return MarkerPoints(points={n: np.array(xy[:2]) for n, xy in points.items()}, base=base,
                        untracked=untracked)


def marker_frame_points(ids: ArrayLike, cond: ArrayLike, xyz: ArrayLike, geometry: Geometry,
                        min_base_markers: int = 3, max_base_residual: float = math.inf,
                        ) -> tuple[dict[int, Sequence[float]], BasePose, tuple[int, ...]]:
    """Return what :func:`points_from_markers` does, the points as plain floats.

    ``(points, base, untracked)``: ``{point number: (x, y[, z])}`` (NaN where unknown), the
    fitted base pose and the untracked LED ids; the per-frame path of the joint estimator,
    which feeds the points straight to :func:`joint_angles`.
    """
    g = geometry
    tracked = _tracked_rows(ids, cond, xyz)
    base = fit_base_pose(tracked, g, min_base_markers, max_base_residual)
    points: dict[int, Sequence[float]] = {0: (base.x, base.y)}
    for point, marker in g.point_marker_ids:
        points[point] = tracked.get(marker, _NAN_XY)
    untracked = tuple(marker for marker in g.marker_ids if marker not in tracked)
    return points, base, untracked
