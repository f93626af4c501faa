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

Parameters (declared from :mod:`spot_gripper.controllers`' specs, so descriptions and ranges
match the core): ``joints`` (read-only), ``enabled``, ``debug``, ``diagnostics_period``
(read-only), and per joint ``<joint>.type`` (``none | pid | indirect | l1``),
``<joint>.enabled``, ``<joint>.limits.*`` and ``<joint>.<type>.*`` for every type. All but
``joints`` and ``diagnostics_period`` change at run time; a change is validated as a whole
(ranges, relations, the L1 stability condition) and rejected with the reason, and a change of
``<joint>.type`` switches the law bumplessly. The service ``~/enable``
(``std_srvs/SetBool``) sets ``enabled``. While a joint is OFF its reference is passed through.
A parameter file with an unknown key or a bad value fails at start-up, naming the key.
"""

import copy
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
from rclpy.exceptions import ParameterException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension
from std_srvs.srv import SetBool

from spot_gripper.config import ConfigError
from spot_gripper.controllers import (
    CONTROLLER_TYPES,
    JOINT_SPECS,
    LAWS,
    NODE_SPECS,
    SAFETY_SPECS,
    JointSettings,
    ParamSpec,
    parse_controller_parameters,
    parse_joint_section,
)
from spot_gripper.controllers.loop import JointLoop
from spot_gripper.joints import GRIPPER_JOINTS
from spot_gripper_ros.diagnostics import DiagnosticsTimer, diagnostic_status
from spot_gripper_ros.messages import SerializedJointState, joint_positions, to_seconds
from spot_gripper_ros.node_main import run_node
from spot_gripper_ros.parameters import accept_integers_for_floats, start_up_values
from spot_gripper_ros.suite_description import (
    COMMAND_TOPIC,
    JOINT_STATES_TOPIC,
    REFERENCE_TOPIC,
    SERVO_STATE_TOPIC,
)

NODE_NAME = 'joint_controller'

_PARAMETER_TYPES = {
    float: ParameterType.PARAMETER_DOUBLE,
    int: ParameterType.PARAMETER_INTEGER,
    bool: ParameterType.PARAMETER_BOOL,
    str: ParameterType.PARAMETER_STRING,
    'float3': ParameterType.PARAMETER_DOUBLE_ARRAY,
}
_FLOAT_TYPES = (ParameterType.PARAMETER_DOUBLE, ParameterType.PARAMETER_DOUBLE_ARRAY)


def _descriptor(spec: ParamSpec, name: str, read_only: bool = False) -> ParameterDescriptor:
    """Return the ROS descriptor of a core parameter spec (type, description, range)."""
    text = spec.description
    allowed = spec.range_text()
    if allowed:
        text += f' ({allowed})'
    descriptor = ParameterDescriptor(name=name, type=_PARAMETER_TYPES[spec.kind],
                                     description=text, read_only=read_only)
    if spec.kind is float and (spec.minimum is not None or spec.maximum is not None):
        # ROS ranges are closed; open bounds are enforced by the core's validation
        descriptor.floating_point_range = [FloatingPointRange(
            from_value=spec.minimum if spec.minimum is not None else -sys.float_info.max,
            to_value=spec.maximum if spec.maximum is not None else sys.float_info.max,
            step=0.0)]
    elif spec.kind is int and spec.minimum is not None and spec.maximum is not None:
        descriptor.integer_range = [IntegerRange(from_value=int(spec.minimum),
                                                 to_value=int(spec.maximum), step=1)]
    return descriptor


def _unflatten(flat: dict[str, Any]) -> dict[str, Any]:
    nested: dict[str, Any] = {}
    for name, value in flat.items():
        parts = name.split('.')
        section = nested
        for part in parts[:-1]:
            child = section.setdefault(part, {})
            if not isinstance(child, dict):
                raise ConfigError(f'parameter {name!r} conflicts with {part!r}')
            section = child
        section[parts[-1]] = value
    return nested


def _settings_dict(settings: JointSettings) -> dict[str, Any]:
    """Return a joint's settings as the nested section of a parameter file."""
    return {'type': settings.type, 'enabled': settings.enabled,
            'limits': dict(settings.limits),
            **{kind: copy.deepcopy(params) for kind, params in settings.laws.items()}}


class JointController(Node):
    """Per-joint controllers between ``joint_states``/``gripper/reference`` and the actuators.

    Keyword arguments go to :class:`rclpy.node.Node` (``context``, ``parameter_overrides``),
    so tests can build it in a private context.
    """

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **kwargs)
        parsed = self._validated_overrides()
        self._joints = parsed.joints
        self._declare_all(parsed)
        self._settings = {j: parsed.settings[j] for j in self._joints}
        self._loops = {j: JointLoop(j, self._settings[j]) for j in self._joints}
        self._enabled = bool(self.get_parameter('enabled').value)
        self._debug = bool(self.get_parameter('debug').value)
        self._pending: dict[str, JointSettings] = {}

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

        self.add_pre_set_parameters_callback(self._coerce_numbers)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.add_post_set_parameters_callback(self._after_set_parameters)
        self._commands = self.create_publisher(JointState, COMMAND_TOPIC, 10)
        # the commands' serialized templates, one per set of commanded joints
        self._command_templates: dict[tuple[str, ...], SerializedJointState] = {}
        self._state_publishers: dict[str, Any] = {}
        if self._debug:
            self._create_state_publishers()
        self.create_subscription(JointState, JOINT_STATES_TOPIC, self._on_measurement,
                                 qos_profile_sensor_data)
        self.create_subscription(JointState, REFERENCE_TOPIC, self._on_reference,
                                 qos_profile_sensor_data)
        self.create_subscription(JointState, SERVO_STATE_TOPIC, self._on_servo_state,
                                 qos_profile_sensor_data)
        self.create_service(SetBool, '~/enable', self._on_enable)
        self._diagnostics = DiagnosticsTimer(
            self, float(self.get_parameter('diagnostics_period').value),
            self._diagnostic_statuses)
        laws = ', '.join(f'{j}: {self._loops[j].kind}' for j in self._joints)
        self.get_logger().info(
            f'controlling {laws}; controllers {"ON" if self._enabled else "OFF"}; '
            f'{JOINT_STATES_TOPIC} -> {COMMAND_TOPIC}; until a reference arrives on '
            f'{REFERENCE_TOPIC} each joint holds its first measured position; each joint '
            f'starts from its servo position on {SERVO_STATE_TOPIC} (else the measured one)')

    # --- parameters ---------------------------------------------------------------------

    def _validated_overrides(self):
        """Validate the parameters given at start-up (file and -p) with the core's rules."""
        # Validated as a whole with the core's rules, so that an unknown key (a typo) fails
        # instead of being silently ignored.
        values = start_up_values(self)
        parsed = parse_controller_parameters(_unflatten(values), f'{NODE_NAME} parameters')
        # A float parameter given as an integer in YAML (``k: 1``) would be refused by the
        # declaration's type check: convert it, since the core accepted it as a number.
        accept_integers_for_floats(self, self._is_float_key)
        return parsed

    @staticmethod
    def _spec_of(name: str) -> ParamSpec | None:
        parts = name.split('.')
        if len(parts) == 1:
            return NODE_SPECS.get(parts[0])
        if parts[0] not in GRIPPER_JOINTS:
            return None
        if len(parts) == 2:
            return JOINT_SPECS.get(parts[1])
        if len(parts) == 3 and parts[1] == 'limits':
            return SAFETY_SPECS.get(parts[2])
        if len(parts) == 3 and parts[1] in LAWS:
            return LAWS[parts[1]].SPECS.get(parts[2])
        return None

    def _is_float_key(self, name: str) -> bool:
        spec = self._spec_of(name)
        return spec is not None and spec.kind in (float, 'float3')

    def _declare(self, name: str, value: Any, descriptor: ParameterDescriptor) -> None:
        try:
            self.declare_parameter(name, value, descriptor)
        except ParameterException as error:
            raise ConfigError(f'parameter {name!r}: {error}') from error

    def _declare_all(self, parsed) -> None:
        self._declare('joints', list(parsed.joints), ParameterDescriptor(
            name='joints', type=ParameterType.PARAMETER_STRING_ARRAY, read_only=True,
            description=f'gripper joints to control, in command order; some of '
                        f'{list(GRIPPER_JOINTS)}'))
        for key, spec in NODE_SPECS.items():
            self._declare(key, parsed.node[key],
                          _descriptor(spec, key, read_only=key == 'diagnostics_period'))
        for joint in parsed.joints:
            settings = parsed.settings[joint]
            self._declare(f'{joint}.type', settings.type,
                          _descriptor(JOINT_SPECS['type'], f'{joint}.type'))
            self._declare(f'{joint}.enabled', settings.enabled,
                          _descriptor(JOINT_SPECS['enabled'], f'{joint}.enabled'))
            for key, spec in SAFETY_SPECS.items():
                name = f'{joint}.limits.{key}'
                self._declare(name, settings.limits[key], _descriptor(spec, name))
            for kind in CONTROLLER_TYPES:
                for key, spec in LAWS[kind].SPECS.items():
                    name = f'{joint}.{kind}.{key}'
                    self._declare(name, settings.laws[kind][key], _descriptor(spec, name))

    def _coerce_numbers(self, parameters: list[Parameter]) -> list[Parameter]:
        """Accept ``ros2 param set ... kp 1`` for a float parameter (convert to 1.0)."""
        coerced = []
        for parameter in parameters:
            if self._is_float_key(parameter.name):
                if parameter.type_ == Parameter.Type.INTEGER:
                    parameter = Parameter(parameter.name, Parameter.Type.DOUBLE,
                                          float(parameter.value))
                elif parameter.type_ == Parameter.Type.INTEGER_ARRAY:
                    parameter = Parameter(parameter.name, Parameter.Type.DOUBLE_ARRAY,
                                          [float(v) for v in parameter.value])
            coerced.append(parameter)
        return coerced

    def _on_set_parameters(self, parameters: list[Parameter]) -> SetParametersResult:
        """Validate a change as a whole; keep the validated settings for the post-set step."""
        candidates: dict[str, dict[str, Any]] = {}
        for parameter in parameters:
            name = parameter.name
            if name in ('joints', 'diagnostics_period'):
                return SetParametersResult(successful=False,
                                           reason=f'{name!r} is read-only')
            if name in ('enabled', 'debug', 'use_sim_time'):
                continue
            joint, _, rest = name.partition('.')
            if joint not in self._settings:
                return SetParametersResult(successful=False,
                                           reason=f'{name!r}: {joint!r} is not a controlled '
                                                  f'joint ({self._joints})')
            section = candidates.setdefault(joint, _settings_dict(self._settings[joint]))
            path = rest.split('.')
            target = section
            for part in path[:-1]:
                target = target.get(part)
                if not isinstance(target, dict):
                    return SetParametersResult(successful=False,
                                               reason=f'unknown parameter {name!r}')
            value = parameter.value
            if isinstance(value, (list, tuple)) or hasattr(value, 'tolist'):
                value = list(value)
            target[path[-1]] = value
        pending = {}
        for joint, section in candidates.items():
            try:
                pending[joint] = parse_joint_section(section, joint)
            except ConfigError as error:
                self.get_logger().warning(f'rejected parameter change: {error}')
                return SetParametersResult(successful=False, reason=str(error))
        self._pending = pending
        return SetParametersResult(successful=True)

    def _after_set_parameters(self, parameters: list[Parameter]) -> None:
        """Apply an accepted change: switch laws, new gains, ON/OFF, debug topics."""
        for parameter in parameters:
            if parameter.name == 'enabled' and bool(parameter.value) != self._enabled:
                self._enabled = bool(parameter.value)
                self.get_logger().info(f'controllers switched {"ON" if self._enabled else "OFF"}'
                                       + ('' if self._enabled else
                                          ': the reference is passed through'))
            elif parameter.name == 'debug':
                self._debug = bool(parameter.value)
                if self._debug:
                    self._create_state_publishers()
        pending, self._pending = self._pending, {}
        for joint, settings in pending.items():
            loop = self._loops[joint]
            before = loop.kind
            loop.apply(settings)
            self._settings[joint] = settings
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

    def _on_reference(self, msg: JointState) -> None:
        for joint, value in joint_positions(msg).items():
            if joint not in self._loops:
                continue
            if not math.isfinite(value):
                self._dropped_references += 1
                self.get_logger().warning(
                    f'{REFERENCE_TOPIC}: non-finite reference for {joint} dropped',
                    throttle_duration_sec=5.0)
                continue
            if joint not in self._references:
                self.get_logger().info(f'{joint}: first reference {value:.4f} rad')
            self._references[joint] = value

    def _on_servo_state(self, msg: JointState) -> None:
        for joint, value in joint_positions(msg).items():
            if joint in self._loops and math.isfinite(value):
                self._holding[joint] = value

    def _on_measurement(self, msg: JointState) -> None:
        stamp = to_seconds(msg.header.stamp)
        dt = None if self._last_stamp is None else stamp - self._last_stamp
        if dt is not None and dt <= 0.0:
            self.get_logger().warning(
                f'{JOINT_STATES_TOPIC}: stamp {stamp:.6f} s does not advance; command held',
                throttle_duration_sec=5.0)
        else:
            self._last_stamp = stamp
        self._measurements += 1
        self._window_measurements += 1
        measured = joint_positions(msg)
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
                self.get_logger().warning(
                    f'{joint}: no position to start from (no finite measurement, no servo '
                    f'state); no command sent', throttle_duration_sec=5.0)
            else:
                names.append(joint)
                commands.append(command)
                if not started:
                    self.get_logger().info(
                        f'{joint}: started at {command:.4f} rad (the '
                        f'{"servo" if joint in self._holding else "measured"} position)')
            if loop.law.counters.held > held_before:
                self.get_logger().warning(
                    f'{joint}: no valid measurement (NaN, missing or after a gap); command '
                    'held', throttle_duration_sec=5.0)
            if loop.reference_clipped > clipped_before:
                self.get_logger().warning(
                    f'{joint}: reference {reference!r} rad outside the limits; clipped to '
                    f'{loop.last_reference:.4f} rad', throttle_duration_sec=5.0)
            if self._debug:
                self._publish_state(joint, loop)
        self._publish_command(tuple(names), commands, msg.header.stamp)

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
