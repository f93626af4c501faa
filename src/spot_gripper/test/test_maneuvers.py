"""The Table 2 reference trajectories: timing, limits, the two readings of "5 deg/s"."""

import math

import numpy as np
import pytest

from spot_gripper.config import ConfigError
from spot_gripper.maneuvers import (
    Maneuver,
    ManeuverParameters,
    load_maneuver,
    maneuver_from_parameters,
)

DEG = math.pi / 180.0


def test_zero_until_the_controller_is_switched_on_at_20_s():
    m = Maneuver(ManeuverParameters(kind='sine'))
    t = np.arange(0.0, 20.0, 0.02)
    assert np.all(m.references(t) == 0.0)
    assert not m.controller_on(19.99)
    assert m.controller_on(20.0)
    assert m.reference(20.0) == pytest.approx(-45.0 * DEG)


def test_sine_oscillates_between_minus_70_and_minus_45_with_a_72_s_period():
    m = Maneuver(ManeuverParameters(kind='sine'))
    assert m.period_s == pytest.approx(72.0)
    t = np.arange(20.0, 500.0, 0.01)
    r = m.references(t)
    assert r.min() == pytest.approx(-70.0 * DEG, abs=1e-6)
    assert r.max() == pytest.approx(-45.0 * DEG, abs=1e-6)
    assert m.reference(20.0 + 36.0) == pytest.approx(-70.0 * DEG)
    assert m.reference(20.0 + 72.0) == pytest.approx(-45.0 * DEG)
    # angular frequency 5 deg/s: the steepest slope is amplitude * omega
    slope = np.max(np.abs(np.diff(r) / 0.01))
    assert slope == pytest.approx(12.5 * DEG * 5.0 * DEG, rel=1e-3)
    assert m.transient_window() == (20.0, 500.0)
    assert m.steady_window() is None


def test_hold_ends_in_a_steady_state_at_minus_45_after_whole_cycles():
    m = Maneuver(ManeuverParameters(kind='hold', transient_cycles=4))
    start, end = m.transient_window()
    assert (start, end) == pytest.approx((20.0, 20.0 + 4 * 72.0))
    assert m.steady_window() == pytest.approx((end, 500.0))
    t = np.arange(end, 500.0, 0.5)
    assert np.allclose(m.references(t), -45.0 * DEG)
    # continuous where the steady phase starts
    assert m.reference(end - 0.02) == pytest.approx(-45.0 * DEG, abs=1e-4)
    assert m.reference(end - 36.0) == pytest.approx(-70.0 * DEG)


def test_ramp_reading_moves_at_5_deg_per_second():
    m = Maneuver(ManeuverParameters(kind='sine', speed_meaning='ramp_rate'))
    assert m.period_s == pytest.approx(10.0)
    t = np.arange(20.0, 100.0, 0.01)
    r = m.references(t)
    slopes = np.abs(np.diff(r) / 0.01)
    assert np.median(slopes) == pytest.approx(5.0 * DEG, rel=1e-6)
    assert r.min() == pytest.approx(-70.0 * DEG, abs=1e-6)
    assert r.max() == pytest.approx(-45.0 * DEG, abs=1e-6)


def test_the_config_file_gives_the_paper_maneuver_and_kind_can_be_overridden():
    hold = load_maneuver()
    assert hold.params == ManeuverParameters()
    sine = load_maneuver(kind='sine', duration_s=100.0)
    assert sine.kind == 'sine'
    assert sine.duration_s == 100.0


def test_only_the_maneuver_joints_move():
    m = Maneuver(ManeuverParameters(kind='sine', joints=('left_proximal',)))
    refs = m.joint_references(60.0)
    assert refs['left_proximal'] == pytest.approx(m.reference(60.0))
    assert refs['right_distal'] == 0.0


@pytest.mark.parametrize('section, key', [
    ({'kind': 'spiral'}, 'kind'),
    ({'upper_deg': -80.0}, 'upper'),
    ({'speed_deg_s': 'fast'}, 'speed_deg_s'),
    ({'wobble': 1.0}, 'wobble'),
    ({'joints': ['thumb']}, 'thumb'),
])
def test_bad_parameters_are_rejected_naming_the_key(section, key):
    with pytest.raises(ConfigError, match=key):
        maneuver_from_parameters(section)


def test_degree_keys_are_converted():
    params = maneuver_from_parameters({'upper_deg': -30.0, 'lower_deg': -60.0, 'kind': 'sine'})
    assert params.upper_rad == pytest.approx(-30.0 * DEG)
    assert params.lower_rad == pytest.approx(-60.0 * DEG)


def test_a_shortened_hold_maneuver_ends_inside_the_phase_it_reached():
    # a 150 s run ends inside the first cycles of the transient phase: its last sample is
    # still the oscillation, not the steady-state reference the full maneuver reaches later
    full = load_maneuver(kind='hold')
    short = load_maneuver(kind='hold', duration_s=150.0)
    t = np.arange(0.0, 150.0 + 1e-9, 0.02)
    np.testing.assert_array_equal(short.references(t), full.references(t))
    assert short.transient_window() == (20.0, 150.0)
    assert short.steady_window() is None
