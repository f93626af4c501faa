"""The ``actuator_bank`` node: the MX-28 servos that wind the gripper's cables.

A lifecycle node (``rclpy.lifecycle.LifecycleNode``; drive it with the ``lifecycle_msgs``
services ``~/change_state`` and ``~/get_state``, or ``ros2 lifecycle set``):

- configure: open ``port``, ping every servo, check the model number and firmware, apply the
  settings (return delay, operating mode, limits, profile; EEPROM only with torque off);
- activate: seed every goal at the present position, torque on, accept commands;
- deactivate: torque off;
- cleanup / shutdown / Ctrl-C / SIGTERM: torque off and close the port (``destroy_node``).

``autostart`` (default false: the servos stay limp until something activates the node, the
lifecycle convention for hardware) configures and activates at start, and keeps retrying
every ``reconnect_period`` s while the port or the servos are missing; launchers set it true.

Topics:

- subscribes ``actuator_bank/command`` (``sensor_msgs/JointState``; positions are the CSTM
  inputs as joint-equivalent rad, by name; best effort, so it matches any publisher); each
  message becomes one sync write of all goals; a name that is not a configured joint or a
  non-finite position is counted and ignored. Commands drive the servos only while exactly
  one publisher is matched on the topic: a second commander (another controller, a mock
  suite on the lab network) is an ERROR on ``/diagnostics``, every goal is set to the
  measured position, and commands (from either) are refused until only one remains;
- publishes ``actuator_bank/state`` (``sensor_msgs/JointState``) while active, from the
  cycle's read, at most ``state_rate`` per second (default 50 Hz, the paper's frame rate;
  0 = every cycle; the state is read every cycle whatever the rate): servo position in
  joint-equivalent rad, velocity in joint-equivalent rad/s, effort = load as a fraction of the
  maximum; NaN for a servo that did not answer that cycle;
- publishes ``/diagnostics`` every ``diagnostics_period`` s: per servo the temperature,
  voltage, hardware-error bits, torque, timeouts, CRC errors, faults and recoveries; for the
  bank the port, connection, lifecycle state and the command watchdog.

Safety: the command watchdog fires after ``command_timeout`` s without a command (armed by
the first command after activation) and then holds the present position (``watchdog_action``
``hold``) or turns torque off (``torque_off``; the next command turns it back on). A servo
hardware error is recovered per ``recovery.*`` (see :mod:`spot_gripper.dynamixel.supervisor`);
once the recoveries are used the servo is given up: torque off, ERROR on ``/diagnostics``,
and it stays so (through reconnects and command-watchdog resumptions) until an operator
re-arms it, with a fresh recovery budget: a deactivate/activate cycle (every servo), or the
servo's reset service (below). A port that vanishes is reopened every ``reconnect_period`` s
without restarting the node.

Services: ``~/<joint>/reset`` (``std_srvs/srv/Trigger``, one per joint, e.g.
``/actuator_bank/left_proximal/reset``): operator reset of a servo given up (rebooted first if
it has a latched hardware error; torque on if the bank is active). It answers
``success: false`` with the reason for a servo that is not given up. A Trigger per servo,
because the installed interface packages have no service that takes a servo's name.
The cycle runs on a steady clock (hardware time, also under ``use_sim_time``); the bus is
used from the executor's thread only.

Parameters (``config/actuator_bank.yaml`` is the robot's file): every key, its default, range
and meaning is in :data:`spot_gripper.dynamixel.bank_config.BANK_SCHEMA` (``--help`` lists
them, ``ros2 param describe`` explains one); ``command_timeout`` and ``watchdog_action`` change
at run time, the rest are read-only. An unknown key or a bad value fails at start-up naming it;
a refused run-time set answers with the reason. Whether the bank is active is read from its
lifecycle state, not kept in a flag of its own.
"""

from collections.abc import Callable, Iterator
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
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from spot_gripper.dynamixel.bank import ActuatorBank, BankConfig, BankError, PortLost
from spot_gripper.dynamixel.bank_config import BANK_SCHEMA, validate_bank
from spot_gripper.dynamixel.watchdog import CommandWatchdog
from spot_gripper.stepping import RateGate
from spot_gripper_ros.bank_diagnostics import bank_status, servo_status
from spot_gripper_ros.diagnostics import DiagnosticsTimer
from spot_gripper_ros.messages import joint_positions, joint_state
from spot_gripper_ros.node_main import run_node
from spot_gripper_ros.parameters import DeclaredParameters
from spot_gripper_ros.suite_description import COMMAND_TOPIC, SERVO_STATE_TOPIC

NODE_NAME = 'actuator_bank'


def _logged(name: str) -> Callable:
    """Log an unexpected exception of a lifecycle callback (rclpy only maps it to ERROR)."""
    def wrap(method: Callable) -> Callable:
        @functools.wraps(method)
        def run(self: 'ActuatorBankNode', state: LifecycleState) -> TransitionCallbackReturn:
            try:
                return method(self, state)
            except Exception as error:
                self.get_logger().error(f'{name} failed unexpectedly: {error!r}')
                raise
        return run
    return wrap


class ActuatorBankNode(LifecycleNode):
    """Lifecycle node owning the MX-28 bus.

    Keyword arguments go to :class:`rclpy.lifecycle.LifecycleNode` (``context``,
    ``parameter_overrides``), so tests can build it in a private context.
    """

    SCHEMA = BANK_SCHEMA

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **kwargs)
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        parameters = DeclaredParameters(self, BANK_SCHEMA, validate=validate_bank,
                                        apply=self._apply_parameters)
        self.config = BankConfig.from_values(parameters.values)
        self.bank: ActuatorBank | None = None
        self.watchdog = CommandWatchdog(self.config.command_timeout_s)
        self._watchdog_action = self.config.watchdog_action
        self._watchdog_torque_off = False
        self.commands = 0
        self.dropped_inactive = 0
        self.unknown_names = 0
        self.invalid_positions = 0
        self.bus_errors = 0
        self.commands_refused = 0  # while more than one publisher is matched
        self._second_commander = False
        self._last_attempt = -math.inf
        self._last_configure_error = ''
        self._autostart = parameters['autostart']
        self._autostart_pending = self._autostart  # until the first activation or cleanup

        self._state = self.create_lifecycle_publisher(JointState, SERVO_STATE_TOPIC, 10)
        self._state_gate = RateGate(parameters['state_rate'])
        self._command_subscription = self.create_subscription(
            JointState, COMMAND_TOPIC, self._on_command, qos_profile_sensor_data)
        for joint in self.config.joints:
            self.create_service(Trigger, f'~/{joint.name}/reset',
                                functools.partial(self._on_reset, joint.name))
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

    def _value(self, name: str) -> Any:
        return self.get_parameter(name).value

    def _apply_parameters(self, changed: set[str], values: dict[str, Any]) -> None:
        """Apply an accepted run-time set of ``command_timeout`` / ``watchdog_action``."""
        if 'command_timeout' in changed:
            self.watchdog.timeout_s = values['command_timeout']
        if 'watchdog_action' in changed:
            self._watchdog_action = values['watchdog_action']

    # --- lifecycle ----------------------------------------------------------------------

    @property
    def active(self) -> bool:
        """True in the lifecycle state ``active``, read from the node's state machine.

        False during every transition (activating, deactivating, cleaning up, shutting
        down, error processing): commands are accepted only once activation has succeeded
        and are refused from the start of a deactivation. rclpy's ``LifecycleNode`` has no
        public accessor of its state; ``_state_machine`` is what its own services read.
        """
        return self._state_machine.current_state[0] == State.PRIMARY_STATE_ACTIVE

    def _now(self) -> float:
        return self._steady.now().nanoseconds * 1e-9

    @_logged('configure')
    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Open the port, check every servo and apply the settings."""
        bank = ActuatorBank(self.config)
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

    @_logged('activate')
    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Seed the goals at the present positions, torque on, accept commands."""
        if self.bank is None:  # activation only follows a successful configure
            self.get_logger().error('cannot activate: the bank is not configured')
            return TransitionCallbackReturn.FAILURE
        try:
            self.bank.enable_torque(True, self._now())
        except BankError as error:
            self.get_logger().error(f'cannot activate: {error}; torque off')
            self._torque_off_quietly()
            self._log_events(self.bank)
            return TransitionCallbackReturn.FAILURE
        self._log_events(self.bank)
        self.watchdog.reset()
        self._watchdog_torque_off = False
        self._autostart_pending = False
        self.get_logger().info('active: torque on, accepting commands on ' + COMMAND_TOPIC)
        return super().on_activate(state)

    @_logged('deactivate')
    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Stop accepting commands (the state is no longer active) and turn torque off."""
        self.watchdog.reset()
        self._torque_off_quietly()
        self.get_logger().info('inactive: torque off')
        return super().on_deactivate(state)

    @_logged('cleanup')
    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Torque off and close the port."""
        self._autostart_pending = False
        self._release()
        return super().on_cleanup(state)

    @_logged('shutdown')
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

    def _torque_off_quietly(self) -> None:
        if self.bank is None or not self.bank.connected:
            return
        try:
            unconfirmed = self.bank.enable_torque(False)
        except BankError as error:
            self.get_logger().error(f'torque off failed: {error}')
        else:
            if unconfirmed:
                self.get_logger().error(f'torque off not confirmed by {unconfirmed}')
        self._log_events(self.bank)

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
        retry_due = now - self._last_attempt >= self._value('reconnect_period')
        if self._autostart_pending and retry_due and not self.active:
            self._last_attempt = now
            with self._unless_shutting_down():
                self._autostart_once()
        if self.bank is None:
            return
        bank = self.bank
        if not bank.connected:
            if now - self._last_attempt >= self._value('reconnect_period'):
                self._last_attempt = now
                try:
                    bank.reconnect()
                except BankError as error:
                    self.get_logger().warning(f'bus still missing: {error}',
                                              throttle_duration_sec=10.0)
                self._log_events(bank)
            return
        try:
            reading = bank.read_state(now)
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
            self.bus_errors += 1
            self.get_logger().warning(f'bus cycle failed: {error}', throttle_duration_sec=5.0)
        self._log_events(bank)

    def _autostart_once(self) -> None:
        if self.bank is None and self.trigger_configure() != TransitionCallbackReturn.SUCCESS:
            return
        self.trigger_activate()

    def command_publishers(self) -> int:
        """Return how many publishers are matched on ``actuator_bank/command``."""
        return self._command_subscription.get_publisher_count()

    def _second_commander_seen(self) -> bool:
        """Return whether more than one commander is matched; hold when one appears.

        The bank drives the servos only while exactly one publisher is matched: two
        controllers (or a mock suite on the lab network) would fight over the servos. On the
        first sight of a second one every goal is set to the measured position, and commands
        are refused until only one remains.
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
            self.dropped_inactive += 1
            self.get_logger().warning('command ignored: the bank is not active',
                                      throttle_duration_sec=5.0)
            return
        now = self._now()
        try:
            if self._second_commander_seen():
                self.commands_refused += 1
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
            result = self.bank.command(joint_positions(msg))
        except PortLost:
            return
        except BankError as error:
            self.bus_errors += 1
            self.get_logger().warning(f'command failed: {error}', throttle_duration_sec=5.0)
            return
        finally:
            self._log_events(self.bank)
        self.commands += 1
        if result.unknown:
            self.unknown_names += len(result.unknown)
            self.get_logger().warning(f'command names not in this bank ignored: '
                                      f'{list(result.unknown)}', throttle_duration_sec=5.0)
        if result.invalid:
            self.invalid_positions += len(result.invalid)
            self.get_logger().warning(f'non-finite command ignored for {list(result.invalid)}',
                                      throttle_duration_sec=5.0)

    def _on_reset(self, joint: str, request: Trigger.Request,
                  response: Trigger.Response) -> Trigger.Response:
        """Operator reset of a servo given up: a fresh recovery budget, torque on if active."""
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
        if bank is None:
            return
        logger = self._safe_logger()
        # rclpy ties a severity to each call site: one call per level
        for event in bank.drain_events():
            if event.level == 'error':
                logger.error(event.message)
            elif event.level == 'warn':
                logger.warning(event.message)
            else:
                logger.info(event.message)

    # --- diagnostics --------------------------------------------------------------------

    def _diagnostic_statuses(self) -> list[DiagnosticStatus]:
        bank = self.bank
        lifecycle = 'active' if self.active else ('inactive' if bank else 'unconfigured')
        counters = {'commands': self.commands, 'commands_while_inactive': self.dropped_inactive,
                    'unknown_names': self.unknown_names,
                    'invalid_positions': self.invalid_positions, 'bus_errors': self.bus_errors,
                    'commands_refused': self.commands_refused}
        statuses = [bank_status(
            NODE_NAME, self.config, bank, lifecycle=lifecycle, autostart=self._autostart,
            configure_error=self._last_configure_error, publishers=self.command_publishers(),
            watchdog=self.watchdog, watchdog_action=self._watchdog_action, counters=counters)]
        if bank is not None:
            node = self.get_fully_qualified_name()
            statuses.extend(servo_status(NODE_NAME, self.config, servo,
                                         f'{node}/{servo.joint}/reset')
                            for servo in bank.servos)
        return statuses


def main(args: list[str] | None = None) -> None:
    """Run the actuator bank node."""
    sys.exit(run_node(ActuatorBankNode, args, NODE_NAME))


if __name__ == '__main__':
    main()
