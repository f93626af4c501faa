"""The mock robot's frame sequencing without DDS: free-running ticks and lockstep."""

import numpy as np
import pytest

from spot_gripper.stepping import COMMAND, REFERENCE, START, FrameStepper, RateGate

PERIOD_NS = 20_000_000   # 50 Hz


class Rig:
    """A stepper whose hooks record what it did, on a wall clock the test moves by hand."""

    def __init__(self, reference_expected=False, timeout_s=0.5, startup_timeout_s=30.0):
        self.events = []
        self.wall_s = 0.0
        self.expect_reference = reference_expected
        self.stepper = FrameStepper(
            PERIOD_NS, lambda t_ns: self.events.append(('clock', t_ns)),
            lambda: self.events.append(('frame', self.stepper.step_ns)),
            lambda dt_s: self.events.append(('plant', dt_s)),
            lambda: self.expect_reference, timeout_s, startup_timeout_s,
            clock=lambda: self.wall_s)

    def take(self):
        events, self.events = self.events, []
        return events


def test_free_running_publishes_the_first_frame_then_holds_each_command_one_frame():
    rig = Rig()
    rig.stepper.tick()
    assert rig.take() == [('clock', 0), ('frame', 0)]
    rig.stepper.tick()
    assert rig.take() == [('plant', pytest.approx(0.02)), ('clock', PERIOD_NS),
                          ('frame', PERIOD_NS)]


def test_lockstep_waits_for_the_graph_then_for_the_command_stamped_t_k():
    rig = Rig()
    assert rig.stepper.watchdog(lambda: False) is None
    assert rig.take() == [] and rig.stepper.phase == START
    assert rig.stepper.watchdog(lambda: True) is None
    assert rig.take() == [('clock', 0), ('frame', 0)]
    assert rig.stepper.phase == COMMAND
    rig.stepper.on_command(PERIOD_NS)       # not the stamp of this step: ignored
    rig.stepper.on_reference(0)             # no reference awaited: nothing
    assert rig.take() == []
    rig.stepper.on_command(0)
    assert rig.take() == [('plant', pytest.approx(0.02)), ('clock', PERIOD_NS),
                          ('frame', PERIOD_NS)]
    rig.stepper.on_command(0)               # a late duplicate of the last step's
    assert rig.take() == []
    assert rig.stepper.misses == 0


def test_lockstep_with_a_maneuver_publishes_the_markers_only_after_the_reference():
    rig = Rig(reference_expected=True)
    rig.stepper.watchdog(lambda: True)
    assert rig.take() == [('clock', 0)]
    assert rig.stepper.phase == REFERENCE
    rig.stepper.on_command(0)               # no frame yet: a command cannot answer it
    assert rig.take() == []
    rig.stepper.on_reference(0)
    assert rig.take() == [('frame', 0)]
    rig.stepper.on_reference(PERIOD_NS)     # the maneuver runs ahead: remembered
    rig.stepper.on_command(0)
    assert rig.take() == [('plant', pytest.approx(0.02)), ('clock', PERIOD_NS),
                          ('frame', PERIOD_NS)]
    assert rig.stepper.phase == COMMAND


def test_a_missed_command_is_counted_and_the_robot_steps_on_holding_the_last_one():
    rig = Rig(timeout_s=0.5)
    rig.stepper.watchdog(lambda: True)
    rig.take()
    rig.wall_s = 0.4
    assert rig.stepper.watchdog(lambda: True) is None
    rig.wall_s = 0.6
    notice = rig.stepper.watchdog(lambda: True)
    assert notice.kind == 'miss'
    assert notice.message == ('lockstep: no command for t = 0.00 s within 0.5 s; holding the '
                              'last command')
    assert rig.stepper.misses == 1
    assert rig.take() == [('plant', pytest.approx(0.02)), ('clock', PERIOD_NS),
                          ('frame', PERIOD_NS)]
    rig.wall_s = 1.0                         # the wait restarted with the new step
    assert rig.stepper.watchdog(lambda: True) is None


def test_a_missed_reference_publishes_the_frame_and_waits_for_the_command():
    rig = Rig(reference_expected=True, timeout_s=0.5)
    rig.stepper.watchdog(lambda: True)
    rig.take()
    rig.wall_s = 0.6
    assert rig.stepper.watchdog(lambda: True).kind == 'miss'
    assert rig.take() == [('frame', 0)]
    assert rig.stepper.phase == COMMAND and rig.stepper.misses == 1


def test_without_the_graph_stepping_starts_after_the_startup_timeout_saying_so():
    rig = Rig(startup_timeout_s=30.0)
    rig.wall_s = 29.0
    assert rig.stepper.watchdog(lambda: False) is None
    rig.wall_s = 31.0
    notice = rig.stepper.watchdog(lambda: False)
    assert notice.kind == 'unready_start'
    assert rig.take() == [('clock', 0), ('frame', 0)]
    assert rig.stepper.misses == 0


@pytest.mark.parametrize('period', [0, -5, 2.5e7])
def test_a_frame_period_must_be_a_positive_integer_of_nanoseconds(period):
    with pytest.raises(ValueError, match='frame_period_ns'):
        FrameStepper(period, print, print, print)


def _passed(gate, times_ns):
    return [t for t in times_ns if gate.due(t)]


def test_a_rate_gate_thins_240_hz_frames_to_50_hz_over_a_long_run():
    frames = [round(k * 1e9 / 240) for k in range(240 * 60)]  # one minute at 240 Hz
    passed = _passed(RateGate(50.0), frames)
    assert len(passed) == pytest.approx(50 * 60, abs=1)
    assert passed[0] == 0
    gaps_ms = list(np.diff(passed) * 1e-6)
    # after the first gap (at least half a period) within a frame of the period
    assert gaps_ms[0] >= 10.0
    assert min(gaps_ms[1:]) > 15.0 and max(gaps_ms) < 25.0


def test_a_rate_gate_at_the_frame_rate_keeps_every_jittering_frame():
    jitter_ns = [0, 3_000_000, -4_000_000, 1_000_000, -2_000_000]
    frames = [k * PERIOD_NS + jitter_ns[k % 5] for k in range(1, 500)]
    assert _passed(RateGate(50.0), frames) == frames


def test_a_rate_gate_passes_every_frame_of_a_slower_stream_and_at_rate_zero():
    slow = [k * 100_000_000 for k in range(20)]  # 10 Hz
    assert _passed(RateGate(50.0), slow) == slow
    fast = [k * 1_000_000 for k in range(100)]
    assert _passed(RateGate(0.0), fast) == fast


def test_a_rate_gate_restarts_on_a_time_that_steps_back():
    gate = RateGate(10.0)
    assert gate.due(50 * 10**9) and not gate.due(50 * 10**9 + 10**6)
    # a restarted clock: the first frame of the new time base is published
    assert gate.due(10**6)
    assert not gate.due(2 * 10**6)


@pytest.mark.parametrize('rate', [-1.0, float('nan'), float('inf')])
def test_a_rate_gate_refuses_a_rate_that_is_not_a_finite_number_at_least_zero(rate):
    with pytest.raises(ValueError, match='rate'):
        RateGate(rate)
