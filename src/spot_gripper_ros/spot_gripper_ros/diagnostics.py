"""``/diagnostics`` for every node: one status from a level, a message and a mapping of values.

:func:`diagnostic_status` builds a ``diagnostic_msgs/DiagnosticStatus`` whose ``values`` are
the mapping's items as ``KeyValue`` strings, in the mapping's order; :class:`DiagnosticsTimer`
publishes what a node's report callback returns, about once per period, as one
``DiagnosticArray`` stamped with the node's clock. Levels are the message's constants or the
core's names (``ok``, ``warn``, ``error``, ``stale``: a
:class:`spot_gripper.marker_estimator.Health`).
"""

from collections.abc import Callable, Mapping, Sequence
from typing import Any

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.clock import Clock
from rclpy.node import Node
from rclpy.publisher import Publisher

from spot_gripper_ros import endpoints
from spot_gripper_ros.interface import DIAGNOSTICS

#: The core's level names -> the message's levels.
LEVELS: dict[str, bytes] = {'ok': DiagnosticStatus.OK, 'warn': DiagnosticStatus.WARN,
                            'error': DiagnosticStatus.ERROR, 'stale': DiagnosticStatus.STALE}


def diagnostic_status(name: str, hardware_id: str, level: str | bytes, message: str,
                      values: Mapping[str, Any] | None = None) -> DiagnosticStatus:
    """Return a ``DiagnosticStatus``; each value becomes a ``KeyValue`` of its ``str()``."""
    if isinstance(level, str):
        try:
            level = LEVELS[level]
        except KeyError:
            raise ValueError(f'diagnostic level must be one of {list(LEVELS)}, '
                             f'got {level!r}') from None
    return DiagnosticStatus(level=level, name=name, message=message, hardware_id=hardware_id,
                            values=[KeyValue(key=str(k), value=str(v))
                                    for k, v in (values or {}).items()])


class DiagnosticsTimer:
    """Publish a node's statuses on ``/diagnostics`` every ``period_s``.

    Parameters
    ----------
    node
        The node that publishes (its clock stamps each array).
    period_s
        Seconds between arrays, on ``clock``.
    report
        Returns the status, or the statuses, of one array.
    clock
        The timer's clock; default the node's (simulated time under ``use_sim_time``).
    stamp
        Returns each array's stamp; default the node's clock now (the mock hardware, the
        source of simulated time, stamps with the simulated time it publishes).

    """

    def __init__(self, node: Node, period_s: float,
                 report: Callable[[], DiagnosticStatus | Sequence[DiagnosticStatus]],
                 clock: Clock | None = None, stamp: Callable[[], Time] | None = None) -> None:
        self._node = node
        self._report = report
        self._stamp = stamp or (lambda: node.get_clock().now().to_msg())
        self._publisher = endpoints.publish_on(node, DIAGNOSTICS, DiagnosticArray)
        self.timer = node.create_timer(period_s, self.publish, clock=clock)

    @property
    def publisher(self) -> Publisher:
        """Return the ``/diagnostics`` publisher (for a report outside the period)."""
        return self._publisher

    def publish(self) -> None:
        """Publish one array of the report's statuses now (nothing once the context is down).

        A node that shuts its own context down from a callback (the recorder on a failed
        recording) may still have this timer's call queued by the executor.
        """
        if not self._node.context.ok():
            return
        statuses = self._report()
        if isinstance(statuses, DiagnosticStatus):
            statuses = [statuses]
        array = DiagnosticArray(status=list(statuses))
        array.header.stamp = self._stamp()
        self._publisher.publish(array)
