"""The joint estimator's core: marker frames as arrays in, joint estimates and counters out."""

import math

import numpy as np
import pytest

from spot_gripper.config import ConfigError
from spot_gripper.geometry import default_geometry
from spot_gripper.joints import ALL_JOINTS
from spot_gripper.kinematics import marker_frame, wrap_angle
from spot_gripper.marker_estimator import (
    JOINT_ESTIMATOR_SCHEMA,
    MalformedFrameError,
    MarkerEstimator,
    StampOrderError,
    estimator_from_parameters,
    window_health,
)

GEOMETRY = default_geometry()
BENT = {'shoulder': math.pi / 2, 'elbow': math.pi / 2, 'wrist': math.pi / 2,
        'left_proximal': 0.5, 'left_distal': 0.3, 'right_proximal': 0.4, 'right_distal': 0.2}
BASE = (1.7, 1.2, 0.4)


def frame(angles=BENT, untracked=()):
    return marker_frame(angles, BASE, GEOMETRY, untracked=untracked)


def test_a_frame_gives_every_angle_the_base_pose_and_no_velocity_yet():
    estimator = MarkerEstimator(GEOMETRY)
    estimate = estimator.estimate(3.0, *frame())
    assert estimate.stamp_s == 3.0
    assert list(estimate.positions) == list(ALL_JOINTS)
    for name in ALL_JOINTS:
        assert abs(wrap_angle(estimate.positions[name] - BENT[name])) < 1e-9, name
    assert all(math.isnan(v) for v in estimate.velocities.values())
    assert (estimate.base.x, estimate.base.y, estimate.base.yaw) == pytest.approx(BASE)
    assert estimator.totals.frames == 1


def test_velocities_follow_a_constant_rate_on_the_capture_stamps():
    estimator = MarkerEstimator(GEOMETRY, joints=['left_proximal', 'wrist'], cutoff_hz=5.0)
    for k in range(200):
        t = 10.0 + 0.02 * k
        estimate = estimator.estimate(t, *frame({**BENT, 'left_proximal': 0.1 + 0.3 * t}))
    assert list(estimate.velocities) == ['left_proximal', 'wrist']
    assert estimate.velocities['left_proximal'] == pytest.approx(0.3, abs=1e-6)
    assert estimate.velocities['wrist'] == pytest.approx(0.0, abs=1e-6)


def test_an_untracked_led_makes_its_joints_nan_and_is_counted_per_led():
    marker = GEOMETRY.marker_of_point[7]
    estimator = MarkerEstimator(GEOMETRY)
    estimate = estimator.estimate(1.0, *frame(untracked={marker}))
    assert estimate.untracked == (marker,)
    assert math.isnan(estimate.positions['left_distal'])
    assert not math.isnan(estimate.positions['right_distal'])
    assert estimator.totals.untracked[marker] == 1
    assert estimator.last_untracked == (marker,)


def test_a_malformed_frame_raises_is_counted_and_changes_no_estimate():
    estimator = MarkerEstimator(GEOMETRY)
    estimator.estimate(1.0, *frame())
    ids, cond, xyz = frame()
    with pytest.raises(MalformedFrameError):
        estimator.estimate(1.02, np.append(ids, ids[0]), np.append(cond, 1.0),
                           np.vstack([xyz, xyz[:1]]))
    estimator.reject_malformed()   # one the node could not unpack
    assert estimator.totals.malformed == 2
    assert estimator.totals.frames == 1
    second = estimator.estimate(1.02, *frame())   # the stamp 1.02 was not taken
    assert not math.isnan(second.velocities['left_proximal'])


def test_after_one_stamp_far_ahead_the_fifth_in_order_is_a_new_time_base():
    estimator = MarkerEstimator(GEOMETRY)
    estimator.estimate(2.0, *frame())
    estimator.estimate(2e9, *frame())
    for k in range(1, 5):
        with pytest.raises(StampOrderError):
            estimator.estimate(2.0 + 0.02 * k, *frame())
    estimate = estimator.estimate(2.1, *frame())
    assert estimate.new_time_base
    assert estimator.totals.out_of_order == 4
    assert estimator.totals.time_base_changes == 1
    assert not estimator.estimate(2.12, *frame()).new_time_base


def test_a_window_counts_its_own_frames_and_rates_from_the_stamps():
    estimator = MarkerEstimator(GEOMETRY, start_s=100.0)
    for k in range(11):
        estimator.estimate(5.0 + 0.02 * k, *frame())
    window = estimator.take_window(102.0)
    assert window.counts.received == 11
    assert window.arrival_rate_hz == pytest.approx(5.5)
    assert window.capture_rate_hz == pytest.approx(50.0)
    health = window_health(estimator, window, min_rate_hz=1.0, source='phasespace/markers')
    assert health.level == 'ok' and health.message == '5.5 frames/s'
    assert health.values['frames_estimated'] == 11
    assert health.values['capture_rate_hz'] == '50.00'
    silent = window_health(estimator, estimator.take_window(103.0), 1.0, 'phasespace/markers')
    assert silent.level == 'warn'
    assert silent.message == 'no marker frames on phasespace/markers'
    assert silent.values['frames_estimated'] == 11   # totals since start
    assert silent.values['capture_rate_hz'] == ''


def test_health_warns_naming_each_problem_of_the_window():
    marker = GEOMETRY.marker_of_point[11]
    estimator = MarkerEstimator(GEOMETRY)
    estimator.estimate(1.0, *frame(untracked={marker}))
    estimator.reject_malformed()
    with pytest.raises(StampOrderError):
        estimator.estimate(0.5, *frame())
    health = window_health(estimator, estimator.take_window(1.0), 0.0, 'markers')
    assert health.level == 'warn'
    assert f'untracked LED(s) [{marker}]' in health.message
    assert '1 malformed frame(s) dropped' in health.message
    assert '1 out-of-order frame(s) dropped' in health.message
    assert health.values[f'untracked_frames.{marker}'] == 1
    assert health.values['untracked_now'] == str(marker)
    assert health.values['frames_received'] == 3


def test_a_slow_stream_warns_with_its_rate():
    estimator = MarkerEstimator(GEOMETRY, start_s=0.0)
    estimator.estimate(1.0, *frame())
    health = window_health(estimator, estimator.take_window(1.0), 20.0, 'markers')
    assert health.message == 'frame rate 1.0 Hz below 20 Hz'


@pytest.mark.parametrize(('arguments', 'message'), [
    ({'joints': ['elbow', 'knee']}, 'knee'),
    ({'joints': ['elbow', 'elbow']}, 'distinct'),
    ({'joints': []}, 'distinct'),
    ({'min_base_markers': 5}, 'min_markers'),
    ({'cutoff_hz': 0.0}, 'cut-off'),
])
def test_bad_settings_are_refused_naming_them(arguments, message):
    with pytest.raises((ConfigError, ValueError), match=message):
        MarkerEstimator(GEOMETRY, **arguments)


def test_the_node_parameters_build_the_estimator_with_the_geometry_file_as_defaults():
    estimator = estimator_from_parameters({'velocity.cutoff_hz': 7, 'joints': ['wrist']})
    assert estimator.cutoff_hz == 7.0
    assert estimator.joints == ('wrist',)
    assert estimator.geometry.marker_of_point == GEOMETRY.marker_of_point
    assert estimator.geometry.l1 == pytest.approx(GEOMETRY.l1)
    assert JOINT_ESTIMATOR_SCHEMA.spec_of('geometry.point_marker_ids.p2').read_only
    assert not JOINT_ESTIMATOR_SCHEMA.spec_of('velocity.cutoff_hz').read_only


@pytest.mark.parametrize(('params', 'key'), [
    ({'velocity.cutoff_hz': 0.0}, 'velocity.cutoff_hz'),
    ({'geometry.l2_mm': -4.0}, 'geometry.l2_mm'),
    ({'geometry.base_marker_ids': [0, 1]}, 'base_marker_ids'),
    ({'geometry.l9_mm': 4.0}, 'geometry.l9_mm'),
    ({'joints': ['elbow', 'elbow']}, 'joints'),
    ({'base_pose.min_markers': 5}, 'base_pose.min_markers'),
])
def test_bad_node_parameters_are_refused_naming_the_key(params, key):
    with pytest.raises(ConfigError, match=key.replace('.', r'\.')):
        estimator_from_parameters(params)
