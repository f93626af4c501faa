"""Switching a joint's loop ON at a reference step, as the paper's maneuvers do at 20 s.

The offline run drives the same JointLoop as the node, switched ON by the maneuver at the
step: the law must start bumplessly and take the step up with its integrator.
"""

import math

import numpy as np
import pytest

from spot_gripper.simulation import run_closed_loop

RATE_STEP = 5.0 * 0.02  # config/controllers/*.yaml: command_rate_max 5 rad/s at 50 Hz


@pytest.mark.parametrize('kind', ['pid', 'indirect', 'l1'])
def test_switching_on_at_the_reference_step_is_bumpless_and_tracks(kind):
    run = run_closed_loop(kind, 'straight', 'hold', duration=60.0, seed=3)
    switch = int(np.argmax(run.t >= run.start_s))
    assert run.reference[switch] == pytest.approx(math.radians(-45.0))
    assert run.command[switch - 1] == 0.0  # OFF: the reference passed through
    assert np.abs(np.diff(run.command)).max() <= RATE_STEP + 1e-12
    # started from the OFF sample instead, the indirect law rings (RMS 6.3 deg, not 0.3)
    assert run.metrics['rms_error_deg'] < 1.5, run.metrics
