"""``spot-gripper campaign [--trials N] [--out DIR]``: the paper's 12 cases on the simulated plant.

Three arm configurations (straight and bent run the hold maneuver, moving runs the sine, as in
the paper, Sec. V.B.1) times four controllers (none, PID, indirect adaptive, L1), each run
``--trials`` times (seeds ``K, K+1, ...``): every trial of every case as one batch of
:func:`spot_gripper.batch.run_batch` (the same trials as
:func:`spot_gripper.simulation.run_trials`, many times faster).
Writes into ``--out``:

- ``report.md``: one table, the simulated metrics beside the paper's experimental figures;
- ``campaign.csv``: one row per case (metrics of the mean trajectory, per-trial mean and std,
  the paper's values); ``trials.csv``: one row per trial, with the supervisor's trips
  (``monitor@time_s``; the report lists every trial that tripped);
- ``<arm>_<maneuver>_<controller>.png``: the paper's figure of each case (mean trajectory,
  mean error with its 3-sigma band, mean hysteresis loop of the transient phase);
- with ``--bags``, each trial as a rosbag2 bag that ``spot-gripper analyze`` reads.

The values reported for a case are those of the trials' mean trajectory, as the paper's
figures show the mean of five trials; the spread is the standard deviation of the per-trial
values. Degrees and seconds.

``--out`` follows :mod:`spot_gripper.commands.outputs`: the folder is built beside its target
and replaces it when everything is written, and only a new, empty or earlier campaign's
folder is replaced, so an interrupted campaign leaves the earlier report as it was. Every
trial's signals are held until then (for the figures' 3-sigma band and the bags), so a
campaign of more than :data:`MAX_TRIAL_SAMPLES` trial-samples is refused, naming how many
trials fit.
"""

import argparse
import csv
from dataclasses import dataclass
import json
import math
import multiprocessing
from pathlib import Path
import signal
import sys
import time
from typing import Any

from spot_gripper.analysis.metrics import METRIC_NAMES
from spot_gripper.commands.options import (
    SEED,
    OptionError,
    check_run_length,
    number,
    whole,
)
from spot_gripper.commands.outputs import OutputFolder, staged
from spot_gripper.commands.summary import json_safe
from spot_gripper.config import ConfigError
from spot_gripper.controllers import CONTROLLER_TYPES
from spot_gripper.maneuvers import load_maneuver
from spot_gripper.plant import ARM_CONFIGURATIONS
from spot_gripper.plant_parameters import load_plant_parameters
from spot_gripper.simulation import (
    SimulationResult,
    TrialsSummary,
    run_trials,
)

#: The paper's pairing (Sec. V.B.1): static arms run the hold maneuver, the moving arm the sine.
PAPER_MANEUVER: dict[str, str] = {'straight': 'hold', 'bent': 'hold', 'moving': 'sine'}


@dataclass(frozen=True)
class PaperFigure:
    """What the paper reports for a case (LP joint, experiment); None where it gives nothing."""

    max_abs_error_deg: float | None = None
    phase_lag_s: float | None = None
    note: str = ''


#: The paper's experimental figures (Sec. V.B.2-5, Figs. 11-21), by (arm, controller).
PAPER_FIGURES: dict[tuple[str, str], PaperFigure] = {
    ('straight', 'none'): PaperFigure(5.0, 2.48, 'max ≈ 5°, lag 2.48 s'),
    ('straight', 'pid'): PaperFigure(1.5, 1.15, 'max ≈ 1.5°, lag 1.15 s'),
    ('straight', 'indirect'): PaperFigure(1.2, 0.41, 'max ≈ 1.2°, lag 0.41 s'),
    ('straight', 'l1'): PaperFigure(None, 0.32, 'lag 0.32 s, overshoot past −70°'),
    ('bent', 'none'): PaperFigure(9.0, 3.85, 'max ≈ 9°, lag 3.85 s'),
    ('bent', 'pid'): PaperFigure(None, 1.22, 'lag 1.22 s'),
    ('bent', 'indirect'): PaperFigure(1.5, 0.40, 'max ≈ 1.5°, lag 0.40 s'),
    ('bent', 'l1'): PaperFigure(2.0, 0.39, 'peak ≈ 2°, lag 0.39 s'),
    ('moving', 'none'): PaperFigure(18.0, None, 'mean error up to 18°'),
    ('moving', 'pid'): PaperFigure(2.0, None, 'error 1.0–2.0°'),
    ('moving', 'indirect'): PaperFigure(None, None, 'consistent with static'),
    ('moving', 'l1'): PaperFigure(1.2, None, 'error < 1.2°'),
}


@dataclass
class CaseResult:
    """One case: its runs and the summary of :func:`run_trials`."""

    arm: str
    maneuver: str
    controller: str
    runs: list[SimulationResult]
    summary: dict[str, Any]
    figure: Path | None = None

    @property
    def name(self) -> str:
        """Return ``<arm>_<maneuver>_<controller>``."""
        return f'{self.arm}_{self.maneuver}_{self.controller}'

    @property
    def paper(self) -> PaperFigure:
        """Return the paper's figures for this case."""
        return PAPER_FIGURES.get((self.arm, self.controller), PaperFigure())


#: The most trial-samples a campaign holds (cases x trials x samples per trial): it keeps
#: every trial's signals until its figures (the 3-sigma band) and bags are written, at about
#: 90 bytes a trial-sample (``bench/cli_memory.py``): some 550 MB. The paper's
#: campaign (12 cases x 5 trials x 500 s) is a quarter of it.
MAX_TRIAL_SAMPLES = 6_000_000
DT = 0.02    # s, the paper's 50 Hz
SETTLE_S = 10.0


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add this subcommand's arguments."""
    parser.add_argument('--trials', type=whole(1), default=5, metavar='N',
                        help='trials per case, seeds K, K+1, ... (default 5, as the paper; '
                             f'cases x trials x samples at most {MAX_TRIAL_SAMPLES:,}: 19 '
                             'trials of the 12 cases at 500 s)')
    parser.add_argument('--out', default='campaign_results', metavar='DIR',
                        help='where report.md, the CSV files and figures go '
                             '(default campaign_results); replaced when the campaign is done, '
                             'if it is new, empty or an earlier campaign\'s')
    parser.add_argument('--seed', type=SEED, default=0, metavar='K', help='first seed (0)')
    parser.add_argument('--duration', type=number(above=0.0), default=None, metavar='S',
                        help="simulated seconds per trial (default the maneuver's, 500; more "
                             'than 30)')
    parser.add_argument('--arms', nargs='+', choices=ARM_CONFIGURATIONS,
                        default=list(ARM_CONFIGURATIONS), help='arm configurations (all)')
    parser.add_argument('--controllers', nargs='+', choices=CONTROLLER_TYPES,
                        default=list(CONTROLLER_TYPES), help='controllers (all)')
    parser.add_argument('--plant', metavar='FILE', default=None,
                        help='plant parameter file (default config/plant.yaml)')
    parser.add_argument('--jobs', type=whole(1, len(PAPER_FIGURES)), default=1, metavar='J',
                        help='run J cases at a time in separate processes (default 1)')
    parser.add_argument('--no-figures', action='store_true', help='skip the PNG figures')
    parser.add_argument('--bags', action='store_true',
                        help='also write each trial as a bag (<out>/bags/<case>_<seed>)')


def check_size(cases: int, trials: int, duration: float | None) -> None:
    """Raise :class:`OptionError` if the campaign would hold more than its bound."""
    maneuver = load_maneuver()
    if duration is not None:
        check_run_length('--duration', duration, DT, start_s=maneuver.start_s,
                         settle_s=SETTLE_S)
    samples = int(round((duration or maneuver.duration_s) / DT)) + 1
    if cases * trials * samples > MAX_TRIAL_SAMPLES:
        most = MAX_TRIAL_SAMPLES // (cases * samples)
        raise OptionError(
            f'--trials {trials}: {cases} case(s) x {trials} trial(s) x {samples} samples is '
            f'more than the {MAX_TRIAL_SAMPLES:,} trial-samples a campaign holds (its figures '
            f'and bags need every trial): '
            + (f'at most {most} trial(s) here' if most else 'a shorter --duration')
            + ', or several campaigns with other --seed')


def run_case(arm: str, controller: str, trials: int, seed: int = 0,
             duration: float | None = None, plant: str | None = None) -> CaseResult:
    """Run one (arm, controller) case with the paper's maneuver for the arm."""
    maneuver = PAPER_MANEUVER[arm]
    runs, summary = run_trials(controller, arm, maneuver, trials=trials, seed=seed,
                               duration=duration, plant=plant)
    return CaseResult(arm, maneuver, controller, runs, summary)


def run_campaign(arms: list[str], controllers: list[str], trials: int, seed: int = 0,
                 duration: float | None = None, plant: str | None = None,
                 jobs: int = 1) -> list[CaseResult]:
    """Run every (arm, controller) case, ``jobs`` processes at a time; return the results.

    Each process runs its share of the cases as one batch (:mod:`spot_gripper.batch`; a law
    the batch does not cover runs trial by trial). The results do not depend on ``jobs``:
    each case's trials use the seeds ``seed, seed + 1, ...`` and each trial is one column of
    the batch, whichever process runs it.
    """
    pairs = [(arm, controller) for arm in arms for controller in controllers]
    if jobs <= 1:
        return _run_cases(pairs, trials, seed, duration, plant)
    shares = [pairs[i::jobs] for i in range(min(jobs, len(pairs)))]
    with multiprocessing.Pool(len(shares), initializer=_worker_signals) as pool:
        futures = [pool.apply_async(_run_cases, (share, trials, seed, duration, plant))
                   for share in shares]
        done = {(case.arm, case.controller): case
                for future in futures for case in future.get()}
    return [done[pair] for pair in pairs]


def _worker_signals() -> None:
    """Leave Ctrl-C to the parent, which ends the workers (a pool's exit terminates them)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


def _run_cases(pairs: list[tuple[str, str]], trials: int, seed: int,
               duration: float | None, plant: str | None) -> list[CaseResult]:
    try:
        return _run_batched(pairs, trials, seed, duration, plant)
    except ValueError as error:
        if 'batch' not in str(error):
            raise
    return [run_case(arm, controller, trials, seed, duration, plant)
            for arm, controller in pairs]


def _run_batched(pairs: list[tuple[str, str]], trials: int, seed: int,
                 duration: float | None, plant: str | None) -> list[CaseResult]:
    from spot_gripper.batch import (
        Trial,
        file_params,
        run_batch,
        simulation_results,
    )
    parameters = load_plant_parameters(plant)
    overrides: dict[str, Any] = {} if duration is None else {'duration_s': float(duration)}
    maneuvers = {kind: load_maneuver(kind=kind, **overrides) for kind in set(
        PAPER_MANEUVER[arm] for arm, _ in pairs)}
    gains = {kind: file_params(kind) for kind in {c for _, c in pairs}}
    batch_trials = [Trial(controller, gains[controller][0], arm, seed + i, parameters,
                          maneuvers[PAPER_MANEUVER[arm]], label=(arm, controller),
                          bypass=gains[controller][1])
                    for arm, controller in pairs for i in range(trials)]
    lengths = {m.duration_s for m in maneuvers.values()}
    if len(lengths) != 1:
        raise ValueError('the batch needs one duration for every maneuver')
    runs = simulation_results(run_batch(batch_trials, lengths.pop()))
    cases = []
    for index, (arm, controller) in enumerate(pairs):
        case_runs = runs[index * trials:(index + 1) * trials]
        cases.append(CaseResult(arm, PAPER_MANEUVER[arm], controller, case_runs,
                                TrialsSummary.of(case_runs)))
    return cases


def case_figure(case: CaseResult, path: Path) -> Path:
    """Draw the paper's figure of one simulated case."""
    from spot_gripper.analysis.figures import align_trials, tracking_figure
    first = case.runs[0]
    traces = align_trials(case.name, [(r.t, r.reference, r.measured) for r in case.runs])
    return tracking_figure(traces, path, transient=first.transient,
                           scored_from=first.start_s + first.settle_s,
                           title=f'{case.arm} arm, {case.maneuver}, {case.controller}: '
                                 f'{first.joint}, mean of {len(case.runs)} trial(s) '
                                 '(simulated)')


def _cell(value: float | None, spread: float | None = None, digits: int = 2) -> str:
    if value is None or not math.isfinite(value):
        return '–'
    text = f'{value:.{digits}f}'
    if spread is not None and math.isfinite(spread):
        text += f' ± {spread:.{digits}f}'
    return text


def markdown_report(cases: list[CaseResult], trials: int) -> str:
    """Return the report: the simulated metrics beside the paper's, one row per case."""
    lines = [
        '# Campaign: the paper\'s 12 cases on the simulated plant',
        '',
        f'{trials} trial(s) per case. Simulated values are those of the trials\' mean '
        'trajectory (the paper plots the mean of five trials) ± the standard deviation of the '
        'per-trial values. Errors in degrees, lags in seconds. The paper\'s figures are its '
        'experiments on the LP joint (Sec. V.B, Figs. 11–21); "–" where a value is not given.',
        '',
        '| arm | maneuver | controller | max abs error | paper max | RMS error | phase lag '
        '| paper lag | steady-state error | overshoot | paper says |',
        '|---|---|---|---|---|---|---|---|---|---|---|',
    ]
    for case in cases:
        mean = case.summary['mean_trajectory']
        std = {name: case.summary['per_trial'][name]['std'] for name in METRIC_NAMES}
        paper = case.paper
        lines.append(
            f'| {case.arm} | {case.maneuver} | {case.controller} '
            f'| {_cell(mean["max_abs_error_deg"], std["max_abs_error_deg"])} '
            f'| {_cell(paper.max_abs_error_deg, digits=1)} '
            f'| {_cell(mean["rms_error_deg"], std["rms_error_deg"])} '
            f'| {_cell(mean["phase_lag_s"], std["phase_lag_s"])} '
            f'| {_cell(paper.phase_lag_s)} '
            f'| {_cell(mean["steady_state_error_deg"], std["steady_state_error_deg"])} '
            f'| {_cell(mean["overshoot_deg"], std["overshoot_deg"])} '
            f'| {paper.note or "–"} |')
    tripped = [(case.name, run) for case in cases for run in case.runs if run.trips]
    lines += ['', f'Supervisor trips: {len(tripped)} of '
              f'{sum(len(case.runs) for case in cases)} trials.']
    lines += [f'- {name} seed {run.seed}: ' + '; '.join(
        f'{trip.monitor} at {trip.time_s:.2f} s, {trip.law} -> {trip.fallback}'
        for trip in run.trips) for name, run in tripped]
    figures = [(case.name, case.figure) for case in cases if case.figure is not None]
    if figures:
        lines += ['', '## Figures', '']
        lines += [f'- {name}: [{figure.name}]({figure.name})' for name, figure in figures]
    return '\n'.join(lines) + '\n'


def _write_csv(out: Path, cases: list[CaseResult]) -> None:
    with (out / 'campaign.csv').open('w', newline='', encoding='utf-8') as stream:
        writer = csv.writer(stream)
        writer.writerow(['arm', 'maneuver', 'controller', 'trials',
                         *METRIC_NAMES,
                         *(f'{m}_trial_mean' for m in METRIC_NAMES),
                         *(f'{m}_trial_std' for m in METRIC_NAMES),
                         'paper_max_abs_error_deg', 'paper_phase_lag_s', 'paper_note'])
        for case in cases:
            per_trial = case.summary['per_trial']
            paper = case.paper
            writer.writerow([
                case.arm, case.maneuver, case.controller, len(case.runs),
                *(case.summary['mean_trajectory'][m] for m in METRIC_NAMES),
                *(per_trial[m]['mean'] for m in METRIC_NAMES),
                *(per_trial[m]['std'] for m in METRIC_NAMES),
                '' if paper.max_abs_error_deg is None else paper.max_abs_error_deg,
                '' if paper.phase_lag_s is None else paper.phase_lag_s, paper.note])
    with (out / 'trials.csv').open('w', newline='', encoding='utf-8') as stream:
        writer = csv.writer(stream)
        writer.writerow(['arm', 'maneuver', 'controller', 'seed', *METRIC_NAMES,
                         'supervisor_trips'])
        for case in cases:
            for run in case.runs:
                writer.writerow([case.arm, case.maneuver, case.controller, run.seed,
                                 *(run.metrics[m] for m in METRIC_NAMES),
                                 ' '.join(f'{trip.monitor}@{trip.time_s:.2f}'
                                          for trip in run.trips)])


def _case_progress(done: int, total: int, name: str, elapsed_s: float) -> None:
    """Print which case's figure and bags are being written, with the time left."""
    left = f', about {elapsed_s / (done - 1) * (total - done + 1):.0f} s left' if done > 1 else ''
    print(f'campaign: case {done}/{total} {name}{left}', file=sys.stderr, flush=True)



def run(args: argparse.Namespace) -> int:
    """Run the subcommand; return the exit status."""
    count = len(args.arms) * len(args.controllers)
    check_size(count, args.trials, args.duration)
    load_plant_parameters(args.plant)   # a bad plant file fails now, before the simulation
    folder = OutputFolder(args.out, 'campaign', option='--out')
    started = time.monotonic()
    print(f'campaign: {count} cases x {args.trials} trials, simulating', file=sys.stderr,
          flush=True)
    try:
        cases = run_campaign(args.arms, args.controllers, args.trials, args.seed,
                             args.duration, args.plant, args.jobs)
    except (ConfigError, ValueError) as error:
        print(f'spot-gripper campaign: {error}', file=sys.stderr)
        return 1
    out = Path(args.out)
    if args.bags:
        from spot_gripper.bags import write_joint_run
    print(f'campaign: simulated in {time.monotonic() - started:.1f} s', file=sys.stderr,
          flush=True)
    writing = time.monotonic()
    with staged(folder):
        assert folder.staging is not None
        folder.staging.mkdir()
        for done, case in enumerate(cases, start=1):
            if not args.no_figures or args.bags:
                _case_progress(done, len(cases), case.name, time.monotonic() - writing)
            if not args.no_figures:
                name = case_figure(case, folder.staging / f'{case.name}.png').name
                case.figure = out / name
            if args.bags:
                for trial in case.runs:
                    write_joint_run(folder.staging / 'bags' / f'{case.name}_{trial.seed}',
                                    trial.joint, trial.t, trial.reference, trial.measured,
                                    trial.command, case=case.name)
        report = markdown_report(cases, args.trials)
        (folder.staging / 'report.md').write_text(report, encoding='utf-8')
        _write_csv(folder.staging, cases)
    if args.json:
        print(json.dumps({'trials': args.trials, 'seed': args.seed, 'out': str(out), 'cases': [
            {'arm': c.arm, 'maneuver': c.maneuver, 'controller': c.controller,
             'mean_trajectory': json_safe(c.summary['mean_trajectory']),
             'per_trial': json_safe(c.summary['per_trial']),
             'paper': {'max_abs_error_deg': c.paper.max_abs_error_deg,
                       'phase_lag_s': c.paper.phase_lag_s, 'note': c.paper.note},
             'figure': str(c.figure) if c.figure else None} for c in cases]}, indent=2))
        return 0
    print(report, end='')
    print(f'\nreport.md, campaign.csv, trials.csv{", figures" if not args.no_figures else ""} '
          f'in {out}')
    return 0
