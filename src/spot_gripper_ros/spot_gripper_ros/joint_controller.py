"""The ``joint_controller`` node: one control law per configured gripper joint.

Topics:

- subscribes ``joint_states`` (``sensor_msgs/JointState``, the measured positions, rad),
  ``gripper/reference`` (``sensor_msgs/JointState``, desired positions, rad) and
  ``actuator_bank/state`` (the servo positions, joint-equivalent rad: where each actuator
  holds); all best effort, so they match reliable and best-effort publishers;
- publishes ``actuator_bank/command`` (``sensor_msgs/JointState``): exactly one message per
  ``joint_states`` message (the mock's lockstep waits for it), positions = the commands
  (CSTM input as joint-equivalent rad) of the ``joints`` parameter's joints that have one,
  in that order, ``header.stamp`` = the measurement's stamp; ``dt`` comes from consecutive
  measurement stamps (never the wall clock), so the node behaves the same under
  ``use_sim_time`` and in replay;
- ``~/<joint>/state`` (``std_msgs/Float64MultiArray``) when ``debug`` is true: the law's
  internal state after each update; ``layout.dim[0].label`` lists the field names
  (comma-separated, the order of ``data``), e.g. ``command,updates,...,chi1_hat,...``;
- ``/diagnostics`` every ``diagnostics_period`` s: per joint the law, ON/OFF, loop rate and
  saturation, rate-limit, hold, reference-clip, not-followed and time counts since start,
  the supervisor's state and its trip counts per monitor (WARN when, since the previous
  report, commands were saturated or held, references clipped, commands not followed,
  stamps stale or not a time, the time base changed or ``/clock`` messages were dropped; or
  while no measurement has arrived yet, or the joint's commands are not followed; ERROR
  while the joint is tripped: the monitor, its figures, the time and how to re-arm).

Runtime assurance (:mod:`spot_gripper.controllers.supervisor`, rule 7 of the loop): each
joint's law runs watched by the monitors of its ``<joint>.supervisor`` section (tracking
error, oscillation, commands cut by the limits, estimates pinned at a bound, the measured
angle out of range, a non-finite command). A trip switches the joint bumplessly to its
fallback (an adaptive law to the joint's ``pid`` section, a PID or ``none`` to a hold where
the servo reports), logs an ERROR, sets ``<joint>.supervisor.armed`` false and stays,
latched, until an operator re-arms the joint: the service ``~/<joint>/rearm``
(``std_srvs/Trigger``) or ``ros2 param set /joint_controller <joint>.supervisor.armed
true``; setting it false sends an armed joint to its fallback.

Each joint runs a :class:`spot_gripper.controllers.loop.JointLoop` (its rules, in order, are
documented there). Nothing moves before a reference: until a finite reference for a joint
has arrived on ``gripper/reference`` the joint is left out of the command (names and
positions omit it; a command naming no joint moves nothing), so a bring-up without a
maneuver, or an actuator bank activated before one runs, commands nothing. The first
command after the reference (and after a restart of this node) is the position the joint's
servo reports on ``actuator_bank/state`` (where the actuator holds), else the measured
position (a node that has not heard the servo: the difference is the transmission's
hysteresis offset), and every command, the first included, respects
``limits.command_rate_max``. A reference entry that is not finite is counted and dropped; a
finite one outside the joint's ``[command_min, command_max]`` is clipped to it (counted,
WARN on ``/diagnostics``). A joint missing from ``joint_states`` or NaN there holds its last
command (the law frozen).

Commands not followed: once the servo has reported, a report stamped more than
``limits.state_timeout_s`` before the measurement (the bank stopped or frozen, its port lost;
both stamps are on the ROS clock) or a servo more than
``limits.lag_max`` from the command for ``limits.lag_time_s`` (stopped by its
Bus Watchdog, stalled, unpowered) stops the joint's law: the joint is left out until the
servo reports again, then starts again where it holds, rate limited (WARN on
``/diagnostics``, counted). Time: ``dt`` comes from the measurements' stamps
(:class:`spot_gripper.controllers.timebase.SampleTimes`); a stamp that is not a time is
dropped and counted, one that does not advance holds the commands (counted), and stamps that
went back for good (five in order among themselves: a restarted mock or clock) are a new
time base: every loop restarts where its servo holds (WARN on ``/diagnostics`` naming the
counts). A ``/clock`` that is not a time (negative) is dropped and counted
(:class:`spot_gripper_ros.clock_guard.ClockGuard`).

Parameters (declared from :data:`spot_gripper.controllers.factory.CONTROLLER_SCHEMA`, so
descriptions, defaults and ranges are the core's; ``--help`` lists them): ``joints``
(read-only), ``enabled``, ``debug``, ``diagnostics_period`` (read-only), and per joint
``<joint>.type`` (``none | pid | indirect | l1``), ``<joint>.enabled``, ``<joint>.limits.*``
and ``<joint>.<type>.*`` for every type (a law without a section in the parameter file takes
its defaults, the paper's gains). All but ``joints`` and ``diagnostics_period`` change at run
time; a change is validated as a whole (ranges, relations, the L1 stability condition) and
rejected with the reason, and a change of ``<joint>.type`` switches the law bumplessly.
Every number is bounded by its range (``ros2 param describe`` says why), checked before any
law is built, so no set can make the node build a model it cannot hold; a joint always has a
rate limit (``limits.command_rate_max`` > 0), in its file as at run time. The
service ``~/enable`` (``std_srvs/SetBool``) sets ``enabled``. While a joint is OFF its
reference is passed through. ``~/<joint>/rearm`` (``std_srvs/Trigger``) re-arms a tripped
joint.
A parameter file with an unknown key or a bad value fails at start-up, naming the key.
"""

from collections.abc import Callable
import math
import sys
from typing import Any

from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension
from std_srvs.srv import SetBool, Trigger

from spot_gripper.config import ConfigError
from spot_gripper.controllers.factory import (
    CONTROLLER_SCHEMA,
    JointSettings,
    controller_settings,
    joint_settings,
)
from spot_gripper.controllers.loop import FOLLOWED, JointLoop
from spot_gripper.controllers.supervisor import LAW, MONITORS, OPERATOR, Trip
from spot_gripper.controllers.timebase import SampleTimes
from spot_gripper.schema import section
from spot_gripper.stamps import is_time
from spot_gripper_ros import endpoints
from spot_gripper_ros.clock_guard import ClockGuard
from spot_gripper_ros.diagnostics import DiagnosticsTimer, diagnostic_status
from spot_gripper_ros.log_gate import log_gate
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
    REARM_SERVICE,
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
        # what the last validation built, for the apply step: (values, settings by joint)
        self._validated: tuple[dict[str, Any], dict[str, JointSettings]] = ({}, {})
        self._declared = DeclaredParameters(self, CONTROLLER_SCHEMA, self._validate,
                                              self._apply)
        values = self._declared.values
        self._joints: list[str] = list(values['joints'])
        self._loops = {j: JointLoop(j, self._settings(values, j)) for j in self._joints}
        self._enabled: bool = values['enabled']
        self._debug: bool = values['debug']

        self._references: dict[str, float] = {}
        self._holding: dict[str, float] = {}   # servo positions on actuator_bank/state
        self._holding_stamp_s: dict[str, float] = {}  # and their stamps (s)
        self._times = SampleTimes()
        self._clock_guard = ClockGuard(self)
        self._measurements = 0
        self._window_measurements = 0
        self._window_start = self.get_clock().now()
        self._dropped_references = 0
        self._rate_hz = 0.0
        self._diagnosed: dict[str, dict[str, int]] = {}

        self._commands = endpoints.publisher(self, NODE_NAME, COMMAND_TOPIC, JointState)
        # the commands' serialized templates, one per set of commanded joints
        self._command_templates: dict[tuple[str, ...], SerializedJointState] = {}
        self._state_publishers: dict[str, Any] = {}
        if self._debug:
            self._create_state_publishers()
        endpoints.subscription(self, NODE_NAME, JOINT_STATES_TOPIC, JointState,
                               self._on_measurement, raw=True)
        endpoints.subscription(self, NODE_NAME, REFERENCE_TOPIC, JointState, self._on_reference,
                               raw=True)
        endpoints.subscription(self, NODE_NAME, SERVO_STATE_TOPIC, JointState,
                               self._on_servo_state, raw=True)
        endpoints.service(self, NODE_NAME, '~/enable', SetBool, self._on_enable)
        for joint in self._joints:
            endpoints.service(self, NODE_NAME, REARM_SERVICE, Trigger,
                              self._rearm_handler(joint), joint=joint)
        self._diagnostics = DiagnosticsTimer(self, values['diagnostics_period'],
                                             self._diagnostic_statuses)
        laws = ', '.join(f'{j}: {self._loops[j].kind}' for j in self._joints)
        self.get_logger().info(
            f'controlling {laws}; controllers {"ON" if self._enabled else "OFF"}; '
            f'{JOINT_STATES_TOPIC} -> {COMMAND_TOPIC}; a joint is commanded only once a '
            f'reference for it arrives on {REFERENCE_TOPIC}, starting from its servo '
            f'position on {SERVO_STATE_TOPIC} (else the measured one)')

    # --- parameters ---------------------------------------------------------------------

    def _validate(self, values: dict[str, Any]) -> None:
        """Build the laws of every joint whose keys changed (relations, the L1 condition).

        A law that cannot be built from in-range values (a numerical failure the ranges did
        not foresee) refuses the set with the reason, as a bad value does: it never stops
        the node.
        """
        current = self._declared.values if self._declared is not None else {}
        changed = [j for j in values['joints'] if section(values, j) != section(current, j)]
        try:
            self._validated = (values, controller_settings(values, changed))
        except ConfigError:
            raise
        except (ValueError, ArithmeticError) as error:
            raise ConfigError(f'{", ".join(changed)}: no law can be built from these '
                              f'values: {error}') from error

    def _settings(self, values: dict[str, Any], joint: str) -> JointSettings:
        """Return ``joint``'s settings of ``values``: those validated, with the law they built."""
        checked, settings = self._validated
        if checked is values and joint in settings:
            return settings.pop(joint)
        return joint_settings(values, joint)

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
            before, stage, trips = loop.kind, loop.stage, len(loop.trips)
            loop.apply(self._settings(values, joint))
            if len(loop.trips) > trips:
                self._tripped(joint, loop.trips[-1])
            elif stage != LAW and loop.stage == LAW:
                self.get_logger().info(f'{joint}: re-armed; {loop.kind} runs again, from '
                                       f'command {loop.last_command}')
            elif loop.kind != before:
                self.get_logger().info(f'{joint}: switched {before} -> {loop.kind} (bumpless, '
                                       f'from command {loop.last_command})')

    def _on_enable(self, request: SetBool.Request, response: SetBool.Response):
        result = self.set_parameters([Parameter('enabled', Parameter.Type.BOOL,
                                                bool(request.data))])[0]
        response.success = result.successful
        response.message = (f'controllers {"ON" if request.data else "OFF"}'
                            if result.successful else result.reason)
        return response

    def _rearm_handler(self, joint: str) -> Callable[[Any, Any], Any]:
        """Return the ``~/<joint>/rearm`` callback of ``joint``."""
        return lambda request, response: self._on_rearm(joint, response)

    def _on_rearm(self, joint: str, response: Trigger.Response) -> Trigger.Response:
        """Re-arm a tripped joint (the operator's ``~/<joint>/rearm``)."""
        loop = self._loops[joint]
        if loop.stage == LAW:
            response.success = True
            response.message = f'{joint}: armed, {loop.kind} running (nothing to re-arm)'
            return response
        result = self.set_parameters([Parameter(f'{joint}.supervisor.armed',
                                                Parameter.Type.BOOL, True)])[0]
        if result.successful and loop.stage != LAW:
            loop.rearm()  # the parameter said armed already (it could not be set at the trip)
            self.get_logger().info(f'{joint}: re-armed; {loop.kind} runs again')
        response.success = result.successful and loop.stage == LAW
        response.message = (f'{joint}: re-armed, {loop.kind} running from the command in '
                            'force' if response.success else result.reason)
        return response

    def _tripped(self, joint: str, trip: Trip) -> None:
        """Report a trip, and record it in ``<joint>.supervisor.armed`` (false)."""
        when = 'set by the operator' if trip.monitor == OPERATOR else f'at {trip.time_s:.3f} s'
        self.get_logger().error(
            f'{joint}: {trip.law} tripped by {trip.monitor} {when} ({trip.figures}); '
            f'{trip.fallback} takes over, latched until re-armed '
            f'({self._rearm_service(joint)})')
        name = f'{joint}.supervisor.armed'
        if self._declared is not None and self._declared.values.get(name):
            result = self.set_parameters([Parameter(name, Parameter.Type.BOOL, False)])[0]
            if not result.successful:
                self.get_logger().error(f'{joint}: {name} not set false: {result.reason}')

    def _rearm_service(self, joint: str) -> str:
        return (f'ros2 service call {self.get_fully_qualified_name()}/{joint}/rearm '
                'std_srvs/srv/Trigger')

    def _create_state_publishers(self) -> None:
        for joint in self._joints:
            if joint not in self._state_publishers:
                self._state_publishers[joint] = endpoints.publisher(
                    self, NODE_NAME, '~/{joint}/state', Float64MultiArray, joint=joint)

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
        """Take the servo positions and their stamp, serialized (read from the CDR).

        A state whose stamp is not a time is no report of where the servo is: ignored.
        """
        try:
            msg = joint_state_fields(data)
        except ValueError as error:
            self.get_logger().warning(f'{SERVO_STATE_TOPIC}: {error}', throttle_duration_sec=5.0)
            return
        if not is_time(msg.stamp):
            return
        stamp_s = to_seconds(msg.stamp)
        for joint, value in positions_by_name(msg).items():
            if joint in self._loops and math.isfinite(value):
                self._holding[joint] = value
                self._holding_stamp_s[joint] = stamp_s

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
        dt = self._interval(msg.stamp)
        stamp_s = to_seconds(msg.stamp)
        self._measurements += 1
        self._window_measurements += 1
        measured = positions_by_name(msg)
        names, commands = [], []
        for joint in self._joints:
            loop = self._loops[joint]
            y = measured.get(joint, math.nan)
            reference = self._references.get(joint, math.nan)
            held_before = loop.law.counters.held
            clipped_before = loop.reference_clipped
            not_followed_before = loop.not_followed
            trips_before = len(loop.trips)
            started = loop.last_command is not None
            # how old the servo's report is at this measurement: both stamped on the ROS clock
            # (the bank at its read, the mock with the frame), so a backlog of callbacks
            # cannot make a stale report look fresh
            age_s = max(0.0, stamp_s - self._holding_stamp_s.get(joint, stamp_s))
            command = loop.step(reference, y, dt, self._enabled, self._holding.get(joint),
                                age_s, stamp_s)
            if len(loop.trips) > trips_before:
                self._tripped(joint, loop.trips[-1])
            if loop.not_followed > not_followed_before:
                self.get_logger().warning(
                    f'{joint}: commands not followed ({loop.not_followed_reason}); the law '
                    'stopped: it starts again where the servo reports holding',
                    throttle_duration_sec=5.0)
            if command is None:
                if loop.has_reference:
                    gate = log_gate(self, 'no_start', 5.0)
                    if gate.open():
                        gate.record(self.get_logger().warning(
                            f'{joint}: no position to start from (no fresh servo state, no '
                            f'finite measurement); no command sent',
                            throttle_duration_sec=5.0))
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

    def _interval(self, stamp) -> float | None:
        """Return the interval a measurement stamp gives the loops (None: no interval).

        A new time base restarts every loop.
        """
        interval = self._times.advance(to_seconds(stamp) if is_time(stamp) else math.nan)
        if interval.new_base and self._times.last_change is not None:
            before, after = self._times.last_change
            for loop in self._loops.values():
                loop.restart()
            self.get_logger().warning(
                f'{JOINT_STATES_TOPIC}: stamps went back for good, from {before:.6f} s to '
                f'{after:.6f} s: a new time base; every joint starts again where its servo '
                'holds')
        elif interval.stale or interval.bad:
            gate = log_gate(self, 'stale_stamp', 5.0)
            if gate.open():
                what = 'is not a time' if interval.bad else 'does not advance'
                gate.record(self.get_logger().warning(
                    f'{JOINT_STATES_TOPIC}: stamp {stamp.sec} s {stamp.nanosec} ns {what}; '
                    'commands held', throttle_duration_sec=5.0))
        return interval.dt

    def _publish_command(self, names: tuple[str, ...], commands: list[float], stamp) -> None:
        """Publish the command as bytes: its joints' template with stamp and positions."""
        template = self._command_templates.get(names)
        if template is None:
            template = self._command_templates[names] = SerializedJointState(names)
        self._commands.publish(template.serialize(stamp, commands))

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
        times = self._times
        for joint in self._joints:
            loop = self._loops[joint]
            counters = loop.law.counters
            on = self._enabled and loop.enabled_here
            counts = {'saturated': counters.saturated, 'held': counters.held,
                      'clipped_references': loop.reference_clipped,
                      'not_followed': loop.not_followed, 'stale_stamps': times.stale,
                      'bad_stamps': times.bad, 'time_base_changes': times.time_base_changes,
                      'dropped_clock': self._clock_guard.dropped}
            previous = self._diagnosed.get(joint, dict.fromkeys(counts, 0))
            self._diagnosed[joint] = counts
            new = {key: counts[key] - previous[key] for key in counts}
            level, message = 'ok', f'{loop.kind} {"ON" if on else "OFF (pass-through)"}'
            warnings = []
            if self._measurements == 0:
                warnings.append(f'no {JOINT_STATES_TOPIC}')
            elif not loop.has_reference:
                message += f'; no reference yet on {REFERENCE_TOPIC}: not commanded'
            if new['time_base_changes'] and times.last_change is not None:
                before, after = times.last_change
                warnings.append(f'measurement stamps went back from {before:.3f} s to '
                                f'{after:.3f} s: new time base ({times.time_base_changes} '
                                'so far), restarted from the servo')
            if new['stale_stamps'] or new['bad_stamps']:
                warnings.append(f'{new["stale_stamps"]} stamps not after the last and '
                                f'{new["bad_stamps"]} not a time since the last report: '
                                'commands held')
            if new['dropped_clock']:
                warnings.append(f'{new["dropped_clock"]} /clock messages not a time dropped')
            if loop.follow_state != FOLLOWED or new['not_followed']:
                why = (loop.follow_state if loop.follow_state != FOLLOWED
                       else loop.not_followed_reason)
                warnings.append(f'commands not followed ({why}; {loop.not_followed} times so '
                                'far): law stopped, restarting where the servo holds')
            if new['clipped_references']:
                warnings.append('references outside the limits clipped since the last report')
            if new['saturated'] or new['held']:
                warnings.append('commands saturated or held since the last report (see counts)')
            if warnings:
                level = 'warn'
                message += '; ' + '; '.join(warnings)
            if loop.trip is not None:
                level = 'error'
                message = self._trip_message(joint, loop, loop.trip) + '; ' + message
            elif loop.stage != LAW:
                level = 'error'
                message = (f'{loop.settings.type} not armed ({joint}.supervisor.armed false): '
                           f'{loop.kind} running; re-arm: {self._rearm_service(joint)}; '
                           + message)
            values = {
                'type': loop.settings.type, 'running': loop.kind, 'enabled': str(on),
                'loop_rate_hz': f'{self._rate_hz:.2f}',
                'measurements': str(self._measurements), 'updates': str(counters.updates),
                'rate_limited': str(counters.rate_limited),
                **{key: str(value) for key, value in counts.items()},
                'following': loop.follow_state, 'restarts': str(loop.restarts),
                'law_switches': str(loop.switches),
                'dropped_references': str(self._dropped_references),
                'has_reference': str(loop.has_reference),
                'last_command_rad': f'{loop.last_command}',
                'supervisor': ('tripped' if loop.stage != LAW else 'armed'
                               if loop.settings.supervisor['enabled'] else 'off'),
                'trips': str(len(loop.trips)),
                **{f'trips_{monitor}': str(loop.trip_counts[monitor])
                   for monitor in (*MONITORS, OPERATOR)},
                'last_trip': self._trip_text(loop.trips[-1]) if loop.trips else '',
            }
            statuses.append(diagnostic_status(f'{self.get_name()}: {joint}', joint, level,
                                              message, values))
        return statuses

    def _trip_message(self, joint: str, loop: JointLoop, trip: Trip) -> str:
        return (f'{trip.law} TRIPPED by {self._trip_text(trip)}; {loop.kind} running, '
                f'latched: re-arm with {self._rearm_service(joint)}')

    @staticmethod
    def _trip_text(trip: Trip) -> str:
        if trip.monitor == OPERATOR:
            return 'the operator (armed set false)'
        return f'{trip.monitor} at {trip.time_s:.3f} s ({trip.figures})'


def main(args: list[str] | None = None) -> None:
    """Run the ``joint_controller`` node."""
    sys.exit(run_node(JointController, args, NODE_NAME))
