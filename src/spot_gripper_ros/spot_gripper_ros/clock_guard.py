"""A ``/clock`` that is not a time is dropped and counted, never fatal to the node.

Under ``use_sim_time`` rclpy's ``TimeSource`` sets the node's clock from every ``/clock``
message it receives; one whose ``sec`` is negative (a stray or broken publisher) makes it
raise (``Time`` refuses negative nanoseconds) inside the executor, and the node dies with it.
:class:`ClockGuard` puts a check in front of that callback: a clock stamp that is not a time
(``sec`` < 0, ``nanosec`` >= 1e9) is dropped and counted (:attr:`ClockGuard.dropped`,
reported by the node), and the node's clock keeps the last good time. Every node that runs
on ``use_sim_time`` installs one::

    self._clock_guard = ClockGuard(self)

A clock that goes back (a restarted simulation) is a time, and is taken: what it means for
the node's own data is the node's to judge (the controller's and estimator's stamps, the
maneuver's clock).
"""

from rclpy.node import Node
from rclpy.time_source import TimeSource
from rosgraph_msgs.msg import Clock

from spot_gripper.stamps import is_time


class ClockGuard:
    """The check in front of a node's ``TimeSource`` (see the module's docstring)."""

    def __init__(self, node: Node) -> None:
        self._node = node
        self.dropped = 0
        # rclpy keeps the node's time source private and subscribes its bound callback: the
        # callback is replaced on the instance, and the subscription made again with it
        self._source: TimeSource = node._time_source
        self._source.clock_callback = self._on_clock  # type: ignore[method-assign]
        if self._source.ros_time_is_active:
            self._source.ros_time_is_active = False
            self._source.ros_time_is_active = True

    def _on_clock(self, msg: Clock) -> None:
        if is_time(msg.clock):
            TimeSource.clock_callback(self._source, msg)
            return
        self.dropped += 1
        self._node.get_logger().warning(
            f'/clock {msg.clock.sec} s {msg.clock.nanosec} ns is not a time: dropped '
            f'({self.dropped} so far); the clock stays at its last good time',
            throttle_duration_sec=5.0)
