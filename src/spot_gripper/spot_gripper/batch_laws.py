"""The four laws of :mod:`spot_gripper.controllers` over a batch of trials (for ``batch``).

Each class steps every trial of one law at once, its gains as arrays taken from the real
controller objects (built, and so validated, from each trial's parameters), following the
same equations in the same order as the scalar law, its safety layer included (limits, rate
limit, anti-windup), so a trial matches the single-trial loop sample for sample (to rounding).
"""

from collections.abc import Sequence
import math

import numpy as np

from spot_gripper.controllers import Controller


def clip(value: np.ndarray, low: np.ndarray, high: np.ndarray) -> np.ndarray:
    """Return ``value`` limited to ``[low, high]`` element by element."""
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
        """Return ``rate`` projected so that ``value`` stays inside the bounds."""
        shifted = value - self.centre
        f = (self.eps1 * shifted * shifted - self.square) / self.scaled
        return np.where((f > 0.0) & (rate * shifted > 0.0), rate * (1.0 - f), rate)


class BatchLaw:
    """A batch of one law: the columns of its trials, with their gains as arrays."""

    def __init__(self, controllers: Sequence[Controller]) -> None:
        self.controllers = controllers

    def column(self, key: str, index: int | None = None) -> np.ndarray:
        """Return one parameter of every trial (element ``index`` of a list parameter)."""
        if index is None:
            return np.array([float(c.params[key]) for c in self.controllers])
        return np.array([float(c.params[key][index]) for c in self.controllers])

    def initialize(self, r: np.ndarray, y: np.ndarray, command: np.ndarray) -> None:
        """Start from the command in force, with this sample's reference and measurement."""
        raise NotImplementedError

    def step(self, r: np.ndarray, y: np.ndarray, dt: float) -> np.ndarray:
        """Return every trial's raw command for this sample (taken in only by commit)."""
        raise NotImplementedError

    def commit(self, command: np.ndarray, raw: np.ndarray) -> None:
        """Take in the command sent (limited) and the raw one it came from."""
        raise NotImplementedError

    def pinned(self) -> np.ndarray:
        """Return which trials have an estimate (or integrator) at its bound."""
        return np.zeros(len(self.controllers), dtype=bool)


class _PassThrough(BatchLaw):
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


class _Pid(BatchLaw):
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
        self.integral = clip(command - base - self.kp * error, -self.limit, self.limit)
        self.derivative = np.zeros_like(r)
        self.previous = np.where(self.on_error, error, -y)

    def step(self, r, y, dt):
        error = r - y
        signal = np.where(self.on_error, error, -y)
        rate = (signal - self.previous) / dt
        derivative = self.a * self.derivative + (1.0 - self.a) * rate
        increment = self.ki * error * dt
        integral = clip(self.integral + increment, -self.limit, self.limit)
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


class _Indirect(BatchLaw):
    """Eqs. 7-25; the three estimates (chi1, chi2, D) are the rows of one array."""

    def __init__(self, controllers, dt):
        super().__init__(controllers)
        for c in controllers:
            if c.params['edot_term'] != 'none':
                raise ValueError('the batch simulation runs the indirect law with '
                                 "edot_term 'none' only")
        self.k1, self.k2 = self.column('k1'), self.column('k2')
        self.eps, self.alpha = self.column('epsilon'), self.column('alpha')
        self.leak_chi2 = np.array([c.params['eq24_leakage'] == 'chi2' for c in controllers])
        chi_min, chi_max = self.column('chi_min'), self.column('chi_max')
        dist_max = self.column('disturbance_max')
        self.limit = self.column('integral_limit')
        rows = range(3)
        delta = np.array([self.column('delta', i) for i in rows])
        sigma = np.array([self.column('sigma', i) for i in rows])
        # chi_i += dt (-delta_i g_i omega - sigma_i leak_i), g = (u1, u2, -tanh(omega / eps))
        self.minus_dt_delta = -dt * delta
        self.dt_sigma = dt * sigma
        self.low = np.array([chi_min, chi_min, np.zeros_like(chi_min)])
        self.high = np.array([chi_max, chi_max, dist_max])
        # pinned: chi at either bound, D at its upper bound (it rests at 0 by design)
        self.pinned_low = np.array([chi_min, chi_min, np.full_like(chi_min, -np.inf)])
        self.pinned_high = np.array([chi_max, chi_max,
                                     np.where(dist_max > 0.0, dist_max, np.inf)])
        self.all_chi2 = bool(np.all(self.leak_chi2))
        self.estimates = np.array([self.column('initial_estimates', i) for i in rows])
        self.drive = np.empty_like(self.estimates)
        self.n = np.zeros(len(controllers))

    def _command(self, r, omega):
        chi1, chi2, dist = self.estimates
        switch = np.tanh(omega / self.eps)
        u1 = -self.k1 * omega - switch * dist + r
        u2 = -self.k2 * omega
        return chi1 * u1 + chi2 * u2, u1, u2, switch

    def initialize(self, r, y, command):
        chi1, chi2, dist = self.estimates
        error = y - r
        slope = chi1 * self.k1 + chi2 * self.k2
        span = (np.abs(command) + np.abs(chi1) * (np.abs(r) + dist)) / slope + 1.0
        low, high = -span, span
        for _ in range(80):
            mid = 0.5 * (low + high)
            above = self._command(r, mid)[0] > command
            low, high = np.where(above, mid, low), np.where(above, high, mid)
        omega = 0.5 * (low + high)
        self.n = clip((omega - error) / self.alpha, -self.limit, self.limit)

    def step(self, r, y, dt):
        error = y - r
        self.next_n = clip(self.n + dt * error, -self.limit, self.limit)
        omega = error + self.alpha * self.next_n
        command, u1, u2, switch = self._command(r, omega)
        estimates, drive = self.estimates, self.drive
        drive[0] = u1
        drive[1] = u2
        np.negative(switch, out=drive[2])
        if self.all_chi2:
            leak = estimates
        else:
            leak = estimates.copy()
            leak[1] = np.where(self.leak_chi2, estimates[1], estimates[0])
        self.next_estimates = clip(
            estimates + self.minus_dt_delta * drive * omega - self.dt_sigma * leak,
            self.low, self.high)
        return command

    def commit(self, command, raw):
        cut = raw - command
        windup = (cut != 0.0) & ((self.next_n - self.n) * cut < 0.0)
        self.n = np.where(windup, self.n, self.next_n)
        self.estimates = np.where(cut == 0.0, self.next_estimates, self.estimates)

    def pinned(self):
        return ((self.estimates <= self.pinned_low)
                | (self.estimates >= self.pinned_high)).any(axis=0)


class _L1(BatchLaw):
    """Eqs. 26-46 of order 1; the estimates (gamma, theta, sigma) are the rows of one array."""

    def __init__(self, controllers, dt):
        super().__init__(controllers)
        for c in controllers:
            if c.params['order'] != 1:
                raise ValueError('the batch simulation runs the l1 law of order 1 only')
        self.step_size = dt * self.column('gamma')
        self.dt_k = dt * self.column('k')
        eps = self.column('projection_epsilon')
        g_low, g_high = self.column('input_gain_min'), self.column('input_gain_max')
        theta_max, sigma_max = self.column('theta_max'), self.column('sigma_max')
        self.low = np.array([g_low, -theta_max, -sigma_max])
        self.high = np.array([g_high, theta_max, sigma_max])
        self.kg = np.array([c._kg for c in controllers])
        self.pb = np.array([float(c._pb[0]) for c in controllers])
        self.scale = np.array([c._theta_scale for c in controllers])
        pole = np.array([c._pole for c in controllers])
        b = np.array([float(c._b[0]) for c in controllers])
        self.ad = np.array([math.exp(p * dt) for p in pole])
        self.bd = (self.ad - 1.0) / pole * b
        self.project = _Projection(self.low, self.high, np.array([eps, eps, eps]))
        n = len(controllers)
        self.estimates = np.array([self.column('input_gain_initial'), np.zeros(n),
                                   np.zeros(n)])
        # the regressor of the estimates: eta_hat = gamma u + theta (scale y) + sigma
        self.regressor = np.ones((3, n))

    def initialize(self, r, y, command):
        self.x_hat = y.copy()
        self.u = command.copy()
        gamma_hat, theta_hat, _ = self.estimates
        rest = self.kg * r - gamma_hat * command - self.scale * (theta_hat * y)
        self.estimates[2] = clip(rest, self.low[2], self.high[2])

    def step(self, r, y, dt):
        s = (self.x_hat - y) * self.pb
        regressor = self.regressor
        regressor[0] = self.u
        np.multiply(self.scale, y, out=regressor[1])
        estimates = self.estimates
        rate = regressor * -s
        estimates = clip(estimates + self.step_size * self.project(estimates, rate),
                          self.low, self.high)
        self.pending = estimates
        eta_hat = (estimates * regressor).sum(axis=0)
        return self.u - self.dt_k * (eta_hat - self.kg * r)

    def commit(self, command, raw):
        self.estimates = self.pending
        regressor = self.regressor
        regressor[0] = command
        self.u = command
        drive = (self.estimates * regressor).sum(axis=0)
        self.x_hat = self.ad * self.x_hat + self.bd * drive

    def pinned(self):
        return ((self.estimates <= self.low) | (self.estimates >= self.high)).any(axis=0)


BATCH_LAWS = {'none': _PassThrough, 'pid': _Pid, 'indirect': _Indirect, 'l1': _L1}
