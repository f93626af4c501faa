"""The search of ``spot-gripper tune``: candidate gains in rounds, then the neighbourhood check.

The candidates are scored by :class:`spot_gripper.tuning.Tuner` (the objective, the
constraints and the scenarios are :mod:`spot_gripper.tuning`'s): the starting gains and a
Sobol sample of the box, ``rounds`` rounds of random steps around the best sets, then a
polish (:func:`polish`, one key at a time) and the neighbourhood check. The number of rounds
fixes the sets scored, so the same arguments give the same gains on any machine; a wall-time
budget only caps it, and a search it cuts short says so (:attr:`SearchResult.capped`).
"""

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
import math
import time

import numpy as np

from spot_gripper.tuning import (
    CLIFF_GROUP,
    CLIFF_PASSES,
    DISTINCT,
    Evaluation,
    Scenario,
    Tuner,
    gains_text,
)


@dataclass
class SearchResult:
    """What a search found: the chosen set (None: no set passed), the evaluations, the rounds.

    ``capped``: the wall-time cap stopped the rounds before ``rounds_asked``.
    """

    best: Evaluation | None
    start: Evaluation
    rounds: int
    evaluated: int
    rejected_on_cliff: list[tuple[Evaluation, str]]
    rounds_asked: int = 0
    capped: bool = False
    evaluations: list[Evaluation] = field(default_factory=list)


#: Refinement rounds of a search unless told otherwise (16 sets a round).
DEFAULT_ROUNDS = 40


def search(tuner: Tuner, cases: Sequence[Scenario], rounds: int = DEFAULT_ROUNDS, *,
           budget_s: float | None = None, search_seed: int = 0, per_batch: int = 16,
           reserve_samples: float = 0.0,
           progress: Callable[[str], None] = lambda line: None) -> SearchResult:
    """Search the law's gains; return the best feasible set that is not on a cliff.

    ``rounds`` refinement rounds run, whatever the machine's speed, so that the same
    arguments give the same sets. ``budget_s``, if given, is a cap on the wall time: no
    round starts that would leave too little of it for the neighbourhood checks and for
    ``reserve_samples`` trial-samples more (the validation), and the result says so. The
    neighbourhood check takes the best sets ``CLIFF_GROUP`` at a time, each at least
    ``DISTINCT`` (a share of the box, per key) from every set checked before, for at most
    ``CLIFF_PASSES`` passes. ``best`` is None when no set passes.
    """
    from scipy.stats import qmc

    started = time.perf_counter()
    rng = np.random.default_rng(search_seed)
    dims = len(tuner.keys)
    low = np.array([math.log(k.low) for k in tuner.keys])
    high = np.array([math.log(k.high) for k in tuner.keys])

    def left() -> float:
        # kept back: the neighbourhood checks (as many as the first needs usually), and the
        # validation (smaller batches cost more per sample than the search's)
        if budget_s is None:
            return math.inf
        neighbourhood = (3 * CLIFF_GROUP * 2 * dims
                         * tuner.seconds_per_candidate(len(cases)))
        validation = 2.0 * tuner.seconds_per_sample() * reserve_samples
        return budget_s - neighbourhood - validation - (time.perf_counter() - started)

    start = tuner.evaluate([tuner.starting_gains()], cases)[0]
    sobol = qmc.Sobol(dims, scramble=True, seed=rng).random(per_batch * 2)
    first = [tuner.gains_at(low + u * (high - low)) for u in sobol]
    evaluated = [start]
    for chunk in range(0, len(first), per_batch):
        evaluated += tuner.evaluate(first[chunk:chunk + per_batch], cases)
    done_rounds = 0
    capped = False
    spread = 0.35 * (high - low)
    while True:
        ranked = sorted((e for e in evaluated if e.feasible), key=lambda e: e.objective)
        best = ranked[0] if ranked else start
        remaining = left()
        progress(f'round {done_rounds} of {rounds}: {len(evaluated)} sets scored, '
                 f'{sum(e.feasible for e in evaluated)} feasible, best objective '
                 f'{best.objective:.3f} ({gains_text(best.gains)})'
                 + (f'; {max(0.0, remaining):.0f} s of --budget-s left'
                    if budget_s is not None else ''))
        if done_rounds >= rounds:
            break
        if not remaining > tuner.seconds_per_candidate(len(cases)) * per_batch * 1.3:
            capped = True
            progress(f'stopped by --budget-s {budget_s:g} after {done_rounds} of {rounds} '
                     'rounds')
            break
        parents = ranked[:4] or [start]
        batch = []
        for index in range(per_batch):
            parent = tuner.point_of(parents[index % len(parents)].gains)
            step = rng.standard_normal(dims) * spread * (0.5 + rng.random())
            batch.append(tuner.gains_at(np.clip(parent + step, low, high)))
        evaluated += tuner.evaluate(batch, cases)
        spread = np.maximum(spread * 0.75, 0.03 * (high - low))
        done_rounds += 1
    if not capped:
        def fits(count: int) -> bool:
            return left() > tuner.seconds_per_candidate(len(cases)) * count * 1.3
        polished = polish(tuner, cases, evaluated, progress, fits)
        evaluated += polished.scored
        if polished.stopped:
            capped = True
            progress(f'polish stopped by --budget-s {budget_s:g}')
    ranked = sorted((e for e in evaluated if e.feasible), key=lambda e: e.objective)
    rejected = []
    chosen = None
    tried: list[np.ndarray] = []
    for _ in range(CLIFF_PASSES):
        # the best sets not close to one already checked, a few at once in one batch
        group = []
        for candidate in ranked:
            point = (tuner.point_of(candidate.gains) - low) / (high - low)
            if all(np.max(np.abs(point - other)) > DISTINCT for other in tried):
                group.append(candidate)
                tried.append(point)
            if len(group) == CLIFF_GROUP:
                break
        if not group:
            break
        neighbours = [tuner.neighbours(c.gains) for c in group]
        scored = tuner.evaluate([n for each in neighbours for n in each], cases)
        first_of = np.cumsum([0] + [len(each) for each in neighbours])
        for index, candidate in enumerate(group):  # in the objective's order
            cliff = tuner.on_a_cliff(candidate, scored[first_of[index]:first_of[index + 1]])
            if not cliff:
                chosen = candidate
                break
            rejected.append((candidate, cliff))
            progress(f'rejected on a cliff: {gains_text(candidate.gains)}: {cliff}')
        if chosen is not None:
            break
    return SearchResult(best=chosen, start=start, rounds=done_rounds,
                        evaluated=len(evaluated), rejected_on_cliff=rejected,
                        rounds_asked=rounds, capped=capped, evaluations=evaluated)


#: The polish after the rounds: each key of the best set x(1 +- step), the steps in turn,
#: at most POLISH_BATCHES batches of those 2 x keys sets.
POLISH_STEPS = (0.1, 0.03)
POLISH_BATCHES = 6


@dataclass
class Polished:
    """What :func:`polish` scored, and whether the wall-time cap stopped it."""

    scored: list[Evaluation]
    stopped: bool = False


def polish(tuner: Tuner, cases: Sequence[Scenario], evaluated: Sequence[Evaluation],
           progress: Callable[[str], None] = lambda line: None,
           fits: Callable[[int], bool] = lambda count: True) -> Polished:
    """Return the sets a local search from the best feasible set scored (a coordinate search).

    The random rounds leave the best set where the last round's steps happened to land;
    moving one key at a time while the objective falls takes it to the bottom of its valley,
    so that two searches on nearly the same plant end near the same set. ``fits(n)``: whether
    the wall-time cap leaves room for a batch of ``n`` sets (if not, the polish stops there).
    """
    ranked = sorted((e for e in evaluated if e.feasible), key=lambda e: e.objective)
    if not ranked:
        return Polished([])
    best = ranked[0]
    seen = {tuple(map(str, e.gains.values())) for e in evaluated}
    scored: list[Evaluation] = []
    for step in POLISH_STEPS:
        while len(scored) < POLISH_BATCHES * 2 * len(tuner.keys):
            candidates = []
            for key in tuner.keys:
                for factor in (1.0 + step, 1.0 - step):
                    moved = {**best.gains,
                             key.name: key.value(key.log_of(best.gains[key.name])
                                                 + math.log(factor))}
                    if tuple(map(str, moved.values())) not in seen:
                        seen.add(tuple(map(str, moved.values())))
                        candidates.append(moved)
            if not candidates:
                break
            if not fits(len(candidates)):
                return Polished(scored, stopped=True)
            found = tuner.evaluate(candidates, cases)
            scored += found
            better = min((e for e in found if e.feasible), key=lambda e: e.objective,
                         default=None)
            if better is None or not better.objective < best.objective:
                break
            best = better
            progress(f'polish x(1 +- {step:g}): best objective {best.objective:.3f} '
                     f'({gains_text(best.gains)})')
    return Polished(scored)


def failure_summary(found: SearchResult) -> str:
    """Return why no set passed: how many failed each constraint, and the cliffs."""
    counts: dict[str, int] = {}
    for evaluation in found.evaluations:
        if not evaluation.feasible:
            counts[evaluation.constraint] = counts.get(evaluation.constraint, 0) + 1
    failed = sum(counts.values())
    text = (f'{failed} of {found.evaluated} sets failed a constraint ('
            + ', '.join(f'{name} {count}' for name, count in
                        sorted(counts.items(), key=lambda item: -item[1])) + ')'
            if failed else f'every one of the {found.evaluated} sets met the constraints')
    if found.rejected_on_cliff:
        reasons = {why.split(': ', 1)[-1] for _, why in found.rejected_on_cliff}
        text += (f'; the {len(found.rejected_on_cliff)} best feasible sets checked sat on a '
                 'cliff (' + '; '.join(sorted(reasons)[:3]) + ')')
    return text
