"""``pid``: the paper's baseline PID (Sec. V.B.3: Kp 0.5, Ki 0.9, Kd 0.15).

As the paper ran it, the PID output is the whole command: ``u = Kp e + Ki int(e) + Kd de/dt``
with ``e = r - y`` (radians). With ``feedforward: true`` the command is
``u = r + PID`` instead (the reference passed through plus a PID correction), which tracks far
better on a CSTM whose static gain is close to 1; it is not what the paper ran, so it is off by
default.

Discretisation (per sample of length ``dt``):

- integral: forward Euler, ``I += Ki e dt``, clamped to ``+-integral_limit`` (rad) and not
  integrated while the command is saturated in the direction the increment pushes
  (conditional integration, anti-windup);
- derivative: backward difference of the error (or of ``-y`` with
  ``derivative_on: measurement``, which avoids a kick at reference steps), low-passed by a
  first-order filter of time constant ``derivative_tau`` (s), discretised exactly
  (``a = exp(-dt / tau)``). The first sample after a start or a gap has no difference and
  contributes no derivative.

Its vectorised twin (``Pid.twin``) is the batch simulator's PID, and the supervisor's
fallback there.
"""

import math

import numpy as np

from spot_gripper.controllers.base import BatchLaw, Controller, saturated_against, twin_of
from spot_gripper.controllers.rules import ARRAYS, clip
from spot_gripper.schema import ParamSpec


class Pid(Controller):
    """PID with derivative filter, integral clamp and conditional-integration anti-windup."""

    kind = 'pid'
    retune_bumpless = True
    # bounded by what a loop of joint angles in radians can use: a gain that turns a
    # milliradian of error into more than the command range is no gain but a switch
    SPECS = {
        'kp': ParamSpec(float, 0.5, 'proportional gain (rad/rad); at most 100', minimum=0.0,
                        maximum=100.0),
        'ki': ParamSpec(float, 0.9, 'integral gain (1/s); at most 1000', minimum=0.0,
                        maximum=1000.0),
        'kd': ParamSpec(float, 0.15, 'derivative gain (s); at most 100', minimum=0.0,
                        maximum=100.0),
        'derivative_tau': ParamSpec(float, 0.3, 'time constant of the derivative low-pass '
                                    'filter (s); 0 uses the raw difference; at most 10 s',
                                    minimum=0.0, maximum=10.0),
        'derivative_on': ParamSpec(str, 'error', 'differentiate the error or the measurement '
                                   '(no kick on reference steps)',
                                   choices=('error', 'measurement')),
        'integral_limit': ParamSpec(float, 1.5, 'bound on the integral term |Ki int e| (rad); '
                                    'at most 4 pi, twice the widest command range',
                                    minimum=0.0, maximum=4.0 * math.pi),
        'feedforward': ParamSpec(bool, False, 'command = reference + PID instead of PID alone '
                                 '(not the paper\'s configuration)'),
    }

    def _reset_law(self) -> None:
        self._integral = 0.0
        self._derivative = 0.0
        self._previous: float | None = None
        self._error = math.nan
        self._pending: tuple[float, float, float | None] = (0.0, 0.0, None)

    def _configure(self, params: dict, keep_state: bool) -> None:
        if keep_state:
            limit = params['integral_limit']
            self._integral = min(max(self._integral, -limit), limit)

    def _initialize(self, reference: float, measurement: float, command: float) -> None:
        error = reference - measurement
        base = reference if self.params['feedforward'] else 0.0
        limit = self.params['integral_limit']
        self._integral = min(max(command - base - self.params['kp'] * error, -limit), limit)
        self._derivative = 0.0
        self._previous = error if self.params['derivative_on'] == 'error' else -measurement
        self._error = error

    def _step(self, reference: float, measurement: float, dt: float, prime: bool) -> float:
        p = self.params
        error = reference - measurement
        signal = error if p['derivative_on'] == 'error' else -measurement
        if prime or self._previous is None:
            derivative = 0.0
        else:
            rate = (signal - self._previous) / dt
            tau = p['derivative_tau']
            a = math.exp(-dt / tau) if tau > 0.0 else 0.0
            derivative = a * self._derivative + (1.0 - a) * rate
        increment = p['ki'] * error * dt
        limit = p['integral_limit']
        integral = min(max(self._integral + increment, -limit), limit)
        self._pending = (integral, derivative, signal)
        self._increment = increment
        self._error = error
        base = reference if p['feedforward'] else 0.0
        return base + p['kp'] * error + integral + p['kd'] * derivative

    def _commit(self, command: float, raw: float) -> None:
        integral, derivative, signal = self._pending
        if not saturated_against(command, raw, self._increment):
            self._integral = integral
        self._derivative = derivative
        self._previous = signal

    def _law_state(self) -> dict[str, float]:
        return {'error': self._error, 'integral': self._integral,
                'derivative': self._derivative}

    def pinned(self) -> bool:
        """Return whether the integral term sits at ``integral_limit``."""
        return abs(self._integral) >= self.params['integral_limit']


@twin_of(Pid)
class _PidBatch(BatchLaw):
    """:class:`Pid` over a batch of trials."""

    STATE = ('integral', 'derivative', 'previous')

    def __init__(self, controllers, dt):
        super().__init__(controllers, dt)
        self.kp, self.ki, self.kd = (self.column(k) for k in ('kp', 'ki', 'kd'))
        self.limit = self.column('integral_limit')
        tau = self.column('derivative_tau')
        self.a = np.array([math.exp(-dt / x) if x > 0.0 else 0.0 for x in tau])
        self.feedforward = np.array([bool(c.params['feedforward']) for c in controllers])
        self.on_error = np.array([c.params['derivative_on'] == 'error' for c in controllers])

    def initialize(self, r, y, command):
        error = r - y
        base = np.where(self.feedforward, r, 0.0)
        self.integral = clip(command - base - self.kp * error, -self.limit, self.limit, ARRAYS)
        self.derivative = np.zeros_like(r)
        self.previous = np.where(self.on_error, error, -y)

    def step(self, r, y, dt):
        error = r - y
        signal = np.where(self.on_error, error, -y)
        rate = (signal - self.previous) / dt
        derivative = self.a * self.derivative + (1.0 - self.a) * rate
        increment = self.ki * error * dt
        integral = clip(self.integral + increment, -self.limit, self.limit, ARRAYS)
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
