"""A run shorter than its maneuver is scored on the samples of the phases it ran."""

import numpy as np
import pytest

from spot_gripper.analysis.metrics import max_abs_error_deg, rms_error_deg
from spot_gripper.simulation import run_closed_loop


@pytest.mark.parametrize('duration', [120.0, 150.0])
def test_a_short_pid_run_scores_what_the_full_run_shows_over_the_same_time(duration):
    full = run_closed_loop('pid', 'straight', 'hold', duration=None, seed=3)
    short = run_closed_loop('pid', 'straight', 'hold', duration=duration, seed=3)
    # the same trial up to the end of the short run
    n = short.t.size
    np.testing.assert_array_equal(short.measured, full.measured[:n])
    begin = short.start_s + short.settle_s
    expected = max_abs_error_deg(full.t, full.reference, full.measured, begin, duration)
    assert short.metrics['max_abs_error_deg'] == pytest.approx(expected, rel=1e-12)
    assert short.metrics['rms_error_deg'] == pytest.approx(
        rms_error_deg(full.t, full.reference, full.measured, begin, duration), rel=1e-12)
    assert short.metrics['max_abs_error_deg'] < 3.0
