"""Joint angles from markers: round-trip error, quantisation error, cost per frame.

Prints
- the largest round-trip error (forward model -> marker frame -> base fit -> Eqs. 54-64) over
  random arm, gripper and base poses (the bent-arm wrist of 90 deg included);
- the angle error from PhaseSpace's 0.01 mm resolution and from float32 marker messages;
- how far the printed paper form (no theta_W in Eqs. 58, 60, 63, 64) is off on the bent arm;
- the time per frame of the estimator's core work.

Run: ``python bench/kinematics.py [--poses N]``.
"""

import argparse
import math
import time

import numpy as np

from spot_gripper.estimation import JointVelocityEstimator
from spot_gripper.geometry import default_geometry
from spot_gripper.joints import ALL_JOINTS
from spot_gripper.kinematics import (
    joint_angles,
    marker_frame,
    points_from_markers,
    wrap_angle,
)


def random_pose(rng: np.random.Generator) -> tuple[dict[str, float], tuple[float, float, float]]:
    """Return random joint angles (any of them up to +-pi) and a random base pose."""
    angles = {n: float(rng.uniform(-math.pi, math.pi)) for n in ALL_JOINTS}
    if rng.random() < 0.2:
        angles['wrist'] = math.pi / 2
    base = (float(rng.uniform(0, 4)), float(rng.uniform(0, 3)),
            float(rng.uniform(-math.pi, math.pi)))
    return angles, base


def worst_error(rng: np.random.Generator, poses: int, quantum_m: float = 0.0,
                as_float32: bool = False, spread: float = math.pi) -> float:
    """Return the largest joint-angle error (rad) over ``poses`` random poses."""
    worst = 0.0
    for _ in range(poses):
        angles, base = random_pose(rng)
        angles = {n: float(np.clip(v, -spread, spread)) for n, v in angles.items()}
        ids, cond, xyz = marker_frame(angles, base)
        if quantum_m:
            xyz = np.round(xyz / quantum_m) * quantum_m
        if as_float32:
            xyz = xyz.astype(np.float32).astype(np.float64)
        frame = points_from_markers(ids, cond, xyz)
        result = joint_angles(frame.points, frame.base.yaw)
        worst = max(worst, *(abs(wrap_angle(result[n] - angles[n])) for n in ALL_JOINTS))
    return worst


def printed_form_error_deg() -> dict[str, float]:
    """Return how far the printed Eqs. 58/60/63/64 are off on the bent arm (deg per joint)."""
    g = default_geometry()
    bent = {'shoulder': math.pi / 2, 'elbow': math.pi / 2, 'wrist': math.pi / 2,
            'left_proximal': 0.5, 'left_distal': 0.3, 'right_proximal': 0.4,
            'right_distal': 0.2}
    ids, cond, xyz = marker_frame(bent, (1.0, 1.0, 0.0))
    frame = points_from_markers(ids, cond, xyz)
    p = {n: np.asarray(v) for n, v in frame.points.items()}

    def atan(a: np.ndarray, b: np.ndarray) -> float:
        return math.atan2(b[1] - a[1], b[0] - a[0])

    def u(angle: float) -> np.ndarray:
        return np.array([math.cos(angle), math.sin(angle)])

    tb = frame.base.yaw
    p1 = p[0] + g.l0 * u(tb + g.beta0)
    ts = atan(p1, p[2]) - (math.pi / 2 + tb)
    te = atan(p[2], p[3]) - (math.pi / 2 + tb + ts)
    arm = math.pi / 2 + tb + ts + te
    p4 = p[3] + g.l1 * u(arm)
    tw = atan(p4, p[5]) - arm
    p6 = p[5] + g.l2 * u(arm + g.beta1)
    p9 = p[5] + g.l2 * u(arm - g.beta1)
    tlp = -(atan(p6, p[7]) - (arm + tw))
    tld = -(atan(p[7], p[8]) - (arm - tlp - g.beta2))
    trp = atan(p9, p[10]) - (arm + tw)
    trd = atan(p[10], p[11]) - (arm + trp + g.beta2)
    printed = {'left_proximal': tlp, 'left_distal': tld, 'right_proximal': trp,
               'right_distal': trd}
    return {n: math.degrees(abs(wrap_angle(v - bent[n]))) for n, v in printed.items()}


def main() -> None:
    """Print the figures."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--poses', type=int, default=5000)
    args = parser.parse_args()
    rng = np.random.default_rng(2026)
    print(f'round trip, {args.poses} poses: max error '
          f'{worst_error(rng, args.poses):.2e} rad')
    print(f'0.01 mm quantised markers (angles within +-70 deg): max error '
          f'{math.degrees(worst_error(rng, 2000, 1e-5, spread=1.2)):.4f} deg')
    print(f'float32 marker messages (angles within +-70 deg): max error '
          f'{math.degrees(worst_error(rng, 2000, as_float32=True, spread=1.2)):.5f} deg')
    errors = printed_form_error_deg()
    print('printed paper form on the bent arm (theta_W = 90 deg): error '
          + ', '.join(f'{n} {e:.1f} deg' for n, e in errors.items()))

    frames = []
    for _ in range(500):
        angles, base = random_pose(rng)
        frames.append(marker_frame(angles, base))
    start = time.perf_counter()
    repeats = 4
    velocity = JointVelocityEstimator(ALL_JOINTS, cutoff_hz=5.0)
    stamp = 0.0
    for _ in range(repeats):
        for ids, cond, xyz in frames:
            frame = points_from_markers(ids, cond, xyz)
            angles = joint_angles(frame.points, frame.base.yaw)
            stamp += 0.02
            velocity.update(stamp, angles)
    per_frame = (time.perf_counter() - start) / (repeats * len(frames))
    print(f'core work per marker frame (base fit, Eqs. 54-64, velocity filter): '
          f'{per_frame * 1e6:.0f} us')


if __name__ == '__main__':
    main()
