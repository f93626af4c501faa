"""Many closed-loop trials at once: the offline loop of :mod:`spot_gripper.simulation` in numpy.

One trial of :func:`spot_gripper.simulation.run_closed_loop` steps one plant and one law per
sample in Python (tens of microseconds a sample). Here every trial of a batch is a column of
the same arrays, so one sample of the whole batch costs a few dozen numpy operations whatever
the number of trials: the paper's 12 cases x 5 trials (60 trials) run together, and the tuner
evaluates hundreds of candidate-seed-case trials per pass.

Each trial has its own seed, arm configuration, plant parameters (e.g. a perturbed plant),
control law and gains, supervisor section and fallback PID; the trials of one batch share
the period ``dt``, the duration and the switch-on time. A trial is the same as the
single-trial path for the same seed, sample for sample (to rounding): the plant draws its
trial variation and noise from the same seeded generator in the same order, each law runs
as its vectorised twin (the :class:`~spot_gripper.controllers.base.BatchLaw` beside it in its
module), and the loop's rules are the functions the scalar loop calls
(:mod:`spot_gripper.controllers.rules`; the supervisor's monitors,
:class:`spot_gripper.controllers.supervisor.BatchSupervisor`), listed in :func:`run_batch`.

The laws' constants are taken from the real controller objects, built (and so validated,
the L1 conditions included) from each trial's parameters. Not covered: the ``l1`` law of
order 2 and the indirect law's ``edot_term`` other than ``none`` (their twins raise
:class:`ValueError`), and a NaN sample (which the simulated plant never produces).
"""

from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
import math
import os
from typing import Any

import numpy as np

from spot_gripper.config import config_path
from spot_gripper.controllers import LAWS, Controller, make_controller, read_joint_settings
from spot_gripper.controllers.base import SAFETY_SPECS, BatchLaw
from spot_gripper.controllers.factory import batch_groups
from spot_gripper.controllers.rules import ARRAYS, clip, limit_command, rate_step
from spot_gripper.controllers.supervisor import BatchSupervisor, Trip
from spot_gripper.joints import ARM_JOINTS, GRIPPER_JOINTS, check_gripper_joint
from spot_gripper.maneuvers import Maneuver
from spot_gripper.plant import ALL_MEASURED, ARM_CONFIGURATIONS, sample_constants
from spot_gripper.plant_parameters import PlantParameters
from spot_gripper.simulation import SimulationResult

_NOISE_BLOCK = 2048


@dataclass
class Trial:
    """One trial of a batch: law and gains, arm, seed, plant and maneuver.

    ``params``: the law's parameters with the joint's limits (as ``JointSettings.params``);
    ``bypass``: the ``none`` section the loop passes the reference through with while
    switched off (default: its defaults, with the law's limits); ``supervisor``: the joint's
    ``supervisor`` section (default: the schema's, as every shipped file has it);
    ``fallback``: the ``pid`` section the supervisor hands an adaptive law over to (default:
    the paper's PID, the schema's defaults, with the law's limits).
    """

    controller: str
    params: dict[str, Any]
    arm: str
    seed: int
    plant: PlantParameters
    maneuver: Maneuver
    joint: str = 'left_proximal'
    label: Any = None
    bypass: dict[str, Any] | None = None
    supervisor: dict[str, Any] | None = None
    fallback: dict[str, Any] | None = None


@dataclass
class BatchResult:
    """The recorded signals of every trial (rows) at the times ``t`` (rad, s), and counts.

    ``true_angle`` and ``command`` are None for a batch run with ``record=False``; ``trips``
    holds each trial's supervisor trips (monitor, time; no figures).
    """

    trials: list[Trial]
    t: np.ndarray
    reference: np.ndarray
    measured: np.ndarray
    true_angle: np.ndarray | None
    command: np.ndarray | None
    counters: dict[str, np.ndarray] = field(default_factory=dict)
    trips: list[list[Trip]] = field(default_factory=list)


# ------------------------------------------------------------------------------- the plant
class _BatchPlant:
    """The plant of :class:`spot_gripper.plant.GripperPlant` for one joint, one column a trial."""

    def __init__(self, trials: Sequence[Trial], dt: float) -> None:
        n = len(trials)
        self.dt = dt
        self.trials = trials

        def column(get) -> np.ndarray:
            return np.array([float(get(t.plant)) for t in trials])

        self.arm_mm = column(lambda p: p.moment_arm_mm)
        self.inverse_arm = 1.0 / self.arm_mm
        self.servo_min = column(lambda p: p.servo.min_rad)
        self.servo_max = column(lambda p: p.servo.max_rad)
        self.rate_step = column(lambda p: p.servo.rate_limit_rad_s) * dt
        constants = np.array([sample_constants(t.plant, dt) for t in trials])
        self.f00, self.f01, self.f10, self.f11, self.servo_decay, self.jitter_decay = (
            constants.T.copy())
        self.one_minus_decay = 1.0 - self.servo_decay
        self.minus_rate_step = -self.rate_step
        self.inverse_dt = 1.0 / dt
        #: False when every command is known to lie within the servo's range already
        self.clip_goal = True
        names = ('alpha1', 'alpha2', 'A', 'nu', 'delta')
        self.straight = {k: column(lambda p, k=k: getattr(p.straight.cstm, k)) for k in names}
        self.bent = {k: column(lambda p, k=k: getattr(p.bent.cstm, k)) for k in names}
        self.play_straight = column(lambda p: p.straight.play_rad)
        self.play_bent = column(lambda p: p.bent.play_rad)
        self.bent_arm = column(lambda p: p.bent_arm_rad)
        self.low = column(lambda p: p.moving.low_rad)
        self.high = column(lambda p: p.moving.high_rad)
        self.period = column(lambda p: p.moving.period_s)
        self.moving_start = column(lambda p: p.moving.start_s)
        self.path = column(lambda p: p.moving.path_length_mm_per_rad)
        self.play_reduction = column(lambda p: p.moving.play_reduction)
        self.jitter_rad = column(lambda p: p.moving.jitter_rad)
        self.noise_rad = column(lambda p: p.measurement.noise_rad)
        self.latency = np.array([t.plant.measurement.latency_samples(dt) for t in trials])
        self.spring_rest = column(lambda p: p.spring.rest_rad)
        self.spring_span = column(lambda p: p.spring.nominal_rad - p.spring.rest_rad)
        self.exponent = column(lambda p: p.spring.play_exponent)
        self.min_opening = 0.05 * self.spring_span
        self.any_exponent = bool(np.any(self.exponent > 0.0))
        self.arm_kind = np.array([ARM_CONFIGURATIONS.index(t.arm) for t in trials])
        self.is_moving = self.arm_kind == ARM_CONFIGURATIONS.index('moving')
        self.noise_column = np.array([ALL_MEASURED.index(check_gripper_joint(t.joint))
                                      for t in trials])
        self.width = len(ALL_MEASURED) + 1  # the joints' noise and one chain's jitter noise
        # trial variation, drawn as GripperPlant.reset draws it
        self.rngs = []
        play_scale, zeta, offset = np.empty(n), np.empty(n), np.empty(n)
        for i, trial in enumerate(trials):
            rng = np.random.default_rng(int(trial.seed))
            v = trial.plant.variation
            play_scale[i] = max(0.0, 1.0 + v.play_fraction * float(rng.standard_normal()))
            zeta[i] = v.zeta0_mm * float(rng.uniform(-1.0, 1.0))
            offset[i] = v.zero_offset_rad * float(rng.standard_normal())
            self.rngs.append(rng)
        self.play_scale, self.zeta, self.zero_offset = play_scale, zeta, offset
        self.angle = zeta / self.arm_mm + offset
        self.rest = self.angle.copy()
        self.servo = np.zeros(n)
        self.x_in = np.zeros(n)
        self.rate = np.zeros(n)
        self.jitter = np.zeros(n)
        self.time_s = 0.0
        self.steps = 0
        self.bend0 = 3.0 * self._arm_angle(0.0)
        self._row = _NOISE_BLOCK
        self._noise = np.empty((_NOISE_BLOCK, n))
        self._jitter_noise = np.empty((_NOISE_BLOCK, n))
        # ring of the true angles: the measurement is `latency` samples old
        self._ring_size = int(self.latency.max()) + 1
        latencies = set(self.latency.tolist())
        self._one_latency = latencies.pop() if len(latencies) == 1 else None
        self._ring = np.repeat(self.angle[None, :], self._ring_size, axis=0)
        self._columns = np.arange(n)
        noise, _ = self._draw()
        self.measured = self.angle + noise
        self._schedule_time = 0.0
        self._schedule(1)

    def _draw(self) -> tuple[np.ndarray, np.ndarray]:
        if self._row >= _NOISE_BLOCK:
            for i, rng in enumerate(self.rngs):
                block = rng.standard_normal((_NOISE_BLOCK, self.width))
                self._noise[:, i] = block[:, self.noise_column[i]] * self.noise_rad[i]
                self._jitter_noise[:, i] = block[:, -1]
            self._row = 0
        row = self._row
        self._row += 1
        return self._noise[row], self._jitter_noise[row]

    def _arm_angle(self, t: float | np.ndarray) -> np.ndarray:
        phase = 2.0 * math.pi * (t - self.moving_start) / self.period
        sweep = self.low + (self.high - self.low) * 0.5 * (1.0 - np.cos(phase))
        sweep = np.where(t <= self.moving_start, self.low, sweep)
        return np.choose(self.arm_kind, [np.zeros_like(self.low), self.bent_arm, sweep])

    def _arm_speed(self, t: float | np.ndarray) -> np.ndarray:
        w = 2.0 * math.pi / self.period
        speed = np.abs((self.high - self.low) * 0.5 * w * np.sin(w * (t - self.moving_start)))
        return np.where(self.is_moving & (t > self.moving_start), speed, 0.0)

    def arm_angle(self) -> np.ndarray:
        """Return the arm joints' common angle (rad) of every trial now."""
        return self._arm_angle(self.time_s)

    def _schedule(self, first: int) -> None:
        """Compute what depends on time only (the arm's motion) for the next steps at once."""
        k = np.arange(first, first + _NOISE_BLOCK)[:, None]
        # the times GripperPlant reaches by adding dt once a step
        t_next = np.empty(k.shape[0])
        time_s = self._schedule_time
        for i in range(t_next.size):
            time_s = time_s + self.dt
            t_next[i] = time_s
        self._schedule_time = time_s
        t = t_next[:, None]
        arm = self._arm_angle(t)
        s = np.minimum(1.0, np.maximum(0.0, arm / self.bent_arm))
        a, b = self.straight, self.bent
        peak = 0.5 * (self.high - self.low) * 2.0 * math.pi / self.period
        speed = np.where(self.is_moving & (peak > 0.0),
                         self._arm_speed(t) / np.where(peak > 0.0, peak, 1.0), 0.0)
        play = self.play_straight + s * (self.play_bent - self.play_straight)
        play = np.where(self.is_moving, play * (1.0 - self.play_reduction * speed), play)
        big_a = a['A'] + s * (b['A'] - a['A'])
        delta = a['delta'] + s * (b['delta'] - a['delta'])
        nu = a['nu'] + s * (b['nu'] - a['nu'])
        alpha1 = a['alpha1'] + s * (b['alpha1'] - a['alpha1'])
        alpha2 = a['alpha2'] + s * (b['alpha2'] - a['alpha2'])
        # transition(v) = alpha2 + (alpha1 - alpha2) logistic(2 v)
        #               = mid + half_span tanh(v)   (one tanh a step instead of a branch)
        half_span = 0.5 * (alpha1 - alpha2)
        shape = (len(_PLAN_ROWS), *arm.shape)
        plan = np.empty(shape)
        plan[_PLAN_ROWS.index('rising')] = (big_a + delta) / nu
        plan[_PLAN_ROWS.index('falling')] = (-big_a + delta) / nu
        plan[_PLAN_ROWS.index('minus_nu')] = -nu
        plan[_PLAN_ROWS.index('mid')] = alpha2 + half_span
        plan[_PLAN_ROWS.index('half_span')] = half_span
        plan[_PLAN_ROWS.index('half')] = 0.5 * play * self.play_scale
        plan[_PLAN_ROWS.index('released')] = self.path * (3.0 * arm - self.bend0)
        plan[_PLAN_ROWS.index('jitter_gain')] = (
            self.jitter_rad * speed * np.sqrt(1.0 - self.jitter_decay * self.jitter_decay))
        # one sample's plan is one contiguous (rows x trials) block
        self._plan = np.ascontiguousarray(plan.transpose(1, 0, 2))
        self._plan_row = 0

    def step(self, command: np.ndarray) -> None:
        """Advance every trial by ``dt`` with the finite ``command`` (rad) held."""
        if self._plan_row >= _NOISE_BLOCK:
            self._schedule(self.steps + 1)
        rising, falling, minus_nu, mid, half_span, half, released, jitter_gain = (
            self._plan[self._plan_row])
        self._plan_row += 1
        noise, jitter_noise = self._draw()
        minimum, maximum = np.minimum, np.maximum
        goal = (minimum(maximum(command, self.servo_min), self.servo_max) if self.clip_goal
                else command)
        move = minimum(maximum((goal - self.servo) * self.one_minus_decay, self.minus_rate_step),
                       self.rate_step)
        self.servo += move
        x_in = self.arm_mm * self.servo
        dx = x_in - self.x_in
        self.x_in = x_in
        # Eq. 3 exactly along the step (dx = 0 leaves zeta as it is: exp(0) = 1)
        zeta_inf = np.where(dx > 0.0, rising, falling)
        self.zeta = zeta_inf + (self.zeta - zeta_inf) * np.exp(minus_nu * np.abs(dx))
        x_out = (mid + half_span * np.tanh(dx * self.inverse_dt)) * x_in + self.zeta - released
        allowed = x_out * self.inverse_arm + self.zero_offset
        if self.any_exponent:
            opening = maximum(self.rest - self.spring_rest, self.min_opening)
            half = np.where(self.exponent > 0.0,
                            half * (self.spring_span / opening) ** self.exponent, half)
        self.rest = minimum(maximum(self.rest, allowed - half), allowed + half)
        self.jitter = self.jitter_decay * self.jitter + jitter_gain * jitter_noise
        target = self.rest + self.jitter
        error = self.angle - target
        velocity = self.rate
        self.angle = target + self.f00 * error + self.f01 * velocity
        self.rate = self.f10 * error + self.f11 * velocity
        self.time_s = self.time_s + self.dt
        self.steps += 1
        ring = self._ring
        ring[self.steps % self._ring_size] = self.angle
        if self._one_latency is not None:
            delayed = ring[(self.steps - self._one_latency) % self._ring_size]
        else:
            delayed = ring[(self.steps - self.latency) % self._ring_size, self._columns]
        self.measured = delayed + noise


_PLAN_ROWS = ('rising', 'falling', 'minus_nu', 'mid', 'half_span', 'half', 'released',
              'jitter_gain')


# ---------------------------------------------------------------------------- the loop
def file_params(kind: str, params_file: str | os.PathLike | None = None,
                joint: str = 'left_proximal') -> tuple[dict[str, Any], dict[str, Any]]:
    """Return ``(law, pass_through)`` parameters of ``joint`` in a ``joint_controller`` file.

    The law ``kind`` (its section and the joint's limits) and the ``none`` section the loop
    runs while switched off, as :func:`spot_gripper.simulation.run_closed_loop` reads them
    (default file ``config/controllers/<kind>.yaml``).
    """
    path = params_file if params_file is not None else config_path(f'controllers/{kind}.yaml')
    settings = read_joint_settings(path, joint, kind)
    return settings.params(kind), settings.params('none')


def _controllers(trials: Sequence[Trial]) -> list[Controller]:
    """Return each trial's law, built (and so validated) once per distinct parameter set.

    The batch only reads a law's constants, so trials with equal parameters share one object.
    """
    built: dict[tuple, Controller] = {}
    out = []
    for trial in trials:
        key = (trial.controller, trial.joint, tuple(sorted(
            (k, tuple(v) if isinstance(v, list) else v) for k, v in trial.params.items())))
        if key not in built:
            built[key] = make_controller(trial.controller, trial.params,
                                         f'{trial.joint}.{trial.controller}')
        out.append(built[key])
    return out


def _run_path(groups: Sequence[tuple[slice, BatchLaw]], n: int, r: np.ndarray, y: np.ndarray,
              dt: float, out: np.ndarray) -> np.ndarray:
    if len(groups) == 1 and groups[0][0] == slice(0, n):
        return groups[0][1].step(r, y, dt)
    for sl, law in groups:
        out[sl] = law.step(r[sl], y[sl], dt)
    return out


def run_batch(trials: Sequence[Trial], duration: float, dt: float = 0.02,
              record: bool = True) -> BatchResult:
    """Run every trial's closed loop for ``duration`` seconds at period ``dt``.

    Each trial is what :func:`spot_gripper.simulation.run_closed_loop` gives for the same
    controller, parameters, arm, seed, plant and maneuver: the rules of
    :class:`spot_gripper.controllers.loop.JointLoop`, in its order, for a loop that is fresh
    at t = 0, switched off before the maneuver's ``start_s`` and on from it:

    1. every reference is clipped to the law's ``[command_min, command_max]`` (:func:`clip`);
    2. the first sample's command is the position the actuator holds (the servo at reset),
       limited to ``[command_min, command_max]`` (:func:`clip`);
    3. each path (the pass-through while off, the law from ``start_s``, a fallback from the
       sample after its trip) is initialised from the command in force at the first sample
       it runs, with that sample's reference and measurement;
    4. the path's raw command (a non-finite one holds the command in force) is clipped to
       the limits (5) and rate-limited from the command in force (6)
       (:func:`limit_command`);
    7. the supervisor watches every trial from ``start_s`` and switches a trial that trips
       to its fallback (:class:`BatchSupervisor`).

    ``record`` False keeps only the measurement (no true angle or command history), for the
    tuner. Counters per trial, of the samples from ``start_s``: ``saturated``,
    ``rate_limited``, ``invalid_output`` (a non-finite command: held, and a trip),
    ``pinned`` (an estimate or integrator of the running law at its bound),
    ``supervisor_trips``, and ``reference_clipped`` (every sample).
    """
    if not trials:
        raise ValueError('a batch needs at least one trial')
    if not dt > 0.0:
        raise ValueError(f'dt must be > 0, got {dt!r}')
    starts = {t.maneuver.start_s for t in trials}
    if len(starts) != 1:
        raise ValueError('the trials of a batch must share the switch-on time')
    start = starts.pop()
    for trial in trials:
        if trial.controller not in LAWS:
            raise ValueError(f'controller must be one of {tuple(LAWS)}, got '
                             f'{trial.controller!r}')
        if trial.arm not in ARM_CONFIGURATIONS:
            raise ValueError(f'arm must be one of {ARM_CONFIGURATIONS}, got {trial.arm!r}')
        if trial.joint not in GRIPPER_JOINTS or trial.joint in ARM_JOINTS:
            raise ValueError(f'unknown gripper joint {trial.joint!r}')
    # laws in contiguous column groups
    kinds = list(LAWS)
    order = sorted(range(len(trials)), key=lambda i: kinds.index(trials[i].controller))
    ordered = [trials[i] for i in order]
    controllers = _controllers(ordered)
    for c in controllers:
        if dt > c.params['max_dt']:
            raise ValueError(f'dt {dt} s exceeds max_dt {c.params["max_dt"]} s: every sample '
                             'would hold')
    limits = [{k: c.params[k] for k in SAFETY_SPECS} for c in controllers]
    bypasses = [make_controller('none', {**(t.bypass or {}), **limit}, f'{t.joint}.none')
                for t, limit in zip(ordered, limits, strict=True)]
    laws = batch_groups([tr.controller for tr in ordered], controllers, dt)
    bypass = batch_groups(['none'] * len(ordered), bypasses, dt)
    supervisor = BatchSupervisor([tr.controller for tr in ordered],
                                 [tr.supervisor for tr in ordered],
                                 [tr.fallback for tr in ordered], limits, dt)
    n = len(ordered)
    cmin = np.array([c.params['command_min'] for c in controllers])
    cmax = np.array([c.params['command_max'] for c in controllers])
    rate = np.array([c.params['command_rate_max'] for c in controllers])
    step_max = rate_step(rate, dt, ARRAYS)
    plant = _BatchPlant(ordered, dt)
    plant.clip_goal = bool(np.any(cmin < plant.servo_min) or np.any(cmax > plant.servo_max))
    steps = int(round(duration / dt)) + 1
    t = np.arange(steps) * dt
    maneuvers = {id(tr.maneuver): tr.maneuver for tr in ordered}
    reference_of = {key: m.references(t) for key, m in maneuvers.items()}
    references = np.array([reference_of[id(tr.maneuver)] for tr in ordered])
    # rule 1: the loop clips every reference to the joint's limits
    clipped = clip(references, cmin[:, None], cmax[:, None], ARRAYS)
    law_references = np.ascontiguousarray(clipped.T)
    measured = np.empty((steps, n))
    true_angle = np.empty((steps, n)) if record else None
    command = np.empty((steps, n)) if record else None
    saturated = np.zeros(n, dtype=np.int64)
    rate_limited = np.zeros(n, dtype=np.int64)
    invalid = np.zeros(n, dtype=np.int64)
    pinned = np.zeros(n, dtype=np.int64)
    # rule 2: the first command is where the actuator holds (the servo at reset), limited
    u = clip(plant.servo.copy(), cmin, cmax, ARRAYS)
    out = np.empty(n)
    law_pinned = np.zeros(n, dtype=bool)
    switch_on = next((k for k in range(1, steps) if t[k] >= start), steps)
    for k in range(steps):
        y = plant.measured
        if k > 0:
            r = law_references[k]
            on = k >= switch_on
            groups = laws if on else bypass
            if k == 1 or k == switch_on:  # rule 3: a path starts from the command in force
                for sl, law in groups:
                    law.initialize(r[sl], y[sl], u[sl])
                if on:
                    supervisor.start(r, y, u)
            law_raw = _run_path(groups, n, r, y, dt, out)
            raw = law_raw
            if on:
                raw = supervisor.select(law_raw, r, y, u, dt)   # the fallbacks (rule 7)
                bad = raw != raw
                if bad.any():   # a non-finite command holds the command in force (rule 4)
                    raw = np.where(bad, u, raw)
            new, limited = limit_command(raw, u, cmin, cmax, step_max, ARRAYS)  # rules 5, 6
            for sl, law in groups:
                law.commit(limited[sl], law_raw[sl])
            if on:
                supervisor.commit(limited, raw)
                saturated += new != raw
                rate_limited += limited != new
                invalid += bad
                for sl, law in groups:
                    law_pinned[sl] = law.pinned()
                pinned_now = supervisor.pinned(law_pinned)
                pinned += pinned_now
                supervisor.observe(float(t[k]), dt, y - r, y, limited != raw, pinned_now, bad)
            u = limited
        measured[k] = y
        if true_angle is not None:  # record
            true_angle[k] = plant.angle
        if command is not None:
            command[k] = u
        plant.step(u)
    back = np.argsort(order)
    counters = {'saturated': saturated, 'rate_limited': rate_limited,
                'invalid_output': invalid, 'pinned': pinned,
                'supervisor_trips': np.array([len(each) for each in supervisor.trips]),
                'reference_clipped': np.sum(clipped != references, axis=1)}
    return BatchResult(
        trials=list(trials), t=t, reference=references[back], measured=measured.T[back],
        true_angle=None if true_angle is None else true_angle.T[back],
        command=None if command is None else command.T[back],
        counters={key: value[back] for key, value in counters.items()},
        trips=[supervisor.trial_trips(i) for i in back])



#: The memory :func:`run_batches` gives one slice of trials. What one trial costs a batch
#: (measured, ``bench/cli_memory.py``): about 600 kB whatever its length (the plant's schedule
#: and noise, 2048 samples ahead), plus 30 bytes a sample (100 recording every signal).
BATCH_BYTES = 200 * 2 ** 20


def run_batches(trials: Sequence[Trial], duration: float, dt: float = 0.02,
                record: bool = True) -> Iterator[tuple[int, BatchResult]]:
    """Yield ``(first, batch)``: :func:`run_batch` on consecutive slices of ``trials``.

    Each slice holds as many trials as fit in :data:`BATCH_BYTES` (at least one), so a caller
    that reduces each batch before the next holds about that much whatever the trial count.
    """
    steps = int(round(duration / dt)) + 1
    size = max(1, BATCH_BYTES // (600_000 + steps * (100 if record else 30)))
    for first in range(0, len(trials), size):
        yield first, run_batch(trials[first:first + size], duration, dt, record)


def simulation_results(batch: BatchResult, settle_s: float = 10.0) -> list[SimulationResult]:
    """Return each trial of a recorded batch as a scored :class:`SimulationResult`."""
    if batch.command is None or batch.true_angle is None:
        raise ValueError('the batch was run without record=True')
    results = []
    for i, trial in enumerate(batch.trials):
        m = trial.maneuver
        plant = _BatchPlant([trial], 1.0)
        arm_angle = plant._arm_angle(batch.t[:, None])[:, 0]
        result = SimulationResult(
            controller=trial.controller, arm=trial.arm, maneuver=m.kind, seed=trial.seed,
            joint=trial.joint, t=batch.t, reference=batch.reference[i],
            measured=batch.measured[i], true_angle=batch.true_angle[i],
            command=batch.command[i], arm_angle=arm_angle, start_s=m.start_s,
            transient=m.transient_window(), steady=m.steady_window(), settle_s=settle_s,
            trips=list(batch.trips[i]) if batch.trips else [])
        result.metrics = result.score()
        results.append(result)
    return results

