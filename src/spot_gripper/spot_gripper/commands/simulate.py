"""``spot-gripper simulate``: run a controller on the simulated plant (no ROS) and score it.

The closed loop of :func:`spot_gripper.simulation.run_closed_loop` at 50 Hz, faster than real
time; prints the metrics of :mod:`spot_gripper.analysis.metrics` (degrees, seconds). With
``--trials N`` the seeds ``K, K+1, ...`` are run and the table shows each metric's mean and
standard deviation over the trials, and the metrics of the mean trajectory (the paper plots
and discusses the mean of five trials).
"""

import argparse
import json
import math
import sys

from spot_gripper.analysis.metrics import METRIC_NAMES
from spot_gripper.config import ConfigError
from spot_gripper.controllers import CONTROLLER_TYPES
from spot_gripper.joints import GRIPPER_JOINTS
from spot_gripper.maneuvers import MANEUVER_KINDS
from spot_gripper.plant import ARM_CONFIGURATIONS
from spot_gripper.simulation import finite_or_none, run_trials

#: The paper's pairing (Sec. V.B.1): static arms run the hold maneuver, the moving arm the sine.
PAPER_MANEUVER = {'straight': 'hold', 'bent': 'hold', 'moving': 'sine'}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add this subcommand's arguments."""
    parser.add_argument('--controller', choices=CONTROLLER_TYPES, default='none',
                        help='control law (default none: the command is the reference)')
    parser.add_argument('--arm', choices=ARM_CONFIGURATIONS, default='straight',
                        help='arm configuration (default straight)')
    parser.add_argument('--maneuver', choices=MANEUVER_KINDS, default=None,
                        help="Table 2 maneuver (default the paper's: hold for a static arm, "
                             'sine for the moving arm)')
    parser.add_argument('--params', metavar='FILE', default=None,
                        help='controller parameter file (default '
                             'config/controllers/<controller>.yaml)')
    parser.add_argument('--plant', metavar='FILE', default=None,
                        help='plant parameter file (default config/plant.yaml)')
    parser.add_argument('--maneuver-file', metavar='FILE', default=None,
                        help='maneuver parameter file (default config/maneuver.yaml), e.g. '
                             'one reading "5 deg/s" as a ramp rate')
    parser.add_argument('--duration', type=float, default=None, metavar='S',
                        help="simulated seconds (default the maneuver's, 500)")
    parser.add_argument('--trials', type=int, default=1, metavar='N',
                        help='number of trials, seeds K, K+1, ... (default 1)')
    parser.add_argument('--seed', type=int, default=0, metavar='K', help='first seed (0)')
    parser.add_argument('--dt', type=float, default=0.02, help='control period, s (0.02)')
    parser.add_argument('--joint', choices=GRIPPER_JOINTS, default='left_proximal',
                        help='the joint that follows the maneuver (left_proximal)')


def _format(value: float) -> str:
    return '-' if not math.isfinite(value) else f'{value:.3f}'


def run(args: argparse.Namespace) -> int:
    """Run the subcommand; return the exit status."""
    maneuver = args.maneuver or PAPER_MANEUVER[args.arm]
    if args.trials < 1:
        print('spot-gripper simulate: --trials must be >= 1', file=sys.stderr)
        return 1
    if args.duration is not None and not args.duration > 0.0:
        print('spot-gripper simulate: --duration must be > 0', file=sys.stderr)
        return 1
    if not args.dt > 0.0:
        print('spot-gripper simulate: --dt must be > 0', file=sys.stderr)
        return 1
    try:
        runs, summary = run_trials(args.controller, args.arm, maneuver, trials=args.trials,
                                   seed=args.seed, params_file=args.params,
                                   duration=args.duration, dt=args.dt, plant=args.plant,
                                   joint=args.joint, maneuver_file=args.maneuver_file)
    except (ConfigError, ValueError) as error:
        print(f'spot-gripper simulate: {error}', file=sys.stderr)
        return 1
    means = {name: summary['per_trial'][name]['mean'] for name in METRIC_NAMES}
    stds = {name: summary['per_trial'][name]['std'] for name in METRIC_NAMES}
    if args.json:
        document = {
            'controller': args.controller, 'arm': args.arm, 'maneuver': maneuver,
            'joint': args.joint, 'trials': args.trials, 'seed': args.seed,
            'duration_s': float(runs[0].t[-1]), 'dt': args.dt,
            'metrics': finite_or_none(means if args.trials > 1 else runs[0].metrics),
            'metrics_std': finite_or_none(stds),
            'mean_trajectory': finite_or_none(summary['mean_trajectory']),
            'per_trial': [dict(seed=run.seed, **finite_or_none(run.metrics)) for run in runs],
        }
        print(json.dumps(document, indent=2))
        return 0
    seeds = (f'seed {args.seed}' if args.trials == 1
             else f'seeds {args.seed}-{args.seed + args.trials - 1}')
    print(f'controller {args.controller}, arm {args.arm}, maneuver {maneuver}, '
          f'{args.joint}, {args.trials} trial(s) ({seeds}), {runs[0].t[-1]:.0f} s')
    if args.trials == 1:
        for name in METRIC_NAMES:
            print(f'  {name:24s} {_format(runs[0].metrics[name]):>9s}')
        return 0
    print(f'  {"metric":24s} {"mean":>9s} {"std":>9s} {"mean traj.":>11s}')
    for name in METRIC_NAMES:
        print(f'  {name:24s} {_format(means[name]):>9s} {_format(stds[name]):>9s} '
              f'{_format(summary["mean_trajectory"][name]):>11s}')
    return 0
