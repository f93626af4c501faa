"""The supervisor's figures: false trips, catches and what the fallback leaves (targets a-c).

Every shipped preset (the paper's gains, ``config/controllers/<law>.yaml``, and the tuned
ones, ``config/controllers/tuned/<law>.yaml``) in the batch simulator, which runs the same
supervisor as the node (its ``supervisor`` section: the shipped files carry the defaults):

- (a) false trips: the 12 cases (3 arms x 4 laws, the paper's maneuvers, 500 s) on the
  nominal plant, ``--seeds`` seeds (0..), and the tune's perturbed scenarios (search seeds
  100.. and validation seeds 1000.., ``tuning.perturbed_plant``, 164-s runs). A trip on a
  perturbed plant is listed with the error's swing, so a true one (a limit cycle) shows;
- (b) 5 extra samples of measurement latency, the paper's and the tuned indirect gains, the
  three arms: max |error| of the scored window (from 10 s after the switch-on) with and
  without the supervisor, and how long after the oscillation started the trip came (the
  oscillation starts at the first reversal of the error beyond the supervisor's amplitude
  against the sign of the switch-on step);
- (c) 8 extra samples, every preset: the trips, and the largest oscillation after a trip
  (the error about its 1-s centred moving average, from 10 s after the trip to the end),
  and of an untripped run over its scored window.

    python bench/supervisor.py [--seeds 20] [--duration 500]
"""

import argparse
from dataclasses import replace
import math
import os
import time

import numpy as np

from spot_gripper.batch import Trial, file_params, run_batches
from spot_gripper.config import config_path
from spot_gripper.controllers.supervisor import SUPERVISOR_SPECS
from spot_gripper.maneuvers import load_maneuver
from spot_gripper.plant_parameters import PlantParameters, load_plant_parameters
from spot_gripper.tuning import SEARCH_DURATION_S, perturbed_plant

ARM_MANEUVER = {'straight': 'hold', 'bent': 'hold', 'moving': 'sine'}
START_S, SETTLE_S = 20.0, 10.0
AMPLITUDE = SUPERVISOR_SPECS['swing_min'].default


def presets() -> list[tuple[str, str, str]]:
    """Return (law, 'paper' or 'tuned', file) of every shipped preset."""
    out = []
    for law in ('none', 'pid', 'indirect', 'l1'):
        out.append((law, 'paper', str(config_path(f'controllers/{law}.yaml'))))
        if law != 'none':
            out.append((law, 'tuned', str(config_path(f'controllers/tuned/{law}.yaml'))))
    return out


def with_latency(plant: PlantParameters, extra: int, dt: float = 0.02) -> PlantParameters:
    """Return ``plant`` with ``extra`` more samples of measurement latency."""
    m = plant.measurement
    return replace(plant, measurement=replace(m, latency_s=m.latency_s + extra * dt))


def run(cases, duration: float, supervised: bool = True):
    """Yield (label, t, reference, measured, trips, max|e| scored) of each trial."""
    trials = []
    maneuvers = {k: load_maneuver(kind=k, duration_s=duration) for k in ('hold', 'sine')}
    for label, law, path, arm, seed, plant in cases:
        params, bypass = file_params(law, path)
        trials.append(Trial(law, params, arm, seed, plant, maneuvers[ARM_MANEUVER[arm]],
                            bypass=bypass, label=label,
                            supervisor=None if supervised else {'enabled': False}))
    for _, batch in run_batches(trials, duration):
        t = batch.t
        scored = t >= START_S + SETTLE_S
        for i, trial in enumerate(batch.trials):
            error = np.degrees(batch.measured[i] - batch.reference[i])
            yield (trial.label, t, error, batch.trips[i],
                   float(np.max(np.abs(error[scored]))))


def oscillation_start(t: np.ndarray, error_deg: np.ndarray) -> float:
    """Return when the error first reverses beyond the amplitude after the switch-on (s)."""
    amplitude = math.degrees(AMPLITUDE)
    on = t >= START_S
    beyond = np.nonzero(on & (np.abs(error_deg) > amplitude))[0]
    if not beyond.size:
        return math.nan
    first_sign = np.sign(error_deg[beyond[0]])
    against = beyond[np.sign(error_deg[beyond]) == -first_sign]
    return float(t[against[0]]) if against.size else math.nan


def detrended(t: np.ndarray, error_deg: np.ndarray) -> np.ndarray:
    """Return the error about its 1-s centred moving average (deg): what oscillates."""
    width = max(1, int(round(1.0 / (t[1] - t[0]))))
    return error_deg - np.convolve(error_deg, np.ones(width) / width, mode='same')


def ripple_deg(t: np.ndarray, error_deg: np.ndarray, start_s: float) -> float:
    """Return max |error - its 1-s centred moving average| from ``start_s`` (deg)."""
    window = (t >= start_s) & (t <= t[-1] - 0.5)
    return float(np.max(np.abs(detrended(t, error_deg))[window])) if window.any() else math.nan


def sustained_deg(t: np.ndarray, error_deg: np.ndarray, start_s: float) -> float:
    """Return the largest amplitude of a sustained oscillation from ``start_s`` (deg).

    sqrt(2) x the RMS of the detrended error over each 10-s window (a sinusoid's
    amplitude), the largest window.
    """
    wobble = detrended(t, error_deg)
    worst = math.nan
    for begin in np.arange(start_s, t[-1] - 10.0, 5.0):
        window = (t >= begin) & (t < begin + 10.0)
        worst = np.nanmax([worst, math.sqrt(2.0 * float(np.mean(wobble[window] ** 2)))])
    return float(worst)


def false_trips(seeds: int, duration: float, plant: PlantParameters) -> None:
    """Print target (a)."""
    print('(a) trips of the shipped presets: nominal plant (12 cases), tune\'s perturbed '
          'scenarios')
    print('| preset | nominal trials | trips | perturbed trials | trips |')
    print('|---|---|---|---|---|')
    nominal = [((law, name), law, path, arm, seed, plant) for law, name, path in presets()
               for arm in ARM_MANEUVER for seed in range(seeds)]
    perturbed = [((law, name, seed), law, path, arm, seed, perturbed_plant(plant, seed))
                 for law, name, path in presets() for arm in ARM_MANEUVER
                 for seed in [*range(100, 100 + min(seeds, 10)),
                              *range(1000, 1000 + min(seeds, 10))]]
    counts: dict = {}
    tripped_cases = []
    for label, _, _, trips, _ in run(nominal, duration):
        entry = counts.setdefault(label, [0, 0, 0, 0])
        entry[0] += 1
        entry[1] += bool(trips)
    for case, (label, _, _, trips, _) in zip(perturbed, run(perturbed, SEARCH_DURATION_S),
                                              strict=True):
        entry = counts.setdefault(label[:2], [0, 0, 0, 0])
        entry[2] += 1
        entry[3] += bool(trips)
        if trips:
            tripped_cases.append((case, trips[0]))
    for (law, name), (n, tripped, pn, ptripped) in counts.items():
        print(f'| {law} {name} | {n} | {tripped} | {pn} | {ptripped} |')
    if not tripped_cases:
        return
    # a trip on a perturbed plant: the same trial unsupervised shows whether it was true
    print('trips on perturbed plants, and the same trials unsupervised (scored window):')
    again = run([case for case, _ in tripped_cases], SEARCH_DURATION_S, supervised=False)
    ripples = []
    for (case, trip), (label, t, error, _, worst) in zip(tripped_cases, again, strict=True):
        extra = (case[5].measurement.latency_samples(0.02)
                 - plant.measurement.latency_samples(0.02))
        ripple = ripple_deg(t, error, START_S + SETTLE_S)
        ripples.append(ripple)
        if len(ripples) <= 8:
            print(f'  {label[0]} {label[1]} seed {label[2]} {case[3]} (+{extra} samples): '
                  f'{trip.monitor} at {trip.time_s:.2f} s; unsupervised max |error| '
                  f'{worst:.1f} deg, oscillation +-{ripple:.1f} deg')
    print(f'  ... {len(ripples)} in all; unsupervised oscillation at least '
          f'+-{min(ripples):.1f} deg in each')


def latency_catch(seeds: int, duration: float, plant: PlantParameters) -> None:
    """Print target (b)."""
    print('\n(b) 5 extra samples of latency, indirect gains: max |error| (scored window), '
          'the trip after the oscillation starts')
    print('| preset | arm | trials | tripped | worst max err, supervised (deg) | unsupervised '
          '| worst trip delay (s) |')
    print('|---|---|---|---|---|---|---|')
    slow = with_latency(plant, 5)
    cases = [((law, name, arm), law, path, arm, seed, slow)
             for law, name, path in presets() if law == 'indirect'
             for arm in ARM_MANEUVER for seed in range(seeds)]
    rows: dict = {}
    for label, t, error, trips, worst in run(cases, duration):
        row = rows.setdefault(label, dict(n=0, tripped=0, worst=0.0, bare=0.0, delay=0.0))
        row['n'] += 1
        row['worst'] = max(row['worst'], worst)
        if trips:
            row['tripped'] += 1
            started = oscillation_start(t, error)
            row['delay'] = max(row['delay'], trips[0].time_s - started)
    for label, _, _, _, worst in run(cases, duration, supervised=False):
        rows[label]['bare'] = max(rows[label]['bare'], worst)
    for (law, name, arm), row in rows.items():
        print(f'| {law} {name} | {arm} | {row["n"]} | {row["tripped"]} | {row["worst"]:.2f} '
              f'| {row["bare"]:.2f} | {row["delay"]:.2f} |')


def after_trip(seeds: int, duration: float, plant: PlantParameters) -> None:
    """Print target (c)."""
    print('\n(c) 8 extra samples of latency, every preset: the oscillation after a trip '
          '(from 10 s after it), and in an untripped run (its scored window): sustained '
          'amplitude (sqrt(2) RMS of the error about its 1-s average, worst 10-s window) / '
          'largest peak of it')
    print('| preset | arm | trials | tripped (monitor -> fallback) | after the trip (deg) '
          '| untripped (deg) |')
    print('|---|---|---|---|---|---|')
    slow = with_latency(plant, 8)
    cases = [((law, name, arm), law, path, arm, seed, slow) for law, name, path in presets()
             for arm in ARM_MANEUVER for seed in range(seeds)]
    rows: dict = {}
    for label, t, error, trips, _ in run(cases, duration):
        row = rows.setdefault(label, dict(n=0, tripped=0, monitors=set(),
                                          after=[math.nan, math.nan],
                                          untripped=[math.nan, math.nan]))
        row['n'] += 1
        if trips:
            row['tripped'] += 1
            row['monitors'].update(f'{trip.monitor}->{trip.fallback}' for trip in trips)
            key, start = 'after', trips[-1].time_s + 10.0
        else:
            key, start = 'untripped', START_S + SETTLE_S
        row[key] = [np.nanmax([row[key][0], sustained_deg(t, error, start)]),
                    np.nanmax([row[key][1], ripple_deg(t, error, start)])]
    for (law, name, arm), row in rows.items():
        monitors = ', '.join(sorted(row['monitors'])) or '-'
        after, untripped = row['after'], row['untripped']
        print(f'| {law} {name} | {arm} | {row["n"]} | {row["tripped"]} ({monitors}) '
              f'| {after[0]:.2f} / {after[1]:.2f} | {untripped[0]:.2f} / {untripped[1]:.2f} |')


def main() -> None:
    """Print the three tables."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--seeds', type=int, default=20)
    parser.add_argument('--duration', type=float, default=500.0)
    parser.add_argument('--only', choices=('a', 'b', 'c'), default=None)
    args = parser.parse_args()
    plant = load_plant_parameters()
    print(f'load average before {" ".join(f"{v:.2f}" for v in os.getloadavg())}')
    started = time.perf_counter()
    for name, table in (('a', false_trips), ('b', latency_catch), ('c', after_trip)):
        if args.only in (None, name):
            table(args.seeds, args.duration, plant)
    print(f'\n{time.perf_counter() - started:.0f} s; load average after '
          f'{" ".join(f"{v:.2f}" for v in os.getloadavg())}')


if __name__ == '__main__':
    main()
