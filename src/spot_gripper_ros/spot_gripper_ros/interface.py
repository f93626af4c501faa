"""Every node's endpoints as data: topics and services, their types, QoS, rates and conditions.

The one description of the suite's interface. Standard library only (with the core's
:mod:`spot_gripper.topics` and :mod:`spot_gripper.joints`, standard library themselves): the
launch files reach it in the Pi's system Python. Everything else is derived from it:

- the nodes build their publishers, subscriptions, services and clients from it through
  :mod:`spot_gripper_ros.endpoints` (name, QoS; the message type is checked against it);
- each node's ``--help`` (:func:`spot_gripper_ros.node_main.topics_summary`), the README's
  topic table and the SROS2 policy (:mod:`spot_gripper_ros.generated`, which writes both and
  whose test fails when a file is stale);
- ``src/spot_gripper_ros/test/test_vocabulary.py`` builds the nodes and holds the graph they
  really make to it.

Adding a topic is one :class:`Topic` in :data:`NODES` (per node that has it) and its use in
the node (``endpoints.publisher(self, 'node', NAME, Type)``).
"""

from dataclasses import dataclass

from spot_gripper.joints import GRIPPER_JOINTS
from spot_gripper.topics import (
    BASE_POSE_TOPIC,
    CLOCK_TOPIC,
    CLOCK_TYPE,
    COMMAND_TOPIC,
    DIAGNOSTICS_TOPIC,
    DIAGNOSTICS_TYPE,
    ENABLE_SERVICE,
    ENABLE_TYPE,
    JOINT_STATE_TYPE,
    JOINT_STATES_TOPIC,
    LOOP_QUEUE_DEPTH,
    MARKERS_TOPIC,
    MARKERS_TYPE,
    POSE_TYPE,
    PREFLIGHT_SERVICE,
    PREFLIGHT_TYPE,
    REARM_SERVICE,
    REARM_TYPE,
    REFERENCE_TOPIC,
    SERVO_RESET_SERVICE,
    SERVO_RESET_TYPE,
    SERVO_STATE_TOPIC,
)

#: the package of the node executables (``ros2 run spot_gripper_ros NAME``)
PACKAGE = 'spot_gripper_ros'
#: the SROS2 enclaves: ``/spot_gripper/<executable>``
ENCLAVE_ROOT = '/spot_gripper'

RELIABLE = 'reliable'
BEST_EFFORT = 'best effort'
VOLATILE = 'volatile'
TRANSIENT_LOCAL = 'transient local'

#: when a node has an endpoint: always, on ``/clock`` (``use_sim_time``), in a mock hardware
#: mode, or for debugging (never granted by the SROS2 policy)
ALWAYS = 'always'
SIM_TIME = 'sim time'
LOCKSTEP = 'lockstep'
TOPICS_MOCK = 'topics mock'
DEBUG = 'debug'


@dataclass(frozen=True)
class Qos:
    """A QoS profile (keep last ``depth``); a ``*_parameter`` names the parameter that sets it."""

    reliability: str
    depth: int
    durability: str = VOLATILE
    reliability_parameter: str = ''
    depth_parameter: str = ''

    def text(self) -> str:
        """Return the profile as the docs write it: ``reliable, keep last 10, volatile``."""
        reliability = self.reliability + (f' ({self.reliability_parameter})'
                                          if self.reliability_parameter else '')
        depth = f'keep last {self.depth}' + (f' ({self.depth_parameter})'
                                             if self.depth_parameter else '')
        return f'{reliability}, {depth}, {self.durability}'


#: rclpy's ``qos_profile_sensor_data``: matches reliable and best-effort writers
SENSOR_DATA = Qos(BEST_EFFORT, 5)
#: the loop's readers: a stall of about 100 ms drops no frame (``topics.LOOP_QUEUE_DEPTH``)
LOOP_READER = Qos(BEST_EFFORT, LOOP_QUEUE_DEPTH)
#: rclpy's default for ``create_publisher(..., 10)``
RELIABLE_10 = Qos(RELIABLE, 10)


@dataclass(frozen=True)
class Topic:
    """One topic a node publishes or subscribes: name as the node gives it, type, QoS.

    ``when`` says when the node has it (:data:`ALWAYS`, :data:`SIM_TIME`, :data:`LOCKSTEP`,
    :data:`TOPICS_MOCK`, :data:`DEBUG`); ``rate`` how often it is published, where the node
    bounds it; ``note`` what a reader of the docs needs beside it. A ``{joint}`` in the name is
    one topic per joint.
    """

    name: str
    type: str
    qos: Qos
    when: str = ALWAYS
    rate: str = ''
    note: str = ''

    def text(self, note: bool = True) -> str:
        """Return QoS, rate and (unless told not to: ``--help``) note as the docs write them."""
        extra = '; '.join(part for part in (self.rate, self.note if note else '') if part)
        return self.qos.text() + (f'; {extra}' if extra else '')


@dataclass(frozen=True)
class Service:
    """One service a node serves or calls; a ``{joint}`` in the name is one per joint."""

    name: str
    type: str
    note: str = ''

    def names(self) -> list[str]:
        """Return the service's names: one per gripper joint where the name has ``{joint}``."""
        if '{joint}' in self.name:
            return [self.name.format(joint=joint) for joint in GRIPPER_JOINTS]
        return [self.name]


@dataclass(frozen=True)
class NodeInterface:
    """What one executable offers the graph: topics, services, parameter files."""

    summary: str
    publishes: tuple[Topic, ...] = ()
    subscribes: tuple[Topic, ...] = ()
    services: tuple[Service, ...] = ()
    clients: tuple[Service, ...] = ()
    parameter_files: tuple[str, ...] = ()
    lifecycle: bool = False


#: ``/diagnostics`` as every node but the maneuver publishes it (``diagnostics.Reporter``)
DIAGNOSTICS = Topic(DIAGNOSTICS_TOPIC, DIAGNOSTICS_TYPE, RELIABLE_10)
# rclpy's time source with use_sim_time (the node does not create it; listed for the graph)
_CLOCK_IN = Topic(CLOCK_TOPIC, CLOCK_TYPE, Qos(BEST_EFFORT, 1), SIM_TIME,
                  note="rclpy's time source")

#: executable -> its interface. Topic names without a leading ``/`` resolve in the node's
#: namespace; ``~/`` in the node's own.
NODES: dict[str, NodeInterface] = {
    'phasespace_bridge': NodeInterface(
        'PhaseSpace markers (UDP datagrams or OWL) -> phasespace/markers',
        publishes=(Topic(MARKERS_TOPIC, MARKERS_TYPE,
                         Qos(RELIABLE, 10, reliability_parameter='qos.reliability',
                             depth_parameter='qos.depth')),
                   DIAGNOSTICS),
        parameter_files=('phasespace_bridge.yaml',)),
    'joint_estimator': NodeInterface(
        'markers -> joint angles and velocities, and the base pose (paper Eqs. 54-64)',
        publishes=(Topic(JOINT_STATES_TOPIC, JOINT_STATE_TYPE, RELIABLE_10),
                   Topic(BASE_POSE_TOPIC, POSE_TYPE, RELIABLE_10,
                         rate='at most `base_pose.rate_hz`, 50 Hz, of capture time'),
                   DIAGNOSTICS),
        subscribes=(Topic(MARKERS_TOPIC, MARKERS_TYPE, LOOP_READER), _CLOCK_IN),
        parameter_files=('geometry.yaml', 'joint_estimator.yaml')),
    'joint_controller': NodeInterface(
        'one loop per joint (none / pid / indirect / l1) -> actuator_bank/command',
        publishes=(Topic(COMMAND_TOPIC, JOINT_STATE_TYPE, RELIABLE_10), DIAGNOSTICS,
                   Topic('~/{joint}/state', 'std_msgs/msg/Float64MultiArray', RELIABLE_10,
                         DEBUG)),
        subscribes=(Topic(JOINT_STATES_TOPIC, JOINT_STATE_TYPE, LOOP_READER),
                    Topic(REFERENCE_TOPIC, JOINT_STATE_TYPE, SENSOR_DATA),
                    Topic(SERVO_STATE_TOPIC, JOINT_STATE_TYPE, SENSOR_DATA,
                          note='where each joint starts'),
                    _CLOCK_IN),
        services=(Service('~/enable', ENABLE_TYPE, "the maneuver's ON/OFF switch"),
                  Service(REARM_SERVICE, REARM_TYPE,
                          "the operator's re-arm of a joint its supervisor tripped")),
        parameter_files=('controllers/<controller>.yaml',)),
    'actuator_bank': NodeInterface(
        'lifecycle node: commands -> MX-28 goal positions; servo state and diagnostics',
        publishes=(Topic(SERVO_STATE_TOPIC, JOINT_STATE_TYPE, RELIABLE_10,
                         rate='at most `state_rate`, 50 Hz'),
                   DIAGNOSTICS),
        subscribes=(Topic(COMMAND_TOPIC, JOINT_STATE_TYPE, SENSOR_DATA),
                    Topic(JOINT_STATES_TOPIC, JOINT_STATE_TYPE, SENSOR_DATA,
                          note="the preflight's measured angles")),
        services=(Service(SERVO_RESET_SERVICE, SERVO_RESET_TYPE,
                          "the operator's reset of a servo given up"),
                  Service(PREFLIGHT_SERVICE, PREFLIGHT_TYPE,
                          'the checklist before torque, without activating')),
        parameter_files=('actuator_bank.yaml',), lifecycle=True),
    'mock_hardware': NodeInterface(
        'the simulated robot in place of the bridge and the actuator bank',
        publishes=(Topic(MARKERS_TOPIC, MARKERS_TYPE, SENSOR_DATA),
                   Topic(SERVO_STATE_TOPIC, JOINT_STATE_TYPE, RELIABLE_10,
                         rate='at most `servo_state.rate_hz`, 50 Hz'),
                   DIAGNOSTICS,
                   Topic(CLOCK_TOPIC, CLOCK_TYPE, RELIABLE_10, SIM_TIME)),
        subscribes=(Topic(COMMAND_TOPIC, JOINT_STATE_TYPE, LOOP_READER, TOPICS_MOCK),
                    Topic(REFERENCE_TOPIC, JOINT_STATE_TYPE, SENSOR_DATA, LOCKSTEP))),
    'maneuver': NodeInterface(
        "the paper's Table 2 reference on gripper/reference; controller ON at start_s",
        publishes=(Topic(REFERENCE_TOPIC, JOINT_STATE_TYPE, RELIABLE_10),),
        subscribes=(Topic(CLOCK_TOPIC, CLOCK_TYPE, Qos(BEST_EFFORT, 10), SIM_TIME,
                          note="its own, beside rclpy's time source"),),
        clients=(Service(ENABLE_SERVICE, ENABLE_TYPE),),
        parameter_files=('maneuver.yaml',)),
    'recorder': NodeInterface(
        'the experiment topics into a rosbag2 bag where ros2 bag is not installed',
        publishes=(DIAGNOSTICS,),
        parameter_files=('recorder.yaml',)),
}


def endpoint(executable: str, direction: str, name: str) -> Topic:
    """Return the topic ``name`` that ``executable`` publishes or subscribes (``direction``).

    Raises KeyError naming the executable and the topic when the description has no such
    endpoint: a node cannot make a topic the description does not list.
    """
    interface = NODES[executable]
    topics = interface.publishes if direction == 'publishes' else interface.subscribes
    for topic in topics:
        if topic.name == name:
            return topic
    raise KeyError(f'{executable} {direction} no topic {name!r} in spot_gripper_ros.interface')


def service_entry(executable: str, direction: str, name: str) -> Service:
    """Return the service ``name`` that ``executable`` serves or calls (``direction``)."""
    interface = NODES[executable]
    services = interface.services if direction == 'serves' else interface.clients
    for service in services:
        if service.name == name:
            return service
    raise KeyError(f'{executable} {direction} no service {name!r} in spot_gripper_ros.interface')
