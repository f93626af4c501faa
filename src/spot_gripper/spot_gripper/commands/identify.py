"""``spot-gripper identify BAG --joint NAME``: fit the Bouc-Wen CSTM parameters from a bag.

Fits ``alpha1``, ``alpha2``, ``A``, ``nu``, ``delta`` (paper Eqs. 1-3) so that the CSTM driven by
the recorded command (``actuator_bank/command``, joint-equivalent rad) reproduces the measured
joint angle (``joint_states``, rad), with :func:`spot_gripper.analysis.identification.fit_cstm`.
The command becomes tendon displacement through the moment arm ``--moment-arm`` (mm of tendon
per rad, default 10; not fitted, see the module's notes), so ``nu`` is per mm of tendon at that
moment arm. Prints the parameters and the fit's residual and saves the measured and fitted
hysteresis loops as ``<out>/identify_<joint>.png`` (``--out``, default ``analysis/`` in the
folder of the bag, where ``analyze`` puts its report: never the folder it is run from).

``--plant-out FILE --arm {straight,bent}`` also writes a copy of the plant file (``--plant``,
default ``config/plant.yaml``) with that arm case's CSTM replaced by the fit, for
``spot-gripper simulate --plant FILE`` and ``spot-gripper tune --plant FILE``: from one
recorded identification run on the robot to gains tuned for that robot. The shipped plant
file is never the target.
"""

import argparse
import json
import math
from pathlib import Path
import sys

import numpy as np

from spot_gripper.analysis.figures import identification_figure
from spot_gripper.analysis.identification import (
    DEFAULT_MOMENT_ARM_MM,
    IdentificationError,
    fit_cstm,
    simulate_joint_angle,
)
from spot_gripper.bags import BagError, read_joint_run
from spot_gripper.config import ConfigError, config_path
from spot_gripper.joints import GRIPPER_JOINTS
from spot_gripper.plant_parameters import load_plant_parameters, plant_text_with_cstm


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add this subcommand's arguments."""
    parser.add_argument('bag', metavar='BAG', help='rosbag2 bag directory')
    parser.add_argument('--joint', choices=GRIPPER_JOINTS, required=True,
                        help='the joint whose transmission is fitted')
    parser.add_argument('--moment-arm', type=float, default=DEFAULT_MOMENT_ARM_MM,
                        metavar='MM', help='tendon mm per joint-equivalent rad (default '
                                           f'{DEFAULT_MOMENT_ARM_MM:g})')
    parser.add_argument('--fit-offset', action='store_true',
                        help='also fit a constant angle offset (it trades off against delta)')
    parser.add_argument('--start', type=float, default=-math.inf, metavar='S',
                        help='fit samples from this time on (s from the first reference received, '
                             'else the first measurement)')
    parser.add_argument('--end', type=float, default=math.inf, metavar='S',
                        help='fit samples up to this time (same clock as --start)')
    parser.add_argument('--starts', type=int, default=6, metavar='N',
                        help='starting points of the optimiser (default 6)')
    parser.add_argument('--max-samples', type=int, default=5000, metavar='N',
                        help='decimate longer data to this many samples (default 5000)')
    parser.add_argument('--out', default=None, metavar='DIR',
                        help='where the plot goes (default analysis/ in the folder of the bag, '
                             'as spot-gripper analyze)')
    parser.add_argument('--measured-topic', default='joint_states',
                        help='JointState topic of the measured angle (default joint_states)')
    parser.add_argument('--command-topic', default='actuator_bank/command',
                        help='JointState topic of the command (default actuator_bank/command)')
    parser.add_argument('--plant-out', metavar='FILE', default=None,
                        help='write a copy of the plant file with the fitted CSTM for --arm')
    parser.add_argument('--arm', choices=('straight', 'bent'), default=None,
                        help='the arm configuration the run was recorded in (for --plant-out)')
    parser.add_argument('--plant', metavar='FILE', default=None,
                        help='the plant file --plant-out copies (default config/plant.yaml)')


def run(args: argparse.Namespace) -> int:
    """Run the subcommand; return the exit status."""
    if args.starts < 1 or args.max_samples < 20:
        print('spot-gripper identify: --starts must be >= 1 and --max-samples >= 20',
              file=sys.stderr)
        return 1
    try:
        source = _plant_target(args)
    except ConfigError as error:
        print(f'spot-gripper identify: {error}', file=sys.stderr)
        return 1
    try:
        data = read_joint_run(args.bag, args.joint, args.measured_topic,
                              command_topic=args.command_topic)
    except BagError as error:
        print(f'spot-gripper identify: {error}', file=sys.stderr)
        return 1
    if not np.any(np.isfinite(data.command)):
        print(f'spot-gripper identify: {args.bag}: no {args.joint!r} commands on '
              f'{args.command_topic} (the fit needs the recorded command; see '
              '--command-topic)', file=sys.stderr)
        return 1
    keep = (np.isfinite(data.command) & np.isfinite(data.measured)
            & (data.t >= args.start) & (data.t <= args.end))
    t, command, measured = data.t[keep], data.command[keep], data.measured[keep]
    increasing = np.concatenate([[True], np.diff(t) > 0.0])  # drop repeated frames
    t, command, measured = t[increasing], command[increasing], measured[increasing]
    try:
        result = fit_cstm(t, command, measured, moment_arm_mm=args.moment_arm,
                          fit_offset=args.fit_offset, starts=args.starts,
                          max_samples=args.max_samples)
    except IdentificationError as error:
        print(f'spot-gripper identify: {args.bag}: {error}', file=sys.stderr)
        return 1
    plant_out = None
    if source is not None:  # --plant-out was given (see _plant_target)
        header = (f'# {args.arm} CSTM fitted by `spot-gripper identify {args.bag} --joint '
                  f'{args.joint}` (RMS residual {math.degrees(result.rms_residual_rad):.3f} '
                  f'deg); everything else is {source}\n')
        try:
            text = plant_text_with_cstm(source, args.arm, result.params, header)
        except ConfigError as error:
            print(f'spot-gripper identify: {error}', file=sys.stderr)
            return 1
        plant_out = Path(args.plant_out)
        plant_out.parent.mkdir(parents=True, exist_ok=True)
        plant_out.write_text(text, encoding='utf-8')
    fitted = simulate_joint_angle(t, command, result.params, result.moment_arm_mm,
                                  result.offset_rad)
    out = Path(args.out) if args.out is not None else Path(args.bag).parent / 'analysis'
    plot = identification_figure(
        t, command, measured, fitted, out / f'identify_{args.joint}.png',
        title=f'{Path(args.bag).name}: {args.joint} CSTM fit, moment arm '
              f'{args.moment_arm:g} mm/rad')
    document = {'bag': str(args.bag), 'joint': args.joint, **result.as_dict(),
                'rms_residual_deg': math.degrees(result.rms_residual_rad),
                'max_residual_deg': math.degrees(result.max_residual_rad),
                'plot': str(plot), 'plant_out': None if plant_out is None else str(plant_out)}
    if args.json:
        print(json.dumps(document, indent=2))
        return 0
    print(f'{args.joint}: Bouc-Wen CSTM fitted to {result.samples} samples '
          f'({result.starts} starts, {"converged" if result.success else "NOT converged"})')
    print(f'  moment arm      {result.moment_arm_mm:g} mm of tendon per rad (given)')
    for name, value in result.params.as_dict().items():
        unit = ' per mm of tendon' if name == 'nu' else ''
        print(f'  {name:14s}  {value: .4f}{unit}')
    if args.fit_offset:
        print(f'  offset          {math.degrees(result.offset_rad): .3f} deg')
    print(f'  residual        RMS {document["rms_residual_deg"]:.3f} deg, '
          f'max {document["max_residual_deg"]:.3f} deg')
    print(f'  plot            {plot}')
    if plant_out is not None:
        print(f'  plant file      {plant_out} ({args.arm} arm; spot-gripper tune --plant '
              f'{plant_out})')
    return 0


def _plant_target(args: argparse.Namespace) -> Path | None:
    """Return the plant file that --plant-out copies (None without --plant-out)."""
    if args.plant_out is None:
        return None
    if args.arm is None:
        raise ConfigError('--plant-out needs --arm straight|bent: the arm configuration the '
                          'run was recorded in')
    source = Path(args.plant) if args.plant is not None else config_path('plant.yaml')
    if Path(args.plant_out).resolve() in {config_path('plant.yaml').resolve(),
                                          source.resolve()}:
        raise ConfigError(f'--plant-out {args.plant_out} is the shipped plant file (or the '
                          'one copied): write the fit to a new file')
    plant = load_plant_parameters(source)
    if not math.isclose(plant.moment_arm_mm, args.moment_arm):
        raise ConfigError(f'--moment-arm {args.moment_arm:g} differs from the plant file\'s '
                          f'moment_arm_mm {plant.moment_arm_mm:g}: the fitted nu would not '
                          'apply')
    return source
