"""The control laws in the offline closed loop: convergence, ordering, robustness, bounds.

Every run is :func:`spot_gripper.simulation.run_closed_loop`: the joint's
:class:`~spot_gripper.controllers.loop.JointLoop` (the ``joint_controller`` node's sequencer)
on the project's simulated gripper (``config/plant.yaml``: servo, winch, CSTM, output play,
link, a delayed noisy measurement), left-proximal joint, seed 0, 50 Hz. A law comes from its
shipped file ``config/controllers/<law>.yaml``; a test that changes a key runs a copy of that
file with the key changed, as a user would. The maneuvers are the project's
(``config/maneuver.yaml``): the reference is 0 deg with the loop OFF until ``start_s``
(20 s), then the loop is switched ON at the maneuver's step to -45 deg. Errors are of the
true joint angle (the measurement adds noise), in degrees.

The hold tests run in the straight and the bent arm (the most friction: the strongest
hysteresis), the others in the straight arm. The thresholds were measured on seeds 0-3; the
figures quoted in the comments are those ranges.
"""

from functools import cache
import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from spot_gripper.config import config_path, load_yaml
from spot_gripper.controllers import read_joint_settings
from spot_gripper.controllers.base import Controller
from spot_gripper.maneuvers import Maneuver, load_maneuver
from spot_gripper.simulation import SimulationResult, run_closed_loop

JOINT = 'left_proximal'
ARMS = ('straight', 'bent')
ARM = 'straight'
FEEDBACK_LAWS = ('pid', 'indirect', 'l1')

#: The paper's sine (Sec. V.B.1: -70..-45 deg at 5 deg/s angular frequency, 72 s period),
#: 150 s of it after the OFF phase; scored from 30 s after the switch-on.
SINE = load_maneuver(kind='sine', duration_s=170.0)
SINE_SCORED_FROM_S = SINE.start_s + 30.0
#: The paper's hold shortened to one transient cycle (20-92 s), then held at -60 deg for 60 s.
#: The cycle ends at -45 deg, so the held -60 deg is reached in the opening direction, where
#: the torsion spring must pull the joint open against the friction: the uncontrolled joint
#: stops degrees short of it (above it, less open), the offset the laws must remove.
HOLD = load_maneuver(kind='hold', transient_cycles=1, steady_rad=math.radians(-60.0),
                     duration_s=152.0)
HOLD_STEADY_S = HOLD.steady_window()[0]


def law_file(kind: str) -> Path:
    """Return the shipped parameter file of law ``kind``."""
    return config_path(f'controllers/{kind}.yaml')


def changed_law_file(tmp_path: Path, kind: str, **sections: dict) -> Path:
    """Write a copy of the shipped file of ``kind`` with ``sections`` changed; return it.

    ``sections`` maps a section of the joint (``limits``, ``pid``, ``indirect``...) to the
    keys to replace in it.
    """
    document = load_yaml(law_file(kind))
    joint = document['/**']['ros__parameters'][JOINT]
    for section, values in sections.items():
        joint[section].update(values)
    path = tmp_path / f'{kind}.yaml'
    path.write_text(yaml.safe_dump(document), encoding='utf-8')
    return path


def run(kind: str, arm: str, maneuver: Maneuver,
        params_file: Path | None = None) -> tuple[SimulationResult, Controller]:
    """Run law ``kind`` of ``params_file`` (default shipped); return the run and the law.

    The law is built from the file the way the loop builds it and handed to the run, so the
    test can read its estimates after the run.
    """
    path = params_file if params_file is not None else law_file(kind)
    law = read_joint_settings(path, JOINT, kind).build(JOINT)
    result = run_closed_loop(kind, arm, maneuver, params_file=path, controller=law)
    return result, law


@cache
def shipped(kind: str, arm: str, maneuver: Maneuver) -> tuple[SimulationResult, Controller]:
    """Return the run of the shipped law ``kind`` (each case is run once for the module)."""
    return run(kind, arm, maneuver)


def errors_deg(result: SimulationResult, after_s: float) -> np.ndarray:
    """Return the true angle minus the reference (deg) from ``after_s`` on."""
    scored = result.t >= after_s
    return np.degrees(result.true_angle[scored] - result.reference[scored])


def rms(values: np.ndarray) -> float:
    """Return the root mean square of ``values``."""
    return float(np.sqrt(np.mean(values ** 2)))


def sine_rms_deg(kind: str) -> float:
    """Return the RMS error (deg) of the shipped law ``kind`` on the scored sine."""
    return rms(errors_deg(shipped(kind, ARM, SINE)[0], SINE_SCORED_FROM_S))


@pytest.mark.parametrize('arm', ARMS)
def test_uncontrolled_plant_shows_a_hysteresis_offset(arm):
    result, _ = shipped('none', arm, HOLD)
    # the CSTM and the play leave the joint degrees away from the reference: 3.9-4.3 deg
    # (straight), 7.1-7.8 deg (bent)
    assert abs(errors_deg(result, HOLD_STEADY_S)[-1]) > 1.0


@pytest.mark.xfail(strict=True, reason='on the simulated plant a hold reached in the closing '
                   'direction (the tendon pulling) ends only 0.2-0.6 deg off in the straight arm')
def test_uncontrolled_plant_shows_a_hysteresis_offset_on_a_hold_reached_closing():
    # the paper's hold: the steady -45 deg is reached from the cycle's trough at -70 deg,
    # closing, as a step from -60 deg up to -45 deg reaches it
    maneuver = load_maneuver(kind='hold', transient_cycles=1, duration_s=152.0)
    result = run_closed_loop('none', ARM, maneuver)
    assert abs(errors_deg(result, maneuver.steady_window()[0])[-1]) > 1.0


@pytest.mark.parametrize('arm', ARMS)
@pytest.mark.parametrize('kind', FEEDBACK_LAWS)
def test_feedback_laws_converge_on_a_hold(kind, arm):
    result, _ = shipped(kind, arm, HOLD)
    # over the last 30 s of the hold: PID <= 0.09 deg, indirect <= 0.14 deg, L1 <= 0.23 deg.
    # L1 does not settle: it hunts across the output play (a slow limit cycle, the command
    # sweeping 5-7 deg while the joint sticks at about +-0.2 deg), the least margin here
    assert np.abs(errors_deg(result, HOLD.duration_s - 30.0)).max() < 0.3


@pytest.mark.parametrize('kind', FEEDBACK_LAWS)
def test_feedback_laws_track_the_sine_better_than_no_control(kind):
    errors = errors_deg(shipped(kind, ARM, SINE)[0], SINE_SCORED_FROM_S)
    # the laws' RMS is 0.10-0.31 of the uncontrolled joint's (2.8-3.1 deg)
    assert rms(errors) < 0.6 * sine_rms_deg('none')
    assert np.all(np.isfinite(errors))


def test_adaptive_laws_beat_the_papers_pid_on_the_sine():
    # RMS deg: PID 0.88-0.89, indirect 0.31-0.32, L1 0.59-0.62 (bent arm seeds 0-2: 0.98,
    # 0.36, 0.77)
    pid = sine_rms_deg('pid')
    assert sine_rms_deg('indirect') < pid
    assert sine_rms_deg('l1') < pid


def test_feedforward_pid_beats_the_papers_pid(tmp_path):
    path = changed_law_file(tmp_path, 'pid', pid={'feedforward': True})
    feedforward, _ = run('pid', ARM, SINE, path)
    # RMS deg: 0.20-0.25 against the paper's PID's 0.88-0.89 (bent arm: 0.35 against 0.98)
    assert rms(errors_deg(feedforward, SINE_SCORED_FROM_S)) < sine_rms_deg('pid')


def test_raw_edot_term_destabilises_the_sampled_indirect_loop(tmp_path):
    # the reason the default drops the -de/dt/alpha term of Eq. 20 (control notes); scored
    # from 10 s after the step to the held reference to the end
    default = errors_deg(shipped('indirect', ARM, HOLD)[0], HOLD_STEADY_S + 10.0)
    # the law itself, unsupervised
    path = changed_law_file(tmp_path, 'indirect', indirect={'edot_term': 'raw'},
                            supervisor={'enabled': False})
    result, _ = run('indirect', ARM, HOLD, path)
    raw = errors_deg(result, HOLD_STEADY_S + 10.0)
    # default 0.14-0.18 deg; raw rings at 9.2-11.5 deg (50-70 times more)
    assert np.abs(default).max() < 1.0
    assert np.abs(raw).max() > 5.0 * np.abs(default).max()
    assert np.all(np.isfinite(result.command))
    assert not result.trips and not shipped('indirect', ARM, HOLD)[0].trips
    # as shipped, the supervisor catches the ring and the fallback PID tracks instead
    path = changed_law_file(tmp_path, 'indirect', indirect={'edot_term': 'raw'})
    supervised, _ = run('indirect', ARM, HOLD, path)
    # (the raw difference chatters the command against the rate limit: 'limited' trips)
    assert [trip.fallback for trip in supervised.trips] == ['pid']
    assert supervised.trips[0].monitor in ('limited', 'oscillation')
    assert np.abs(errors_deg(supervised, HOLD_STEADY_S + 10.0)).max() < 1.0


@pytest.mark.parametrize('kind', ['indirect', 'l1'])
def test_adaptive_estimates_stay_inside_their_bounds(kind):
    _, law = shipped(kind, ARM, SINE)
    state = law.state()
    p = law.params
    if kind == 'indirect':
        for key in ('chi1_hat', 'chi2_hat'):
            assert p['chi_min'] <= state[key] <= p['chi_max']
        assert 0.0 <= state['disturbance_hat'] <= p['disturbance_max']
        # the estimates adapted (chi1_hat about 0.45, chi2_hat 0.27, D_hat 0.12 rad)
        assert (state['chi1_hat'], state['chi2_hat']) != tuple(p['initial_estimates'][:2])
    else:
        assert p['input_gain_min'] <= state['gamma_hat'] <= p['input_gain_max']
        assert abs(state['theta_hat_0']) <= p['theta_max']
        assert abs(state['sigma_hat']) <= p['sigma_max']
        # the estimates adapted (gamma_hat about 0.93, sigma_hat -0.83 rad)
        assert state['gamma_hat'] != p['input_gain_initial']


@pytest.mark.parametrize('kind', ['none', 'pid', 'indirect', 'l1'])
def test_commands_respect_the_limits_in_closed_loop(tmp_path, kind):
    # limits that bind, so that the test can fail: -1.1 rad (-63 deg) is above the sine's
    # trough (-70 deg, and the laws command further to overcome the friction), and 0.25 rad/s
    # holds back every law's switch-on to -45 deg (at 1 rad/s the PID and L1 never reach it);
    # the sine's first trough (at 56 s) in 40 s of it after the OFF phase
    limits = {'command_min': -1.1, 'command_max': 0.5, 'command_rate_max': 0.25}
    path = changed_law_file(tmp_path, kind, limits=limits)
    result, _ = run(kind, ARM, load_maneuver(kind='sine', duration_s=60.0), path)
    commands = result.command
    dt = float(result.t[1] - result.t[0])
    assert commands.min() >= limits['command_min'] and commands.max() <= limits['command_max']
    assert np.abs(np.diff(commands)).max() <= limits['command_rate_max'] * dt + 1e-12
    # and both limits were reached, so the loop was held back by them
    assert commands.min() == pytest.approx(limits['command_min'])
    assert np.abs(np.diff(commands)).max() == pytest.approx(limits['command_rate_max'] * dt)
