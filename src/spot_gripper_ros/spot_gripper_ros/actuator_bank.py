"""The ``actuator_bank`` node: the MX-28 servos that wind the gripper's cables.

A lifecycle node (``rclpy.lifecycle.LifecycleNode``; drive it with the ``lifecycle_msgs``
services ``~/change_state`` and ``~/get_state``, or ``ros2 lifecycle set``):

- configure: open ``port``, ping every servo, check the model number and firmware, apply the
  settings (return delay, operating mode, limits, profile; EEPROM only with torque off), and
  leave every servo with torque off;
- activate: the preflight (:mod:`spot_gripper_ros.bank_preflight`: a failed check refuses,
  unless ``preflight.override``), then goals at the present positions, torque on;
- deactivate: torque off;
- cleanup / shutdown / Ctrl-C / SIGTERM: torque off and close the port (``destroy_node``).

Only an active bank ever turns torque on. A deactivate that cannot reach the bus is still a
deactivate: the torque the servos kept goes off when the port returns (a cleanup is refused
until then); a failed activation leaves nothing wanted either. A transition the current
state does not have is answered ``success: false`` (:mod:`spot_gripper_ros.lifecycle`).

``autostart`` (default false: the servos stay limp until something activates the node)
configures and activates at start, retrying every ``reconnect_period`` s while the port or
the servos are missing or the preflight refuses (a port lost on the way is reopened first).

Topics:

- subscribes ``actuator_bank/command`` (``sensor_msgs/JointState``: the CSTM inputs as
  joint-equivalent rad, by name; best effort): one sync write of all goals per message; an
  unknown name or a non-finite position is counted and ignored. Commands drive the servos
  only while one publisher is matched: a second commander is an ERROR on ``/diagnostics``,
  the goals are set to the measured positions and commands refused until one remains;
- publishes ``actuator_bank/state`` (``sensor_msgs/JointState``) while active, from the
  cycle's read, at most ``state_rate`` per second (0 = every cycle): position (rad) and
  velocity (rad/s) joint-equivalent, effort = load fraction; NaN for a servo that did not
  answer;
- subscribes ``joint_states`` (the preflight's measured angles, with ``preflight.markers``);
- publishes ``/diagnostics`` every ``diagnostics_period`` s: per servo the temperature,
  voltage, hardware-error bits, torque, timeouts, CRC errors, faults and recoveries; for the
  bank the port, connection, lifecycle state and the command watchdog.

Safety: the command watchdog (always on) fires after ``command_timeout`` s without a command
(armed by the first command after activation): ``watchdog_action`` ``hold`` holds the present
position, ``torque_off`` turns torque off until the next command. The bank never jumps: after
every stop each goal starts at the present position and moves at most ``catch_up_rate``
towards the commands (:mod:`spot_gripper.dynamixel.bank`). A stall is a cycle more than
:data:`STALL_CYCLES` periods late on the steady clock: counted (``cycle_stalls``), logged, the
goals set to the present positions. A servo hardware error is recovered per ``recovery.*``
(:mod:`spot_gripper.dynamixel.supervisor`), then given up: torque off, ERROR on
``/diagnostics``, until an operator re-arms it (deactivate/activate, or its reset service),
through reconnects and watchdog resumptions. A lost port is reopened every
``reconnect_period`` s.

Services: ``~/<joint>/reset`` (``std_srvs/srv/Trigger``, one per joint): operator reset of
a servo given up (rebooted first if it has a latched hardware error; torque on if active);
``success: false`` with the reason, changing nothing, for a servo not given up, one still
faulted (temperature, supply, an error that comes back with torque on: the answer says what
to wait for), one silent, a lost port. ``~/preflight`` (``std_srvs/srv/Trigger``): the
preflight's checklist with its figures, without activating. The cycle runs on a steady clock
(also under ``use_sim_time``); the bus is used from the executor's thread only.

Parameters (``config/actuator_bank.yaml``): every key, default, range and meaning is in
:data:`spot_gripper.dynamixel.bank_config.BANK_SCHEMA` (``--help``, ``ros2 param describe``);
``command_timeout``, ``watchdog_action`` and ``catch_up_rate`` change at run time, the rest are
read-only. A bad key or value fails at start-up naming it; a refused set gives the reason.
Whether the bank is active is read from its lifecycle state, not kept in a flag.
"""

from collections.abc import Iterator
import contextlib
import functools
import math
import sys
from typing import Any

from diagnostic_msgs.msg import DiagnosticStatus
from lifecycle_msgs.msg import State
from rclpy.clock import Clock, ClockType
from rclpy.lifecycle import LifecycleNode, LifecycleState, TransitionCallbackReturn
import rclpy.logging
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from spot_gripper.commissioning.preflight import PreflightSettings
from spot_gripper.dynamixel.bank import ActuatorBank, BankConfig, BankError, PortLost
from spot_gripper.dynamixel.bank_config import BANK_SCHEMA, validate_bank
from spot_gripper.dynamixel.watchdog import CommandWatchdog
from spot_gripper.stepping import RateGate
from spot_gripper_ros import endpoints
from spot_gripper_ros.bank_diagnostics import BankCounters, bank_status, log_events, servo_status
from spot_gripper_ros.bank_preflight import BankPreflight
from spot_gripper_ros.clock_guard import ClockGuard
from spot_gripper_ros.diagnostics import DiagnosticsTimer
from spot_gripper_ros.lifecycle import logged_transition, refuse_invalid_transitions
from spot_gripper_ros.messages import joint_positions, joint_state
from spot_gripper_ros.node_main import run_node
from spot_gripper_ros.parameters import DeclaredParameters
from spot_gripper_ros.suite_description import (
    COMMAND_TOPIC,
    SERVO_RESET_SERVICE,
    SERVO_STATE_TOPIC,
)

NODE_NAME = 'actuator_bank'
# A cycle this many periods after the last one is a stall (the process stopped, the host
# starved): the goals are set to the present positions.
STALL_CYCLES = 10


class ActuatorBankNode(LifecycleNode):
    """Lifecycle node owning the MX-28 bus.

    Keyword arguments go to :class:`rclpy.lifecycle.LifecycleNode` (``context``,
    ``parameter_overrides``), so tests can build it in a private context.
    """

    SCHEMA = BANK_SCHEMA

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **kwargs)
        self._clock_guard = ClockGuard(self)
        refuse_invalid_transitions(self)
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        parameters = DeclaredParameters(self, BANK_SCHEMA, validate=validate_bank,
                                        apply=self._apply_parameters)
        self.config = BankConfig.from_values(parameters.values)
        self.bank: ActuatorBank | None = None
        self.watchdog = CommandWatchdog(self.config.command_timeout_s)
        self._watchdog_action = self.config.watchdog_action
        self._catch_up_rate = self.config.catch_up_rate_rad_s
        self._watchdog_torque_off = False
        self.counters = BankCounters()
        self._second_commander = False
        self._last_attempt = -math.inf
        self._last_configure_error = ''
        self._autostart = parameters['autostart']
        self._autostart_pending = self._autostart  # until the first activation or cleanup

        self._state = endpoints.lifecycle_publisher(self, NODE_NAME, SERVO_STATE_TOPIC, JointState)
        self._state_gate = RateGate(parameters['state_rate'])
        self._command_subscription = endpoints.subscription(
            self, NODE_NAME, COMMAND_TOPIC, JointState, self._on_command)
        for joint in self.config.joints:
            endpoints.service(self, NODE_NAME, SERVO_RESET_SERVICE, Trigger,
                              functools.partial(self._on_reset, joint.name), joint=joint.name)
        self.preflight = BankPreflight(self, PreflightSettings.from_values(parameters.values),
                                       self._now, lambda: self.bank, self.command_publishers)
        self._reconnect_period = parameters['reconnect_period']
        self._stall_after_s = STALL_CYCLES / parameters['update_rate']
        self._last_cycle = math.nan
        self.create_timer(1.0 / parameters['update_rate'], self._cycle, clock=self._steady)
        self._diagnostics = DiagnosticsTimer(self, parameters['diagnostics_period'],
                                             self._diagnostic_statuses, clock=self._steady)
        joints = ', '.join(f'{j.name}: id {j.servo_id}' for j in self.config.joints)
        self.get_logger().info(
            f'MX-28 bank on {self.config.port} at {self.config.baud_rate} baud, Protocol '
            f'{self.config.protocol_version} ({joints}); '
            + ('autostart: configuring now' if self._autostart
               else 'unconfigured: configure and activate through the lifecycle services'))

    # --- parameters ---------------------------------------------------------------------

    def _apply_parameters(self, changed: set[str], values: dict[str, Any]) -> None:
        """Apply an accepted run-time set of the keys that are not read-only."""
        if 'command_timeout' in changed:
            self.watchdog.timeout_s = values['command_timeout']
        if 'watchdog_action' in changed:
            self._watchdog_action = values['watchdog_action']
        if 'catch_up_rate' in changed:
            self._catch_up_rate = values['catch_up_rate']
            if self.bank is not None:
                self.bank.catch_up_rate_rad_s = self._catch_up_rate

    # --- lifecycle ----------------------------------------------------------------------

    @property
    def active(self) -> bool:
        """True in the state ``active`` (not in transitions), as rclpy's own services read it."""
        return self._state_machine.current_state[0] == State.PRIMARY_STATE_ACTIVE

    def _now(self) -> float:
        return self._steady.now().nanoseconds * 1e-9

    @logged_transition('configure')
    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Open the port, check every servo and apply the settings."""
        bank = ActuatorBank(self.config)
        bank.catch_up_rate_rad_s = self._catch_up_rate
        try:
            bank.open()
            lines = bank.configure()
        except BankError as error:
            self._log_events(bank)
            bank.close()
            message = f'cannot configure the bank on {self.config.port}: {error}'
            if message != self._last_configure_error or not self._autostart:
                self.get_logger().error(message)
            self._last_configure_error = message
            return TransitionCallbackReturn.FAILURE
        self._log_events(bank)
        for line in lines:
            self.get_logger().info(line)
        self.bank = bank
        self._last_configure_error = ''
        return super().on_configure(state)

    @logged_transition('activate')
    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Seed the goals at the present positions, torque on, accept commands."""
        if self.bank is None:  # activation only follows a successful configure
            self.get_logger().error('cannot activate: the bank is not configured')
            return TransitionCallbackReturn.FAILURE
        if not self.preflight.allows_activation():
            return TransitionCallbackReturn.FAILURE  # nothing written, torque stays off
        try:
            left_off = self.bank.enable_torque(True, self._now())
        except BankError as error:  # nothing is wanted now: torque off where it went on
            self.get_logger().error(f'cannot activate: {error}; torque off')
            self._torque_off_quietly()
            self._log_events(self.bank)
            return TransitionCallbackReturn.FAILURE
        self._log_events(self.bank)
        if left_off:
            self.get_logger().error(f'still faulted, torque left off: {", ".join(left_off)}')
        self.watchdog.reset()
        self._watchdog_torque_off = False
        self._autostart_pending = False
        self.get_logger().info('active: torque on, accepting commands on ' + COMMAND_TOPIC)
        return super().on_activate(state)

    @logged_transition('deactivate')
    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Stop accepting commands (the state is no longer active) and turn torque off."""
        self.watchdog.reset()
        if self._torque_off_quietly():
            self.get_logger().info('inactive: torque off')
        else:
            self.get_logger().warning('inactive: torque off once the port is back')
        return super().on_deactivate(state)

    @logged_transition('cleanup')
    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Torque off and close the port; refused while a torque off waits for the port."""
        if self.bank is not None and self.bank.torque_off_pending and not self.bank.connected:
            self.get_logger().error('cleanup refused: the port went before torque off reached '
                                    'the servos; inactive, it goes off when the port returns')
            return TransitionCallbackReturn.FAILURE
        self._autostart_pending = False
        self._release()
        return super().on_cleanup(state)

    @logged_transition('shutdown')
    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Torque off and close the port."""
        self._autostart_pending = False
        self._release()
        return super().on_shutdown(state)

    def on_error(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Leave the hardware safe after a failed transition; back to unconfigured."""
        self.get_logger().error('a transition failed: torque off, port closed')
        self._release()
        return TransitionCallbackReturn.SUCCESS

    def _torque_off_quietly(self) -> bool:
        """Want no torque from here on, and turn it off; return False if the port is gone."""
        if self.bank is None:
            return True
        reached = True
        try:
            unconfirmed = self.bank.enable_torque(False)
        except PortLost:
            reached = False
            self.get_logger().error(f'torque off: the port {self.config.port} is lost; '
                                    f'torque goes off when it returns')
        except BankError as error:
            self.get_logger().error(f'torque off failed: {error}')
        else:
            if unconfirmed:
                self.get_logger().error(f'torque off not confirmed by {unconfirmed}')
        self._log_events(self.bank)
        return reached

    def _release(self) -> None:
        if self.bank is not None:
            self.bank.close()
            self._log_events(self.bank)
            self.bank = None

    def _safe_logger(self):
        """Return the node's logger, or a plain one once the context is shut down."""
        if self.context.ok():
            return self.get_logger()
        # after Ctrl-C the node's logger would also try (and fail) to publish on /rosout
        return rclpy.logging.get_logger(f'{NODE_NAME}.shutdown')

    def destroy_node(self) -> None:
        """Leave the servos with torque off and close the port, then destroy the node."""
        if self.bank is not None:
            self._safe_logger().info('shutting down: torque off, closing the port')
        self._release()
        super().destroy_node()

    # --- the cycle ----------------------------------------------------------------------

    def _cycle(self) -> None:
        now = self._now()
        stalled_s = now - self._last_cycle  # NaN at the first cycle
        self._last_cycle = now
        retry_due = now - self._last_attempt >= self._reconnect_period
        port_back = self.bank is None or self.bank.connected  # else: reconnect first, below
        if self._autostart_pending and retry_due and port_back and not self.active:
            self._last_attempt = now
            with self._unless_shutting_down():
                self._autostart_once()
            now = self._last_cycle = self._now()  # a configure takes its time: not a stall
        if self.bank is None:
            return
        bank = self.bank
        if not bank.connected:
            if now - self._last_attempt >= self._reconnect_period:
                self._last_attempt = now
                try:
                    bank.reconnect(active=self.active)
                except BankError as error:
                    self.get_logger().warning(f'bus still missing: {error}',
                                              throttle_duration_sec=10.0)
                self._log_events(bank)
                self._last_cycle = self._now()
            return
        try:
            reading = bank.read_state(now)
            if stalled_s > self._stall_after_s:
                self._on_stall(stalled_s)
            if self.active:
                if self._state_gate.due(round(now * 1e9)):
                    self._publish(self._state, joint_state(
                        reading.names, reading.positions, reading.velocities, reading.efforts,
                        stamp=self.get_clock().now().to_msg()))
                self._second_commander_seen()
                if self.watchdog.poll(now):
                    self._on_watchdog()
        except PortLost:
            self._last_attempt = now
        except BankError as error:
            self.counters.bus_errors += 1
            self.get_logger().warning(f'bus cycle failed: {error}', throttle_duration_sec=5.0)
        self._log_events(bank)

    def _on_stall(self, stalled_s: float) -> None:
        """Count a late cycle (the process stopped, the host starved); hold where servos are."""
        self.counters.cycle_stalls += 1
        if self.active and self.bank is not None:
            self.bank.hold()
            self.get_logger().warning(f'the cycle stalled for {stalled_s:.2f} s: goals set to '
                                      f'the present positions', throttle_duration_sec=1.0)

    def _autostart_once(self) -> None:
        if self.bank is None and self.trigger_configure() != TransitionCallbackReturn.SUCCESS:
            return
        self.trigger_activate()

    def command_publishers(self) -> int:
        """Return how many publishers are matched on ``actuator_bank/command``."""
        return self._command_subscription.get_publisher_count()

    def _second_commander_seen(self) -> bool:
        """Return whether more than one commander is matched; hold when one appears.

        Two controllers (or a mock suite on the lab network) would fight over the servos: on
        the first sight of a second one every goal is set to the measured position (a stop),
        and commands are refused until only one remains.
        """
        count = self.command_publishers()
        if count > 1 and not self._second_commander:
            self._second_commander = True
            self.get_logger().error(f'{count} publishers on {COMMAND_TOPIC}: holding position '
                                    f'until only one remains')
            if self.active and self.bank is not None:
                self.bank.hold()
        elif count <= 1 and self._second_commander:
            self._second_commander = False
            self.get_logger().info(f'{count} publisher on {COMMAND_TOPIC} again: accepting '
                                   f'commands')
        return self._second_commander

    def _on_watchdog(self) -> None:
        timeout = self.watchdog.timeout_s
        if self._watchdog_action == 'torque_off':
            self.get_logger().warning(f'no command for {timeout:.3g} s: torque off until the '
                                      f'next command')
            self._torque_off_quietly()
            self._watchdog_torque_off = True
        else:
            self.get_logger().warning(f'no command for {timeout:.3g} s: holding position')
            if self.bank is not None:
                self.bank.hold()

    def _on_command(self, msg: JointState) -> None:
        if not self.active or self.bank is None:
            self.counters.commands_while_inactive += 1
            self.get_logger().warning('command ignored: the bank is not active',
                                      throttle_duration_sec=5.0)
            return
        now = self._now()
        try:
            if self._second_commander_seen():
                self.counters.commands_refused += 1
                self.get_logger().error(
                    f'command refused: {self.command_publishers()} publishers on '
                    f'{COMMAND_TOPIC}; holding position until only one remains',
                    throttle_duration_sec=5.0)
                return
            if self._watchdog_torque_off:
                left_off = self.bank.resume_torque()
                self._watchdog_torque_off = False
                self.get_logger().info('commands again: torque on' + (
                    f' (left off: {", ".join(left_off)})' if left_off else ''))
            if self.watchdog.feed(now):
                self.get_logger().info('commands again: watchdog cleared')
            result = self.bank.command(joint_positions(msg), now)
        except PortLost:
            return
        except BankError as error:
            self.counters.bus_errors += 1
            self.get_logger().warning(f'command failed: {error}', throttle_duration_sec=5.0)
            return
        finally:
            self._log_events(self.bank)
        self.counters.commands += 1
        if result.unknown:
            self.counters.unknown_names += len(result.unknown)
            self.get_logger().warning(f'command names not in this bank ignored: '
                                      f'{list(result.unknown)}', throttle_duration_sec=5.0)
        if result.invalid:
            self.counters.invalid_positions += len(result.invalid)
            self.get_logger().warning(f'non-finite command ignored for {list(result.invalid)}',
                                      throttle_duration_sec=5.0)

    def _on_reset(self, joint: str, request: Trigger.Request,
                  response: Trigger.Response) -> Trigger.Response:
        """Operator reset of a servo given up: a fresh budget, torque on if active; or why not."""
        if self.bank is None or not self.bank.connected:
            response.success = False
            response.message = f'{joint}: the bank is not configured or its port is lost'
            return response
        try:
            done = self.bank.reset_servo(joint, self._now())
        except BankError as error:
            response.success = False
            response.message = str(error)
        else:
            response.success = True
            response.message = f'{joint}: {done}'
            self.get_logger().info(f'operator reset: {response.message}')
        finally:
            self._log_events(self.bank)
        return response

    @contextlib.contextmanager
    def _unless_shutting_down(self) -> Iterator[None]:
        """Swallow the errors of ROS calls that Ctrl-C/SIGTERM made fail mid-callback."""
        try:
            yield
        except Exception:
            if self.context.ok():  # a real failure, not the shutdown race
                raise

    def _publish(self, publisher: Any, msg: Any) -> None:
        """Publish, unless Ctrl-C has just shut the context down under this callback."""
        if self.context.ok():
            with self._unless_shutting_down():
                publisher.publish(msg)

    def _log_events(self, bank: ActuatorBank | None) -> None:
        if bank is not None:
            log_events(self._safe_logger(), bank.drain_events())

    # --- diagnostics --------------------------------------------------------------------

    def _diagnostic_statuses(self) -> list[DiagnosticStatus]:
        bank = self.bank
        lifecycle = 'active' if self.active else ('inactive' if bank else 'unconfigured')
        statuses = [bank_status(
            NODE_NAME, self.config, bank, lifecycle=lifecycle, autostart=self._autostart,
            configure_error=self._last_configure_error, publishers=self.command_publishers(),
            watchdog=self.watchdog, watchdog_action=self._watchdog_action,
            counters=self.counters)]
        if bank is not None:
            node = self.get_fully_qualified_name()
            statuses.extend(servo_status(NODE_NAME, self.config, servo,
                                         f'{node}/{servo.joint}/reset')
                            for servo in bank.servos)
        return statuses + [self.preflight.status(NODE_NAME)]


def main(args: list[str] | None = None) -> None:
    """Run the actuator bank node."""
    sys.exit(run_node(ActuatorBankNode, args, NODE_NAME))


if __name__ == '__main__':
    main()
