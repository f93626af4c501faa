"""The mock robot built from the mock_hardware node's parameters."""

import math

import pytest

from spot_gripper.config import ConfigError
from spot_gripper.geometry import default_geometry
from spot_gripper.mock_robot import mock_robot_from_parameters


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
])
def test_bad_values_are_refused_naming_the_key(params, key):
    with pytest.raises(ConfigError, match=f"'{key}'"):
        mock_robot_from_parameters(params)
