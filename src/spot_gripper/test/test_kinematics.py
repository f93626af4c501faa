"""Joint angles from marker points (Eqs. 54-64) against the forward model, and the base fit."""

import math

import numpy as np
import pytest

from spot_gripper.geometry import default_geometry
from spot_gripper.joints import ALL_JOINTS
from spot_gripper.kinematics import (
    INPUT_POINTS,
    chain_points,
    fit_base_pose,
    joint_angles,
    marker_frame,
    marker_frame_points,
    marker_points,
    points_from_markers,
    tracked_markers,
    wrap_angle,
)

GEOMETRY = default_geometry()
STRAIGHT = dict.fromkeys(ALL_JOINTS, 0.0)
BENT = {'shoulder': math.pi / 2, 'elbow': math.pi / 2, 'wrist': math.pi / 2,
        'left_proximal': 0.5, 'left_distal': 0.3, 'right_proximal': 0.4, 'right_distal': 0.2}
BASE = (1.7, 1.2, 0.4)


def angle_error(a: float, b: float) -> float:
    return abs(wrap_angle(a - b))


def input_points(angles, base_pose):
    points = chain_points(angles, base_pose)
    return {n: points[n] for n in INPUT_POINTS}


def random_poses(rng, count):
    """Random arm and gripper poses with the special cases forced in."""
    special = [STRAIGHT, BENT,
               {**BENT, 'wrist': math.pi / 2, 'shoulder': 0.0, 'elbow': 0.0},
               dict.fromkeys(ALL_JOINTS, math.pi),
               dict.fromkeys(ALL_JOINTS, -math.pi),
               dict.fromkeys(ALL_JOINTS, math.pi - 1e-9),
               dict.fromkeys(ALL_JOINTS, -math.pi + 1e-9)]
    for pose in special:
        yield pose, (rng.uniform(-2, 5), rng.uniform(-2, 5), rng.uniform(-math.pi, math.pi))
    for k in range(count - len(special)):
        angles = {n: rng.uniform(-math.pi, math.pi) for n in ALL_JOINTS}
        if k % 5 == 0:
            angles['wrist'] = math.pi / 2  # the bent-arm wrist, exactly
        if k % 7 == 0:
            near = rng.choice([math.pi, -math.pi])
            for n in ALL_JOINTS:
                angles[n] = near - math.copysign(rng.uniform(0.0, 1e-6), near)
        base = (rng.uniform(-2, 5), rng.uniform(-2, 5), rng.uniform(-math.pi, math.pi))
        yield angles, base


def test_round_trip_through_markers_returns_the_angles_for_any_pose():
    """The forward model -> LED frame -> base fit -> inverse gives back every angle."""
    rng = np.random.default_rng(54)
    worst = 0.0
    worst_base = 0.0
    count = 0
    for angles, base in random_poses(rng, 1500):
        ids, cond, xyz = marker_frame(angles, base, z_m=0.05)
        frame = points_from_markers(ids, cond, xyz)
        result = joint_angles(frame.points, frame.base.yaw)
        assert frame.untracked == ()
        for name in ALL_JOINTS:
            assert -math.pi < result[name] <= math.pi
            worst = max(worst, angle_error(result[name], angles[name]))
        worst_base = max(worst_base, math.hypot(frame.base.x - base[0], frame.base.y - base[1]),
                         angle_error(frame.base.yaw, base[2]))
        count += 1
    print(f'\nround trip over {count} poses: max joint error {worst:.3e} rad, '
          f'max base error {worst_base:.3e} (m or rad)')
    assert count >= 1000
    assert worst < 1e-9
    assert worst_base < 1e-9


def test_bent_arm_with_wrist_at_90_deg_round_trips_exactly():
    result = joint_angles(input_points(BENT, BASE), BASE[2])
    for name in ALL_JOINTS:
        assert result[name] == pytest.approx(BENT[name], abs=1e-12), name


def test_angles_at_plus_and_minus_pi_come_back_as_plus_pi():
    for value in (math.pi, -math.pi):
        result = joint_angles(input_points(dict.fromkeys(ALL_JOINTS, value), BASE), BASE[2])
        for name in ALL_JOINTS:
            assert angle_error(result[name], math.pi) < 1e-9
            assert -math.pi < result[name] <= math.pi


def test_wrap_angle_lands_in_the_half_open_interval():
    assert wrap_angle(math.pi) == math.pi
    assert wrap_angle(-math.pi) == math.pi
    assert wrap_angle(3 * math.pi) == pytest.approx(math.pi)
    assert wrap_angle(-0.5) == -0.5
    assert wrap_angle(2 * math.pi + 0.25) == pytest.approx(0.25)
    assert math.isnan(wrap_angle(math.nan))
    for value in np.linspace(-20, 20, 4001):
        wrapped = wrap_angle(float(value))
        assert -math.pi < wrapped <= math.pi
        assert math.isclose(math.cos(wrapped), math.cos(value), abs_tol=1e-9)
        assert math.isclose(math.sin(wrapped), math.sin(value), abs_tol=1e-9)


def test_straight_arm_points_along_the_base_y_axis_with_mirrored_fingers():
    base = (0.5, 0.25, 0.0)
    closed = {**STRAIGHT, 'left_proximal': 0.1, 'right_proximal': 0.1,
              'left_distal': 0.1, 'right_distal': 0.1}
    p = chain_points(closed, base)
    g = GEOMETRY
    assert p[1] == pytest.approx([0.5 + g.l0 * math.cos(g.beta0), 0.25 + g.l0 * math.sin(g.beta0)])
    # shoulder, elbow, wrist, palm on one line parallel to y
    for n in (2, 3, 4, 5):
        assert p[n][0] == pytest.approx(p[1][0])
    assert p[5][1] - p[1][1] == pytest.approx(g.upper_arm + g.forearm + g.l1 + g.wrist_link)
    # equal closing angles: the fingers mirror about the wrist axis and bend towards it
    axis_x = p[5][0]
    for left, right in ((6, 9), (7, 10), (8, 11)):
        assert p[left][0] - axis_x == pytest.approx(-(p[right][0] - axis_x))
        assert p[left][1] == pytest.approx(p[right][1])
    assert p[6][0] < axis_x  # the left finger is on the left of the pointing direction
    assert p[7][0] < p[8][0] < axis_x  # the distal links bend inward without crossing


def test_closing_is_positive_on_both_fingers():
    more_closed = {**STRAIGHT, 'left_proximal': 0.2, 'right_proximal': 0.2}
    p = chain_points(more_closed, (0.0, 0.0, 0.0))
    q = chain_points(STRAIGHT, (0.0, 0.0, 0.0))
    axis_x = p[5][0]
    # both distal joints move towards the wrist axis
    assert abs(p[7][0] - axis_x) < abs(q[7][0] - axis_x)
    assert abs(p[10][0] - axis_x) < abs(q[10][0] - axis_x)


# --- missing points ---------------------------------------------------------------------

# Which joints each point feeds (0 = the base pose), read off the chain of Eqs. 54-64.
DEPENDENT = {
    0: {'shoulder', 'elbow'},
    2: set(ALL_JOINTS),
    3: set(ALL_JOINTS) - {'shoulder'},
    5: {'wrist', 'left_proximal', 'left_distal', 'right_proximal', 'right_distal'},
    7: {'left_proximal', 'left_distal'},
    8: {'left_distal'},
    10: {'right_proximal', 'right_distal'},
    11: {'right_distal'},
}


@pytest.mark.parametrize('how', ['absent', 'nan', 'nan_y_only'])
@pytest.mark.parametrize('point', sorted(DEPENDENT))
def test_a_missing_point_makes_exactly_its_dependent_joints_nan(point, how):
    points = input_points(BENT, BASE)
    if how == 'absent':
        del points[point]
    elif how == 'nan':
        points[point] = np.array([math.nan, math.nan])
    else:
        points[point] = np.array([points[point][0], math.nan])
    result = joint_angles(points, BASE[2])
    nan_joints = {name for name, value in result.items() if math.isnan(value)}
    assert nan_joints == DEPENDENT[point]
    for name in set(ALL_JOINTS) - nan_joints:
        assert result[name] == pytest.approx(BENT[name], abs=1e-12)


def test_a_nan_base_yaw_loses_only_shoulder_and_elbow():
    result = joint_angles(input_points(BENT, BASE), math.nan)
    assert {n for n, v in result.items() if math.isnan(v)} == {'shoulder', 'elbow'}


def test_an_untracked_led_in_a_frame_gives_nan_for_its_dependent_joints_only():
    g = GEOMETRY
    for point in (2, 3, 5, 7, 8, 10, 11):
        marker = g.marker_of_point[point]
        ids, cond, xyz = marker_frame(BENT, BASE, untracked={marker})
        frame = points_from_markers(ids, cond, xyz)
        assert frame.untracked == (marker,)
        result = joint_angles(frame.points, frame.base.yaw)
        assert {n for n, v in result.items() if math.isnan(v)} == DEPENDENT[point]


def test_losing_two_base_leds_loses_the_base_pose_and_so_shoulder_and_elbow():
    ids, cond, xyz = marker_frame(BENT, BASE, untracked=set(GEOMETRY.base_marker_ids[:2]))
    frame = points_from_markers(ids, cond, xyz)
    assert not frame.base.valid
    result = joint_angles(frame.points, frame.base.yaw)
    assert {n for n, v in result.items() if math.isnan(v)} == {'shoulder', 'elbow'}


# --- the printed paper form --------------------------------------------------------------


def printed_paper_form(points, base_yaw, g):
    """Eqs. 54-64 exactly as printed: theta_W in Eqs. 57 and 59 but not in 58, 60, 63, 64."""
    def atan(a, b):
        return math.atan2(points[b][1] - points[a][1], points[b][0] - points[a][0])

    def u(angle):
        return np.array([math.cos(angle), math.sin(angle)])

    points = dict(points)
    tb = base_yaw
    points[1] = points[0] + g.l0 * u(tb + g.beta0)                                    # (61)
    ts = atan(1, 2) - (math.pi / 2 + tb)                                               # (54)
    te = atan(2, 3) - (math.pi / 2 + tb + ts)                                          # (55)
    points[4] = points[3] + g.l1 * u(math.pi / 2 + tb + ts + te)                       # (62)
    tw = atan(4, 5) - (math.pi / 2 + tb + ts + te)                                     # (56)
    points[6] = points[5] + g.l2 * u(math.pi / 2 + tb + ts + te + g.beta1)             # (63)
    points[9] = points[5] + g.l2 * u(math.pi / 2 + tb + ts + te - g.beta1)             # (64)
    tlp = -(atan(6, 7) - (math.pi / 2 + tb + ts + te + tw))                            # (57)
    tld = -(atan(7, 8) - (math.pi / 2 + tb + ts + te - tlp - g.beta2))                 # (58)
    trp = atan(9, 10) - (math.pi / 2 + tb + ts + te + tw)                              # (59)
    trd = atan(10, 11) - (math.pi / 2 + tb + ts + te + trp + g.beta2)                  # (60)
    values = {'shoulder': ts, 'elbow': te, 'wrist': tw, 'left_proximal': tlp,
              'left_distal': tld, 'right_proximal': trp, 'right_distal': trd}
    return {n: wrap_angle(v) for n, v in values.items()}


def test_printed_form_agrees_with_the_consistent_one_when_the_wrist_is_straight():
    rng = np.random.default_rng(58)
    for _ in range(200):
        angles = {n: rng.uniform(-1.5, 1.5) for n in ALL_JOINTS}
        angles['wrist'] = 0.0
        base = (rng.uniform(0, 3), rng.uniform(0, 3), rng.uniform(-math.pi, math.pi))
        points = input_points(angles, base)
        printed = printed_paper_form(points, base[2], GEOMETRY)
        ours = joint_angles(points, base[2])
        for name in ALL_JOINTS:
            assert angle_error(printed[name], ours[name]) < 1e-9, name


def test_printed_form_is_wrong_for_the_fingers_when_the_wrist_is_bent():
    """The bent arm (theta_W = 90 deg): printed Eqs. 58/60/63/64 miss theta_W."""
    points = input_points(BENT, BASE)
    printed = printed_paper_form(points, BASE[2], GEOMETRY)
    ours = joint_angles(points, BASE[2])
    for name in ('shoulder', 'elbow', 'wrist'):  # Eqs. 54-56 are unaffected
        assert angle_error(printed[name], BENT[name]) < 1e-9
    for name in ('left_proximal', 'left_distal', 'right_proximal', 'right_distal'):
        assert angle_error(ours[name], BENT[name]) < 1e-9
        # the printed form is off by many degrees
        assert angle_error(printed[name], BENT[name]) > math.radians(10), name
    # without the proximal error (Eq. 63/64), Eqs. 58/60 alone would be off by exactly theta_W
    # in opposite directions: left distal gains it, right distal loses it
    printed_ld = wrap_angle(printed['left_distal'] + printed['left_proximal']
                            - BENT['left_proximal'])
    printed_rd = wrap_angle(printed['right_distal'] + printed['right_proximal']
                            - BENT['right_proximal'])
    assert wrap_angle(printed_ld - BENT['left_distal']) == pytest.approx(-BENT['wrist'])
    assert wrap_angle(printed_rd - BENT['right_distal']) == pytest.approx(BENT['wrist'])


# --- base pose fit -------------------------------------------------------------------------


def base_leds(base_pose):
    leds = marker_points(STRAIGHT, base_pose)
    return {m: leds[m] for m in GEOMETRY.base_marker_ids}


@pytest.mark.parametrize('lost', [None, 0, 1, 2, 3])
def test_base_pose_fit_is_exact_with_four_or_any_three_leds(lost):
    rng = np.random.default_rng(7 if lost is None else lost)
    for _ in range(50):
        pose = (rng.uniform(-3, 3), rng.uniform(-3, 3), rng.uniform(-math.pi, math.pi))
        leds = base_leds(pose)
        if lost is not None:
            del leds[GEOMETRY.base_marker_ids[lost]]
        fit = fit_base_pose(leds)
        assert fit.valid
        assert fit.markers_used == (4 if lost is None else 3)
        assert (fit.x, fit.y) == pytest.approx(pose[:2], abs=1e-12)
        assert angle_error(fit.yaw, pose[2]) < 1e-12
        assert fit.rms_residual < 1e-12


def test_base_pose_is_nan_with_too_few_leds_unless_two_are_allowed():
    leds = base_leds(BASE)
    two = {m: leds[m] for m in GEOMETRY.base_marker_ids[:2]}
    fit = fit_base_pose(two)
    assert not fit.valid and math.isnan(fit.x) and fit.markers_used == 2
    fit2 = fit_base_pose(two, min_markers=2)
    assert fit2.valid and angle_error(fit2.yaw, BASE[2]) < 1e-12
    nan_led = dict(leds)
    nan_led[GEOMETRY.base_marker_ids[0]] = np.array([math.nan, 1.0])
    nan_led[GEOMETRY.base_marker_ids[1]] = np.array([math.nan, math.nan])
    assert not fit_base_pose(nan_led).valid
    with pytest.raises(ValueError, match='min_markers'):
        fit_base_pose(leds, min_markers=1)


def test_base_pose_fit_is_least_squares_under_noise_and_rejects_a_moved_led():
    rng = np.random.default_rng(3)
    leds = base_leds(BASE)
    noisy = {m: xy + rng.normal(0.0, 1e-4, 2) for m, xy in leds.items()}
    fit = fit_base_pose(noisy)
    assert math.hypot(fit.x - BASE[0], fit.y - BASE[1]) < 5e-4
    assert angle_error(fit.yaw, BASE[2]) < 5e-3
    assert 1e-5 < fit.rms_residual < 5e-4
    moved = dict(leds)
    first = GEOMETRY.base_marker_ids[0]
    moved[first] = moved[first] + np.array([0.05, 0.0])
    rejected = fit_base_pose(moved, max_rms_residual=0.01)
    assert not rejected.valid and rejected.rms_residual > 0.01


# --- marker frames -----------------------------------------------------------------------


def test_marker_frame_marks_untracked_leds_with_nan_and_negative_cond():
    marker = GEOMETRY.marker_of_point[7]
    ids, cond, xyz = marker_frame(BENT, BASE, untracked={marker}, z_m=0.1)
    row = list(ids).index(marker)
    assert cond[row] <= 0 and np.isnan(xyz[row]).all()
    others = np.delete(np.arange(len(ids)), row)
    assert (cond[others] > 0).all() and np.isfinite(xyz[others]).all()
    assert xyz[others, 2] == pytest.approx(0.1)
    assert sorted(ids.tolist()) == sorted(GEOMETRY.marker_ids)


def test_frames_ignore_unknown_leds_and_reject_duplicate_ids():
    ids, cond, xyz = marker_frame(BENT, BASE)
    extra_ids = np.append(ids, 99)
    extra_cond = np.append(cond, 1.0)
    extra_xyz = np.vstack([xyz, [[9.0, 9.0, 0.0]]])
    frame = points_from_markers(extra_ids, extra_cond, extra_xyz)
    assert joint_angles(frame.points, frame.base.yaw)['wrist'] == pytest.approx(BENT['wrist'])
    with pytest.raises(ValueError, match='twice'):
        tracked_markers(np.append(ids, ids[0]), np.append(cond, 1.0), np.vstack([xyz, xyz[:1]]))
    with pytest.raises(ValueError, match='ids'):
        tracked_markers(ids, cond[:-1], xyz)


def test_a_tracked_marker_with_a_nan_position_counts_as_untracked():
    ids, cond, xyz = marker_frame(BENT, BASE)
    marker = GEOMETRY.marker_of_point[11]
    xyz[list(ids).index(marker)] = math.nan
    frame = points_from_markers(ids, cond, xyz)
    assert frame.untracked == (marker,)


def test_forward_map_needs_every_joint_and_a_three_element_base_pose():
    with pytest.raises(ValueError, match='wrist'):
        chain_points({n: 0.0 for n in ALL_JOINTS if n != 'wrist'}, BASE)
    with pytest.raises(ValueError, match='base pose'):
        chain_points(STRAIGHT, (0.0, 0.0))


def test_quantised_markers_give_angles_within_a_few_hundredths_of_a_degree():
    """PhaseSpace resolution is 0.01 mm: the angle error it causes stays small."""
    rng = np.random.default_rng(11)
    worst = 0.0
    for _ in range(200):
        angles = {n: rng.uniform(-1.2, 1.2) for n in ALL_JOINTS}
        ids, cond, xyz = marker_frame(angles, BASE)
        xyz = np.round(xyz * 1e5) / 1e5  # 0.01 mm grid
        frame = points_from_markers(ids, cond, xyz)
        result = joint_angles(frame.points, frame.base.yaw)
        worst = max(worst, *(angle_error(result[n], angles[n]) for n in ALL_JOINTS))
    print(f'\nworst angle error from 0.01 mm quantisation: {math.degrees(worst):.4f} deg')
    assert math.degrees(worst) < 0.1


def test_a_non_finite_point_counts_as_missing_and_a_scalar_point_is_an_error():
    points = input_points(BENT, BASE)
    points[8] = np.array([math.inf, 0.0])
    result = joint_angles(points, BASE[2])
    assert {n for n, v in result.items() if math.isnan(v)} == {'left_distal'}
    points[8] = 3.0
    with pytest.raises(ValueError, match='point 8'):
        joint_angles(points, BASE[2])


def test_frame_points_do_not_alias_the_callers_arrays():
    ids, cond, xyz = marker_frame(BENT, BASE)
    frame = points_from_markers(ids, cond, xyz)
    before = joint_angles(frame.points, frame.base.yaw)
    xyz[:] = 0.0
    assert joint_angles(frame.points, frame.base.yaw) == before


def test_the_estimators_frame_points_are_the_frames_points_as_floats():
    rng = np.random.default_rng(5)
    for number in range(50):
        angles = {n: rng.uniform(-1.2, 1.2) for n in ALL_JOINTS}
        lost = set(rng.choice(GEOMETRY.marker_ids, size=number % 3, replace=False).tolist())
        ids, cond, xyz = marker_frame(angles, BASE, untracked=lost)
        xyz += rng.normal(0.0, 1e-4, xyz.shape)
        frame = points_from_markers(ids, cond, xyz, GEOMETRY, 3, 0.01)
        points, base, untracked = marker_frame_points(ids, cond, xyz, GEOMETRY, 3, 0.01)
        np.testing.assert_array_equal(
            [base.x, base.y, base.yaw, base.rms_residual, base.markers_used],
            [frame.base.x, frame.base.y, frame.base.yaw, frame.base.rms_residual,
             frame.base.markers_used])
        assert untracked == frame.untracked == tuple(m for m in GEOMETRY.marker_ids if m in lost)
        assert points.keys() == frame.points.keys()
        for number_, xy in points.items():
            np.testing.assert_array_equal(np.array(xy[:2]), frame.points[number_])
        np.testing.assert_array_equal(  # NaN where a lost LED leaves a joint unknown
            list(joint_angles(points, base.yaw).values()),
            list(joint_angles(frame.points, frame.base.yaw).values()))
    with pytest.raises(ValueError, match='twice'):
        marker_frame_points(np.append(ids, ids[0]), np.append(cond, 1.0),
                            np.vstack([xyz, xyz[:1]]), GEOMETRY)
