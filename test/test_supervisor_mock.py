"""The supervisor on the mock robot: a law that goes unstable trips, falls back and re-arms.

The whole suite as separate processes in lockstep time. The L1 law runs with a filter gain
the sampling condition refuses (``k`` 2000: ``k gamma T`` far above 2), allowed by
``allow_unstable``; at the switch-on (5 s here) its command chatters against the rate limit, the
supervisor trips and the paper's PID takes over, ERROR on ``/diagnostics``. An operator sets
a sound gain and calls ``/joint_controller/left_proximal/rearm``: the L1 law runs again,
armed, and trips no more.
"""

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from rclpy.qos import QoSProfile, QoSReliabilityPolicy
from sensor_msgs.msg import JointState, PointCloud2
from std_srvs.srv import Trigger

from spot_gripper_ros.bringup import Bringup, bringup_nodes
from spot_gripper_ros.testing import Probe, wait_for

JOINT = 'left_proximal'
QOS = QoSProfile(depth=30000, reliability=QoSReliabilityPolicy.BEST_EFFORT)
RATE_STEP = 5.0 * 0.02   # command_rate_max at 50 Hz
SWITCH_ON_S = 5.0        # the maneuver switches the controller ON here


def stamp_s(msg) -> float:
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


def controller_status(arrays, predicate):
    """Return the last joint_controller status of the joint that ``predicate`` takes."""
    for array in reversed(list(arrays)):
        for status in array.status:
            values = {kv.key: kv.value for kv in status.values}
            if status.name == f'joint_controller: {JOINT}' and predicate(status, values):
                return status, values
    return None


def test_an_unstable_law_on_the_mock_trips_falls_back_and_rearms_on_the_service(tmp_path):
    nodes = bringup_nodes('l1', 'straight', 'hold', use_mock_hardware=True,
                          time_mode='lockstep', seed=3, duration_s=120.0)
    nodes[0].parameters.update({'lockstep.marker_subscribers': 2})
    next(n for n in nodes if n.executable == 'maneuver').parameters['start_s'] = SWITCH_ON_S
    controller = next(n for n in nodes if n.executable == 'joint_controller')
    controller.parameters.update({f'{JOINT}.l1.k': 2000.0, f'{JOINT}.l1.allow_unstable': True})
    with Probe() as probe:
        commands = probe.subscribe('actuator_bank/command', JointState, QOS)
        diagnostics = probe.subscribe('/diagnostics', DiagnosticArray, QOS)
        bringup = Bringup(nodes, log_dir=tmp_path).start()
        try:
            subscriptions = list(probe.node.subscriptions)
            wait_for(lambda: all(s.get_publisher_count() > 0 for s in subscriptions), 60.0,
                     "the probe's subscriptions to match the suite's publishers")
            probe.node.create_subscription(PointCloud2, 'phasespace/markers', lambda _: None,
                                           QOS, raw=True)
            status, values = wait_for(
                lambda: controller_status(diagnostics, lambda s, v: v['supervisor'] ==
                                          'tripped'), 120.0, 'the trip on /diagnostics')
            assert status.level == DiagnosticStatus.ERROR
            assert 'l1 TRIPPED by ' in status.message and 'rearm' in status.message
            assert (values['running'], values['trips']) == ('pid', '1')
            tripped_at = float(values['last_trip'].split(' at ')[1].split(' s')[0])
            assert SWITCH_ON_S < tripped_at < SWITCH_ON_S + 3.0   # soon after the switch-on

            # the operator: a gain the sampling condition accepts, then the re-arm
            parameters = AsyncParameterClient(probe.node, 'joint_controller')
            assert parameters.wait_for_services(timeout_sec=15.0)
            future = parameters.set_parameters([
                Parameter(f'{JOINT}.l1.k', value=1.0),
                Parameter(f'{JOINT}.l1.allow_unstable', value=False)])
            wait_for(future.done, 15.0, 'the parameter service')
            assert all(result.successful for result in future.result().results)
            client = probe.node.create_client(Trigger, f'/joint_controller/{JOINT}/rearm')
            wait_for(client.service_is_ready, 15.0, 'the re-arm service')
            answer = client.call_async(Trigger.Request())
            wait_for(answer.done, 15.0, 'the re-arm answer')
            assert answer.result().success, answer.result().message
            rearmed_at, reports = stamp_s(commands[-1]), len(diagnostics)
            status, values = wait_for(
                lambda: controller_status(diagnostics, lambda s, v: v['supervisor'] == 'armed'
                                          and v['trips'] == '1'), 60.0, 'the re-armed joint')
            assert status.level == DiagnosticStatus.OK and values['running'] == 'l1'
            # it runs on, armed: 5 s of the sound L1 law without a trip
            wait_for(lambda: stamp_s(commands[-1]) > rearmed_at + 5.0, 60.0, '5 s of l1')
            assert controller_status(list(diagnostics)[reports:],
                                     lambda s, v: v['trips'] != '1') is None
        finally:
            bringup.stop()
    commanded = [m for m in commands if JOINT in m.name]
    positions = [m.position[list(m.name).index(JOINT)] for m in commanded]
    # the switches (to the fallback and back) are bumpless: no step beyond the rate limit
    steps = [abs(b - a) for a, b in zip(positions, positions[1:], strict=False)]
    assert max(steps) <= RATE_STEP + 1e-9
