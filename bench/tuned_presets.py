"""The shipped tuned presets against the paper's gains and figures, on 20 unseen seeds.

Runs the paper's gains and ``config/controllers/tuned/<law>.yaml`` on the three arm cases,
full maneuvers (500 s), seeds 2000-2019 (never searched nor validated by ``tune``), and
prints per case: the mean-trajectory max |error| and lag (the paper's reading), the per-trial
mean ± std and the worst trial, the ripple (a loop that oscillates shows > 0.6 deg), the
published figure and whether the tuned set meets it; then the wall time and load average.

    python bench/tuned_presets.py [--seeds N] [--duration S]
"""

import argparse
import os
import time

from spot_gripper.presets import compare, comparison_rows


def main() -> None:
    """Print the figures."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--seeds', type=int, default=20)
    parser.add_argument('--duration', type=float, default=None)
    args = parser.parse_args()
    print(f'load average before {" ".join(f"{v:.2f}" for v in os.getloadavg())}')
    started = time.perf_counter()
    results = compare(seeds=range(2000, 2000 + args.seeds), duration_s=args.duration)
    wall = time.perf_counter() - started
    print('| law | arm | gains | mean traj. max (deg) | per trial max | worst trial | '
          'mean traj. lag (s) | ripple (deg) | published | meets |')
    print('|---|---|---|---|---|---|---|---|---|---|')
    for row in comparison_rows(results):
        for name in ('paper', 'tuned'):
            s = results[row['law']][name][row['arm']]
            f = row[name]
            top, lag = row['published']
            meets = all([top is None or f['max_abs_error_deg'] <= top,
                         lag is None or abs(f['phase_lag_s']) <= lag])
            per_trial = s['per_trial']['max_abs_error_deg']
            print(f'| {row["law"]} | {row["arm"]} | {name} | {f["max_abs_error_deg"]:.2f} '
                  f'| {per_trial["mean"]:.2f} ± {per_trial["std"]:.2f} '
                  f'| {f["worst_trial_max_abs_error_deg"]:.2f} | {f["phase_lag_s"]:.3f} '
                  f'| {f["ripple_deg"]:.2f} | {row["published_note"] or "-"} '
                  f'| {"yes" if meets else "NO"} |')
    trials = sum(len(sets) * 3 * args.seeds for sets in results.values())
    print(f'{trials} trials in {wall:.1f} s; load average after '
          f'{" ".join(f"{v:.2f}" for v in os.getloadavg())}')


if __name__ == '__main__':
    main()
