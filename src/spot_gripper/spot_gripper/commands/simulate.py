"""``spot-gripper simulate``: run a controller on the simulated plant (no ROS) and score it.

The closed loop of :func:`spot_gripper.simulation.run_closed_loop` at 50 Hz, faster than real
time; prints the metrics of :mod:`spot_gripper.analysis.metrics` (degrees, seconds). With
``--trials N`` the seeds ``K, K+1, ...`` are run and the table shows each metric's mean and
standard deviation over the trials, and the metrics of the mean trajectory (the paper plots
and discusses the mean of five trials). The trials run one at a time and each is reduced to
its metrics and its share of the mean trajectory before the next, so memory does not grow
with ``--trials`` (at most :data:`MAX_TRIALS`); a run that takes a while prints its progress
on stderr. The loop runs the file's supervisor as the node does: each trip (which monitor,
when, the law it stopped and the fallback) is listed, ``supervisor_trips`` with ``--json``.
"""

import argparse
import json
import math
import sys
import time

from spot_gripper.analysis.metrics import METRIC_NAMES
from spot_gripper.commands.options import SEED, check_run_length, number, whole
from spot_gripper.config import ConfigError
from spot_gripper.controllers import CONTROLLER_TYPES
from spot_gripper.joints import GRIPPER_JOINTS
from spot_gripper.maneuvers import MANEUVER_KINDS, load_maneuver
from spot_gripper.plant import ARM_CONFIGURATIONS
from spot_gripper.simulation import TrialsSummary, finite_or_none, trial_runs

#: The paper's pairing (Sec. V.B.1): static arms run the hold maneuver, the moving arm the sine.
PAPER_MANEUVER = {'straight': 'hold', 'bent': 'hold', 'moving': 'sine'}

#: The most trials of one run: about two hours at 500 s a trial, and a few MB of metrics.
MAX_TRIALS = 10_000
SETTLE_S = 10.0
PROGRESS_EVERY_S = 5.0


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
    parser.add_argument('--duration', type=number(above=0.0), default=None, metavar='S',
                        help="simulated seconds (default the maneuver's, 500; more than its "
                             'switch-on and the 10 s not scored after it)')
    parser.add_argument('--trials', type=whole(1, MAX_TRIALS), default=1, metavar='N',
                        help=f'number of trials, seeds K, K+1, ... (default 1, at most '
                             f'{MAX_TRIALS:,})')
    parser.add_argument('--seed', type=SEED, default=0, metavar='K', help='first seed (0)')
    parser.add_argument('--dt', type=number(above=0.0), default=0.02,
                        help="control period, s (0.02; at most the law's max_dt)")
    parser.add_argument('--joint', choices=GRIPPER_JOINTS, default='left_proximal',
                        help='the joint that follows the maneuver (left_proximal)')


def _format(value: float) -> str:
    return '-' if not math.isfinite(value) else f'{value:.3f}'


def run(args: argparse.Namespace) -> int:
    """Run the subcommand; return the exit status."""
    maneuver = args.maneuver or PAPER_MANEUVER[args.arm]
    schedule = load_maneuver(args.maneuver_file, kind=maneuver)
    check_run_length('--duration', args.duration or schedule.duration_s, args.dt,
                     start_s=schedule.start_s, settle_s=SETTLE_S)
    totals = TrialsSummary()
    per_trial = []
    trips = []
    duration_s = math.nan
    started = last_progress = time.monotonic()
    try:
        for done, trial in enumerate(trial_runs(
                args.controller, args.arm, maneuver, trials=args.trials, seed=args.seed,
                params_file=args.params, duration=args.duration, dt=args.dt, plant=args.plant,
                joint=args.joint, maneuver_file=args.maneuver_file), start=1):
            totals.add(trial)
            per_trial.append(dict(seed=trial.seed, **trial.metrics))
            trips += [dict(seed=trial.seed, **trip.summary()) for trip in trial.trips]
            duration_s = float(trial.t[-1])
            now = time.monotonic()
            if done < args.trials and now - last_progress >= PROGRESS_EVERY_S:
                last_progress = now
                left = (now - started) / done * (args.trials - done)
                print(f'simulate: {done}/{args.trials} trials, about {left:.0f} s left',
                      file=sys.stderr, flush=True)
    except (ConfigError, ValueError) as error:
        print(f'spot-gripper simulate: {error}', file=sys.stderr)
        return 1
    summary = totals.summary()
    means = {name: summary['per_trial'][name]['mean'] for name in METRIC_NAMES}
    stds = {name: summary['per_trial'][name]['std'] for name in METRIC_NAMES}
    if args.json:
        document = {
            'controller': args.controller, 'arm': args.arm, 'maneuver': maneuver,
            'joint': args.joint, 'trials': args.trials, 'seed': args.seed,
            'duration_s': duration_s, 'dt': args.dt,
            'metrics': finite_or_none(means if args.trials > 1 else totals.metrics[0]),
            'metrics_std': finite_or_none(stds),
            'mean_trajectory': finite_or_none(summary['mean_trajectory']),
            'per_trial': [finite_or_none(trial) for trial in per_trial],
            'supervisor_trips': trips,
        }
        print(json.dumps(document, indent=2))
        return 0
    seeds = (f'seed {args.seed}' if args.trials == 1
             else f'seeds {args.seed}-{args.seed + args.trials - 1}')
    print(f'controller {args.controller}, arm {args.arm}, maneuver {maneuver}, '
          f'{args.joint}, {args.trials} trial(s) ({seeds}), {duration_s:.0f} s')
    print(f'  supervisor trips: {len(trips)}' + ''.join(
        f'\n    seed {trip["seed"]}: {trip["monitor"]} at {trip["time_s"]:.2f} s, '
        f'{trip["law"]} -> {trip["fallback"]} ({trip["figures"]})' for trip in trips[:10])
        + (f'\n    ... {len(trips) - 10} more' if len(trips) > 10 else ''))
    if args.trials == 1:
        for name in METRIC_NAMES:
            print(f'  {name:24s} {_format(totals.metrics[0][name]):>9s}')
        return 0
    print(f'  {"metric":24s} {"mean":>9s} {"std":>9s} {"mean traj.":>11s}')
    for name in METRIC_NAMES:
        print(f'  {name:24s} {_format(means[name]):>9s} {_format(stds[name]):>9s} '
              f'{_format(summary["mean_trajectory"][name]):>11s}')
    return 0
