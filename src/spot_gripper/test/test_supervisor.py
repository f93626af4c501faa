"""The supervisor of JointLoop (rule 7): each monitor trips on what it watches, the fallback.

No ROS: the loop is driven sample by sample as the node drives it, the measurements made up
to show one misbehaviour at a time (the other monitors' thresholds relaxed), then the closed
loop on the simulated plant with extra measurement latency, single-trial and batched.
"""

from dataclasses import replace
import math

import numpy as np
import pytest

from spot_gripper.batch import Trial, file_params, run_batch
from spot_gripper.config import config_path
from spot_gripper.controllers import IndirectAdaptive
from spot_gripper.controllers.factory import read_controller_file
from spot_gripper.controllers.loop import JointLoop
from spot_gripper.controllers.supervisor import FALLBACK, HOLD, LAW, OPERATOR
from spot_gripper.maneuvers import load_maneuver
from spot_gripper.plant_parameters import load_plant_parameters
from spot_gripper.simulation import run_closed_loop

DT = 0.02
JOINT = 'left_proximal'
RATE_STEP = 5.0 * DT
RELAXED = {'error_time_s': 60.0, 'limited_time_s': 60.0, 'pinned_time_s': 600.0,
           'range_time_s': 10.0}


def settings_of(tmp_path, kind: str, supervisor: dict | None = None, law: dict | None = None):
    supervisor = {**RELAXED, **(supervisor or {})}
    text = ('joint_controller:\n  ros__parameters:\n    joints: [left_proximal]\n'
            f'    left_proximal:\n      type: {kind}\n'
            '      limits: {command_min: -1.75, command_max: 0.5, command_rate_max: 5.0}\n'
            '      supervisor: {' + ', '.join(f'{k}: {str(v).lower()}'
                                             for k, v in supervisor.items()) + '}\n')
    if law:
        text += f'      {kind}: {{' + ', '.join(f'{k}: {v}' for k, v in law.items()) + '}\n'
    path = tmp_path / f'{kind}.yaml'
    path.write_text(text)
    return read_controller_file(path).settings[JOINT]


def drive(loop: JointLoop, reference, measured, start_s: float = 0.0, holding=None):
    """Step ``loop`` through the samples; return the commands (times from ``start_s``).

    ``measured`` may be a function of the sample and the loop (a joint that follows its law).
    """
    commands = []
    for k, r in enumerate(reference):
        y = measured(k, loop) if callable(measured) else measured[k]
        held = holding(k) if callable(holding) else holding
        commands.append(loop.step(r, y, None if not commands and start_s == 0.0 else DT,
                                  holding=held, time_s=start_s + k * DT))
    return np.array(commands, dtype=float)


def test_a_steady_error_beyond_the_tolerance_trips_tracking_after_its_time(tmp_path):
    loop = JointLoop(JOINT, settings_of(tmp_path, 'pid', {'error_time_s': 2.0}))
    n = 200
    drive(loop, [-0.8] * n, [0.0] * n)
    (trip,) = loop.trips
    assert (trip.monitor, trip.law, trip.fallback) == ('tracking', 'pid', 'hold')
    assert 2.0 - 1e-9 < trip.time_s <= 2.0 + 2 * DT, trip
    assert '45.8 deg' in trip.figures and '20.1 deg' in trip.figures  # |error|, the bound
    assert loop.stage == HOLD and loop.kind == 'hold'


def ringing(samples: int, amplitude_deg: float, per_cycle: float, hz: float = 1.2):
    t = np.arange(samples) * DT
    return np.radians(amplitude_deg) * per_cycle ** (t * hz) * np.sin(2 * math.pi * hz * t)


def test_an_oscillation_that_does_not_die_away_trips_within_a_cycle_and_a_ring_does_not(
        tmp_path):
    n = 400
    reference = np.full(n, -0.8)
    # a ring that loses 5 % a cycle: tripped by its third swing beyond 2 deg (1.25 cycles)
    loop = JointLoop(JOINT, settings_of(tmp_path, 'indirect'))
    drive(loop, reference, reference + ringing(n, 10.0, 0.95))
    trip = loop.trips[0]
    assert (trip.monitor, trip.fallback) == ('oscillation', 'pid')
    first_reversal = 0.5 / 1.2
    assert trip.time_s - first_reversal < 1.0, trip
    assert 'swings beyond +-2.0 deg' in trip.figures
    # one that loses 60 % a cycle, however large, and a steady ripple below 2 deg: no trip
    for wobble in (ringing(n, 40.0, 0.4), ringing(n, 1.8, 1.0)):
        quiet = JointLoop(JOINT, settings_of(tmp_path, 'indirect'))
        drive(quiet, reference, reference + wobble)
        assert not quiet.trips


def swings(samples: int, peaks_deg: list[float], hz: float):
    """Return an error whose successive swings (half cycles of ``hz``) peak at ``peaks_deg``.

    The first swing is a step's (from its peak at t = 0), then each swing in turn; nothing
    after the last.
    """
    t = np.arange(samples) * DT
    swing = np.floor(2.0 * hz * t + 0.5).astype(int)        # 0 until the first zero crossing
    peaks = np.radians(np.array([*peaks_deg, 0.0]))[np.minimum(swing, len(peaks_deg))]
    return peaks * np.cos(2 * math.pi * hz * t)


def test_a_step_overshot_and_ringing_on_trips_the_law_on_its_third_swing(tmp_path):
    # the tuned indirect ring with 5 extra samples: 45 deg, then swings of 20 deg at 1.2 Hz
    hz, n = 1.2, 300
    reference = np.full(n, -0.8)
    loop = JointLoop(JOINT, settings_of(tmp_path, 'indirect'))
    drive(loop, reference, reference + swings(n, [45.0] + [20.0] * 8, hz))
    trip = loop.trips[0]
    assert (trip.monitor, trip.fallback) == ('oscillation', 'pid')
    first_reversal, fourth_swing = 0.25 / hz, 1.25 / hz
    assert trip.time_s < fourth_swing, trip               # not a full cycle later
    assert trip.time_s - first_reversal < 0.75 / hz, trip
    # the step's peak as the first sample watched saw it
    assert '20.0-deg swing before it, which overshot the 44.5-deg first' in trip.figures
    # a ring that dies away after as large an overshoot (the tune's plants), and a small
    # overshoot followed by a larger swing that ends there (the nominal switch-on): no trip
    for peaks in ([45.0, 15.0, 12.4, 9.2, 7.2, 5.3, 3.9, 2.9], [45.0, 2.6, 4.6]):
        quiet = JointLoop(JOINT, settings_of(tmp_path, 'indirect'))
        drive(quiet, reference, reference + swings(n, peaks, hz))
        assert not quiet.trips, (peaks, quiet.trips)


def test_the_fallback_taking_over_mid_ring_is_judged_on_whole_cycles(tmp_path):
    # the law's ring left to the fallback PID: its first swing is no step's
    hz, n = 1.2, 300
    reference = np.full(n, -0.8)
    tail = swings(n, [21.7, 8.0, 8.0, 3.0], hz)
    law = JointLoop(JOINT, settings_of(tmp_path, 'indirect'))
    drive(law, reference, reference + tail)
    assert [t.monitor for t in law.trips] == ['oscillation']
    fallback = JointLoop(JOINT, settings_of(tmp_path, 'indirect', {'armed': False}))
    assert fallback.stage == FALLBACK
    drive(fallback, reference, reference + tail)
    assert not fallback.trips and fallback.stage == FALLBACK


def test_commands_cut_by_the_limits_for_longer_than_its_time_trip_limited(tmp_path):
    loop = JointLoop(JOINT, settings_of(tmp_path, 'pid', {'limited_time_s': 1.0}, {'kp': 10.0}))
    n = 100
    commands = drive(loop, [-1.75] * n, [0.6] * n)  # rate limited, then at command_min
    (trip,) = loop.trips
    assert trip.monitor == 'limited' and 1.0 - 1e-9 < trip.time_s < 1.1
    assert np.nanmin(commands) >= -1.75


def test_an_estimate_at_its_bound_for_longer_than_its_time_trips_pinned(tmp_path):
    # chi_min at the initial estimate: the leakage holds chi1_hat and chi2_hat on it
    settings = settings_of(tmp_path, 'indirect', {'pinned_time_s': 1.0}, {'chi_min': 1.0})
    loop = JointLoop(JOINT, settings)
    drive(loop, [-0.8] * 100, [-0.8] * 100)
    (trip,) = loop.trips
    assert (trip.monitor, trip.fallback) == ('pinned', 'pid') and 1.0 - 1e-9 < trip.time_s < 1.1


def test_a_measured_angle_out_of_range_trips_range_but_one_bad_frame_does_not(tmp_path):
    loop = JointLoop(JOINT, settings_of(tmp_path, 'none', {'range_time_s': 0.2}))
    far = 0.5 + 0.3  # beyond command_max + range_margin (0.26 rad)
    measured = [-0.8] * 20 + [far] + [-0.8] * 20 + [far] * 20
    drive(loop, [-0.8] * len(measured), measured)
    (trip,) = loop.trips
    assert (trip.monitor, trip.law, trip.fallback) == ('range', 'none', 'hold')
    assert trip.time_s == pytest.approx((41 + 10) * DT)
    assert 'outside [-115.2, 43.5] deg' in trip.figures


def test_a_law_whose_command_is_not_finite_trips_at_once(tmp_path):
    class Broken(IndirectAdaptive):
        def _step(self, reference, measurement, dt, prime):
            raw = super()._step(reference, measurement, dt, prime)
            return math.nan if self.counters.updates > 30 else raw

    settings = settings_of(tmp_path, 'indirect')
    loop = JointLoop(JOINT, settings, law=Broken(settings.params(), 'broken'))
    commands = drive(loop, [-0.8] * 40, [-0.8] * 40)
    (trip,) = loop.trips
    assert (trip.monitor, trip.fallback) == ('non_finite', 'pid')
    assert trip.time_s == pytest.approx(31 * DT)  # the 31st update
    assert np.all(np.isfinite(commands)) and loop.kind == 'pid'


def test_a_trip_switches_bumplessly_and_stays_latched_until_an_operator_rearms(tmp_path):
    settings = settings_of(tmp_path, 'indirect')
    loop = JointLoop(JOINT, settings)
    n = 300
    reference = np.full(n, -0.8)
    wobble = ringing(n, 10.0, 1.0)   # while the law runs; the fallback holds the joint still
    commands = drive(loop, reference,
                     lambda k, loop: reference[k] + (wobble[k] if loop.stage == LAW else 0.0))
    (trip,) = loop.trips
    k = int(round(trip.time_s / DT))
    # the fallback PID starts from the command in force: no jump at the switch
    assert abs(commands[k + 1] - commands[k]) <= RATE_STEP + 1e-12
    assert loop.stage == FALLBACK and loop.kind == 'pid'
    # latched: a restart, OFF and ON, new gains keep the fallback
    loop.restart()
    loop.step(-0.8, -0.8, DT, holding=commands[-1], time_s=10.0)
    loop.step(-0.8, -0.8, DT, enabled=False, time_s=10.02)
    loop.step(-0.8, -0.8, DT, time_s=10.04)
    loop.apply(replace(settings, laws={**settings.laws, 'indirect': {
        **settings.laws['indirect'], 'k1': 0.5}}))
    assert loop.stage == FALLBACK and loop.kind == 'pid' and loop.trip is trip
    before = loop.step(-0.8, -0.8, DT, time_s=10.06)
    assert loop.rearm() and loop.stage == LAW and loop.trip is None
    after = loop.step(-0.8, -0.8, DT, time_s=10.08)
    assert loop.kind == 'indirect' and loop.law.params['k1'] == 0.5  # the settings applied
    assert abs(after - before) <= RATE_STEP + 1e-12
    assert not loop.rearm()  # nothing to re-arm
    assert len(loop.trips) == 1


def test_a_pid_law_and_the_fallback_pid_hold_where_the_servo_reports(tmp_path):
    # a PID law that trips holds at once, where the servo reports (fresh), else at the command
    fast = {'kp': 10.0}
    loop = JointLoop(JOINT, settings_of(tmp_path, 'pid', {'limited_time_s': 0.5}, fast))
    commands = drive(loop, [-1.75] * 60, [0.6] * 60, holding=lambda k: -0.3 if k else 0.0)
    (trip,) = loop.trips
    k = int(round(trip.time_s / DT))
    assert trip.fallback == 'hold' and np.all(commands[k + 1:] == -0.3)
    offline = JointLoop(JOINT, settings_of(tmp_path, 'pid', {'limited_time_s': 0.5}, fast))
    commands = drive(offline, [-1.75] * 60, [0.6] * 60, holding=lambda k: None if k else 0.0)
    k = int(round(offline.trips[0].time_s / DT))
    assert np.all(commands[k + 1:] == commands[k])
    # an adaptive law's fallback PID that trips in turn holds too; a held joint trips no more
    chain = JointLoop(JOINT, settings_of(tmp_path, 'indirect', {'limited_time_s': 0.5}))
    drive(chain, [-1.75] * 200, [0.6] * 200)
    assert [(t.monitor, t.law, t.fallback) for t in chain.trips] == [
        ('limited', 'indirect', 'pid'), ('limited', 'pid', 'hold')]
    assert chain.stage == HOLD


def test_armed_false_is_an_operators_trip_and_only_armed_true_rearms(tmp_path):
    settings = settings_of(tmp_path, 'l1')
    loop = JointLoop(JOINT, settings)
    drive(loop, [-0.8] * 10, [-0.8] * 10)
    off = replace(settings, supervisor={**settings.supervisor, 'armed': False})
    loop.apply(off)
    assert [t.monitor for t in loop.trips] == [OPERATOR] and loop.stage == FALLBACK
    loop.apply(replace(off, enabled=False))      # another change: still on the fallback
    assert loop.stage == FALLBACK
    loop.apply(settings)                          # armed set true: re-armed
    assert loop.stage == LAW and loop.kind == 'l1'
    # a file that says armed: false starts the joint on its fallback (no trip recorded)
    start = JointLoop(JOINT, settings_of(tmp_path, 'indirect', {'armed': False}))
    assert start.stage == FALLBACK and start.kind == 'pid' and not start.trips


def test_a_disabled_supervisor_trips_nothing(tmp_path):
    loop = JointLoop(JOINT, settings_of(tmp_path, 'indirect', {'enabled': False}))
    reference = np.full(300, -0.8)
    drive(loop, reference, reference + ringing(300, 10.0, 1.0))
    assert not loop.trips and loop.stage == LAW


def slower(extra: int):
    plant = load_plant_parameters()
    m = plant.measurement
    return replace(plant, measurement=replace(m, latency_s=m.latency_s + extra * DT))


def test_the_tuned_indirect_preset_at_five_extra_samples_stays_within_four_degrees():
    # the preset re-tuned with reference feedforward does not ring there at all; a trip, if
    # a later preset rang, would be the oscillation monitor's
    run = run_closed_loop('indirect', 'straight', 'hold',
                          params_file=config_path('controllers/tuned/indirect.yaml'),
                          plant=slower(5), duration=80.0)
    assert all(trip.monitor == 'oscillation' for trip in run.trips), run.trips
    assert run.metrics['max_abs_error_deg'] < 4.0


def test_the_indirect_gains_at_five_extra_samples_trip_and_the_fallback_tracks():
    # unsupervised: the paper's gains limit-cycle at 54 deg
    plant, duration = slower(5), 80.0
    params = config_path('controllers/indirect.yaml')
    run = run_closed_loop('indirect', 'straight', 'hold', params_file=params, plant=plant,
                          duration=duration)
    (trip,) = run.trips
    assert (trip.monitor, trip.fallback) == ('oscillation', 'pid')
    error = np.degrees(run.measured - run.reference)
    against = np.nonzero((run.t > 20.0) & (error < -2.0))[0][0]  # the first reversal
    assert trip.time_s - run.t[against] < 1.0
    assert run.metrics['max_abs_error_deg'] < 4.0
    # the batch runs the same supervisor: the same trip, the same commands
    law, bypass = file_params('indirect', params)
    batch = run_batch([Trial('indirect', law, 'straight', 0, plant,
                             load_maneuver(kind='hold', duration_s=duration),
                             bypass=bypass)], duration)
    assert [(t.monitor, t.time_s, t.fallback) for t in batch.trips[0]] == [
        (trip.monitor, trip.time_s, trip.fallback)]
    np.testing.assert_allclose(batch.command[0], run.command, rtol=0, atol=1e-9)
    assert batch.counters['supervisor_trips'][0] == 1


def test_no_shipped_preset_trips_on_the_nominal_plant():
    plant = load_plant_parameters()
    duration = 200.0
    maneuvers = {k: load_maneuver(kind=k, duration_s=duration) for k in ('hold', 'sine')}
    trials = []
    for kind in ('none', 'pid', 'indirect', 'l1'):
        paths = [config_path(f'controllers/{kind}.yaml')]
        if kind != 'none':
            paths.append(config_path(f'controllers/tuned/{kind}.yaml'))
        for path in paths:
            law, bypass = file_params(kind, path)
            trials += [Trial(kind, law, arm, seed, plant,
                             maneuvers['sine' if arm == 'moving' else 'hold'], bypass=bypass)
                       for arm in ('straight', 'bent', 'moving') for seed in (0, 1)]
    batch = run_batch(trials, duration, record=False)
    assert not any(batch.trips), [(t.controller, t.arm, t.seed, trips)
                                  for t, trips in zip(trials, batch.trips, strict=True) if trips]
