"""The projection operator of the L1 adaptive laws (Hovakimyan & Cao, Appendix B).

For a parameter ``theta`` kept in a ball of radius ``theta_max`` with tolerance ``eps``::

    f(theta) = ((eps + 1) theta'theta - theta_max^2) / (eps theta_max^2)
    grad f   = 2 (eps + 1) theta / (eps theta_max^2)
    Proj(theta, y) = y - (grad f grad f' / |grad f|^2) y f(theta)   if f > 0 and y' grad f > 0
                   = y                                              otherwise

``f = 0`` on the ball of radius ``theta_max / sqrt(1 + eps)`` and ``f = 1`` on the ball of
radius ``theta_max``: inside the first the adaptation is untouched; between the two its
outward component is scaled down by ``1 - f``, reaching zero on the boundary, so the
continuous-time estimate never leaves the ball. (A widely copied implementation drops the
``(eps + 1)`` factor, which moves both balls.) A parameter bounded in ``[low, high]`` is
projected about the interval's centre with ``theta_max = (high - low) / 2``. After each Euler
step the discrete estimate is clipped to the bounds, since a finite step can overshoot.
:class:`IntervalProjection` is :func:`project_interval` over numpy columns (fixed bounds).
"""

import numpy as np


def projection_function(theta: np.ndarray, theta_max: float, eps: float) -> float:
    """Return ``f(theta)`` of the projection operator (0 on the inner ball, 1 on the bound)."""
    theta = np.asarray(theta, dtype=float)
    return float(((eps + 1.0) * theta @ theta - theta_max ** 2) / (eps * theta_max ** 2))


def project(theta: np.ndarray, y: np.ndarray, theta_max: float, eps: float) -> np.ndarray:
    """Return ``Proj(theta, y)`` for the ball of radius ``theta_max`` (see module doc)."""
    theta = np.asarray(theta, dtype=float)
    y = np.asarray(y, dtype=float)
    f = projection_function(theta, theta_max, eps)
    grad = 2.0 * (eps + 1.0) * theta / (eps * theta_max ** 2)
    outward = float(y @ grad)
    if f > 0.0 and outward > 0.0:
        return y - grad * (outward / float(grad @ grad)) * f
    return y


def project_interval(value: float, rate: float, low: float, high: float, eps: float) -> float:
    """Return ``Proj`` for a scalar estimate kept in ``[low, high]``."""
    centre = 0.5 * (low + high)
    half_width = 0.5 * (high - low)
    shifted = value - centre
    f = ((eps + 1.0) * shifted * shifted - half_width ** 2) / (eps * half_width ** 2)
    if f > 0.0 and rate * shifted > 0.0:
        # scalar case: grad f grad f' / |grad f|^2 = 1
        return rate * (1.0 - f)
    return rate


class IntervalProjection:
    """:func:`project_interval` element by element, for fixed bounds (the batch's L1 twin)."""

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
