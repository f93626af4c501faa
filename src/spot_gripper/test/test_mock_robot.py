"""The mock robot built from the mock_hardware node's parameters."""

import math

import pytest

from spot_gripper.config import ConfigError
from spot_gripper.dynamixel.control_table import RAD_PER_TICK
from spot_gripper.dynamixel.transmission import Transmission
from spot_gripper.geometry import default_geometry
from spot_gripper.joints import GRIPPER_JOINTS
from spot_gripper.mock_robot import (
    MOCK_ROBOT_SPECS,
    ServoTruth,
    mock_robot_from_parameters,
    servo_truths,
)
from spot_gripper.schema import check_params

#: the bank file's transmission of a joint (config/actuator_bank.yaml)
FILE = Transmission(ratio=1.0, zero=2048, min_rad=-2.618, max_rad=2.618)


def test_the_defaults_are_the_straight_arm_at_the_table_point_with_no_noise_or_occlusion():
    robot = mock_robot_from_parameters({})
    assert robot.base_pose == (1.2, 1.2, 0.0)
    assert robot.marker_noise_m == 0.0
    assert robot.occlusion.probability == 0.0
    _, ids, cond, _ = robot.marker_frame()
    assert sorted(ids.tolist()) == sorted(default_geometry().marker_ids)
    assert (cond > 0).all()


def test_whole_numbers_are_taken_for_floats_and_minus_one_means_every_led():
    robot = mock_robot_from_parameters({'base_pose.yaw_deg': 90, 'marker_noise_mm': 1,
                                        'occlusion.probability': 1,
                                        'occlusion.markers': [-1]})
    assert robot.base_pose[2] == pytest.approx(math.pi / 2)
    assert robot.marker_noise_m == pytest.approx(0.001)
    assert robot.occlusion.markers == ()
    _, _, cond, _ = robot.marker_frame()
    assert (cond <= 0).all()  # every LED occluded


def test_only_the_listed_leds_are_occluded():
    tip = default_geometry().marker_of_point[11]
    robot = mock_robot_from_parameters({'occlusion.probability': 1.0,
                                        'occlusion.markers': [tip], 'frame_rate': 240.0})
    _, ids, cond, _ = robot.marker_frame()
    assert [int(i) for i, c in zip(ids, cond, strict=True) if c <= 0] == [tip]


@pytest.mark.parametrize(('params', 'key'), [
    ({'arm': 'crooked'}, 'arm'),
    ({'seed': -1}, 'seed'),
    ({'marker_noise_mm': 11.0}, 'marker_noise_mm'),
    ({'occlusion.burst_frames': 0}, 'occlusion.burst_frames'),
    ({'truth.left_distal.direction': 2}, 'truth.left_distal.direction'),
    ({'truth.right_proximal.ratio': -1.1}, 'truth.right_proximal.ratio'),
    ({'truth.left_proximal.zero_offset_ticks': 5000}, 'truth.left_proximal.zero_offset_ticks'),
])
def test_bad_values_are_refused_naming_the_key(params, key):
    with pytest.raises(ConfigError, match=f"'{key}'"):
        mock_robot_from_parameters(params)


def test_by_default_the_servos_sit_on_the_plant_as_the_bank_file_says():
    truths = servo_truths(check_params(MOCK_ROBOT_SPECS, {}))
    assert set(truths) == set(GRIPPER_JOINTS)
    assert all(t.transmission(FILE) == FILE for t in truths.values())
    reversed_file = Transmission(-1.5, 1000, -1.0, 1.0)
    assert ServoTruth().transmission(reversed_file) == reversed_file


@pytest.mark.parametrize(('truth', 'plant_rad', 'ticks'), [
    # the calibrations a commissioning run must find: a zero 200 ticks off, a reversed
    # winding, a ratio of 1.1, and all three
    (ServoTruth(zero_offset_ticks=200), 0.5, 2048 + 200 + 0.5 / RAD_PER_TICK),
    (ServoTruth(direction=-1), 0.5, 2048 - 0.5 / RAD_PER_TICK),
    (ServoTruth(ratio=1.1), 0.5, 2048 + 1.1 * 0.5 / RAD_PER_TICK),
    (ServoTruth(-114, -1, 1.1), -0.3, 2048 - 114 + 1.1 * 0.3 / RAD_PER_TICK),
])
def test_a_truth_off_the_bank_file_maps_the_plant_to_other_ticks(truth, plant_rad, ticks):
    true = truth.transmission(FILE)
    assert true.to_ticks(plant_rad) == pytest.approx(ticks)
    assert true.to_joint(ticks) == pytest.approx(plant_rad)
    # what the bank (the file) reads for that servo is not where the plant is
    assert FILE.to_joint(ticks) != pytest.approx(plant_rad)


def test_the_truth_is_read_per_joint_from_the_parameters():
    truths = servo_truths(check_params(MOCK_ROBOT_SPECS, {
        'truth.left_proximal.zero_offset_ticks': 114, 'truth.right_distal.direction': -1,
        'truth.right_distal.ratio': 1.1}))
    assert truths['left_proximal'] == ServoTruth(114, 0, 0.0)
    assert truths['right_distal'] == ServoTruth(0, -1, 1.1)
    assert truths['left_distal'] == ServoTruth()
