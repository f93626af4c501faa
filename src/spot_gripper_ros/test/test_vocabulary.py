"""The suite description is the graph the nodes build: names, types and choices in one place.

The README's topic table, every node's ``--help`` and the SROS2 policy are generated from
:mod:`spot_gripper_ros.interface`; here the nodes are built in-process and the topics they
really publish and subscribe (names, types, reliability and durability, from the ROS graph)
are compared with it.
"""

from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, ReliabilityPolicy

from spot_gripper.config import config_path, flatten, load_yaml, node_parameters
from spot_gripper.maneuvers import MANEUVER_KINDS
from spot_gripper.plant import ARM_CONFIGURATIONS
from spot_gripper_ros import interface
from spot_gripper_ros import suite_description as suite
from spot_gripper_ros.joint_controller import JointController
from spot_gripper_ros.joint_estimator import JointEstimator
from spot_gripper_ros.maneuver import ManeuverNode
from spot_gripper_ros.mock_hardware import MockHardware
from spot_gripper_ros.phasespace_bridge import PhaseSpaceBridge
from spot_gripper_ros.testing import Probe, wait_for

TIMEOUT = 15.0
#: What every node has whatever it does.
NODE_BASICS = {'/rosout', '/parameter_events'}


def test_the_enumerations_are_the_cores():
    assert suite.ARMS == ARM_CONFIGURATIONS
    assert suite.MANEUVERS == MANEUVER_KINDS


def described(executable, modes):
    """Return ``(publishes, subscribes)`` of the description as {absolute name: type}."""
    interface = suite.NODES[executable]

    def absolute(topics):
        return {('/' + t.name).replace('//', '/'): t.type for t in topics
                if t.when == 'always' or t.when in modes}

    return absolute(interface.publishes), absolute(interface.subscribes)


def built(probe, node):
    """Return ``(publishes, subscribes)`` of a running node as {name: type}, once discovered."""
    name, namespace = node.get_name(), node.get_namespace()

    def graph(query):
        return {topic: kinds[0] for topic, kinds in query(name, namespace)
                if topic not in NODE_BASICS}

    def both():
        publishes = graph(probe.node.get_publisher_names_and_types_by_node)
        subscribes = graph(probe.node.get_subscriber_names_and_types_by_node)
        return (publishes, subscribes) if publishes else None

    return wait_for(both, TIMEOUT, f'the endpoints of {name}')


RELIABILITY = {ReliabilityPolicy.RELIABLE: interface.RELIABLE,
               ReliabilityPolicy.BEST_EFFORT: interface.BEST_EFFORT}
DURABILITY = {DurabilityPolicy.VOLATILE: interface.VOLATILE,
              DurabilityPolicy.TRANSIENT_LOCAL: interface.TRANSIENT_LOCAL}


def offered(probe, node, executable, modes):
    """Return ``{(direction, topic): (reliability, durability)}`` of the node's own endpoints.

    The graph carries reliability and durability (not the history depth): these are held to
    the description; the depth is what ``endpoints.qos_profile`` gives it, tested there.
    """
    result = {}
    for direction, query in (('publishes', probe.node.get_publishers_info_by_topic),
                             ('subscribes', probe.node.get_subscriptions_info_by_topic)):
        for topic in getattr(suite.NODES[executable], direction):
            if topic.when != 'always' and topic.when not in modes or topic.note.startswith(
                    "rclpy's"):  # the time source's, not the node's own
                continue
            name = ('/' + topic.name).replace('//', '/')
            for info in query(name):
                if info.node_name == node.get_name():
                    result[direction, topic.name] = (RELIABILITY[info.qos_profile.reliability],
                                                     DURABILITY[info.qos_profile.durability])
    return result


def check(executable, node_class, overrides, modes=()):
    with Probe(f'{executable}_graph_probe') as probe:
        node = probe.host(node_class, parameter_overrides=overrides)
        wanted = described(executable, modes)

        def matches():
            return built(probe, node) == wanted

        # discovery is incremental: wait until every endpoint has arrived, then compare
        try:
            wait_for(matches, TIMEOUT, f'the graph of {executable}')
        except TimeoutError:
            assert built(probe, node) == wanted
        wanted_qos = {(direction, t.name): (t.qos.reliability, t.qos.durability)
                      for direction in ('publishes', 'subscribes')
                      for t in getattr(suite.NODES[executable], direction)
                      if (t.when == 'always' or t.when in modes)
                      and not t.note.startswith("rclpy's")}
        assert offered(probe, node, executable, modes) == wanted_qos


def test_the_estimator_builds_the_described_topics():
    check('joint_estimator', JointEstimator, [])


def test_the_estimator_on_sim_time_also_takes_the_clock():
    check('joint_estimator', JointEstimator, [Parameter('use_sim_time', value=True)],
          modes=('sim time',))


def test_the_controller_builds_the_described_topics():
    # it also takes the servo positions (actuator_bank/state): its first command starts there
    params = node_parameters(load_yaml(config_path('controllers/pid.yaml')), 'joint_controller')
    check('joint_controller', JointController,
          [Parameter(name, value=value) for name, value in flatten(params).items()])


def test_the_bridge_builds_the_described_topics():
    check('phasespace_bridge', PhaseSpaceBridge, [Parameter('udp.port', value=0)])


def test_the_mock_in_real_time_builds_the_described_topics():
    check('mock_hardware', MockHardware, [], modes=('topics mock',))


def test_the_mock_in_lockstep_builds_the_described_topics_and_the_clock():
    check('mock_hardware', MockHardware, [Parameter('time_mode', value='lockstep')],
          modes=('topics mock', 'lockstep', 'sim time'))


def test_the_maneuver_builds_the_described_topics():
    check('maneuver', ManeuverNode, [Parameter('exit_when_done', value=False)])
