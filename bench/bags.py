"""How fast experiment bags are written and read, and how long an identification takes.

Run: ``python bench/bags.py [--duration S] [--storage mcap|sqlite3]``. Writes a synthetic
experiment bag (reference, joint_states and command at 50 Hz for ``--duration`` s), then times
:func:`spot_gripper.bags.read_joint_run`, :func:`spot_gripper.analysis.latency.bag_latency`
and :func:`spot_gripper.analysis.identification.fit_cstm` on it.
"""

import argparse
import math
from pathlib import Path
import tempfile
import time

import numpy as np

from spot_gripper.analysis.identification import fit_cstm, simulate_joint_angle
from spot_gripper.analysis.latency import bag_latency
from spot_gripper.bags import read_joint_run, write_joint_run
from spot_gripper.cstm import DO_ET_AL
from spot_gripper.maneuvers import load_maneuver


def main() -> None:
    """Time the steps and print them."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--duration', type=float, default=500.0)
    parser.add_argument('--storage', choices=('mcap', 'sqlite3'), default='mcap')
    args = parser.parse_args()
    t = np.arange(0.0, args.duration, 0.02)
    reference = load_maneuver(kind='sine', duration_s=max(args.duration, 21.0)).references(t)
    command = reference + math.radians(1.0) * np.sin(0.3 * t)
    measured = np.full(len(t), np.nan)  # sample k shows the command answering sample k - 1
    measured[1:] = simulate_joint_angle(t[1:], command[:-1], DO_ET_AL)
    with tempfile.TemporaryDirectory() as tmp:
        bag = Path(tmp) / 'run'
        start = time.perf_counter()
        write_joint_run(bag, 'left_proximal', t, reference, measured, command,
                        storage=args.storage, estimate_delay_s=0.003, command_delay_s=0.001)
        written = time.perf_counter() - start
        messages = 3 * len(t)
        size = sum(f.stat().st_size for f in bag.iterdir())
        print(f'{args.storage}: {messages} messages ({args.duration:.0f} s at 50 Hz x 3 topics), '
              f'{size / 1e6:.1f} MB')
        print(f'  write          {written:7.2f} s  {messages / written:9.0f} msg/s')
        start = time.perf_counter()
        run = read_joint_run(bag, 'left_proximal')
        read = time.perf_counter() - start
        print(f'  read_joint_run {read:7.2f} s  {messages / read:9.0f} msg/s')
        start = time.perf_counter()
        bag_latency(bag)
        latency = time.perf_counter() - start
        print(f'  bag_latency    {latency:7.2f} s  {2 * len(t) / latency:9.0f} msg/s')
        keep = np.isfinite(run.command)
        start = time.perf_counter()
        result = fit_cstm(run.t[keep], run.command[keep], run.measured[keep], starts=6)
        fit = time.perf_counter() - start
        print(f'  fit_cstm       {fit:7.2f} s  ({result.samples} samples, {result.starts} starts, '
              f'RMS residual {math.degrees(result.rms_residual_rad):.2g} deg)')


if __name__ == '__main__':
    main()
