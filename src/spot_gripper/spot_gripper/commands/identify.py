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
recorded identification run on the robot to gains tuned for that robot. The outputs follow
:mod:`spot_gripper.commands.outputs`: nothing is written under the shipped ``config/``, the
file ``--plant`` is never the target, and a file that is not a plant file (or a figure)
identify wrote is replaced only with ``--force``; both are written when the fit is done, or
not at all.
"""

import argparse
import json
import math
from pathlib import Path
import re

import numpy as np

from spot_gripper.analysis.identification import DEFAULT_MOMENT_ARM_MM, IdentificationResult
from spot_gripper.commands.options import CommandError, OptionError, number, whole
from spot_gripper.commands.outputs import FileKind, OutputFile, figure_kind, staged
from spot_gripper.config import config_path
from spot_gripper.joints import GRIPPER_JOINTS

MAX_STARTS = 100
MAX_SAMPLES = 1_000_000

#: What --plant-out writes: a plant file whose first line names the fit.
PLANT_FILE = FileKind('identify', 'plant file',
                      first_line=re.compile(r'# (straight|bent) CSTM fitted by `spot-gripper '
                                            r'identify '))


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add this subcommand's arguments."""
    parser.add_argument('bag', metavar='BAG', help='rosbag2 bag directory')
    parser.add_argument('--joint', choices=GRIPPER_JOINTS, required=True,
                        help='the joint whose transmission is fitted')
    parser.add_argument('--moment-arm', type=number(above=0.0), default=DEFAULT_MOMENT_ARM_MM,
                        metavar='MM', help='tendon mm per joint-equivalent rad (default '
                                           f'{DEFAULT_MOMENT_ARM_MM:g})')
    parser.add_argument('--fit-offset', action='store_true',
                        help='also fit a constant angle offset (it trades off against delta)')
    parser.add_argument('--start', type=number(), default=-math.inf, metavar='S',
                        help='fit samples from this time on (s from the first reference received, '
                             'else the first measurement)')
    parser.add_argument('--end', type=number(), default=math.inf, metavar='S',
                        help='fit samples up to this time (same clock as --start)')
    parser.add_argument('--starts', type=whole(1, MAX_STARTS), default=6, metavar='N',
                        help=f'starting points of the optimiser (default 6, at most {MAX_STARTS})')
    parser.add_argument('--max-samples', type=whole(20, MAX_SAMPLES), default=5000, metavar='N',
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
    parser.add_argument('--force', action='store_true',
                        help='write over --plant-out (or the plot) even if it is not a file '
                             'identify wrote')


def run(args: argparse.Namespace) -> int:
    """Run the subcommand; return the exit status."""
    if args.plant_out is not None and args.arm is None:
        raise OptionError('--plant-out needs --arm straight|bent: the arm configuration the '
                          'run was recorded in')
    if not args.start < args.end:
        raise OptionError(f'--start {args.start:g} must be before --end {args.end:g}')
    out = Path(args.out) if args.out is not None else Path(args.bag).parent / 'analysis'
    plot = OutputFile(out / f'identify_{args.joint}.png', figure_kind('identify'),
                      option='--out', force=args.force)
    source = plant_out = None
    if args.plant_out is not None:
        source = Path(args.plant) if args.plant is not None else config_path('plant.yaml')
        plant_out = OutputFile(args.plant_out, PLANT_FILE, option='--plant-out',
                               force=args.force, reads=[source])
        _check_moment_arm(source, args.moment_arm)
    # the fit's libraries (scipy, matplotlib, the bag reader) only once the options are good
    from spot_gripper.analysis.figures import identification_figure
    from spot_gripper.analysis.identification import (
        IdentificationError,
        fit_cstm,
        simulate_joint_angle,
    )
    from spot_gripper.bags import BagError, read_joint_run
    try:
        data = read_joint_run(args.bag, args.joint, args.measured_topic,
                              command_topic=args.command_topic)
    except BagError as error:
        raise CommandError(str(error)) from None
    if not np.any(np.isfinite(data.command)):
        raise CommandError(f'{args.bag}: no {args.joint!r} commands on {args.command_topic} '
                           '(the fit needs the recorded command; see --command-topic)')
    keep = (np.isfinite(data.command) & np.isfinite(data.measured)
            & (data.t >= args.start) & (data.t <= args.end))
    t, command, measured = data.t[keep], data.command[keep], data.measured[keep]
    if not t.size:
        raise CommandError(f'{args.bag}: no sample with both a command and a measurement '
                           f'between --start {args.start:g} s and --end {args.end:g} s (the '
                           f'run spans {data.t[0]:.1f} to {data.t[-1]:.1f} s)')
    increasing = np.concatenate([[True], np.diff(t) > 0.0])  # drop repeated frames
    t, command, measured = t[increasing], command[increasing], measured[increasing]
    try:
        result = fit_cstm(t, command, measured, moment_arm_mm=args.moment_arm,
                          fit_offset=args.fit_offset, starts=args.starts,
                          max_samples=args.max_samples)
    except IdentificationError as error:
        raise CommandError(f'{args.bag}: {error}') from None
    fitted = simulate_joint_angle(t, command, result.params, result.moment_arm_mm,
                                  result.offset_rad)
    with staged(plot, *([plant_out] if plant_out is not None else [])):
        assert plot.staging is not None
        identification_figure(
            t, command, measured, fitted, plot.staging,
            title=f'{Path(args.bag).name}: {args.joint} CSTM fit, moment arm '
                  f'{args.moment_arm:g} mm/rad')
        if plant_out is not None and source is not None:
            assert plant_out.staging is not None
            plant_out.staging.write_text(_plant_text(args, source, result), encoding='utf-8')
    document = {'bag': str(args.bag), 'joint': args.joint, **result.as_dict(),
                'rms_residual_deg': math.degrees(result.rms_residual_rad),
                'max_residual_deg': math.degrees(result.max_residual_rad),
                'plot': plot.shown,
                'plant_out': None if plant_out is None else plant_out.shown}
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
    print(f'  plot            {plot.shown}')
    if plant_out is not None:
        print(f'  plant file      {plant_out.shown} ({args.arm} arm; spot-gripper tune --plant '
              f'{plant_out.shown})')
    return 0


def _check_moment_arm(source: Path, moment_arm_mm: float) -> None:
    """Raise ConfigError unless ``source``'s moment arm is the one the fit assumes."""
    from spot_gripper.config import ConfigError
    from spot_gripper.plant_parameters import load_plant_parameters
    plant = load_plant_parameters(source)
    if not math.isclose(plant.moment_arm_mm, moment_arm_mm):
        raise ConfigError(f'--moment-arm {moment_arm_mm:g} differs from the plant file\'s '
                          f'moment_arm_mm {plant.moment_arm_mm:g}: the fitted nu would not '
                          'apply')


def _plant_text(args: argparse.Namespace, source: Path, result: IdentificationResult) -> str:
    """Return the plant file ``--plant-out`` gets: ``source`` with the fitted CSTM."""
    from spot_gripper.plant_parameters import plant_text_with_cstm
    header = (f'# {args.arm} CSTM fitted by `spot-gripper identify {args.bag} --joint '
              f'{args.joint}` (RMS residual {math.degrees(result.rms_residual_rad):.3f} '
              f'deg); everything else is {source}\n')
    return plant_text_with_cstm(source, args.arm, result.params, header)
