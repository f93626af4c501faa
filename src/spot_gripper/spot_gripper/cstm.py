"""The cable-sheath transmission (CSTM): the modified Bouc-Wen model of paper Eqs. 1-3.

    x_out = alpha_x(x_in') x_in + zeta                                   (1)
    alpha_x(v) = (alpha1 e^(2v) + alpha2) / (e^(2v) + 1)                 (2)
    zeta' = A x_in' - nu |x_in'| zeta + delta |x_in'|                    (3)

``x_in`` and ``x_out`` are tendon positions in whatever length unit the parameters were
identified in (Do et al.'s parameters, :data:`DO_ET_AL`, behave like millimetres of tendon).

Eq. 3 is rate-independent: along a monotone input step ``dx`` it integrates exactly to
``zeta <- zeta_inf + (zeta - zeta_inf) exp(-nu |dx|)`` with
``zeta_inf = (A sgn(dx) + delta) / nu``, which :meth:`CstmModel.step` uses, so the update is
unconditionally stable for any sample time. Only ``alpha_x`` needs the input rate, taken as
``dx / dt``.
"""

from dataclasses import dataclass
import math


@dataclass(frozen=True)
class BoucWenParameters:
    """Shape parameters of the modified Bouc-Wen hysteresis (Eqs. 2-3)."""

    alpha1: float
    alpha2: float
    A: float  # noqa: N815 - the paper's symbol
    nu: float
    delta: float

    def __post_init__(self) -> None:
        for name in ('alpha1', 'alpha2', 'nu'):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f'Bouc-Wen parameter {name} must be > 0, got {value!r}')
        for name in ('A', 'delta'):
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f'Bouc-Wen parameter {name} must be finite')

    def as_dict(self) -> dict[str, float]:
        """Return the parameters as a plain dictionary (``alpha1``, ``alpha2``, ...)."""
        return {'alpha1': self.alpha1, 'alpha2': self.alpha2, 'A': self.A, 'nu': self.nu,
                'delta': self.delta}


#: The experimental CSTM of Do et al., used in the paper's Fig. 2 (Sec. II.B).
DO_ET_AL = BoucWenParameters(alpha1=0.8972, alpha2=0.9487, A=-0.8745, nu=5.034, delta=0.1452)


def transition(input_rate: float, alpha1: float, alpha2: float) -> float:
    """Return ``alpha_x`` of Eq. 2 for the input rate, without overflow for large rates."""
    # (a1 e^{2v} + a2) / (e^{2v} + 1) = a2 + (a1 - a2) * logistic(2v)
    z = 2.0 * input_rate
    if z >= 0.0:
        logistic = 1.0 / (1.0 + math.exp(-z))
    else:
        ez = math.exp(z)
        logistic = ez / (1.0 + ez)
    return alpha2 + (alpha1 - alpha2) * logistic


def zeta_update(zeta: float, dx: float, A: float, nu: float, delta: float) -> float:  # noqa: N803
    """Return the hysteresis state after a monotone input step ``dx`` (exact solution of Eq. 3).

    Along ``dx`` of one sign, Eq. 3 reads ``d zeta / d x = A sgn(dx) + delta - nu zeta``
    (with ``|dx| = sgn(dx) dx``), a linear ODE in ``x`` whose solution is
    ``zeta_inf + (zeta - zeta_inf) exp(-nu |dx|)``, ``zeta_inf = (A sgn(dx) + delta) / nu``.
    The plain-float form is the fast path for simulations whose parameters vary per step.
    """
    if dx == 0.0:
        return zeta
    # A sgn(dx), not copysign(A, dx): A may be negative (Do et al.'s is)
    zeta_inf = ((A if dx > 0.0 else -A) + delta) / nu
    return zeta_inf + (zeta - zeta_inf) * math.exp(-nu * abs(dx))


def zeta_step(zeta: float, dx: float, params: BoucWenParameters) -> float:
    """Return the hysteresis state after a monotone input step ``dx`` (exact solution of Eq. 3)."""
    return zeta_update(zeta, dx, params.A, params.nu, params.delta)


class CstmModel:
    """A sampled CSTM: feed input tendon positions, get output tendon positions.

    Parameters
    ----------
    params
        The Bouc-Wen shape; may be replaced per step (a sheath whose bend changes in time).
    x_in
        Initial input position.
    zeta
        Initial hysteresis state.

    """

    def __init__(self, params: BoucWenParameters = DO_ET_AL, x_in: float = 0.0,
                 zeta: float = 0.0) -> None:
        self.params = params
        self._initial = (x_in, zeta)
        self.x_in = x_in
        self.zeta = zeta
        self.input_rate = 0.0

    def reset(self) -> None:
        """Return to the initial input position and hysteresis state."""
        self.x_in, self.zeta = self._initial
        self.input_rate = 0.0

    def output(self) -> float:
        """Return the output position for the current state (Eq. 1)."""
        alpha = transition(self.input_rate, self.params.alpha1, self.params.alpha2)
        return alpha * self.x_in + self.zeta

    def step(self, x_in: float, dt: float, params: BoucWenParameters | None = None) -> float:
        """Advance to input position ``x_in`` over ``dt`` seconds; return the output position."""
        if not dt > 0.0:
            raise ValueError(f'dt must be > 0, got {dt!r}')
        if params is not None:
            self.params = params
        dx = x_in - self.x_in
        self.zeta = zeta_step(self.zeta, dx, self.params)
        self.input_rate = dx / dt
        self.x_in = x_in
        return self.output()
