"""Geometry of the SPOT arm and gripper and the PhaseSpace LED layout (paper Table 1).

The kinematic model is the paper's (Sec. V.A.2, Figs. 8-9). Points in the table plane:

====  =====================================================  ==========
 p     what                                                   source
====  =====================================================  ==========
 0     base reference point (x0, y0)                          base LEDs
 1     shoulder joint, ``l0`` from p0 at ``beta0``            Eq. 61
 2     elbow LED (on the elbow axis)                          LED
 3     forearm LED                                            LED
 4     wrist joint, ``l1`` beyond p3 along the forearm        Eq. 62
 5     palm LED on the wrist link                             LED
 6/9   left/right proximal joint, ``l2`` from p5 at +/-beta1  Eqs. 63-64
 7/10  left/right distal joint LED                            LED
 8/11  left/right fingertip LED                               LED
====  =====================================================  ==========

Table 1 gives ``l0, l1, l2, beta0, beta1, beta2``. The forward model (mock hardware, tests) also
needs the link lengths p1-p2, p2-p3, p4-p5, p6-p7 and p7-p8, which the paper does not give;
they are configuration (``config/geometry.yaml``), documented there. The inverse needs only
directions, so those lengths never affect the measured joint angles.

Everything is SI and radians inside :class:`Geometry`; the parameter file uses ``*_mm`` and
``*_deg`` keys.
"""

from collections.abc import Mapping
from dataclasses import dataclass
import functools
import math
import os
from typing import Any

import numpy as np

from spot_gripper.config import (
    ConfigError,
    config_path,
    load_yaml,
    node_parameters,
    reject_unknown,
    require,
)

#: Paper point numbers measured by an LED.
MEASURED_POINTS: tuple[int, ...] = (2, 3, 5, 7, 8, 10, 11)

#: The node whose ``ros__parameters`` hold the ``geometry`` section.
NODE_NAME = 'joint_estimator'

GEOMETRY_FILE = 'geometry.yaml'

_LENGTH_KEYS = {
    'l0': 'l0_mm', 'l1': 'l1_mm', 'l2': 'l2_mm',
    'upper_arm': 'upper_arm_mm', 'forearm': 'forearm_mm', 'wrist_link': 'wrist_link_mm',
    'proximal_link': 'proximal_link_mm', 'distal_link': 'distal_link_mm',
}
_ANGLE_KEYS = {'beta0': 'beta0_deg', 'beta1': 'beta1_deg', 'beta2': 'beta2_deg'}
_ID_KEYS = ('point_marker_ids', 'base_marker_ids', 'base_marker_x_mm', 'base_marker_y_mm')
ALLOWED_KEYS = frozenset(_LENGTH_KEYS.values()) | frozenset(_ANGLE_KEYS.values()) | frozenset(
    _ID_KEYS)

#: What each key of the ``geometry`` section means (parameter descriptions).
KEY_DESCRIPTIONS: dict[str, str] = {
    'l0_mm': 'Table 1 l0 (mm): base point p0 to shoulder joint p1',
    'l1_mm': 'Table 1 l1 (mm): forearm LED p3 to wrist joint p4, along the forearm',
    'l2_mm': 'Table 1 l2 (mm): palm LED p5 to each proximal joint p6, p9',
    'beta0_deg': 'Table 1 beta0 (deg): direction of p0 -> p1 from the base x axis',
    'beta1_deg': 'Table 1 beta1 (deg): p5 -> p6 / p5 -> p9 at +/-beta1 to the wrist link',
    'beta2_deg': 'Table 1 beta2 (deg): inward bend of a distal link at zero distal angle',
    'upper_arm_mm': 'shoulder joint p1 to elbow LED p2 (mm; forward model only)',
    'forearm_mm': 'elbow LED p2 to forearm LED p3 (mm; forward model only)',
    'wrist_link_mm': 'wrist joint p4 to palm LED p5 (mm; forward model only)',
    'proximal_link_mm': 'proximal joint to distal joint LED, p6-p7 and p9-p10 '
                        '(mm; forward model only)',
    'distal_link_mm': 'distal joint LED to fingertip LED, p7-p8 and p10-p11 '
                      '(mm; forward model only)',
    'point_marker_ids': 'PhaseSpace LED id on each measured point p2, p3, p5, p7, p8, p10, p11',
    'base_marker_ids': 'PhaseSpace LED ids of the base LEDs (the base pose is fitted to them)',
    'base_marker_x_mm': 'base LED x positions in the base frame (mm), in base_marker_ids order',
    'base_marker_y_mm': 'base LED y positions in the base frame (mm), in base_marker_ids order',
}


@dataclass(frozen=True)
class Geometry:
    """Link lengths (m), angles (rad) and LED ids of the arm and gripper.

    Attributes
    ----------
    l0, l1, l2
        Table 1 lengths: p0-p1, p3-p4, p5-p6 (= p5-p9), metres.
    beta0, beta1, beta2
        Table 1 angles, radians.
    upper_arm, forearm, wrist_link, proximal_link, distal_link
        p1-p2, p2-p3, p4-p5, p6-p7 (= p9-p10), p7-p8 (= p10-p11), metres; forward model only.
    point_marker_ids
        ``(point number, LED id)`` for each of :data:`MEASURED_POINTS`.
    base_markers
        ``(LED id, x, y)`` of each base LED in the base frame (origin p0, metres).

    """

    l0: float
    l1: float
    l2: float
    beta0: float
    beta1: float
    beta2: float
    upper_arm: float
    forearm: float
    wrist_link: float
    proximal_link: float
    distal_link: float
    point_marker_ids: tuple[tuple[int, int], ...]
    base_markers: tuple[tuple[int, float, float], ...]

    def __post_init__(self) -> None:
        for name in _LENGTH_KEYS:
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f'geometry: {name} must be a length > 0 m, got {value!r}')
        for name in _ANGLE_KEYS:
            value = getattr(self, name)
            if not (math.isfinite(value) and abs(value) <= math.pi):
                raise ValueError(f'geometry: {name} must be an angle in [-pi, pi], got {value!r}')
        points = sorted(p for p, _ in self.point_marker_ids)
        if points != sorted(MEASURED_POINTS):
            raise ValueError(f'geometry: LED ids needed for points {list(MEASURED_POINTS)}, '
                             f'got {points}')
        ids = [i for _, i in self.point_marker_ids] + [m[0] for m in self.base_markers]
        if any(i < 0 for i in ids):
            raise ValueError(f'geometry: LED ids must be >= 0, got {ids}')
        duplicates = sorted({i for i in ids if ids.count(i) > 1})
        if duplicates:
            raise ValueError(f'geometry: LED id(s) {duplicates} used more than once')
        if len(self.base_markers) < 3:
            raise ValueError('geometry: at least 3 base LEDs are needed, '
                             f'got {len(self.base_markers)}')
        xy = np.array([m[1:] for m in self.base_markers], dtype=float)
        if not np.all(np.isfinite(xy)):
            raise ValueError('geometry: base LED positions must be finite')
        if np.linalg.matrix_rank(xy - xy.mean(axis=0), tol=1e-6) < 2:
            raise ValueError('geometry: the base LEDs must not lie on one line')

    @property
    def marker_of_point(self) -> dict[int, int]:
        """Return ``{point number: LED id}`` for the measured points."""
        return dict(self.point_marker_ids)

    @property
    def point_of_marker(self) -> dict[int, int]:
        """Return ``{LED id: point number}`` for the measured points."""
        return {marker: point for point, marker in self.point_marker_ids}

    @property
    def base_marker_ids(self) -> tuple[int, ...]:
        """Return the base LED ids, in the order of :attr:`base_marker_xy`."""
        return tuple(m[0] for m in self.base_markers)

    @property
    def base_marker_xy(self) -> np.ndarray:
        """Return the base LED positions in the base frame, shape (N, 2), metres."""
        return np.array([m[1:] for m in self.base_markers], dtype=float)

    @property
    def marker_ids(self) -> tuple[int, ...]:
        """Return every LED id the geometry knows: the measured points, then the base."""
        return tuple(i for _, i in self.point_marker_ids) + self.base_marker_ids


def geometry_from_parameters(params: Mapping[str, Any], where: str = 'geometry') -> Geometry:
    """Build a :class:`Geometry` from the ``geometry`` parameter section (``*_mm``, ``*_deg``).

    Raises :class:`~spot_gripper.config.ConfigError` naming the key path (``where.key``) of a
    missing, mistyped, unknown or out-of-range value.
    """
    if not isinstance(params, Mapping):
        raise ConfigError(f'{where!r} must be a mapping, got {params!r}')
    reject_unknown(params, ALLOWED_KEYS, where)
    values: dict[str, Any] = {}
    for field, key in _LENGTH_KEYS.items():
        value = require(params, key, float, where)
        if not (math.isfinite(value) and value > 0.0):
            raise ConfigError(f"key '{where}.{key}' must be a length > 0 mm, got {value!r}")
        values[field] = value / 1000.0
    for field, key in _ANGLE_KEYS.items():
        value = require(params, key, float, where)
        if not (math.isfinite(value) and abs(value) <= 180.0):
            raise ConfigError(f"key '{where}.{key}' must be in [-180, 180] deg, got {value!r}")
        values[field] = math.radians(value)

    point_ids = require(params, 'point_marker_ids', Mapping, where)
    point_where = f'{where}.point_marker_ids'
    reject_unknown(point_ids, {f'p{p}' for p in MEASURED_POINTS}, point_where)
    values['point_marker_ids'] = tuple(
        (p, _marker_id(require(point_ids, f'p{p}', int, point_where), f'{point_where}.p{p}'))
        for p in MEASURED_POINTS)

    ids = _list(params, 'base_marker_ids', int, where)
    xs = _list(params, 'base_marker_x_mm', float, where)
    ys = _list(params, 'base_marker_y_mm', float, where)
    if not len(ids) == len(xs) == len(ys):
        raise ConfigError(f'keys {where}.base_marker_ids, base_marker_x_mm, base_marker_y_mm '
                          f'must have the same length, got {len(ids)}, {len(xs)}, {len(ys)}')
    values['base_markers'] = tuple(
        (_marker_id(i, f'{where}.base_marker_ids[{n}]'), x / 1000.0, y / 1000.0)
        for n, (i, x, y) in enumerate(zip(ids, xs, ys, strict=True)))
    try:
        return Geometry(**values)
    except ValueError as error:
        raise ConfigError(f'{where}: {error}') from error


def _marker_id(value: int, name: str) -> int:
    if value < 0:
        raise ConfigError(f'key {name!r} must be an LED id >= 0, got {value!r}')
    return value


def _list(params: Mapping[str, Any], key: str, kind: type, where: str) -> list:
    values = require(params, key, (list, tuple), where)
    checked = []
    for n, value in enumerate(values):
        checked.append(require({f'{key}[{n}]': value}, f'{key}[{n}]', kind, where))
    return checked


def geometry_parameters(geometry: Geometry) -> dict[str, Any]:
    """Return ``geometry`` as the nested ``geometry`` parameter section (``*_mm``, ``*_deg``).

    The inverse of :func:`geometry_from_parameters` (up to float rounding); the node declares
    its parameters from it.
    """
    params: dict[str, Any] = {key: getattr(geometry, field) * 1000.0
                              for field, key in _LENGTH_KEYS.items()}
    params.update({key: math.degrees(getattr(geometry, field))
                   for field, key in _ANGLE_KEYS.items()})
    params['point_marker_ids'] = {f'p{p}': i for p, i in geometry.point_marker_ids}
    params['base_marker_ids'] = [m[0] for m in geometry.base_markers]
    params['base_marker_x_mm'] = [m[1] * 1000.0 for m in geometry.base_markers]
    params['base_marker_y_mm'] = [m[2] * 1000.0 for m in geometry.base_markers]
    return params


def load_geometry(path: str | os.PathLike | None = None) -> Geometry:
    """Load the geometry from a parameter file (default ``config/geometry.yaml``).

    The file holds ``joint_estimator: ros__parameters: geometry: {...}`` (or ``/**:``), so the
    same file is the estimator's ``--params-file``. Raises
    :class:`~spot_gripper.config.ConfigError` naming the file and the key.
    """
    path = config_path(GEOMETRY_FILE) if path is None else path
    document = load_yaml(path)
    params = node_parameters(document, NODE_NAME, source=str(path))
    try:
        section = require(params, 'geometry', Mapping, f'{NODE_NAME}.ros__parameters')
        return geometry_from_parameters(section, f'{NODE_NAME}.ros__parameters.geometry')
    except ConfigError as error:
        raise ConfigError(f'{path}: {error}') from error


@functools.lru_cache(maxsize=1)
def default_geometry() -> Geometry:
    """Return the workspace's geometry (``config/geometry.yaml``), loaded once."""
    return load_geometry()
