"""The commissioning tools' side of ROS: a client of the running actuator bank and estimator.

``spot-gripper calibrate`` and ``spot-gripper preflight`` (:mod:`spot_gripper.commands`) are
core commands; what they need of the running nodes is here, imported when they run:
:class:`BankSession` is one node in its own context (spun by a background thread) that hears
``joint_states`` (the estimator's measured angles) and ``actuator_bank/state`` (the servos,
joint-equivalent through the bank's file), commands one servo on ``actuator_bank/command``
(the one commander: nothing else may publish it during a calibration, the bank holds
otherwise) and drives the bank's lifecycle. :func:`preflight_checklist` calls the bank's
``~/preflight``.
"""

from collections.abc import Callable
import math
import threading
import time
from typing import Any

from lifecycle_msgs.msg import State
from lifecycle_msgs.srv import GetState
import rclpy
from rclpy.context import Context
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from spot_gripper.commands.options import CommandError
from spot_gripper.topics import (
    COMMAND_TOPIC,
    JOINT_STATES_TOPIC,
    PREFLIGHT_SERVICE,
    SERVO_STATE_TOPIC,
)
from spot_gripper_ros.executors import make_executor
from spot_gripper_ros.lifecycle import LifecycleError, change_state
from spot_gripper_ros.messages import joint_positions, joint_state

#: How often the session sends the command it holds, Hz (the bank's watchdog wants one
#: within command_timeout, 0.5 s as shipped).
COMMAND_RATE_HZ = 50.0
BANK = 'actuator_bank'


class BankSession:
    """A client of the running bank: hears the joints and servos, commands one servo."""

    def __init__(self, name: str = 'spot_gripper_commissioning') -> None:
        self.context = Context()
        rclpy.init(args=[], context=self.context)
        self.node = rclpy.create_node(name, context=self.context,
                                      start_parameter_services=False)
        self._lock = threading.Lock()
        self.measured: list[tuple[float, dict[str, float]]] = []  # (receipt s, angles)
        self.servos: list[tuple[float, dict[str, float]]] = []
        self.node.create_subscription(JointState, JOINT_STATES_TOPIC, self._keep(self.measured),
                                      qos_profile_sensor_data)
        self.node.create_subscription(JointState, SERVO_STATE_TOPIC, self._keep(self.servos),
                                      qos_profile_sensor_data)
        self._command = self.node.create_publisher(JointState, COMMAND_TOPIC, 10)
        self._held: dict[str, float] = {}  # what is commanded now (sent at COMMAND_RATE_HZ)
        self._goal: dict[str, float] = {}  # where the command ramps to
        self._rate_rad_s = 0.0
        self._last_step = time.monotonic()
        self.node.create_timer(1.0 / COMMAND_RATE_HZ, self._send)
        self._executor = make_executor('single', self.context)
        self._executor.add_node(self.node)
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _keep(self, into: list) -> Callable[[JointState], None]:
        def keep(msg: JointState) -> None:
            with self._lock:
                into.append((time.monotonic(), joint_positions(msg)))
                del into[:-2000]
        return keep

    def _spin(self) -> None:
        while self.context.ok():
            try:
                self._executor.spin_once(timeout_sec=0.05)
            except Exception:  # noqa: BLE001 - a shutdown race ends the loop
                if not self.context.ok():
                    break
                raise

    def _send(self) -> None:
        now = time.monotonic()
        dt, self._last_step = now - self._last_step, now
        with self._lock:
            step = self._rate_rad_s * dt
            for joint, goal in self._goal.items():
                now_at = self._held[joint]
                self._held[joint] = now_at + max(-step, min(step, goal - now_at))
            sent = dict(self._held)
        if sent:
            self._command.publish(joint_state(list(sent), list(sent.values())))

    # --- what the session hears -------------------------------------------------------

    def wait(self, predicate: Callable[[], Any], timeout_s: float, what: str) -> Any:
        """Poll ``predicate`` until true; raise :class:`CommandError` naming ``what``."""
        deadline = time.monotonic() + timeout_s
        while True:
            value = predicate()
            if value:
                return value
            if time.monotonic() > deadline:
                raise CommandError(f'no {what} within {timeout_s:.0f} s')
            time.sleep(0.02)

    def latest(self, joint: str, source: str, within_s: float = 0.5) -> float:
        """Return the last angle of ``joint`` from ``measured`` or ``servos`` (NaN if stale)."""
        with self._lock:
            kept = self.measured if source == 'measured' else self.servos
            for receipt, angles in reversed(kept):
                if time.monotonic() - receipt > within_s:
                    break
                if joint in angles:
                    return angles[joint]
        return math.nan

    def mean_since(self, joint: str, since: float,
                   fewest: int = 5) -> tuple[float, float]:
        """Return the mean servo and measured angle of ``joint`` heard since ``since``.

        NaN for both until at least ``fewest`` finite values of each have arrived (and the
        markers tracked the joint in at least half of their messages).
        """
        with self._lock:
            servo = [a[joint] for t, a in self.servos if t >= since and joint in a]
            measured = [a[joint] for t, a in self.measured if t >= since and joint in a]
        finite_servo = [v for v in servo if math.isfinite(v)]
        finite_measured = [v for v in measured if math.isfinite(v)]
        if len(finite_servo) < fewest or len(finite_measured) < max(fewest, len(measured) / 2):
            return math.nan, math.nan
        return (sum(finite_servo) / len(finite_servo),
                sum(finite_measured) / len(finite_measured))

    def commanders(self) -> int:
        """Return the publishers on ``actuator_bank/command``, this session's included."""
        return self.node.count_publishers(COMMAND_TOPIC)

    # --- the bank -------------------------------------------------------------------

    def bank_state(self, timeout_s: float) -> int:
        """Return the bank's lifecycle state id; :class:`CommandError` if it is not there."""
        client = self.node.create_client(GetState, f'/{BANK}/get_state')
        self.wait(client.service_is_ready, timeout_s, f'{BANK} (its get_state service)')
        future = client.call_async(GetState.Request())
        self.wait(future.done, timeout_s, f'answer from /{BANK}/get_state')
        return future.result().current_state.id

    def activate(self, timeout_s: float) -> None:
        """Activate the bank (its preflight runs); :class:`CommandError` if it refuses."""
        try:
            change_state(BANK, 'activate', timeout_s)
        except LifecycleError as error:
            raise CommandError(f'{error} (its preflight refused: the reasons are on its log; '
                               'for a calibration start it with -p preflight.markers:=false, '
                               'the check the calibration is there to fix)') from None

    def deactivate(self, timeout_s: float) -> None:
        """Deactivate the bank (torque off)."""
        try:
            change_state(BANK, 'deactivate', timeout_s)
        except LifecycleError as error:
            raise CommandError(str(error)) from None

    # --- commanding one servo ---------------------------------------------------------

    def hold(self, joint: str, at_rad: float, rate_rad_s: float) -> None:
        """Start commanding ``joint`` at ``at_rad`` (where its servo holds)."""
        with self._lock:
            self._held[joint] = at_rad
            self._goal[joint] = at_rad
            self._rate_rad_s = rate_rad_s

    def ramp_to(self, joint: str, target_rad: float) -> None:
        """Move the command of ``joint`` towards ``target_rad`` at the session's rate."""
        with self._lock:
            self._goal[joint] = target_rad

    def arrived(self, joint: str) -> bool:
        """Return whether the command of ``joint`` has reached its goal."""
        with self._lock:
            return abs(self._held[joint] - self._goal[joint]) < 1e-9

    def release(self) -> None:
        """Stop commanding: the bank's command watchdog holds the servos where they are."""
        with self._lock:
            self._held.clear()
            self._goal.clear()

    def close(self) -> None:
        """Stop commanding and leave ROS."""
        self.release()
        if self.context.ok():
            self.node.destroy_node()
            rclpy.try_shutdown(context=self.context)
        self._thread.join(timeout=5.0)


def bank_is_active(state_id: int) -> bool:
    """Return whether a lifecycle state id is ``active``."""
    return state_id == State.PRIMARY_STATE_ACTIVE


def bank_is_unconfigured(state_id: int) -> bool:
    """Return whether a lifecycle state id is ``unconfigured`` (no port open)."""
    return state_id == State.PRIMARY_STATE_UNCONFIGURED


def preflight_checklist(timeout_s: float) -> tuple[bool, str]:
    """Call the bank's ``~/preflight``; return ``(every check passed, the checklist)``."""
    context = Context()
    rclpy.init(args=[], context=context)
    try:
        node = rclpy.create_node('spot_gripper_preflight_client', context=context,
                                 start_parameter_services=False)
        executor = make_executor('single', context)
        executor.add_node(node)
        service = f'/{BANK}/{PREFLIGHT_SERVICE.lstrip("~/")}'
        client = node.create_client(Trigger, service)
        deadline = time.monotonic() + timeout_s
        while not client.service_is_ready():
            if time.monotonic() > deadline:
                raise CommandError(f'{service} did not appear within {timeout_s:.0f} s; is '
                                   f'{BANK} running?')
            executor.spin_once(timeout_sec=0.05)
        future = client.call_async(Trigger.Request())
        while not future.done():
            if time.monotonic() > deadline:
                raise CommandError(f'{BANK} did not answer {service} within '
                                   f'{timeout_s:.0f} s')
            executor.spin_once(timeout_sec=0.05)
        answer = future.result()
        return bool(answer.success), str(answer.message)
    finally:
        rclpy.try_shutdown(context=context)
