"""``indirect``: the indirect adaptive controller of paper Sec. III (Eqs. 7-25, after Do et al.).

Continuous law, with ``e = y - r`` (output minus reference, the paper's sign)::

    n = int e dt                                                    (7)
    w = e + alpha n                                                 (8)
    u1_bar = -k1 w - tanh(w / eps) D_hat + r  [- de/dt / alpha]     (20)
    u2_bar = -k2 w                                                  (21)
    u = chi1_hat u1_bar + chi2_hat u2_bar                           (22)
    chi1_hat' = -delta1 u1_bar w - sigma1 chi1_hat                  (23)
    chi2_hat' = -delta2 u2_bar w - sigma2 chi2_hat                  (24, corrected)
    D_hat'    =  delta3 w tanh(w / eps) - sigma3 D_hat              (25)

Choices the paper leaves open, each a parameter:

- ``eq24_leakage``: Eq. 24 as printed leaks ``sigma2 chi1_hat``; only ``sigma2 chi2_hat`` makes
  the Lyapunov argument of Theorem 1 close, so ``chi2`` (corrected) is the default and
  ``chi1`` reproduces the printed equation.
- ``edot_term``: the ``-de/dt / alpha`` term of Eq. 20. In a sampled loop with one sample of
  measurement delay a raw backward difference puts ``-(chi1/alpha) de/dt`` into ``u``, and the
  loop is unstable once ``chi1 g / (alpha T) > 1`` (about 50 at 50 Hz). ``none`` (default)
  drops the term, which tracked best in simulation; ``filtered`` uses the difference
  low-passed with time constant ``edot_tau``; ``raw`` is the plain backward difference (for
  experiments only).
- Units: radians. ``delta = 0.005`` and ``sigma = 0.01`` are the paper's values in radians; in
  degrees the adaptation would run about 3,300 times faster and go unstable.
- Start: ``chi1_hat = chi2_hat = 1`` (``initial_estimates``), ``D_hat = 0``; starting the chi at 0
  gives a learning transient of several degrees.
- Discretisation, per sample of length T: ``e = y - r; n += T e; w = e + alpha n``; build
  ``u1_bar, u2_bar, u``; then Euler-update the three estimates. There is no algebraic loop:
  ``u1, u2`` of Eqs. 12-13 appear only in the analysis.

Safety: the estimates are clipped to ``[chi_min, chi_max]`` and ``[0, disturbance_max]``; while
the command is saturated against the error the error integral ``n`` is not integrated and the
estimates are frozen (anti-windup).

Its vectorised twin (``IndirectAdaptive.twin``) runs ``edot_term: none`` only.
"""

import math

import numpy as np

from spot_gripper.config import ConfigError
from spot_gripper.controllers.base import BatchLaw, Controller, twin_of
from spot_gripper.controllers.rules import ARRAYS, clip
from spot_gripper.schema import ParamSpec


class IndirectAdaptive(Controller):
    """The indirect adaptive CSTM controller (Eqs. 7-25)."""

    kind = 'indirect'
    retune_bumpless = True
    # the law's state: set by _reset_law, kept (bounded) across a reconfiguration
    _chi1: float
    _chi2: float
    _dist: float
    _n: float
    # bounded by what a loop of joint angles in radians can use (the paper's gains are
    # around 1; the adaptation rates around 0.005)
    SPECS = {
        'k1': ParamSpec(float, 2.0, 'gain of the first virtual controller, Eq. 20; at most 1000',
                        minimum=0.0, min_open=True, maximum=1000.0),
        'k2': ParamSpec(float, 1.0, 'gain of the second virtual controller, Eq. 21; at most '
                        '1000', minimum=0.0, min_open=True, maximum=1000.0),
        'delta': ParamSpec('float3', [0.005, 0.005, 0.005], 'adaptation rates delta1..3 of '
                           'Eqs. 23-25 (for radians); at most 100', minimum=0.0, maximum=100.0),
        'sigma': ParamSpec('float3', [0.01, 0.01, 0.01], 'leakage sigma1..3 of Eqs. 23-25 '
                           '(1/s); at most 100', minimum=0.0, maximum=100.0),
        'epsilon': ParamSpec(float, 0.05, 'width of the tanh(w / epsilon) switch, Eq. 16 (rad); '
                             'at most 10', minimum=0.0, min_open=True, maximum=10.0),
        'alpha': ParamSpec(float, 1.0, 'weight of the error integral in w = e + alpha n, Eq. 8 '
                           '(1/s); at most 1000', minimum=0.0, min_open=True, maximum=1000.0),
        'edot_term': ParamSpec(str, 'none', "the -de/dt/alpha term of Eq. 20: 'none' drops it "
                               "(default; a raw difference destabilises the sampled loop), "
                               "'filtered' low-passes it, 'raw' uses it as is",
                               choices=('none', 'filtered', 'raw')),
        'edot_tau': ParamSpec(float, 2.0, "time constant of the de/dt filter for "
                              "edot_term 'filtered' (s); at most 100 s", minimum=0.0,
                              min_open=True, maximum=100.0),
        'eq24_leakage': ParamSpec(str, 'chi2', "leakage term of Eq. 24: 'chi2' (corrected, "
                                  "default) or 'chi1' (as printed in the paper)",
                                  choices=('chi2', 'chi1')),
        'initial_estimates': ParamSpec('float3', [1.0, 1.0, 0.0], 'initial chi1_hat, '
                                       'chi2_hat and D_hat (the last in rad), within their '
                                       'bounds', minimum=0.0, maximum=1000.0),
        'chi_min': ParamSpec(float, 0.05, 'lower bound of chi1_hat and chi2_hat; at most 1000',
                             minimum=0.0, min_open=True, maximum=1000.0),
        'chi_max': ParamSpec(float, 20.0, 'upper bound of chi1_hat and chi2_hat; at most 1000',
                             minimum=0.0, min_open=True, maximum=1000.0),
        'disturbance_max': ParamSpec(float, 1.0, 'upper bound of D_hat (rad); at most 100',
                                     minimum=0.0, maximum=100.0),
        'integral_limit': ParamSpec(float, 10.0, 'bound on |n|, the error integral (rad s); at '
                                    'most 1000', minimum=0.0, min_open=True, maximum=1000.0),
    }

    def _validate(self, params: dict, where: str) -> None:
        if params['chi_min'] >= params['chi_max']:
            raise ConfigError(f'key {where + ".chi_min"!r} must be below chi_max')
        c1, c2, d = params['initial_estimates']
        for i, value in enumerate((c1, c2)):
            if not params['chi_min'] <= value <= params['chi_max']:
                name = f'{where}.initial_estimates[{i}]'
                raise ConfigError(f'key {name!r} = {value} is out of range [chi_min, chi_max]')
        if not 0.0 <= d <= params['disturbance_max']:
            raise ConfigError(f'key {where + ".initial_estimates[2]"!r} = {d} is out of range '
                              f'[0, disturbance_max]')

    def _configure(self, params: dict, keep_state: bool) -> None:
        if keep_state:
            self._chi1, self._chi2, self._dist = self._bounded(self._chi1, self._chi2,
                                                               self._dist)
            limit = params['integral_limit']
            self._n = min(max(self._n, -limit), limit)

    def _bounded(self, chi1: float, chi2: float, dist: float) -> tuple[float, float, float]:
        lo, hi = self.params['chi_min'], self.params['chi_max']
        return (min(max(chi1, lo), hi), min(max(chi2, lo), hi),
                min(max(dist, 0.0), self.params['disturbance_max']))

    def _reset_law(self) -> None:
        self._chi1, self._chi2, self._dist = self.params['initial_estimates']
        self._n = 0.0
        self._edot = 0.0
        self._previous_error: float | None = None
        self._omega = math.nan
        self._error = math.nan

    def _command(self, reference: float, omega: float, edot: float) -> tuple[float, float,
                                                                             float]:
        p = self.params
        switch = math.tanh(omega / p['epsilon'])
        u1_bar = -p['k1'] * omega - switch * self._dist + reference
        if p['edot_term'] != 'none':
            u1_bar -= edot / p['alpha']
        u2_bar = -p['k2'] * omega
        return self._chi1 * u1_bar + self._chi2 * u2_bar, u1_bar, u2_bar

    def _initialize(self, reference: float, measurement: float, command: float) -> None:
        # u(w) = chi1 (r - tanh(w/eps) D) - (chi1 k1 + chi2 k2) w is strictly decreasing in w
        # (chi > 0, D >= 0): find the w that gives `command` by bisection, then n from Eq. 8.
        error = measurement - reference
        p = self.params
        slope = self._chi1 * p['k1'] + self._chi2 * p['k2']
        span = (abs(command) + abs(self._chi1) * (abs(reference) + self._dist)) / slope + 1.0
        low, high = -span, span
        for _ in range(80):
            mid = 0.5 * (low + high)
            if self._command(reference, mid, 0.0)[0] > command:
                low = mid
            else:
                high = mid
        omega = 0.5 * (low + high)
        limit = p['integral_limit']
        self._n = min(max((omega - error) / p['alpha'], -limit), limit)
        self._edot = 0.0
        self._previous_error = error
        self._error = error
        self._omega = error + p['alpha'] * self._n

    def _step(self, reference: float, measurement: float, dt: float, prime: bool) -> float:
        p = self.params
        error = measurement - reference
        if prime or self._previous_error is None:
            edot = 0.0
            self._next_edot = 0.0
        else:
            rate = (error - self._previous_error) / dt
            if p['edot_term'] == 'filtered':
                a = math.exp(-dt / p['edot_tau'])
                self._next_edot = a * self._edot + (1.0 - a) * rate
            else:
                self._next_edot = rate
            edot = self._next_edot
        limit = p['integral_limit']
        self._next_n = min(max(self._n + dt * error, -limit), limit)
        omega = error + p['alpha'] * self._next_n
        command, u1_bar, u2_bar = self._command(reference, omega, edot)
        # Euler steps of Eqs. 23-25, committed once the command is known
        d1, d2, d3 = p['delta']
        s1, s2, s3 = p['sigma']
        leak2 = self._chi2 if p['eq24_leakage'] == 'chi2' else self._chi1
        switch = math.tanh(omega / p['epsilon'])
        self._next_estimates = self._bounded(
            self._chi1 + dt * (-d1 * u1_bar * omega - s1 * self._chi1),
            self._chi2 + dt * (-d2 * u2_bar * omega - s2 * leak2),
            self._dist + dt * (d3 * omega * switch - s3 * self._dist))
        self._error = error
        self._next_omega = omega
        self._next_previous = error
        return command

    def _commit(self, command: float, raw: float) -> None:
        cut = raw - command
        # the error integral pushes u by -(chi1 k1 + chi2 k2) alpha dt e: with e of the sign
        # of the cut, integrating would drive u further into the limit
        windup = cut != 0.0 and (self._next_n - self._n) * cut < 0.0
        if not windup:
            self._n = self._next_n
        if cut == 0.0:
            self._chi1, self._chi2, self._dist = self._next_estimates
        self._edot = self._next_edot
        self._previous_error = self._next_previous
        self._omega = self._next_omega

    def _law_state(self) -> dict[str, float]:
        return {'error': self._error, 'error_integral': self._n, 'omega': self._omega,
                'chi1_hat': self._chi1, 'chi2_hat': self._chi2, 'disturbance_hat': self._dist,
                'edot': self._edot}

    def pinned(self) -> bool:
        """Return whether chi1_hat or chi2_hat sits at a bound, or D_hat at its upper one.

        D_hat rests at 0 by design (its leakage pulls it there), so only its upper bound
        counts.
        """
        low, high = self.params['chi_min'], self.params['chi_max']
        dist_max = self.params['disturbance_max']
        return (not low < self._chi1 < high or not low < self._chi2 < high
                or (dist_max > 0.0 and self._dist >= dist_max))


@twin_of(IndirectAdaptive)
class _IndirectAdaptiveBatch(BatchLaw):
    """:class:`IndirectAdaptive` over a batch; the estimates (chi1, chi2, D) are array rows."""

    STATE = ('estimates', 'n')

    def __init__(self, controllers, dt):
        super().__init__(controllers, dt)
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
        self.n = clip((omega - error) / self.alpha, -self.limit, self.limit, ARRAYS)

    def step(self, r, y, dt):
        error = y - r
        self.next_n = clip(self.n + dt * error, -self.limit, self.limit, ARRAYS)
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
            self.low, self.high, ARRAYS)
        return command

    def commit(self, command, raw):
        cut = raw - command
        windup = (cut != 0.0) & ((self.next_n - self.n) * cut < 0.0)
        self.n = np.where(windup, self.n, self.next_n)
        self.estimates = np.where(cut == 0.0, self.next_estimates, self.estimates)

    def pinned(self):
        return ((self.estimates <= self.pinned_low)
                | (self.estimates >= self.pinned_high)).any(axis=0)
