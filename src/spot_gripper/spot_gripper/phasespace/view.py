"""A readable view of a marker frame (``ros2 topic echo`` of a PointCloud2 is not one)."""

import math
from typing import Any

import numpy as np

from spot_gripper.phasespace.datagram import MarkerFrame


def format_markers(ids: np.ndarray, cond: np.ndarray, xyz: np.ndarray, unit: str = 'mm',
                   title: str = '') -> str:
    """Return a table of markers: id, cond, x, y, z; untracked rows say so instead of numbers."""
    lines = [title] if title else []
    lines.append(f'{"id":>6} {"cond":>8} {"x " + unit:>11} {"y " + unit:>11} {"z " + unit:>11}')
    decimals = 2 if unit == 'mm' else 5
    for marker_id, c, point in zip(np.asarray(ids).tolist(), np.asarray(cond).tolist(),
                                   np.asarray(xyz).reshape(-1, 3).tolist(), strict=True):
        if c > 0 and all(math.isfinite(v) for v in point):
            values = ' '.join(f'{v:11.{decimals}f}' for v in point)
        else:
            values = f'{"untracked":>11} {"-":>11} {"-":>11}'
        lines.append(f'{marker_id:6d} {c:8.3g} {values}')
    return '\n'.join(lines)


def format_frame(frame: MarkerFrame) -> str:
    """Return a frame as a header line and a table (server axes, millimetres)."""
    untracked = int(np.count_nonzero(~frame.tracked))
    title = (f'frame {frame.frame}  time {frame.time_us / 1e6:.6f} s  '
             f'markers {frame.count}  untracked {untracked}')
    return format_markers(frame.ids, frame.cond, frame.xyz_mm, 'mm', title)


def frame_record(frame: MarkerFrame) -> dict[str, Any]:
    """Return a frame as a JSON-ready mapping (untracked positions are null)."""
    markers = []
    for marker_id, c, point in zip(frame.ids.tolist(), frame.cond.tolist(),
                                   frame.xyz_mm.tolist(), strict=True):
        tracked = c > 0 and all(math.isfinite(v) for v in point)
        markers.append({'id': marker_id, 'cond': c,
                        'xyz_mm': [round(v, 3) for v in point] if tracked else None})
    return {'frame': frame.frame, 'time_us': frame.time_us, 'markers': markers}

