"""``spot-gripper identify BAG...``: the plant's model fitted to a day's recordings.

Takes bags and folders of bags as ``analyze`` does (what is not a bag is skipped, saying so).
Every bag is one run of a static arm (its arm from the case label the recorder stored,
``straight_hold_none`` from ``campaign --bags`` or ``none_straight_hold`` from ``experiment``;
``--arm`` for bags without one). All runs are fitted at once by
:func:`spot_gripper.analysis.identification.fit_plant`: per arm the Bouc-Wen shape (paper
Eqs. 1-3) and the output play, shared by every run the link's dynamics and the measurement
latency, per run the zero offset, so that the simulated plant driven by the recorded command
(``actuator_bank/command``) reproduces the measured angle (``joint_states``). Prints each
value with its standard deviation beside the plant file's, each run's residual, and which
values the data could not separate (``delta`` never: it acts as the zero offset, and stays
as the file gives it). Saves each run's measured and fitted loops as
``<out>/identify_<joint>_<bag>.png`` (``--out``, default ``analysis/`` in the folder of the
first bag, where ``analyze`` puts its report: never the folder it is run from).

``--plant-out FILE`` writes a copy of the plant file (``--plant``, default
``config/plant.yaml``) with every fitted value replaced, for every arm the bags hold: the play
is fitted with the Bouc-Wen terms and written once, nothing of the file's is counted as well.
An arm with no run keeps the file's values. The copy's header records the bags, the command,
the fit's residual and what was kept; ``spot-gripper simulate --plant FILE`` and
``spot-gripper tune --plant FILE`` take it. The outputs follow
:mod:`spot_gripper.commands.outputs`: nothing is written under the shipped ``config/``, the
file ``--plant`` is never the target, a file that is not a plant file (or a figure) identify
wrote is replaced only with ``--force``, and all are written when the fit is done, or none.
"""

import argparse
import hashlib
import json
import math
from pathlib import Path
import re
import sys

from spot_gripper.analysis.identification import DEFAULT_MOMENT_ARM_MM, PlantFit
from spot_gripper.commands.options import CommandError, OptionError, number, whole
from spot_gripper.commands.outputs import FileKind, OutputFile, figure_kind, staged
from spot_gripper.config import config_path
from spot_gripper.joints import GRIPPER_JOINTS
from spot_gripper.topics import ARMS

MAX_STARTS = 20
STATIC = ('straight', 'bent')

#: What --plant-out writes: a plant file whose first line names the identification (the
#: first line of an earlier identify's, which fitted one arm's CSTM, is recognised too).
PLANT_FILE = FileKind('identify', 'plant file',
                      first_line=re.compile(r'# (plant identified|(straight|bent) CSTM fitted) '
                                            r'by `spot-gripper identify[` ]'))


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add this subcommand's arguments."""
    parser.add_argument('bags', nargs='+', metavar='BAG',
                        help='rosbag2 bag directories, or folders of them: every run of a '
                             'static arm of the day (a moving-arm run is left out; what is '
                             'not a bag is skipped, saying so)')
    parser.add_argument('--joint', choices=GRIPPER_JOINTS, default='left_proximal',
                        help='the joint whose plant is fitted (default left_proximal)')
    parser.add_argument('--arm', choices=STATIC, default=None,
                        help='the arm configuration of every bag given (default: each '
                             "bag's case label)")
    parser.add_argument('--plant', metavar='FILE', default=None,
                        help='the plant file: every value not fitted, the starting point, and '
                             'what --plant-out copies (default config/plant.yaml)')
    parser.add_argument('--plant-out', metavar='FILE', default=None,
                        help='write a copy of the plant file with the fitted values of every '
                             'arm the bags hold')
    parser.add_argument('--moment-arm', type=number(above=0.0), default=DEFAULT_MOMENT_ARM_MM,
                        metavar='MM', help='tendon mm per joint-equivalent rad, which must be '
                                           "the plant file's (default "
                                           f'{DEFAULT_MOMENT_ARM_MM:g}; nu is per mm of it)')
    parser.add_argument('--start', type=number(), default=-math.inf, metavar='S',
                        help='compare samples from this time on (s from the first reference '
                             'received, else the first measurement); the model still runs '
                             'from the start')
    parser.add_argument('--end', type=number(), default=math.inf, metavar='S',
                        help='compare samples up to this time (same clock as --start)')
    parser.add_argument('--starts', type=whole(1, MAX_STARTS), default=3, metavar='N',
                        help='starting points of the optimiser: the plant file, then others '
                             f'within x0.5-x2 of it (default 3, at most {MAX_STARTS})')
    parser.add_argument('--out', default=None, metavar='DIR',
                        help='where the plots go (default analysis/ in the folder of the '
                             'first bag, as spot-gripper analyze)')
    parser.add_argument('--measured-topic', default='joint_states',
                        help='JointState topic of the measured angle (default joint_states)')
    parser.add_argument('--command-topic', default='actuator_bank/command',
                        help='JointState topic of the command (default actuator_bank/command)')
    parser.add_argument('--force', action='store_true',
                        help='write over --plant-out (or a plot) even if it is not a file '
                             'identify wrote')


def run(args: argparse.Namespace) -> int:
    """Run the subcommand; return the exit status."""
    if not args.start < args.end:
        raise OptionError(f'--start {args.start:g} must be before --end {args.end:g}')
    names = [Path(bag).name for bag in args.bags]
    if len(set(names)) != len(names):
        raise OptionError('two bags have the same name: each run is named by its folder')
    source = Path(args.plant) if args.plant is not None else config_path('plant.yaml')
    plant = _source_plant(source, args.moment_arm)
    plant_out = None
    if args.plant_out is not None:
        plant_out = OutputFile(args.plant_out, PLANT_FILE, option='--plant-out',
                               force=args.force, reads=[source])
    if args.out is not None:   # --out checked with the options (the plots' names need the bags)
        OutputFile(Path(args.out) / f'identify_{args.joint}.png', figure_kind('identify'),
                   option='--out', force=True)
    # the fit's libraries (scipy, matplotlib, the bag reader) only once the options are good
    from spot_gripper.analysis.figures import identification_figure
    from spot_gripper.analysis.identification import IdentificationError, fit_plant
    from spot_gripper.commands.analyze import DEFAULT_REPORT_FOLDER, find_bags

    # bags and folders of bags, as analyze takes them (its report folder and files skipped)
    bags, not_bags = find_bags(args.bags, Path(args.out) if args.out is not None else None)
    if not bags:
        raise CommandError(f'no bag to identify from: {"; ".join(not_bags)}')
    for reason in not_bags:
        print(f'spot-gripper identify: skipped {reason}', file=sys.stderr)
    names = [bag.name for bag in bags]
    if len(set(names)) != len(names):
        raise CommandError('two bags have the same name: each run is named by its folder')
    out = Path(args.out) if args.out is not None else bags[0].parent / DEFAULT_REPORT_FOLDER
    figures = {name: OutputFile(out / f'identify_{args.joint}_{name}.png',
                                figure_kind('identify'), option='--out', force=args.force)
               for name in names}
    runs, skipped = _read_runs(args, bags)
    plots = [figures[run.name] for run in runs]   # a run left out has no figure
    try:
        fit = fit_plant(runs, plant, starts=args.starts)
    except IdentificationError as error:
        raise CommandError(str(error)) from None
    report = _report(args, fit, source, skipped, bags)
    with staged(*plots, *([plant_out] if plant_out is not None else [])):
        for index, (run, plot) in enumerate(zip(fit.runs, plots, strict=True)):
            assert plot.staging is not None
            keep = run.scored
            identification_figure(
                run.t[keep], run.command[keep], run.measured[keep],
                fit.fitted_measurement(index)[keep], plot.staging,
                title=f'{run.name} ({run.arm} arm): {args.joint} plant fit, RMS residual '
                      f'{math.degrees(fit.rms_rad[index]):.3f} deg')
        if plant_out is not None:
            assert plant_out.staging is not None
            plant_out.staging.write_text(_plant_text(args, source, fit, report),
                                         encoding='utf-8')
    report['plots'] = [plot.shown for plot in plots]
    report['plant_out'] = None if plant_out is None else plant_out.shown
    if args.json:
        print(json.dumps(report, indent=2))
    else:
        _print(report)
    return 0


def _source_plant(source: Path, moment_arm_mm: float):
    """Return the plant file's parameters; ConfigError unless its moment arm is the fit's."""
    from spot_gripper.config import ConfigError
    from spot_gripper.plant_parameters import load_plant_parameters
    plant = load_plant_parameters(source)
    if not math.isclose(plant.moment_arm_mm, moment_arm_mm):
        raise ConfigError(f'--moment-arm {moment_arm_mm:g} differs from the plant file\'s '
                          f'moment_arm_mm {plant.moment_arm_mm:g}: the fitted nu would not '
                          'apply')
    return plant


def bag_arm(label: str) -> str | None:
    """Return the arm configuration a case label names (``straight_hold_none``), or None."""
    words = set(re.split(r'[^a-z]+', label.lower()))
    found = [arm for arm in ARMS if arm in words]
    return found[0] if len(found) == 1 else None


def _read_runs(args: argparse.Namespace, bags: list[Path]):
    """Return the runs of ``bags`` (and the bags left out, with why) on uniform grids."""
    import numpy as np

    from spot_gripper.analysis.identification import IdentificationError, recorded_run
    from spot_gripper.bags import BagError, opened_bag, read_joint_run
    runs, skipped = [], []
    for bag in bags:
        try:
            with opened_bag(bag) as reader:
                label = reader.custom_data.get('case', '')
            data = read_joint_run(bag, args.joint, args.measured_topic,
                                  command_topic=args.command_topic)
        except BagError as error:
            raise CommandError(str(error)) from None
        labelled = bag_arm(label) if label else None
        if args.arm is not None and labelled is not None and labelled != args.arm:
            raise CommandError(f'{bag}: its case {label!r} is the {labelled} arm, not --arm '
                               f'{args.arm}')
        arm = args.arm or labelled
        if arm is None:
            raise CommandError(f'{bag}: no arm configuration in its case label '
                               f'{label!r}: give --arm straight|bent')
        if arm not in STATIC:
            skipped.append((str(bag), f'the {arm} arm (the fit uses the static arms)'))
            continue
        if not np.any(np.isfinite(data.command)):
            raise CommandError(f'{bag}: no {args.joint!r} commands on {args.command_topic} '
                               '(the fit needs the recorded command; see --command-topic)')
        window = (data.t >= args.start) & (data.t <= args.end) & np.isfinite(data.measured)
        if not np.any(window):
            raise CommandError(f'{bag}: no measurement between --start {args.start:g} s and '
                               f'--end {args.end:g} s (the run spans {data.t[0]:.1f} to '
                               f'{data.t[-1]:.1f} s)')
        try:
            runs.append(recorded_run(Path(bag).name, arm, data.t, data.command, data.measured,
                                     args.start, args.end))
        except IdentificationError as error:
            raise CommandError(str(error)) from None
    if not runs:
        raise CommandError('no run of a static arm among the bags: '
                           + '; '.join(f'{bag}: {why}' for bag, why in skipped))
    return runs, skipped


def _command(args: argparse.Namespace) -> str:
    """Return the command line that reproduces this fit."""
    words = ['spot-gripper identify', *map(str, args.bags), f'--joint {args.joint}']
    if args.arm:
        words.append(f'--arm {args.arm}')
    if args.plant:
        words.append(f'--plant {args.plant}')
    for option, value, default in (('--start', args.start, -math.inf),
                                   ('--end', args.end, math.inf),
                                   ('--starts', args.starts, 3)):
        if value != default:
            words.append(f'{option} {value:g}')
    if args.plant_out:
        words.append(f'--plant-out {args.plant_out}')
    return ' '.join(words)


def _report(args: argparse.Namespace, fit: PlantFit, source: Path, skipped,
            bags: list[Path]) -> dict:
    """Return what the fit found, as the printout, the JSON and the file's header use it."""
    from spot_gripper.analysis.identification import not_separated, value_of
    from spot_gripper.plant_parameters import load_plant_parameters
    original = load_plant_parameters(source)
    values = {}
    for p in fit.parameters:
        if p.name.startswith('offset '):
            continue
        values[p.name] = {'value': fit.values[p.name] * p.shown_scale,
                          'std': fit.std[p.name] * p.shown_scale,
                          'file': value_of(original, p.name) * p.shown_scale, 'unit': p.unit}
    runs = [{'bag': str(bag), 'run': run.name, 'arm': run.arm,
             'samples': int(run.scored.sum()),
             'offset_deg': math.degrees(fit.offsets_rad[i]),
             'offset_std_deg': math.degrees(fit.std[f'offset {run.name}']),
             'rms_residual_deg': math.degrees(fit.rms_rad[i]),
             'max_residual_deg': math.degrees(fit.max_rad[i])}
            for i, (bag, run) in enumerate(zip(_bags_of(bags, fit), fit.runs, strict=True))]
    kept_arms = [arm for arm in STATIC if arm not in fit.arms]
    return {
        'joint': args.joint, 'command': _command(args), 'plant': str(source),
        'plant_sha256': hashlib.sha256(source.read_bytes()).hexdigest(),
        'moment_arm_mm': args.moment_arm, 'parameters': values, 'runs': runs,
        'rms_residual_deg': math.degrees(fit.rms_residual_rad), 'starts': fit.starts,
        'converged': fit.success, 'arms': list(fit.arms), 'arms_kept': kept_arms,
        'skipped': [{'bag': bag, 'why': why} for bag, why in skipped],
        'not_separated': [{'first': a, 'second': b, 'correlation': rho}
                          for a, b, rho in not_separated(fit)],
        'delta_kept': {arm: getattr(original, arm).cstm.delta for arm in fit.arms},
    }


def _bags_of(bags: list[Path], fit: PlantFit) -> list[str]:
    by_name = {bag.name: str(bag) for bag in bags}
    return [by_name[run.name] for run in fit.runs]


def _print(report: dict) -> None:
    runs = report['runs']
    print(f'{report["joint"]}: plant fitted to {len(runs)} run(s), '
          f'{sum(r["samples"] for r in runs)} samples ({report["starts"]} starts, '
          f'{"converged" if report["converged"] else "NOT converged"}); the rest is '
          f'{report["plant"]}')
    print(f'  {"value":30s} {"fitted":>10s} {"± std":>9s} {"file":>10s}')
    for name, v in report['parameters'].items():
        print(f'  {name + (" (" + v["unit"] + ")" if v["unit"] else ""):30s} '
              f'{v["value"]:10.4g} {v["std"]:9.2g} {v["file"]:10.4g}')
    for r in runs:
        print(f'  run {r["run"]} ({r["arm"]}): offset {r["offset_deg"]:.3f} ± '
              f'{r["offset_std_deg"]:.3f} deg, residual RMS {r["rms_residual_deg"]:.3f} deg, '
              f'max {r["max_residual_deg"]:.3f} deg, {r["samples"]} samples')
    print(f'  residual        RMS {report["rms_residual_deg"]:.3f} deg over every run')
    for arm, delta in report['delta_kept'].items():
        print(f'  note: {arm}.delta stays {delta:g}: it shifts the output as the zero offset '
              'does, so the runs cannot separate them (the offsets absorb it)')
    for pair in report['not_separated']:
        print(f'  WARNING: the data cannot separate {pair["first"]} and {pair["second"]} '
              f'(correlation {pair["correlation"]:+.3f}): record more runs, or steps of '
              'several sizes')
    for arm in report['arms_kept']:
        print(f'  note: no run of the {arm} arm: its values stay as the file gives them')
    for item in report['skipped']:
        print(f'  left out: {item["bag"]}: {item["why"]}')
    for plot in report.get('plots', []):
        print(f'  plot            {plot}')
    if report.get('plant_out'):
        print(f'  plant file      {report["plant_out"]} (spot-gripper simulate --plant '
              f'{report["plant_out"]}; spot-gripper tune --plant {report["plant_out"]})')


def _plant_text(args: argparse.Namespace, source: Path, fit: PlantFit, report: dict) -> str:
    """Return the plant file ``--plant-out`` gets: ``source`` with every fitted value."""
    from spot_gripper.plant_parameters import plant_text_with
    values = {}
    for p in fit.parameters:
        if p.name.startswith('offset '):
            continue
        value = fit.values[p.name]
        key = p.name
        if p.name.endswith('.play'):
            key, value = p.name + '_deg', math.degrees(value)
        values[key] = float(f'{value:.5g}')
    by_arm: dict[str, list[str]] = {}
    for r in report['runs']:
        by_arm.setdefault(r['arm'], []).append(r['bag'])
    residuals = ', '.join(f'{r["run"]} {r["rms_residual_deg"]:.3f}' for r in report['runs'])
    kept = ['delta (it acts as the zero offset)', 'the moment arm', 'the servo', 'the spring',
            'the noise', 'the trial variation', 'the moving arm']
    kept += [f'the {arm} arm (no run)' for arm in report['arms_kept']]
    lines = [
        'plant identified by `spot-gripper identify` from the runs',
        *(f'  {arm}: {", ".join(bags)}' for arm, bags in by_arm.items()),
        f'  command: {report["command"]}',
        f'  fit: RMS residual {report["rms_residual_deg"]:.3f} deg ({residuals}); '
        f'{"converged" if report["converged"] else "NOT converged"}, {report["starts"]} '
        'starts',
        '  fitted: ' + ', '.join(f'{name} {v["value"]:.4g} ± {v["std"]:.2g}'
                                 + (f' {v["unit"]}' if v['unit'] else '')
                                 for name, v in report['parameters'].items()),
        f'  kept from {source} (sha256 {report["plant_sha256"][:16]}): ' + ', '.join(kept),
    ]
    lines += [f'  not separated: {pair["first"]} and {pair["second"]} (correlation '
              f'{pair["correlation"]:+.3f})' for pair in report['not_separated']]
    header = ''.join(_wrapped(line) for line in lines)
    return plant_text_with(source, values, header)


def _wrapped(line: str, width: int = 99) -> str:
    """Return one header line as comment lines of at most ``width`` characters."""
    import textwrap
    if not line.startswith('  '):
        return f'# {line}\n'
    parts = textwrap.wrap(line.strip(), width - 6, break_long_words=False,
                          break_on_hyphens=False)
    return ''.join(f'#   {parts[0]}\n' if n == 0 else f'#     {part}\n'
                   for n, part in enumerate(parts))
