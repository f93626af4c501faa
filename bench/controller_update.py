"""Cost of one controller update, per law, in microseconds.

Each law runs closed on a trivial first-order plant at 50 Hz (so its internal state moves as
in use); the figure is the median over repeats of the mean time per ``update`` call. Then
the same for one ``JointLoop.step`` of each shipped file, the node's whole per-joint work (the
loop's rules, the law and its supervisor), with the supervisor on (as shipped) and off.
Also prints the cost of building an ``l1`` controller (it checks the L1 stability condition)
and of ``initialize`` (what a bumpless switch costs).

    python bench/controller_update.py [--updates N] [--repeats R]
"""

import argparse
from dataclasses import replace
import math
import statistics
import time

from spot_gripper.config import config_path
from spot_gripper.controllers import CONTROLLER_TYPES, make_controller, read_joint_settings
from spot_gripper.controllers.l1 import _condition
from spot_gripper.controllers.loop import JointLoop

DT = 0.02


def time_updates(kind: str, updates: int, params: dict | None = None) -> float:
    """Return the mean time of one update in microseconds."""
    controller = make_controller(kind, params)
    y = 0.0
    references = [math.radians(-57.5 + 12.5 * math.cos(math.radians(5.0) * k * DT))
                  for k in range(updates)]
    start = time.perf_counter()
    for r in references:
        u = controller.update(r, y, DT)
        y += (u - y) * 0.2
    return (time.perf_counter() - start) / updates * 1e6


def time_loop_steps(kind: str, updates: int, supervised: bool = True) -> float:
    """Return the mean time of one ``JointLoop.step`` of ``config/controllers/<kind>.yaml``."""
    settings = read_joint_settings(config_path(f'controllers/{kind}.yaml'), 'left_proximal')
    if not supervised:
        settings = replace(settings, supervisor={**settings.supervisor, 'enabled': False})
    loop = JointLoop('left_proximal', settings)
    y = 0.0
    references = [math.radians(-57.5 + 12.5 * math.cos(math.radians(5.0) * k * DT))
                  for k in range(updates)]
    loop.step(references[0], y, None, holding=0.0)
    start = time.perf_counter()
    for k, r in enumerate(references):
        u = loop.step(r, y, DT, time_s=k * DT)
        y += ((u or 0.0) - y) * 0.2
    return (time.perf_counter() - start) / updates * 1e6


def time_call(function, calls: int) -> float:
    """Return the mean time of ``function()`` in microseconds."""
    start = time.perf_counter()
    for _ in range(calls):
        function()
    return (time.perf_counter() - start) / calls * 1e6


def main() -> None:
    """Print the figures."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--updates', type=int, default=20000)
    parser.add_argument('--repeats', type=int, default=5)
    args = parser.parse_args()
    cases = [(kind, None) for kind in CONTROLLER_TYPES] + [
        ('pid', {'feedforward': True}), ('indirect', {'edot_term': 'filtered'}),
        ('l1', {'order': 2, 'theta_max': 0.4})]
    time_updates('pid', args.updates)  # warm-up
    print(f'{"law":<34}{"update (us)":>12}')
    for kind, params in cases:
        figures = [time_updates(kind, args.updates, params) for _ in range(args.repeats)]
        label = kind + (f' {params}' if params else '')
        print(f'{label:<34}{statistics.median(figures):>12.2f}')
    budget = DT * 1e6
    print(f'(the 50 Hz loop period is {budget:.0f} us)')
    print(f'{"loop step of the file":<34}{"supervised":>12}{"unsupervised":>14}')
    for kind in CONTROLLER_TYPES:
        on = [time_loop_steps(kind, args.updates) for _ in range(args.repeats)]
        off = [time_loop_steps(kind, args.updates, False) for _ in range(args.repeats)]
        print(f'{kind:<34}{statistics.median(on):>12.2f}{statistics.median(off):>14.2f}')
    for kind in CONTROLLER_TYPES:
        controller = make_controller(kind)
        controller.update(-0.8, -0.7, DT)
        cost = time_call(lambda c=controller: c.initialize(-0.8, -0.7, -0.9), 2000)
        print(f'initialize {kind:<23}{cost:>12.2f}')
    _condition.cache_clear()
    build = time_call(lambda: (_condition.cache_clear(), make_controller('l1')), 5)
    print(f'{"build l1 (stability check)":<34}{build:>12.0f}')
    cached = time_call(lambda: make_controller('l1'), 200)
    print(f'{"build l1 (check cached)":<34}{cached:>12.0f}')


if __name__ == '__main__':
    main()
