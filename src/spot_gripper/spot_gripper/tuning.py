"""Robust tuning of a law's gains on the simulated plant (the core of ``spot-gripper tune``).

A candidate set of gains is scored on *scenarios*: every search seed in each of the three arm
configurations (straight and bent arms on the hold maneuver, the moving arm on the sine, as
the paper pairs them), each seed on its own perturbed plant (:func:`perturbed_plant`: output
play +-30 %, link natural frequency +-30 %, 0-2 extra samples of measurement latency, noise
and sheath jitter doubled). All candidates x scenarios of a round run as one numpy batch
(:mod:`spot_gripper.batch`).

- **Objective** (lower is better): each arm's worst case over its scenarios of max |error|
  (deg), averaged over the three arms (so that every arm counts, not only the moving arm's,
  whose sheath jitter makes it the largest), plus ``LAG_WEIGHT`` x the worst phase lag (s),
  plus the worst RMS error (deg).
- **Constraints** (:data:`CONSTRAINTS`, in order; a candidate that fails one is infeasible,
  :attr:`Evaluation.feasible`): the law builds (the L1 condition and the sampling
  conditions, checked by the law itself); no non-finite command; the supervisor (the loop's,
  :mod:`spot_gripper.controllers.supervisor`) trips in no scenario; on every scenario at most
  ``MAX_LIMIT_SAMPLES`` samples saturated or rate-limited after the switch-on; estimates (or
  the PID integrator) at a bound on at most ``MAX_PINNED_FRACTION`` of the samples; a ripple
  (the error's RMS about its 1-s moving average) of at most ``MAX_RIPPLE_DEG``: a loop that
  oscillates fails it.
- **Search** (:mod:`spot_gripper.gain_search`): a scrambled Sobol sample of the box
  :data:`SEARCH_SPACES` (log scale) with the starting gains, then ``rounds`` rounds of
  Gaussian steps (log scale, shrinking) around the best feasible sets: the same sets on any
  machine. A wall-time budget is only a cap: the rounds it cuts short are reported.
- **Neighbourhood check**: the best sets in turn (a few at a time, each distinct from those
  checked before, so one cliff does not reject a whole cluster after another), each key x0.8
  and x1.2 alone, within the searched box (a set at a bound is checked on its inner side);
  a set whose neighbour is infeasible or scores worse than ``CLIFF_FACTOR`` x its own
  objective sits on a cliff and is rejected. When no set passes, there is no result, and
  the search says how many sets failed each constraint.
- **Validation** on seeds never searched: the full maneuvers on the nominal plant (the
  paper's comparison) and the objective on perturbed plants, for the starting and the tuned
  gains.
"""

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
import math
import time
from typing import Any

import numpy as np

from spot_gripper.analysis.metrics import batch_error_metrics
from spot_gripper.batch import Trial, run_batches, simulation_results
from spot_gripper.config import ConfigError
from spot_gripper.controllers import make_controller
from spot_gripper.maneuvers import Maneuver, load_maneuver
from spot_gripper.plant import ARM_CONFIGURATIONS
from spot_gripper.plant_parameters import PlantParameters
from spot_gripper.simulation import SimulationResult, TrialsSummary

#: The paper's pairing (Sec. V.B.1): static arms run the hold maneuver, the moving arm the sine.
ARM_MANEUVER: dict[str, str] = {'straight': 'hold', 'bent': 'hold', 'moving': 'sine'}


@dataclass(frozen=True)
class SearchKey:
    """One searched key of a law's section, on a log scale within ``[low, high]``.

    ``size`` > 1: a list key (the indirect law's ``delta``) whose elements share one value.
    """

    name: str
    low: float
    high: float
    size: int = 1

    def value(self, log_value: float) -> float | list[float]:
        """Return the key's value (a list for a list key) at a point of the log scale."""
        value = float(min(max(math.exp(log_value), self.low), self.high))
        value = float(f'{value:.4g}')  # what the file records is what was scored
        return [value] * self.size if self.size > 1 else value

    def log_of(self, value: Any) -> float:
        """Return the log-scale point of a value (the first element of a list)."""
        scalar = float(value[0] if isinstance(value, (list, tuple)) else value)
        return math.log(min(max(scalar, self.low), self.high))


#: What ``tune`` searches, per law (keys of the law's section of a ``joint_controller`` file).
SEARCH_SPACES: dict[str, tuple[SearchKey, ...]] = {
    'pid': (SearchKey('kp', 0.1, 5.0), SearchKey('ki', 0.05, 10.0),
            SearchKey('kd', 0.002, 1.0), SearchKey('derivative_tau', 0.02, 0.6)),
    'indirect': (SearchKey('k1', 0.3, 20.0), SearchKey('k2', 0.05, 10.0),
                 SearchKey('alpha', 0.1, 10.0), SearchKey('delta', 1e-4, 0.3, size=3)),
    'l1': (SearchKey('gamma', 1.0, 400.0), SearchKey('k', 0.5, 40.0),
           SearchKey('settling_time', 0.2, 4.0), SearchKey('input_gain_max', 1.0, 8.0)),
}

LAG_WEIGHT = 3.0            # deg of error per second of lag in the objective
MAX_LIMIT_SAMPLES = 25      # saturated or rate-limited samples allowed per scenario (0.5 s)
MAX_PINNED_FRACTION = 0.05  # share of the law's samples an estimate may sit at a bound
MAX_RIPPLE_DEG = 0.6        # RMS of the error about its 1-s moving average
CLIFF_FACTOR = 1.5          # a neighbour scoring worse than this x the set: a cliff
CLIFF_GROUP = 3             # sets whose neighbourhoods are checked in one batch
CLIFF_PASSES = 8            # at most this many such batches (24 sets)
DISTINCT = 0.08             # sets checked in turn differ by this share of the box (a key)
SEARCH_DURATION_S = 164.0   # 20 s off, then two cycles of the 72-s reference
SEARCH_DT_S = 0.02          # the period of every search and validation run (the paper's 50 Hz)
SETTLE_S = 10.0


@dataclass(frozen=True)
class Scenario:
    """One arm configuration, seed and (perturbed) plant a candidate is scored on."""

    arm: str
    seed: int
    plant: PlantParameters


@dataclass
class Evaluation:
    """A candidate's scores over the scenarios (worst cases), and why it is infeasible.

    ``constraint``: the name of the first constraint it fails (:data:`CONSTRAINTS`, or
    ``'law refused'``), empty when it meets them all; ``reason``: the same with its figures.
    """

    gains: dict[str, Any]
    objective: float = math.inf
    worst: dict[str, float] = field(default_factory=dict)
    reason: str = ''
    constraint: str = ''

    @property
    def feasible(self) -> bool:
        """Return True if the candidate met every constraint: the one place that decides."""
        return not self.constraint

    def fail(self, constraint: str, reason: str) -> None:
        """Mark the candidate infeasible: ``constraint`` failed, for ``reason``."""
        self.constraint, self.reason, self.objective = constraint, reason, math.inf


def _finite(worst: Mapping[str, float]) -> str:
    return '' if worst['finite'] else 'non-finite command or metric'


def _tripped(worst: Mapping[str, float]) -> str:
    return (f'the supervisor tripped in {worst["supervisor_trips"]:.0f} of '
            f'{worst["scenarios"]:.0f} scenarios' if worst['supervisor_trips'] else '')


def _limited(worst: Mapping[str, float]) -> str:
    return (f'{worst["limit_samples"]:.0f} samples saturated or rate-limited (at most '
            f'{MAX_LIMIT_SAMPLES})' if worst['limit_samples'] > MAX_LIMIT_SAMPLES else '')


def _pinned(worst: Mapping[str, float]) -> str:
    return (f'an estimate at its bound on {worst["pinned_fraction"]:.0%} of the samples'
            if worst['pinned_fraction'] > MAX_PINNED_FRACTION else '')


def _ripple(worst: Mapping[str, float]) -> str:
    return (f'oscillates (ripple {worst["ripple_deg"]:.2f} deg, at most {MAX_RIPPLE_DEG:g})'
            if worst['ripple_deg'] > MAX_RIPPLE_DEG else '')


#: The constraints on a candidate's worst cases over the scenarios, in the order they are
#: checked: ``(name, check)``, the check giving why the set fails it ('' when it passes).
#: Before them, the law must build (``'law refused'``). A new condition is one more entry.
CONSTRAINTS: tuple[tuple[str, Callable[[Mapping[str, float]], str]], ...] = (
    ('non-finite', _finite),
    ('supervisor trips', _tripped),
    ('limited samples', _limited),
    ('pinned estimates', _pinned),
    ('ripple', _ripple),
)


def perturbed_plant(plant: PlantParameters, seed: int) -> PlantParameters:
    """Return the plant of one search seed: play, link speed and latency drawn, noise doubled.

    Output play x U(0.7, 1.3) (both arm cases), link natural frequency x U(0.7, 1.3), 0, 1 or
    2 extra samples of measurement latency, measurement noise and sheath jitter x2.
    """
    rng = np.random.default_rng([0x7E5E, int(seed)])
    play = float(rng.uniform(0.7, 1.3))
    speed = float(rng.uniform(0.7, 1.3))
    extra = int(rng.integers(0, 3))
    m = plant.measurement
    return replace(
        plant,
        straight=replace(plant.straight, play_rad=plant.straight.play_rad * play),
        bent=replace(plant.bent, play_rad=plant.bent.play_rad * play),
        link=replace(plant.link, natural_frequency_rad_s=plant.link.natural_frequency_rad_s
                     * speed),
        measurement=replace(m, latency_s=m.latency_s + extra * SEARCH_DT_S,
                            noise_rad=2.0 * m.noise_rad),
        moving=replace(plant.moving, jitter_rad=2.0 * plant.moving.jitter_rad))


def scenarios(plant: PlantParameters, seeds: Sequence[int], perturbed: bool = True
              ) -> list[Scenario]:
    """Return every seed in each arm configuration, on its perturbed plant if ``perturbed``."""
    return [Scenario(arm, int(seed), perturbed_plant(plant, seed) if perturbed else plant)
            for seed in seeds for arm in ARM_CONFIGURATIONS]


class Tuner:
    """Scores candidate gains of one law on a set of scenarios, many candidates per batch.

    Parameters
    ----------
    kind
        ``'pid'``, ``'indirect'`` or ``'l1'``.
    law_params, bypass_params
        The starting file's law section (with the joint's limits) and its ``none`` section
        (:func:`spot_gripper.batch.file_params`); the searched keys replace the law's.
    duration_s
        Simulated seconds of each search run.

    """

    def __init__(self, kind: str, law_params: Mapping[str, Any],
                 bypass_params: Mapping[str, Any], duration_s: float = SEARCH_DURATION_S
                 ) -> None:
        if kind not in SEARCH_SPACES:
            raise ValueError(f'tune searches {tuple(SEARCH_SPACES)}, not {kind!r}')
        self.kind = kind
        self.keys = SEARCH_SPACES[kind]
        self.law_params = dict(law_params)
        self.bypass_params = dict(bypass_params)
        self.duration_s = duration_s
        self.maneuvers = {name: load_maneuver(kind=name, duration_s=duration_s)
                          for name in set(ARM_MANEUVER.values())}
        self.column_samples = 0   # trial-samples run so far (for the time estimates)
        self.seconds = 0.0

    # ------------------------------------------------------------------ candidates
    def gains_at(self, point: Sequence[float]) -> dict[str, Any]:
        """Return the gains at a point of the log-scale search box."""
        return {key.name: key.value(x) for key, x in zip(self.keys, point, strict=True)}

    def point_of(self, gains: Mapping[str, Any]) -> np.ndarray:
        """Return the log-scale point of a set of gains."""
        return np.array([key.log_of(gains[key.name]) for key in self.keys])

    def starting_gains(self) -> dict[str, Any]:
        """Return the searched keys' values in the starting file (the paper's gains)."""
        return {key.name: self.law_params[key.name] for key in self.keys}

    def params(self, gains: Mapping[str, Any]) -> dict[str, Any]:
        """Return the law's full parameters with ``gains``."""
        return {**self.law_params, **gains}

    # ------------------------------------------------------------------ scoring
    def seconds_per_sample(self) -> float:
        """Return the wall time of one trial-sample in the batches so far."""
        return self.seconds / self.column_samples if self.column_samples else 0.0

    def seconds_per_candidate(self, count: int) -> float:
        """Return the expected wall time of scoring one candidate on ``count`` scenarios."""
        return self.seconds_per_sample() * count * (self.duration_s / SEARCH_DT_S + 1)

    def evaluate(self, candidates: Sequence[Mapping[str, Any]],
                 cases: Sequence[Scenario]) -> list[Evaluation]:
        """Score every candidate on every scenario (one batch); return their evaluations."""
        results = [Evaluation(dict(gains)) for gains in candidates]
        runnable = []
        for result in results:
            try:
                make_controller(self.kind, self.params(result.gains), f'tune.{self.kind}')
            except (ConfigError, ValueError) as error:
                result.fail('law refused', f'law refused: {error}')
                continue
            runnable.append(result)
        if not runnable:
            return results
        trials = [Trial(self.kind, self.params(result.gains), case.arm, case.seed, case.plant,
                        self.maneuvers[ARM_MANEUVER[case.arm]], bypass=self.bypass_params)
                  for result in runnable for case in cases]
        metrics: dict[str, np.ndarray] = {}
        counters: dict[str, np.ndarray] = {}
        law_samples = 0
        started = time.perf_counter()
        # in slices of bounded memory, each reduced to its metrics before the next runs
        for first, batch in run_batches(trials, self.duration_s, record=False):
            self.column_samples += len(batch.trials) * batch.t.size
            start = trials[0].maneuver.start_s
            law_samples = int(np.sum(batch.t >= start))
            for maneuver in self.maneuvers.values():
                rows = [i for i, trial in enumerate(batch.trials) if trial.maneuver is maneuver]
                if not rows:
                    continue
                found = batch_error_metrics(batch.t, batch.reference[rows],
                                            batch.measured[rows], start + SETTLE_S,
                                            batch.t[-1], maneuver.transient_window())
                for key, values in found.items():
                    metrics.setdefault(key, np.full(len(trials), np.nan))[
                        np.asarray(rows) + first] = values
            for key, values in batch.counters.items():
                counters.setdefault(key, np.zeros(len(trials), dtype=np.int64))[
                    first:first + len(values)] = values
        self.seconds += time.perf_counter() - started
        count = len(cases)
        limits = counters['saturated'] + counters['rate_limited']
        for index, result in enumerate(runnable):
            cells = slice(index * count, (index + 1) * count)
            self._score(result, {k: v[cells] for k, v in metrics.items()}, limits[cells],
                        counters['invalid_output'][cells],
                        counters['pinned'][cells] / max(1, law_samples),
                        [case.arm for case in cases],
                        counters['supervisor_trips'][cells])
        return results

    @staticmethod
    def _score(result: Evaluation, metrics: Mapping[str, np.ndarray], limits: np.ndarray,
               invalid: np.ndarray, pinned: np.ndarray, arms: Sequence[str],
               trips: np.ndarray) -> None:
        lag = np.abs(metrics['phase_lag_s'])
        error = metrics['max_abs_error_deg']
        each_arm = [float(np.max(error[[a == arm for a in arms]]))
                    for arm in dict.fromkeys(arms)]
        worst = {
            'max_abs_error_deg': float(np.max(error)),
            'arm_max_abs_error_deg': float(np.mean(each_arm)),
            'phase_lag_s': float(np.max(lag)),
            'rms_error_deg': float(np.max(metrics['rms_error_deg'])),
            'ripple_deg': float(np.max(metrics['ripple_deg'])),
            'limit_samples': int(np.max(limits)),
            'pinned_fraction': float(np.max(pinned)),
            'supervisor_trips': int(np.count_nonzero(trips)),
            'scenarios': len(trips),
        }
        values = [metrics[k] for k in ('max_abs_error_deg', 'phase_lag_s', 'rms_error_deg',
                                       'ripple_deg')]
        worst['finite'] = float(not np.any(invalid > 0)
                                and all(np.all(np.isfinite(v)) for v in values))
        result.worst = worst
        for name, check in CONSTRAINTS:
            why = check(worst)
            if why:
                result.fail(name, why)
                return
        result.objective = (worst['arm_max_abs_error_deg'] + LAG_WEIGHT * worst['phase_lag_s']
                            + worst['rms_error_deg'])

    # ------------------------------------------------------------------ search
    def neighbours(self, gains: Mapping[str, Any]) -> list[dict[str, Any]]:
        """Return the sets with one key x0.8 or x1.2 (the neighbourhood check).

        Each stays within the key's searched range: a set at a bound is checked on its inner
        side only (a neighbour outside the box may not build, e.g. an L1 ``input_gain_max``
        below ``input_gain_initial``, and says nothing of the set).
        """
        out = []
        for key in self.keys:
            value = gains[key.name]
            for factor in (0.8, 1.2):
                scaled = key.value(key.log_of(value) + math.log(factor))
                if scaled != value:
                    out.append({**gains, key.name: scaled})
        return out

    def on_a_cliff(self, evaluation: Evaluation, neighbours: Sequence[Evaluation]) -> str:
        """Return why a set sits on a cliff (an empty string if it does not)."""
        for neighbour in neighbours:
            changed = next((k for k in neighbour.gains
                            if neighbour.gains[k] != evaluation.gains[k]), '?')
            if not neighbour.feasible:
                return f'{changed} +-20 %: {neighbour.reason}'
            if neighbour.objective > CLIFF_FACTOR * evaluation.objective:
                return (f'{changed} +-20 %: objective {neighbour.objective:.2f} against '
                        f'{evaluation.objective:.2f}')
        return ''


def gains_text(gains: Mapping[str, Any]) -> str:
    """Return ``key=value, ...`` for a set of gains (a list key shown by its first value)."""
    def one(value: Any) -> str:
        return f'{value[0] if isinstance(value, list) else value:.4g}'
    return ', '.join(f'{k}={one(v)}' for k, v in gains.items())


# ---------------------------------------------------------------------- validation
def validate(kind: str, sets: Mapping[str, Mapping[str, Any]], bypass: Mapping[str, Any],
             plant: PlantParameters, seeds: Sequence[int], duration_s: float | None = None
             ) -> dict[str, dict[str, dict[str, Any]]]:
    """Run each named parameter set on the full maneuvers, nominal plant, unseen seeds.

    Returns ``{set name: {arm: trials_summary}}`` (per-trial mean and std of every metric,
    and the metrics of the trials' mean trajectory: the paper's reading).
    """
    overrides: dict[str, Any] = {} if duration_s is None else {'duration_s': float(duration_s)}
    maneuvers: dict[str, Maneuver] = {name: load_maneuver(kind=name, **overrides)
                                      for name in set(ARM_MANEUVER.values())}
    duration = {m.duration_s for m in maneuvers.values()}.pop()
    trials = [Trial(kind, dict(params), arm, int(seed), plant, maneuvers[ARM_MANEUVER[arm]],
                    bypass=dict(bypass), label=(name, arm))
              for name, params in sets.items() for arm in ARM_CONFIGURATIONS
              for seed in seeds]
    groups: dict[Any, _Group] = {trial.label: _Group() for trial in trials}
    # in slices of bounded memory: each run reduced to what its group's summary needs
    for _, batch in run_batches(trials, duration):
        runs = simulation_results(batch)
        limits = batch.counters['saturated'] + batch.counters['rate_limited']
        for maneuver in maneuvers.values():
            rows = [i for i, trial in enumerate(batch.trials) if trial.maneuver is maneuver]
            if not rows:
                continue
            m = runs[rows[0]]
            if m.transient is None:  # simulation_results gives every run its window
                raise ValueError(f'{maneuver.kind}: the run has no transient window')
            ripple = batch_error_metrics(batch.t, batch.reference[rows], batch.measured[rows],
                                         m.start_s + m.settle_s, float(batch.t[-1]),
                                         m.transient)['ripple_deg']
            for row, value in zip(rows, ripple, strict=True):
                groups[batch.trials[row].label].add(runs[row], int(limits[row]), float(value))
    out: dict[str, dict[str, dict[str, Any]]] = {}
    for (name, arm), group in groups.items():
        out.setdefault(name, {})[arm] = group.summary()
    return out


class _Group:
    """The validation runs of one parameter set in one arm, reduced as they come."""

    def __init__(self) -> None:
        self.trials = TrialsSummary()
        self.limit_samples = 0
        self.worst_max_abs_error_deg = -math.inf
        self.worst_ripple_deg = -math.inf

    def add(self, run: SimulationResult, limit_samples: int, ripple_deg: float) -> None:
        """Add one run, its saturated or rate-limited samples and its ripple (NaN stays)."""
        self.trials.add(run)
        self.limit_samples = max(self.limit_samples, limit_samples)
        self.worst_max_abs_error_deg = float(np.maximum(self.worst_max_abs_error_deg,
                                                        run.metrics['max_abs_error_deg']))
        self.worst_ripple_deg = float(np.maximum(self.worst_ripple_deg, ripple_deg))

    def summary(self) -> dict[str, Any]:
        """Return the trials' summary with the worst cases."""
        return {**self.trials.summary(), 'limit_samples': self.limit_samples,
                'worst_max_abs_error_deg': self.worst_max_abs_error_deg,
                'worst_ripple_deg': self.worst_ripple_deg}
