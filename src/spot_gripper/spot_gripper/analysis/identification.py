"""Identifying the Bouc-Wen CSTM parameters (Eqs. 1-3) from a command and a joint angle.

The model fitted is the transmission seen from the joint:

    x_in  = r * u                      tendon input, mm (r: moment arm, mm of tendon per rad)
    x_out = CSTM(x_in)                 Eqs. 1-3 (spot_gripper.cstm.CstmModel), mm
    theta = x_out / r + theta0         joint angle, rad

``u`` is the servo command (``actuator_bank/command``, a joint-equivalent angle in rad) and
``theta`` the measured joint angle (``joint_states``, rad). The moment arm ``r`` is not fitted:
in Eq. 3 it is confounded with ``nu`` (``nu |dx| = (nu r) |du|``) and only the rate switch of
Eq. 2 sees it apart, so it is a stated constant (default 10 mm/rad, 1 mm of tendon = 5.73
degrees). The fitted ``alpha1``, ``alpha2``, ``A``, ``delta`` are dimensionless and ``nu`` is
per mm of tendon *for that moment arm*. ``theta0`` (rad) absorbs the angle's zero offset.

The fit is a bounded nonlinear least-squares (:func:`scipy.optimize.least_squares`) on the
simulated angle, from several deterministic starting points; the best one wins. The model is
kinematic (rate-independent apart from Eq. 2): servo and link dynamics in the data show up as
residual, not as parameters.

Accuracy, on Do et al.'s parameters driven by 60 s of a two-sine command around -57 deg at
50 Hz (``test_analysis_identification.py``): noise-free data give all five back to 1e-4
(relative; in practice ~1e-10). With 0.06 deg RMS angle noise and a known angle zero:
``alpha1``, ``alpha2`` within 0.2 %, ``A`` and ``nu`` within 1 %, ``delta`` within 10 %
(seen: 0.02 %, 0.3 %, 6 % at worst over five noise seeds). ``delta`` is the weak one: in steady
loading and unloading ``delta / nu`` only shifts the output, exactly like an angle offset, so
with ``fit_offset`` the two trade off and ``delta`` is known only from the transients.
"""

from collections.abc import Sequence
from dataclasses import dataclass
import math
from typing import TypeAlias

import numpy as np

from spot_gripper.cstm import BoucWenParameters, CstmModel

#: Tendon displacement per joint-equivalent radian (mm/rad) assumed unless stated.
DEFAULT_MOMENT_ARM_MM = 10.0

PARAMETER_NAMES: tuple[str, ...] = ('alpha1', 'alpha2', 'A', 'nu', 'delta')
#: Search bounds of (alpha1, alpha2, A, nu, delta).
LOWER_BOUNDS = np.array([0.05, 0.05, -5.0, 0.05, -5.0])
UPPER_BOUNDS = np.array([3.0, 3.0, 5.0, 60.0, 5.0])

#: One value per sample: a sequence or a 1-D array.
Samples: TypeAlias = Sequence[float] | np.ndarray


class IdentificationError(ValueError):
    """The data cannot support a fit (too short, not finite, no input motion)."""


@dataclass(frozen=True)
class IdentificationResult:
    """The fitted CSTM and how well it explains the data.

    Attributes
    ----------
    params
        The fitted Bouc-Wen parameters (``nu`` per mm of tendon at ``moment_arm_mm``).
    offset_rad
        Fitted zero offset of the joint angle (0 when not fitted).
    moment_arm_mm
        The moment arm the fit assumed (mm of tendon per rad).
    rms_residual_rad, max_residual_rad
        RMS and largest |measured - fitted| angle over the samples fitted, rad.
    samples
        Number of samples fitted.
    starts
        Number of starting points tried.
    success
        Whether the best start's optimiser reported convergence.

    """

    params: BoucWenParameters
    offset_rad: float
    moment_arm_mm: float
    rms_residual_rad: float
    max_residual_rad: float
    samples: int
    starts: int
    success: bool

    def as_dict(self) -> dict[str, float | int | bool]:
        """Return the result as a flat dictionary (parameters, offset, residuals in rad)."""
        return {**self.params.as_dict(), 'offset_rad': self.offset_rad,
                'moment_arm_mm': self.moment_arm_mm,
                'rms_residual_rad': self.rms_residual_rad,
                'max_residual_rad': self.max_residual_rad, 'samples': self.samples,
                'starts': self.starts, 'success': self.success}


def simulate_joint_angle(t: Samples, command_rad: Samples,
                         params: BoucWenParameters,
                         moment_arm_mm: float = DEFAULT_MOMENT_ARM_MM,
                         offset_rad: float = 0.0) -> np.ndarray:
    """Return the joint angle (rad) the CSTM gives for the command ``command_rad`` at times ``t``.

    The transmission starts at rest at the first command with zero hysteresis state.
    """
    times = np.asarray(t, dtype=np.float64)
    x_in = moment_arm_mm * np.asarray(command_rad, dtype=np.float64)
    if len(times) != len(x_in) or len(times) == 0:
        raise IdentificationError(f'{len(times)} times for {len(x_in)} commands')
    steps = np.diff(times)
    if not (steps > 0.0).all():
        raise IdentificationError('times must increase strictly')
    model = CstmModel(params, x_in=float(x_in[0]))
    out = np.empty(len(times))
    out[0] = model.output()
    step = model.step
    for i, (x, dt) in enumerate(zip(x_in[1:].tolist(), steps.tolist(), strict=True), start=1):
        out[i] = step(x, dt)
    return out / moment_arm_mm + offset_rad


def _starts(count: int, seed: int, first: np.ndarray | None) -> list[np.ndarray]:
    """Deterministic starting points spread over plausible CSTM parameters."""
    rng = np.random.default_rng(seed)
    low = np.array([0.5, 0.5, -2.0, 0.5, -0.5])
    high = np.array([1.2, 1.2, 2.0, 15.0, 0.5])
    points = [] if first is None else [np.clip(first, LOWER_BOUNDS, UPPER_BOUNDS)]
    points.append(np.array([0.9, 0.9, -0.5, 4.0, 0.1]))
    while len(points) < count:
        sample = low + rng.random(5) * (high - low)
        sample[3] = math.exp(math.log(low[3]) + rng.random() * math.log(high[3] / low[3]))
        points.append(sample)
    return points[:max(count, 1)]


def _decimate(t: np.ndarray, u: np.ndarray, y: np.ndarray, max_samples: int
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    if len(t) <= max_samples:
        return t, u, y
    every = math.ceil(len(t) / max_samples)
    return t[::every], u[::every], y[::every]


def fit_cstm(t: Samples, command_rad: Samples, angle_rad: Samples,
             moment_arm_mm: float = DEFAULT_MOMENT_ARM_MM, fit_offset: bool = True,
             starts: int = 6, seed: int = 0, max_samples: int = 5000,
             initial: BoucWenParameters | None = None) -> IdentificationResult:
    """Fit ``alpha1, alpha2, A, nu, delta`` (and the angle offset) to a measured joint angle.

    Parameters
    ----------
    t
        Sample times, s (strictly increasing after dropping non-finite samples).
    command_rad
        The command in effect at each sample (joint-equivalent rad).
    angle_rad
        The measured joint angle at each sample, rad.
    moment_arm_mm
        Tendon displacement per joint-equivalent radian, mm/rad (not fitted; see module doc).
    fit_offset
        Also fit a constant angle offset ``theta0``.
    starts
        Number of starting points (deterministic for a given ``seed``).
    seed
        Seed of the starting points.
    max_samples
        Longer data is decimated to at most this many samples for the fit.
    initial
        A first starting point to try (e.g. a previous identification).

    Returns
    -------
    IdentificationResult
        The best fit over all starts.

    """
    if not moment_arm_mm > 0.0:
        raise IdentificationError(f'moment_arm_mm must be > 0, got {moment_arm_mm!r}')
    times = np.asarray(t, dtype=np.float64)
    u = np.asarray(command_rad, dtype=np.float64)
    y = np.asarray(angle_rad, dtype=np.float64)
    if not (len(times) == len(u) == len(y)):
        raise IdentificationError(f'{len(times)} times, {len(u)} commands, {len(y)} angles')
    keep = np.isfinite(times) & np.isfinite(u) & np.isfinite(y)
    times, u, y = _decimate(times[keep], u[keep], y[keep], max_samples)
    if len(times) < 20:
        raise IdentificationError(f'only {len(times)} usable samples; need at least 20')
    if np.ptp(u) * moment_arm_mm < 0.1:
        raise IdentificationError('the command hardly moves: nothing to identify')
    if not (np.diff(times) > 0.0).all():
        raise IdentificationError('sample times must increase strictly')

    def unpack(z: np.ndarray) -> tuple[BoucWenParameters, float]:
        return BoucWenParameters(*(float(v) for v in z[:5])), float(z[5]) if fit_offset else 0.0

    def residual(z: np.ndarray) -> np.ndarray:
        params, offset = unpack(z)
        return simulate_joint_angle(times, u, params, moment_arm_mm, offset) - y

    lower, upper = LOWER_BOUNDS, UPPER_BOUNDS
    if fit_offset:
        span = max(float(np.ptp(y)), 0.1)
        lower = np.append(lower, -math.pi - span)
        upper = np.append(upper, math.pi + span)
    first = None if initial is None else np.array([initial.as_dict()[n] for n in PARAMETER_NAMES])
    best = None
    from scipy.optimize import least_squares  # here, so that importing this module is cheap
    start_points = _starts(starts, seed, first)
    for start in start_points:
        z0 = start
        if fit_offset:
            params, _ = unpack(np.append(start, 0.0))
            z0 = np.append(start, float(np.mean(
                y - simulate_joint_angle(times, u, params, moment_arm_mm))))
            z0[5] = float(np.clip(z0[5], lower[5], upper[5]))
        solution = least_squares(residual, z0, bounds=(lower, upper), x_scale='jac',
                                 xtol=1e-10, ftol=1e-12, gtol=1e-10, max_nfev=400)
        if best is None or solution.cost < best.cost:
            best = solution
    if best is None:  # _starts gives at least one point
        raise IdentificationError('no starting point to fit from')
    params, offset = unpack(best.x)
    error = best.fun
    return IdentificationResult(
        params=params, offset_rad=offset, moment_arm_mm=moment_arm_mm,
        rms_residual_rad=float(np.sqrt(np.mean(error ** 2))),
        max_residual_rad=float(np.max(np.abs(error))), samples=len(times),
        starts=len(start_points), success=bool(best.success))


def relative_errors(fitted: BoucWenParameters, true: BoucWenParameters) -> dict[str, float]:
    """Return ``{name: |fitted - true| / |true|}`` for the five parameters."""
    got, want = fitted.as_dict(), true.as_dict()
    return {name: abs(got[name] - want[name]) / abs(want[name]) for name in PARAMETER_NAMES}
