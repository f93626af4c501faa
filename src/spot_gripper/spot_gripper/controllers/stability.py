"""The L1 stability condition of paper Eqs. 47-51: ``||G(s)||_L1 L < 1``.

    C(s) = k gamma D(s) / (1 + k gamma D(s))          (47), here D(s) = 1/s
    L = max over Theta of ||theta||_1                  (49)
    H(s) = (sI - Am)^-1 B                              (50)
    G(s) = H(s) (1 - C(s))                             (51)

``||G||_L1`` is the induced L-infinity gain: the largest, over the rows of ``G``, of the
integral of the absolute impulse response. It is computed numerically from the impulse
response of a state-space realisation of ``G`` (with ``D = 1/s``, ``1 - C(s) = s / (s + k
gamma)``), sampled exactly by matrix exponentials and integrated by the trapezoidal rule over
forty time constants of the slowest pole. The step is fine against the fastest pole only as
long as that pole's mode lives (it is below e^-40 after forty of its time constants); the
integral then goes on in segments, each on a step fine against the fastest mode still alive.
So the work is bounded by the number of poles, never by how far apart they are: a stiff
model (``k = 1e4``, ``t_s = 0.01 s``) costs what the paper's does, where one step for the
whole response needed billions of samples.

The condition must hold for every ``gamma`` in ``[gamma_l, gamma_u]`` (Eq. 47); the check
takes the worst case over a logarithmic grid of the interval and its end points. For a first
order ``Am = -am, B = 1`` the closed form ``||G||_L1 = (2 / (k gamma)) r^(-r / (r - 1))``,
``r = am / (k gamma)`` (0.5 for am = 2, k gamma = 1) is used; the integration agrees with it.

The paper's ``||G||_L1 L = 0.9091`` (t_s = 2, psi = 1/9) is reproduced by one reading only: a
second-order companion ``Am`` with poles ``-4/t_s = -2`` and ``-4/(t_s psi) = -18``, ``k = 1``,
``gamma = 1`` and ``L = 10`` (``||G||_L1 = 0.090914``). The paper never states ``L``, so that
reading is plausible, not confirmed.
"""

from dataclasses import dataclass
import functools
import math

import numpy as np
from scipy.linalg import expm, solve_continuous_lyapunov

_BLOCK = 256  # a power of two (the block's powers are built by doubling)
#: A mode of decay rate r is below e^-40 of its start after this many time constants 1/r.
_LIFETIMES = 40.0
#: The step is at most this fraction of the time constant of the fastest mode still alive.
_STEP_FRACTION = 0.02
#: The most samples one evaluation may take (a bound on memory and time whatever the model).
_MAX_SAMPLES = 1_000_000


def companion_matrix(poles: np.ndarray | list[float]) -> np.ndarray:
    """Return the companion-form ``Am`` (last row the negated coefficients) with ``poles``."""
    coefficients = np.real(np.poly(np.asarray(poles, dtype=complex)))  # s^n + a1 s^(n-1) ...
    order = len(coefficients) - 1
    am = np.zeros((order, order))
    if order > 1:
        am[:-1, 1:] = np.eye(order - 1)
    am[-1, :] = -coefficients[:0:-1]
    return am


def reference_model(order: int, settling_time: float, psi: float) -> tuple[np.ndarray,
                                                                          np.ndarray]:
    """Return ``(Am, B)`` of the reference model from the paper's ``t_s`` and ``psi``.

    First order: ``Am = -4 / t_s``. Second order: poles ``-4 / t_s`` and ``-4 / (t_s psi)``.
    ``B`` is the last unit vector.
    """
    base = -4.0 / settling_time
    poles = [base] if order == 1 else [base, base / psi]
    am = companion_matrix(poles)
    b = np.zeros((order, 1))
    b[-1, 0] = 1.0
    return am, b


def g_l1_norm(am: np.ndarray, b: np.ndarray, k_gamma: float, samples: int = 10_000) -> float:
    """Return ``||G||_L1`` for ``G = (sI - Am)^-1 B (1 - C)``, ``C = k gamma / (s + k gamma)``.

    A first-order model has it in closed form (:func:`first_order_g_l1_norm`, exact and
    instant: a run-time set of a first-order law's gains does not hold its loop up); any
    other is integrated (:func:`integrated_g_l1_norm`).
    """
    am = np.atleast_2d(np.asarray(am, dtype=float))
    b = np.asarray(b, dtype=float).reshape(-1)
    if am.shape == (1, 1) and b.shape == (1,) and am[0, 0] < 0.0:
        return first_order_g_l1_norm(-float(am[0, 0]), float(b[0]), k_gamma)
    return integrated_g_l1_norm(am, b, k_gamma, samples)


def first_order_g_l1_norm(am: float, b: float, k_gamma: float) -> float:
    """Return ``||G||_L1`` of ``G = b / (s + am) * s / (s + k gamma)`` (``am``, ``k gamma`` > 0).

    ``|b| (2 / (k gamma)) r^(-r / (r - 1))`` with ``r = am / (k gamma)``; ``r = 1`` is its
    limit, ``|b| (2 / (k gamma)) / e``. Raises ``ValueError`` for a model that is not finite.
    """
    if not (math.isfinite(am) and math.isfinite(b) and math.isfinite(k_gamma)
            and am > 0.0 and k_gamma > 0.0):
        raise ValueError(f'the L1 condition needs a finite, stable model, got am = {am!r}, '
                         f'k gamma = {k_gamma!r}')
    r = am / k_gamma
    factor = math.exp(-1.0) if r == 1.0 else r ** (-r / (r - 1.0))
    return float(abs(b) * 2.0 / k_gamma * factor)


def integrated_g_l1_norm(am: np.ndarray, b: np.ndarray, k_gamma: float,
                         samples: int = 10_000) -> float:
    """Return ``||G||_L1`` of :func:`g_l1_norm` from the sampled impulse response.

    ``samples`` is the resolution over the whole response (each segment's step at most its
    share of it); the fast poles' segments add at most ``_LIFETIMES / _STEP_FRACTION`` samples
    each. Raises ``ValueError`` for a model that is not finite, or whose poles oscillate so
    much faster than they decay that it would take more than ``_MAX_SAMPLES``.
    """
    am = np.atleast_2d(np.asarray(am, dtype=float))
    b = np.asarray(b, dtype=float).reshape(-1, 1)
    n = am.shape[0]
    # state [x, z]: z' = -kg z + v, w = v - kg z (= (1 - C) v), x' = Am x + B w
    a = np.zeros((n + 1, n + 1))
    a[:n, :n] = am
    a[:n, n] = -k_gamma * b[:, 0]
    a[n, n] = -k_gamma
    if not np.all(np.isfinite(a)):
        raise ValueError(f'the L1 condition needs a finite model, got k gamma = {k_gamma!r}')
    poles = np.linalg.eigvals(a)
    decay = -np.real(poles)
    if not np.all(decay > 0.0):
        return float('inf')
    speed = np.abs(poles)  # a step fine against a pole's oscillation as well as its decay
    lives = _LIFETIMES / decay  # when each mode is below e^-40: the segments' ends
    t_end = lives.max()
    # the impulse response of x is e^{At} b_v restricted to the first n components; one
    # matrix exponential, for the finest step: each later segment's step doubles it as
    # often as the modes still alive allow (phi squared)
    state = np.concatenate([b[:, 0], [1.0]])
    integral = np.zeros(n)
    t, total, step = 0.0, 0, 0.0
    phi = np.eye(n + 1)
    for end in np.unique(lives):
        if t >= end:
            continue
        alive = speed[lives > t].max()
        wanted = min(_STEP_FRACTION / alive, t_end / samples)
        if not step:
            step, phi = wanted, expm(a * wanted)
        while 2.0 * step <= wanted:
            step, phi = 2.0 * step, phi @ phi
        count = int(np.ceil((end - t) / step))
        total += count
        if total > _MAX_SAMPLES:
            raise ValueError(f'the L1 condition cannot be evaluated for poles {poles}: they '
                             'oscillate too fast for how slowly they decay')
        response, state = _response(phi, state, count)
        integral += np.trapezoid(np.abs(response[:, :n]), dx=step, axis=0)
        t += count * step
    return float(integral.max())


def _response(phi: np.ndarray, state: np.ndarray,
              count: int) -> tuple[np.ndarray, np.ndarray]:
    """Return ``phi^k state`` for k = 0..count (rows) and the last of them."""
    # phi^0 .. phi^(_BLOCK - 1) by doubling: the first half times phi^half gives the second
    powers = np.empty((_BLOCK, len(phi), len(phi)))
    powers[0] = np.eye(len(phi))
    square, filled = phi, 1
    while filled < _BLOCK:
        powers[filled:2 * filled] = powers[:filled] @ square
        square, filled = square @ square, 2 * filled
    jump = square  # phi^_BLOCK (_BLOCK a power of two)
    blocks = []
    for _ in range(int(np.ceil((count + 1) / _BLOCK))):
        blocks.append(powers @ state)
        state = jump @ state
    response = np.concatenate(blocks)[:count + 1]
    return response, response[-1]


@dataclass(frozen=True)
class L1Condition:
    """The L1 stability condition for one configuration."""

    g_norm: float        # ||G||_L1 at the worst gamma
    lipschitz: float     # L = max ||theta||_1
    product: float       # ||G||_L1 L
    worst_gamma: float   # the input gain at which the product is largest
    satisfied: bool      # product < 1

    def as_dict(self) -> dict[str, float | bool]:
        """Return the fields as a plain dictionary."""
        return {'g_l1_norm': self.g_norm, 'L': self.lipschitz, 'product': self.product,
                'worst_gamma': self.worst_gamma, 'satisfied': self.satisfied}


def l1_condition(am: np.ndarray, b: np.ndarray, k: float, gamma_low: float,
                 gamma_high: float, lipschitz: float, grid: int = 24) -> L1Condition:
    """Return the condition ``||G||_L1 L < 1`` at the worst ``gamma`` in the interval."""
    if gamma_low <= 0.0:
        raise ValueError(f'the input-gain lower bound must be > 0, got {gamma_low}')
    if gamma_high > gamma_low:
        gammas = np.unique(np.concatenate([np.geomspace(gamma_low, gamma_high, grid),
                                           [gamma_low, gamma_high]]))
    else:
        gammas = np.array([gamma_low])
    norms = [g_l1_norm(am, b, k * g) for g in gammas]
    worst = int(np.argmax(norms))
    product = norms[worst] * lipschitz
    return L1Condition(norms[worst], lipschitz, product, float(gammas[worst]), product < 1.0)


@dataclass(frozen=True)
class SamplingCondition:
    """One condition the law's discretisation at period ``T`` needs: ``value < limit``."""

    name: str        # 'filter' or 'estimator'
    value: float
    limit: float
    satisfied: bool
    meaning: str     # what the value is, in words

    def as_dict(self) -> dict[str, float | bool | str]:
        """Return the fields as a plain dictionary."""
        return {'name': self.name, 'value': self.value, 'limit': self.limit,
                'satisfied': self.satisfied, 'meaning': self.meaning}


def sampling_conditions(am: np.ndarray, b: np.ndarray, q: float, k: float, gamma_high: float,
                        adaptation_rate: float, period: float,
                        regressor_bound: float) -> list[SamplingCondition]:
    """Return the discrete-time conditions of the sampled L1 law (see :mod:`.l1`).

    - ``filter``: the filter ``D(s) = 1/s`` is integrated by forward Euler,
      ``u_k = u_(k-1) - T k (gamma_hat u_(k-1) + ...)``: its pole ``1 - k gamma T`` lies in
      the unit circle for every ``gamma`` up to ``gamma_high`` only if
      ``k gamma_high T < 2`` (beyond, the command alternates and grows until it rides the
      rate limit).
    - ``estimator``: the predictor advances exactly (zero-order hold) but the estimates take
      Euler steps; along the regressor ``phi`` the prediction error and the estimate error
      form the loop ``x~+ = Ad x~ + Bd xi+``, ``xi+ = xi - g (P B)' x~`` with
      ``g = T Gamma |phi|^2``, stable only below a critical ``g``. The value is
      ``g`` at ``|phi|^2 = regressor_bound`` over that critical ``g``.
    """
    am = np.atleast_2d(np.asarray(am, dtype=float))
    b = np.asarray(b, dtype=float).reshape(-1)
    filter_value = k * gamma_high * period
    step = period * adaptation_rate * regressor_bound
    critical = critical_adaptation_step(am, b, q, period)
    return [
        SamplingCondition('filter', filter_value, 2.0, filter_value < 2.0,
                          'k gamma_max T'),
        SamplingCondition('estimator', step / critical, 1.0, step < critical,
                          f'T Gamma |phi|^2 (|phi|^2 <= {regressor_bound:.3g}) over its '
                          f'stability limit {critical:.4g}'),
    ]


def critical_adaptation_step(am: np.ndarray, b: np.ndarray, q: float, period: float) -> float:
    """Return the smallest ``g = T Gamma |phi|^2`` at which the estimator loop is unstable.

    The loop is ``[x~; xi]+ = M(g) [x~; xi]``, ``M = [[Ad - g Bd (PB)', Bd], [-g (PB)', 1]]``
    (see :func:`sampling_conditions`); its spectral radius is below 1 for small ``g > 0``.
    """
    am = np.atleast_2d(np.asarray(am, dtype=float))
    b = np.asarray(b, dtype=float).reshape(-1)
    # a tuner builds the law for every candidate: the same model gives the same limit
    return _critical_step(tuple(map(tuple, am.tolist())), tuple(b.tolist()), float(q),
                          float(period))


@functools.lru_cache(maxsize=512)
def _critical_step(am_rows: tuple, b_values: tuple, q: float, period: float) -> float:
    am = np.array(am_rows, dtype=float)
    b = np.array(b_values, dtype=float)
    n = am.shape[0]
    ad = expm(am * period)
    bd = np.linalg.solve(am, (ad - np.eye(n)) @ b)
    pb = solve_lyapunov(am, q) @ b

    def unstable(g: float) -> bool:
        loop = np.zeros((n + 1, n + 1))
        loop[:n, :n] = ad - g * np.outer(bd, pb)
        loop[:n, n] = bd
        loop[n, :n] = -g * pb
        loop[n, n] = 1.0
        return float(np.max(np.abs(np.linalg.eigvals(loop)))) >= 1.0

    low, high = 0.0, 1.0
    while not unstable(high):
        low, high = high, high * 4.0
        if high > 1e12:
            return math.inf
    for _ in range(60):
        mid = 0.5 * (low + high)
        low, high = (low, mid) if unstable(mid) else (mid, high)
    return high


def solve_lyapunov(am: np.ndarray, q: float) -> np.ndarray:
    """Return ``P`` with ``Am' P + P Am = -q I``."""
    return solve_continuous_lyapunov(np.asarray(am).T, -q * np.eye(len(am)))


def static_gain(am: np.ndarray, b: np.ndarray) -> float:
    """Return the reference model's static gain from its input to the angle, ``-C Am^-1 B``."""
    am = np.atleast_2d(np.asarray(am, dtype=float))
    return float(-np.linalg.solve(am, np.asarray(b, dtype=float).reshape(-1))[0])
