"""Switching a joint's loop ON at a reference step, as the paper's maneuvers do at 20 s.

The node switches the law ON through the JointLoop; it must track as well as a law started at
the switch (what ``spot-gripper simulate`` does), for every law.
"""

import math

import numpy as np
import pytest

from spot_gripper.config import config_path
from spot_gripper.controllers.factory import read_controller_file
from spot_gripper.controllers.loop import JointLoop
from spot_gripper.maneuvers import load_maneuver
from spot_gripper.plant import GripperPlant, load_plant_parameters
from spot_gripper.simulation import run_closed_loop

JOINT = 'left_proximal'
DT = 0.02


def rms_with_loop_switched_on(kind: str, duration_s: float = 60.0, seed: int = 3) -> float:
    settings = read_controller_file(config_path(f'controllers/{kind}.yaml')).settings[JOINT]
    loop = JointLoop(JOINT, settings)
    plant = GripperPlant(load_plant_parameters(), 'straight', seed=seed, joints=(JOINT,))
    maneuver = load_maneuver(kind='hold', duration_s=duration_s)
    errors = []
    for k in range(int(duration_s / DT)):
        t = k * DT
        y = plant.measure_joint(JOINT)
        r = maneuver.reference(t)
        u = loop.step(r, y, None if k == 0 else DT, enabled=maneuver.controller_on(t))
        assert math.isfinite(u)
        plant.step({JOINT: u}, DT)
        if t > maneuver.start_s + 10.0:
            errors.append(y - r)
    return math.degrees(float(np.sqrt(np.mean(np.square(errors)))))


@pytest.mark.parametrize('kind', ['pid', 'indirect', 'l1'])
def test_switching_on_at_the_reference_step_tracks_like_a_law_started_there(kind):
    switched = rms_with_loop_switched_on(kind)
    started = run_closed_loop(kind, 'straight', 'hold', duration=60.0, seed=3)
    assert switched < 1.5 * started.metrics['rms_error_deg'] + 0.2, (switched, started.metrics)
