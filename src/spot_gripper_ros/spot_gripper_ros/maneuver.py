"""The ``maneuver`` node: the paper's Table 2 reference on ``gripper/reference``.

Parameters are those of ``config/maneuver.yaml`` (``kind`` hold|sine, ``joints``,
``start_s``, ``duration_s``, the ``*_deg`` angles, ``speed_meaning``, ``transient_cycles``,
``publish_rate_hz``; see :mod:`spot_gripper.maneuvers`), all read-only, plus:

- ``switch_controller`` (bool, default true): switch the joint controller OFF before
  ``start_s`` and ON at ``start_s`` through its ``enable`` service (the paper's ON/OFF
  switch; ``controller_enable_service`` names it).
- ``exit_when_done`` (bool, default true): exit (status 0) once ``duration_s`` is reached.

Time is the node clock, t = 0 at the first reference the node publishes: with
``use_sim_time`` the reference follows ``/clock`` and one reference is published per clock tick
(what the mock hardware's lockstep mode waits for; its first step waits for this publisher, so
t = 0 is simulated time 0 there); in real time a timer publishes at ``publish_rate_hz``. Each
``JointState`` carries all four gripper joints: the maneuver's joints follow ``r(t)``, the
others hold the initial angle; the stamp is the time the reference is for.

A time is never published twice or out of order: a ``/clock`` that is not a time (negative
seconds) is dropped and counted (also in front of rclpy's own time source,
:class:`spot_gripper_ros.clock_guard.ClockGuard`), and so is a lone time earlier than the
last one. A clock that goes back for good (five earlier times in order among themselves: the
simulation restarted under the running maneuver) breaks the trial: the maneuver logs an
error naming both times and exits with status 1, so an experiment stops instead of
recording two runs in one bag.

One source of the reference: a maneuver looks for another publisher of ``gripper/reference``
for :data:`SOURCE_CHECK_S` (wall time) before it publishes anything (a second maneuver, a
``ros2 topic pub``, a mock bring-up that runs its own), and refuses to run if there is one:
one ERROR line, exit status 1, nothing published. Discovery on a loaded host can take longer
than that look (a newcomer may then publish a few references before it sees the other): a
maneuver that has published for less than :data:`ESTABLISHED_S` refuses as soon as it sees
another publisher; one established longer keeps going while the newcomer
refuses, and stops the same way only if the other stays longer than a newcomer would
(:data:`SECOND_SOURCE_LIMIT_S`). Two interleaved references in one bag are two experiments
mixed, and a controller following both jumps between them.
"""

import math
import sys
import time
from typing import Any

from rclpy.clock import Clock as RosClock
from rclpy.clock import ClockType
from rclpy.node import Node
from rclpy.publisher import Publisher
from rclpy.task import Future
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_srvs.srv import SetBool

from spot_gripper.joints import GRIPPER_JOINTS
from spot_gripper.jumps import JumpCandidate
from spot_gripper.maneuvers import MANEUVER_SCHEMA, Maneuver, maneuver_from_values
from spot_gripper.stamps import is_time
from spot_gripper_ros import endpoints
from spot_gripper_ros.clock_guard import ClockGuard
from spot_gripper_ros.messages import joint_state, to_seconds, to_stamp
from spot_gripper_ros.node_main import run_node
from spot_gripper_ros.parameters import DeclaredParameters
from spot_gripper_ros.suite_description import CLOCK_TOPIC, ENABLE_SERVICE, REFERENCE_TOPIC

NODE_NAME = 'maneuver'

#: simulated time: how long a step's reference waits for the controller's switch service, s
SWITCH_WAIT_S = 5.0
#: earlier times in order among themselves that mean the clock went back for good
CLOCK_RESTART_TICKS = 5
#: how long a new maneuver looks for another publisher of the reference before it publishes,
#: wall s (discovery on one host usually takes well under a second, a few on a loaded one)
SOURCE_CHECK_S = 2.0
#: how often it looks, wall s
SOURCE_POLL_S = 0.25
#: a maneuver that has published this long is the established source: it does not give way
#: at once to one that appears, wall s
ESTABLISHED_S = 5.0
#: how long an established maneuver bears another publisher before it stops too, wall s:
#: longer than a newcomer takes to see it, refuse and leave
SECOND_SOURCE_LIMIT_S = 3.0


class ManeuverNode(Node):
    """Publish the Table 2 reference and switch the controller ON at ``start_s``."""

    SCHEMA = MANEUVER_SCHEMA

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **kwargs)
        self._clock_guard = ClockGuard(self)
        parameters = DeclaredParameters(self, MANEUVER_SCHEMA)
        self.maneuver = Maneuver(maneuver_from_values(parameters.values, 'maneuver'))
        self._switch = parameters['switch_controller']
        service = parameters['controller_enable_service']
        self._exit_when_done = parameters['exit_when_done']

        # made once no other publisher of the reference has been seen (_check_sources)
        self._publisher: Publisher | None = None
        self._looked_since = time.monotonic()
        self._publishing_since = math.inf
        self._second_source_since: float | None = None
        self.exit_status = 0  # node_main.run_node exits with it
        self.create_timer(SOURCE_POLL_S, self._check_sources,
                          clock=RosClock(clock_type=ClockType.STEADY_TIME))
        self._enable = endpoints.client(self, NODE_NAME, ENABLE_SERVICE, SetBool, resolved=service)
        self._controller_on: bool | None = None
        self._pending: Future | None = None
        self._deferred: JointState | None = None  # sim time: a reference held for a switch
        self._hold_for_switch = bool(self.get_parameter('use_sim_time').value)
        self._t0: float | None = None
        self._last_s: float | None = None
        self._earlier: JumpCandidate[float] = JumpCandidate(CLOCK_RESTART_TICKS)
        self.dropped_times = 0  # /clock not a time, or a lone time before the last one
        self.failure: str | None = None  # why the maneuver stopped before its end
        self.done = False
        self._sim_time = bool(self.get_parameter('use_sim_time').value)
        if self._sim_time:
            endpoints.subscription(self, NODE_NAME, CLOCK_TOPIC, Clock, self._on_clock)
        else:
            self.create_timer(1.0 / self.maneuver.params.publish_rate_hz, self._on_timer)
        p = self.maneuver.params
        self.get_logger().info(
            f'{p.kind} maneuver on {list(p.joints)}: {math.degrees(p.initial_rad):.0f} deg until '
            f'{p.start_s:.0f} s, then {math.degrees(p.upper_rad):.0f}..'
            f'{math.degrees(p.lower_rad):.0f} deg; ends at {p.duration_s:.0f} s')

    def _on_clock(self, msg: Clock) -> None:
        if not is_time(msg.clock):
            self.dropped_times += 1
            self.get_logger().warning(
                f'{CLOCK_TOPIC} {msg.clock.sec} s {msg.clock.nanosec} ns is not a time: '
                f'dropped ({self.dropped_times} so far)', throttle_duration_sec=5.0)
            return
        self._publish(to_seconds(msg.clock))

    def _on_timer(self) -> None:
        self._publish(self.get_clock().now().nanoseconds * 1e-9)

    def _check_sources(self) -> None:
        """Publish the reference only as its one source (see the module docstring)."""
        if self.done:
            return
        now = time.monotonic()
        others = self.count_publishers(REFERENCE_TOPIC) - (self._publisher is not None)
        if self._publisher is None:
            if others > 0:
                self._refuse(f'another node publishes {REFERENCE_TOPIC} ({others} publisher(s):'
                             ' a maneuver already running, or a mock bring-up with its own); '
                             'one maneuver at a time: stop it, or start the mock with '
                             'maneuver:=none')
            elif now - self._looked_since >= SOURCE_CHECK_S:
                self._publisher = endpoints.publisher(self, NODE_NAME, REFERENCE_TOPIC, JointState)
                self._publishing_since = now
            return
        if others == 0:
            self._second_source_since = None
        elif now - self._publishing_since < ESTABLISHED_S:
            self._refuse(f'another node publishes {REFERENCE_TOPIC} ({others} other '
                         'publisher(s)), seen as this maneuver started: one maneuver at a '
                         'time; stopping')
        elif self._second_source_since is None:
            self._second_source_since = now
        elif now - self._second_source_since > SECOND_SOURCE_LIMIT_S:
            self._refuse(f'another node has published {REFERENCE_TOPIC} beside this maneuver '
                         f'for {SECOND_SOURCE_LIMIT_S:g} s ({others} other publisher(s)); '
                         'stopping: one source of the reference')

    def _refuse(self, reason: str) -> None:
        """End the node with exit status 1 and one ERROR line."""
        self.get_logger().error(f'refusing to run: {reason}')
        self.done = True
        self.exit_status = 1
        self.context.try_shutdown()

    def _publish(self, now_s: float) -> None:
        if self.done or self._publisher is None or not self._advances(now_s):
            return
        if self._t0 is None:
            # t = 0 is the first time this maneuver publishes for: in lockstep the mock waits at
            # its first step for this publisher, so that is simulated time 0 on every run;
            # beside a mock already running (sim time) or in real time, the maneuver's own start
            self._t0 = now_s
        t = now_s - self._t0
        if t >= self.maneuver.duration_s:
            self.done = True
            self.get_logger().info(f'maneuver complete at t = {t:.2f} s')
            if self._exit_when_done:
                self.context.try_shutdown()  # ends the spin; main() exits with status 0
            return
        references = self.maneuver.joint_references(t, GRIPPER_JOINTS)
        msg = joint_state(list(references), list(references.values()), stamp=to_stamp(now_s))
        on = self.maneuver.controller_on(t)
        if self._switch and self._hold_for_switch and self._controller_on != on:
            # On simulated time the mock steps only once it has this step's reference: held
            # back until the switch is answered, the switch takes effect before the step's
            # measurement, at the same step on every run.
            self._deferred = msg
            self._switch_controller(on, wait_s=SWITCH_WAIT_S)
            return
        self._publisher.publish(msg)
        if self._switch:
            self._switch_controller(on)

    def _advances(self, now_s: float) -> bool:
        """Return whether ``now_s`` is after the last time published; stop if it went back."""
        last = self._last_s
        if last is None or now_s > last:
            self._earlier.clear()
            self._last_s = now_s
            return True
        if now_s == last:
            return False  # the same tick again: its reference is out already
        if self._earlier.offer(now_s, 0.0, lambda previous, t: t > previous):
            self.failure = (f'the clock went back from {last:.3f} s to {now_s:.3f} s and '
                            'stays there (a restarted simulation or clock source): the trial '
                            'is broken; the maneuver stops')
            self.get_logger().error(self.failure)
            self.done = True
            self.exit_status = 1
            self.context.try_shutdown()
            return False
        self.dropped_times += 1
        self.get_logger().warning(f'time {now_s:.3f} s is before the last one ({last:.3f} s): '
                                  f'dropped ({self.dropped_times} so far)',
                                  throttle_duration_sec=5.0)
        return False

    def _switch_controller(self, on: bool, wait_s: float = 0.0) -> None:
        if self._controller_on == on or self._pending is not None:
            return
        if not self._enable.service_is_ready() and not (
                wait_s > 0.0 and self._enable.wait_for_service(timeout_sec=wait_s)):
            self.get_logger().warn(f'controller switch {self._enable.srv_name} not available '
                                   'yet', throttle_duration_sec=5.0)
            self._release_deferred()
            return
        request = SetBool.Request(data=on)
        self._pending = self._enable.call_async(request)
        self._pending.add_done_callback(lambda future: self._switched(on, future))

    def _release_deferred(self) -> None:
        msg, self._deferred = self._deferred, None
        if msg is not None and self._publisher is not None:
            self._publisher.publish(msg)

    def _switched(self, on: bool, future) -> None:
        self._pending = None
        response = future.result()
        if response is not None and response.success:
            self._controller_on = on
            self.get_logger().info(f'controller switched {"ON" if on else "OFF"}')
        else:
            reason = response.message if response is not None else 'no response'
            self.get_logger().error(f'controller switch refused: {reason}')
            self._hold_for_switch = False  # retried on later steps, without holding them
        self._release_deferred()


def main(args: list[str] | None = None) -> None:
    """Run the maneuver node; exit 1 when it refused to run or stopped before its end."""
    sys.exit(run_node(ManeuverNode, args, 'maneuver'))
