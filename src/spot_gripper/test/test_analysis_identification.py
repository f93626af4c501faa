"""Identification recovers the plant a run was recorded on, and the file it writes predicts it."""

from dataclasses import replace
import json
import math

import numpy as np
import pytest

from spot_gripper.analysis.identification import (
    IdentificationError,
    fit_plant,
    not_separated,
    recorded_run,
    value_of,
)
from spot_gripper.analysis.plant_model import RunModel
from spot_gripper.bags import write_joint_run
from spot_gripper.cli import main
from spot_gripper.config import config_path
from spot_gripper.plant import GripperPlant
from spot_gripper.plant_parameters import (
    load_plant_parameters,
    plant_text_with,
)
from spot_gripper.simulation import run_closed_loop, run_trials

NOMINAL = load_plant_parameters()
#: A robot unlike the model: every fitted value off the file's by 10-40 %.
ROBOT_VALUES = {'straight.play_deg': 3.5, 'bent.play_deg': 4.0, 'straight.nu': 4.0,
                'bent.nu': 6.5, 'straight.A': -1.1, 'bent.A': -0.7, 'straight.alpha1': 0.98,
                'link.natural_frequency_rad_s': 8.0, 'link.damping_ratio': 0.8,
                'measurement.latency_s': 0.04}


@pytest.fixture(scope='module')
def robot_file(tmp_path_factory):
    path = tmp_path_factory.mktemp('robot') / 'robot.yaml'
    path.write_text(plant_text_with(config_path('plant.yaml'), ROBOT_VALUES, '# a robot\n'))
    return path


def uncontrolled(plant, arm, duration, seed=0):
    """Return the run of ``arm`` without control, as (RecordedRun, SimulationResult)."""
    result = run_closed_loop('none', arm, 'hold', duration=duration, plant=plant, seed=seed)
    # the command in force over the sample that ends at k is the one sent at k - 1
    in_force = np.concatenate([[result.command[0]], result.command[:-1]])
    return recorded_run(f'{arm}_{seed}', arm, result.t, in_force, result.measured), result


def quiet(plant, noise=False):
    """Return ``plant`` without trial variation of its play (and without noise)."""
    measurement = plant.measurement if noise else replace(plant.measurement, noise_rad=0.0)
    return replace(plant, measurement=measurement,
                   variation=replace(plant.variation, play_fraction=0.0))


# ------------------------------------------------------------------------ the model
@pytest.mark.parametrize('arm, latency_s', [('straight', 0.02), ('bent', 0.06)])
def test_the_model_is_the_plants_measurement_sample_for_sample(arm, latency_s):
    plant = quiet(replace(NOMINAL, measurement=replace(NOMINAL.measurement,
                                                        latency_s=latency_s)))
    run, result = uncontrolled(plant, arm, 80.0, seed=5)
    reset = GripperPlant(plant, arm, seed=5, joints=('left_proximal',))
    offset = reset._chains['left_proximal'].zero_offset
    model = RunModel(run, plant)
    case = getattr(plant, arm)
    measured = model.measured(model.rest(model.allowed(case.cstm, offset), case.play_rad),
                              plant.link, latency_s)
    np.testing.assert_allclose(measured, result.measured, rtol=0, atol=1e-12)


# ------------------------------------------------------------------------ the fit
def test_noise_free_runs_give_every_fitted_value_back(robot_file):
    robot = quiet(load_plant_parameters(robot_file))
    runs = [uncontrolled(robot, arm, 100.0, seed)[0] for arm, seed in (('straight', 1),
                                                                       ('bent', 2))]
    fit = fit_plant(runs, NOMINAL, starts=1)   # from the model's values, 10-40 % off
    for p in fit.parameters:
        if not p.name.startswith('offset '):
            assert fit.values[p.name] == pytest.approx(value_of(robot, p.name), rel=1e-5), p.name
    assert max(fit.rms_rad) < 1e-9
    # the zero offset of each run, with delta / nu of the file's delta folded in
    for run, offset in zip(runs, fit.offsets_rad, strict=True):
        plant = GripperPlant(robot, run.arm, seed=int(run.name.split('_')[1]))
        cstm_r, cstm_n = getattr(robot, run.arm).cstm, getattr(NOMINAL, run.arm).cstm
        shift = (cstm_r.delta - cstm_n.delta) / cstm_r.nu / robot.moment_arm_mm
        assert offset == pytest.approx(plant._chains['left_proximal'].zero_offset + shift,
                                       abs=1e-9)


def test_noisy_runs_give_the_values_within_their_spread(robot_file):
    robot = quiet(load_plant_parameters(robot_file), noise=True)
    runs = [uncontrolled(robot, arm, 100.0, seed=3)[0] for arm in ("straight", "bent")]
    # from the model's values alone the bent arm's nu and A end in a valley of their own
    fit = fit_plant(runs, NOMINAL, starts=3)
    for p in fit.parameters:
        if p.name.startswith('offset '):
            continue
        # within the spread it reports (a lower bound: 5 of them), and that spread small
        true, value, spread = value_of(robot, p.name), fit.values[p.name], fit.std[p.name]
        assert abs(value - true) < max(5.0 * spread, 0.01 * abs(true)), p.name
        assert 0.0 < spread < 0.05 * abs(true), p.name
    # down to the measurement noise
    assert fit.rms_residual_rad == pytest.approx(robot.measurement.noise_rad, rel=0.05)
    assert not_separated(fit) == []


def test_too_short_a_run_is_fitted_with_a_warning_naming_what_it_cannot_separate(robot_file):
    # half a cycle of the hold maneuver: the loop's two sides are not both seen
    robot = quiet(load_plant_parameters(robot_file), noise=True)
    fit = fit_plant([uncontrolled(robot, 'bent', 55.0, seed=3)[0]], NOMINAL, starts=1)
    pairs = not_separated(fit)
    assert pairs and all(abs(rho) > 0.95 for _, _, rho in pairs)
    assert fit.arms == ('bent',)


def test_data_that_cannot_support_a_fit_is_refused():
    t = np.arange(0.0, 60.0, 0.02)
    still = np.full(len(t), -0.8)
    with pytest.raises(IdentificationError, match='hardly moves'):
        fit_plant([recorded_run('still', 'bent', t, still, still)], NOMINAL)
    with pytest.raises(IdentificationError, match='samples'):
        recorded_run('short', 'bent', t[:10], still[:10], still[:10])
    run, _ = uncontrolled(NOMINAL, 'straight', 40.0)
    with pytest.raises(IdentificationError, match='moving arm interpolates'):
        fit_plant([replace(run, arm='moving')], NOMINAL)


# ------------------------------------------------------------------------ the command
def bag_of(folder, plant_file, arm, seed, duration=100.0, case=None):
    """Write an uncontrolled run as campaign --bags does; return the bag's path."""
    result = run_closed_loop('none', arm, 'hold', duration=duration, plant=plant_file,
                             seed=seed)
    return write_joint_run(folder / f'{arm}_hold_none_{seed}', result.joint, result.t,
                           result.reference, result.measured, result.command,
                           case=f'{arm}_hold_none' if case is None else case)


def test_the_identified_plant_predicts_the_uncontrolled_run_it_was_identified_from(
        tmp_path):
    # the play counted twice (folded into nu and delta, and kept from the file as well) made
    # the identified plant 26 % too slow uncontrolled: 6.7 deg max error against 5.3
    duration = 120.0
    assert main(['campaign', '--controllers', 'none', '--arms', 'straight', '--trials', '1',
                 '--duration', str(duration), '--bags', '--no-figures',
                 '--out', str(tmp_path / 'day1')]) == 0
    fitted = tmp_path / 'fitted.yaml'
    assert main(['identify', str(tmp_path / 'day1' / 'bags' / 'straight_hold_none_0'),
                 '--joint', 'left_proximal', '--plant-out', str(fitted), '--arm', 'straight',
                 '--out', str(tmp_path / 'plots')]) == 0
    for name in ('max_abs_error_deg', 'phase_lag_s'):
        robot = run_trials('none', 'straight', 'hold', trials=3, duration=duration)[1]
        model = run_trials('none', 'straight', 'hold', trials=3, duration=duration,
                           plant=fitted)[1]
        want, got = robot['per_trial'][name]['mean'], model['per_trial'][name]['mean']
        assert got == pytest.approx(want, rel=0.1), name


def test_identify_takes_a_days_bags_and_writes_every_arm_with_its_provenance(
        robot_file, tmp_path, capsys):
    day = tmp_path / 'day1'
    bags = [bag_of(day, robot_file, 'straight', 1), bag_of(day, robot_file, 'bent', 2),
            bag_of(day, robot_file, 'moving', 3, duration=40.0)]
    out = tmp_path / 'robot_fitted.yaml'
    assert main(['identify', *map(str, bags), '--plant-out', str(out), '--starts', '1',
                 '--out', str(tmp_path / 'plots')]) == 0
    printed = capsys.readouterr().out
    fitted, robot = load_plant_parameters(out), load_plant_parameters(robot_file)
    scale = {'straight': robot.straight, 'bent': robot.bent}
    for arm in ('straight', 'bent'):
        assert getattr(fitted, arm).cstm.nu == pytest.approx(scale[arm].cstm.nu, rel=0.1)
        assert getattr(fitted, arm).play_rad == pytest.approx(scale[arm].play_rad, rel=0.25)
    assert fitted.link.natural_frequency_rad_s == pytest.approx(8.0, rel=0.05)
    assert fitted.measurement.latency_s == pytest.approx(0.04, abs=0.005)
    # what the file does not fit is the source's: delta, the servo, the moving arm
    assert fitted.straight.cstm.delta == NOMINAL.straight.cstm.delta
    assert fitted.servo == NOMINAL.servo and fitted.moving == NOMINAL.moving
    text = out.read_text()
    assert text.startswith('# plant identified by `spot-gripper identify`')
    for bag in bags[:2]:
        assert str(bag) in text
    assert 'RMS residual' in text and 'kept from' in text and 'delta' in text
    assert text.count('The simulated gripper') == 0   # the source's own header is not kept
    # every value with its spread beside the file's, each run's residual, what was left out
    assert 'straight.nu (per mm)' in printed and '± std' in printed
    assert 'residual RMS' in printed and 'left out' in printed and 'moving' in printed
    assert 'shifts the output as the zero offset does' in printed
    # the same as one JSON object
    assert main(['identify', *map(str, bags[:2]), '--starts', '1', '--json',
                 '--out', str(tmp_path / 'plots')]) == 0
    report = json.loads(capsys.readouterr().out)
    assert set(report['arms']) == {'straight', 'bent'}
    assert report['parameters']['bent.play']['std'] > 0.0
    assert len(report['runs']) == 2 and report['runs'][0]['rms_residual_deg'] < 0.2


def test_identify_takes_a_folder_of_bags_and_skips_its_own_plots_there(robot_file, tmp_path,
                                                                       capsys):
    # the plots go beside the bags by default; a second run on the same folder must not take
    # that plot folder for a bag
    day = tmp_path / 'day1'
    bag = bag_of(day, robot_file, 'straight', 1, duration=40.0)
    for _ in range(2):
        assert main(['identify', str(day), '--starts', '1', '--json']) == 0
        report = json.loads(capsys.readouterr().out)
        assert [run['bag'] for run in report['runs']] == [str(bag)]
    assert (day / 'analysis' / f'identify_left_proximal_{bag.name}.png').is_file()


def test_the_per_arm_form_fits_one_arm_and_keeps_the_others_values(robot_file, tmp_path,
                                                                    capsys):
    bag = bag_of(tmp_path, robot_file, 'bent', 4, case='')   # no case label: --arm says
    out = tmp_path / 'bent_fitted.yaml'
    command = ['identify', str(bag), '--joint', 'left_proximal', '--plant',
               str(config_path('plant.yaml')), '--plant-out', str(out), '--starts', '1',
               '--out', str(tmp_path / 'plots')]
    assert main(command) == 1
    assert '--arm' in capsys.readouterr().err   # without a label or --arm: which arm?
    assert main([*command, '--arm', 'bent']) == 0
    assert 'no run of the straight arm' in capsys.readouterr().out
    fitted = load_plant_parameters(out)
    assert fitted.straight == NOMINAL.straight
    assert fitted.bent.play_rad == pytest.approx(math.radians(4.0), rel=0.25)
    # a bag whose label names another arm than --arm is refused, naming both
    labelled = bag_of(tmp_path / 'labelled', robot_file, 'bent', 5, duration=40.0)
    assert main(['identify', str(labelled), '--arm', 'straight', '--starts', '1',
                 '--out', str(tmp_path / 'plots')]) == 1
    error = capsys.readouterr().err
    assert 'bent arm' in error and '--arm straight' in error


@pytest.mark.parametrize('label, arm', [
    ('straight_hold_none', 'straight'),   # campaign --bags
    ('none_bent_hold', 'bent'),           # experiment
    ('pid_moving_sine', 'moving'),
    ('bags', None), ('straight_to_bent', None), ('', None),
])
def test_a_bags_arm_is_read_from_its_case_label(label, arm):
    from spot_gripper.commands.identify import bag_arm
    assert bag_arm(label) == arm
