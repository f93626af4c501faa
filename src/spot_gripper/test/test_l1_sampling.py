"""What the sampled L1 law needs besides ||G||_L1 L < 1: its filter, its estimator, order 2."""

import json
import math
from pathlib import Path

import numpy as np
import pytest
from scipy.linalg import expm

from spot_gripper import cli
from spot_gripper.config import ConfigError
from spot_gripper.controllers import make_controller
from spot_gripper.simulation import run_closed_loop

LIMITS = {'command_min': -1.75, 'command_max': 0.5, 'command_rate_max': 5.0}


def controller_file(tmp_path: Path, l1: str) -> Path:
    path = tmp_path / 'controller.yaml'
    path.write_text('joint_controller:\n  ros__parameters:\n    joints: [left_proximal]\n'
                    '    left_proximal:\n      type: l1\n'
                    '      limits: {command_min: -1.75, command_max: 0.5, '
                    'command_rate_max: 5.0}\n'
                    f'      l1: {l1}\n')
    return path


def test_l1_check_fails_a_filter_gain_the_forward_euler_step_cannot_take(tmp_path, capsys):
    # k = 150: ||G||_L1 L is tiny, but k gamma_max T = 150 * 5 * 0.02 = 15 > 2
    path = controller_file(tmp_path, '{k: 150.0, allow_unstable: true}')
    assert cli.main(['l1-check', '--json', str(path)]) == 1
    joint = json.loads(capsys.readouterr().out)['joints']['left_proximal']
    assert joint['l1_satisfied'] is True
    failed = [c for c in joint['sampling'] if not c['satisfied']]
    assert [c['name'] for c in failed] == ['filter']
    assert failed[0]['value'] == pytest.approx(15.0)
    assert cli.main(['l1-check', str(path)]) == 1
    captured = capsys.readouterr()
    assert 'failed: filter' in captured.err
    assert 'NOT met' in captured.out


def test_the_filter_condition_is_what_keeps_the_command_off_the_rate_limit():
    def rate_limited(k: float) -> int:
        law = make_controller('l1', {'k': k, 'allow_unstable': True, **LIMITS})
        run_closed_loop('l1', 'straight', 'hold', duration=60.0, controller=law)
        return law.counters.rate_limited
    # the failing set rides the rate limit on most of its 2000 samples; the passing one not
    assert rate_limited(150.0) > 1000
    assert rate_limited(1.0) < 20


def test_the_law_refuses_a_set_failing_a_sampling_condition_naming_it():
    with pytest.raises(ConfigError, match='filter'):
        make_controller('l1', {'k': 150.0, **LIMITS})
    with pytest.raises(ConfigError, match='estimator'):
        make_controller('l1', {'gamma': 20000.0, **LIMITS})
    # a faster loop takes the same gains
    make_controller('l1', {'k': 150.0, 'control_period': 1.0 / 400.0, **LIMITS})


def test_the_shipped_file_meets_every_condition(capsys):
    from spot_gripper.config import config_path
    assert cli.main(['l1-check', '--json', str(config_path('controllers/l1.yaml'))]) == 0
    joint = json.loads(capsys.readouterr().out)['joints']['left_proximal']
    assert all(c['satisfied'] for c in joint['sampling'])


def test_a_second_order_reference_model_tracks_with_the_default_bounds():
    # unscaled, the predictor's static gain 1/36 left the joint about 46 deg off
    law = make_controller('l1', {'order': 2, **LIMITS})
    run = run_closed_loop('l1', 'straight', 'hold', duration=150.0, controller=law)
    assert run.metrics['max_abs_error_deg'] < 5.0
    assert abs(run.metrics['mean_error_deg']) < 1.0


@pytest.mark.parametrize('order', [1, 2])
def test_a_jittering_period_reuses_the_cached_model_and_keeps_the_command(order, monkeypatch):
    from spot_gripper.controllers import l1
    discretised = []
    monkeypatch.setattr(l1, 'expm', lambda m: discretised.append(m) or expm(m))
    rng = np.random.default_rng(4)
    cached = make_controller('l1', {'order': order, **LIMITS})
    exact = make_controller('l1', {'order': order, **LIMITS})

    def zoh(dt):  # the model discretised anew at the exact period
        ad = expm(exact._am * dt)
        return ad, np.linalg.solve(exact._am, (ad - np.eye(len(ad))) @ exact._b)
    exact._zoh = zoh
    for law in (cached, exact):
        law.initialize(-0.8, -0.78, -0.8)
    y = -0.78
    for i in range(3000):
        dt = 0.02 + float(rng.uniform(-2e-3, 2e-3))
        r = -0.8 + 0.2 * math.sin(0.05 * i)
        a, b = cached.update(r, y, dt), exact.update(r, y, dt)
        assert a == pytest.approx(b, abs=1e-12)
        y += 0.1 * (a - y)
    # +-2 ms at a 0.1 ms quantum: at most 41 periods ever discretised, not one per frame
    assert len(discretised) <= 41
