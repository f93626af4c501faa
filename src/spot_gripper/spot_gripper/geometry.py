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

from spot_gripper.config import ConfigError, config_path, flatten, load_yaml, node_parameters
from spot_gripper.schema import UNITS, ParamSpec, check_params, required

#: Paper point numbers measured by an LED.
MEASURED_POINTS: tuple[int, ...] = (2, 3, 5, 7, 8, 10, 11)

#: The node whose ``ros__parameters`` hold the ``geometry`` section.
NODE_NAME = 'joint_estimator'

GEOMETRY_FILE = 'geometry.yaml'


def _length(default_mm: float, description: str) -> ParamSpec:
    return ParamSpec(float, default_mm, description, minimum=0.0, min_open=True, unit='mm',
                     read_only=True)


def _angle(default_deg: float, description: str) -> ParamSpec:
    return ParamSpec(float, default_deg, description, minimum=-180.0, maximum=180.0,
                     unit='deg', read_only=True)


#: The ``geometry`` section, by its keys in the file (``point_marker_ids.p2``...): the paper's
#: Table 1 and the link lengths and LED layout of ``config/geometry.yaml`` as defaults, the
#: units the file writes (converted to metres and radians by each spec), the ranges. The
#: relations between keys (distinct LED ids, base LEDs not on one line) are
#: :class:`Geometry`'s.
GEOMETRY_SPECS: dict[str, ParamSpec] = {
    'l0_mm': _length(230.4, 'Table 1 l0 (mm): base point p0 to shoulder joint p1'),
    'l1_mm': _length(38.35, 'Table 1 l1 (mm): forearm LED p3 to wrist joint p4, along the '
                     'forearm'),
    'l2_mm': _length(34.27, 'Table 1 l2 (mm): palm LED p5 to each proximal joint p6, p9'),
    'beta0_deg': _angle(68.3, 'Table 1 beta0 (deg): direction of p0 -> p1 from the base x '
                        'axis'),
    'beta1_deg': _angle(57.0, 'Table 1 beta1 (deg): p5 -> p6 / p5 -> p9 at +/-beta1 to the '
                        'wrist link'),
    'beta2_deg': _angle(10.0, 'Table 1 beta2 (deg): inward bend of a distal link at zero '
                        'distal angle'),
    'upper_arm_mm': _length(180.0, 'shoulder joint p1 to elbow LED p2 (mm; forward model '
                            'only)'),
    'forearm_mm': _length(150.0, 'elbow LED p2 to forearm LED p3 (mm; forward model only)'),
    'wrist_link_mm': _length(50.0, 'wrist joint p4 to palm LED p5 (mm; forward model only)'),
    'proximal_link_mm': _length(55.0, 'proximal joint to distal joint LED, p6-p7 and p9-p10 '
                                '(mm; forward model only)'),
    'distal_link_mm': _length(45.0, 'distal joint LED to fingertip LED, p7-p8 and p10-p11 '
                              '(mm; forward model only)'),
    **{f'point_marker_ids.p{point}': ParamSpec(
        int, led, f'PhaseSpace LED id on the measured point p{point}', minimum=0,
        read_only=True) for point, led in zip(MEASURED_POINTS, (4, 5, 6, 7, 8, 9, 10),
                                              strict=True)},
    'base_marker_ids': ParamSpec('ints', [0, 1, 2, 3], 'PhaseSpace LED ids of the base LEDs '
                                 '(the base pose is fitted to them)', minimum=0,
                                 read_only=True),
    'base_marker_x_mm': ParamSpec('floats', [150.0, -150.0, -150.0, 150.0], 'base LED x '
                                  'positions in the base frame (mm), in base_marker_ids order',
                                  unit='mm', read_only=True),
    'base_marker_y_mm': ParamSpec('floats', [150.0, 150.0, -150.0, -150.0], 'base LED y '
                                  'positions in the base frame (mm), in base_marker_ids order',
                                  unit='mm', read_only=True),
}
#: the scalar keys and the :class:`Geometry` field each gives (its unit dropped: SI inside)
_FIELDS = {key: key.rpartition('_')[0] for key in GEOMETRY_SPECS
           if key.endswith(('_mm', '_deg')) and not key.startswith('base_marker')}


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
        for key, name in _FIELDS.items():
            value = getattr(self, name)
            if key.endswith('_mm') and not (math.isfinite(value) and value > 0.0):
                raise ValueError(f'geometry: {name} must be a length > 0 m, got {value!r}')
            if key.endswith('_deg') and not (math.isfinite(value) and abs(value) <= math.pi):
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

    Every key must be given (a file states the whole geometry). Raises
    :class:`~spot_gripper.config.ConfigError` naming the key path (``where.key``) of a
    missing, mistyped, unknown or out-of-range value.
    """
    if not isinstance(params, Mapping):
        raise ConfigError(f'{where!r} must be a mapping, got {params!r}')
    return geometry_from_values(check_params(required(GEOMETRY_SPECS), flatten(params), where),
                                where)


def geometry_from_values(values: Mapping[str, Any], where: str = 'geometry') -> Geometry:
    """Build the :class:`Geometry` of ``geometry`` values :data:`GEOMETRY_SPECS` has checked.

    Each value is converted to SI by its spec. Raises
    :class:`~spot_gripper.config.ConfigError` when the keys do not fit together (LED ids
    used twice, base LED lists of different lengths, base LEDs on one line).
    """
    si = {key: GEOMETRY_SPECS[key].si(value) for key, value in values.items()}
    ids, xs, ys = si['base_marker_ids'], si['base_marker_x_mm'], si['base_marker_y_mm']
    if not len(ids) == len(xs) == len(ys):
        raise ConfigError(f'keys {where}.base_marker_ids, base_marker_x_mm, base_marker_y_mm '
                          f'must have the same length, got {len(ids)}, {len(xs)}, {len(ys)}')
    try:
        return Geometry(
            **{name: si[key] for key, name in _FIELDS.items()},
            point_marker_ids=tuple((p, si[f'point_marker_ids.p{p}']) for p in MEASURED_POINTS),
            base_markers=tuple(zip(ids, xs, ys, strict=True)))
    except ValueError as error:
        raise ConfigError(f'{where}: {error}') from error


def geometry_parameters(geometry: Geometry) -> dict[str, Any]:
    """Return ``geometry`` as the nested ``geometry`` parameter section (``*_mm``, ``*_deg``).

    The inverse of :func:`geometry_from_parameters` (up to float rounding).
    """
    params: dict[str, Any] = {key: getattr(geometry, name) / UNITS[GEOMETRY_SPECS[key].unit]
                              for key, name in _FIELDS.items()}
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
        if 'geometry' not in params:
            raise ConfigError(f"missing key '{NODE_NAME}.ros__parameters.geometry'")
        return geometry_from_parameters(params['geometry'],
                                        f'{NODE_NAME}.ros__parameters.geometry')
    except ConfigError as error:
        raise ConfigError(f'{path}: {error}') from error


@functools.lru_cache(maxsize=1)
def default_geometry() -> Geometry:
    """Return the workspace's geometry (``config/geometry.yaml``), loaded once."""
    return load_geometry()
