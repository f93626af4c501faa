"""The exact CSTM update against a fine-step integration of Eq. 3, and Eqs. 1-2 around it."""

import math

import numpy as np
import pytest

from spot_gripper.cstm import DO_ET_AL, BoucWenParameters, CstmModel, transition, zeta_update


def integrate_eq3(zeta: float, x0: float, x1: float, params: BoucWenParameters,
                  substeps: int = 100) -> float:
    """Integrate Eq. 3 by RK4 over one sample with x moving linearly from x0 to x1."""
    rate = x1 - x0  # per unit time; the sample lasts 1 (Eq. 3 is rate-independent anyway)
    h = 1.0 / substeps

    def f(z: float) -> float:
        return params.A * rate - params.nu * abs(rate) * z + params.delta * abs(rate)

    for _ in range(substeps):
        k1 = f(zeta)
        k2 = f(zeta + 0.5 * h * k1)
        k3 = f(zeta + 0.5 * h * k2)
        k4 = f(zeta + h * k3)
        zeta += h * (k1 + 2.0 * k2 + 2.0 * k3 + k4) / 6.0
    return zeta


def random_path(seed: int, n: int = 300) -> np.ndarray:
    """Return a tendon input (mm) with reversals, small and large steps."""
    rng = np.random.default_rng(seed)
    slow = 8.0 * np.sin(np.linspace(0.0, 6.0 * math.pi, n))
    return slow + np.cumsum(rng.normal(0.0, 0.15, n))


PARAMETER_SETS = [
    DO_ET_AL,  # A < 0
    BoucWenParameters(alpha1=0.85, alpha2=0.92, A=0.6, nu=3.0, delta=-0.2),  # A > 0
    BoucWenParameters(alpha1=1.0, alpha2=1.0, A=-2.0, nu=12.0, delta=0.5),  # stiff
]


@pytest.mark.parametrize('params', PARAMETER_SETS)
def test_exact_update_matches_fine_step_integration_of_eq3(params):
    path = random_path(1)
    zeta_exact = zeta_fine = 0.05
    for x0, x1 in zip(path[:-1], path[1:], strict=True):
        zeta_exact = zeta_update(zeta_exact, x1 - x0, params.A, params.nu, params.delta)
        zeta_fine = integrate_eq3(zeta_fine, x0, x1, params)
        assert zeta_exact == pytest.approx(zeta_fine, abs=1e-8)


@pytest.mark.parametrize('params', PARAMETER_SETS)
def test_model_output_is_eq1_with_the_integrated_state(params):
    dt = 0.02
    path = random_path(2, 200)
    model = CstmModel(params, x_in=float(path[0]), zeta=0.0)
    zeta = 0.0
    for x0, x1 in zip(path[:-1], path[1:], strict=True):
        out = model.step(float(x1), dt)
        zeta = integrate_eq3(zeta, x0, x1, params, substeps=100)
        rate = (x1 - x0) / dt
        alpha = (params.alpha1 * math.exp(2 * rate) + params.alpha2) / (math.exp(2 * rate) + 1)
        assert out == pytest.approx(alpha * x1 + zeta, abs=1e-7)


def test_the_state_settles_at_the_branch_limits():
    # loading (dx > 0) tends to (A + delta) / nu, unloading to (delta - A) / nu
    p = DO_ET_AL
    up = zeta_update(0.0, 50.0, p.A, p.nu, p.delta)
    down = zeta_update(0.0, -50.0, p.A, p.nu, p.delta)
    assert up == pytest.approx((p.A + p.delta) / p.nu)
    assert down == pytest.approx((p.delta - p.A) / p.nu)
    # with Do et al.'s A < 0 the output lags the input on both branches: the loop is
    # traversed so that it is below the line while loading and above while unloading
    assert up < down


def test_a_large_step_is_stable_whatever_the_sample_time():
    model = CstmModel(DO_ET_AL)
    for x in (1e3, -1e3, 1e4):
        assert math.isfinite(model.step(x, 1e-6))
        assert math.isfinite(model.step(x + 1.0, 10.0))


def test_transition_is_eq2():
    for rate in (-3.0, -0.2, 0.0, 0.4, 2.5):
        e = math.exp(2 * rate)
        assert transition(rate, 0.8, 0.95) == pytest.approx((0.8 * e + 0.95) / (e + 1))
