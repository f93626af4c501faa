"""The paper's 12 cases x 5 trials as one numpy batch, against the single-trial loop.

Prints the wall time of the batch (60 trials of 500 s, 1.5 million plant steps), the time
per plant step, the single-trial loop's time for one trial (the old path's cost per step),
the largest difference between the two paths on a few trials, and the load average.

    python bench/batch_campaign.py [--trials N] [--duration S]
"""

import argparse
import os
import time

import numpy as np

from spot_gripper.batch import Trial, file_params, run_batch
from spot_gripper.maneuvers import load_maneuver
from spot_gripper.plant_parameters import load_plant_parameters
from spot_gripper.simulation import run_closed_loop

MANEUVER = {'straight': 'hold', 'bent': 'hold', 'moving': 'sine'}
KINDS = ('none', 'pid', 'indirect', 'l1')


def main() -> None:
    """Print the figures."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--trials', type=int, default=5)
    parser.add_argument('--duration', type=float, default=500.0)
    args = parser.parse_args()
    plant = load_plant_parameters()
    maneuvers = {k: load_maneuver(kind=k, duration_s=args.duration) for k in ('hold', 'sine')}
    trials = [Trial(kind, file_params(kind)[0], arm, seed, plant,
                    maneuvers[MANEUVER[arm]])
              for kind in KINDS for arm in MANEUVER for seed in range(args.trials)]
    print(f'load average before {" ".join(f"{v:.2f}" for v in os.getloadavg())}')
    start = time.perf_counter()
    batch = run_batch(trials, args.duration)
    wall = time.perf_counter() - start
    steps = len(trials) * batch.t.size
    print(f'batch: {len(trials)} trials x {batch.t.size} samples in {wall:.2f} s '
          f'({wall / steps * 1e6:.3f} us per plant step)')
    worst = 0.0
    single_wall = []
    for i in range(0, len(trials), max(1, len(trials) // 4)):
        trial = trials[i]
        start = time.perf_counter()
        single = run_closed_loop(trial.controller, trial.arm, MANEUVER[trial.arm],
                                 duration=args.duration, seed=trial.seed, plant=plant)
        single_wall.append(time.perf_counter() - start)
        worst = max(worst, float(np.max(np.abs(single.measured - batch.measured[i]))),
                    float(np.max(np.abs(single.command - batch.command[i]))))
    per_trial = float(np.mean(single_wall))
    print(f'single-trial loop: {per_trial:.2f} s per trial ({per_trial / batch.t.size * 1e6:.1f} '
          f'us per step; {per_trial * len(trials):.0f} s for the {len(trials)} trials)')
    print(f'largest difference batch vs single (measured, command): {worst:.2e} rad')
    print(f'load average after {" ".join(f"{v:.2f}" for v in os.getloadavg())}')


if __name__ == '__main__':
    main()
