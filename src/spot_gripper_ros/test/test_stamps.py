"""Stamp conversion: float seconds <-> builtin_interfaces/Time, bounded before it is sent."""

import math

import pytest

from spot_gripper_ros.messages import STAMP_LIMIT_S, to_seconds, to_stamp


@pytest.mark.parametrize('seconds', [0.0, 1e-9, 1.5, 1_700_000_000.123456789,
                                     STAMP_LIMIT_S - 1e-6])
def test_a_stamp_round_trips_to_the_nanosecond(seconds):
    stamp = to_stamp(seconds)
    assert 0 <= stamp.nanosec < 1_000_000_000
    assert to_seconds(stamp) == pytest.approx(seconds, abs=1e-9 * max(1.0, seconds / 1e7))


@pytest.mark.parametrize('seconds', [-1e-3, -1.6e9, 3.4e9, 2.0 ** 31, math.nan, math.inf])
def test_a_time_that_does_not_fit_a_stamp_is_refused_not_wrapped(seconds):
    # builtin_interfaces/Time.sec is int32: 3.4e9 s would go out as a negative stamp
    with pytest.raises(ValueError, match='stamp'):
        to_stamp(seconds)
