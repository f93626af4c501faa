"""``spot-gripper tune --controller {pid,indirect,l1}``: robust gains on the simulated plant.

Searches the law's gains (the keys and ranges of :data:`spot_gripper.tuning.SEARCH_SPACES`,
printed first) against the worst case over ``--seeds`` seeds x the three arm configurations,
each seed on a perturbed plant, under the constraints and with the neighbourhood check of
:mod:`spot_gripper.tuning`, for ``--rounds`` rounds (the same sets on any machine;
``--budget-s`` only caps the wall time, and a run it cuts short says so and records the
rounds it ran). When no set passes, nothing is written: one line says how many sets failed
each constraint, and the status is 1. Otherwise it validates the chosen set against the
starting gains (the paper's, from ``--params``) on seeds it never searched, on the plant
tuned on (named in the table); prints the table and writes ``--out``: a
``joint_controller`` parameter file like ``--params`` with the tuned values and, of the
laws' sections, only the tuned law's (the others take their defaults), its header recording
the command, the commit, the plant file's hash, the seeds, the objective and the validation
figures. ``--out`` follows :mod:`spot_gripper.commands.outputs`: checked before the search,
never a shipped file or a file the run reads, a file tune did not write only with
``--force``, and written whole once the validation is done (Ctrl-C leaves it as it was).
The search's trials run in slices of bounded memory (:func:`spot_gripper.batch.run_batches`);
``--seeds`` and ``--validation-seeds`` are at most :data:`MAX_SEEDS`.

The tuned gains are found on a model: they are a starting point for the hardware, to be
checked on the robot (``experiment``, ``analyze``), not a result. ``--plant`` takes the file
``identify --plant-out`` writes, so gains can be tuned to one robot's fitted transmission.
"""

import argparse
import hashlib
import json
import math
from pathlib import Path
import re
import subprocess
import sys
import time
from typing import Any

from spot_gripper import gain_search
from spot_gripper.batch import file_params
from spot_gripper.commands.options import (
    SEED,
    CommandError,
    OptionError,
    check_run_length,
    checked,
    number,
    whole,
)
from spot_gripper.commands.outputs import FileKind, OutputFile, staged
from spot_gripper.commands.summary import json_safe
from spot_gripper.config import ConfigError, config_path, parse_yaml, read_yaml_text
from spot_gripper.controllers import CONTROLLER_TYPES
from spot_gripper.gain_search import failure_summary, search
from spot_gripper.maneuvers import load_maneuver
from spot_gripper.plant import ARM_CONFIGURATIONS
from spot_gripper.plant_parameters import load_plant_parameters
from spot_gripper.tuning import (
    LAG_WEIGHT,
    SEARCH_DT_S,
    SEARCH_SPACES,
    SETTLE_S,
    Tuner,
    gains_text,
    scenarios,
    validate,
)
from spot_gripper.yaml_text import replace_values

JOINT = 'left_proximal'
SEARCH_SEED_BASE = 100
VALIDATION_SEED_BASE = 1000


#: Seeds are bounded because the search scores its fixed part on every seed whatever the
#: budget (the starting gains, 32 first sets and the neighbourhood checks: about 100 sets);
#: at 100 seeds that part alone takes about 3 minutes of one core.
MAX_SEEDS = 100
MAX_ROUNDS = 1000

#: What tune writes: a joint_controller file whose first line says it was tuned.
TUNED_FILE = FileKind('tune', 'tuned parameter file',
                      first_line=re.compile(r'# joint_controller parameters: the \w+ law tuned '
                                            r'on the simulated plant by$'))


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add this subcommand's arguments."""
    parser.add_argument('--controller', choices=tuple(SEARCH_SPACES), required=True,
                        help='the law to tune')
    parser.add_argument('--plant', metavar='FILE', default=None,
                        help='plant parameter file (default config/plant.yaml; or one that '
                             'identify --plant-out wrote)')
    parser.add_argument('--params', metavar='FILE', default=None,
                        help='the starting joint_controller file: the gains compared against '
                             'and every key not searched (default config/controllers/<law>.yaml)')
    parser.add_argument('--out', metavar='FILE', default=None,
                        help='the tuned parameter file to write (default tuned_<law>.yaml); '
                             'never a shipped file, nor a file tune did not write unless '
                             '--force')
    parser.add_argument('--force', action='store_true',
                        help='write over --out even if it is not a file tune wrote')
    parser.add_argument('--budget-s', type=number(above=0.0), default=None, metavar='S',
                        help='a cap on the wall time of the whole run (default none): rounds '
                             'it cuts short are reported, and the file records the rounds '
                             'run')
    parser.add_argument('--seeds', type=whole(1, MAX_SEEDS), default=10, metavar='N',
                        help=f'search seeds {SEARCH_SEED_BASE}.. (default 10, at most '
                             f'{MAX_SEEDS}), each on a perturbed plant, in each arm '
                             'configuration')
    parser.add_argument('--validation-seeds', type=whole(1, MAX_SEEDS), default=10,
                        metavar='N', help=f'unseen seeds {VALIDATION_SEED_BASE}.. for the '
                                          f'validation (default 10, at most {MAX_SEEDS})')
    rounds = gain_search.DEFAULT_ROUNDS
    parser.add_argument('--rounds', type=whole(0, MAX_ROUNDS), default=rounds, metavar='R',
                        help=f'refinement rounds of 16 sets (default {rounds}, at most '
                             f'{MAX_ROUNDS}): the same sets on any machine')
    parser.add_argument('--set', action='append', default=[], metavar='KEY=VALUE',
                        dest='settings', type=checked(_setting, 'KEY=VALUE'),
                        help="a key of the law's section that is not searched, for the "
                             'starting set and the tuned one (repeatable), e.g. '
                             '--set feedforward=true for pid')
    parser.add_argument('--search-seed', type=SEED, default=0, metavar='K',
                        help='seed of the search itself (default 0)')
    parser.add_argument('--duration', type=number(above=0.0), default=None, metavar='S',
                        help='simulated seconds of each search run (default 164: two cycles; '
                             'more than 30)')
    parser.add_argument('--validation-duration', type=number(above=0.0), default=None,
                        metavar='S', help="simulated seconds of each validation run (default "
                                          "the maneuver's, 500; more than 30)")


def _setting(text: str) -> tuple[str, Any]:
    """Return ``(key, value)`` of a ``KEY=VALUE`` option (the value read as a parameter file's)."""
    key, sep, value = text.partition('=')
    if not sep or not key.strip():
        raise ValueError(f'expected KEY=VALUE, got {text!r}')
    try:
        return key.strip(), parse_yaml(value, f'--set {key.strip()}')
    except ConfigError:
        raise ValueError(f'{key.strip()}: {value!r} is not a value') from None


def _apply_settings(kind: str, law: dict[str, Any], settings: list[tuple[str, Any]]
                    ) -> dict[str, Any]:
    """Return the law's parameters with ``--set``'s keys; OptionError for a key it refuses."""
    from spot_gripper.controllers.base import SAFETY_SPECS
    searched = {key.name for key in SEARCH_SPACES[kind]}
    changed = dict(law)
    for key, value in settings:
        if key in searched:
            raise OptionError(f'--set {key}: {key} is searched (--set takes a key the '
                              'search leaves alone)')
        if key not in law or key in SAFETY_SPECS:
            raise OptionError(f'--set {key}: the {kind} law has no key {key!r}')
        changed[key] = value
    return changed


def _shown(path: Path) -> str:
    """Return ``path`` relative to the working directory when it lies inside it."""
    try:
        return str(Path(path).resolve().relative_to(Path.cwd().resolve()))
    except ValueError:
        return str(path)


def _commit() -> str:
    here = Path(__file__).resolve().parent
    try:
        head = subprocess.run(['git', '-C', str(here), 'rev-parse', '--short=12', 'HEAD'],
                              capture_output=True, text=True, timeout=10, check=True)
        dirty = subprocess.run(['git', '-C', str(here), 'status', '--porcelain',
                                '--untracked-files=no', '--', ':/src', ':/config'],
                               capture_output=True, text=True, timeout=10)
    except (OSError, subprocess.SubprocessError):
        return 'unknown (not a git checkout)'
    return head.stdout.strip() + (' with local changes' if dirty.stdout.strip() else '')


def _cell(summary: dict[str, Any], name: str, digits: int = 2) -> str:
    stats = summary['per_trial'][name]
    mean, std = stats['mean'], stats['std']
    if not math.isfinite(mean):
        return '–'
    return f'{mean:.{digits}f} ± {std:.{digits}f}'


def _traj(summary: dict[str, Any], name: str, digits: int = 2) -> str:
    value = summary['mean_trajectory'][name]
    return f'{value:.{digits}f}' if math.isfinite(value) else '–'


def table(validation: dict[str, dict[str, dict[str, Any]]]) -> list[str]:
    """Return the table of the validation: each set per arm, per-trial mean ± std."""
    lines = ['| arm | gains | max abs error (deg) | worst trial | mean traj. max | phase lag (s) '
             '| mean traj. lag | RMS error (deg) | ripple (deg) | limited samples |',
             '|---|---|---|---|---|---|---|---|---|---|']
    for arm in ARM_CONFIGURATIONS:
        for name, cases in validation.items():
            s = cases[arm]
            lines.append(
                f'| {arm} | {name} | {_cell(s, "max_abs_error_deg")} '
                f'| {s["worst_max_abs_error_deg"]:.2f} | {_traj(s, "max_abs_error_deg")} '
                f'| {_cell(s, "phase_lag_s")} | {_traj(s, "phase_lag_s")} '
                f'| {_cell(s, "rms_error_deg")} | {s["worst_ripple_deg"]:.2f} '
                f'| {s["limit_samples"]} |')
    return lines


def run(args: argparse.Namespace) -> int:
    """Run the subcommand; return the exit status."""
    started = time.perf_counter()
    kind = args.controller
    for option, value in (('--duration', args.duration),
                          ('--validation-duration', args.validation_duration)):
        if value is not None:
            check_run_length(option, value, SEARCH_DT_S, start_s=load_maneuver().start_s,
                             settle_s=SETTLE_S)
    plant_file = Path(args.plant) if args.plant else config_path('plant.yaml')
    params_file = (Path(args.params) if args.params
                   else config_path(f'controllers/{kind}.yaml'))
    plant = load_plant_parameters(plant_file)
    law, bypass = file_params(kind, params_file, JOINT)
    law = _apply_settings(kind, law, args.settings)
    if args.settings:
        from spot_gripper.config import ConfigError
        from spot_gripper.controllers import make_controller
        try:   # a value the law refuses is the option's fault
            make_controller(kind, law, f'--set {kind}')
        except (ConfigError, ValueError) as error:
            raise OptionError(f'--set: {error}') from None
    start = 'paper' if not (args.params or args.settings) else 'start'
    out_path = Path(args.out) if args.out else Path(f'tuned_{kind}.yaml')
    out = OutputFile(out_path, TUNED_FILE, option='--out', force=args.force,
                     reads=[plant_file, params_file])

    def progress(line: str) -> None:
        if not args.json:
            print(f'tune {kind}: {line}', file=sys.stderr, flush=True)

    tuner = Tuner(kind, law, bypass, **({} if args.duration is None
                                        else {'duration_s': args.duration}))
    keys = ', '.join(f'{k.name} [{k.low:g}, {k.high:g}]'
                     + (f' (all {k.size} elements)' if k.size > 1 else '') for k in tuner.keys)
    if not args.json:
        print(f'tune {kind}: searching {keys} (log scale) on {args.seeds} seeds x '
              f'{len(ARM_CONFIGURATIONS)} arms, perturbed plants of {_shown(plant_file)}; '
              f'{args.rounds} rounds'
              + (f', at most {args.budget_s:g} s' if args.budget_s is not None else ''))
    search_seeds = list(range(SEARCH_SEED_BASE, SEARCH_SEED_BASE + args.seeds))
    validation_seeds = list(range(VALIDATION_SEED_BASE,
                                  VALIDATION_SEED_BASE + args.validation_seeds))
    cases = scenarios(plant, search_seeds)
    validation_samples = (2 * len(ARM_CONFIGURATIONS) * len(validation_seeds)
                          * ((args.validation_duration or 500.0) / SEARCH_DT_S + 1))
    found = search(tuner, cases, args.rounds, budget_s=args.budget_s,
                   search_seed=args.search_seed, reserve_samples=validation_samples,
                   progress=progress)
    if found.best is None:
        raise CommandError(f'{kind}: no set passed: {failure_summary(found)}; nothing written '
                           f'to {out.shown}')
    if found.best is found.start:
        progress('the starting gains were the best set that passed')
    capped = ('' if not found.capped else
              f'stopped by --budget-s {args.budget_s:g} after {found.rounds} of '
              f'{found.rounds_asked} rounds' if found.rounds < found.rounds_asked else
              f'stopped by --budget-s {args.budget_s:g} in the polish after all '
              f'{found.rounds} rounds')
    tuned_gains = found.best.gains
    progress(f'chosen: {gains_text(tuned_gains)}; validating on unseen seeds')
    unseen = tuner.evaluate([found.start.gains, tuned_gains], scenarios(plant, validation_seeds))
    validation = validate(kind, {start: tuner.params(found.start.gains),
                                 'tuned': tuner.params(tuned_gains)},
                          bypass, plant, validation_seeds, args.validation_duration)
    elapsed = time.perf_counter() - started
    command = (f'spot-gripper tune --controller {kind}'
               + (f' --plant {args.plant}' if args.plant else '')
               + (f' --params {args.params}' if args.params else '')
               + ''.join(f' --set {key}={_yaml_value(value)}' for key, value in args.settings)
               + f' --seeds {args.seeds} --validation-seeds {args.validation_seeds}'
               + f' --rounds {found.rounds} --search-seed {args.search_seed}'
               + (f' --duration {args.duration:g}' if args.duration else '')
               + (f' --validation-duration {args.validation_duration:g}'
                  if args.validation_duration else '')
               + f' --out {out_path}')
    record = {
        'controller': kind, 'command': command, 'commit': _commit(),
        'plant_file': _shown(plant_file),
        'plant_sha256': hashlib.sha256(plant_file.read_bytes()).hexdigest(),
        'params_file': _shown(params_file), 'start': start,
        'settings': {key: value for key, value in args.settings},
        'search_seeds': search_seeds, 'validation_seeds': validation_seeds,
        'searched': {k.name: [k.low, k.high] for k in tuner.keys},
        'rounds': found.rounds, 'rounds_asked': found.rounds_asked, 'capped': capped,
        'sets_scored': found.evaluated, 'seconds': round(elapsed, 1),
        'start_gains': found.start.gains, 'tuned_gains': tuned_gains,
        'objective': {'search': {start: found.start.objective,
                                 'tuned': found.best.objective},
                      'unseen': {start: unseen[0].objective, 'tuned': unseen[1].objective}},
        'unseen_worst': {start: unseen[0].worst, 'tuned': unseen[1].worst},
        'infeasible': {name: e.reason for name, e in ((f'{start} (search)', found.start),
                                                       (f'{start} (unseen)', unseen[0]),
                                                       ('tuned (unseen)', unseen[1]))
                       if not e.feasible},
        'rejected_on_a_cliff': [{'gains': e.gains, 'why': why}
                                for e, why in found.rejected_on_cliff],
        'validation': {name: {arm: {'per_trial': s['per_trial'],
                                    'mean_trajectory': s['mean_trajectory'],
                                    'worst_max_abs_error_deg': s['worst_max_abs_error_deg'],
                                    'worst_ripple_deg': s['worst_ripple_deg'],
                                    'limit_samples': s['limit_samples']}
                              for arm, s in cases_.items()}
                       for name, cases_ in validation.items()},
    }
    text = _tuned_file(params_file, kind, tuned_gains, record, validation)
    with staged(out):
        assert out.staging is not None
        out.staging.write_text(text, encoding='utf-8')
    if args.json:
        print(json.dumps(json_safe(record), indent=2))
        return 0
    print(f'\ntuned {kind}: {gains_text(tuned_gains)}  ({start}: '
          f'{gains_text(found.start.gains)})')
    print(f'objective (perturbed plants: each arm\'s worst max |e| deg, their mean, + '
          f'{LAG_WEIGHT:g} x worst lag s + worst RMS deg): search {start} '
          f'{found.start.objective:.3f}, '
          f'tuned {found.best.objective:.3f}; unseen seeds {start} {unseen[0].objective:.3f}, '
          f'tuned {unseen[1].objective:.3f}')
    for name, reason in record['infeasible'].items():
        print(f'  {name} infeasible: {reason}')
    print(f'validation: plant {_shown(plant_file)} (not perturbed), unseen seeds '
          f'{validation_seeds[0]}-{validation_seeds[-1]}, per-trial mean ± std; "mean traj." '
          'is the paper\'s reading (the trials\' mean trajectory)')
    print('\n'.join(table(validation)))
    if capped:
        print(f'\n{capped}: the recorded command reproduces the rounds run'
              + ('' if found.rounds < found.rounds_asked else ', not the polish'))
    print(f'\nwrote {out_path} ({found.evaluated} sets scored, {found.rounds} rounds, '
          f'{elapsed:.0f} s); tuned gains are a starting point for the hardware, found on a '
          'model')
    return 0



def _tuned_file(params_file: Path, kind: str, gains: dict[str, Any], record: dict[str, Any],
                validation: dict[str, dict[str, dict[str, Any]]]) -> str:
    """Return the tuned parameter file: ``params_file`` with the gains and a recording header.

    Of the joint's law sections only the tuned law's is written (the others take their
    defaults), so each gain is written in one place.
    """
    body = read_yaml_text(params_file).splitlines(keepends=True)
    while body and body[0].startswith('#'):  # the starting file's own header
        body.pop(0)
    text = replace_values(_only_law_section(''.join(body), kind), (JOINT, kind),
                          {**record['settings'], **gains}, str(params_file))
    objective, start = record['objective'], record['start']
    lines = [
        f'joint_controller parameters: the {kind} law tuned on the simulated plant by',
        f'  {record["command"]}',
        'Tuned gains are a starting point for the hardware, found on a model: check them on',
        'the robot (experiment, analyze) before relying on them.',
        'Use: joint_controller --ros-args --params-file <this file>; keys as in '
        f'{params_file.name}.',
        f'commit {record["commit"]}; plant {record["plant_file"]} sha256 '
        f'{record["plant_sha256"][:16]}',
        'searched: ' + ', '.join(f'{k} [{lo:g}, {hi:g}]'
                                 for k, (lo, hi) in record['searched'].items()),
        f'search seeds {record["search_seeds"][0]}-{record["search_seeds"][-1]} (perturbed '
        f'plants), x straight, bent, moving; {record["sets_scored"]} sets scored'
        + (f'; {record["capped"]}' if record['capped'] else ''),
        *([f'set (the {start} set too): '
           + ', '.join(f'{k}={_yaml_value(v)}' for k, v in record['settings'].items())]
          if record['settings'] else []),
        f'objective (mean of each arm\'s worst max|e| deg + {LAG_WEIGHT:g} worst lag s + worst '
        f'RMS deg): search {start} '
        f'{objective["search"][start]:.3f} tuned {objective["search"]["tuned"]:.3f}; unseen '
        f'seeds {start} {objective["unseen"][start]:.3f} tuned '
        f'{objective["unseen"]["tuned"]:.3f}',
        f'validation on {record["plant_file"]} (not perturbed), seeds '
        f'{record["validation_seeds"][0]}-{record["validation_seeds"][-1]} (per-trial mean; '
        'mean trajectory in brackets):',
    ]
    for arm in ARM_CONFIGURATIONS:
        parts = []
        for name in (start, 'tuned'):
            s = validation[name][arm]
            parts.append(f'{name} max {s["per_trial"]["max_abs_error_deg"]["mean"]:.2f} '
                         f'({s["mean_trajectory"]["max_abs_error_deg"]:.2f}) deg, lag '
                         f'{s["per_trial"]["phase_lag_s"]["mean"]:.3f} '
                         f'({s["mean_trajectory"]["phase_lag_s"]:.3f}) s')
        lines.append(f'  {arm}: ' + '; '.join(parts))
    header = ''.join(f'# {line}'.rstrip() + '\n' for line in lines)
    return header + text


def _yaml_value(value: Any) -> str:
    """Return a ``--set`` value as the command line and the file spell it."""
    if isinstance(value, bool):
        return 'true' if value else 'false'
    return str(value)


def _only_law_section(text: str, kind: str) -> str:
    """Return ``text`` without the sections of ``JOINT``'s laws other than ``kind``."""
    others = set(CONTROLLER_TYPES) - {kind}
    kept = []
    joint_indent = None   # the indent of the JOINT key while inside its block
    skip_indent = None    # the indent of a dropped section's key while inside it
    for line in text.splitlines(keepends=True):
        stripped = line.lstrip(' ')
        indent = len(line) - len(stripped)
        content = stripped.strip() and not stripped.startswith('#')
        if content and skip_indent is not None and indent <= skip_indent:
            skip_indent = None
        if content and joint_indent is not None and indent <= joint_indent:
            joint_indent = None
        if skip_indent is not None:
            continue
        key = stripped.split(':', 1)[0].strip() if content and ':' in stripped else None
        if joint_indent is None and key == JOINT:
            joint_indent = indent
        elif joint_indent is not None and key in others:
            skip_indent = indent
            continue
        kept.append(line)
    return ''.join(kept)
