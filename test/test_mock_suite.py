"""The whole suite as separate processes on the mock hardware, in lockstep time.

What a user of the mock checks: every controller tracks better than none on the same seeded
run; controllers switch by parameter file and at run time (through the parameter service, as
`ros2 param set` does) without a jump; a controller killed mid-run leaves the robot holding
and a restarted one takes over; occlusion bursts never make the controller command NaN.
"""

import math
import signal

from diagnostic_msgs.msg import DiagnosticArray
import numpy as np
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from rclpy.qos import QoSProfile, QoSReliabilityPolicy
from sensor_msgs.msg import JointState, PointCloud2

from spot_gripper_ros.bringup import Bringup, bringup_nodes
from spot_gripper_ros.demo import run_cases
from spot_gripper_ros.processes import NodeProcess
from spot_gripper_ros.testing import Probe, wait_for

JOINT = 'left_proximal'
# deep enough to hold a whole lockstep run: the suite runs flat out, and the probe may hear it
# late but must not lose what it heard
QOS = QoSProfile(depth=30000, reliability=QoSReliabilityPolicy.BEST_EFFORT)


def stamp_s(msg) -> float:
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


def position(msg: JointState, joint: str = JOINT) -> float:
    return msg.position[list(msg.name).index(joint)]


def sim_time(messages) -> float:
    return stamp_s(messages[-1]) if messages else 0.0


def start_suite(controller: str, probe: Probe, duration_s: float = 500.0,
                mock: dict | None = None, tmp_path=None) -> Bringup:
    """Start the suite in lockstep so that ``probe`` hears it from t = 0.

    The mock waits for two marker subscribers (the estimator and the probe) before its first
    frame; the probe subscribes the markers only once each of its other subscriptions has
    matched a publisher, so no topic it listens to starts before it hears it.
    """
    nodes = bringup_nodes(controller, 'straight', 'hold', use_mock_hardware=True,
                          time_mode='lockstep', seed=3, duration_s=duration_s)
    nodes[0].parameters.update({'lockstep.marker_subscribers': 2, **(mock or {})})
    bringup = Bringup(nodes, log_dir=tmp_path).start()
    try:
        subscriptions = list(probe.node.subscriptions)
        wait_for(lambda: all(s.get_publisher_count() > 0 for s in subscriptions), 60.0,
                 "the probe's subscriptions to match the suite's publishers")
        # matched only so the mock waits for the probe: taken raw, never decoded (keeps up)
        probe.node.create_subscription(PointCloud2, 'phasespace/markers', lambda _: None, QOS,
                                       raw=True)
    except BaseException:
        bringup.stop()
        raise
    return bringup


def process(bringup: Bringup, name: str) -> NodeProcess:
    return next(p for p in bringup.processes if p.name == name)


def test_every_controller_tracks_better_than_none_on_the_same_seeded_run(tmp_path):
    results = run_cases(['none', 'pid', 'indirect', 'l1'], 'straight', 'hold', 60.0, seed=3,
                        log_dir=str(tmp_path), progress=False)
    rms = {r['controller']: r['metrics']['rms_error_deg'] for r in results}
    for r in results:
        # 60 s at 50 Hz, scored against the reference of the same stamp (a frame lost on the
        # best-effort marker topic is a lockstep miss, and shows here as a missing sample)
        assert r['samples'] >= 0.9 * 60 * 50, r
        assert r['nan_samples'] == 0
    assert rms['none'] > 2.0, rms  # the uncontrolled plant lags and offsets
    for controller in ('pid', 'indirect', 'l1'):
        assert rms[controller] < rms['none'], rms


def test_switching_the_law_at_run_time_is_accepted_and_bumpless(tmp_path):
    with Probe() as probe:
        commands = probe.subscribe('actuator_bank/command', JointState, QOS)
        bringup = start_suite('pid', probe, tmp_path=tmp_path)
        try:
            wait_for(lambda: sim_time(commands) > 30.0, 120, 'the pid loop to reach t = 30 s')
            client = AsyncParameterClient(probe.node, 'joint_controller')
            assert client.wait_for_services(timeout_sec=15.0)
            future = client.set_parameters([Parameter('left_proximal.type', value='l1')])
            wait_for(future.done, 15, 'the parameter service')
            assert future.result().results[0].successful
            switched_at = sim_time(commands)
            wait_for(lambda: sim_time(commands) > switched_at + 5.0, 60, '5 s of l1')

            got = client.get_parameters(['left_proximal.type'])
            wait_for(got.done, 15, 'get_parameters')
            assert got.result().values[0].string_value == 'l1'

            bad = client.set_parameters([Parameter('left_proximal.type', value='mpc')])
            wait_for(bad.done, 15, 'the parameter service')
            assert not bad.result().results[0].successful
            assert bad.result().results[0].reason
        finally:
            bringup.stop()
    commanded = [m for m in commands if JOINT in m.name]  # none before a reference
    t = np.array([stamp_s(m) for m in commanded])
    u = np.array([position(m) for m in commanded])
    steps = np.abs(np.diff(u))
    around = (t[1:] > switched_at - 0.5) & (t[1:] < switched_at + 1.0)
    typical = np.percentile(steps[(t[1:] > 25.0) & (t[1:] < switched_at - 0.5)], 99)
    # no jump at the switch: the largest step there is of the size the loop makes anyway
    assert steps[around].max() < max(3.0 * typical, math.radians(0.5)), (
        math.degrees(steps[around].max()), math.degrees(typical))


def test_a_killed_controller_leaves_the_robot_holding_and_a_restarted_one_takes_over(tmp_path):
    with Probe() as probe:
        commands = probe.subscribe('actuator_bank/command', JointState, QOS)
        servo = probe.subscribe('actuator_bank/state', JointState, QOS)
        diagnostics = probe.subscribe('/diagnostics', DiagnosticArray, 50)
        mock = {'lockstep.timeout_s': 0.05}
        bringup = start_suite('pid', probe, mock=mock, tmp_path=tmp_path)
        try:
            wait_for(lambda: sim_time(commands) > 35.0, 120, 'the pid loop to reach t = 35 s')
            controller = process(bringup, 'joint_controller')
            controller.send_signal(signal.SIGKILL)
            assert controller.wait(10) is not None
            killed_at = sim_time(commands)
            # the mock steps on alone (lockstep misses) and its servos hold the last goal; on a
            # loaded machine the probe hears the suite late, so judge the servo states stamped
            # after the killed controller's last command (plus 0.1 s to settle)
            def held_positions() -> list[float]:
                last_goal_s = max(stamp_s(m) for m in commands)
                return [position(m) for m in servo if stamp_s(m) > last_goal_s + 0.1]
            wait_for(lambda: len(held_positions()) > 40, 60, 'servo states without control')
            held = held_positions()
            assert all(math.isfinite(p) for p in held)
            assert max(held) - min(held) < math.radians(0.5)

            def misses():
                for array in diagnostics:
                    for status in array.status:
                        if 'mock_hardware' in status.name:
                            values = {kv.key: kv.value for kv in status.values}
                            if int(values.get('lockstep_misses', 0)) > 0:
                                return True
                return False
            wait_for(misses, 30, 'lockstep misses in the mock diagnostics')

            restarted = NodeProcess('joint_controller', controller.command[1:],
                                    log_dir=tmp_path).start()
            try:
                wait_for(lambda: sim_time(commands) > killed_at + 5.0, 60,
                         'commands from the restarted controller')
            finally:
                restarted.stop()
        finally:
            bringup.stop()
    assert all(math.isfinite(position(m)) for m in commands if JOINT in m.name)


def test_occlusion_bursts_never_make_the_controller_command_nan(tmp_path):
    occlusion = {'occlusion.probability': 0.02, 'occlusion.burst_frames': 10}
    with Probe() as probe:
        commands = probe.subscribe('actuator_bank/command', JointState, QOS)
        states = probe.subscribe('joint_states', JointState, QOS)
        bringup = start_suite('l1', probe, mock=occlusion, tmp_path=tmp_path)
        try:
            wait_for(lambda: sim_time(commands) > 40.0, 120, 'the l1 loop to reach t = 40 s')
        finally:
            bringup.stop()
    lost = sum(1 for m in states if math.isnan(position(m)))
    assert lost > 20, 'the occlusion bursts should have hidden the joint'
    # 40 s at 50 Hz is 2000 commands; the best-effort listener may miss a few
    assert len(commands) > 1000
    assert all(math.isfinite(v) for m in commands for v in m.position)


def test_a_restarted_controller_starts_where_the_servo_holds_within_the_rate_limit(tmp_path):
    # killed while OFF (goal 0) and restarted after the reference stepped to -45 deg at 20 s:
    # the restarted controller must start where the servo holds, not at the reference
    rate_step = 5.0 / 50.0  # config/controllers/pid.yaml: command_rate_max 5 rad/s at 50 Hz
    with Probe() as probe:
        commands: list[JointState] = []
        matched: list[int] = []  # publishers of the commands matched so far (total)
        probe.node.create_subscription(
            JointState, 'actuator_bank/command', commands.append, QOS,
            event_callbacks=SubscriptionEventCallbacks(
                matched=lambda status: matched.append(status.total_count)))
        servo = probe.subscribe('actuator_bank/state', JointState, QOS)
        bringup = start_suite('pid', probe, mock={'lockstep.timeout_s': 0.05},
                              tmp_path=tmp_path)
        try:
            # well before 19 s: on a loaded machine the probe hears the loop seconds late
            wait_for(lambda: sim_time(commands) > 15.0, 120, 'the loop to reach t = 15 s')
            controller = process(bringup, 'joint_controller')
            controller.send_signal(signal.SIGKILL)
            assert controller.wait(10) is not None
            wait_for(lambda: sim_time(servo) > 20.5, 60, 'the mock to step past 20 s alone')
            # the measurements pause (the robot, its clock and the reference run on) until
            # the restarted controller's commands reach the probe, so that the probe records
            # them from the first one
            estimator = process(bringup, 'joint_estimator')
            estimator.send_signal(signal.SIGSTOP)
            restarted_at = sim_time(servo)  # every later command is the restarted node's
            restarted = NodeProcess('joint_controller', controller.command[1:],
                                    log_dir=tmp_path).start()
            try:
                wait_for(lambda: matched and matched[-1] >= 2, 30,
                         'the probe to match the restarted controller')
                paused_at = sim_time(servo)
                wait_for(lambda: sim_time(servo) > paused_at + 0.5, 30,
                         'the reference and the servo state to reach the restarted controller')
                estimator.send_signal(signal.SIGCONT)
                wait_for(lambda: sim_time(commands) > 26.0, 60,
                         'commands from the restarted controller')
            finally:
                restarted.stop()
        finally:
            process(bringup, 'joint_estimator').send_signal(signal.SIGCONT)
            bringup.stop()
    commands = [m for m in commands if JOINT in m.name]  # none before a reference
    order = np.argsort([stamp_s(m) for m in commands], kind='stable')
    t = np.array([stamp_s(commands[i]) for i in order])
    u = np.array([position(commands[i]) for i in order])
    steps = np.abs(np.diff(u))
    # the old controller's commands end before 19 s (killed while OFF), the restarted one's
    # begin after the 20 s step; a loaded estimator may hand the restarted controller frames
    # stamped before the probe's last servo state (restarted_at), so split at the gap
    restart = int(np.argmax(t > 19.5))
    assert t[restart - 1] < 19.0 and 20.0 < t[restart], (t[restart - 1], t[restart])
    assert restarted_at > 20.5
    # the servo held the last goal meanwhile: the restarted controller starts there, and no
    # goal step of the run beats the rate limit
    at_restart = abs(u[restart] - u[restart - 1])
    print(f'goal step at the restart: {at_restart:.4f} rad; largest of the run: '
          f'{steps.max():.4f} rad; allowed {rate_step:.4f} rad per sample')
    assert at_restart <= rate_step + 1e-9
    assert steps.max() <= rate_step + 1e-9, (t[1:][steps > rate_step], steps[steps > rate_step])
    assert u[-1] < math.radians(-30.0)  # and the restarted loop took the joint to the step
