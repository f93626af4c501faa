"""The ``joint_estimator`` node: marker frames -> joint angles, velocities and base pose.

Subscribes ``phasespace/markers`` (``sensor_msgs/PointCloud2``, one message per PhaseSpace
frame; best-effort, so it matches best-effort and reliable publishers). For each frame the
core (:class:`spot_gripper.marker_estimator.MarkerEstimator`) fits the base pose to the base
LEDs, evaluates paper Eqs. 54-64 and filters joint velocities on the frames' capture stamps;
this node converts the messages and publishes

- ``joint_states`` (``sensor_msgs/JointState``): the ``joints`` parameter's joints, position
  (rad) and filtered velocity (rad/s), stamped with the marker frame's stamp; a joint whose
  LEDs are untracked is NaN (position and velocity), never a stale value;
- ``spot/base_pose`` (``geometry_msgs/PoseStamped``): p0 = (x0, y0) at z = 0 and the yaw as
  a rotation about z, in ``frame_id``, stamped with the frame's stamp, at most
  ``base_pose.rate_hz`` per second of capture time (default 50 Hz, the paper's frame rate:
  every frame at 50 Hz or below; 0 = every frame; the base is the platform, slow beside the
  joints); not published for a frame whose base LEDs are too few to fit (the diagnostics
  count those frames);
- ``/diagnostics`` every ``diagnostics.period_s``: frame rate (arrivals on the node clock,
  and from the capture stamps), frames received, untracked LEDs by id, malformed and
  out-of-order frames; WARN when LEDs are untracked, frames are malformed or the rate is
  below ``diagnostics.min_rate_hz``.

The markers are taken serialized and read straight from their CDR bytes
(:func:`spot_gripper_ros.messages.marker_frame_from_cdr`; anything but the marker layout is
deserialised and read as a message). A malformed cloud (wrong fields, wrong size, an LED id
twice, bytes that are no PointCloud2) and a frame whose stamp is not
after the previous one are counted and dropped; a few out-of-order frames in a row that are in
order among themselves are a new time base (a restarted clock, or one stamp before them far in
the future): taken, with the velocity filters restarted, and counted, so the node never stops
on a stamp. The geometry comes from the ``geometry.*`` parameters (read-only; defaults from
``config/geometry.yaml``, which is also a valid ``--params-file`` for this node); the other
parameters are documented, with their defaults, in ``config/joint_estimator.yaml``.
``velocity.cutoff_hz``, ``velocity.max_gap_s`` and ``diagnostics.min_rate_hz`` may be changed
at run time. A parameter the node does not declare (a typo in a parameter file) stops it at
start-up, naming the key.
"""

from array import array
import math
import sys
from typing import Any

from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import PoseStamped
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
from sensor_msgs.msg import JointState, PointCloud2

from spot_gripper.config import ConfigError, flatten
from spot_gripper.estimation import StampOrderError
from spot_gripper.geometry import (
    KEY_DESCRIPTIONS,
    Geometry,
    default_geometry,
    geometry_from_parameters,
    geometry_parameters,
)
from spot_gripper.joints import ALL_JOINTS
from spot_gripper.marker_estimator import (
    MalformedFrameError,
    MarkerEstimator,
    window_health,
)
from spot_gripper.stamps import stamp_nanoseconds
from spot_gripper.stepping import RateGate
from spot_gripper_ros.diagnostics import DiagnosticsTimer, diagnostic_status
from spot_gripper_ros.messages import joint_state, marker_frame_from_cdr, to_seconds
from spot_gripper_ros.node_main import run_node
from spot_gripper_ros.parameters import reject_undeclared
from spot_gripper_ros.suite_description import (
    BASE_POSE_TOPIC,
    JOINT_STATES_TOPIC,
    MARKERS_TOPIC,
)

NODE_NAME = 'joint_estimator'

_DOUBLE = ParameterType.PARAMETER_DOUBLE
_INTEGER = ParameterType.PARAMETER_INTEGER
_STRING = ParameterType.PARAMETER_STRING
_TYPES = {float: _DOUBLE, int: _INTEGER}
_ARRAY_TYPES = {float: ParameterType.PARAMETER_DOUBLE_ARRAY,
                int: ParameterType.PARAMETER_INTEGER_ARRAY}

#: Run-time changeable parameters -> (low, high) accepted range.
DYNAMIC_RANGES: dict[str, tuple[float, float]] = {
    'velocity.cutoff_hz': (0.01, 200.0),
    'velocity.max_gap_s': (0.001, 60.0),
    'diagnostics.min_rate_hz': (0.0, 1000.0),
}


def _double(description: str, low: float, high: float, read_only: bool) -> ParameterDescriptor:
    return ParameterDescriptor(
        type=_DOUBLE, description=description, read_only=read_only,
        floating_point_range=[FloatingPointRange(from_value=low, to_value=high, step=0.0)])


class JointEstimator(Node):
    """Joint angles (Eqs. 54-64) and filtered velocities from PhaseSpace marker frames.

    The node wires :class:`spot_gripper.marker_estimator.MarkerEstimator` to its topics.
    Keyword arguments go to :class:`rclpy.node.Node` (``context``, ``parameter_overrides``,
    ...), so tests can build it in a private context.
    """

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **kwargs)
        geometry = self._declare_geometry()
        self._declare_parameters()
        reject_undeclared(self)
        value = self._value
        self._frame_id = value('frame_id')
        self._min_rate_hz = value('diagnostics.min_rate_hz')
        self._core = MarkerEstimator(
            geometry, value('joints'), value('velocity.cutoff_hz'), value('velocity.max_gap_s'),
            value('base_pose.min_markers'), value('base_pose.max_residual_m'), self._now_s())

        self.add_on_set_parameters_callback(self._on_set_parameters)
        # one message per topic, its fixed fields set once; a frame fills in the rest
        self._joint_state = joint_state(self._core.joints, [math.nan] * len(self._core.joints))
        self._pose = PoseStamped()
        self._pose.header.frame_id = self._frame_id
        self._base_pose_gate = RateGate(value('base_pose.rate_hz'))
        self._joint_states = self.create_publisher(JointState, JOINT_STATES_TOPIC, 10)
        self._base_pose = self.create_publisher(PoseStamped, BASE_POSE_TOPIC, 10)
        self._diagnostics = DiagnosticsTimer(self, value('diagnostics.period_s'),
                                             self._diagnostic_status)
        self._markers = self.create_subscription(
            PointCloud2, MARKERS_TOPIC, self._on_markers, qos_profile_sensor_data, raw=True)
        self.get_logger().info(
            f'estimating {", ".join(self._core.joints)} from {MARKERS_TOPIC} '
            f'(LED ids {geometry.marker_of_point} for points, base LEDs '
            f'{list(geometry.base_marker_ids)}); velocity cut-off '
            f'{self._core.cutoff_hz:g} Hz')

    # --- set-up ----------------------------------------------------------------------------

    def _value(self, name: str) -> Any:
        return self.get_parameter(name).value

    def _now_s(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _declare(self, name: str, default: Any, descriptor: ParameterDescriptor) -> None:
        try:
            self.declare_parameter(name, default, descriptor)
        except ParameterException as error:
            raise ConfigError(f'parameter {name!r}: {error}') from error

    def _declare_geometry(self) -> Geometry:
        """Declare the read-only ``geometry.*`` parameters and build the geometry from them."""
        defaults = flatten(geometry_parameters(default_geometry()), 'geometry.')
        for name, default in defaults.items():
            if isinstance(default, list):
                kind = _ARRAY_TYPES[type(default[0])]
            else:
                kind = _TYPES[type(default)]
            key = name.split('.')[1]
            self._declare(name, default, ParameterDescriptor(
                type=kind, read_only=True,
                description=KEY_DESCRIPTIONS[key] + ' (config/geometry.yaml)'))
        reject_undeclared(self, 'geometry.')
        nested: dict[str, Any] = {}
        for name in defaults:
            parts = name.split('.')[1:]
            section = nested
            for part in parts[:-1]:
                section = section.setdefault(part, {})
            raw = self._value(name)
            section[parts[-1]] = list(raw) if not isinstance(raw, (int, float, str)) else raw
        return geometry_from_parameters(nested, 'geometry')

    def _declare_parameters(self) -> None:
        self._declare('joints', list(ALL_JOINTS), ParameterDescriptor(
            type=ParameterType.PARAMETER_STRING_ARRAY, read_only=True,
            description=f'joints to publish on {JOINT_STATES_TOPIC}, in order; any of '
                        f'{list(ALL_JOINTS)}'))
        self._declare('frame_id', 'phasespace', ParameterDescriptor(
            type=_STRING, read_only=True,
            description=f'frame_id of {BASE_POSE_TOPIC} (the PhaseSpace table frame)'))
        self._declare('velocity.cutoff_hz', 5.0, _double(
            'cut-off of the first-order low-pass on the joint velocity (Hz)',
            *DYNAMIC_RANGES['velocity.cutoff_hz'], read_only=False))
        self._declare('velocity.max_gap_s', 0.5, _double(
            'a gap between frames longer than this (s) restarts the velocity filter',
            *DYNAMIC_RANGES['velocity.max_gap_s'], read_only=False))
        self._declare('base_pose.min_markers', 3, ParameterDescriptor(
            type=_INTEGER, read_only=True,
            description='fewest tracked base LEDs to fit the base pose from (3 of 4 '
                        'tolerates one lost LED)',
            integer_range=[IntegerRange(from_value=2, to_value=64, step=1)]))
        self._declare('base_pose.max_residual_m', 0.01, _double(
            'reject a base pose fit whose RMS LED residual exceeds this (m)',
            0.0, 10.0, read_only=True))
        self._declare('base_pose.rate_hz', 50.0, _double(
            f'most {BASE_POSE_TOPIC} messages per second of capture time (0 = every frame)',
            0.0, 1000.0, read_only=True))
        self._declare('diagnostics.period_s', 1.0, _double(
            'seconds between status messages on /diagnostics', 0.01, 3600.0, read_only=True))
        self._declare('diagnostics.min_rate_hz', 20.0, _double(
            'WARN on /diagnostics when marker frames arrive slower than this (Hz)',
            *DYNAMIC_RANGES['diagnostics.min_rate_hz'], read_only=False))

    def _on_set_parameters(self, parameters: list[Parameter]) -> SetParametersResult:
        changes: dict[str, float] = {}
        for parameter in parameters:
            if parameter.name not in DYNAMIC_RANGES:
                continue
            low, high = DYNAMIC_RANGES[parameter.name]
            value = parameter.value
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not (
                    low <= value <= high):
                return SetParametersResult(
                    successful=False,
                    reason=f'{parameter.name} must be a number in [{low}, {high}], '
                           f'got {value!r}')
            if parameter.name != 'diagnostics.min_rate_hz' and value <= 0.0:
                return SetParametersResult(
                    successful=False, reason=f'{parameter.name} must be > 0, got {value!r}')
            changes[parameter.name] = float(value)
        if 'velocity.cutoff_hz' in changes:
            self._core.cutoff_hz = changes['velocity.cutoff_hz']
        if 'velocity.max_gap_s' in changes:
            self._core.max_gap_s = changes['velocity.max_gap_s']
        if 'diagnostics.min_rate_hz' in changes:
            self._min_rate_hz = changes['diagnostics.min_rate_hz']
        for name, value in changes.items():
            self.get_logger().info(f'{name} set to {value:g}')
        return SetParametersResult(successful=True)

    # --- frames ----------------------------------------------------------------------------

    @property
    def geometry(self) -> Geometry:
        """Return the geometry the node uses."""
        return self._core.geometry

    @property
    def counters(self) -> dict[str, int]:
        """Return the counters since start: frames, malformed, out_of_order, base_lost, ...

        ... and time_base_changes.
        """
        totals = self._core.totals
        return {'frames': totals.frames, 'malformed': totals.malformed,
                'out_of_order': totals.out_of_order, 'base_lost': totals.base_lost,
                'time_base_changes': totals.time_base_changes}

    def _on_markers(self, data: bytes) -> None:
        try:
            stamp, ids, cond, xyz = marker_frame_from_cdr(data)
        except ValueError as error:
            self._core.reject_malformed()
            self._dropped_malformed(error)
            return
        try:
            estimate = self._core.estimate(to_seconds(stamp), ids, cond, xyz)
        except MalformedFrameError as error:
            self._dropped_malformed(error)
            return
        except StampOrderError as error:
            self.get_logger().warning(
                f'dropped a marker frame: {error} (a restarted or second marker source?)',
                throttle_duration_sec=5.0)
            return
        if estimate.new_time_base:
            self.get_logger().warning(
                'marker stamps stepped back for good: a new time base from '
                f'{estimate.stamp_s:.6f} s', throttle_duration_sec=5.0)
        state = self._joint_state
        state.header.stamp = stamp
        state.position = array('d', estimate.positions.values())
        state.velocity = array('d', estimate.velocities.values())
        self._joint_states.publish(state)
        base = estimate.base
        if base.valid and self._base_pose_gate.due(stamp_nanoseconds(stamp)):
            self._publish_base_pose(base.x, base.y, base.yaw, stamp)
        if estimate.untracked:
            self.get_logger().warning(f'untracked LED(s) {list(estimate.untracked)}',
                                      throttle_duration_sec=5.0)

    def _publish_base_pose(self, x: float, y: float, yaw: float, stamp: Any) -> None:
        """Publish p0 = (x, y) at z = 0 and the yaw as a rotation about z."""
        pose = self._pose
        pose.header.stamp = stamp
        pose.pose.position.x = x
        pose.pose.position.y = y
        pose.pose.orientation.w = math.cos(yaw / 2.0)
        pose.pose.orientation.z = math.sin(yaw / 2.0)
        self._base_pose.publish(pose)

    def _dropped_malformed(self, error: ValueError) -> None:
        self.get_logger().warning(f'dropped a malformed marker frame: {error}',
                                  throttle_duration_sec=5.0)

    # --- diagnostics -----------------------------------------------------------------------

    def _diagnostic_status(self) -> DiagnosticStatus:
        window = self._core.take_window(self._now_s())
        health = window_health(self._core, window, self._min_rate_hz, MARKERS_TOPIC)
        return diagnostic_status(f'{self.get_name()}: joint estimation', 'phasespace',
                                 health.level, health.message, health.values)


def main(args: list[str] | None = None) -> None:
    """Run the ``joint_estimator`` node."""
    sys.exit(run_node(JointEstimator, args, NODE_NAME))
