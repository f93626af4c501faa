"""The day-one pipeline on simulated robots unlike the model: identify, then re-tune.

Each robot is ``config/plant.yaml`` perturbed (output play, link natural frequency, Bouc-Wen
``A``, ``nu``, ``delta`` and ``alpha``, measurement latency; :data:`ROBOTS`, in both
directions). For each robot, the pipeline a user runs on the first day:

1. ``spot-gripper campaign --controllers none --arms straight bent --trials 1 --bags
   --plant ROBOT``: one uncontrolled run per static arm, as bags (``--day-trials``,
   ``--day-seed``: more runs, other draws of each run's play and zero offset);
2. ``spot-gripper identify BAGS --plant-out IDENTIFIED``;
3. ``spot-gripper tune --controller LAW --plant IDENTIFIED`` (the re-tuned gains), and, for
   comparison, the same on the robot's own plant file (the true-plant gains); both with the
   shipped preset's ``--set`` keys and ``--seeds`` / ``--rounds`` of this script.

Then it prints two tables, scored on the robot, seeds 2000.. (never searched nor validated by
``tune``), full maneuvers:

- the identified plant's prediction of the uncontrolled robot: mean max |error| and lag per
  static arm (target: within 10 %);
- per robot, law and arm: worst-seed max |error| of the shipped preset / re-tuned / true-plant
  gains, and the mean lag (targets: re-tuned beats shipped in every arm, static lag <= 0.2 s,
  re-tuned within 15 % of true-plant).

The default run is the prediction table for every robot and the tuning table for one robot
and one law with small searches (about 10 minutes of one core); ``--full`` is every robot
and law, ``--seeds 10 --rounds 40`` the shipped presets' search (hours):

    python bench/identified_tuning.py [--robots A B C] [--laws pid indirect l1] [--full]
        [--seeds 5] [--rounds 15] [--validation-seeds 20] [--day-trials 1] [--day-seed 0]
        [--keep DIR]
"""

import argparse
import contextlib
import io
import json
import math
import os
from pathlib import Path
import re
import tempfile
import time

from spot_gripper.batch import file_params
from spot_gripper.cli import main as spot_gripper
from spot_gripper.config import config_path
from spot_gripper.plant import ARM_CONFIGURATIONS
from spot_gripper.plant_parameters import load_plant_parameters, plant_text_with
from spot_gripper.presets import TUNED_LAWS, tuned_path
from spot_gripper.tuning import validate

#: The robots: factors on config/plant.yaml (play per arm, link natural frequency, Bouc-Wen
#: A, nu, delta, both alphas) and extra samples of 20 ms latency.
ROBOTS: dict[str, dict[str, float]] = {
    'A': {'play_straight': 1.4, 'play_bent': 1.4, 'link': 0.8, 'A': 1.25, 'nu': 0.8,
          'delta': 1.3, 'alpha': 1.0, 'latency': 1},
    'B': {'play_straight': 0.7, 'play_bent': 0.7, 'link': 1.2, 'A': 0.8, 'nu': 1.3,
          'delta': 0.7, 'alpha': 1.0, 'latency': 2},
    'C': {'play_straight': 1.5, 'play_bent': 0.6, 'link': 1.1, 'A': 0.7, 'nu': 1.3,
          'delta': 1.3, 'alpha': 1.03, 'latency': 0},
}
STATIC = ('straight', 'bent')


def robot_values(factors: dict[str, float]) -> dict[str, float]:
    """Return the plant file values of a robot (``'<section>.<key>'``, the file's units)."""
    base = load_plant_parameters()
    values = {}
    for arm in STATIC:
        case = getattr(base, arm)
        values[f'{arm}.play_deg'] = round(math.degrees(case.play_rad)
                                          * factors[f'play_{arm}'], 4)
        for key in ('A', 'nu', 'delta'):
            values[f'{arm}.{key}'] = round(getattr(case.cstm, key) * factors[key], 5)
        for key in ('alpha1', 'alpha2'):
            values[f'{arm}.{key}'] = round(getattr(case.cstm, key) * factors['alpha'], 5)
    values['link.natural_frequency_rad_s'] = round(
        base.link.natural_frequency_rad_s * factors['link'], 5)
    values['measurement.latency_s'] = round(
        base.measurement.latency_s + 0.02 * factors['latency'], 5)
    return values


def quietly(arguments: list[str]) -> str:
    """Run ``spot-gripper ARGUMENTS`` in this process; return its stdout (stderr dropped)."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        status = spot_gripper(arguments)
    if status != 0:
        raise RuntimeError(f'spot-gripper {" ".join(arguments)}: status {status}: '
                           f'{err.getvalue().strip().splitlines()[-1:]}')
    return out.getvalue()


def preset_settings(kind: str) -> list[str]:
    """Return the ``--set`` options of the shipped preset's recorded command."""
    found = re.search(rf'spot-gripper tune --controller {kind} .*', tuned_path(kind).read_text())
    return [word for pair in re.findall(r'--set (\S+)', found.group(0) if found else '')
            for word in ('--set', pair)]


def scored(kind: str, sets: dict[str, Path], plant_file: Path, seeds: range
           ) -> dict[str, dict[str, dict]]:
    """Return ``validate`` of each named parameter file on the plant file (full maneuvers)."""
    plant = load_plant_parameters(plant_file)
    params = {name: file_params(kind, path)[0] for name, path in sets.items()}
    _, bypass = file_params(kind)
    return validate(kind, params, bypass, plant, list(seeds))


def uncontrolled(plant_file: Path, seeds: range) -> dict[str, tuple[float, float]]:
    """Return the mean max |error| (deg) and lag (s) without control, per arm."""
    found = scored('none', {'none': config_path('controllers/none.yaml')}, plant_file, seeds)
    return {arm: (s['per_trial']['max_abs_error_deg']['mean'],
                  s['per_trial']['phase_lag_s']['mean'])
            for arm, s in found['none'].items()}


def main() -> None:
    """Run the pipeline on each robot and print the tables."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--robots', nargs='+', choices=tuple(ROBOTS), default=None)
    parser.add_argument('--laws', nargs='+', choices=TUNED_LAWS, default=None)
    parser.add_argument('--full', action='store_true',
                        help='tune every law on every robot (default: pid on robot A)')
    parser.add_argument('--seeds', type=int, default=5, help='tune --seeds (5)')
    parser.add_argument('--rounds', type=int, default=15, help='tune --rounds (15)')
    parser.add_argument('--validation-seeds', type=int, default=20)
    parser.add_argument('--day-trials', type=int, default=1,
                        help='uncontrolled runs per static arm on the first day (1)')
    parser.add_argument('--day-seed', type=int, default=0,
                        help="the first day's first seed (0): each run draws its own play, "
                             'zero offset and hysteresis state, as the robot does')
    parser.add_argument('--keep', metavar='DIR', default=None,
                        help='keep the bags, plant files and tuned files here')
    args = parser.parse_args()
    robots = args.robots or list(ROBOTS)
    tuned_robots = robots if (args.full or args.robots) else robots[:1]
    laws = args.laws or (list(TUNED_LAWS) if args.full else ['pid'])
    seeds = range(2000, 2000 + args.validation_seeds)
    print(f'load average before {" ".join(f"{v:.2f}" for v in os.getloadavg())}')
    started = time.perf_counter()
    with tempfile.TemporaryDirectory() as scratch:
        work = Path(args.keep or scratch)
        work.mkdir(parents=True, exist_ok=True)
        predictions, tables = [], []
        for name in robots:
            folder = work / f'robot_{name}'
            folder.mkdir(exist_ok=True)
            robot = folder / 'robot.yaml'
            robot.write_text(plant_text_with(config_path('plant.yaml'),
                                             robot_values(ROBOTS[name]),
                                             f'# robot {name}: {ROBOTS[name]}\n'))
            quietly(['campaign', '--controllers', 'none', '--arms', *STATIC,
                     '--trials', str(args.day_trials), '--seed', str(args.day_seed),
                     '--plant', str(robot), '--bags', '--no-figures',
                     '--out', str(folder / 'day1')])
            bags = sorted(str(p) for p in (folder / 'day1' / 'bags').iterdir())
            identified = folder / 'identified.yaml'
            report = json.loads(quietly(['identify', *bags, '--plant-out', str(identified),
                                         '--out', str(folder / 'plots'), '--json']))
            truth, model = uncontrolled(robot, seeds), uncontrolled(identified, seeds)
            predictions.append((name, report, truth, model))
            if name not in tuned_robots:
                continue
            for kind in laws:
                sets = {'shipped': tuned_path(kind)}
                for label, plant_file in (('re-tuned', identified), ('true-plant', robot)):
                    out = folder / f'{kind}_{label}.yaml'
                    quietly(['tune', '--controller', kind, '--plant', str(plant_file),
                             *preset_settings(kind), '--seeds', str(args.seeds),
                             '--rounds', str(args.rounds), '--out', str(out), '--force',
                             '--json'])
                    sets[label] = out
                tables.append((name, kind, scored(kind, sets, robot, seeds)))
        print_predictions(predictions)
        print_tuning(tables)
    print(f'{time.perf_counter() - started:.0f} s; load average after '
          f'{" ".join(f"{v:.2f}" for v in os.getloadavg())}')


def print_predictions(rows) -> None:
    """Print the identified plants' prediction of the uncontrolled robots."""
    print('\nuncontrolled, mean of the validation seeds: robot / identified plant (error)')
    print('| robot | arm | max abs error (deg) | lag (s) | identify RMS residual (deg) '
          '| not separated |')
    print('|---|---|---|---|---|---|')
    for name, report, truth, model in rows:
        pairs = ', '.join(f'{p["first"]}/{p["second"]}' for p in report['not_separated'])
        for arm in ARM_CONFIGURATIONS:
            (e_r, l_r), (e_m, l_m) = truth[arm], model[arm]
            note = '' if arm in STATIC else ' (not a target)'
            print(f'| {name} | {arm}{note} | {e_r:.2f} / {e_m:.2f} '
                  f'({100 * (e_m / e_r - 1):+.1f} %) '
                  f'| {l_r:.2f} / {l_m:.2f} ({100 * (l_m / l_r - 1):+.1f} %) '
                  f'| {report["rms_residual_deg"]:.3f} | {pairs or "-"} |')


def print_tuning(tables) -> None:
    """Print shipped / re-tuned / true-plant on each robot, and the targets."""
    if not tables:
        return
    print('\non the robot, worst seed max |error| (deg) and mean lag (s): '
          'shipped / re-tuned / true-plant')
    print('| robot | law | arm | max abs error | lag | re-tuned beats shipped | lag <= 0.2 s '
          '| within 15 % of true-plant |')
    print('|---|---|---|---|---|---|---|---|')
    for name, kind, found in tables:
        for arm in ARM_CONFIGURATIONS:
            worst = {label: found[label][arm]['worst_max_abs_error_deg'] for label in found}
            lag = {label: found[label][arm]['per_trial']['phase_lag_s']['mean']
                   for label in found}
            beats = worst['re-tuned'] < worst['shipped']
            lag_ok = abs(lag['re-tuned']) <= 0.2 if arm in STATIC else None
            close = worst['re-tuned'] <= 1.15 * worst['true-plant']
            print(f'| {name} | {kind} | {arm} | {worst["shipped"]:.2f} / '
                  f'{worst["re-tuned"]:.2f} / {worst["true-plant"]:.2f} '
                  f'| {lag["shipped"]:.3f} / {lag["re-tuned"]:.3f} / {lag["true-plant"]:.3f} '
                  f'| {"yes" if beats else "NO"} '
                  f'| {"-" if lag_ok is None else ("yes" if lag_ok else "NO")} '
                  f'| {"yes" if close else "NO"} |')


if __name__ == '__main__':
    main()
