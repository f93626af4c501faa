"""``l1``: the L1 adaptive controller with hysteresis compensation (paper Sec. IV, Eqs. 26-46).

The hysteresis is an uncertain input gain (Eq. 29); the plant is written in companion form
``x' = Am x + B (gamma u + theta'x + sigma)`` (Eq. 37) and::

    x_hat' = Am x_hat + B (gamma_hat u + theta_hat'x + sigma_hat)      (38)
    gamma_hat' = Gamma Proj(gamma_hat, -x_tilde' P B u)                (39)
    theta_hat' = Gamma Proj(theta_hat, -x_tilde' P B x)                (40)
    sigma_hat' = Gamma Proj(sigma_hat, -x_tilde' P B)                  (41)
    U(s) = -k D(s) (eta_hat(s) - kg R(s)),  D(s) = 1/s                  (46)

with ``x_tilde = x_hat - x``, ``eta_hat = gamma_hat u + theta_hat'x + sigma_hat``,
``kg = -1 / (C Am^-1 B)`` (Eq. 35) and ``Am' P + P Am = -Q``, ``Q = q I``.

Choices the paper leaves open, each a parameter:

- ``order``: 1 (default) models the joint as ``y' = -am y + ...`` with ``am = 4 / t_s``, the
  state being the measured angle; 2 uses ``x = [y, y']`` (the velocity a low-passed backward
  difference, ``velocity_tau``) with poles ``-4/t_s`` and ``-4/(t_s psi)``, the reading that
  reproduces the paper's ``||G||_L1 L = 0.9091`` (see :mod:`.stability`). ``psi`` is unused
  in first order.
- Bounds (the sets of Eqs. 31-32 and Theta): ``gamma_hat`` in ``[input_gain_min,
  input_gain_max]``, each ``theta_hat_i`` in ``[-theta_max, theta_max]`` (so
  ``L = order * theta_max``), ``|sigma_hat| <= sigma_max``; the projection operator keeps the
  estimates inside them (with the ``(eps + 1)`` factor, ``projection_epsilon``), and each
  Euler step is clipped as well.
- Units: radians (in degrees the estimator-predictor loop rings at ~64 rad/s, marginal at
  50 Hz).
- Discretisation per sample T: measure ``x``; ``x_tilde = x_hat - x``; Euler-step the
  estimates; then the control integrates, ``u_k = u_{k-1} - T k (eta_hat - kg r)`` with
  ``eta_hat`` from ``u_{k-1}``; the safety layer limits ``u_k`` and the integrator keeps the
  limited value, so it stops integrating at a limit (no windup); finally the predictor
  advances over the coming sample with the new estimates and ``u_k``, discretised exactly
  (zero-order hold, stable for any T since ``Am`` is Hurwitz).
- Second order, scaled: with ``B = [0, 1]`` the model's static gain from ``gamma u`` to
  the angle is ``1 / (16 / (t_s^2 psi))`` (1/36 at the paper's ``t_s = 2``, ``psi = 1/9``), so
  a plant of about unit gain needs ``gamma_hat`` near 36, far outside any sensible
  ``[input_gain_min, input_gain_max]`` (unscaled, the law settled 46 deg off). The law
  therefore drives the predictor through ``B / s0`` (``s0`` that static gain): ``gamma_hat``
  and ``sigma_hat`` are relative to a unit-gain plant as in first order, and ``theta_hat``
  stays in the model's own units (it perturbs ``Am``'s last row, ``theta_hat'x s0`` in the
  scaled drive). ``||G||_L1 L`` is unchanged by this scaling (``G`` grows by ``1/s0``, ``L``
  shrinks by ``s0``), so the paper's reading still gives 0.9091. First order is unscaled.
- Sampling (at ``control_period``, checked when the law is built, :func:`sampling_for`):
  the forward-Euler filter needs ``k input_gain_max T < 2``, and the Euler-stepped estimates
  with the exact predictor form a loop whose spectral radius must stay below 1.
- Zero-order hold: first order in closed form; second order cached per period quantised
  to 0.1 ms, a jittering ``dt`` corrected from the cached period by a short series of
  ``exp(Am (dt - T_q))`` (exact to about 1e-14), so real-time frames do not recompute it.
- Start: ``x_hat = x`` (zero prediction error, as Eq. 44 assumes). A bumpless start
  (:meth:`initialize`) also sets ``sigma_hat`` (within its bounds) so that ``eta_hat = kg r``
  at the given command: the integrator then starts at rest instead of drifting.

The L1 stability condition (Eqs. 47-51) and the sampling conditions are checked when the
controller is built: a configuration that fails one is refused unless ``allow_unstable`` is
true. Its vectorised twin (``L1Adaptive.twin``) runs order 1 only.
"""

from collections.abc import Mapping
import functools
import math
from typing import Any

import numpy as np
from scipy.linalg import expm, solve_continuous_lyapunov

from spot_gripper.config import ConfigError
from spot_gripper.controllers.base import BatchLaw, Controller, twin_of
from spot_gripper.controllers.projection import IntervalProjection, project_interval
from spot_gripper.controllers.rules import ARRAYS, clip
from spot_gripper.controllers.stability import (
    L1Condition,
    SamplingCondition,
    l1_condition,
    reference_model,
    sampling_conditions,
    static_gain,
)
from spot_gripper.schema import ParamSpec

#: The ZOH cache's period quantum (s); the remainder is corrected by a series.
_DT_QUANTUM = 1e-4


class L1Adaptive(Controller):
    """The L1 adaptive controller with a first-order filter ``D(s) = 1/s``."""

    kind = 'l1'
    # the law's state: set by _reset_law, kept (bounded) across a reconfiguration
    _gamma_hat: float
    _theta_hat: np.ndarray
    _sigma_hat: float
    _theta_abs: float
    _x_hat: np.ndarray | None
    _previous_y: float | None
    # the tentative step, taken in by _commit: (gamma, theta, sigma, x_tilde, x, v, y, dt)
    _pending: tuple[Any, ...]
    # Every number a model is built from is bounded by what a sampled loop of a servo-driven
    # joint can use; the reason is in each description (ros2 param describe shows it).
    SPECS = {
        'gamma': ParamSpec(float, 2.5, 'adaptation rate Gamma of Eqs. 39-41; at most 1e6: the '
                           'Euler-stepped estimates of a sampled loop are unstable long '
                           'before', minimum=0.0, min_open=True, maximum=1e6),
        'k': ParamSpec(float, 1.0, 'filter gain k of Eq. 46 (1/s with D(s) = 1/s); at most 1e4: '
                       'the sampled filter needs k input_gain_max T < 2', minimum=0.0,
                       min_open=True, maximum=1e4),
        'order': ParamSpec(int, 1, 'order of the reference model: 1 (the angle) or 2 (angle '
                           'and angular velocity)', minimum=1, maximum=2),
        'settling_time': ParamSpec(float, 2.0, 'settling time t_s of the reference model (s); '
                                   'dominant pole -4/t_s; 0.01 s to 1000 s: faster is no model '
                                   'of a servo-driven joint, slower never settles in a trial',
                                   minimum=0.01, maximum=1000.0),
        'psi': ParamSpec(float, 1.0 / 9.0, 'pole ratio psi: second pole -4/(t_s psi) (order 2 '
                         'only); at least 0.001: the second pole at most 1000 times the first',
                         minimum=0.001, maximum=1.0),
        'input_gain_min': ParamSpec(float, 0.5, 'lower bound gamma_l of the input gain, Eq. 31; '
                                    '0.001 to 1000: within a factor 1000 of a unit-gain plant',
                                    minimum=0.001, maximum=1000.0),
        'input_gain_max': ParamSpec(float, 5.0, 'upper bound gamma_u of the input gain, Eq. 31; '
                                    '0.001 to 1000: within a factor 1000 of a unit-gain plant',
                                    minimum=0.001, maximum=1000.0),
        'input_gain_initial': ParamSpec(float, 1.0, 'initial gamma_hat, within [input_gain_min, '
                                        'input_gain_max]', minimum=0.001, maximum=1000.0),
        'theta_max': ParamSpec(float, 1.0, 'bound on each |theta_hat_i| (1/s^order); '
                               'L = order * theta_max; at most 1000', minimum=0.0,
                               min_open=True, maximum=1000.0),
        'sigma_max': ParamSpec(float, 2.0, 'bound Delta_o on |sigma_hat|, Eq. 32; at most 1000',
                               minimum=0.0, min_open=True, maximum=1000.0),
        'projection_epsilon': ParamSpec(float, 0.1, 'tolerance eps of the projection operator; '
                                        'at most 10 (a margin, not a second bound)',
                                        minimum=0.0, min_open=True, maximum=10.0),
        'q': ParamSpec(float, 1.0, 'Q = q I in the Lyapunov equation Am\'P + P Am = -Q; 1e-6 to '
                       '1e6: P scales with q, and so do the adaptation steps',
                       minimum=1e-6, maximum=1e6),
        'velocity_tau': ParamSpec(float, 0.05, 'time constant of the velocity estimate for '
                                  'order 2 (s); at most 10 s', minimum=0.0, maximum=10.0),
        'control_period': ParamSpec(float, 0.02, 'the nominal sample period T (s) at which '
                                    'the sampling conditions (k input_gain_max T < 2, the '
                                    'estimator loop) are checked; 0.1 ms to 1 s',
                                    minimum=1e-4, maximum=1.0),
        'allow_unstable': ParamSpec(bool, False, 'build the controller even when the L1 '
                                    'condition ||G||_L1 L < 1 or a sampling condition fails'),
    }

    def _validate(self, params: dict, where: str) -> None:
        low, high = params['input_gain_min'], params['input_gain_max']
        if low > high:
            raise ConfigError(f'key {where + ".input_gain_min"!r} must not exceed '
                              f'input_gain_max ({low} > {high})')
        if not low <= params['input_gain_initial'] <= high:
            raise ConfigError(f'key {where + ".input_gain_initial"!r} = '
                              f'{params["input_gain_initial"]} is outside [input_gain_min, '
                              f'input_gain_max]')
        # the sampling conditions first: cheap, they refuse most bad sets before the L1
        # condition's integration (a second-order one takes a while) is run at all
        try:
            failed = [c for c in sampling_for(params) if not c.satisfied]
            if failed and not params['allow_unstable']:
                text = '; '.join(f'{c.name}: {c.meaning} = {c.value:.4g} >= {c.limit:g}'
                                 for c in failed)
                raise ConfigError(
                    f'{where}: a sampling condition fails at T = {params["control_period"]} '
                    f's: {text}; lower k, gamma or input_gain_max, or set '
                    f'{where}.allow_unstable: true')
            condition = condition_for(params)
        except ConfigError:
            raise
        except (ValueError, ArithmeticError) as error:  # numpy's LinAlgError included
            raise ConfigError(f'{where}: the L1 conditions cannot be evaluated for these '
                              f'parameters: {error}') from error
        if not condition.satisfied and not params['allow_unstable']:
            raise ConfigError(
                f'{where}: the L1 stability condition fails: ||G||_L1 L = '
                f'{condition.product:.4f} >= 1 (at gamma = {condition.worst_gamma:.3g}); '
                f'lower theta_max or raise k, or set {where}.allow_unstable: true')
        self._condition = condition

    def _configure(self, params: dict, keep_state: bool) -> None:
        order = params['order']
        am, b, scale = scaled_model(params)
        self._am = am
        self._am_inverse = np.linalg.inv(am)
        self._pole = float(am[0, 0]) if order == 1 else None
        self._b = b
        self._theta_scale = scale
        self._kg = 1.0 / static_gain(am, b)  # Eq. 35: -1 / (C Am^-1 B)
        p_matrix = solve_continuous_lyapunov(am.T, -params['q'] * np.eye(order))
        self._pb = p_matrix @ self._b
        self._discrete: dict[int, tuple[np.ndarray, float]] = {}
        x_hat = getattr(self, '_x_hat', None)  # None before the first reset
        if keep_state and x_hat is not None and len(x_hat) == order:
            self._gamma_hat = min(max(self._gamma_hat, params['input_gain_min']),
                                  params['input_gain_max'])
            self._theta_hat = np.clip(self._theta_hat, -params['theta_max'],
                                      params['theta_max'])
            self._theta_abs = float(np.max(np.abs(self._theta_hat)))
            self._sigma_hat = min(max(self._sigma_hat, -params['sigma_max']),
                                  params['sigma_max'])
        elif keep_state:
            self._reset_law()

    @property
    def condition(self) -> L1Condition:
        """Return the L1 stability condition of the current parameters."""
        return self._condition

    def _reset_law(self) -> None:
        order = self.params['order']
        self._gamma_hat = self.params['input_gain_initial']
        self._theta_hat = np.zeros(order)
        self._theta_abs = 0.0   # max |theta_hat_i|, for pinned()
        self._sigma_hat = 0.0
        self._x_hat = None
        self._u = 0.0
        self._velocity = 0.0
        self._previous_y = None
        self._x_tilde = np.full(order, math.nan)

    def _zoh(self, dt: float) -> tuple[np.ndarray, np.ndarray]:
        if self._pole is not None:
            # first order: exact in closed form, cheaper than any cache
            decay = math.exp(self._pole * dt)
            return np.array([[decay]]), np.array([(decay - 1.0) / self._pole * self._b[0]])
        key = round(dt / _DT_QUANTUM)
        cached = self._discrete.get(key)
        if cached is None:
            period = key * _DT_QUANTUM
            ad = expm(self._am * period)
            if len(self._discrete) > 64:
                self._discrete.clear()
            cached = self._discrete[key] = (ad, period)
        ad, period = cached
        rest = dt - period
        if rest != 0.0:
            # exp(Am dt) = exp(Am T_q) exp(Am rest), |Am rest| <= 5e-5 |Am|: four terms
            step = self._am * rest
            ad = ad @ (np.eye(len(ad)) + step @ (np.eye(len(ad)) + step @ (
                np.eye(len(ad)) + step / 3.0) / 2.0))
        bd = self._am_inverse @ ((ad - np.eye(len(ad))) @ self._b)
        return ad, bd

    def _state(self, measurement: float, dt: float | None, prime: bool) -> tuple[np.ndarray,
                                                                               float]:
        if self.params['order'] == 1:
            return np.array([measurement]), 0.0
        if prime or dt is None or self._previous_y is None:
            velocity = 0.0
        else:
            rate = (measurement - self._previous_y) / dt
            tau = self.params['velocity_tau']
            a = math.exp(-dt / tau) if tau > 0.0 else 0.0
            velocity = a * self._velocity + (1.0 - a) * rate
        return np.array([measurement, velocity]), velocity

    def _initialize(self, reference: float, measurement: float, command: float) -> None:
        x, velocity = self._state(measurement, None, True)
        self._x_hat = x.copy()
        self._x_tilde = np.zeros_like(x)
        self._velocity = velocity
        self._previous_y = measurement
        self._u = command
        limit = self.params['sigma_max']
        rest = (self._kg * reference - self._gamma_hat * command
                - self._theta_scale * float(self._theta_hat @ x))
        self._sigma_hat = min(max(rest, -limit), limit)

    def _step(self, reference: float, measurement: float, dt: float, prime: bool) -> float:
        if self._pole is not None:
            return self._step_first_order(reference, measurement, dt, prime)
        p = self.params
        x, velocity = self._state(measurement, dt, prime)
        if prime or self._x_hat is None:
            # first sample, or the first after a hold: restart the predictor on the
            # measurement (no prediction-error kick across the gap)
            self._x_hat = x.copy()
            if self._last_command is not None:
                self._u = self._last_command
        x_tilde = self._x_hat - x
        s = float(x_tilde @ self._pb)
        rate, eps = p['gamma'], p['projection_epsilon']
        u = self._u
        gamma_hat = self._gamma_hat + dt * rate * project_interval(
            self._gamma_hat, -s * u, p['input_gain_min'], p['input_gain_max'], eps)
        gamma_hat = min(max(gamma_hat, p['input_gain_min']), p['input_gain_max'])
        theta_hat = self._theta_hat.copy()
        scale = self._theta_scale
        for i in range(len(theta_hat)):
            theta_hat[i] += dt * rate * project_interval(
                theta_hat[i], -s * scale * x[i], -p['theta_max'], p['theta_max'], eps)
        theta_hat = np.clip(theta_hat, -p['theta_max'], p['theta_max'])
        sigma_hat = self._sigma_hat + dt * rate * project_interval(
            self._sigma_hat, -s, -p['sigma_max'], p['sigma_max'], eps)
        sigma_hat = min(max(sigma_hat, -p['sigma_max']), p['sigma_max'])
        # tentative until _commit: a hold (non-finite result) leaves the state untouched
        self._pending = (gamma_hat, theta_hat, sigma_hat, x_tilde, x, velocity, measurement, dt)
        eta_hat = gamma_hat * u + scale * float(theta_hat @ x) + sigma_hat
        return u - dt * p['k'] * (eta_hat - self._kg * reference)

    def _step_first_order(self, reference: float, y: float, dt: float, prime: bool) -> float:
        """Do :meth:`_step` for order 1 on floats: the state is the angle alone.

        Each array operation of the general step is, on one element, the same single float
        operation, done here without numpy's per-call cost: the same numbers come out.
        """
        p = self.params
        if prime or self._x_hat is None:
            self._x_hat = np.array([y])
            if self._last_command is not None:
                self._u = self._last_command
        x_tilde = float(self._x_hat[0]) - y
        s = x_tilde * float(self._pb[0])
        rate, eps = p['gamma'], p['projection_epsilon']
        u = self._u
        gamma_hat = self._gamma_hat + dt * rate * project_interval(
            self._gamma_hat, -s * u, p['input_gain_min'], p['input_gain_max'], eps)
        gamma_hat = min(max(gamma_hat, p['input_gain_min']), p['input_gain_max'])
        scale, bound = self._theta_scale, p['theta_max']
        theta = float(self._theta_hat[0])
        theta += dt * rate * project_interval(theta, -s * scale * y, -bound, bound, eps)
        theta = min(max(theta, -bound), bound)
        sigma_hat = self._sigma_hat + dt * rate * project_interval(
            self._sigma_hat, -s, -p['sigma_max'], p['sigma_max'], eps)
        sigma_hat = min(max(sigma_hat, -p['sigma_max']), p['sigma_max'])
        self._pending = (gamma_hat, theta, sigma_hat, x_tilde, y, 0.0, y, dt)
        eta_hat = gamma_hat * u + scale * (theta * y) + sigma_hat
        return u - dt * p['k'] * (eta_hat - self._kg * reference)

    def _commit(self, command: float, raw: float) -> None:
        if self._pole is not None:
            self._commit_first_order(command)
            return
        (self._gamma_hat, self._theta_hat, self._sigma_hat, self._x_tilde, x, self._velocity,
         self._previous_y, dt) = self._pending
        self._theta_abs = float(np.max(np.abs(self._theta_hat)))
        self._u = command
        ad, bd = self._zoh(dt)
        drive = (self._gamma_hat * command + self._theta_scale * float(self._theta_hat @ x)
                 + self._sigma_hat)
        self._x_hat = ad @ self._x_hat + bd * drive

    def _commit_first_order(self, command: float) -> None:
        """Do :meth:`_commit` for order 1 on floats (see :meth:`_step_first_order`)."""
        pole, x_hat = self._pole, self._x_hat
        if pole is None or x_hat is None:  # order 1 only, after the step that set x_hat
            raise RuntimeError('l1: a first-order commit without a first-order step')
        (self._gamma_hat, theta, self._sigma_hat, x_tilde, y, self._velocity,
         self._previous_y, dt) = self._pending
        self._theta_hat = np.array([theta])
        self._theta_abs = abs(theta)
        self._x_tilde = np.array([x_tilde])
        self._u = command
        ad = math.exp(pole * dt)
        bd = (ad - 1.0) / pole * float(self._b[0])
        drive = self._gamma_hat * command + self._theta_scale * (theta * y) + self._sigma_hat
        self._x_hat = np.array([ad * float(x_hat[0]) + bd * drive])

    def _law_state(self) -> dict[str, float]:
        state = {'gamma_hat': self._gamma_hat, 'sigma_hat': self._sigma_hat,
                 'filter_state': self._u}
        for i, value in enumerate(self._theta_hat):
            state[f'theta_hat_{i}'] = float(value)
        for i, value in enumerate(self._x_tilde):
            state[f'prediction_error_{i}'] = float(value)
        return state

    def pinned(self) -> bool:
        """Return whether gamma_hat, a theta_hat or sigma_hat sits at its bound."""
        p = self.params
        return (not p['input_gain_min'] < self._gamma_hat < p['input_gain_max']
                or self._theta_abs >= p['theta_max'] or abs(self._sigma_hat) >= p['sigma_max'])


@twin_of(L1Adaptive)
class _L1AdaptiveBatch(BatchLaw):
    """:class:`L1Adaptive` of order 1 over a batch; estimates (gamma, theta, sigma) are rows."""

    STATE = ('estimates', 'x_hat', 'u')

    def __init__(self, controllers, dt):
        super().__init__(controllers, dt)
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
        self.project = IntervalProjection(self.low, self.high, np.array([eps, eps, eps]))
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
        self.estimates[2] = clip(rest, self.low[2], self.high[2], ARRAYS)

    def step(self, r, y, dt):
        s = (self.x_hat - y) * self.pb
        regressor = self.regressor
        regressor[0] = self.u
        np.multiply(self.scale, y, out=regressor[1])
        estimates = self.estimates
        rate = regressor * -s
        estimates = clip(estimates + self.step_size * self.project(estimates, rate),
                         self.low, self.high, ARRAYS)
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


def condition_for(params: Mapping[str, Any]) -> L1Condition:
    """Return the L1 stability condition of a validated ``l1`` parameter dictionary."""
    return _condition(params['order'], params['settling_time'], params['psi'], params['k'],
                      params['input_gain_min'], params['input_gain_max'], params['theta_max'])


@functools.lru_cache(maxsize=256)
def _condition(order: int, settling_time: float, psi: float, k: float, gamma_low: float,
               gamma_high: float, theta_max: float) -> L1Condition:
    am, b = reference_model(order, settling_time, psi)
    return l1_condition(am, b, k, gamma_low, gamma_high, order * theta_max)


def scaled_model(params: Mapping[str, Any]) -> tuple[np.ndarray, np.ndarray, float]:
    """Return ``(Am, B, s0)``: the reference model the law runs, and the theta scale.

    First order: ``B`` as in Eq. 37 and scale 1. Second order: ``B / s0`` (unit static gain
    from ``gamma u`` to the angle) and ``s0``, so that ``theta_hat'x`` keeps the model's units.
    """
    am, b = reference_model(params['order'], params['settling_time'], params['psi'])
    b = b[:, 0]
    if params['order'] == 1:
        return am, b, 1.0
    s0 = static_gain(am, b)
    return am, b / s0, s0


def sampling_for(params: Mapping[str, Any]) -> list[SamplingCondition]:
    """Return the sampling conditions of a validated ``l1`` parameter dictionary.

    The regressor bound takes the angle and the command within the command limits (the
    joint follows its command) and the angular velocity (second order) within the command
    rate limit, or the limits' span per period when there is none.
    """
    am, b, scale = scaled_model(params)
    period = params['control_period']
    reach = max(abs(params['command_min']), abs(params['command_max']))
    bound = 1.0 + reach ** 2 + (scale * reach) ** 2
    if params['order'] == 2:
        rate = params['command_rate_max'] or (params['command_max']
                                              - params['command_min']) / period
        bound += (scale * rate) ** 2
    return sampling_conditions(am, b, params['q'], params['k'], params['input_gain_max'],
                               params['gamma'], period, bound)
