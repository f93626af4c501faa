"""The calibration fit and its file: zero, direction, ratio and play from settled steps.

The simulated plant (config/plant.yaml: CSTM hysteresis, output play, the torsion spring) is
driven through a servo whose truth differs from the bank file, as the command steps it; the
fit recovers the truth. The command line's bad inputs are one line and a non-zero exit.
"""

import math
import subprocess
import sys

import pytest

from spot_gripper.commissioning.calibration import (
    CALIBRATED_HEADER,
    CalibrationSample,
    CstmStatics,
    calibrated_bank_text,
    fit_transmission,
    reachable_range,
    step_targets,
)
from spot_gripper.config import ConfigError, config_path, node_parameters, parse_yaml
from spot_gripper.dynamixel.bank_config import BankConfig
from spot_gripper.dynamixel.control_table import RAD_PER_TICK
from spot_gripper.dynamixel.transmission import Transmission
from spot_gripper.plant import GripperPlant
from spot_gripper.plant_parameters import load_plant_parameters

JOINT = 'left_proximal'
FILE = Transmission(1.0, 2048, -2.618, 2.618)  # config/actuator_bank.yaml


def stepped(truth: Transmission, low_deg: float = -20.0, high_deg: float = 20.0,
            steps: int = 4, seed: int = 0) -> tuple[list[CalibrationSample], CstmStatics]:
    """Step the simulated joint as the command does; return the settled samples."""
    params = load_plant_parameters(config_path('plant.yaml'))
    case = params.straight.cstm
    plant = GripperPlant(params, 'straight', seed=seed)
    dt, command, samples = 0.02, 0.0, []
    for target, rising in step_targets(math.radians(low_deg), math.radians(high_deg), steps):
        while abs(command - target) > 1e-9:  # 15 deg/s between steps
            command += max(-0.26 * dt, min(0.26 * dt, target - command))
            plant.step({JOINT: truth.to_joint(FILE.to_ticks(command))}, dt)
        measured = []
        for k in range(45):  # 0.6 s settle, 0.3 s averaged
            plant.step({JOINT: truth.to_joint(FILE.to_ticks(command))}, dt)
            if k >= 30:
                measured.append(plant.measure_joint(JOINT))
        if rising is not None:
            ticks = truth.to_ticks(plant.servo_state()[JOINT][0])
            samples.append(CalibrationSample(ticks, sum(measured) / len(measured), rising))
    return samples, CstmStatics.of(case.alpha1, case.alpha2, case.nu, case.delta,
                                   params.moment_arm_mm)


def zero_error_deg(fit, truth: Transmission) -> float:
    return math.degrees(abs(fit.zero - truth.zero) * RAD_PER_TICK / abs(truth.ratio))


@pytest.mark.parametrize('ratio, zero', [(1.0, 2048), (-1.0, 2048), (-1.1, 2248), (1.1, 1848)])
def test_the_fit_finds_the_zero_the_direction_and_the_ratio(ratio, zero):
    truth = Transmission(ratio, zero, -2.618, 2.618)
    samples, cstm = stepped(truth)
    fit = fit_transmission(JOINT, samples, cstm)
    assert zero_error_deg(fit, truth) <= 0.5, fit
    assert fit.direction == (1 if ratio > 0 else -1)
    assert abs(fit.ratio / ratio - 1.0) <= 0.01, fit
    assert 1.0 < math.degrees(fit.play_rad) < 6.0  # the plant's dead band and hysteresis
    assert fit.residual_rad < math.radians(0.2)


def test_without_the_cstm_statics_the_ratio_carries_the_cstm_gain():
    truth = Transmission(1.1, 2048, -2.618, 2.618)
    samples, cstm = stepped(truth)
    fit = fit_transmission(JOINT, samples)  # servo -> link, the CSTM's gain 0.967 in it
    assert abs(fit.ratio / (1.1 / cstm.gain) - 1.0) <= 0.01, (fit, cstm)


def test_the_steps_stay_in_the_span_and_go_both_ways():
    targets = step_targets(-0.3, 0.2, 5)
    assert all(-0.3 <= t <= 0.2 for t, _ in targets)
    assert targets[0] == (-0.3, None)  # reached from where the servo holds: not a sample
    assert [r for _, r in targets[1:]] == [True] * 5 + [False] * 5
    with pytest.raises(ValueError, match='low < high'):
        step_targets(0.2, 0.2, 5)


def test_a_servo_that_did_not_follow_or_untracked_leds_are_refused():
    still = [CalibrationSample(2048.0 + k % 2, 0.0, k < 4) for k in range(8)]
    with pytest.raises(ValueError, match='did not follow'):
        fit_transmission(JOINT, still)
    lost = [CalibrationSample(2000.0 + 30 * k, math.nan, k < 4) for k in range(8)]
    with pytest.raises(ValueError, match='LEDs'):
        fit_transmission(JOINT, lost)


def test_the_calibrated_copy_is_a_bank_file_with_the_fit_and_a_range_the_servo_reaches():
    text = config_path('actuator_bank.yaml').read_text()
    truth = Transmission(-1.1, 2248, -2.618, 2.618)
    fit = fit_transmission(JOINT, *stepped(truth))
    limits = reachable_range(fit, -2.618, 2.618, (0, 4095))
    assert limits[0] > -2.618 and limits[1] == 2.618  # 2248 - 1.1 x 150 deg leaves 0..4095
    copy = calibrated_bank_text(text, {JOINT: fit}, 'config/actuator_bank.yaml',
                                {JOINT: limits})
    assert copy.splitlines()[0] == CALIBRATED_HEADER
    bank = BankConfig.from_parameters(node_parameters(parse_yaml(copy), 'actuator_bank'))
    joints = {j.name: j.transmission for j in bank.joints}
    assert joints[JOINT].zero == fit.zero and joints[JOINT].ratio == round(fit.ratio, 4)
    assert joints[JOINT].min_rad == round(limits[0], 3)
    assert joints['left_distal'] == FILE  # the others as they were
    with pytest.raises(ConfigError, match='right_distal is not given on one line'):
        calibrated_bank_text('right_distal:\n  id: 4\n', {'right_distal': fit}, 'f.yaml')


def cli(*arguments: str, cwd=None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, '-m', 'spot_gripper.cli', 'calibrate', *arguments],
                          capture_output=True, text=True, timeout=120, check=False, cwd=cwd)


@pytest.mark.parametrize('arguments, status, words', [
    (['--span-deg', '-170', '20', '--yes'], 2, "leaves left_proximal's range"),
    (['--span-deg', '20', '-20', '--yes'], 2, 'LOW (20) must be below HIGH'),
    (['--span-deg', '-20', '20', '--joint', 'thumb', '--yes'], 2, '--joint thumb'),
    (['--span-deg', '-20', '20', '--out', str(config_path('actuator_bank.yaml')), '--yes'],
     1, 'actuator_bank.yaml'),
    (['--span-deg', '-20', '20'], 1, 'confirm at a terminal, or give --yes'),
])
def test_bad_input_is_one_line_and_a_non_zero_exit(tmp_path, arguments, status, words):
    done = cli(*arguments, cwd=tmp_path)
    assert done.returncode == status, done.stderr
    assert words in done.stderr and len(done.stderr.strip().splitlines()) == 1, done.stderr
    assert not list(tmp_path.iterdir())  # nothing written
