"""``spot-gripper analyze BAG... [--out DIR]``: metrics, latency and figures from recorded bags.

Each BAG is a bag directory or a folder of bags (its sub-directories that are bags, in name
order); anything else given (a file, a folder with no bag, the report folder itself, a bag
whose recorder was killed, a bag ``experiment`` marked ``.failed``) is skipped with one line
saying what it is. The report goes to
``--out``, by default ``analysis/`` in the folder of the first bag (so a report lies next to
the bags it scores, never in the folder analyze happens to be run from). ``--no-latency``
leaves out the latency figures (meaningless for bags recorded in simulated time: a message's
receipt and its stamp are the same simulated instant; ``experiment`` on the mock passes it).

Each bag is one trial. Bags are grouped into cases by the ``case`` label the recorder stores
in the bag metadata (``-p case:=straight_hold_pid``); bags without one (e.g. from
``ros2 bag record``) form one case named after ``--case`` (default ``bags``). For each case:

- the metrics of :mod:`spot_gripper.analysis.metrics` per trial, their mean and std, and the
  metrics of the mean trajectory (degrees, seconds);
- the paper's figure (``<out>/<case>.png``): mean actual vs desired trajectory, mean error with
  its 3-sigma band, mean hysteresis loop of the transient phase;
- the end-to-end latency of :mod:`spot_gripper.analysis.latency` per bag, when the bag has the
  stamped topics.

The maneuver's phases are read off the recorded reference: the controller is taken as switched
on when the reference first leaves its initial value, and a final constant stretch of the
reference longer than ``--min-steady`` seconds is the steady phase (the hold maneuver). Each
trial's time is shifted so that the switch-on falls at ``--switch-on`` seconds (the maneuver's
``start_s``, 20 s), so trials line up however late their recording started.
``<out>/metrics.csv`` has one row per bag, ``<out>/summary.json`` everything.
"""

import argparse
import csv
from dataclasses import dataclass, field, replace
import json
import math
from pathlib import Path
import re
import sys
from typing import Any

import numpy as np

from spot_gripper.analysis.figures import CaseTraces, align_trials, tracking_figure
from spot_gripper.analysis.latency import LatencyStats, bag_latency
from spot_gripper.analysis.metrics import METRIC_NAMES, summarize, tracking_metrics
from spot_gripper.bags import BagError, BagReader, JointRun, read_joint_run
from spot_gripper.commands.options import number
from spot_gripper.commands.summary import json_safe
from spot_gripper.joints import GRIPPER_JOINTS
from spot_gripper.topics import COMMAND_TOPIC, JOINT_STATES_TOPIC, REFERENCE_TOPIC

_CHANGE_RAD = 1e-6
#: the report folder's name when --out is not given: beside the bags
DEFAULT_REPORT_FOLDER = 'analysis'


def is_bag(path: Path) -> bool:
    """Return whether ``path`` is a closed rosbag2 bag (a directory with its metadata.yaml)."""
    return path.is_dir() and (path / 'metadata.yaml').is_file()


def _storage_files(path: Path) -> list[Path]:
    return sorted([*path.glob('*.mcap'), *path.glob('*.db3')]) if path.is_dir() else []


def _unclosed(path: Path) -> str:
    return (f'{path}: a bag without its metadata.yaml (its recorder was killed): '
            f'`spot-gripper bag-recover {path}` rebuilds it')


def _failed(path: Path) -> bool:
    return '.failed' in path.name


def _failed_text(path: Path) -> str:
    return (f'{path}: a trial that failed or was interrupted (experiment marked it .failed; '
            f'rename it to analyse what it recorded)')


def find_bags(paths: list[str], out: Path | None = None) -> tuple[list[Path], list[str]]:
    """Return the bags among ``paths`` (each a bag or a folder of bags) and what was skipped.

    Skipped, each with the reason: ``out`` itself (the report folder), files, a bag without
    its metadata.yaml (its recorder was killed: ``bag-recover``), folders with no bag in them,
    the bags of failed trials (``<case>_trial<k>.failed``).
    A bag named twice is taken once.
    """
    bags: list[Path] = []
    skipped: list[str] = []
    report = out.resolve() if out is not None else None
    for text in paths:
        path = Path(text)
        if report is not None and path.resolve() == report:
            skipped.append(f'{path}: the report folder (--out)')
        elif is_bag(path) and _failed(path):
            skipped.append(_failed_text(path))
        elif is_bag(path):
            bags.append(path)
        elif not path.exists():
            skipped.append(f'{path}: does not exist')
        elif not path.is_dir():
            skipped.append(f'{path}: not a directory (a file, not a bag)')
        elif _storage_files(path):
            skipped.append(_unclosed(path))
        else:
            # a folder of bags: its bags, and a word on its unclosed ones (the parameter files
            # and report folders beside them are what an experiment folder holds)
            children = sorted(path.iterdir())
            failed = [child for child in children if is_bag(child) and _failed(child)]
            skipped += [_failed_text(child) for child in failed]
            inside = [child for child in children if is_bag(child) and not _failed(child)]
            skipped += [_unclosed(child) for child in children
                        if not is_bag(child) and _storage_files(child)]
            if inside:
                bags.extend(inside)
            else:
                skipped.append(f'{path}: a folder with no bag in it')
    unique: dict[Path, Path] = {}
    for bag in bags:
        unique.setdefault(bag.resolve(), bag)
    return list(unique.values()), skipped


@dataclass(frozen=True)
class Windows:
    """The maneuver's phases found in a reference signal (s)."""

    start_s: float
    transient: tuple[float, float]
    steady: tuple[float, float] | None


@dataclass
class Trial:
    """One bag's run, its phases, metrics and latency."""

    bag: Path
    case: str
    run: JointRun
    windows: Windows
    metrics: dict[str, float]
    latency: dict[str, LatencyStats] = field(default_factory=dict)


def maneuver_windows(t: np.ndarray, reference: np.ndarray,
                     min_steady_s: float = 20.0) -> Windows:
    """Return the switch-on time, the transient window and the steady window of a reference.

    The switch-on is the first sample where the reference leaves its first value; the steady
    phase is the final stretch where the reference keeps its last value, if it lasts at least
    ``min_steady_s``.
    """
    t = np.asarray(t, dtype=np.float64)
    reference = np.asarray(reference, dtype=np.float64)
    finite = np.isfinite(reference) & np.isfinite(t)
    if finite.sum() < 2:
        raise ValueError('the reference has fewer than 2 samples')
    tt, r = t[finite], reference[finite]
    moved = np.abs(r - r[0]) > _CHANGE_RAD
    start = float(tt[np.argmax(moved)]) if moved.any() else float(tt[0])
    end = float(tt[-1])
    away = np.abs(r - r[-1]) > _CHANGE_RAD
    steady = None
    if away.any():
        last_away = int(np.nonzero(away)[0][-1])
        steady_start = float(tt[min(last_away + 1, len(tt) - 1)])
        if end - steady_start >= min_steady_s and steady_start > start:
            steady = (steady_start, end)
    transient = (start, steady[0] if steady is not None else end)
    return Windows(start, transient, steady)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add this subcommand's arguments."""
    parser.add_argument('bags', nargs='+', metavar='BAG',
                        help='rosbag2 bag directories, or folders of them (what is not a bag '
                             'is skipped, saying so)')
    parser.add_argument('--out', default=None, metavar='DIR',
                        help='where figures, metrics.csv and summary.json go (default '
                             f'{DEFAULT_REPORT_FOLDER}/ in the folder of the first bag)')
    parser.add_argument('--no-latency', action='store_true',
                        help='leave out the latency figures (bags recorded in simulated time)')
    parser.add_argument('--joint', choices=GRIPPER_JOINTS, default='left_proximal',
                        help='the joint to analyse (default left_proximal, the paper\'s LP)')
    parser.add_argument('--case', default='bags',
                        help='case name of bags without a case label (default bags)')
    parser.add_argument('--settle', type=number(0.0, 3600.0), default=10.0, metavar='S',
                        help='seconds after switch-on and after the steady start not scored '
                             '(default 10)')
    parser.add_argument('--min-steady', type=number(above=0.0, high=86400.0),
                        default=20.0, metavar='S',
                        help='shortest final constant reference taken as a steady phase '
                             '(default 20)')
    parser.add_argument('--switch-on', type=number(-86400.0, 86400.0), default=20.0, metavar='S',
                        help='shift each trial\'s time so the reference leaves its initial '
                             'value at S (the maneuver\'s start_s; default 20); a negative '
                             'value keeps the time from the first reference received')
    parser.add_argument('--measured-topic', default=JOINT_STATES_TOPIC,
                        help=f'JointState topic of the measured angle (default '
                             f'{JOINT_STATES_TOPIC})')
    parser.add_argument('--reference-topic', default=REFERENCE_TOPIC,
                        help=f'JointState topic of the reference (default {REFERENCE_TOPIC})')
    parser.add_argument('--command-topic', default=COMMAND_TOPIC,
                        help=f'JointState topic of the command (default {COMMAND_TOPIC})')
    parser.add_argument('--no-figures', action='store_true', help='skip the PNG figures')


def load_trial(path: str | Path, args: argparse.Namespace) -> Trial:
    """Read one bag into a :class:`Trial` (raises BagError or ValueError)."""
    with BagReader(path) as reader:
        run = read_joint_run(reader, args.joint, args.measured_topic, args.reference_topic,
                             args.command_topic)
        latency = ({} if args.no_latency
                   else bag_latency(reader, args.measured_topic, args.command_topic))
        case = reader.custom_data.get('case') or args.case
        for topic, count in reader.dropped.items():
            print(f'spot-gripper analyze: {path}: {count} undecodable message(s) on {topic} '
                  'skipped', file=sys.stderr)
    if not np.isfinite(run.reference).any():
        raise ValueError(f'{path}: no reference for {args.joint} on {args.reference_topic}')
    windows = maneuver_windows(run.t, run.reference, args.min_steady)
    if args.switch_on >= 0.0:
        # Put every trial's switch-on at the same time, however late recording started.
        shift = args.switch_on - windows.start_s
        run = replace(run, t=run.t + shift, origin=run.origin - shift)
        windows = Windows(windows.start_s + shift,
                          (windows.transient[0] + shift, windows.transient[1] + shift),
                          None if windows.steady is None else
                          (windows.steady[0] + shift, windows.steady[1] + shift))
    metrics = tracking_metrics(run.t, run.reference, run.measured, start_s=windows.start_s,
                               settle_s=args.settle, transient=windows.transient,
                               steady=windows.steady)
    return Trial(Path(path), case, run, windows, metrics, latency)


def case_summary(name: str, trials: list[Trial], settle_s: float) -> tuple[CaseTraces, dict]:
    """Return the aligned traces of a case and its summary (per-trial stats, mean trajectory)."""
    traces = align_trials(name, [(tr.run.t, tr.run.reference, tr.run.measured)
                                 for tr in trials])
    windows = trials[0].windows  # one maneuver per case
    mean_metrics = tracking_metrics(traces.t, traces.mean_reference(), traces.mean_measured(),
                                    start_s=windows.start_s, settle_s=settle_s,
                                    transient=windows.transient, steady=windows.steady)
    return traces, {'trials': len(trials), 'per_trial': summarize([tr.metrics for tr in trials]),
                    'mean_trajectory': mean_metrics, 'windows': windows}


def _output_problem(out: Path) -> str:
    """Return why ``out`` cannot be the report directory ('' when it can be)."""
    for directory in (out, *out.parents):
        if directory.exists():
            if directory.is_dir():
                return ''
            return (f'{directory} is not a directory' if directory == out else
                    f'{directory} is a file, not a directory')
    return ''


def _safe_name(name: str) -> str:
    return re.sub(r'[^A-Za-z0-9_.-]+', '_', name).strip('_') or 'case'



def _format(value: float) -> str:
    return '-' if not math.isfinite(value) else f'{value:.3f}'


def run(args: argparse.Namespace) -> int:
    """Run the subcommand; return the exit status."""
    given_out = Path(args.out) if args.out is not None else None
    bags, skipped = find_bags(args.bags, given_out)
    if not bags:
        print(f'spot-gripper analyze: no bag to analyze: {"; ".join(skipped)}',
              file=sys.stderr)
        return 1
    for reason in skipped:
        print(f'spot-gripper analyze: skipped {reason}', file=sys.stderr)
    out = given_out if given_out is not None else bags[0].parent / DEFAULT_REPORT_FOLDER
    problem = _output_problem(out)
    if problem:
        print(f'spot-gripper analyze: --out {out}: {problem}', file=sys.stderr)
        return 1
    trials: list[Trial] = []
    for path in bags:
        try:
            trials.append(load_trial(path, args))
        except (BagError, ValueError) as error:
            print(f'spot-gripper analyze: {error}', file=sys.stderr)
            return 1
    try:
        out.mkdir(parents=True, exist_ok=True)
        report = _write_report(trials, args, out)
    except ValueError as error:
        print(f'spot-gripper analyze: {error}', file=sys.stderr)
        return 1
    except OSError as error:
        print(f'spot-gripper analyze: --out {out}: cannot write the report '
              f'({error.strerror}: {error.filename})', file=sys.stderr)
        return 1
    if args.json:
        print(json.dumps(json_safe(report), indent=2))
        return 0
    _print_report(report)
    return 0


def _write_report(trials: list[Trial], args: argparse.Namespace, out: Path) -> dict[str, Any]:
    """Write each case's figure, ``metrics.csv`` and ``summary.json`` into ``out``.

    Return the report; raises ValueError for a case that cannot be summarised, OSError for a
    file that cannot be written.
    """
    cases: dict[str, list[Trial]] = {}
    for trial in trials:
        cases.setdefault(trial.case, []).append(trial)
    report: dict[str, Any] = {'joint': args.joint, 'out': str(out), 'cases': {}}
    for name, members in cases.items():
        traces, summary = case_summary(name, members, args.settle)
        figure = None
        if not args.no_figures:
            figure = str(tracking_figure(traces, out / f'{_safe_name(name)}.png',
                                         transient=summary['windows'].transient,
                                         scored_from=summary['windows'].start_s + args.settle,
                                         title=f'{name}: {args.joint}, {len(members)} trial(s)'))
        windows = summary.pop('windows')
        report['cases'][name] = {
            **summary, 'figure': figure,
            'windows': {'start_s': windows.start_s, 'transient': list(windows.transient),
                        'steady': list(windows.steady) if windows.steady else None},
            'bags': [{'bag': str(tr.bag), 'metrics': tr.metrics,
                      'latency': {hop: s.as_dict() for hop, s in tr.latency.items()}}
                     for tr in members]}
    _write_csv(out / 'metrics.csv', trials)
    (out / 'summary.json').write_text(json.dumps(json_safe(report), indent=2) + '\n',
                                      encoding='utf-8')
    return report


def _write_csv(path: Path, trials: list[Trial]) -> None:
    hops = sorted({hop for tr in trials for hop in tr.latency})
    with path.open('w', newline='', encoding='utf-8') as stream:
        writer = csv.writer(stream)
        writer.writerow(['case', 'bag', *METRIC_NAMES,
                         *(f'{hop}_median_s' for hop in hops),
                         *(f'{hop}_p99_s' for hop in hops)])
        for tr in trials:
            medians = [tr.latency[h].median_s if h in tr.latency else math.nan for h in hops]
            p99 = [tr.latency[h].p99_s if h in tr.latency else math.nan for h in hops]
            writer.writerow([tr.case, str(tr.bag), *(tr.metrics[m] for m in METRIC_NAMES),
                             *medians, *p99])


def _print_report(report: dict[str, Any]) -> None:
    for name, case in report['cases'].items():
        print(f'case {name}: {case["trials"]} trial(s), joint {report["joint"]}')
        print(f'  {"metric":24s} {"mean":>9s} {"std":>9s} {"mean traj.":>11s}')
        for metric in METRIC_NAMES:
            stats = case['per_trial'][metric]
            print(f'  {metric:24s} {_format(stats["mean"]):>9s} {_format(stats["std"]):>9s} '
                  f'{_format(case["mean_trajectory"][metric]):>11s}')
        for item in case['bags']:
            for hop, stats in item['latency'].items():
                print(f'  latency {hop:26s} median {stats["median_s"] * 1e3:7.2f} ms  '
                      f'p99 {stats["p99_s"] * 1e3:7.2f} ms  ({stats["count"]}, '
                      f'{Path(item["bag"]).name})')
        if case['figure']:
            print(f'  figure {case["figure"]}')
    print(f'metrics.csv and summary.json in {report["out"]}')
