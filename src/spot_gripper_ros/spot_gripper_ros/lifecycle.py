"""Lifecycle transitions: asking another node for one, and a node refusing an invalid one.

:func:`change_state` asks another node for a transition, as ``ros2 lifecycle set NODE
TRANSITION`` does: the project's launcher uses it where ROS 2's command line is not
installed (it configures the actuator bank of the robot bring-up, and activates it only when
told). :func:`refuse_invalid_transitions` makes a lifecycle node answer a request for a
transition its state does not have with failure instead of dying of it, and
:func:`logged_transition` logs what a transition callback raises.
"""

from collections.abc import Callable
import functools
import threading
import time

from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.lifecycle import LifecycleNode, LifecycleState, TransitionCallbackReturn

from spot_gripper_ros.suite_description import DIAGNOSTICS_TOPIC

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
                                 f'{DIAGNOSTICS_TOPIC}')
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


def refuse_invalid_transitions(node: LifecycleNode) -> None:
    """Make ``node``'s ``~/change_state`` answer failure for a transition id its state lacks.

    rclpy 7.1's ``LifecycleNode`` looks a request's label up among the transitions of the
    current state (an unknown one is answered ``success: false``), but hands a bare id to
    the state machine's ``trigger_transition_by_id``, which raises ``RCLError`` ("Transition
    is not registered") for an id the current state has no transition for, e.g. activate
    (3) while unconfigured. The error leaves the service callback, then the executor's spin,
    and the node exits with the request never answered. Here the service's callback is
    wrapped: a request without a label whose id is not among the current state's transitions
    is answered ``success: false`` (and logged, with the transitions that are valid), the
    node staying as it was; every other request goes to rclpy's own callback.
    """
    service = node._service_change_state  # rclpy keeps no public handle
    answer = service.callback

    def checked(request: ChangeState.Request,
                response: ChangeState.Response) -> ChangeState.Response:
        if not request.transition.label:
            machine = node._state_machine  # what rclpy's own services read
            valid = {transition[0]: transition[1] for transition in
                     machine.available_transitions}
            if request.transition.id not in valid:
                listed = ', '.join(f'{label} ({number})' for number, label in valid.items())
                node.get_logger().warning(
                    f'transition {request.transition.id} refused: not one of the state '
                    f'{machine.current_state[1]!r} ({listed or "none"})')
                response.success = False
                return response
        return answer(request, response)

    service.callback = checked


def logged_transition(name: str) -> Callable:
    """Decorate a transition callback to log what it raises (rclpy only maps it to ERROR)."""
    def wrap(method: Callable) -> Callable:
        @functools.wraps(method)
        def run(node: LifecycleNode, state: LifecycleState) -> TransitionCallbackReturn:
            try:
                return method(node, state)
            except Exception as error:
                node.get_logger().error(f'{name} failed unexpectedly: {error!r}')
                raise
        return run
    return wrap
