"""CSTM identification recovers Do et al.'s parameters from synthetic data."""

import json
import math

import numpy as np
import pytest

from spot_gripper.analysis.identification import (
    IdentificationError,
    fit_cstm,
    relative_errors,
    simulate_joint_angle,
)
from spot_gripper.bags import write_joint_run
from spot_gripper.cli import main
from spot_gripper.cstm import DO_ET_AL, BoucWenParameters, CstmModel

T = np.arange(0.0, 60.0, 0.02)
# Around the paper's -57.5 deg working point: two incommensurate sines give reversals of many
# sizes, so the exponential approach of Eq. 3 (nu) is seen as well as both slopes.
COMMAND = -1.0 + 0.22 * np.sin(0.5 * T) + 0.08 * np.sin(1.7 * T + 0.3)


def test_simulated_angle_is_the_cstm_through_the_moment_arm():
    model = CstmModel(DO_ET_AL, x_in=10.0 * COMMAND[0])
    expected = [model.output() / 10.0] + [model.step(10.0 * u, 0.02) / 10.0
                                          for u in COMMAND[1:50]]
    np.testing.assert_allclose(simulate_joint_angle(T[:50], COMMAND[:50], DO_ET_AL),
                               expected, rtol=1e-12)


def test_noise_free_data_gives_the_parameters_back_exactly():
    angle = simulate_joint_angle(T, COMMAND, DO_ET_AL, offset_rad=0.03)
    result = fit_cstm(T, COMMAND, angle, fit_offset=True, starts=2)
    assert max(relative_errors(result.params, DO_ET_AL).values()) < 1e-4
    assert result.offset_rad == pytest.approx(0.03, abs=1e-6)
    assert result.rms_residual_rad < 1e-8


def test_noisy_data_gives_the_parameters_within_the_stated_tolerance():
    # PhaseSpace-like noise: 0.06 deg RMS on the angle; the angle zero is known.
    rng = np.random.default_rng(7)
    angle = simulate_joint_angle(T, COMMAND, DO_ET_AL) + rng.normal(0.0, 1e-3, len(T))
    start = BoucWenParameters(alpha1=0.6, alpha2=1.1, A=0.5, nu=1.0, delta=-0.2)
    result = fit_cstm(T, COMMAND, angle, fit_offset=False, starts=3, initial=start)
    errors = relative_errors(result.params, DO_ET_AL)
    # the stated tolerance (identification.py): alpha 0.2 %, A and nu 1 %, delta 10 %
    assert errors['alpha1'] < 0.002 and errors['alpha2'] < 0.002
    assert errors['A'] < 0.01 and errors['nu'] < 0.01
    assert errors['delta'] < 0.1
    assert result.rms_residual_rad == pytest.approx(1e-3, rel=0.1)  # down to the noise


def test_identify_command_fits_a_bag_and_saves_the_loop_plot(tmp_path, capsys):
    # The measurement at sample k shows the command stamped at k-1 (the one in force).
    angle = np.full(len(T), np.nan)
    angle[1:] = simulate_joint_angle(T[1:], COMMAND[:-1], DO_ET_AL)
    bag = write_joint_run(tmp_path / 'run', 'left_proximal', T, COMMAND, angle,
                          command=COMMAND, storage='sqlite3')
    status = main(['identify', str(bag), '--joint', 'left_proximal', '--starts', '2',
                   '--out', str(tmp_path / 'out'), '--json'])
    assert status == 0
    report = json.loads(capsys.readouterr().out)
    for name, value in DO_ET_AL.as_dict().items():
        assert report[name] == pytest.approx(value, rel=1e-4)
    assert report['rms_residual_deg'] < 1e-6
    assert (tmp_path / 'out' / 'identify_left_proximal.png').stat().st_size > 20_000


def test_data_that_cannot_support_a_fit_is_refused():
    with pytest.raises(IdentificationError, match='hardly moves'):
        fit_cstm(T, np.full(len(T), -1.0), np.full(len(T), -1.0))
    with pytest.raises(IdentificationError, match='usable samples'):
        fit_cstm(T[:10], COMMAND[:10], COMMAND[:10])
    with pytest.raises(IdentificationError, match='moment_arm'):
        fit_cstm(T, COMMAND, COMMAND, moment_arm_mm=0.0)
    assert math.isfinite(simulate_joint_angle(T[:3], COMMAND[:3], DO_ET_AL)[-1])


def test_identify_on_a_bag_without_commands_names_the_topic(tmp_path, capsys):
    angle = simulate_joint_angle(T, COMMAND, DO_ET_AL)
    bag = write_joint_run(tmp_path / 'run', 'left_proximal', T, COMMAND, angle)
    status = main(['identify', str(bag), '--joint', 'left_proximal', '--starts', '1',
                   '--out', str(tmp_path / 'out')])
    assert status == 1
    error = capsys.readouterr().err.strip()
    assert len(error.splitlines()) == 1
    assert 'actuator_bank/command' in error and 'Traceback' not in error


def test_identify_on_a_window_with_no_samples_says_where_the_run_is(tmp_path, capsys):
    bag = write_joint_run(tmp_path / 'run', 'left_proximal', T, COMMAND, COMMAND,
                          command=COMMAND)
    assert main(['identify', str(bag), '--joint', 'left_proximal', '--start', '1000',
                 '--out', str(tmp_path / 'out')]) == 1
    error = capsys.readouterr().err.strip()
    assert len(error.splitlines()) == 1 and '--start 1000' in error and 'spans' in error
    assert not (tmp_path / 'out').exists()


def test_identify_writes_the_fit_into_a_copy_of_the_plant_file(tmp_path, capsys):
    from spot_gripper.config import config_path
    from spot_gripper.plant_parameters import load_plant_parameters
    angle = np.full(len(T), np.nan)
    angle[1:] = simulate_joint_angle(T[1:], COMMAND[:-1], DO_ET_AL)
    bag = write_joint_run(tmp_path / 'run', 'left_proximal', T, COMMAND, angle,
                          command=COMMAND)
    shipped = config_path('plant.yaml')
    before = shipped.read_bytes()
    out = tmp_path / 'robot_plant.yaml'
    assert main(['identify', str(bag), '--joint', 'left_proximal', '--starts', '2',
                 '--out', str(tmp_path / 'out'), '--plant-out', str(out),
                 '--arm', 'bent']) == 0
    assert str(out) in capsys.readouterr().out
    fitted, original = load_plant_parameters(out), load_plant_parameters()
    for name, value in DO_ET_AL.as_dict().items():
        assert getattr(fitted.bent.cstm, name) == pytest.approx(value, rel=1e-4)
    # everything else is the source file's: the other arm case, the play, the servo
    assert fitted.straight == original.straight
    assert fitted.bent.play_rad == original.bent.play_rad
    assert fitted.servo == original.servo and fitted.link == original.link
    # the shipped file is never the target, and is left as it was
    assert main(['identify', str(bag), '--joint', 'left_proximal', '--starts', '1',
                 '--out', str(tmp_path / 'out'), '--plant-out', str(shipped),
                 '--arm', 'bent']) == 1
    assert 'shipped' in capsys.readouterr().err
    assert shipped.read_bytes() == before
    # --plant-out needs the arm case the run was recorded in (a bad option: status 2)
    assert main(['identify', str(bag), '--joint', 'left_proximal',
                 '--plant-out', str(tmp_path / 'x.yaml')]) == 2
    assert '--arm' in capsys.readouterr().err
