"""The one place that makes the suite's executor: rclpy's EventsExecutor, or the default one.

Every launcher (a node process, the composed suite, the test rigs) asks :func:`make_executor`
for its executor and spins it with :func:`spin_until_shutdown`. The kind is the caller's
choice, else ``$SPOT_GRIPPER_EXECUTOR`` (read only here, in :func:`executor_kind`), else
``events``:

- ``events``: :class:`EventsExecutor`, rclpy's C++ events executor
  (``rclpy.experimental.EventsExecutor``). It takes each ready entity from an rmw callback and
  keeps no wait set, so the per-message cost of rebuilding the wait set in Python, twice per
  message with the default executor, is gone (``bench/suite.py`` prints the difference).
- ``single``: rclpy's :class:`~rclpy.executors.SingleThreadedExecutor`, the fallback.

A defect of rclpy 7.1's events executor (the PyPI wheels and the Jazzy packages alike) and how
this module avoids it: its ``spin()``, and ``spin_once()`` or ``spin_until_future_complete()``
without a timeout, wait on a condition variable until
``std::chrono::steady_clock::time_point::max()``. Where libstdc++ has no
``pthread_cond_clockwait`` (the manylinux build of the wheels: the library waits on
``pthread_cond_timedwait`` against the system clock), that deadline is converted to the system
clock with an overflow, every wait times out at once, and the spinning thread re-locks the
queue's mutex in a tight loop: a full core, and the rmw and timer threads that must take the
same mutex to enqueue a ready entity starve, so no callback runs and a shutdown hangs. With a
finite timeout the same executor works (timers, subscriptions, services, clients, waitables,
sim-time timers through clock jumps). :class:`EventsExecutor` therefore never waits without a
deadline: ``spin()`` loops on ``spin_until_future_complete`` with a future that never completes
and a finite slice, and a ``timeout_sec`` of None becomes :data:`LONGEST_WAIT_S`.

Limits of the events executor, none met by the suite: no guard conditions
(``Node.create_guard_condition``; adding such a node raises ``RuntimeError: Guard conditions
not supported`` from the spin), timer callbacks get no ``TimerInfo`` argument, and one thread
runs every callback (as with ``single``).

Shutdown: ``context.try_shutdown()`` (the maneuver's end, or rclpy's signal handler where it
is installed) wakes the events executor through the context's shutdown callback;
:func:`spin_until_shutdown` then returns. The node processes and the composed suite stop on
SIGINT and SIGTERM another way (:class:`~spot_gripper_ros.stop_signals.StopSignals`,
:func:`spin_until_stopped`): the signal
is taken between callbacks, in the main thread, and the context is shut down only after the
nodes are destroyed. rclpy's own handler shuts the context down from its signal thread,
under a callback that may be publishing (``[FATAL] Exception in 'subscriptions' callback:
Failed to publish: publisher's context is invalid``), and Python's SIGINT handler raises
``KeyboardInterrupt`` wherever the main thread is: in a timer callback, in ``destroy_node()``
halfway through closing a bag or turning torque off, or in the executor's C++ destructor
(``terminate called after throwing an instance of 'pybind11::error_already_set'``, exit -6).
A terminal's Ctrl-C reaches every process of its group and ``ros2 launch`` sends its own
SIGINT on top, so each node gets two, the second while it shuts down.
"""

import os

import rclpy
from rclpy.context import Context
from rclpy.executors import Executor, ExternalShutdownException, SingleThreadedExecutor
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.task import Future

from spot_gripper_ros.stop_signals import StopSignals

#: the executor kinds :func:`make_executor` makes
EXECUTOR_KINDS = ('events', 'single')
#: the environment variable that chooses the kind where the caller does not
EXECUTOR_ENVIRONMENT = 'SPOT_GRIPPER_EXECUTOR'
DEFAULT_EXECUTOR = 'events'
#: the longest one wait of :class:`EventsExecutor` lasts, s: in place of "no timeout" (the
#: deadline stays far from the overflow; a shutdown ends any wait at once)
LONGEST_WAIT_S = 3600.0


def executor_kind(kind: str | None = None) -> str:
    """Return the executor kind: ``kind``, else ``$SPOT_GRIPPER_EXECUTOR``, else ``events``.

    Raises
    ------
    ValueError
        For a kind that is not one of :data:`EXECUTOR_KINDS` (naming where it came from).

    """
    where = 'executor kind'
    if kind is None:
        kind = os.environ.get(EXECUTOR_ENVIRONMENT, '') or DEFAULT_EXECUTOR
        where = f'${EXECUTOR_ENVIRONMENT}'
    if kind not in EXECUTOR_KINDS:
        raise ValueError(f'{where} must be one of {", ".join(EXECUTOR_KINDS)}, got {kind!r}')
    return kind


class EventsExecutor(_rclpy.EventsExecutor):
    """rclpy's events executor whose waits always have a deadline (see the module docstring).

    Made as ``rclpy.experimental.EventsExecutor`` makes it: in ``context`` (default the global
    one), woken when that context shuts down.
    """

    def __init__(self, *, context: Context | None = None) -> None:
        context = context if context is not None else rclpy.get_default_context()
        super().__init__(context)
        self._shut_down = False
        context.on_shutdown(self.wake)

    def add_node(self, node: Node) -> bool:
        """Add ``node``; return whether it was new.

        Raises
        ------
        ValueError
            For a node with guard conditions, which this executor cannot wait on.

        """
        if any(True for _ in node.guards):
            raise ValueError(f'node {node.get_name()!r} has guard conditions, which the events '
                             f'executor cannot wait on; run it with {EXECUTOR_ENVIRONMENT}=single')
        return super().add_node(node)

    def spin(self) -> None:
        """Run callbacks until :meth:`shutdown`, or the context shuts down.

        The context's shutdown raises ``ExternalShutdownException``, as rclpy's executors do.
        """
        never = Future()
        while not self._shut_down:
            super().spin_until_future_complete(never, LONGEST_WAIT_S)

    def shutdown(self, timeout_sec: float | None = None) -> bool:
        """Stop spinning, wait for the running callback; return whether it finished in time."""
        self._shut_down = True
        return super().shutdown(timeout_sec)

    def spin_once(self, timeout_sec: float | None = None) -> None:
        """Run at most one callback, waiting at most ``timeout_sec`` (None: LONGEST_WAIT_S)."""
        super().spin_once(_bounded(timeout_sec))

    def spin_until_future_complete(self, future: Future,
                                   timeout_sec: float | None = None) -> None:
        """Run callbacks until ``future`` is done or ``timeout_sec`` passes."""
        if timeout_sec is None:
            while not future.done():
                super().spin_until_future_complete(future, LONGEST_WAIT_S)
        else:
            super().spin_until_future_complete(future, timeout_sec)

    def spin_once_until_future_complete(self, future: Future,
                                        timeout_sec: float | None = None) -> None:
        """Run at most one callback, returning early when ``future`` is done."""
        super().spin_once_until_future_complete(future, _bounded(timeout_sec))


def _bounded(timeout_sec: float | None) -> float:
    """Return a finite wait for ``timeout_sec`` (None or negative: wait the longest)."""
    if timeout_sec is None or timeout_sec < 0.0:
        return LONGEST_WAIT_S
    return min(float(timeout_sec), LONGEST_WAIT_S)


def make_executor(kind: str | None = None,
                  context: Context | None = None) -> Executor | EventsExecutor:
    """Return a new executor of ``kind`` (see :func:`executor_kind`) in ``context``.

    Both kinds take ``add_node``, ``remove_node``, ``spin``, ``spin_once(timeout_sec)``,
    ``spin_until_future_complete`` and ``shutdown(timeout_sec)``.
    """
    if executor_kind(kind) == 'events':
        return EventsExecutor(context=context)
    return SingleThreadedExecutor(context=context)


def spin_until_shutdown(executor: Executor | EventsExecutor) -> None:
    """Spin ``executor`` until its context shuts down (Ctrl-C, SIGTERM, ``try_shutdown``).

    Returns normally at the shutdown, also when the shutdown surfaces as an error of the spin:
    ``KeyboardInterrupt`` (Ctrl-C raised in a callback that was running), or an ``RCLError``
    from an rcl call that the shutdown overtook (rclpy's signal handler shuts the context down
    from another thread: a callback publishing, or the executor setting up a new entity, at
    that moment fails with "context is not valid"). Any other error of a callback propagates.
    """
    try:
        try:
            executor.spin()
        except Exception:  # ExternalShutdownException included
            if executor.context.ok():
                raise
    except KeyboardInterrupt:  # raised in the spin, or in the handler just above
        pass


#: how often :func:`spin_until_stopped` looks for a stop signal, s
STOP_CHECK_S = 0.1


def spin_until_stopped(executor: Executor | EventsExecutor, stop: StopSignals,
                       check_s: float = STOP_CHECK_S) -> None:
    """Spin ``executor`` until ``stop`` has a request or the context shuts down.

    The spin runs in slices of ``check_s`` (callbacks run as in ``spin()``), so a signal is
    taken within ``check_s`` even on a node with nothing to do, and always between callbacks.
    """
    try:
        while not stop.received and executor.context.ok():
            executor.spin_until_future_complete(Future(), check_s)
    except ExternalShutdownException:
        pass
