"""The control laws on a small hysteretic plant: convergence, ordering, bounded estimates.

The plant is built from :mod:`spot_gripper.cstm`: the command (joint-equivalent rad) drives a
servo (first order, 0.03 s, rate limit 300 deg/s), winding the tendon through a 10 mm moment
arm into the CSTM of Do et al.; the CSTM output drives the link (second order, 10 rad/s,
damping 0.7); the controller sees the joint angle one sample late, at 50 Hz.
"""

import math

import numpy as np
import pytest

from spot_gripper.controllers import make_controller
from spot_gripper.cstm import DO_ET_AL, CstmModel

DT = 0.02
ARM_MM = 10.0
LIMITS = {'command_min': -1.75, 'command_max': 0.5}


class HystereticJoint:
    """Servo -> CSTM (through a moment arm) -> link, measured one sample late."""

    def __init__(self) -> None:
        self.cstm = CstmModel(DO_ET_AL)
        self.servo = 0.0
        self.angle = 0.0
        self.rate = 0.0
        self.measured = 0.0

    def step(self, command: float, dt: float = DT) -> float:
        """Apply ``command`` for ``dt``; return the measurement available next sample."""
        measurement = self.measured
        target = self.servo + (command - self.servo) * (1.0 - math.exp(-dt / 0.03))
        max_step = math.radians(300.0) * dt
        self.servo += min(max(target - self.servo, -max_step), max_step)
        drive = self.cstm.step(self.servo * ARM_MM, dt) / ARM_MM
        omega, zeta = 10.0, 0.7
        substeps = 4
        h = dt / substeps
        for _ in range(substeps):
            accel = omega ** 2 * (drive - self.angle) - 2.0 * zeta * omega * self.rate
            self.rate += h * accel
            self.angle += h * self.rate
        self.measured = self.angle
        return measurement


def hold_reference(t: float) -> float:
    return math.radians(-45.0) if t >= 10.0 else math.radians(-60.0)


def sine_reference(t: float) -> float:
    # Sec. V.B.1 read as in the project notes: 5 deg/s angular frequency, -70..-45 deg
    return math.radians(-57.5 + 12.5 * math.cos(math.radians(5.0) * t))


def run(kind: str, reference, duration: float, params: dict | None = None,
        score_after: float = 30.0):
    controller = make_controller(kind, {**LIMITS, **(params or {})})
    plant = HystereticJoint()
    y = 0.0
    errors, commands = [], []
    controller.initialize(reference(0.0), y, reference(0.0))
    for i in range(int(round(duration / DT))):
        t = i * DT
        r = reference(t)
        u = controller.update(r, y, DT)
        commands.append(u)
        y = plant.step(u)
        if t >= score_after:
            errors.append(math.degrees(plant.angle - r))
    errors = np.asarray(errors)
    return controller, errors, np.asarray(commands)


def test_uncontrolled_plant_shows_a_hysteresis_offset():
    _, errors, _ = run('none', hold_reference, 60.0)
    assert abs(errors[-1]) > 1.0  # the CSTM leaves the joint degrees away from the reference


@pytest.mark.parametrize('kind', ['pid', 'indirect', 'l1'])
def test_feedback_laws_converge_on_a_hold(kind):
    _, errors, _ = run(kind, hold_reference, 90.0, score_after=60.0)
    assert np.abs(errors).max() < 0.3  # degrees, over the last 30 s of the hold


@pytest.mark.parametrize('kind', ['pid', 'indirect', 'l1'])
def test_feedback_laws_track_the_sine_better_than_no_control(kind):
    _, open_loop, _ = run('none', sine_reference, 150.0)
    _, errors, _ = run(kind, sine_reference, 150.0)
    rms = float(np.sqrt(np.mean(errors ** 2)))
    assert rms < 0.6 * float(np.sqrt(np.mean(open_loop ** 2)))
    assert np.all(np.isfinite(errors))


def test_adaptive_laws_beat_the_papers_pid_on_the_sine():
    rms = {}
    for kind in ('pid', 'indirect', 'l1'):
        _, errors, _ = run(kind, sine_reference, 150.0)
        rms[kind] = float(np.sqrt(np.mean(errors ** 2)))
    assert rms['indirect'] < rms['pid']
    assert rms['l1'] < rms['pid']


def test_feedforward_pid_beats_the_papers_pid():
    _, paper, _ = run('pid', sine_reference, 150.0)
    _, feedforward, _ = run('pid', sine_reference, 150.0, {'feedforward': True})
    assert np.sqrt(np.mean(feedforward ** 2)) < np.sqrt(np.mean(paper ** 2))


def test_raw_edot_term_destabilises_the_sampled_indirect_loop():
    # the reason the default drops the -de/dt/alpha term of Eq. 20 (control notes)
    _, default, _ = run('indirect', hold_reference, 40.0, score_after=20.0)
    _, raw, commands = run('indirect', hold_reference, 40.0, {'edot_term': 'raw'},
                           score_after=20.0)
    assert np.abs(default).max() < 1.0
    assert np.abs(raw).max() > 5.0 * np.abs(default).max()
    assert np.all(np.isfinite(commands))


@pytest.mark.parametrize('kind', ['indirect', 'l1'])
def test_adaptive_estimates_stay_inside_their_bounds(kind):
    controller, _, _ = run(kind, sine_reference, 120.0)
    state = controller.state()
    p = controller.params
    if kind == 'indirect':
        for key in ('chi1_hat', 'chi2_hat'):
            assert p['chi_min'] <= state[key] <= p['chi_max']
        assert 0.0 <= state['disturbance_hat'] <= p['disturbance_max']
    else:
        assert p['input_gain_min'] <= state['gamma_hat'] <= p['input_gain_max']
        assert abs(state['theta_hat_0']) <= p['theta_max']
        assert abs(state['sigma_hat']) <= p['sigma_max']


@pytest.mark.parametrize('kind', ['none', 'pid', 'indirect', 'l1'])
def test_commands_respect_the_limits_in_closed_loop(kind):
    _, _, commands = run(kind, sine_reference, 60.0, {'command_rate_max': 1.0})
    assert commands.min() >= LIMITS['command_min'] and commands.max() <= LIMITS['command_max']
    assert np.abs(np.diff(commands)).max() <= 1.0 * DT + 1e-12
