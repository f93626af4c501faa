"""Basic properties of the CSTM model; the plant tests cover it against fine-step integration."""

import math

import pytest

from spot_gripper.cstm import DO_ET_AL, BoucWenParameters, CstmModel, transition, zeta_step


def test_transition_limits_are_alpha1_loading_and_alpha2_unloading():
    assert transition(50.0, 0.8, 0.9) == pytest.approx(0.8)
    assert transition(-50.0, 0.8, 0.9) == pytest.approx(0.9)
    assert transition(0.0, 0.8, 0.9) == pytest.approx(0.85)
    assert math.isfinite(transition(1e6, 0.8, 0.9))
    assert math.isfinite(transition(-1e6, 0.8, 0.9))


def test_zeta_step_is_additive_along_a_monotone_path():
    whole = zeta_step(0.1, 2.0, DO_ET_AL)
    halves = zeta_step(zeta_step(0.1, 1.0, DO_ET_AL), 1.0, DO_ET_AL)
    assert whole == pytest.approx(halves, rel=1e-12)


def test_loading_and_unloading_differ_so_the_loop_is_hysteretic():
    model = CstmModel(DO_ET_AL)
    dt = 0.02
    up = [model.step(x, dt) for x in [i * 0.05 for i in range(1, 101)]]
    down = [model.step(x, dt) for x in [5.0 - i * 0.05 for i in range(1, 101)]]
    # the same input (2.5) gives different outputs on the way up and on the way down
    assert abs(up[49] - down[49]) > 0.1


def test_bad_parameters_and_dt_are_rejected():
    with pytest.raises(ValueError, match='nu'):
        BoucWenParameters(alpha1=1.0, alpha2=1.0, A=0.0, nu=0.0, delta=0.0)
    with pytest.raises(ValueError, match='dt'):
        CstmModel().step(1.0, 0.0)
