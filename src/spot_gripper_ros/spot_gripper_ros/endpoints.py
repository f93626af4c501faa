"""The one way a node makes a publisher, subscription, service or client: from its description.

Each call names the executable and the endpoint as :mod:`spot_gripper_ros.interface` lists
them; the QoS comes from there (keep last ``depth``, reliability, durability), and the
message or service type given is checked against the description's, so the code and the
description cannot part (a node asking for an endpoint the description lacks, or of another
type, fails at construction naming it). Where the description says a node parameter sets a
field (the bridge's ``qos.reliability`` and ``qos.depth``), the value is passed as a keyword.
"""

from collections.abc import Callable
from typing import Any

from rclpy.client import Client
from rclpy.node import Node
from rclpy.publisher import Publisher
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.service import Service as RclpyService
from rclpy.subscription import Subscription

from spot_gripper_ros import interface
from spot_gripper_ros.interface import Qos, Topic

_RELIABILITY = {interface.RELIABLE: ReliabilityPolicy.RELIABLE,
                interface.BEST_EFFORT: ReliabilityPolicy.BEST_EFFORT,
                # the spelling of a parameter value (``qos.reliability: best_effort``)
                'best_effort': ReliabilityPolicy.BEST_EFFORT}
_DURABILITY = {interface.VOLATILE: DurabilityPolicy.VOLATILE,
               interface.TRANSIENT_LOCAL: DurabilityPolicy.TRANSIENT_LOCAL}


def qos_profile(qos: Qos, reliability: str | None = None, depth: int | None = None
                ) -> QoSProfile:
    """Return the rclpy profile of ``qos``; ``reliability``/``depth`` where a parameter sets them.

    Raises ValueError when an override is given for a field no parameter sets.
    """
    if reliability is not None and not qos.reliability_parameter:
        raise ValueError('this endpoint has no reliability parameter')
    if depth is not None and not qos.depth_parameter:
        raise ValueError('this endpoint has no depth parameter')
    return QoSProfile(history=HistoryPolicy.KEEP_LAST,
                      depth=qos.depth if depth is None else int(depth),
                      reliability=_RELIABILITY[reliability or qos.reliability],
                      durability=_DURABILITY[qos.durability])


def type_name(kind: Any) -> str:
    """Return a message or service class's type as ``ros2 topic info`` spells it."""
    package, namespace = kind.__module__.split('.')[:2]
    return f'{package}/{namespace}/{kind.__name__}'


def _checked(kind: Any, described: str, what: str) -> None:
    if type_name(kind) != described:
        raise TypeError(f'{what} is {described} in spot_gripper_ros.interface, '
                        f'not {type_name(kind)}')


def _name(topic: Topic | interface.Service, joint: str | None) -> str:
    return topic.name.format(joint=joint) if joint is not None else topic.name


def publish_on(node: Node, topic: Topic, kind: Any, joint: str | None = None,
               **qos: Any) -> Publisher:
    """Return ``node``'s publisher of ``topic`` (an entry of :mod:`spot_gripper_ros.interface`)."""
    _checked(kind, topic.type, topic.name)
    return node.create_publisher(kind, _name(topic, joint), qos_profile(topic.qos, **qos))


def publisher(node: Node, executable: str, name: str, kind: Any, joint: str | None = None,
              **qos: Any) -> Publisher:
    """Return the publisher of ``name`` that ``executable``'s description lists, on ``node``.

    ``joint`` fills a ``{joint}`` in the name; ``reliability``/``depth`` where a parameter
    sets them.
    """
    return publish_on(node, interface.endpoint(executable, 'publishes', name), kind, joint,
                      **qos)


def lifecycle_publisher(node: Any, executable: str, name: str, kind: Any) -> Publisher:
    """Return the lifecycle publisher of ``name`` (publishing only while the node is active)."""
    topic = interface.endpoint(executable, 'publishes', name)
    _checked(kind, topic.type, name)
    return node.create_lifecycle_publisher(kind, name, qos_profile(topic.qos))


def subscription(node: Node, executable: str, name: str, kind: Any,
                 callback: Callable[[Any], None], raw: bool = False) -> Subscription:
    """Return the subscription to ``name`` that ``executable``'s description lists, on ``node``.

    ``raw``: the callback takes the serialized message (the loop's readers parse the CDR).
    """
    topic = interface.endpoint(executable, 'subscribes', name)
    _checked(kind, topic.type, name)
    return node.create_subscription(kind, name, callback, qos_profile(topic.qos), raw=raw)


def service(node: Node, executable: str, name: str, kind: Any,
            callback: Callable[[Any, Any], Any], joint: str | None = None) -> RclpyService:
    """Return ``node``'s service ``name`` as ``executable``'s description lists it."""
    entry = interface.service_entry(executable, 'serves', name)
    _checked(kind, entry.type, name)
    return node.create_service(kind, _name(entry, joint), callback)


def client(node: Node, executable: str, name: str, kind: Any,
           resolved: str | None = None) -> Client:
    """Return ``node``'s client of ``name`` as ``executable``'s description lists it.

    ``resolved``: the name the node calls it by, where a parameter moves it (the maneuver's
    ``enable_service``).
    """
    entry = interface.service_entry(executable, 'calls', name)
    _checked(kind, entry.type, name)
    return node.create_client(kind, resolved or name)
