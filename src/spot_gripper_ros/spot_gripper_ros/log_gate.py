"""A cheap check in front of a throttled log call on the per-frame path.

rclpy's ``logger.warning(..., throttle_duration_sec=T)`` decides to stay quiet only after it
has identified its call site (``inspect.getframeinfo``, which reads the caller's source file):
0.2-1.5 ms per call here, even when nothing is logged. A warning that holds for every frame
(an LED occluded for seconds, a joint measured NaN) would cost more than the frame itself.

A :class:`LogGate` kept per call site answers :meth:`LogGate.open` from a clock read, and
:meth:`LogGate.record` notes when the logger did log. rclpy's throttle compares the same
clock (its default time source, ``rclpy.clock.Clock()``: system time, integer nanoseconds)
with the time it last logged, which it read just after the gate did; so the gate lets through
every call the logger could log, give or take the microseconds between the two reads (a
message due in that instant comes with the next call). The log call stays at its own line
(rclpy keeps a throttle per call site)::

    gate = log_gate(self, 'untracked', 5.0)
    if gate.open():
        gate.record(logger.warning(f'untracked LED(s) ...', throttle_duration_sec=5.0))
"""

import time


class LogGate:
    """The throttle of one log call site, answered without identifying the caller."""

    def __init__(self, period_s: float) -> None:
        self.period_ns = int(period_s * 1e9)
        self._logged_ns: int | None = None   # the check before the last call that logged
        self._checked_ns = 0

    def open(self) -> bool:
        """Return whether the throttled call could log now (its period has passed)."""
        self._checked_ns = time.time_ns()
        return self._logged_ns is None or self._checked_ns - self._logged_ns >= self.period_ns

    def record(self, logged: bool | None) -> None:
        """Note what the call that :meth:`open` let through returned (True: it logged)."""
        if logged:
            self._logged_ns = self._checked_ns


def log_gate(owner: object, site: str, period_s: float) -> LogGate:
    """Return ``owner``'s gate of the call site ``site`` (made at its first use)."""
    gates = owner.__dict__.setdefault('_log_gates', {})
    gate = gates.get(site)
    if gate is None:
        gate = gates[site] = LogGate(period_s)
    return gate
