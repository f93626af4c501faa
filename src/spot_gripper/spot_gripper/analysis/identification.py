"""Identifying the plant from recorded runs: Bouc-Wen with the play, the link and the latency.

A recorded run (a bag: the command in force and the measured joint angle) of a static arm is
explained by the simulated plant's model of that arm (:mod:`spot_gripper.analysis.plant_model`:
servo, Eqs. 1-3, output play, link, measurement latency), and a fit finds the values that
reproduce every run at once, by bounded nonlinear least squares on the measured angle
(:func:`scipy.optimize.least_squares`, from several starting points):

===========================  ==================================  ====================
fitted                       what                                shared by
===========================  ==================================  ====================
``alpha1, alpha2, A, nu``    Bouc-Wen shape (Eqs. 1-3)           the runs of one arm
``play`` (``play_deg``)      the output dead band's total width  the runs of one arm
``natural_frequency_rad_s``  the link's second-order response    every run
``damping_ratio``            (the same)                          every run
``latency_s``                capture to measurement              every run
zero offset                  the joint's zero in that run        one run
===========================  ==================================  ====================

The play is fitted with the Bouc-Wen terms, so the dead band is not counted twice: a fit of
Eqs. 1-3 alone folds the play into ``nu`` and ``delta`` (loop width ``2 |A| / nu`` equal to the
whole dead band), and a plant file that kept the play as well was too slow uncontrolled.

Not fitted, and why:

- ``delta``: along a run ``zeta - delta / nu`` follows Eq. 3 without ``delta``, so ``delta``
  only adds ``delta / nu`` to the output, exactly as a zero offset does; the runs cannot
  separate the two. It stays as the plant file gives it and each run's offset absorbs it.
- the moment arm (in Eq. 3 it scales with ``nu``), the servo (time constant and rate limit:
  the servo's own), the spring's widening of the play, the noise, the trial variation, and
  the moving arm's terms: they stay as the plant file gives them.

Each value comes with its standard deviation, ``sqrt(diag(s^2 (J^T J)^-1))`` at the optimum
(``s`` the residual's RMS; a lower bound when the residual is not white), and a pair of
values whose estimates are correlated beyond :data:`SEPARATION_LIMIT`, one of them known to
worse than :data:`SEPARATION_SPREAD` of its size, is named (:func:`not_separated`): the data
cannot separate them. On the hold maneuver of one 500 s run per static arm (the first day's
recording), simulated robots perturbed by 20-50 % give the Bouc-Wen values, the play and
the link back within about 3 % and the latency within 2 ms (``bench/identified_tuning.py``);
a short run (half a cycle) does not, and says so.
"""

from collections.abc import Sequence
from dataclasses import dataclass, field, replace
import math
from typing import Any

import numpy as np

from spot_gripper.analysis.plant_model import STATIC_ARMS, RecordedRun, RunModel
from spot_gripper.plant_parameters import PlantParameters

#: Estimates correlated beyond this (in absolute value), one of them known to worse than
#: :data:`SEPARATION_SPREAD` of its size, are named as not separated.
SEPARATION_LIMIT = 0.95
SEPARATION_SPREAD = 0.05
#: Tendon displacement per joint-equivalent radian (mm/rad) assumed unless stated.
DEFAULT_MOMENT_ARM_MM = 10.0
#: The fewest scored samples a run needs, and the least command travel (rad).
MIN_SAMPLES = 50
MIN_TRAVEL_RAD = math.radians(2.0)


class IdentificationError(ValueError):
    """The data cannot support a fit (too short, not finite, no input motion)."""


@dataclass(frozen=True)
class Parameter:
    """One fitted value: where it lives, its bounds, and how it is stepped.

    ``name``: ``'<arm>.<key>'``, ``'link.<key>'``, ``'measurement.latency_s'`` or
    ``'offset <run>'``; ``stage``: the model stage it enters (``allowed``, ``rest``,
    ``measured``); ``runs``: the runs it affects; fitted on a log scale when ``log``.
    """

    name: str
    stage: str
    runs: tuple[int, ...]
    low: float
    high: float
    log: bool = False
    unit: str = ''
    shown_scale: float = 1.0   # the printed value is value x this (rad -> deg)
    size: float = 0.0          # the least size a spread is compared with (0: the value's)


@dataclass
class PlantFit:
    """What a fit found, and how well it explains the runs.

    ``plant``: the source plant with the fitted values; ``values`` / ``std``: each fitted
    value and its standard deviation (the parameter's own unit, rad and s); ``offsets_rad``
    per run; ``rms_rad`` / ``max_rad``: each run's residual; ``correlated``: pairs of values
    the data could not separate, with their correlation.
    """

    plant: PlantParameters
    parameters: list[Parameter]
    values: dict[str, float]
    std: dict[str, float]
    runs: list[RecordedRun]
    offsets_rad: list[float]
    rms_rad: list[float]
    max_rad: list[float]
    correlated: list[tuple[str, str, float]] = field(default_factory=list)
    arms: tuple[str, ...] = ()
    starts: int = 1
    success: bool = True

    @property
    def rms_residual_rad(self) -> float:
        """Return the residual's RMS over every run's scored samples, rad."""
        counts = [int(np.sum(run.scored)) for run in self.runs]
        total = sum(c * r * r for c, r in zip(counts, self.rms_rad, strict=True))
        return math.sqrt(total / max(1, sum(counts)))

    def fitted_measurement(self, index: int) -> np.ndarray:
        """Return the model's measured angle of run ``index`` with the fitted values (rad)."""
        run = self.runs[index]
        return _simulate(RunModel(run, self.plant), self.plant, run.arm,
                         self.offsets_rad[index])


def _simulate(model: RunModel, plant: PlantParameters, arm: str, offset_rad: float
              ) -> np.ndarray:
    case = getattr(plant, arm)
    allowed = model.allowed(case.cstm, offset_rad)
    rest = model.rest(allowed, case.play_rad)
    return model.measured(rest, plant.link, plant.measurement.latency_s)


def parameters_for(runs: Sequence[RecordedRun]) -> list[Parameter]:
    """Return the values a fit of ``runs`` fits (see the module's table)."""
    everyone = tuple(range(len(runs)))
    out = [Parameter('link.natural_frequency_rad_s', 'measured', everyone, 0.5, 200.0, True,
                     'rad/s'),
           Parameter('link.damping_ratio', 'measured', everyone, 0.05, 5.0, True),
           Parameter('measurement.latency_s', 'measured', everyone, 0.0, 0.5, unit='s',
                     size=0.01)]
    for arm in STATIC_ARMS:
        mine = tuple(i for i, run in enumerate(runs) if run.arm == arm)
        if not mine:
            continue
        out += [Parameter(f'{arm}.alpha1', 'allowed', mine, 0.2, 3.0),
                Parameter(f'{arm}.alpha2', 'allowed', mine, 0.2, 3.0),
                Parameter(f'{arm}.A', 'allowed', mine, -5.0, 5.0, size=0.1),
                Parameter(f'{arm}.nu', 'allowed', mine, 0.05, 100.0, True, 'per mm'),
                Parameter(f'{arm}.play', 'rest', mine, 0.0, math.radians(30.0),
                          unit='deg', shown_scale=math.degrees(1.0))]
    out += [Parameter(f'offset {run.name}', 'allowed', (i,), -0.5, 0.5, unit='deg',
                      shown_scale=math.degrees(1.0), size=math.radians(0.5))
            for i, run in enumerate(runs)]
    return out


def not_separated(fit: PlantFit) -> list[tuple[str, str, float]]:
    """Return the pairs of values the data could not separate, with their correlation.

    A pair is named when its estimates are correlated beyond :data:`SEPARATION_LIMIT` and one
    of them is known to worse than :data:`SEPARATION_SPREAD` of its size: a strong
    correlation alone (the dead band's width, seen as ``nu`` and the play together, say) is
    harmless while both values are still pinned down.
    """
    spread = {}
    for p in fit.parameters:
        size = max(abs(fit.values[p.name]), p.size)
        spread[p.name] = fit.std[p.name] / size if size > 0.0 else math.inf
    return [(a, b, rho) for a, b, rho in fit.correlated
            if max(spread[a], spread[b]) > SEPARATION_SPREAD]


def value_of(plant: PlantParameters, name: str) -> float:
    """Return the plant's value of a fitted parameter (``play`` in rad)."""
    section, key = name.split('.', 1)
    if section in STATIC_ARMS:
        case = getattr(plant, section)
        return case.play_rad if key == 'play' else float(getattr(case.cstm, key))
    return float(getattr(getattr(plant, section), key))


def with_values(plant: PlantParameters, values: dict[str, float]) -> PlantParameters:
    """Return ``plant`` with fitted values (``'<section>.<key>'``; offsets ignored) in place."""
    link = {k.split('.', 1)[1]: v for k, v in values.items() if k.startswith('link.')}
    measurement = {k.split('.', 1)[1]: v for k, v in values.items()
                   if k.startswith('measurement.')}
    changes: dict[str, Any] = {}
    if link:
        changes['link'] = replace(plant.link, **link)
    if measurement:
        changes['measurement'] = replace(plant.measurement, **measurement)
    for arm in STATIC_ARMS:
        mine = {k.split('.', 1)[1]: v for k, v in values.items() if k.startswith(f'{arm}.')}
        if not mine:
            continue
        case = getattr(plant, arm)
        play = mine.pop('play', case.play_rad)
        changes[arm] = replace(case, cstm=replace(case.cstm, **mine), play_rad=play)
    return replace(plant, **changes)


class _Problem:
    """The least-squares problem: residuals and their Jacobian, redoing only what changes."""

    def __init__(self, runs: Sequence[RecordedRun], plant: PlantParameters,
                 parameters: Sequence[Parameter]) -> None:
        self.runs = list(runs)
        self.plant = plant
        self.parameters = list(parameters)
        self.models = [RunModel(run, plant) for run in runs]
        self.targets = [run.measured[run.scored] for run in runs]
        self.offset_index = {i: j for j, p in enumerate(self.parameters)
                             if p.name.startswith('offset ') for i in p.runs}
        self._cached: tuple[bytes, list[dict[str, np.ndarray]]] | None = None

    # ------------------------------------------------------------------ coordinates
    def to_z(self, values: Sequence[float]) -> np.ndarray:
        """Return the optimiser's coordinates of natural values (log where the value is)."""
        return np.array([math.log(v) if p.log else v
                         for p, v in zip(self.parameters, values, strict=True)])

    def natural(self, z: np.ndarray) -> list[float]:
        """Return the natural values at the optimiser's coordinates."""
        return [math.exp(x) if p.log else float(x)
                for p, x in zip(self.parameters, z.tolist(), strict=True)]

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Return the optimiser's bounds."""
        low = [math.log(p.low) if p.log else p.low for p in self.parameters]
        high = [math.log(p.high) if p.log else p.high for p in self.parameters]
        return np.array(low), np.array(high)

    def state(self, values: Sequence[float]) -> tuple[PlantParameters, list[float]]:
        """Return the plant and the runs' offsets at natural values."""
        named = {p.name: v for p, v in zip(self.parameters, values, strict=True)}
        offsets = [named[f'offset {run.name}'] for run in self.runs]
        return with_values(self.plant, {k: v for k, v in named.items()
                                        if not k.startswith('offset ')}), offsets

    # ------------------------------------------------------------------ residuals
    def _stages(self, index: int, plant: PlantParameters, offset: float,
                cached: dict[str, np.ndarray] | None = None, stage: str = 'allowed'
                ) -> dict[str, np.ndarray]:
        model, arm = self.models[index], self.runs[index].arm
        case = getattr(plant, arm)
        out = dict(cached or {})
        if stage == 'allowed' or 'allowed' not in out:
            out['allowed'] = model.allowed(case.cstm, offset)
            stage = 'rest'
        if stage == 'rest' or 'rest' not in out:
            out['rest'] = model.rest(out['allowed'], case.play_rad)
        out['measured'] = model.measured(out['rest'], plant.link,
                                         plant.measurement.latency_s)
        return out

    def _all(self, z: np.ndarray) -> list[dict[str, np.ndarray]]:
        key = z.tobytes()
        if self._cached is None or self._cached[0] != key:
            plant, offsets = self.state(self.natural(z))
            self._cached = (key, [self._stages(i, plant, offsets[i])
                                  for i in range(len(self.runs))])
        return self._cached[1]

    def _residual_of(self, index: int, stages: dict[str, np.ndarray]) -> np.ndarray:
        return stages['measured'][self.runs[index].scored] - self.targets[index]

    def residuals(self, z: np.ndarray) -> np.ndarray:
        """Return model - measurement on every run's scored samples (rad)."""
        stages = self._all(z)
        return np.concatenate([self._residual_of(i, s) for i, s in enumerate(stages)])

    def jacobian(self, z: np.ndarray) -> np.ndarray:
        """Return the residuals' forward-difference Jacobian, each column redoing its stage."""
        stages = self._all(z)
        base = [self._residual_of(i, s) for i, s in enumerate(stages)]
        edges = np.cumsum([0] + [len(b) for b in base])
        low, high = self.bounds()
        out = np.zeros((int(edges[-1]), len(z)))
        for j, parameter in enumerate(self.parameters):
            step = 1e-6 * (1.0 if parameter.log else max(1e-2, abs(float(z[j]))))
            if z[j] + step > high[j]:
                step = -step
            moved = z.copy()
            moved[j] += step
            plant, offsets = self.state(self.natural(moved))
            for i in parameter.runs:
                changed = self._stages(i, plant, offsets[i], stages[i], parameter.stage)
                out[edges[i]:edges[i + 1], j] = (self._residual_of(i, changed) - base[i]) / step
        return out


def fit_plant(runs: Sequence[RecordedRun], plant: PlantParameters, starts: int = 3,
              seed: int = 0) -> PlantFit:
    """Fit the plant's values of the runs' arms (see the module's table) to every run at once.

    ``plant``: the source of every value not fitted and the first starting point; ``starts``
    starting points in all (the others drawn within x0.5-x2 of it, deterministic under
    ``seed``); the best one wins.
    """
    from scipy.optimize import least_squares  # here, so that importing this module is cheap

    if not runs:
        raise IdentificationError('no run to identify from')
    for run in runs:
        check_run(run)
    names = [run.name for run in runs]
    if len(set(names)) != len(names):
        raise IdentificationError('two runs have the same name')
    parameters = parameters_for(runs)
    problem = _Problem(runs, plant, parameters)
    low, high = problem.bounds()
    rng = np.random.default_rng(seed)
    best = None
    tried = 0
    for start in range(max(1, starts)):
        values = [_start_value(plant, p, problem, i) for i, p in enumerate(parameters)]
        z0 = problem.to_z(values)
        if start:
            spread = rng.uniform(-math.log(2.0), math.log(2.0), len(z0))
            z0 = np.where([p.log for p in parameters], z0 + spread,
                          np.where([p.name.endswith('play') for p in parameters],
                                   z0 * np.exp(spread), z0))
        z0 = np.clip(z0, low + 1e-9 * (high - low), high - 1e-9 * (high - low))
        solution = least_squares(problem.residuals, z0, jac=problem.jacobian,
                                 bounds=(low, high), x_scale='jac', xtol=1e-8, ftol=1e-10,
                                 gtol=1e-8, max_nfev=200)
        tried += 1
        if best is None or solution.cost < best.cost:
            best = solution
    assert best is not None
    return _result(problem, best, tried)


def _start_value(plant: PlantParameters, parameter: Parameter, problem: _Problem,
                 index: int) -> float:
    if not parameter.name.startswith('offset '):
        return value_of(plant, parameter.name)
    # the offset that centres the source plant's model on the run's samples
    run_index = parameter.runs[0]
    model, run = problem.models[run_index], problem.runs[run_index]
    fitted = _simulate(model, plant, run.arm, 0.0)[run.scored]
    return float(np.clip(np.median(run.measured[run.scored] - fitted), parameter.low,
                         parameter.high))


def _result(problem: _Problem, solution, starts: int) -> PlantFit:
    values = problem.natural(solution.x)
    plant, offsets = problem.state(values)
    stages = problem._all(solution.x)
    residuals = [problem._residual_of(i, s) for i, s in enumerate(stages)]
    jacobian = problem.jacobian(solution.x)
    dof = max(1, jacobian.shape[0] - jacobian.shape[1])
    variance = float(np.sum(np.concatenate(residuals) ** 2)) / dof
    covariance = variance * np.linalg.pinv(jacobian.T @ jacobian)
    deviation = np.sqrt(np.maximum(np.diag(covariance), 0.0))
    parameters = problem.parameters
    std = {}
    for p, value, sd in zip(parameters, values, deviation.tolist(), strict=True):
        std[p.name] = abs(value) * sd if p.log else sd
    correlated = []
    for i in range(len(parameters)):
        for j in range(i + 1, len(parameters)):
            scale = deviation[i] * deviation[j]
            if scale > 0.0:
                rho = float(covariance[i, j] / scale)
                if abs(rho) > SEPARATION_LIMIT:
                    correlated.append((parameters[i].name, parameters[j].name, rho))
    return PlantFit(
        plant=plant, parameters=parameters,
        values={p.name: v for p, v in zip(parameters, values, strict=True)}, std=std,
        runs=problem.runs, offsets_rad=offsets,
        rms_rad=[float(np.sqrt(np.mean(r ** 2))) for r in residuals],
        max_rad=[float(np.max(np.abs(r))) for r in residuals], correlated=correlated,
        arms=tuple(a for a in STATIC_ARMS if any(r.arm == a for r in problem.runs)),
        starts=starts, success=bool(solution.success))


def check_run(run: RecordedRun) -> None:
    """Raise :class:`IdentificationError` unless ``run`` can support a fit."""
    if run.arm not in STATIC_ARMS:
        raise IdentificationError(f'{run.name}: the {run.arm} arm is not identified (only '
                                  f'{" and ".join(STATIC_ARMS)}: the moving arm interpolates '
                                  'between them)')
    count = int(np.sum(run.scored))
    if count < MIN_SAMPLES:
        raise IdentificationError(f'{run.name}: only {count} usable samples; need at least '
                                  f'{MIN_SAMPLES}')
    if not np.ptp(run.command) >= MIN_TRAVEL_RAD:
        raise IdentificationError(f'{run.name}: the command hardly moves (less than '
                                  f'{math.degrees(MIN_TRAVEL_RAD):g} deg): nothing to identify')


def recorded_run(name: str, arm: str, t: np.ndarray, command: np.ndarray,
                 measured: np.ndarray, start_s: float = -math.inf, end_s: float = math.inf
                 ) -> RecordedRun:
    """Return a run's samples on a uniform grid (the median sample period).

    ``t`` (s), ``command`` (the command in force at each sample, rad; NaN before the first)
    and ``measured`` (rad, NaN where lost) per sample; samples between ``start_s`` and
    ``end_s`` are scored. A sample missing from the grid is not scored and the command in
    force holds over it; before the first command, the command is the first one.
    """
    t = np.asarray(t, dtype=np.float64)
    command = np.asarray(command, dtype=np.float64)
    measured = np.asarray(measured, dtype=np.float64)
    keep = np.isfinite(t)
    t, command, measured = t[keep], command[keep], measured[keep]
    if len(t) < MIN_SAMPLES:
        raise IdentificationError(f'{name}: only {len(t)} samples; need at least {MIN_SAMPLES}')
    order = np.argsort(t, kind='stable')
    t, command, measured = t[order], command[order], measured[order]
    steps = np.diff(t)
    dt = float(np.median(steps[steps > 0.0])) if np.any(steps > 0.0) else 0.0
    if not dt > 0.0:
        raise IdentificationError(f'{name}: the sample times do not advance')
    index = np.rint((t - t[0]) / dt).astype(np.int64)
    size = int(index[-1]) + 1
    if size > 4 * len(t):
        raise IdentificationError(f'{name}: the samples are too irregular for a grid of '
                                  f'{dt * 1e3:.1f} ms')
    grid_measured = np.full(size, np.nan)
    grid_measured[index] = measured
    grid_command = np.full(size, np.nan)
    grid_command[index] = command
    finite = np.flatnonzero(np.isfinite(grid_command))
    if not finite.size:
        raise IdentificationError(f'{name}: no command recorded')
    # hold each command over the samples that follow it; the first one before it
    held = np.maximum.accumulate(np.where(np.isfinite(grid_command), np.arange(size), -1))
    grid_command = grid_command[np.where(held >= 0, held, finite[0])]
    times = t[0] + np.arange(size) * dt
    scored = np.isfinite(grid_measured) & (times >= start_s) & (times <= end_s)
    moved = np.flatnonzero(np.abs(grid_command - grid_command[0]) > 1e-9)
    still = np.isfinite(grid_measured[:moved[0] if moved.size else size])
    first = grid_measured[:moved[0] if moved.size else size][still]
    if not first.size:
        first = grid_measured[np.isfinite(grid_measured)][:1]
    return RecordedRun(name=name, arm=arm, dt=dt, command=grid_command,
                       measured=grid_measured, scored=scored,
                       initial_rad=float(np.median(first[:int(round(5.0 / dt))])))
