"""The ``joint_controller`` node: one control law per configured gripper joint.

Topics:

- subscribes ``joint_states`` (``sensor_msgs/JointState``, the measured positions, rad),
  ``gripper/reference`` (``sensor_msgs/JointState``, desired positions, rad) and
  ``actuator_bank/state`` (the servo positions, joint-equivalent rad: where each actuator
  holds); all best effort, so they match reliable and best-effort publishers;
- publishes ``actuator_bank/command`` (``sensor_msgs/JointState``): exactly one message per
  ``joint_states`` message, positions = the commands (CSTM input as joint-equivalent rad) of
  the ``joints`` parameter's joints in that order, ``header.stamp`` = the measurement's stamp;
  ``dt`` comes from consecutive measurement stamps (never the wall clock), so the node
  behaves the same under ``use_sim_time`` and in replay;
- ``~/<joint>/state`` (``std_msgs/Float64MultiArray``) when ``debug`` is true: the law's
  internal state after each update; ``layout.dim[0].label`` lists the field names
  (comma-separated, the order of ``data``), e.g. ``command,updates,...,chi1_hat,...``;
- ``/diagnostics`` every ``diagnostics_period`` s: per joint the law, ON/OFF, loop rate and
  saturation, rate-limit, hold and reference-clip counts since start (WARN when commands
  were saturated or held, or references clipped, since the previous report, or no
  measurement has arrived yet).

Each joint runs a :class:`spot_gripper.controllers.loop.JointLoop` (its rules, in order, are
documented there). At start (and so after a restart of this node) a joint's first command is
the position its servo reports on ``actuator_bank/state`` (where the actuator holds), else the
measured position (a node that has not heard the servo yet, e.g. just after a restart, starts
there: the difference is the transmission's hysteresis offset). A joint with neither position
is left out of the command (its actuator keeps its goal) until it has one. Every command, the
first included, respects ``limits.command_rate_max``.
Before any reference arrives a joint holds where it is: its reference is the first finite
measured position (logged). A reference entry that is not finite is counted and dropped; a
finite one outside the joint's ``[command_min, command_max]`` is clipped to it (counted,
WARN on ``/diagnostics``). A joint missing from ``joint_states`` or NaN there holds its last
command (the law frozen).

Parameters (declared from :data:`spot_gripper.controllers.factory.CONTROLLER_SCHEMA`, so
descriptions, defaults and ranges are the core's; ``--help`` lists them): ``joints``
(read-only), ``enabled``, ``debug``, ``diagnostics_period`` (read-only), and per joint
``<joint>.type`` (``none | pid | indirect | l1``), ``<joint>.enabled``, ``<joint>.limits.*``
and ``<joint>.<type>.*`` for every type (a law without a section in the parameter file takes
its defaults, the paper's gains). All but ``joints`` and ``diagnostics_period`` change at run
time; a change is validated as a whole (ranges, relations, the L1 stability condition) and
rejected with the reason, and a change of ``<joint>.type`` switches the law bumplessly. The
service ``~/enable`` (``std_srvs/SetBool``) sets ``enabled``. While a joint is OFF its
reference is passed through.
A parameter file with an unknown key or a bad value fails at start-up, naming the key.
"""

import math
import sys
from typing import Any

from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension
from std_srvs.srv import SetBool

from spot_gripper.controllers.factory import (
    CONTROLLER_SCHEMA,
    controller_settings,
    joint_settings,
)
from spot_gripper.controllers.loop import JointLoop
from spot_gripper.schema import section
from spot_gripper_ros.diagnostics import DiagnosticsTimer, diagnostic_status
from spot_gripper_ros.log_gate import log_gate
from spot_gripper_ros.loop_qos import LOOP_QOS
from spot_gripper_ros.messages import (
    SerializedJointState,
    joint_state_fields,
    positions_by_name,
    to_seconds,
)
from spot_gripper_ros.node_main import run_node
from spot_gripper_ros.parameters import DeclaredParameters
from spot_gripper_ros.suite_description import (
    COMMAND_TOPIC,
    JOINT_STATES_TOPIC,
    REFERENCE_TOPIC,
    SERVO_STATE_TOPIC,
)

NODE_NAME = 'joint_controller'


class JointController(Node):
    """Per-joint controllers between ``joint_states``/``gripper/reference`` and the actuators.

    Keyword arguments go to :class:`rclpy.node.Node` (``context``, ``parameter_overrides``),
    so tests can build it in a private context.
    """

    SCHEMA = CONTROLLER_SCHEMA

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **kwargs)
        self._declared: DeclaredParameters | None = None
        self._declared = DeclaredParameters(self, CONTROLLER_SCHEMA, self._validate,
                                              self._apply)
        values = self._declared.values
        self._joints: list[str] = list(values['joints'])
        self._loops = {j: JointLoop(j, joint_settings(values, j)) for j in self._joints}
        self._enabled: bool = values['enabled']
        self._debug: bool = values['debug']

        self._references: dict[str, float] = {}
        self._held_reference: dict[str, float] = {}
        self._holding: dict[str, float] = {}   # servo positions on actuator_bank/state
        self._last_stamp: float | None = None
        self._measurements = 0
        self._window_measurements = 0
        self._window_start = self.get_clock().now()
        self._dropped_references = 0
        self._rate_hz = 0.0
        self._diagnosed: dict[str, tuple[int, int, int]] = {}

        self._commands = self.create_publisher(JointState, COMMAND_TOPIC, 10)
        # the commands' serialized templates, one per set of commanded joints
        self._command_templates: dict[tuple[str, ...], SerializedJointState] = {}
        self._state_publishers: dict[str, Any] = {}
        if self._debug:
            self._create_state_publishers()
        self.create_subscription(JointState, JOINT_STATES_TOPIC, self._on_measurement,
                                 LOOP_QOS, raw=True)
        self.create_subscription(JointState, REFERENCE_TOPIC, self._on_reference,
                                 qos_profile_sensor_data, raw=True)
        self.create_subscription(JointState, SERVO_STATE_TOPIC, self._on_servo_state,
                                 qos_profile_sensor_data, raw=True)
        self.create_service(SetBool, '~/enable', self._on_enable)
        self._diagnostics = DiagnosticsTimer(self, values['diagnostics_period'],
                                             self._diagnostic_statuses)
        laws = ', '.join(f'{j}: {self._loops[j].kind}' for j in self._joints)
        self.get_logger().info(
            f'controlling {laws}; controllers {"ON" if self._enabled else "OFF"}; '
            f'{JOINT_STATES_TOPIC} -> {COMMAND_TOPIC}; until a reference arrives on '
            f'{REFERENCE_TOPIC} each joint holds its first measured position; each joint '
            f'starts from its servo position on {SERVO_STATE_TOPIC} (else the measured one)')

    # --- parameters ---------------------------------------------------------------------

    def _validate(self, values: dict[str, Any]) -> None:
        """Build the laws of every joint whose keys changed (relations, the L1 condition)."""
        current = self._declared.values if self._declared is not None else {}
        controller_settings(values, [j for j in values['joints']
                                     if section(values, j) != section(current, j)])

    def _apply(self, changed: set[str], values: dict[str, Any]) -> None:
        """Apply an accepted change: ON/OFF, debug topics, switch laws, new gains."""
        if 'enabled' in changed:
            self._enabled = values['enabled']
            self.get_logger().info(f'controllers switched {"ON" if self._enabled else "OFF"}'
                                   + ('' if self._enabled else
                                      ': the reference is passed through'))
        if 'debug' in changed:
            self._debug = values['debug']
            if self._debug:
                self._create_state_publishers()
        for joint, loop in self._loops.items():
            if not any(name.startswith(joint + '.') for name in changed):
                continue
            before = loop.kind
            loop.apply(joint_settings(values, joint))
            if loop.kind != before:
                self.get_logger().info(f'{joint}: switched {before} -> {loop.kind} (bumpless, '
                                       f'from command {loop.last_command})')

    def _on_enable(self, request: SetBool.Request, response: SetBool.Response):
        result = self.set_parameters([Parameter('enabled', Parameter.Type.BOOL,
                                                bool(request.data))])[0]
        response.success = result.successful
        response.message = (f'controllers {"ON" if request.data else "OFF"}'
                            if result.successful else result.reason)
        return response

    def _create_state_publishers(self) -> None:
        for joint in self._joints:
            if joint not in self._state_publishers:
                self._state_publishers[joint] = self.create_publisher(
                    Float64MultiArray, f'~/{joint}/state', 10)

    # --- the loop -----------------------------------------------------------------------

    def _on_reference(self, data: bytes) -> None:
        """Take the references, serialized (names and positions read from the CDR)."""
        for joint, value in self._positions(data, REFERENCE_TOPIC).items():
            if joint not in self._loops:
                continue
            if not math.isfinite(value):
                self._dropped_references += 1
                gate = log_gate(self, 'reference', 5.0)
                if gate.open():
                    gate.record(self.get_logger().warning(
                        f'{REFERENCE_TOPIC}: non-finite reference for {joint} dropped',
                        throttle_duration_sec=5.0))
                continue
            if joint not in self._references:
                self.get_logger().info(f'{joint}: first reference {value:.4f} rad')
            self._references[joint] = value

    def _on_servo_state(self, data: bytes) -> None:
        """Take the servo positions, serialized (names and positions read from the CDR)."""
        for joint, value in self._positions(data, SERVO_STATE_TOPIC).items():
            if joint in self._loops and math.isfinite(value):
                self._holding[joint] = value

    def _positions(self, data: bytes, topic: str) -> dict[str, float]:
        """Return ``{name: position}`` of a serialized JointState (none if unreadable)."""
        try:
            return positions_by_name(joint_state_fields(data))
        except ValueError as error:
            self.get_logger().warning(f'{topic}: {error}', throttle_duration_sec=5.0)
            return {}

    def _on_measurement(self, data: bytes) -> None:
        """Answer one measurement, serialized (stamp, names, positions read from the CDR)."""
        try:
            msg = joint_state_fields(data)
        except ValueError as error:
            self.get_logger().warning(f'{JOINT_STATES_TOPIC}: {error}',
                                      throttle_duration_sec=5.0)
            return
        stamp = to_seconds(msg.stamp)
        dt = None if self._last_stamp is None else stamp - self._last_stamp
        if dt is not None and dt <= 0.0:
            gate = log_gate(self, 'stale_stamp', 5.0)
            if gate.open():
                gate.record(self.get_logger().warning(
                    f'{JOINT_STATES_TOPIC}: stamp {stamp:.6f} s does not advance; command held',
                    throttle_duration_sec=5.0))
        else:
            self._last_stamp = stamp
        self._measurements += 1
        self._window_measurements += 1
        measured = positions_by_name(msg)
        names, commands = [], []
        for joint in self._joints:
            loop = self._loops[joint]
            y = measured.get(joint, math.nan)
            reference = self._reference(joint, y)
            held_before = loop.law.counters.held
            clipped_before = loop.reference_clipped
            started = loop.last_command is not None
            command = loop.step(reference, y, dt, self._enabled, self._holding.get(joint))
            if command is None:
                gate = log_gate(self, 'no_start', 5.0)
                if gate.open():
                    gate.record(self.get_logger().warning(
                        f'{joint}: no position to start from (no finite measurement, no servo '
                        f'state); no command sent', throttle_duration_sec=5.0))
            else:
                names.append(joint)
                commands.append(command)
                if not started:
                    self.get_logger().info(
                        f'{joint}: started at {command:.4f} rad (the '
                        f'{"servo" if joint in self._holding else "measured"} position)')
            if loop.law.counters.held > held_before:  # an occluded LED: every frame
                gate = log_gate(self, 'held', 5.0)
                if gate.open():
                    gate.record(self.get_logger().warning(
                        f'{joint}: no valid measurement (NaN, missing or after a gap); command '
                        'held', throttle_duration_sec=5.0))
            if loop.reference_clipped > clipped_before:
                gate = log_gate(self, 'clipped', 5.0)
                if gate.open():
                    gate.record(self.get_logger().warning(
                        f'{joint}: reference {reference!r} rad outside the limits; clipped to '
                        f'{loop.last_reference:.4f} rad', throttle_duration_sec=5.0))
            if self._debug:
                self._publish_state(joint, loop)
        self._publish_command(tuple(names), commands, msg.stamp)

    def _publish_command(self, names: tuple[str, ...], commands: list[float], stamp) -> None:
        """Publish the command as bytes: its joints' template with stamp and positions."""
        template = self._command_templates.get(names)
        if template is None:
            template = self._command_templates[names] = SerializedJointState(names)
        self._commands.publish(template.serialize(stamp, commands))

    def _reference(self, joint: str, measurement: float) -> float:
        if joint in self._references:
            return self._references[joint]
        if joint not in self._held_reference and math.isfinite(measurement):
            self._held_reference[joint] = measurement
            self.get_logger().info(f'{joint}: no reference yet; holding the measured position '
                                   f'{measurement:.4f} rad')
        return self._held_reference.get(joint, math.nan)

    def _publish_state(self, joint: str, loop: JointLoop) -> None:
        state = loop.law.state()
        msg = Float64MultiArray()
        msg.layout.dim = [MultiArrayDimension(label=','.join(state), size=len(state),
                                              stride=len(state))]
        msg.data = [float(v) for v in state.values()]
        self._state_publishers[joint].publish(msg)

    def _diagnostic_statuses(self) -> list[DiagnosticStatus]:
        now = self.get_clock().now()
        elapsed = (now - self._window_start).nanoseconds * 1e-9
        if elapsed > 0.0:
            self._rate_hz = self._window_measurements / elapsed
        self._window_start = now
        self._window_measurements = 0
        statuses = []
        for joint in self._joints:
            loop = self._loops[joint]
            counters = loop.law.counters
            on = self._enabled and loop.enabled_here
            level = 'ok'
            message = f'{loop.kind} {"ON" if on else "OFF (pass-through)"}'
            window = (counters.saturated, counters.held, loop.reference_clipped)
            previous = self._diagnosed.get(joint, (0, 0, 0))
            self._diagnosed[joint] = window
            if self._measurements == 0:
                level, message = 'warn', message + f'; no {JOINT_STATES_TOPIC}'
            elif window[2] > previous[2]:
                level = 'warn'
                message += '; references outside the limits clipped since the last report'
            elif window[0] > previous[0] or window[1] > previous[1]:
                level = 'warn'
                message += '; commands saturated or held since the last report (see counts)'
            values = {
                'type': loop.kind, 'enabled': str(on), 'loop_rate_hz': f'{self._rate_hz:.2f}',
                'measurements': str(self._measurements), 'updates': str(counters.updates),
                'saturated': str(counters.saturated), 'rate_limited': str(counters.rate_limited),
                'held': str(counters.held), 'stale_stamps': str(loop.stale_samples),
                'law_switches': str(loop.switches),
                'dropped_references': str(self._dropped_references),
                'clipped_references': str(loop.reference_clipped),
                'last_command_rad': f'{loop.last_command}',
            }
            statuses.append(diagnostic_status(f'{self.get_name()}: {joint}', joint, level,
                                              message, values))
        return statuses


def main(args: list[str] | None = None) -> None:
    """Run the ``joint_controller`` node."""
    sys.exit(run_node(JointController, args, NODE_NAME))
