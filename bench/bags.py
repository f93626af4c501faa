"""How fast experiment bags are written and read, and how long an identification takes.

Run: ``python bench/bags.py [--duration S] [--storage mcap|sqlite3]``. Writes a synthetic
experiment bag (an uncontrolled hold run of the bent arm on the simulated plant: reference,
joint_states and command at 50 Hz for ``--duration`` s), then times
:func:`spot_gripper.bags.read_joint_run`, :func:`spot_gripper.analysis.latency.bag_latency`
and :func:`spot_gripper.analysis.identification.fit_plant` (3 starts, as ``identify``) on it,
and prints the load average.
"""

import argparse
import math
import os
from pathlib import Path
import tempfile
import time

from spot_gripper.analysis.identification import fit_plant, recorded_run
from spot_gripper.analysis.latency import bag_latency
from spot_gripper.bags import read_joint_run, write_joint_run
from spot_gripper.plant_parameters import load_plant_parameters
from spot_gripper.simulation import run_closed_loop


def main() -> None:
    """Time the steps and print them."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--duration', type=float, default=500.0)
    parser.add_argument('--storage', choices=('mcap', 'sqlite3'), default='mcap')
    args = parser.parse_args()
    recorded = run_closed_loop('none', 'bent', 'hold', duration=max(args.duration, 31.0))
    t, reference, measured, command = (recorded.t, recorded.reference, recorded.measured,
                                       recorded.command)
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
        start = time.perf_counter()
        result = fit_plant([recorded_run('run', 'bent', run.t, run.command, run.measured)],
                           load_plant_parameters(), starts=3)
        fit = time.perf_counter() - start
        print(f'  fit_plant      {fit:7.2f} s  ({int(result.runs[0].scored.sum())} samples, '
              f'{result.starts} starts, RMS residual '
              f'{math.degrees(result.rms_residual_rad):.2g} deg)')
    print(f'load average {" ".join(f"{v:.2f}" for v in os.getloadavg())}')


if __name__ == '__main__':
    main()
