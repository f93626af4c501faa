"""Helpers for node and system tests: a private-context probe node and DDS isolation.

:class:`Probe` is a node in its own rclpy context spinning in a background thread on an
executor of :func:`spot_gripper_ros.executors.make_executor` (rclpy's default one unless
``executor`` says ``events``: as a listener of a lockstep suite running flat out, the events
executor of rclpy 7.1 was seen to lose messages the default one keeps); tests use it to
publish, subscribe and call services, host nodes under test, and wait on conditions with
bounded timeouts instead of sleeps. :func:`isolated_domain` gives each test its own DDS
domain on loopback.
"""

from collections.abc import Callable
import itertools
import os
import threading
import time
from typing import Any

import rclpy
from rclpy.context import Context
from rclpy.node import Node

from spot_gripper_ros.executors import make_executor

_domains = itertools.count()


def isolated_domain() -> dict[str, str]:
    """Return environment settings for a fresh DDS domain that stays on loopback.

    The run's ``ROS_DOMAIN_ID`` (set per run by tools/test.sh) is the base; each call moves to
    the next id so consecutive tests cannot hear each other's leftovers.
    """
    base = int(os.environ.get('SPOT_GRIPPER_BASE_DOMAIN', os.environ.get('ROS_DOMAIN_ID', '0')))
    os.environ.setdefault('SPOT_GRIPPER_BASE_DOMAIN', str(base))
    domain = 10 + (base + next(_domains)) % 90
    return {'ROS_DOMAIN_ID': str(domain), 'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST'}


def wait_for(predicate: Callable[[], Any], timeout: float, what: str,
             interval: float = 0.005) -> Any:
    """Poll ``predicate`` until it returns a truthy value, at most ``timeout`` seconds.

    Returns that value; raises ``TimeoutError`` saying ``what`` was awaited.
    """
    deadline = time.monotonic() + timeout
    while True:
        value = predicate()
        if value:
            return value
        if time.monotonic() > deadline:
            raise TimeoutError(f'timed out after {timeout:.1f} s waiting for {what}')
        time.sleep(interval)


class Probe:
    """A test node in a private context, spun by a background thread.

    Use as a context manager. Messages received by :meth:`subscribe` are appended to the list it
    returns. ``domain_id`` defaults to ``$ROS_DOMAIN_ID``; ``executor`` is the kind of
    :func:`~spot_gripper_ros.executors.make_executor` (``single`` or ``events``).
    """

    def __init__(self, name: str = 'test_probe', domain_id: int | None = None,
                 executor: str = 'single') -> None:
        self.context = Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        self.node = Node(name, context=self.context)
        self.executor = make_executor(executor, self.context)
        self.executor.add_node(self.node)
        self._lock = threading.Lock()
        self._hosted: list[Node] = []
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        while self.context.ok():
            try:
                self.executor.spin_once(timeout_sec=0.05)
            except Exception:  # noqa: BLE001 - shutdown races end the loop
                if not self.context.ok():
                    break
                raise

    def host(self, node_class: type[Node], **kwargs: Any) -> Node:
        """Build a node under test in this probe's context and spin it with the probe.

        :meth:`close` destroys it before the probe's own node.
        """
        node = node_class(context=self.context, **kwargs)
        self.executor.add_node(node)
        self._hosted.append(node)
        return node

    def subscribe(self, topic: str, msg_type: type, qos: Any = 10, raw: bool = False) -> list:
        """Subscribe to ``topic``; return the list the messages are appended to.

        ``raw``: keep the serialized bytes (deserialise them with
        ``rclpy.serialization.deserialize_message``): a listener that must not fall behind a
        fast publisher does no work per message.
        """
        received: list = []

        def keep(msg: Any) -> None:
            with self._lock:
                received.append(msg)

        self.node.create_subscription(msg_type, topic, keep, qos, raw=raw)
        return received

    def publisher(self, topic: str, msg_type: type, qos: Any = 10,
                  wait_subscribers: int = 0, timeout: float = 15.0):
        """Create a publisher; optionally wait until ``wait_subscribers`` have matched."""
        pub = self.node.create_publisher(msg_type, topic, qos)
        if wait_subscribers:
            wait_for(lambda: pub.get_subscription_count() >= wait_subscribers, timeout,
                     f'{wait_subscribers} subscriber(s) on {topic}')
        return pub

    def wait_publishers(self, topic: str, count: int = 1, timeout: float = 15.0) -> None:
        """Wait until ``count`` publishers of ``topic`` are discovered."""
        wait_for(lambda: self.node.count_publishers(topic) >= count, timeout,
                 f'{count} publisher(s) on {topic}')

    def call(self, client: Any, request: Any, timeout: float = 10.0) -> Any:
        """Call a service through ``client`` (waiting for it); return the response."""
        wait_for(client.service_is_ready, timeout, f'service {client.srv_name}')
        future = client.call_async(request)
        wait_for(future.done, timeout, f'response from {client.srv_name}')
        return future.result()

    def close(self) -> None:
        """Shut the context down and join the spinning thread."""
        if self.context.ok():
            for node in reversed(self._hosted):
                self.executor.remove_node(node)
                node.destroy_node()
            self._hosted.clear()
            self.node.destroy_node()
            rclpy.shutdown(context=self.context)
        self._thread.join(timeout=5.0)

    def __enter__(self) -> 'Probe':
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()
