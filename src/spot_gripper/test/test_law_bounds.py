"""Every number a law is built from is bounded, and so is the work of building it.

A run-time set of ``l1.k = 1e308`` raised OverflowError in the L1 condition, and ``k = 1e6``,
``input_gain_max = 1e308`` or ``settling_time = 1e-6`` made its impulse response take
billions of samples (the node grew to gigabytes): the ranges refuse such values before any
model is built, and the condition's integration takes bounded samples whatever the poles.
"""

import math

import numpy as np
import pytest

from spot_gripper.config import ConfigError
from spot_gripper.controllers import CONTROLLER_TYPES, LAWS, make_controller
from spot_gripper.controllers.base import LIMIT_SPECS
from spot_gripper.controllers.stability import g_l1_norm, integrated_g_l1_norm


@pytest.mark.parametrize('am, k_gamma', [(2.0, 1e4), (2000.0, 0.5), (4e4, 1e-3)])
def test_g_l1_norm_of_a_stiff_model_is_computed_on_bounded_samples(am, k_gamma):
    # poles 5e3 to 4e7 apart: one step for the whole response took 1e7 to 1e11 samples (the
    # node grew to gigabytes); segment by segment it takes a few thousand more than usual
    r = am / k_gamma
    closed = (2.0 / k_gamma) * r ** (-r / (r - 1.0))
    assert integrated_g_l1_norm(np.array([[-am]]), np.array([1.0]), k_gamma) == \
        pytest.approx(closed, rel=1e-4)


def test_g_l1_norm_refuses_a_model_that_is_not_finite():
    with pytest.raises(ValueError, match='finite'):
        g_l1_norm(np.array([[-2.0]]), np.array([1.0]), math.inf)
    with pytest.raises(ValueError, match='finite'):
        integrated_g_l1_norm(np.array([[-2.0]]), np.array([1.0]), math.inf)


@pytest.mark.parametrize('am, b', [
    ([[-2.0, 0.0], [0.0, -2e4]], [1.0, 0.0]),   # the fast mode never excited: exact
    ([[-2.0, 1.0], [0.0, -2e4]], [1.0, 1.0]),   # excited, decayed within 2 ms
])
def test_a_stiff_second_order_model_is_integrated_segment_by_segment(am, b):
    # poles -2, -2e4 and -k gamma: the fast mode's segment ends where its life does, and the
    # slow rest is integrated on the slow pole's step; the angle row is the first-order law's
    stiff = integrated_g_l1_norm(np.array(am), np.array(b), 0.5)
    closed = g_l1_norm(np.array([[-2.0]]), np.array([1.0]), 0.5)
    assert stiff == pytest.approx(closed, rel=1e-3)


@pytest.mark.parametrize('kind', CONTROLLER_TYPES)
def test_every_number_a_law_is_built_from_is_bounded_both_ways(kind):
    # a set of 1e308 (or 1e-300) must be refused by its range, before any model is built
    specs = {**LAWS[kind].SPECS, **LIMIT_SPECS}
    unbounded = [name for name, spec in specs.items() if spec.kind in (float, int, 'float3')
                 and (spec.minimum is None or spec.maximum is None)]
    assert unbounded == []
    for name, spec in specs.items():
        if spec.kind in (float, 'float3'):
            for value in (1e308, -1e308):
                with pytest.raises(ConfigError, match=name):
                    spec.check(value, name)


@pytest.mark.parametrize('params, named', [
    ({'k': 1e308}, 'k'), ({'k': 1e6}, 'k'), ({'input_gain_max': 1e308}, 'input_gain_max'),
    ({'settling_time': 1e-6}, 'settling_time'), ({'psi': 1e-9}, 'psi'), ({'q': 1e308}, 'q'),
])
def test_an_l1_law_out_of_its_ranges_is_refused_before_its_model_is_built(params, named):
    with pytest.raises(ConfigError, match=f'l1.{named}'):
        make_controller('l1', {**params, 'allow_unstable': True})


def test_the_stiffest_l1_law_the_ranges_allow_is_built():
    # every bound at its stiff end: the condition is evaluated (and fails), nothing explodes
    law = make_controller('l1', {'k': 1e4, 'settling_time': 0.01, 'psi': 0.001, 'order': 2,
                                 'input_gain_min': 0.001, 'input_gain_max': 1000.0,
                                 'allow_unstable': True})
    assert math.isfinite(law.condition.g_norm)


def test_a_condition_that_cannot_be_evaluated_refuses_the_law_with_the_reason(monkeypatch):
    def fails(params):
        raise np.linalg.LinAlgError('singular matrix')
    monkeypatch.setattr('spot_gripper.controllers.l1.condition_for', fails)
    with pytest.raises(ConfigError, match='cannot be evaluated.*singular matrix'):
        make_controller('l1', {'k': 2.5})
