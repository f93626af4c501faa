"""The controller interface, its safety layer, the factory and the parameter files."""

import json
import math
from pathlib import Path

from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
import pytest

from spot_gripper import cli
from spot_gripper.config import ConfigError, config_path
from spot_gripper.controllers import (
    CONTROLLER_TYPES,
    Controller,
    controller_from_file,
    make_controller,
    read_joint_settings,
)
from spot_gripper.controllers.factory import read_controller_file
from spot_gripper.controllers.loop import JointLoop
from spot_gripper.controllers.projection import (
    project,
    project_interval,
    projection_function,
)
from spot_gripper.controllers.stability import (
    g_l1_norm,
    integrated_g_l1_norm,
    l1_condition,
    reference_model,
)

DT = 0.02
FEEDBACK = ('pid', 'indirect', 'l1')


def controller_file(tmp_path: Path, joint_section: str, joints: str = '[left_proximal]') -> Path:
    path = tmp_path / 'controller.yaml'
    path.write_text('joint_controller:\n  ros__parameters:\n'
                    f'    joints: {joints}\n    left_proximal:\n'
                    + ''.join(f'      {line}\n' for line in joint_section.splitlines()))
    return path


# --- the interface ---------------------------------------------------------------------------

@pytest.mark.parametrize('kind', CONTROLLER_TYPES)
def test_every_type_builds_with_defaults_and_follows_the_interface(kind):
    controller = make_controller(kind)
    assert isinstance(controller, Controller)
    assert controller.kind == kind
    u = controller.update(-0.8, -0.7, DT)
    assert math.isfinite(u)
    state = controller.state()
    assert state['command'] == u
    assert all(isinstance(v, float) for v in state.values())
    controller.reset()
    assert math.isnan(controller.state()['command'])


@pytest.mark.parametrize('kind', CONTROLLER_TYPES)
@pytest.mark.parametrize('dt', [0.0, -0.02, math.nan, math.inf])
def test_update_rejects_a_non_positive_or_non_finite_dt(kind, dt):
    with pytest.raises(ValueError, match='dt'):
        make_controller(kind).update(0.0, 0.0, dt)


#: the pure law, no rate limit (a law built in code; a joint_controller always has one)
UNLIMITED = {'command_rate_max': 0.0}


def test_none_passes_the_reference_through():
    controller = make_controller('none', UNLIMITED)
    for r in (-0.3, -0.9, 0.2):
        assert controller.update(r, 0.0, DT) == r
    # its command does not depend on the measurement, so a NaN one does not hold it
    assert controller.update(-0.5, math.nan, DT) == -0.5


def test_none_fades_bumplessly_from_the_previous_command():
    controller = make_controller('none', {'transfer_time': 0.5})
    controller.initialize(-0.8, -0.7, -0.6)
    first = controller.update(-0.8, -0.7, DT)
    assert first == pytest.approx(-0.8 + 0.2 * math.exp(-DT / 0.5))
    for _ in range(400):  # 16 time constants
        last = controller.update(-0.8, -0.7, DT)
    assert last == pytest.approx(-0.8, abs=1e-6)


def test_pid_is_the_whole_command_with_the_papers_gains():
    controller = make_controller('pid', UNLIMITED)
    assert (controller.params['kp'], controller.params['ki'], controller.params['kd']) == (
        0.5, 0.9, 0.15)
    assert controller.params['feedforward'] is False
    # first sample: no derivative yet, u = Kp e + Ki e dt
    u = controller.update(-0.5, -0.4, DT)
    assert u == pytest.approx(0.5 * -0.1 + 0.9 * -0.1 * DT)
    feedforward = make_controller('pid', {'feedforward': True, **UNLIMITED})
    assert feedforward.update(-0.5, -0.4, DT) == pytest.approx(-0.5 + u)


def test_pid_derivative_is_filtered():
    raw = make_controller('pid', {'kp': 0.0, 'ki': 0.0, 'kd': 1.0, 'derivative_tau': 0.0,
                                  **UNLIMITED})
    filtered = make_controller('pid', {'kp': 0.0, 'ki': 0.0, 'kd': 1.0,
                                       'derivative_tau': 0.2, **UNLIMITED})
    for c in (raw, filtered):
        c.update(0.0, 0.0, DT)
    # a 0.01 rad step of the measurement: raw difference -0.5 rad/s, the filter a fraction
    assert raw.update(0.0, 0.01, DT) == pytest.approx(-0.5)
    assert filtered.update(0.0, 0.01, DT) == pytest.approx(-0.5 * (1 - math.exp(-DT / 0.2)))


@pytest.mark.parametrize('kind', FEEDBACK)
def test_initialize_gives_a_bumpless_start(kind):
    controller = make_controller(kind)
    controller.initialize(-0.9, -0.85, -1.1)
    u = controller.update(-0.9, -0.85, DT)
    assert u == pytest.approx(-1.1, abs=0.01)


# --- safety --------------------------------------------------------------------------------

@pytest.mark.parametrize('kind', FEEDBACK)
def test_a_nan_measurement_holds_the_last_command_and_freezes_the_law(kind):
    controller = make_controller(kind)
    for i in range(50):
        last = controller.update(-0.8, -0.8 + 0.01 * math.sin(i), DT)
    frozen = controller.state()
    for bad in (math.nan, math.inf, -math.inf):
        assert controller.update(-0.8, bad, DT) == last
    after = controller.state()
    assert after['held'] == frozen['held'] + 3
    law_keys = [k for k in frozen if k not in ('updates', 'held')]
    assert {k: after[k] for k in law_keys} == pytest.approx(
        {k: frozen[k] for k in law_keys}, nan_ok=True)
    assert math.isfinite(controller.update(-0.8, -0.79, DT))


@pytest.mark.parametrize('kind', CONTROLLER_TYPES)
def test_a_nan_reference_holds(kind):
    controller = make_controller(kind)
    last = controller.update(-0.5, -0.5, DT)
    assert controller.update(math.nan, -0.5, DT) == last


@pytest.mark.parametrize('kind', FEEDBACK)
def test_a_sample_after_a_long_gap_is_stale_and_held(kind):
    controller = make_controller(kind, {'max_dt': 0.1})
    last = controller.update(-0.5, -0.4, DT)
    assert controller.update(-0.5, -0.2, 5.0) == last
    assert controller.state()['held'] == 1.0


def test_a_first_sample_without_any_value_holds_zero_not_nan():
    controller = make_controller('pid')
    assert controller.update(math.nan, math.nan, DT) == 0.0


finite = st.floats(-3.0, 3.0, allow_nan=False)
sample = st.one_of(finite, st.just(math.nan), st.just(math.inf), st.floats(-1e6, 1e6))


@settings(max_examples=60, deadline=None)
@given(kind=st.sampled_from(CONTROLLER_TYPES),
       samples=st.lists(st.tuples(sample, sample, st.floats(1e-4, 0.6)), min_size=1,
                        max_size=60))
def test_no_nan_ever_leaves_a_controller_and_limits_hold(kind, samples):
    controller = make_controller(kind, {'command_min': -1.5, 'command_max': 0.5,
                                        'command_rate_max': 4.0})
    previous = None
    for reference, measurement, dt in samples:
        u = controller.update(reference, measurement, dt)
        assert math.isfinite(u)
        assert -1.5 <= u <= 0.5
        if previous is not None:
            assert abs(u - previous) <= 4.0 * dt + 1e-12
        previous = u
    for key in ('gamma_hat', 'sigma_hat', 'chi1_hat', 'chi2_hat', 'disturbance_hat'):
        if key in controller.state():
            assert math.isfinite(controller.state()[key])


@settings(max_examples=40, deadline=None)
@given(kind=st.sampled_from(['indirect', 'l1']),
       samples=st.lists(st.tuples(st.floats(-2.0, 1.0), st.floats(-3.0, 3.0)), min_size=1,
                        max_size=150),
       gain=st.floats(1.0, 200.0))
def test_adaptive_estimates_never_leave_their_bounds(kind, samples, gain):
    # fast adaptation (gain times the paper's rates) on arbitrary measurements
    if kind == 'indirect':
        params = {'delta': [0.005 * gain] * 3}
    else:
        params = {'gamma': 2.5 * gain}
    controller = make_controller(kind, params)
    p = controller.params
    for reference, measurement in samples:
        controller.update(reference, measurement, DT)
        state = controller.state()
        if kind == 'indirect':
            assert p['chi_min'] <= state['chi1_hat'] <= p['chi_max']
            assert p['chi_min'] <= state['chi2_hat'] <= p['chi_max']
            assert 0.0 <= state['disturbance_hat'] <= p['disturbance_max']
            assert abs(state['error_integral']) <= p['integral_limit']
        else:
            assert p['input_gain_min'] <= state['gamma_hat'] <= p['input_gain_max']
            assert abs(state['theta_hat_0']) <= p['theta_max']
            assert abs(state['sigma_hat']) <= p['sigma_max']


def test_saturation_is_counted_and_the_pid_integrator_does_not_wind_up():
    limits = {'command_min': -1.0, 'command_max': 0.2, **UNLIMITED}
    controller = make_controller('pid', limits)
    for _ in range(500):  # 10 s asking for far more than the limit allows
        assert controller.update(2.0, 0.0, DT) == 0.2
    assert controller.state()['saturated'] == 500
    # conditional integration: the integral did not grow while saturated...
    assert controller.state()['integral'] < 0.2
    # ...so the command leaves the limit as soon as the error reverses
    assert controller.update(-0.5, 0.0, DT) < 0.2


def test_the_rate_limit_slews_the_command():
    controller = make_controller('none', {'command_rate_max': 1.0, 'transfer_time': 0.0})
    controller.initialize(0.0, 0.0, 0.0)
    commands = [controller.update(-1.0, 0.0, DT) for _ in range(60)]
    assert commands[0] == pytest.approx(-DT)
    assert np.diff(commands).min() >= -DT - 1e-12
    assert commands[-1] == -1.0
    assert controller.state()['rate_limited'] == 49


# --- the projection operator -----------------------------------------------------------------

def test_projection_function_is_zero_on_the_inner_ball_and_one_on_the_bound():
    eps, bound = 0.1, 2.0
    assert projection_function(np.array([bound / math.sqrt(1 + eps)]), bound, eps) == \
        pytest.approx(0.0, abs=1e-12)
    assert projection_function(np.array([bound]), bound, eps) == pytest.approx(1.0)
    assert projection_function(np.array([0.0, bound]), bound, eps) == pytest.approx(1.0)


@given(theta=st.lists(st.floats(-3, 3), min_size=2, max_size=2),
       y=st.lists(st.floats(-10, 10), min_size=2, max_size=2))
def test_projection_never_pushes_outward_on_the_bound(theta, y):
    theta, y = np.array(theta), np.array(y)
    bound, eps = 2.0, 0.1
    f = projection_function(theta, bound, eps)
    projected = project(theta, y, bound, eps)
    if f <= 0.0:
        assert np.allclose(projected, y)
    if f >= 1.0 - 1e-9:
        assert float(projected @ theta) <= 1e-9 * max(1.0, float(np.abs(y).max()))


@settings(max_examples=50)
@given(start=st.floats(0.5, 5.0), drive=st.lists(st.floats(-50, 50), min_size=1,
                                                max_size=200))
def test_an_interval_estimate_integrated_with_projection_never_leaves_its_bounds(start,
                                                                               drive):
    low, high, eps, rate, dt = 0.5, 5.0, 0.1, 2.5, 0.0005
    value = start
    for y in drive:
        for _ in range(5):
            value += dt * rate * project_interval(value, y, low, high, eps)
            # no clipping here: the operator alone keeps the estimate inside (to O(dt))
            assert low - 1e-3 <= value <= high + 1e-3


# --- the L1 stability condition ---------------------------------------------------------------

@pytest.mark.parametrize('am, k_gamma', [(2.0, 1.0), (2.0, 0.5), (1.0, 3.0), (4.0, 0.7),
                                         (2.0, 2.0)])
def test_g_l1_norm_matches_the_first_order_closed_form(am, k_gamma):
    r = am / k_gamma
    closed = (2.0 / k_gamma) * (math.exp(-1.0) if r == 1.0 else r ** (-r / (r - 1.0)))
    integrated = integrated_g_l1_norm(np.array([[-am]]), np.array([1.0]), k_gamma)
    assert integrated == pytest.approx(closed, rel=1e-4)
    assert g_l1_norm(np.array([[-am]]), np.array([1.0]), k_gamma) == pytest.approx(integrated,
                                                                                  rel=1e-4)


def test_second_order_reading_reproduces_the_papers_0_9091():
    am, b = reference_model(2, 2.0, 1.0 / 9.0)
    assert np.allclose(am, [[0.0, 1.0], [-36.0, -20.0]])
    condition = l1_condition(am, b, 1.0, 1.0, 1.0, 10.0)
    assert condition.product == pytest.approx(0.9091, abs=2e-4)
    assert condition.satisfied


def test_an_l1_configuration_failing_the_condition_is_refused_unless_allowed():
    with pytest.raises(ConfigError, match='stability condition'):
        make_controller('l1', {'theta_max': 3.0})
    controller = make_controller('l1', {'theta_max': 3.0, 'allow_unstable': True})
    assert not controller.condition.satisfied


# --- the factory and the files ----------------------------------------------------------------

@pytest.mark.parametrize('kind, params, named', [
    ('pid', {'kpp': 1.0}, 'pid.kpp'),
    ('pid', {'kp': -0.5}, 'pid.kp'),
    ('pid', {'derivative_on': 'both'}, 'pid.derivative_on'),
    ('indirect', {'delta': [0.005, 0.005]}, 'indirect.delta'),
    ('indirect', {'sigma': [0.01, -0.01, 0.01]}, 'indirect.sigma[1]'),
    ('indirect', {'epsilon': 0.0}, 'indirect.epsilon'),
    ('indirect', {'edot_term': 'sometimes'}, 'indirect.edot_term'),
    ('l1', {'order': 3}, 'l1.order'),
    ('l1', {'gamma': 'fast'}, 'l1.gamma'),
    ('l1', {'input_gain_min': 6.0}, 'l1.input_gain_min'),
    ('none', {'command_rate_max': -1.0}, 'none.command_rate_max'),
    ('none', {'command_min': 1.0, 'command_max': 0.0}, 'none.command_min'),
])
def test_factory_rejects_bad_keys_and_values_naming_them(kind, params, named):
    with pytest.raises(ConfigError) as error:
        make_controller(kind, params)
    assert repr(named) in str(error.value) or named in str(error.value)


def test_factory_rejects_an_unknown_type():
    with pytest.raises(ConfigError, match='bang_bang'):
        make_controller('bang_bang')


@pytest.mark.parametrize('kind', CONTROLLER_TYPES)
def test_shipped_parameter_files_configure_their_type_with_the_papers_values(kind):
    path = config_path(f'controllers/{kind}.yaml')
    assert read_joint_settings(path, 'left_proximal').type == kind
    controller = controller_from_file(path, 'left_proximal')
    assert controller.kind == kind
    laws = read_controller_file(path).settings['left_proximal'].laws
    assert (laws['pid']['kp'], laws['pid']['ki'], laws['pid']['kd']) == (0.5, 0.9, 0.15)
    indirect = laws['indirect']
    assert (indirect['k1'], indirect['k2'], indirect['epsilon'], indirect['alpha']) == (
        2.0, 1.0, 0.05, 1.0)
    assert indirect['delta'] == [0.005] * 3 and indirect['sigma'] == [0.01] * 3
    assert (laws['l1']['gamma'], laws['l1']['k']) == (2.5, 1.0)


def test_a_file_with_a_bad_key_in_an_inactive_section_is_rejected_naming_it(tmp_path):
    path = controller_file(tmp_path, 'type: pid\nl1: {gamma: 2.5, gama: 1.0}')
    with pytest.raises(ConfigError, match='left_proximal.l1.gama'):
        read_controller_file(path)


def test_the_l1_condition_is_enforced_for_an_active_l1_section_only(tmp_path):
    unstable = 'l1: {theta_max: 3.0}'
    assert read_controller_file(controller_file(tmp_path, f'type: pid\n{unstable}'))
    with pytest.raises(ConfigError, match='left_proximal.l1.allow_unstable'):
        read_controller_file(controller_file(tmp_path, f'type: l1\n{unstable}'))


def test_a_file_with_an_unknown_joint_is_rejected(tmp_path):
    path = controller_file(tmp_path, 'type: pid', joints='[left_pinky]')
    with pytest.raises(ConfigError, match='left_pinky'):
        read_controller_file(path)


def test_controller_from_file_for_an_unconfigured_joint_names_it(tmp_path):
    path = controller_file(tmp_path, 'type: pid')
    with pytest.raises(ConfigError, match='right_distal'):
        controller_from_file(path, 'right_distal')


# --- the joint loop (what the node runs) -------------------------------------------------------

def loop_for(tmp_path: Path, section: str) -> JointLoop:
    return JointLoop('left_proximal',
                     read_controller_file(controller_file(tmp_path, section))
                     .settings['left_proximal'])


def test_joint_loop_switches_law_bumplessly(tmp_path):
    loop = loop_for(tmp_path, 'type: pid')
    loop.step(-0.8, -0.75, None)
    for _ in range(200):
        before = loop.step(-0.8, -0.75, DT)
    settings = read_controller_file(controller_file(tmp_path, 'type: indirect')) \
        .settings['left_proximal']
    for kind in ('indirect', 'l1', 'none', 'pid'):
        settings.type = kind
        loop.apply(settings)
        after = loop.step(-0.8, -0.75, DT)
        assert loop.kind == kind
        assert after == pytest.approx(before, abs=0.01)
        before = after


def test_joint_loop_gain_changes_do_not_move_the_command(tmp_path):
    loop = loop_for(tmp_path, 'type: pid')
    loop.step(-0.8, -0.7, None)
    for _ in range(50):
        before = loop.step(-0.8, -0.7, DT)
    settings = loop.settings
    settings.laws['pid'] = {**settings.laws['pid'], 'kp': 3.0}
    loop.apply(settings)
    assert loop.law.params['kp'] == 3.0
    assert loop.step(-0.8, -0.7, DT) == pytest.approx(before, abs=0.01)


def test_joint_loop_off_passes_the_reference_and_switches_on_bumplessly(tmp_path):
    loop = loop_for(tmp_path, 'type: pid\nnone: {transfer_time: 0.0}')
    loop.step(-0.8, -0.7, None)
    for _ in range(100):
        loop.step(-0.8, -0.7, DT, enabled=True)
    assert loop.step(-0.8, -0.7, DT, enabled=False) == -0.8
    assert loop.step(-0.8, -0.7, DT, enabled=True) == pytest.approx(-0.8, abs=0.01)


@pytest.mark.parametrize('kind', CONTROLLER_TYPES)
def test_joint_loop_takes_up_a_reference_step_at_the_switch_on(tmp_path, kind):
    # the paper's experiment: OFF with r = 0 until 20 s, then ON as r steps to -45 deg
    loop = loop_for(tmp_path, f'type: {kind}\nnone: {{transfer_time: 0.0}}')
    loop.step(0.0, 0.0, None, enabled=False)
    for _ in range(50):
        assert loop.step(0.0, 0.01, DT, enabled=False) == 0.0
    step = loop.step(math.radians(-45.0), 0.01, DT, enabled=True)
    if kind == 'none':  # the reference, at the default rate limit (5 rad/s)
        assert step == pytest.approx(-5.0 * DT)
    else:
        # the integrator takes the step up: the command moves by one integration step (the
        # indirect law's is K e T ~ 3 deg here), where taking the step raw would ask for
        # u = chi1 r - (chi1 k1 + chi2 k2) e ~ -180 deg
        assert abs(step) < math.radians(5.0)


def test_joint_loop_switched_on_at_a_nan_sample_waits_for_a_valid_one(tmp_path):
    loop = loop_for(tmp_path, 'type: pid\nnone: {transfer_time: 0.0}')
    loop.step(-0.8, -0.7, None, enabled=False)
    off = loop.step(-0.8, -0.7, DT, enabled=False)
    assert loop.step(-0.8, math.nan, DT, enabled=True) == off
    assert loop.step(-0.8, -0.7, DT, enabled=True) == pytest.approx(off, abs=0.01)


def test_joint_loop_holds_on_a_stamp_that_does_not_advance(tmp_path):
    loop = loop_for(tmp_path, 'type: pid')
    first = loop.step(-0.5, -0.6, None)
    assert first == -0.6  # the first command: the measured position, not the reference
    u = loop.step(-0.5, -0.6, DT)
    assert loop.step(-0.5, -0.3, 0.0) == u
    assert loop.stale_samples == 1


# --- spot-gripper l1-check ----------------------------------------------------------------------

def test_l1_check_passes_the_shipped_file(capsys):
    assert cli.main(['l1-check', str(config_path('controllers/l1.yaml'))]) == 0
    assert 'left_proximal' in capsys.readouterr().out


def test_l1_check_fails_with_status_1_and_json(tmp_path, capsys):
    path = controller_file(tmp_path, 'type: l1\nl1: {theta_max: 3.0, allow_unstable: true}')
    assert cli.main(['l1-check', '--json', str(path)]) == 1
    report = json.loads(capsys.readouterr().out)
    assert report['satisfied'] is False
    joint = report['joints']['left_proximal']
    assert joint['product'] == pytest.approx(joint['g_l1_norm'] * 3.0)
    assert joint['product'] >= 1.0


def test_l1_check_reports_the_papers_reading(tmp_path, capsys):
    path = controller_file(tmp_path, 'type: l1\nl1: {order: 2, input_gain_min: 1.0, '
                                     'input_gain_max: 1.0, theta_max: 5.0}')
    assert cli.main(['l1-check', '--json', str(path)]) == 0
    joint = json.loads(capsys.readouterr().out)['joints']['left_proximal']
    assert joint['product'] == pytest.approx(0.9091, abs=2e-4)


def test_l1_check_on_a_bad_file_says_which_key(tmp_path, capsys):
    path = controller_file(tmp_path, 'type: l1\nl1: {gammma: 2.5}')
    assert cli.main(['l1-check', str(path)]) == 2
    assert 'left_proximal.l1.gammma' in capsys.readouterr().err


# --- the first command and the rate limit (start, restart, switch-on) --------------------------

RATE_LIMITED = 'limits: {command_min: -1.75, command_max: 0.5, command_rate_max: 2.5}'
RATE_STEP = 2.5 * DT  # 0.05 rad per sample


@pytest.mark.parametrize('kind', CONTROLLER_TYPES)
@pytest.mark.parametrize('enabled', [True, False])
def test_a_fresh_loop_starts_at_the_measured_position_and_slews_at_the_rate_limit(
        tmp_path, kind, enabled):
    # a controller (re)started with the reference 0.40 rad away from where the joint is
    loop = loop_for(tmp_path, f'type: {kind}\n{RATE_LIMITED}')
    measured, reference = -0.3, -0.7
    commands = [loop.step(reference, measured, None, enabled)]
    commands += [loop.step(reference, measured, DT, enabled) for _ in range(100)]
    assert commands[0] == measured
    assert np.abs(np.diff(commands)).max() <= RATE_STEP + 1e-12


@pytest.mark.parametrize('kind', CONTROLLER_TYPES)
def test_a_fresh_loop_starts_at_the_command_the_actuator_reports_holding(tmp_path, kind):
    loop = loop_for(tmp_path, f'type: {kind}\n{RATE_LIMITED}')
    holding = -0.35  # the servo holds the goal a killed controller left (hysteresis: != y)
    commands = [loop.step(-0.7, -0.3, None, holding=holding)]
    for _ in range(50):  # the servo follows, one sample behind
        commands.append(loop.step(-0.7, -0.3, DT, holding=commands[-1] + 0.01))
    assert commands[0] == holding  # later reports do not restart the loop
    assert loop.restarts == 0
    assert np.abs(np.diff(commands)).max() <= RATE_STEP + 1e-12


def test_a_fresh_loop_without_any_position_sends_no_command_until_it_has_one(tmp_path):
    loop = loop_for(tmp_path, f'type: pid\n{RATE_LIMITED}')
    assert loop.step(-0.7, math.nan, None) is None  # the actuator keeps its goal
    assert loop.step(-0.7, math.nan, DT) is None
    assert loop.step(-0.7, -0.3, DT) == -0.3
    assert abs(loop.step(-0.7, -0.3, DT) + 0.3) <= RATE_STEP + 1e-12


@pytest.mark.parametrize('kind', CONTROLLER_TYPES)
def test_a_fresh_law_slews_from_the_measured_position_at_the_rate_limit(kind):
    controller = make_controller(kind, {'command_rate_max': 2.5})
    first = controller.update(0.4, 0.0, DT)
    assert abs(first) <= RATE_STEP + 1e-12
    assert controller.hold(-0.4, -0.2) == first
    assert make_controller(kind).hold(-0.4, -0.2) == -0.2  # before any command: where it is


# --- references outside the joint's limits ------------------------------------------------------

@pytest.mark.parametrize('absurd', [1e308, -1e308, 1e6, -1e6])
def test_an_absurd_reference_is_clipped_to_the_limits_before_the_law_sees_it(tmp_path, absurd):
    shipped = read_controller_file(config_path('controllers/pid.yaml')).settings

    def run(reference):
        loop = JointLoop('left_proximal', shipped['left_proximal'])
        loop.step(-0.8, -0.8, None)
        for _ in range(100):
            loop.step(-0.8, -0.8, DT)
        during = [loop.step(reference, -0.8, DT) for _ in range(10)]
        after = [loop.step(-0.8, -0.8, DT) for _ in range(100)]
        return loop, during, after

    loop, during, after = run(absurd)
    limit = loop.law.params['command_max' if absurd > 0 else 'command_min']
    assert (loop.law.params['command_min'], loop.law.params['command_max']) == (-1.75, 0.5)
    _, clipped_during, clipped_after = run(limit)
    assert loop.reference_clipped == 10
    assert (during, after) == (clipped_during, clipped_after)
    # the integral moved only as far as 0.2 s at the limit moves it (Ki |e| T = 0.17 rad at
    # most), so one second after the reference returns the command is off both limits
    assert all(-1.75 < u < 0.5 for u in after[50:])
    assert after[-1] == pytest.approx(-0.8, abs=0.9 * 0.95 * 0.2 + 0.01)


def test_a_non_finite_reference_is_not_clipped_but_holds(tmp_path):
    loop = loop_for(tmp_path, 'type: pid')
    loop.step(-0.8, -0.7, None)
    last = loop.step(-0.8, -0.7, DT)
    for bad in (math.nan, math.inf, -math.inf):
        assert loop.step(bad, -0.7, DT) == last
    assert loop.reference_clipped == 0
    assert loop.law.counters.held == 3
