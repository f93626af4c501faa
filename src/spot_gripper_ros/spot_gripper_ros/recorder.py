"""The ``recorder`` node: records experiment topics into a rosbag2 bag without ``ros2 bag``.

Where rosbag2 is not installed (the PyPI wheels), this node stands in for
``ros2 bag record``: it subscribes to the listed topics and writes every message, as it
arrives, into a bag (metadata version 9, MCAP or sqlite3) through
:class:`spot_gripper.bags.BagWriter`. The bytes written are the serialised message as received
(the same CDR ``ros2 bag record`` stores); the log time is the node clock's receive time, and
the MCAP ``publish_time`` the DDS source timestamp of the message (when the publisher sent it;
the log time where the middleware gives none), as ``ros2 bag record`` on Jazzy writes them.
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
- ``diagnostics_period``: seconds between status messages on ``/diagnostics`` (0: none; a
  failed recording is reported all the same).

The bag names the ROS distribution of the environment (``ROS_DISTRO``, else ``jazzy``) and
each topic's type hash (RIHS01, as the publishers announce it on the graph), as ``ros2 bag
record`` on Jazzy writes them.

The bag is created when the node starts spinning (so a start the launcher refuses after
building the node leaves nothing behind). Ctrl-C and SIGTERM, once or twice, end the spin;
:meth:`Recorder.destroy_node` then closes the bag, so it reads back whole, and the process
exits 0 (a second signal during the close is noted, not raised: :func:`main`).

A failed recording is a failed exit: when the bag cannot be created (its folder exists, is
not a folder or cannot be written, the disk is full) or a write fails (``No space left on
device``, a file size limit), the recorder closes what it has (the bag then reads back with
every message written before; :class:`~spot_gripper.bags.BagWriter`), reports ERROR on
``/diagnostics`` (and waits, up to :data:`DELIVERY_WAIT_S` each, for a subscriber to match and
acknowledge it), stops, and exits 1 with one line on stderr saying why and what the bag holds.
A parameter refused at start-up is reported the same way before the node stops.

A recorder that is killed outright leaves no ``metadata.yaml``, but what it would have held is
already on disk: the ``case`` label and distribution from the start, each topic with its
offered QoS as soon as it is subscribed. ``spot-gripper bag-recover BAG`` rebuilds a complete
bag from that and the messages flushed (every ``flush_period``).
"""

from collections.abc import Callable, Sequence
import importlib
import inspect
import re
import signal
import sys
import time
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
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
from spot_gripper.bags.storage import INFINITE_QOS_TIME
from spot_gripper.schema import NodeSchema, ParamSpec
from spot_gripper.stamps import NANOSECONDS_PER_SECOND
from spot_gripper_ros import endpoints
from spot_gripper_ros.clock_guard import ClockGuard
from spot_gripper_ros.diagnostics import DiagnosticsTimer, diagnostic_status
from spot_gripper_ros.interface import DIAGNOSTICS
from spot_gripper_ros.node_main import run_node
from spot_gripper_ros.parameters import DeclaredParameters
from spot_gripper_ros.suite_description import (
    RECORDED_TOPICS,
    TOPIC_TYPES,
)

#: Types of the suite's topics, by name as listed (leading '/' ignored).
_KNOWN_TYPES = {name.lstrip('/'): msgtype for name, msgtype in TOPIC_TYPES.items()}

_TYPE_NAME = re.compile(r'^[A-Za-z_]\w*/msg/[A-Za-z_]\w*$')
_RELIABILITY = {'best_effort': ReliabilityPolicy.BEST_EFFORT,
                'reliable': ReliabilityPolicy.RELIABLE}
RELIABILITY_CHOICES: tuple[str, ...] = ('auto', 'best_effort', 'reliable')
#: The longest a failing recorder waits for a /diagnostics subscriber to match, and then for
#: it to acknowledge the ERROR, s (each wait ends as soon as it is met).
DELIVERY_WAIT_S = 3.0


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
                                   'disables them (a failed recording is still reported)', 0.0),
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
    """Return a QoS duration as rosbag2 Jazzy writes it: seconds and nanoseconds of the rmw time.

    Infinite (``RMW_DURATION_INFINITE``, int64 max ns, what rclpy reports for a default
    profile) is ``9223372036 / 854775807`` (:data:`INFINITE_QOS_TIME`).
    """
    nanoseconds = int(duration.nanoseconds)
    if nanoseconds >= INFINITE_QOS_TIME.sec * NANOSECONDS_PER_SECOND + INFINITE_QOS_TIME.nsec:
        return INFINITE_QOS_TIME
    return QosTime(*divmod(nanoseconds, NANOSECONDS_PER_SECOND))


def offered_qos(profile: QoSProfile) -> Qos:
    """Return a publisher's QoS profile as the bag metadata records it."""
    return Qos(history=QosHistory(int(profile.history)), depth=int(profile.depth),
               reliability=QosReliability(int(profile.reliability)),
               durability=QosDurability(int(profile.durability)),
               deadline=_qos_time(profile.deadline), lifespan=_qos_time(profile.lifespan),
               liveliness=QosLiveliness(int(profile.liveliness)),
               liveliness_lease_duration=_qos_time(profile.liveliness_lease_duration),
               avoid_ros_namespace_conventions=bool(profile.avoid_ros_namespace_conventions))


class MessageWithInfo:
    """A subscription callback that takes each message with its info (DDS timestamps).

    rclpy hands a callback whose signature takes two arguments the message and a dict of its
    info (``source_timestamp``, ``received_timestamp``, ns). Its default executor passes the two;
    rclpy 7.1's events executor passes the ``(message, info)`` tuple as one argument. The
    signature here asks for two, and either call is taken.
    """

    __signature__ = inspect.Signature([
        inspect.Parameter('message', inspect.Parameter.POSITIONAL_ONLY),
        inspect.Parameter('info', inspect.Parameter.POSITIONAL_ONLY)])

    def __init__(self, receive: Callable[[Any, dict[str, Any]], None]) -> None:
        self._receive = receive

    def __call__(self, *arguments: Any) -> None:
        """Take ``(message, info)`` as two arguments or as one tuple."""
        message, info = arguments if len(arguments) == 2 else arguments[0]
        self._receive(message, info)


def parse_topic(entry: str) -> tuple[str, str | None]:
    """Split a ``topics`` entry ``name`` or ``name:pkg/msg/Type`` into (name, type or None)."""
    name, _, msgtype = entry.strip().partition(':')
    if not name:
        raise ValueError(f'topics: empty topic name in {entry!r}')
    return name, (msgtype or None)


class Recorder(Node):
    """Subscribe to topics and write every message into a rosbag2 bag as it arrives.

    :attr:`failure` is None while the recording runs, else why it stopped (then the node has
    shut its context down; :func:`main` exits 1 with it).
    """

    SCHEMA = RECORDER_SCHEMA

    def __init__(self, **kwargs: Any) -> None:
        super().__init__('recorder', **kwargs)
        self._clock_guard = ClockGuard(self)
        self.failure: str | None = None
        self._diagnostics: DiagnosticsTimer | None = None
        try:
            self._configure()
        except ValueError as error:  # ConfigError and BagError's start-up reasons included
            self._report_failure(str(error), self._status('error', str(error)))
            raise

    def _configure(self) -> None:
        # a typo is refused: it would otherwise record with the default
        p = DeclaredParameters(self, RECORDER_SCHEMA).values
        self._storage = p['storage']
        self._reliability = p['reliability']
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
        try:  # refuses an output that exists; the bag itself is made when the node spins
            self._bag = BagWriter(output, storage=self._storage,
                                  custom_data={'case': case} if case else None)
        except BagError as error:
            raise ValueError(str(error)) from error
        self._subscriptions_by_topic: dict = {}
        self._values = p
        # the recorder's timers: start (once), then discovery (until every topic is found), flush
        self._steps: list = [self.create_timer(0.0, self._start)]
        period = p['diagnostics_period']
        if period > 0.0:
            self._diagnostics = DiagnosticsTimer(self, period, self._diagnostic_status)

    def _start(self) -> None:
        """Create the bag, subscribe, and start the flush and discovery timers (once)."""
        self._steps.pop(0).cancel()
        try:
            self._bag.open()
        except BagError as error:
            self._fail(str(error))
            return
        if self._reliability != 'auto':
            for topic, msgtype in list(self._wanted.items()):
                if msgtype is not None:
                    self._subscribe(topic, msgtype, self._reliability)
        if self._pending():
            self._steps.append(self.create_timer(self._values['discovery_period'],
                                                 self._discover))
        self._steps.append(self.create_timer(self._values['flush_period'], self._flush))
        self.get_logger().info(
            f'recording {len(self._wanted)} topic(s) into {self._bag.path} ({self._storage}, '
            f'{self._reliability})')

    def _pending(self) -> list[str]:
        return [topic for topic in self._wanted if topic not in self._subscriptions_by_topic]

    def _subscribe(self, topic: str, msgtype: str, reliability: str,
                   offered: Sequence[Qos] = ()) -> None:
        try:
            msg_class = import_message(msgtype)
            self._bag.add_topic(topic, msgtype, offered)
        except (ValueError, BagError) as error:
            if self._bag.failure is not None:
                self._fail(self._bag.failure)
                return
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
            msg_class, topic, MessageWithInfo(lambda data, info: self._write(topic, data, info)),
            qos, raw=True, event_callbacks=events)
        self.get_logger().info(f'recording {topic} ({msgtype}, {reliability})')

    def _write(self, topic: str, data: bytes, info: dict[str, Any]) -> None:
        if not self._bag.is_open or self.failure is not None:
            return
        log_time_ns = self.get_clock().now().nanoseconds
        sent_ns = info.get('source_timestamp') or 0  # 0: the middleware gives none
        try:
            self._bag.write_raw(topic, log_time_ns, data,
                                publish_time_ns=sent_ns if sent_ns > 0 else log_time_ns)
        except BagError as error:
            self._fail(str(error))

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
            if self.failure is not None:
                return
        if not self._pending() and len(self._steps) > 1:
            self._steps.pop(0).cancel()  # the discovery timer

    def _flush(self) -> None:
        if not self._bag.is_open or self.failure is not None:
            return
        try:
            self._bag.flush()
        except BagError as error:
            self._fail(str(error))

    def _fail(self, reason: str) -> None:
        """Stop recording: close the bag, report ERROR on /diagnostics, shut the context down."""
        if self.failure is not None:
            return
        for timer in self._steps:
            timer.cancel()
        if self._diagnostics is not None:
            self._diagnostics.timer.cancel()  # the ERROR below is the last status
        for subscription in self._subscriptions_by_topic.values():
            self.destroy_subscription(subscription)
        self._subscriptions_by_topic = {}
        outcome = self._close_bag()
        self.failure = f'recording failed: {reason}; {outcome}'
        self._report_failure(self.failure, self._diagnostic_status())
        self.context.try_shutdown()  # ends the spin; main() exits 1 with the failure

    def _close_bag(self) -> str:
        """Close the bag after a failure; return what it holds, in words."""
        if not self._bag.is_open:
            return 'no bag was made'
        try:
            self._bag.close()
        except BagError as error:
            return str(error)
        kept = sum(self._bag.kept.values())
        return f'the bag {self._bag.path} holds the {kept} messages written before and reads back'

    def _report_failure(self, message: str, status: DiagnosticStatus) -> None:
        """Publish ERROR on /diagnostics and wait, bounded, until a subscriber has it."""
        publisher = (self._diagnostics.publisher if self._diagnostics is not None
                     else endpoints.publish_on(self, DIAGNOSTICS, DiagnosticArray))
        deadline = time.monotonic() + DELIVERY_WAIT_S
        while publisher.get_subscription_count() == 0 and time.monotonic() < deadline:
            time.sleep(0.01)  # discovery runs in the middleware's threads
        array = DiagnosticArray(status=[status])
        array.header.stamp = self.get_clock().now().to_msg()
        publisher.publish(array)
        publisher.wait_for_all_acked(Duration(seconds=DELIVERY_WAIT_S))

    def _status(self, level: str, message: str) -> DiagnosticStatus:
        bag = getattr(self, '_bag', None)
        return diagnostic_status(f'{self.get_name()}: bag', str(bag.path) if bag else '', level,
                                 message, bag.counts if bag else {})

    def _diagnostic_status(self) -> DiagnosticStatus:
        if self.failure is not None:
            return self._status('error', self.failure)
        pending = self._pending()
        message = f'recording {sum(self._bag.counts.values())} messages'
        if pending:
            message += f'; waiting for publishers of {", ".join(pending)}'
        # WARN only while nothing at all is recorded: an experiment need not run every node.
        return self._status('warn' if len(pending) == len(self._wanted) else 'ok', message)

    def destroy_node(self) -> None:
        """Close the bag (index and metadata written) and release the node."""
        bag: BagWriter | None = getattr(self, '_bag', None)
        if bag is None or not bag.is_open:
            super().destroy_node()
            return
        bag.close()
        name = self.get_logger().name
        super().destroy_node()
        # After a signal the context is gone: a logger of its own, which rcl does not publish
        # on /rosout (it publishes the node's logger only).
        rclpy.logging.get_logger(f'{name}.bag').info(
            f'bag {bag.path} closed: {sum(bag.counts.values())} messages')


class _RecorderFactory:
    """Builds the recorder for :func:`run_node` and keeps it, for its :attr:`Recorder.failure`.

    :attr:`called` turns true once ``run_node`` has initialised rclpy and asks for the node.
    """

    SCHEMA = RECORDER_SCHEMA

    def __init__(self) -> None:
        self.called = False
        self.node: Recorder | None = None

    def __call__(self) -> Recorder:
        self.called = True
        self.node = Recorder()
        return self.node


def main(args: list[str] | None = None) -> None:
    """Run the recorder until Ctrl-C or SIGTERM; exit 1 with one line if the recording fails.

    SIGINT and SIGTERM stop the recorder through rclpy's handler (its context shuts down, the
    spin ends, :meth:`Recorder.destroy_node` closes the bag). The Python-level handlers only
    note them, so neither a first nor a second signal raises ``KeyboardInterrupt`` into the
    closing of the bag; before rclpy is up (nothing to close yet) a signal ends the process
    with status 0.
    """
    factory = _RecorderFactory()

    def on_signal(_signum: int, _frame: object) -> None:
        if not factory.called:
            raise SystemExit(0)

    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, on_signal)
    status = run_node(factory, args, 'recorder')
    failure = factory.node.failure if factory.node is not None else None
    if failure is not None:
        print(f'[recorder] {failure}', file=sys.stderr, flush=True)
        status = 1
    sys.exit(status)
