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
- Start: ``x_hat = x`` (zero prediction error, as Eq. 44 assumes). A bumpless start
  (:meth:`initialize`) also sets ``sigma_hat`` (within its bounds) so that ``eta_hat = kg r``
  at the given command: the integrator then starts at rest instead of drifting.

The L1 stability condition (Eqs. 47-51) is checked when the controller is built: a
configuration that fails it is refused unless ``allow_unstable`` is true.
"""

from collections.abc import Mapping
import functools
import math
from typing import Any

import numpy as np
from scipy.linalg import expm, solve_continuous_lyapunov

from spot_gripper.config import ConfigError
from spot_gripper.controllers.base import Controller, ParamSpec
from spot_gripper.controllers.projection import project_interval
from spot_gripper.controllers.stability import L1Condition, l1_condition, reference_model


class L1Adaptive(Controller):
    """The L1 adaptive controller with a first-order filter ``D(s) = 1/s``."""

    kind = 'l1'
    SPECS = {
        'gamma': ParamSpec(float, 2.5, 'adaptation rate Gamma of Eqs. 39-41', minimum=0.0,
                           min_open=True),
        'k': ParamSpec(float, 1.0, 'filter gain k of Eq. 46 (1/s with D(s) = 1/s)',
                       minimum=0.0, min_open=True),
        'order': ParamSpec(int, 1, 'order of the reference model: 1 (the angle) or 2 (angle '
                           'and angular velocity)', minimum=1, maximum=2),
        'settling_time': ParamSpec(float, 2.0, 'settling time t_s of the reference model (s); '
                                   'dominant pole -4/t_s', minimum=0.0, min_open=True),
        'psi': ParamSpec(float, 1.0 / 9.0, 'pole ratio psi: second pole -4/(t_s psi) (order 2 '
                         'only)', minimum=0.0, maximum=1.0, min_open=True),
        'input_gain_min': ParamSpec(float, 0.5, 'lower bound gamma_l of the input gain, Eq. 31',
                                    minimum=0.0, min_open=True),
        'input_gain_max': ParamSpec(float, 5.0, 'upper bound gamma_u of the input gain, Eq. 31',
                                    minimum=0.0, min_open=True),
        'input_gain_initial': ParamSpec(float, 1.0, 'initial gamma_hat', minimum=0.0,
                                        min_open=True),
        'theta_max': ParamSpec(float, 1.0, 'bound on each |theta_hat_i| (1/s^order); '
                               'L = order * theta_max', minimum=0.0, min_open=True),
        'sigma_max': ParamSpec(float, 2.0, 'bound Delta_o on |sigma_hat|, Eq. 32',
                               minimum=0.0, min_open=True),
        'projection_epsilon': ParamSpec(float, 0.1, 'tolerance eps of the projection operator',
                                        minimum=0.0, min_open=True),
        'q': ParamSpec(float, 1.0, 'Q = q I in the Lyapunov equation Am\'P + P Am = -Q',
                       minimum=0.0, min_open=True),
        'velocity_tau': ParamSpec(float, 0.05, 'time constant of the velocity estimate for '
                                  'order 2 (s)', minimum=0.0),
        'allow_unstable': ParamSpec(bool, False, 'build the controller even when the L1 '
                                    'condition ||G||_L1 L < 1 fails'),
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
        condition = condition_for(params)
        if not condition.satisfied and not params['allow_unstable']:
            raise ConfigError(
                f'{where}: the L1 stability condition fails: ||G||_L1 L = '
                f'{condition.product:.4f} >= 1 (at gamma = {condition.worst_gamma:.3g}); '
                f'lower theta_max or raise k, or set {where}.allow_unstable: true')
        self._condition = condition

    def _configure(self, params: dict, keep_state: bool) -> None:
        order = params['order']
        am, b = reference_model(order, params['settling_time'], params['psi'])
        self._am = am
        self._b = b[:, 0]
        c = np.zeros(order)
        c[0] = 1.0
        self._kg = float(-1.0 / (c @ np.linalg.solve(am, b)[:, 0]))
        p_matrix = solve_continuous_lyapunov(am.T, -params['q'] * np.eye(order))
        self._pb = p_matrix @ self._b
        self._discrete: dict[float, tuple[np.ndarray, np.ndarray]] = {}
        if keep_state and getattr(self, '_x_hat', None) is not None \
                and len(self._x_hat) == order:
            self._gamma_hat = min(max(self._gamma_hat, params['input_gain_min']),
                                  params['input_gain_max'])
            self._theta_hat = np.clip(self._theta_hat, -params['theta_max'],
                                      params['theta_max'])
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
        self._sigma_hat = 0.0
        self._x_hat: np.ndarray | None = None
        self._u = 0.0
        self._velocity = 0.0
        self._previous_y: float | None = None
        self._x_tilde = np.full(order, math.nan)

    def _zoh(self, dt: float) -> tuple[np.ndarray, np.ndarray]:
        key = round(dt, 9)
        cached = self._discrete.get(key)
        if cached is None:
            ad = expm(self._am * dt)
            bd = np.linalg.solve(self._am, (ad - np.eye(len(ad))) @ self._b)
            if len(self._discrete) > 64:
                self._discrete.clear()
            cached = self._discrete[key] = (ad, bd)
        return cached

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
        rest = self._kg * reference - self._gamma_hat * command - float(self._theta_hat @ x)
        self._sigma_hat = min(max(rest, -limit), limit)

    def _step(self, reference: float, measurement: float, dt: float, prime: bool) -> float:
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
        for i in range(len(theta_hat)):
            theta_hat[i] += dt * rate * project_interval(
                theta_hat[i], -s * x[i], -p['theta_max'], p['theta_max'], eps)
        theta_hat = np.clip(theta_hat, -p['theta_max'], p['theta_max'])
        sigma_hat = self._sigma_hat + dt * rate * project_interval(
            self._sigma_hat, -s, -p['sigma_max'], p['sigma_max'], eps)
        sigma_hat = min(max(sigma_hat, -p['sigma_max']), p['sigma_max'])
        # tentative until _commit: a hold (non-finite result) leaves the state untouched
        self._pending = (gamma_hat, theta_hat, sigma_hat, x_tilde, x, velocity, measurement, dt)
        eta_hat = gamma_hat * u + float(theta_hat @ x) + sigma_hat
        return u - dt * p['k'] * (eta_hat - self._kg * reference)

    def _commit(self, command: float, raw: float) -> None:
        (self._gamma_hat, self._theta_hat, self._sigma_hat, self._x_tilde, x, self._velocity,
         self._previous_y, dt) = self._pending
        self._u = command
        ad, bd = self._zoh(dt)
        drive = self._gamma_hat * command + float(self._theta_hat @ x) + self._sigma_hat
        self._x_hat = ad @ self._x_hat + bd * drive

    def _law_state(self) -> dict[str, float]:
        state = {'gamma_hat': self._gamma_hat, 'sigma_hat': self._sigma_hat,
                 'filter_state': self._u}
        for i, value in enumerate(self._theta_hat):
            state[f'theta_hat_{i}'] = float(value)
        for i, value in enumerate(self._x_tilde):
            state[f'prediction_error_{i}'] = float(value)
        return state


def condition_for(params: Mapping[str, Any]) -> L1Condition:
    """Return the L1 stability condition of a validated ``l1`` parameter dictionary."""
    return _condition(params['order'], params['settling_time'], params['psi'], params['k'],
                      params['input_gain_min'], params['input_gain_max'], params['theta_max'])


@functools.lru_cache(maxsize=256)
def _condition(order: int, settling_time: float, psi: float, k: float, gamma_low: float,
               gamma_high: float, theta_max: float) -> L1Condition:
    am, b = reference_model(order, settling_time, psi)
    return l1_condition(am, b, k, gamma_low, gamma_high, order * theta_max)
