"""The core's stamp arithmetic: seconds <-> (sec, nanosec) <-> nanoseconds, bounded."""

import math

import pytest

from spot_gripper.stamps import (
    STAMP_LIMIT_S,
    StampFields,
    from_nanoseconds,
    nanoseconds,
    stamp_fields,
    stamp_nanoseconds,
    to_seconds,
)


@pytest.mark.parametrize('seconds', [0.0, 1e-9, 1.5, 1_700_000_000.123456789,
                                     STAMP_LIMIT_S - 1e-6])
def test_seconds_become_the_fields_of_a_stamp_and_back(seconds):
    stamp = StampFields(*stamp_fields(seconds))
    assert 0 <= stamp.sec < 2 ** 31 and 0 <= stamp.nanosec < 1_000_000_000
    assert stamp_nanoseconds(stamp) == nanoseconds(seconds)
    assert to_seconds(stamp) == pytest.approx(seconds, abs=1e-9 * max(1.0, seconds / 1e7))


def test_a_stamp_is_rounded_to_the_nearest_nanosecond():
    assert stamp_fields(2.0000000014) == (2, 1)
    assert stamp_fields(2.9999999996) == (3, 0)


@pytest.mark.parametrize('seconds', [-1e-3, 3.4e9, 2.0 ** 31, math.nan, math.inf])
def test_a_time_that_does_not_fit_the_int32_seconds_is_refused(seconds):
    with pytest.raises(ValueError, match='stamp'):
        stamp_fields(seconds)


def test_a_bag_time_in_nanoseconds_reads_as_seconds():
    assert from_nanoseconds(1_500_000_000) == 1.5
    assert to_seconds(StampFields(3, 250_000_000)) == 3.25
