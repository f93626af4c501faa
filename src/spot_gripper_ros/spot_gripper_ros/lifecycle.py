"""Lifecycle transitions of another node, as ``ros2 lifecycle set NODE TRANSITION`` makes them.

The project's launcher uses it where ROS 2's command line is not installed: it configures the
actuator bank of the robot bring-up, and activates it only when told.
"""

import threading
import time

from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor

TRANSITIONS = {
    'configure': Transition.TRANSITION_CONFIGURE,
    'activate': Transition.TRANSITION_ACTIVATE,
    'deactivate': Transition.TRANSITION_DEACTIVATE,
    'cleanup': Transition.TRANSITION_CLEANUP,
}


class LifecycleError(RuntimeError):
    """A lifecycle transition was refused, or its service did not answer in time."""


def change_state(node_name: str, transition: str, timeout_s: float = 30.0,
                 cancel: threading.Event | None = None) -> None:
    """Ask ``node_name`` (e.g. ``actuator_bank``) to make ``transition``; wait for the answer.

    Raises
    ------
    LifecycleError
        When the node refuses, its service does not appear within ``timeout_s`` or the wait
        is cancelled (``cancel`` set, e.g. by Ctrl-C).

    """
    if transition not in TRANSITIONS:
        raise LifecycleError(f'unknown transition {transition!r}; known: {list(TRANSITIONS)}')
    service = f'/{node_name.lstrip("/")}/change_state'
    context = Context()
    rclpy.init(args=[], context=context)
    try:
        node = rclpy.create_node('spot_gripper_lifecycle_client', context=context,
                                 start_parameter_services=False)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        client = node.create_client(ChangeState, service)
        if not _wait(client.service_is_ready, executor, timeout_s, cancel):
            raise LifecycleError(f'{service} did not appear within {timeout_s:.0f} s; is '
                                 f'{node_name} running?')
        request = ChangeState.Request()
        request.transition.id = TRANSITIONS[transition]
        future = client.call_async(request)
        if not _wait(future.done, executor, timeout_s, cancel):
            raise LifecycleError(f'{node_name} did not answer {transition} within '
                                 f'{timeout_s:.0f} s')
        if not future.result().success:
            raise LifecycleError(f'{node_name} refused {transition}; see its log and '
                                 '/diagnostics')
    finally:
        rclpy.try_shutdown(context=context)


def _wait(condition, executor: SingleThreadedExecutor, timeout_s: float,
          cancel: threading.Event | None) -> bool:
    """Spin ``executor`` until ``condition()``, the timeout, or ``cancel``; return the first."""
    deadline = time.monotonic() + timeout_s
    while not condition():
        if cancel is not None and cancel.is_set():
            raise LifecycleError('cancelled')
        if time.monotonic() > deadline:
            return False
        executor.spin_once(timeout_sec=0.1)
    return True
