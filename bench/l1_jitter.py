"""Cost of one L1 update at a steady and at a jittering period, and of one discretisation.

A real-time frame never arrives exactly 20 ms after the last: the law's zero-order-hold
matrices are cached per period quantised to 0.1 ms and corrected for the remainder, so a
jittering ``dt`` should cost about what a steady one does. Printed: the mean update time
(µs) per order for a steady 20 ms and for 20 ms ± 2 ms uniform jitter, the cost of
discretising anew (what every frame paid when the cache was keyed on the exact ``dt``), and
the number of discretisations the jittering run needed. Also prints the load average.

    python bench/l1_jitter.py [--updates N]
"""

import argparse
import math
import os
import time

import numpy as np
from scipy.linalg import expm

from spot_gripper.controllers import l1, make_controller

LIMITS = {'command_min': -1.75, 'command_max': 0.5, 'command_rate_max': 5.0}


def run(order: int, periods: np.ndarray) -> tuple[float, int]:
    """Return (mean µs per update, discretisations) over ``periods``."""
    calls = []
    original = l1.expm
    l1.expm = lambda m: calls.append(1) or original(m)
    try:
        law = make_controller('l1', {'order': order, **LIMITS})
        law.initialize(-0.8, -0.78, -0.8)
        y = -0.78
        start = time.perf_counter()
        for i, dt in enumerate(periods.tolist()):
            u = law.update(-0.8 + 0.2 * math.sin(0.05 * i), y, dt)
            y += 0.1 * (u - y)
        elapsed = time.perf_counter() - start
    finally:
        l1.expm = original
    return elapsed / periods.size * 1e6, len(calls)


def main() -> None:
    """Print the figures."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--updates', type=int, default=20000)
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    steady = np.full(args.updates, 0.02)
    jitter = 0.02 + rng.uniform(-2e-3, 2e-3, args.updates)
    print(f'load average {" ".join(f"{v:.2f}" for v in os.getloadavg())}')
    print(f'{"order":<7}{"steady (us)":>13}{"jitter (us)":>13}{"discretisations":>17}'
          f'{"one discretisation (us)":>25}')
    for order in (1, 2):
        run(order, steady[:1000])  # warm-up
        steady_us, _ = run(order, steady)
        jitter_us, count = run(order, jitter)
        am = make_controller('l1', {'order': order, **LIMITS})._am
        start = time.perf_counter()
        for dt in jitter[:2000].tolist():
            ad = expm(am * dt)
            np.linalg.solve(am, (ad - np.eye(len(ad))) @ np.ones(len(ad)))
        once = (time.perf_counter() - start) / 2000 * 1e6
        print(f'{order:<7}{steady_us:>13.2f}{jitter_us:>13.2f}{count:>17d}{once:>25.2f}')


if __name__ == '__main__':
    main()
