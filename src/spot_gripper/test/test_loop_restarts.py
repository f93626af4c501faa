"""The loop's rules around its commands, no ROS.

None before a reference, none against a servo that does not follow, and a new time base when
the stamps go back for good.
"""

import math

import numpy as np
import pytest

from spot_gripper.controllers import CONTROLLER_TYPES
from spot_gripper.controllers.factory import read_controller_file
from spot_gripper.controllers.loop import FAR, FOLLOWED, QUIET, JointLoop
from spot_gripper.controllers.timebase import REBASE_SAMPLES, SampleTimes

DT = 0.02
RATE_STEP = 5.0 * DT  # the limits below: command_rate_max 5 rad/s at 50 Hz
LIMITS = ('limits: {command_min: -1.75, command_max: 0.5, command_rate_max: 5.0, '
          'state_timeout_s: 0.25, lag_max: 0.3, lag_time_s: 0.5}')


def loop_of(tmp_path, kind: str = 'pid') -> JointLoop:
    path = tmp_path / 'controller.yaml'
    path.write_text('joint_controller:\n  ros__parameters:\n    joints: [left_proximal]\n'
                    f'    left_proximal:\n      type: {kind}\n      {LIMITS}\n')
    return JointLoop('left_proximal', read_controller_file(path).settings['left_proximal'])


@pytest.mark.parametrize('kind', CONTROLLER_TYPES)
def test_nothing_is_commanded_before_a_finite_reference(tmp_path, kind):
    loop = loop_of(tmp_path, kind)
    # markers and servo disagree by 10 deg; no maneuver runs
    for dt in (None, DT, DT):
        assert loop.step(math.nan, -0.17, dt, holding=0.0) is None
    assert not loop.has_reference and loop.last_command is None
    first = loop.step(-0.5, -0.17, DT, holding=0.0)
    assert first == 0.0  # where the servo holds, not where the markers put the joint
    assert loop.has_reference
    # a NaN reference later is the law's hold, not "no reference"
    assert loop.step(math.nan, -0.17, DT, holding=first) == first


@pytest.mark.parametrize('kind', ['pid', 'indirect', 'l1'])
def test_a_servo_that_goes_quiet_stops_the_law_and_it_restarts_where_the_servo_holds(
        tmp_path, kind):
    loop = loop_of(tmp_path, kind)
    reference, measured = -0.8, -0.3
    commands = [loop.step(reference, measured, None, holding=-0.3)]
    for _ in range(10):
        commands.append(loop.step(reference, measured, DT, holding=commands[-1]))
    # the bank freezes: its last report ages by one sample each sample
    stopped = commands[-1]
    quiet = [loop.step(reference, measured, DT, holding=stopped, holding_age_s=age)
             for age in np.arange(1, 60) * DT]
    assert loop.not_followed == 1 and loop.not_followed_reason == QUIET
    followed = quiet[:12]  # up to 0.25 s old: still taken as the servo's state
    assert all(c is not None for c in followed)
    assert all(c is None for c in quiet[12:])  # left out: the law does not integrate
    updates = loop.law.counters.updates
    # the bank resumes: the servo stopped 0.05 rad short of its last goal
    servo = followed[-1] + 0.05
    restart = [loop.step(reference, measured, DT, holding=servo)]
    for _ in range(20):
        restart.append(loop.step(reference, measured, DT, holding=restart[-1]))
    assert restart[0] == pytest.approx(servo)
    assert np.abs(np.diff(restart)).max() <= RATE_STEP + 1e-12
    assert loop.follow_state == FOLLOWED and loop.law.counters.updates > updates


def test_a_servo_that_stays_far_from_the_command_restarts_the_loop_from_it(tmp_path):
    loop = loop_of(tmp_path, 'pid')
    reference, measured, stuck = -0.8, -0.3, -0.3  # a servo stopped by its Bus Watchdog
    commands = [loop.step(reference, measured, None, holding=stuck)]
    for _ in range(200):
        commands.append(loop.step(reference, measured, DT, holding=stuck))
    assert loop.not_followed >= 1 and loop.not_followed_reason == FAR
    # the law ran at most lag_time_s past lag_max from the servo each time:
    # no wind-up to the limit (-1.75 rad) as the PID does against a servo that never moves
    assert min(commands) > -1.0
    restarted = [i for i in range(1, len(commands)) if commands[i] == stuck]
    assert restarted and all(c is not None for c in commands)


def test_without_a_servo_report_the_follow_rule_does_not_apply(tmp_path):
    loop = loop_of(tmp_path, 'pid')  # the offline run: the servo's position at the start only
    commands = [loop.step(-0.8, -0.3, None, holding=-0.3)]
    commands += [loop.step(-0.8, -0.3, DT) for _ in range(200)]
    assert loop.not_followed == 0 and all(c is not None for c in commands)


def test_restart_starts_again_where_the_servo_holds_rate_limited(tmp_path):
    loop = loop_of(tmp_path, 'pid')
    for dt in [None] + [DT] * 50:
        before = loop.step(-0.8, -0.3, dt, holding=-0.3 if dt is None else None)
    loop.restart()
    after = [loop.step(-0.8, -0.3, None, holding=-0.2)]
    after += [loop.step(-0.8, -0.3, DT, holding=after[-1]) for _ in range(10)]
    assert before != -0.2 and after[0] == -0.2
    assert np.abs(np.diff(after)).max() <= RATE_STEP + 1e-12


def test_sample_times_give_intervals_and_hold_a_stamp_that_does_not_advance():
    times = SampleTimes()
    assert times.advance(10.0).dt is None  # the first
    assert times.advance(10.02).dt == pytest.approx(0.02)
    assert times.advance(10.02).stale and times.advance(9.0).stale
    assert times.advance(10.04).dt == pytest.approx(0.02)  # from the last good stamp
    for bad in (-5.0, math.nan, math.inf, 2.0 ** 31):
        assert times.advance(bad).bad
    assert times.advance(10.06).dt == pytest.approx(0.02)
    assert (times.stale, times.bad, times.time_base_changes) == (2, 4, 0)


def test_stamps_that_go_back_for_good_are_a_new_time_base():
    times = SampleTimes()
    for k in range(100):
        times.advance(35.0 + k * DT)
    # the mock restarted: its stamps start again at 0
    held = [times.advance(k * DT) for k in range(REBASE_SAMPLES)]
    assert all(i.stale for i in held[:-1]) and held[-1].new_base and held[-1].dt is None
    assert times.time_base_changes == 1
    assert times.last_change == (pytest.approx(35.0 + 99 * DT), pytest.approx(4 * DT))
    assert times.advance(REBASE_SAMPLES * DT).dt == pytest.approx(DT)
    # a lone stamp from the past (a stray message) is held, never a new base
    assert times.advance(0.05).stale
    assert times.advance((REBASE_SAMPLES + 1) * DT).dt == pytest.approx(DT)
    assert times.time_base_changes == 1
