"""From the server's millimetres and axes to the ``phasespace`` frame's metres.

The PhaseSpace server reports positions on the axes the lab aligned in its Master client (the
factory default is Y-up). The ``phasespace`` frame has x, y in the table plane and z up. The
mapping is a parameter, written as three comma-separated signed input axes that give the output
x, y and z in that order:

- ``"x,y,z"``: the server is already aligned table-plane x-y, z up (SPOT's alignment);
- ``"x,-z,y"``: a Y-up server: output x = input x, output y = -input z, output z = input y.

Each input axis appears exactly once, and the map must be a rotation (a mirror image would
silently swap left and right fingers, so it is rejected).
"""

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from spot_gripper.config import ConfigError
from spot_gripper.phasespace.datagram import MarkerFrame

MM_TO_M = 1e-3
_AXIS_INDEX = {'x': 0, 'y': 1, 'z': 2}


@dataclass(frozen=True)
class AxisMap:
    """Output axis ``k`` is ``sign[k] * input[source[k]]``."""

    source: tuple[int, int, int] = (0, 1, 2)
    sign: tuple[float, float, float] = (1.0, 1.0, 1.0)

    @classmethod
    def parse(cls, text: str, where: str = 'axes') -> 'AxisMap':
        """Parse ``"x,-z,y"``-style text; raise :class:`ConfigError` naming ``where``."""
        parts = [p.strip().lower() for p in str(text).split(',')]
        if len(parts) != 3:
            raise ConfigError(f'{where}: {text!r} must name three axes, e.g. "x,-z,y"')
        source: list[int] = []
        sign: list[float] = []
        for part in parts:
            negative = part.startswith('-')
            name = part.lstrip('+-')
            if name not in _AXIS_INDEX or len(part) - len(name) > 1:
                raise ConfigError(f'{where}: {part!r} in {text!r} is not one of x, y, z, '
                                  f'-x, -y, -z')
            source.append(_AXIS_INDEX[name])
            sign.append(-1.0 if negative else 1.0)
        if sorted(source) != [0, 1, 2]:
            raise ConfigError(f'{where}: {text!r} must use each of x, y, z exactly once')
        axis_map = cls((source[0], source[1], source[2]), (sign[0], sign[1], sign[2]))
        if axis_map.determinant() < 0:
            raise ConfigError(f'{where}: {text!r} is a mirror image (left-handed); flip the sign '
                              f'of one axis to make it a rotation')
        return axis_map

    def matrix(self) -> np.ndarray:
        """Return the 3x3 matrix ``R`` with ``output = R @ input``."""
        rotation = np.zeros((3, 3))
        for row, (column, sign) in enumerate(zip(self.source, self.sign, strict=True)):
            rotation[row, column] = sign
        return rotation

    @cached_property
    def metres_matrix(self) -> np.ndarray:
        """Return ``M`` with ``xyz_m = xyz_mm @ M`` (rows of points): ``R.T / 1000``."""
        return self.matrix().T * MM_TO_M

    def determinant(self) -> float:
        """Return +1 for a rotation, -1 for a mirror image."""
        return float(round(np.linalg.det(self.matrix())))

    def apply(self, xyz: np.ndarray) -> np.ndarray:
        """Return ``xyz`` (N, 3) on the output axes."""
        xyz = np.asarray(xyz).reshape(-1, 3)
        return xyz[:, list(self.source)] * np.asarray(self.sign, dtype=xyz.dtype)

    def invert(self, xyz: np.ndarray) -> np.ndarray:
        """Return the server-axes coordinates that :meth:`apply` maps to ``xyz`` (N, 3)."""
        xyz = np.asarray(xyz).reshape(-1, 3)
        server = np.empty_like(xyz)
        for row, (column, sign) in enumerate(zip(self.source, self.sign, strict=True)):
            server[:, column] = sign * xyz[:, row]
        return server

    def __str__(self) -> str:
        names = 'xyz'
        return ','.join(('-' if s < 0 else '') + names[i]
                        for i, s in zip(self.source, self.sign, strict=True))


def frame_to_metres(frame: MarkerFrame, axes: AxisMap) -> tuple[np.ndarray, np.ndarray,
                                                                np.ndarray]:
    """Return ``(ids, cond, xyz_m)`` of ``frame`` in the ``phasespace`` frame.

    Untracked markers (cond <= 0, or a cond that is not a number) get cond -1 when it was not a
    number, and NaN positions; a tracked marker whose position is not finite is reported as
    untracked (cond -1, NaN) rather than passed on. Returns float64 positions in metres.
    """
    cond = np.array(frame.cond, dtype=np.float32)
    # one matrix product does the axes and the units (a non-finite input row stays non-finite)
    with np.errstate(invalid='ignore'):  # inf * 0 in a row that is untracked anyway
        xyz = np.asarray(frame.xyz_mm, dtype=np.float64) @ axes.metres_matrix
    tracked = cond > 0
    finite = np.isfinite(xyz).all(axis=1)
    bad = (tracked & ~finite) | np.isnan(cond)
    if bad.any():
        cond[bad] = -1.0
        tracked &= ~bad
    xyz[~tracked] = np.nan
    return np.array(frame.ids, dtype=np.uint32), cond, xyz
