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

Parameters (``config/actuator_bank.yaml`` is the robot's file): ``port``, ``baud_rate``,
``protocol_version``, ``joints``, per joint ``<joint>.id``, ``.ratio``, ``.zero``, ``.min``,
``.max``; ``operating_mode``, ``return_delay_us``, ``profile_velocity``,
``profile_acceleration``, ``bus_watchdog``, ``latency_timer_ms``, ``shutdown_on_overload``,
``recovery.action``, ``recovery.max_attempts``, ``recovery.reset_after``,
``recovery.boot_timeout`` (all read-only); ``command_timeout`` and ``watchdog_action``
(change at run time); ``update_rate``, ``state_rate``, ``diagnostics_period``, ``autostart``,
``reconnect_period`` (read-only). An unknown key or a bad value fails at start-up naming it.
"""

from collections.abc import Callable, Iterator
import contextlib
import functools
import math
import sys
from typing import Any

from diagnostic_msgs.msg import DiagnosticStatus
from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    ParameterType,
    SetParametersResult,
)
from rclpy.clock import Clock, ClockType
from rclpy.exceptions import ParameterException, ParameterUninitializedException
from rclpy.lifecycle import LifecycleNode, LifecycleState, TransitionCallbackReturn
import rclpy.logging
from rclpy.parameter import Parameter
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from spot_gripper.config import ConfigError
from spot_gripper.dynamixel import control_table as ct
from spot_gripper.dynamixel.bank import (
    GIVEN_UP,
    RECOVERING,
    ActuatorBank,
    BankConfig,
    BankError,
    PortLost,
)
from spot_gripper.dynamixel.watchdog import WATCHDOG_ACTIONS, CommandWatchdog
from spot_gripper.stepping import RateGate
from spot_gripper_ros.diagnostics import DiagnosticsTimer, diagnostic_status
from spot_gripper_ros.messages import joint_positions, joint_state
from spot_gripper_ros.node_main import run_node
from spot_gripper_ros.parameters import accept_integers_for_floats, start_up_values
from spot_gripper_ros.suite_description import COMMAND_TOPIC, SERVO_STATE_TOPIC

NODE_NAME = 'actuator_bank'

# The node's own parameters: name -> (kind, default, description, (min, max) or None)
NODE_PARAMETERS: dict[str, tuple[type, Any, str, tuple[float, float] | None]] = {
    'update_rate': (float, 100.0, 'state read / watchdog cycle rate, Hz', (1.0, 1000.0)),
    'state_rate': (float, 50.0, f'most {SERVO_STATE_TOPIC} messages per second, Hz (0 = every '
                   'cycle)', (0.0, 1000.0)),
    'diagnostics_period': (float, 1.0, 'period of /diagnostics, s', (0.01, 60.0)),
    'autostart': (bool, False, 'configure and activate at start (retrying while the bus is '
                  'missing); false keeps the servos limp until activated', None),
    'reconnect_period': (float, 1.0, 'retry period for a missing port or servos, s',
                         (0.05, 60.0)),
}
DYNAMIC = ('command_timeout', 'watchdog_action')
# Diagnostics warn 10 degC below the servos' factory Temperature Limit (80 degC) and outside
# their factory voltage limits (9.5 ... 16.0 V).
TEMPERATURE_WARN_C = 70.0
# The Bus Watchdog must span this many cycles of update_rate, or it trips between them.
BUS_WATCHDOG_MIN_CYCLES = 3
VOLTAGE_OK_V = (9.5, 16.0)

_DESCRIPTIONS = {
    'port': 'serial device of the servo bus (e.g. /dev/ttyUSB0 or a udev symlink)',
    'baud_rate': 'bus baud rate, bps (the servos must already use it)',
    'protocol_version': '2.0 (MX(2.0) firmware, model 30) or 1.0 (legacy firmware, model 29)',
    'joints': 'joints driven by this bank, one servo each',
    'operating_mode': 'position (0..4095 ticks) or extended_position (2.0 only, multi-turn)',
    'return_delay_us': 'servo Return Delay Time, us (even, 0..508)',
    'profile_velocity': 'servo speed limit, servo rad/s (0 = none)',
    'profile_acceleration': 'servo acceleration limit, servo rad/s^2 (0 = none; 2.0 only)',
    'bus_watchdog': 'servo Bus Watchdog, s (20 ms steps, at least 3 cycles of update_rate; '
                    '0 = off; Protocol 2.0 only, 1.0 has none): armed with torque, a silent '
                    'bus (the node killed, the adapter unplugged) stops the motors',
    'latency_timer_ms': 'USB adapter latency timer, ms (sizes reply timeouts; 1 with the '
                        'udev rule)',
    'shutdown_on_overload': 'keep overload in the servos\' Shutdown conditions (false lets '
                            'a sustained grasp keep torque)',
    'command_timeout': 'command watchdog: allowed silence on actuator_bank/command, s '
                       '(0 = off)',
    'watchdog_action': f'what the watchdog does: one of {list(WATCHDOG_ACTIONS)}',
    'recovery.action': 'after a servo hardware error: reboot (recover) or torque_off',
    'recovery.max_attempts': 'recoveries allowed per servo within recovery.reset_after',
    'recovery.reset_after': 'healthy time after which the recovery count restarts, s',
    'recovery.boot_timeout': 'how long a rebooted servo may stay silent, s',
}
_JOINT_DESCRIPTIONS = {
    'id': 'servo id on the bus',
    'ratio': 'servo rad per joint-equivalent rad (sign = winding direction)',
    'zero': 'servo ticks at command 0',
    'min': 'lowest command, joint-equivalent rad',
    'max': 'highest command, joint-equivalent rad',
}
_TYPES = {
    float: ParameterType.PARAMETER_DOUBLE,
    int: ParameterType.PARAMETER_INTEGER,
    bool: ParameterType.PARAMETER_BOOL,
    str: ParameterType.PARAMETER_STRING,
    list: ParameterType.PARAMETER_STRING_ARRAY,
}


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

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **kwargs)
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.config = self._declare_all()
        self.bank: ActuatorBank | None = None
        self.active = False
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
        self._autostart = bool(self._value('autostart'))
        self._autostart_pending = self._autostart  # until the first activation or cleanup

        self.add_pre_set_parameters_callback(self._coerce_numbers)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self._state = self.create_lifecycle_publisher(JointState, SERVO_STATE_TOPIC, 10)
        self._state_gate = RateGate(float(self._value('state_rate')))
        self._command_subscription = self.create_subscription(
            JointState, COMMAND_TOPIC, self._on_command, qos_profile_sensor_data)
        for joint in self.config.joints:
            self.create_service(Trigger, f'~/{joint.name}/reset',
                                functools.partial(self._on_reset, joint.name))
        self.create_timer(1.0 / float(self._value('update_rate')), self._cycle,
                          clock=self._steady)
        self._diagnostics = DiagnosticsTimer(self, float(self._value('diagnostics_period')),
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

    def _declare_all(self) -> BankConfig:
        given = start_up_values(self)
        config = BankConfig.from_parameters(
            given, ignore=(*NODE_PARAMETERS, 'use_sim_time'), where=NODE_NAME)
        joints = [j.name for j in config.joints]
        float_keys = {k for k, (kind, _) in BankConfig.PARAMETERS.items() if kind is float}
        float_keys |= {f'{j}.{k}' for j in joints
                       for k, (kind, _) in BankConfig.JOINT_PARAMETERS.items() if kind is float}
        float_keys |= {k for k, spec in NODE_PARAMETERS.items() if spec[0] is float}
        accept_integers_for_floats(self, float_keys.__contains__)
        for key, (kind, default) in BankConfig.PARAMETERS.items():
            self._declare(key, kind, default, _DESCRIPTIONS[key], read_only=key not in DYNAMIC)
        for joint in joints:
            for key, (kind, default) in BankConfig.JOINT_PARAMETERS.items():
                self._declare(f'{joint}.{key}', kind, default,
                              f'{joint}: {_JOINT_DESCRIPTIONS[key]}', read_only=True,
                              int_range=(0, ct.MAX_ID) if key == 'id' else None)
        for key, (kind, default, text, limits) in NODE_PARAMETERS.items():
            self._declare(key, kind, default, text, read_only=True, float_range=limits)
        _check_bus_watchdog(config, float(self._value('update_rate')))
        return config

    def _declare(self, name: str, kind: type, default: Any, text: str, read_only: bool,
                 float_range: tuple[float, float] | None = None,
                 int_range: tuple[int, int] | None = None) -> None:
        descriptor = ParameterDescriptor(name=name, type=_TYPES[kind], description=text,
                                         read_only=read_only)
        if float_range is not None:
            descriptor.floating_point_range = [FloatingPointRange(
                from_value=float_range[0], to_value=float_range[1], step=0.0)]
        if kind is float and float_range is None and name in ('command_timeout',):
            descriptor.floating_point_range = [FloatingPointRange(
                from_value=0.0, to_value=sys.float_info.max, step=0.0)]
        if int_range is not None:
            descriptor.integer_range = [IntegerRange(from_value=int_range[0],
                                                     to_value=int_range[1], step=1)]
        value = default if default is not None else Parameter.Type.from_parameter_value(
            _placeholder(kind))
        try:
            self.declare_parameter(name, value, descriptor)
        except ParameterException as error:
            raise ConfigError(f'{NODE_NAME}: parameter {name!r}: {error}') from error
        try:
            self.get_parameter(name)
        except ParameterUninitializedException as error:
            raise ConfigError(f'{NODE_NAME}: missing key {name!r}') from error

    def _coerce_numbers(self, parameters: list[Parameter]) -> list[Parameter]:
        """Accept ``ros2 param set ... command_timeout 1`` (convert to 1.0)."""
        return [Parameter(p.name, Parameter.Type.DOUBLE, float(p.value))
                if p.name == 'command_timeout' and p.type_ == Parameter.Type.INTEGER else p
                for p in parameters]

    def _on_set_parameters(self, parameters: list[Parameter]) -> SetParametersResult:
        """Validate and apply ``command_timeout`` and ``watchdog_action``."""
        for parameter in parameters:
            if parameter.name == 'command_timeout':
                value = parameter.value
                if isinstance(value, bool) or not isinstance(value, (int, float)) \
                        or not value >= 0.0 or not math.isfinite(value):
                    return SetParametersResult(
                        successful=False, reason=f'command_timeout must be >= 0 s, got {value!r}')
            elif parameter.name == 'watchdog_action' and parameter.value not in WATCHDOG_ACTIONS:
                return SetParametersResult(
                    successful=False, reason=f'watchdog_action must be one of '
                                             f'{list(WATCHDOG_ACTIONS)}, got {parameter.value!r}')
        for parameter in parameters:
            if parameter.name == 'command_timeout':
                self.watchdog.timeout_s = float(parameter.value)
            elif parameter.name == 'watchdog_action':
                self._watchdog_action = parameter.value
        return SetParametersResult(successful=True)

    # --- lifecycle ----------------------------------------------------------------------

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
        self.active = True
        self._autostart_pending = False
        self.get_logger().info('active: torque on, accepting commands on ' + COMMAND_TOPIC)
        return super().on_activate(state)

    @_logged('deactivate')
    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Stop accepting commands and turn torque off."""
        self.active = False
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
        self.active = False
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
        statuses = [self._bank_status()]
        if self.bank is not None:
            statuses.extend(self._servo_status(s) for s in self.bank.servos)
        return statuses

    def _bank_status(self) -> DiagnosticStatus:
        bank = self.bank
        lifecycle = 'active' if self.active else ('inactive' if bank else 'unconfigured')
        publishers = self.command_publishers()
        if bank is None:
            level = DiagnosticStatus.WARN if self._autostart else DiagnosticStatus.OK
            message = self._last_configure_error or 'unconfigured'
        elif not bank.connected:
            level = DiagnosticStatus.ERROR
            message = 'port lost; reconnecting'
        elif publishers > 1:
            level = DiagnosticStatus.ERROR
            message = (f'{publishers} publishers on {COMMAND_TOPIC}: holding position '
                       f'until only one remains')
        elif self.watchdog.expired:
            level = DiagnosticStatus.WARN
            message = f'command watchdog: {self._watchdog_action}'
        else:
            level = DiagnosticStatus.OK
            message = lifecycle
        values = {
            'lifecycle': lifecycle,
            'protocol': f'{self.config.protocol_version}',
            'baud_rate': str(self.config.baud_rate),
            'commands': str(self.commands),
            'commands_while_inactive': str(self.dropped_inactive),
            'unknown_names': str(self.unknown_names),
            'invalid_positions': str(self.invalid_positions),
            'watchdog_expiries': str(self.watchdog.expiries),
            'bus_errors': str(self.bus_errors),
            'command_publishers': str(publishers),
            'commands_refused_second_commander': str(self.commands_refused),
            'bus_watchdog': bus_watchdog_text(self.config),
        }
        if bank is not None:
            values.update({
                'connected': str(bank.connected).lower(),
                'state_reads': str(bank.state_reads),
                'sync_writes': str(bank.sync_writes),
                'unattributed_crc_errors': str(bank.bus_crc_errors),
                'port_losses': str(bank.port_losses),
                'reconnects': str(bank.reconnects),
            })
        return diagnostic_status(f'{NODE_NAME}: bus', self.config.port, level, message, values)

    def _servo_status(self, servo) -> DiagnosticStatus:
        protocol = self.config.protocol_version
        errors = servo.error_names(protocol)
        if servo.state == GIVEN_UP:
            level = DiagnosticStatus.ERROR
            message = (f'given up, torque off: {servo.last_fault}; re-arm with '
                       f'{self.get_fully_qualified_name()}/{servo.joint}/reset '
                       f'(std_srvs/Trigger) or deactivate and activate')
        elif servo.state == RECOVERING:
            level = DiagnosticStatus.WARN
            message = f'recovering: {servo.last_fault}'
        elif servo.consecutive_failures >= 5:
            level = DiagnosticStatus.ERROR
            message = f'not answering ({servo.consecutive_failures} reads)'
        elif errors:
            level = DiagnosticStatus.ERROR
            message = 'hardware error: ' + ', '.join(errors)
        elif servo.consecutive_failures:
            level = DiagnosticStatus.WARN
            message = 'missed a read'
        elif servo.temperature_c >= TEMPERATURE_WARN_C:
            level = DiagnosticStatus.WARN
            message = f'hot: {servo.temperature_c:.0f} degC'
        elif math.isfinite(servo.voltage_v) and \
                not VOLTAGE_OK_V[0] <= servo.voltage_v <= VOLTAGE_OK_V[1]:
            level = DiagnosticStatus.WARN
            message = f'supply {servo.voltage_v:.1f} V outside {VOLTAGE_OK_V} V'
        else:
            level = DiagnosticStatus.OK
            message = 'ok'
        values = {
            'state': servo.state,
            'torque_enabled': str(servo.torque_enabled).lower(),
            'temperature_c': _number(servo.temperature_c),
            'voltage_v': _number(servo.voltage_v),
            'load_fraction': _number(servo.load_fraction),
            'hardware_error': str(servo.hardware_error),
            'hardware_error_names': ','.join(errors),
            'position_ticks': _number(servo.position_ticks),
            'goal_ticks': '' if servo.goal_ticks is None else str(servo.goal_ticks),
            'timeouts': str(servo.timeouts),
            'crc_errors': str(servo.crc_errors),
            'status_errors': str(servo.status_errors),
            'saturated_commands': str(servo.saturated_commands),
            'faults': str(servo.faults),
            'recoveries': str(servo.recoveries),
            'bus_watchdog_trips': str(servo.bus_watchdog_trips),
            'last_fault': servo.last_fault,
            'model_number': str(servo.model_number),
            'firmware': str(servo.firmware),
        }
        return diagnostic_status(f'{NODE_NAME}: {servo.joint}',
                                 f'MX-28 id {servo.servo_id} on {self.config.port}', level,
                                 message, values)


def _check_bus_watchdog(config: BankConfig, update_rate_hz: float) -> None:
    """Refuse a Bus Watchdog shorter than a few cycles: the servos would stop between them."""
    period_s = config.bus_watchdog_s
    if not period_s:
        return
    armed_s = ct.bus_watchdog_units(period_s) * ct.BUS_WATCHDOG_UNIT_S
    shortest_s = BUS_WATCHDOG_MIN_CYCLES / update_rate_hz
    if armed_s < shortest_s - 1e-9:
        raise ConfigError(
            f'{NODE_NAME}: bus_watchdog = {period_s} s ({armed_s * 1e3:.0f} ms on the servos) '
            f'is shorter than {BUS_WATCHDOG_MIN_CYCLES} cycles at update_rate '
            f'{update_rate_hz:g} Hz ({shortest_s * 1e3:.0f} ms): the servos would stop between '
            f'cycles; make it longer, or 0 to turn it off')


def bus_watchdog_text(config: BankConfig) -> str:
    """Describe the Bus Watchdog setting for the diagnostics."""
    if config.protocol_version == ct.PROTOCOL_1:
        return ('none: Protocol 1.0 (legacy firmware) has no Bus Watchdog; a dead driver '
                'leaves the servos holding their last goal')
    if not config.bus_watchdog_s:
        return 'off (bus_watchdog: 0)'
    armed_s = ct.bus_watchdog_units(config.bus_watchdog_s) * ct.BUS_WATCHDOG_UNIT_S
    return f'{armed_s:.2f} s: the servos stop if the bus goes silent'


def _number(value: float) -> str:
    return 'nan' if not math.isfinite(value) else f'{value:.3f}'


def _placeholder(kind: type) -> Any:
    return {int: 0, float: 0.0, str: '', bool: False, list: ['']}[kind]


def main(args: list[str] | None = None) -> None:
    """Run the actuator bank node."""
    sys.exit(run_node(ActuatorBankNode, args, NODE_NAME))


if __name__ == '__main__':
    main()
