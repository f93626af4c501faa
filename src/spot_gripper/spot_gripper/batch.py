"""Many closed-loop trials at once: the offline loop of :mod:`spot_gripper.simulation` in numpy.

One trial of :func:`spot_gripper.simulation.run_closed_loop` steps one plant and one law per
sample in Python (tens of microseconds a sample). Here every trial of a batch is a column of
the same arrays, so one sample of the whole batch costs a few dozen numpy operations whatever
the number of trials: the paper's 12 cases x 5 trials (60 trials) run together, and the tuner
evaluates hundreds of candidate-seed-case trials per pass.

Each trial has its own seed, arm configuration, plant parameters (e.g. a perturbed plant),
control law and gains; the trials of one batch share the period ``dt``, the duration and the
switch-on time. A trial is the same as the single-trial path for the same seed, sample for
sample (to rounding): the plant draws its trial variation and noise from the same seeded
generator in the same order, and the laws follow the same equations in the same order as
their scalar implementations (:mod:`spot_gripper.controllers`), including the safety layer
(limits, rate limit, anti-windup) and the switch-on rules of the offline loop:

- before ``start_s`` the command is the reference;
- at the first sample at or after ``start_s`` the law is initialised bumplessly from the
  command in force with that sample's reference and measurement, and runs from that sample on.

The laws' constants are taken from the real controller objects, built (and so validated,
the L1 conditions included) from each trial's parameters. Not covered: the ``l1`` law of
order 2 and the indirect law's ``edot_term`` other than ``none`` (:class:`ValueError`); a
non-finite raw command, which a correct law never produces, holds the last command and is
counted (the trial is then no longer equal to the scalar path's re-primed law).
"""

from collections.abc import Sequence
from dataclasses import dataclass, field
import math
from typing import Any

import numpy as np

from spot_gripper.analysis.metrics import summarize
from spot_gripper.controllers import Controller, make_controller
from spot_gripper.joints import ARM_JOINTS, GRIPPER_JOINTS, check_gripper_joint
from spot_gripper.maneuvers import Maneuver
from spot_gripper.plant import (
    ALL_MEASURED,
    ARM_CONFIGURATIONS,
    PlantParameters,
    sample_constants,
)
from spot_gripper.simulation import SimulationResult

_NOISE_BLOCK = 2048


@dataclass
class Trial:
    """One trial of a batch: law and gains, arm, seed, plant and maneuver."""

    controller: str
    params: dict[str, Any]
    arm: str
    seed: int
    plant: PlantParameters
    maneuver: Maneuver
    joint: str = 'left_proximal'
    label: Any = None


@dataclass
class BatchResult:
    """The recorded signals of every trial (rows) at the times ``t`` (rad, s), and counts."""

    trials: list[Trial]
    t: np.ndarray
    reference: np.ndarray
    measured: np.ndarray
    true_angle: np.ndarray
    command: np.ndarray
    counters: dict[str, np.ndarray] = field(default_factory=dict)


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
        self.servo_min = column(lambda p: p.servo.min_rad)
        self.servo_max = column(lambda p: p.servo.max_rad)
        self.rate_step = column(lambda p: p.servo.rate_limit_rad_s) * dt
        constants = np.array([sample_constants(t.plant, dt) for t in trials])
        self.f00, self.f01, self.f10, self.f11, self.servo_decay, self.jitter_decay = (
            constants.T.copy())
        self.one_minus_decay = 1.0 - self.servo_decay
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
        self.latency = np.array([t.plant.measurement.latency_samples for t in trials])
        self.spring_rest = column(lambda p: p.spring.rest_rad)
        self.spring_span = column(lambda p: p.spring.nominal_rad - p.spring.rest_rad)
        self.exponent = column(lambda p: p.spring.play_exponent)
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
        self.goal = np.zeros(n)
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

    def _arm_angle(self, t: float) -> np.ndarray:
        phase = 2.0 * math.pi * (t - self.moving_start) / self.period
        sweep = self.low + (self.high - self.low) * 0.5 * (1.0 - np.cos(phase))
        sweep = np.where(t <= self.moving_start, self.low, sweep)
        return np.choose(self.arm_kind, [np.zeros_like(self.low), self.bent_arm, sweep])

    def _arm_speed(self, t: float) -> np.ndarray:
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
        self._plan = {
            'alpha1': a['alpha1'] + s * (b['alpha1'] - a['alpha1']),
            'alpha2': a['alpha2'] + s * (b['alpha2'] - a['alpha2']),
            'rising': (big_a + delta) / nu, 'falling': (-big_a + delta) / nu, 'nu': nu,
            'half': 0.5 * play * self.play_scale,
            'released': self.path * (3.0 * arm - self.bend0),
            'jitter_gain': (self.jitter_rad * speed
                            * np.sqrt(1.0 - self.jitter_decay * self.jitter_decay)),
        }
        self._plan_row = 0

    def step(self, command: np.ndarray) -> None:
        """Advance every trial by ``dt`` with ``command`` (rad) held (NaN keeps the goal)."""
        dt = self.dt
        if self._plan_row >= _NOISE_BLOCK:
            self._schedule(self.steps + 1)
        row = self._plan_row
        self._plan_row += 1
        plan = {key: value[row] for key, value in self._plan.items()}
        noise, jitter_noise = self._draw()
        goal = np.where(np.isnan(command), self.goal, command)
        goal = _clip(goal, self.servo_min, self.servo_max)
        self.goal = goal
        move = _clip((goal - self.servo) * self.one_minus_decay, -self.rate_step,
                     self.rate_step)
        self.servo = self.servo + move
        x_in = self.arm_mm * self.servo
        dx = x_in - self.x_in
        zeta_inf = np.where(dx > 0.0, plan['rising'], plan['falling'])
        moved = zeta_inf + (self.zeta - zeta_inf) * np.exp(-plan['nu'] * np.abs(dx))
        self.zeta = np.where(dx == 0.0, self.zeta, moved)
        self.x_in = x_in
        z = 2.0 * (dx / dt)
        e = np.exp(-np.abs(z))
        logistic = np.where(z >= 0.0, 1.0 / (1.0 + e), e / (1.0 + e))
        alpha1, alpha2 = plan['alpha1'], plan['alpha2']
        transition = alpha2 + (alpha1 - alpha2) * logistic
        x_out = transition * x_in + self.zeta - plan['released']
        allowed = x_out / self.arm_mm + self.zero_offset
        half = plan['half']
        opening = np.maximum(self.rest - self.spring_rest, 0.05 * self.spring_span)
        if self.any_exponent:
            half = np.where(self.exponent > 0.0,
                            half * (self.spring_span / opening) ** self.exponent, half)
        low, high = allowed - half, allowed + half
        self.rest = _clip(self.rest, low, high)
        self.jitter = self.jitter_decay * self.jitter + plan['jitter_gain'] * jitter_noise
        target = self.rest + self.jitter
        error = self.angle - target
        velocity = self.rate
        self.angle = target + self.f00 * error + self.f01 * velocity
        self.rate = self.f10 * error + self.f11 * velocity
        self.time_s = self.time_s + dt
        self.steps += 1
        self._ring[self.steps % self._ring_size] = self.angle
        delayed = np.maximum(self.steps - self.latency, 0) % self._ring_size
        self.measured = self._ring[delayed, self._columns] + noise


# -------------------------------------------------------------------------------- the laws
def _clip(value: np.ndarray, low: np.ndarray, high: np.ndarray) -> np.ndarray:
    return np.minimum(np.maximum(value, low), high)


class _Projection:
    """Vectorised :func:`spot_gripper.controllers.projection.project_interval` for fixed bounds."""

    def __init__(self, low: np.ndarray, high: np.ndarray, eps: np.ndarray) -> None:
        self.centre = 0.5 * (low + high)
        half_width = 0.5 * (high - low)
        self.square = half_width ** 2
        self.scaled = eps * half_width ** 2
        self.eps1 = eps + 1.0

    def __call__(self, value: np.ndarray, rate: np.ndarray) -> np.ndarray:
        shifted = value - self.centre
        f = (self.eps1 * shifted * shifted - self.square) / self.scaled
        return np.where((f > 0.0) & (rate * shifted > 0.0), rate * (1.0 - f), rate)


class _Law:
    """A batch of one law: the columns of its trials, with their gains as arrays."""

    def __init__(self, controllers: Sequence[Controller]) -> None:
        self.controllers = controllers

    def column(self, key: str, index: int | None = None) -> np.ndarray:
        """Return one parameter of every trial (element ``index`` of a list parameter)."""
        if index is None:
            return np.array([float(c.params[key]) for c in self.controllers])
        return np.array([float(c.params[key][index]) for c in self.controllers])

    def pinned(self) -> np.ndarray:
        """Return which trials have an estimate (or integrator) at its bound."""
        return np.zeros(len(self.controllers), dtype=bool)


class _PassThrough(_Law):
    def __init__(self, controllers, dt):
        super().__init__(controllers)
        tau = self.column('transfer_time')
        self.decay = np.array([0.0 if x == 0.0 else math.exp(-dt / x) for x in tau])
        self.instant = tau == 0.0

    def initialize(self, r, y, command):
        self.offset = command - r

    def step(self, r, y, dt):
        self.next_offset = np.where(self.instant, 0.0, self.offset * self.decay)
        return r + self.next_offset

    def commit(self, command, raw):
        self.offset = self.next_offset


class _Pid(_Law):
    def __init__(self, controllers, dt):
        super().__init__(controllers)
        self.kp, self.ki, self.kd = (self.column(k) for k in ('kp', 'ki', 'kd'))
        self.limit = self.column('integral_limit')
        tau = self.column('derivative_tau')
        self.a = np.array([math.exp(-dt / x) if x > 0.0 else 0.0 for x in tau])
        self.feedforward = np.array([bool(c.params['feedforward']) for c in controllers])
        self.on_error = np.array([c.params['derivative_on'] == 'error' for c in controllers])

    def initialize(self, r, y, command):
        error = r - y
        base = np.where(self.feedforward, r, 0.0)
        self.integral = _clip(command - base - self.kp * error, -self.limit, self.limit)
        self.derivative = np.zeros_like(r)
        self.previous = np.where(self.on_error, error, -y)

    def step(self, r, y, dt):
        error = r - y
        signal = np.where(self.on_error, error, -y)
        rate = (signal - self.previous) / dt
        derivative = self.a * self.derivative + (1.0 - self.a) * rate
        increment = self.ki * error * dt
        integral = _clip(self.integral + increment, -self.limit, self.limit)
        self.pending = (integral, derivative, signal, increment)
        base = np.where(self.feedforward, r, 0.0)
        return base + self.kp * error + integral + self.kd * derivative

    def commit(self, command, raw):
        integral, derivative, signal, increment = self.pending
        cut = raw - command
        against = (cut != 0.0) & (increment * cut > 0.0)
        self.integral = np.where(against, self.integral, integral)
        self.derivative = derivative
        self.previous = signal

    def pinned(self):
        return np.abs(self.integral) >= self.limit


class _Indirect(_Law):
    def __init__(self, controllers, dt):
        super().__init__(controllers)
        for c in controllers:
            if c.params['edot_term'] != 'none':
                raise ValueError('the batch simulation runs the indirect law with '
                                 "edot_term 'none' only")
        self.k1, self.k2 = self.column('k1'), self.column('k2')
        self.d1, self.d2, self.d3 = (self.column('delta', i) for i in range(3))
        self.s1, self.s2, self.s3 = (self.column('sigma', i) for i in range(3))
        self.eps, self.alpha = self.column('epsilon'), self.column('alpha')
        self.leak_chi2 = np.array([c.params['eq24_leakage'] == 'chi2' for c in controllers])
        self.chi_min, self.chi_max = self.column('chi_min'), self.column('chi_max')
        self.dist_max = self.column('disturbance_max')
        self.limit = self.column('integral_limit')
        self.chi1, self.chi2, self.dist = (self.column('initial_estimates', i)
                                           for i in range(3))
        self.n = np.zeros(len(controllers))

    def _command(self, r, omega):
        switch = np.tanh(omega / self.eps)
        u1 = -self.k1 * omega - switch * self.dist + r
        u2 = -self.k2 * omega
        return self.chi1 * u1 + self.chi2 * u2, u1, u2

    def initialize(self, r, y, command):
        error = y - r
        slope = self.chi1 * self.k1 + self.chi2 * self.k2
        span = (np.abs(command) + np.abs(self.chi1) * (np.abs(r) + self.dist)) / slope + 1.0
        low, high = -span, span
        for _ in range(80):
            mid = 0.5 * (low + high)
            above = self._command(r, mid)[0] > command
            low, high = np.where(above, mid, low), np.where(above, high, mid)
        omega = 0.5 * (low + high)
        self.n = _clip((omega - error) / self.alpha, -self.limit, self.limit)

    def step(self, r, y, dt):
        error = y - r
        self.next_n = _clip(self.n + dt * error, -self.limit, self.limit)
        omega = error + self.alpha * self.next_n
        command, u1, u2 = self._command(r, omega)
        leak2 = np.where(self.leak_chi2, self.chi2, self.chi1)
        switch = np.tanh(omega / self.eps)
        self.next_estimates = (
            _clip(self.chi1 + dt * (-self.d1 * u1 * omega - self.s1 * self.chi1),
                  self.chi_min, self.chi_max),
            _clip(self.chi2 + dt * (-self.d2 * u2 * omega - self.s2 * leak2),
                  self.chi_min, self.chi_max),
            _clip(self.dist + dt * (self.d3 * omega * switch - self.s3 * self.dist),
                  0.0, self.dist_max))
        return command

    def commit(self, command, raw):
        cut = raw - command
        windup = (cut != 0.0) & ((self.next_n - self.n) * cut < 0.0)
        self.n = np.where(windup, self.n, self.next_n)
        free = cut == 0.0
        chi1, chi2, dist = self.next_estimates
        self.chi1 = np.where(free, chi1, self.chi1)
        self.chi2 = np.where(free, chi2, self.chi2)
        self.dist = np.where(free, dist, self.dist)

    def pinned(self):
        return ((self.chi1 <= self.chi_min) | (self.chi1 >= self.chi_max)
                | (self.chi2 <= self.chi_min) | (self.chi2 >= self.chi_max)
                | (self.dist >= self.dist_max) & (self.dist_max > 0.0))


class _L1(_Law):
    def __init__(self, controllers, dt):
        super().__init__(controllers)
        for c in controllers:
            if c.params['order'] != 1:
                raise ValueError('the batch simulation runs the l1 law of order 1 only')
        self.rate = self.column('gamma')
        self.k = self.column('k')
        self.eps = self.column('projection_epsilon')
        self.g_low, self.g_high = self.column('input_gain_min'), self.column('input_gain_max')
        self.theta_max, self.sigma_max = self.column('theta_max'), self.column('sigma_max')
        self.kg = np.array([c._kg for c in controllers])
        self.pb = np.array([float(c._pb[0]) for c in controllers])
        self.scale = np.array([c._theta_scale for c in controllers])
        pole = np.array([c._pole for c in controllers])
        b = np.array([float(c._b[0]) for c in controllers])
        self.ad = np.array([math.exp(p * dt) for p in pole])
        self.bd = (self.ad - 1.0) / pole * b
        self.project_gamma = _Projection(self.g_low, self.g_high, self.eps)
        self.project_theta = _Projection(-self.theta_max, self.theta_max, self.eps)
        self.project_sigma = _Projection(-self.sigma_max, self.sigma_max, self.eps)
        self.gamma_hat = self.column('input_gain_initial')
        self.theta_hat = np.zeros(len(controllers))
        self.sigma_hat = np.zeros(len(controllers))

    def initialize(self, r, y, command):
        self.x_hat = y.copy()
        self.u = command.copy()
        rest = self.kg * r - self.gamma_hat * command - self.scale * (self.theta_hat * y)
        self.sigma_hat = _clip(rest, -self.sigma_max, self.sigma_max)

    def step(self, r, y, dt):
        x_tilde = self.x_hat - y
        s = x_tilde * self.pb
        step = dt * self.rate
        u = self.u
        gamma_hat = _clip(self.gamma_hat + step * self.project_gamma(self.gamma_hat, -s * u),
                          self.g_low, self.g_high)
        theta_hat = _clip(self.theta_hat + step * self.project_theta(
            self.theta_hat, -s * self.scale * y), -self.theta_max, self.theta_max)
        sigma_hat = _clip(self.sigma_hat + step * self.project_sigma(self.sigma_hat, -s),
                          -self.sigma_max, self.sigma_max)
        self.pending = (gamma_hat, theta_hat, sigma_hat, y)
        eta_hat = gamma_hat * u + self.scale * (theta_hat * y) + sigma_hat
        return u - dt * self.k * (eta_hat - self.kg * r)

    def commit(self, command, raw):
        self.gamma_hat, self.theta_hat, self.sigma_hat, x = self.pending
        self.u = command
        drive = self.gamma_hat * command + self.scale * (self.theta_hat * x) + self.sigma_hat
        self.x_hat = self.ad * self.x_hat + self.bd * drive

    def pinned(self):
        return ((self.gamma_hat <= self.g_low) | (self.gamma_hat >= self.g_high)
                | (np.abs(self.theta_hat) >= self.theta_max)
                | (np.abs(self.sigma_hat) >= self.sigma_max))


_LAWS = {'none': _PassThrough, 'pid': _Pid, 'indirect': _Indirect, 'l1': _L1}


# ---------------------------------------------------------------------------- the loop
def run_batch(trials: Sequence[Trial], duration: float, dt: float = 0.02,
              record: bool = True) -> BatchResult:
    """Run every trial's closed loop for ``duration`` seconds at period ``dt``.

    Each trial is what :func:`spot_gripper.simulation.run_closed_loop` gives for the same
    controller, parameters, arm, seed, plant and maneuver (see the module doc). ``record``
    False keeps only the measurement (no true angle or command history), for the tuner.
    Counters per trial: ``saturated``, ``rate_limited``, ``invalid_output`` (samples after the
    switch-on), and ``pinned`` (samples with an estimate at its bound).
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
        if trial.arm not in ARM_CONFIGURATIONS:
            raise ValueError(f'arm must be one of {ARM_CONFIGURATIONS}, got {trial.arm!r}')
        if trial.joint not in GRIPPER_JOINTS or trial.joint in ARM_JOINTS:
            raise ValueError(f'unknown gripper joint {trial.joint!r}')
    # laws in contiguous column groups
    order = sorted(range(len(trials)), key=lambda i: list(_LAWS).index(trials[i].controller))
    ordered = [trials[i] for i in order]
    controllers = [make_controller(t.controller, t.params, f'{t.joint}.{t.controller}')
                   for t in ordered]
    groups = []
    begin = 0
    for kind in _LAWS:
        count = sum(1 for t in ordered if t.controller == kind)
        if count:
            sl = slice(begin, begin + count)
            groups.append((sl, _LAWS[kind](controllers[sl], dt)))
            begin += count
    n = len(ordered)
    cmin = np.array([c.params['command_min'] for c in controllers])
    cmax = np.array([c.params['command_max'] for c in controllers])
    rate = np.array([c.params['command_rate_max'] for c in controllers])
    for c in controllers:
        if dt > c.params['max_dt']:
            raise ValueError(f'dt {dt} s exceeds max_dt {c.params["max_dt"]} s: every sample '
                             'would hold')
    rate_step = rate * dt
    limited_rate = rate > 0.0
    plant = _BatchPlant(ordered, dt)
    steps = int(round(duration / dt)) + 1
    t = np.arange(steps) * dt
    kinds = {id(tr.maneuver): tr.maneuver for tr in ordered}
    reference_of = {key: m.references(t) for key, m in kinds.items()}
    references = np.array([reference_of[id(tr.maneuver)] for tr in ordered])
    measured = np.empty((steps, n))
    true_angle = np.empty((steps, n)) if record else None
    command = np.empty((steps, n)) if record else None
    counts = {name: np.zeros(n, dtype=np.int64)
              for name in ('saturated', 'rate_limited', 'invalid_output', 'pinned')}
    u = references[:, 0].copy()
    raw = np.empty(n)
    on = False
    for k in range(steps):
        y = plant.measured
        r = references[:, k]
        if t[k] < start - 1e-9:
            u = r.copy()
        else:
            if not on:
                u = _clip(u, cmin, cmax)
                for sl, law in groups:
                    law.initialize(r[sl], y[sl], u[sl])
                on = True
            for sl, law in groups:
                raw[sl] = law.step(r[sl], y[sl], dt)
            finite = np.isfinite(raw)
            new = _clip(raw, cmin, cmax)
            counts['saturated'] += new != raw
            low, high = u - rate_step, u + rate_step
            cut = limited_rate & ((new < low) | (new > high))
            new = np.where(cut, _clip(new, low, high), new)
            counts['rate_limited'] += cut
            new = np.where(finite, new, u)
            counts['invalid_output'] += ~finite
            for sl, law in groups:
                law.commit(new[sl], np.where(finite[sl], raw[sl], new[sl]))
                counts['pinned'][sl] += law.pinned()
            u = new
        measured[k] = y
        if record:
            true_angle[k] = plant.angle
            command[k] = u
        plant.step(u)
    back = np.argsort(order)
    return BatchResult(
        trials=list(trials), t=t, reference=references[back], measured=measured.T[back],
        true_angle=true_angle.T[back] if record else None,
        command=command.T[back] if record else None,
        counters={k: v[back] for k, v in counts.items()})


def simulation_results(batch: BatchResult, settle_s: float = 10.0) -> list[SimulationResult]:
    """Return each trial of a recorded batch as a scored :class:`SimulationResult`."""
    if batch.command is None:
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
            transient=m.transient_window(), steady=m.steady_window(), settle_s=settle_s)
        result.metrics = result.score()
        results.append(result)
    return results


def trials_summary(runs: Sequence[SimulationResult]) -> dict[str, Any]:
    """Return what :func:`spot_gripper.simulation.run_trials` summarises for its runs."""
    mean_measured = np.mean([run.measured for run in runs], axis=0)
    return {'trials': len(runs), 'per_trial': summarize([run.metrics for run in runs]),
            'mean_trajectory': runs[0].score(mean_measured)}
