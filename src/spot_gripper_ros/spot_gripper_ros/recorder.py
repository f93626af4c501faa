"""The ``recorder`` node: records experiment topics into a rosbag2 bag without ``ros2 bag``.

Where rosbag2 is not installed (the PyPI wheels), this node stands in for
``ros2 bag record``: it subscribes to the listed topics and writes every message, as it
arrives, into a bag (metadata version 9, MCAP or sqlite3) through
:class:`spot_gripper.bags.BagWriter`. The bytes written are the serialised message as received
(the same CDR ``ros2 bag record`` stores), and the log time is the node clock's receive time.
Both kinds of bag read the same with :mod:`spot_gripper.bags`.

Parameters (all read-only; see ``config/recorder.yaml``):

- ``topics``: topic names, relative ones resolved in the node's namespace; by default the
  experiment topics (``RECORDED_TOPICS``, ``docs/architecture.md``, "Experiment topics"). A
  name may carry its type (``my/topic:std_msgs/msg/Float64``); the topics of the suite's graph
  have known types (``TOPIC_TYPES``), and any other topic's type is discovered from the graph
  once a publisher appears.
- ``output``: the bag directory to create (default ``spot_gripper_<date>-<time>``).
- ``storage``: ``mcap`` or ``sqlite3``.
- ``reliability``: ``auto`` (default, as ``ros2 bag record`` does: a topic is subscribed once
  its publishers are discovered, reliably when all of them are reliable, best-effort
  otherwise), ``best_effort`` (subscribe at once; matches every publisher but may lose
  messages under load) or ``reliable``; ``queue_depth``: the subscriptions' history depth.
  The publishers' offered QoS go into the bag metadata, for ``ros2 bag play``.
- ``flush_period``: seconds between pushes of buffered data to the file.
- ``case``: a label stored in the bag metadata (``custom_data.case``); ``spot-gripper analyze``
  groups trials by it.
- ``diagnostics_period``: seconds between status messages on ``/diagnostics`` (0: none).

The bag names the ROS distribution of the environment (``ROS_DISTRO``, else ``jazzy``) and
each topic's type hash (RIHS01, as the publishers announce it on the graph), as ``ros2 bag
record`` on Jazzy writes them.

Ctrl-C and SIGTERM end the spin; :meth:`Recorder.destroy_node` then closes the bag, so it
reads back whole. A recorder that is killed outright leaves no ``metadata.yaml``, but what it
would have held is already on disk: the ``case`` label and distribution from the start, each
topic with its offered QoS as soon as it is subscribed. ``spot-gripper bag-recover BAG``
rebuilds a complete bag from that and the messages flushed (every ``flush_period``).
"""

from collections.abc import Sequence
import functools
import importlib
import re
import sys
import time
from typing import Any

from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.duration import Duration
from rclpy.event_handler import SubscriptionEventCallbacks
import rclpy.logging
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosbags.interfaces import (
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)

from spot_gripper.bags import STORAGES, BagError, BagWriter
from spot_gripper.schema import NodeSchema, ParamSpec
from spot_gripper.stamps import NANOSECONDS_PER_SECOND
from spot_gripper_ros.diagnostics import DiagnosticsTimer, diagnostic_status
from spot_gripper_ros.node_main import run_node
from spot_gripper_ros.parameters import DeclaredParameters
from spot_gripper_ros.suite_description import RECORDED_TOPICS, TOPIC_TYPES

#: Types of the suite's topics, by name as listed (leading '/' ignored).
_KNOWN_TYPES = {name.lstrip('/'): msgtype for name, msgtype in TOPIC_TYPES.items()}

_TYPE_NAME = re.compile(r'^[A-Za-z_]\w*/msg/[A-Za-z_]\w*$')
_RELIABILITY = {'best_effort': ReliabilityPolicy.BEST_EFFORT,
                'reliable': ReliabilityPolicy.RELIABLE}
RELIABILITY_CHOICES: tuple[str, ...] = ('auto', 'best_effort', 'reliable')
_INFINITE_SEC, _INFINITE_NSEC = 2147483647, 4294967295  # how rosbag2 writes "infinite"


def _seconds(default: float, description: str, low: float) -> ParamSpec:
    return ParamSpec(float, default, description, minimum=low, maximum=3600.0, read_only=True)


#: The node's parameters, all read-only (``config/recorder.yaml`` shows them).
RECORDER_SCHEMA = NodeSchema('recorder', {
    'topics': ParamSpec('strings', list(RECORDED_TOPICS), 'topics to record; an entry may name '
                        'its type: name:pkg/msg/Type', read_only=True),
    'output': ParamSpec(str, '', 'bag directory to create (must not exist); empty: '
                        'spot_gripper_<date>-<time>', read_only=True),
    'storage': ParamSpec(str, 'mcap', 'bag storage', choices=STORAGES, read_only=True),
    'reliability': ParamSpec(str, 'auto', 'subscription reliability: auto (reliable when every '
                             'publisher is, decided once they are discovered), best_effort '
                             '(matches every publisher) or reliable',
                             choices=RELIABILITY_CHOICES, read_only=True),
    'queue_depth': ParamSpec(int, 100, 'history depth of each subscription', minimum=1,
                             maximum=100000, read_only=True),
    'case': ParamSpec(str, '', 'experiment label stored in the bag metadata (custom_data.case)',
                      read_only=True),
    'flush_period': _seconds(1.0, 'seconds between pushes of buffered messages to the bag '
                             'file', 0.01),
    'discovery_period': _seconds(0.5, 'seconds between looks for the type of topics not yet '
                                 'discovered', 0.01),
    'diagnostics_period': _seconds(1.0, 'seconds between status messages on /diagnostics; 0 '
                                   'disables them', 0.0),
})


def import_message(name: str) -> type:
    """Return the message class of a type name like ``sensor_msgs/msg/JointState``."""
    if not _TYPE_NAME.match(name):
        raise ValueError(f'not a message type name: {name!r} (expected pkg/msg/Type)')
    package, _, message = name.split('/')
    try:
        return getattr(importlib.import_module(f'{package}.msg'), message)
    except (ImportError, AttributeError) as error:
        raise ValueError(f'message type {name!r} is not installed: {error}') from error


def _qos_time(duration: Duration) -> QosTime:
    sec, nsec = divmod(int(duration.nanoseconds), NANOSECONDS_PER_SECOND)
    if sec >= _INFINITE_SEC:
        return QosTime(_INFINITE_SEC, _INFINITE_NSEC)
    return QosTime(sec, nsec)


def offered_qos(profile: QoSProfile) -> Qos:
    """Return a publisher's QoS profile as the bag metadata records it."""
    return Qos(history=QosHistory(int(profile.history)), depth=int(profile.depth),
               reliability=QosReliability(int(profile.reliability)),
               durability=QosDurability(int(profile.durability)),
               deadline=_qos_time(profile.deadline), lifespan=_qos_time(profile.lifespan),
               liveliness=QosLiveliness(int(profile.liveliness)),
               liveliness_lease_duration=_qos_time(profile.liveliness_lease_duration),
               avoid_ros_namespace_conventions=bool(profile.avoid_ros_namespace_conventions))


def parse_topic(entry: str) -> tuple[str, str | None]:
    """Split a ``topics`` entry ``name`` or ``name:pkg/msg/Type`` into (name, type or None)."""
    name, _, msgtype = entry.strip().partition(':')
    if not name:
        raise ValueError(f'topics: empty topic name in {entry!r}')
    return name, (msgtype or None)


class Recorder(Node):
    """Subscribe to topics and write every message into a rosbag2 bag as it arrives."""

    SCHEMA = RECORDER_SCHEMA

    def __init__(self, **kwargs: Any) -> None:
        super().__init__('recorder', **kwargs)
        # a typo is refused: it would otherwise record with the default
        p = DeclaredParameters(self, RECORDER_SCHEMA).values
        storage = p['storage']
        reliability = p['reliability']
        self._reliability = reliability
        self._depth = p['queue_depth']
        # topic (resolved) -> message type name, or None until discovered
        self._wanted: dict[str, str | None] = {}
        for entry in p['topics']:
            name, msgtype = parse_topic(entry)
            if msgtype is None:
                msgtype = _KNOWN_TYPES.get(name.lstrip('/'))
            if msgtype is not None:
                import_message(msgtype)  # fail at start-up, not at the first message
            self._wanted[self.resolve_topic_name(name)] = msgtype
        if not self._wanted:
            raise ValueError('topics: nothing to record')

        output = p['output'] or time.strftime('spot_gripper_%Y_%m_%d-%H_%M_%S')
        case = p['case']
        try:
            self._bag = BagWriter(output, storage=storage,
                                  custom_data={'case': case} if case else None).open()
        except BagError as error:
            raise ValueError(str(error)) from error
        self._subscriptions_by_topic: dict = {}
        if reliability != 'auto':
            for topic, msgtype in list(self._wanted.items()):
                if msgtype is not None:
                    self._subscribe(topic, msgtype, reliability)
        self._discovery_timer = None
        if self._pending():
            self._discovery_timer = self.create_timer(p['discovery_period'], self._discover)
        self._flush_timer = self.create_timer(p['flush_period'], self._flush)
        period = p['diagnostics_period']
        self._diagnostics = (DiagnosticsTimer(self, period, self._diagnostic_status)
                             if period > 0.0 else None)
        self.get_logger().info(
            f'recording {len(self._wanted)} topic(s) into {self._bag.path} ({storage}, '
            f'{reliability})')

    def _pending(self) -> list[str]:
        return [topic for topic in self._wanted if topic not in self._subscriptions_by_topic]

    def _subscribe(self, topic: str, msgtype: str, reliability: str,
                   offered: Sequence[Qos] = ()) -> None:
        try:
            msg_class = import_message(msgtype)
            self._bag.add_topic(topic, msgtype, offered)
        except (ValueError, BagError) as error:
            self.get_logger().error(f'cannot record {topic}: {error}')
            self._wanted.pop(topic)
            return
        qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=self._depth,
                         reliability=_RELIABILITY[reliability],
                         durability=DurabilityPolicy.VOLATILE)
        def incompatible(_event: object) -> None:
            self.get_logger().warning(
                f'a publisher of {topic} offers QoS the {reliability} subscription cannot '
                'match; its messages are not recorded (set reliability: best_effort)')

        events = SubscriptionEventCallbacks(incompatible_qos=incompatible)
        self._subscriptions_by_topic[topic] = self.create_subscription(
            msg_class, topic, functools.partial(self._write, topic), qos, raw=True,
            event_callbacks=events)
        self.get_logger().info(f'recording {topic} ({msgtype}, {reliability})')

    def _write(self, topic: str, data: bytes) -> None:
        if self._bag.is_open:
            self._bag.write_raw(topic, self.get_clock().now().nanoseconds, data)

    def _discover(self) -> None:
        graph = dict(self.get_topic_names_and_types())
        for topic in self._pending():
            msgtype = self._wanted[topic]
            if msgtype is None:
                types = graph.get(topic)
                if not types:
                    continue
                if len(types) > 1:
                    self.get_logger().warning(
                        f'{topic} is published with several types {types}; not recording it',
                        throttle_duration_sec=10.0)
                    continue
                msgtype = self._wanted[topic] = types[0]
            if self._reliability != 'auto':
                self._subscribe(topic, msgtype, self._reliability)
                continue
            publishers = self.get_publishers_info_by_topic(topic)
            if not publishers:
                continue
            profiles = [p.qos_profile for p in publishers]
            best_effort = any(p.reliability == ReliabilityPolicy.BEST_EFFORT for p in profiles)
            self._subscribe(topic, msgtype, 'best_effort' if best_effort else 'reliable',
                            [offered_qos(p) for p in profiles])
        if not self._pending() and self._discovery_timer is not None:
            self._discovery_timer.cancel()

    def _flush(self) -> None:
        if self._bag.is_open:
            self._bag.flush()

    def _diagnostic_status(self) -> DiagnosticStatus:
        pending = self._pending()
        message = f'recording {sum(self._bag.counts.values())} messages'
        if pending:
            message += f'; waiting for publishers of {", ".join(pending)}'
        # WARN only while nothing at all is recorded: an experiment need not run every node.
        return diagnostic_status(f'{self.get_name()}: bag', str(self._bag.path),
                                 'warn' if len(pending) == len(self._wanted) else 'ok',
                                 message, self._bag.counts)

    def destroy_node(self) -> None:
        """Close the bag (index and metadata written) and release the node."""
        bag = getattr(self, '_bag', None)
        if bag is None or not bag.is_open:
            super().destroy_node()
            return
        bag.close()
        name = self.get_name()
        super().destroy_node()
        # After a signal the context is gone: log to the console only, not to /rosout.
        rclpy.logging.get_logger(name).info(
            f'bag {bag.path} closed: {sum(bag.counts.values())} messages')


def main(args: list[str] | None = None) -> None:
    """Run the recorder until Ctrl-C or SIGTERM; the bag is closed on the way out."""
    sys.exit(run_node(Recorder, args, 'recorder'))
