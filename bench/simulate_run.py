"""How long one simulated 500 s closed-loop run takes, per controller (and the metrics).

Run: ``python bench/simulate_run.py [--repeat N]``. Prints wall time per run (best and median
of N) and the simulated-to-wall-time ratio, for the paper's case of each arm.
"""

import argparse
import statistics
import time

from spot_gripper.controllers import CONTROLLER_TYPES
from spot_gripper.plant_parameters import load_plant_parameters
from spot_gripper.simulation import run_closed_loop

CASES = (('straight', 'hold'), ('bent', 'hold'), ('moving', 'sine'))


def main() -> None:
    """Time the runs and print a table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--repeat', type=int, default=3)
    args = parser.parse_args()
    plant = load_plant_parameters()
    print(f'{"arm":8s} {"maneuver":8s} {"controller":10s} {"best s":>7s} {"median s":>8s} '
          f'{"x real time":>11s} {"max |e| deg":>11s} {"lag s":>6s}')
    for arm, maneuver in CASES:
        for kind in CONTROLLER_TYPES:
            times = []
            for _ in range(args.repeat):
                start = time.perf_counter()
                run = run_closed_loop(kind, arm, maneuver, plant=plant, duration=500.0)
                times.append(time.perf_counter() - start)
            best = min(times)
            print(f'{arm:8s} {maneuver:8s} {kind:10s} {best:7.3f} {statistics.median(times):8.3f} '
                  f'{500.0 / best:11.0f} {run.metrics["max_abs_error_deg"]:11.2f} '
                  f'{run.metrics["phase_lag_s"]:6.2f}')


if __name__ == '__main__':
    main()
