"""The ``joint_estimator`` node: marker frames -> joint angles, velocities and base pose.

Subscribes ``phasespace/markers`` (``sensor_msgs/PointCloud2``, one message per PhaseSpace
frame; best-effort, so it matches best-effort and reliable publishers). For each frame it fits
the base pose to the base LEDs, evaluates paper Eqs. 54-64 (:mod:`spot_gripper.kinematics`),
filters joint velocities on the frames' capture stamps (:mod:`spot_gripper.estimation`) and
publishes

- ``joint_states`` (``sensor_msgs/JointState``): the ``joints`` parameter's joints, position
  (rad) and filtered velocity (rad/s), stamped with the marker frame's stamp; a joint whose
  LEDs are untracked is NaN (position and velocity), never a stale value;
- ``spot/base_pose`` (``geometry_msgs/PoseStamped``): p0 = (x0, y0) at z = 0 and the yaw as
  a rotation about z, in ``frame_id``; not published for a frame whose base LEDs are too few
  to fit (the diagnostics count those frames);
- ``/diagnostics`` every ``diagnostics.period_s``: frame rate (arrivals on the node clock,
  and from the capture stamps), frames received, untracked LEDs by id, malformed and
  out-of-order frames; WARN when LEDs are untracked, frames are malformed or the rate is
  below ``diagnostics.min_rate_hz``.

A malformed cloud (wrong fields, wrong size, an LED id twice) and a frame whose stamp is not
after the previous one are counted and dropped; a few out-of-order frames in a row that are in
order among themselves are a new time base (a restarted clock, or one stamp before them far in
the future): taken, with the velocity filters restarted, and counted, so the node never stops
on a stamp. The geometry comes from the ``geometry.*``
parameters (read-only; defaults from ``config/geometry.yaml``, which is also a valid
``--params-file`` for this node); the other parameters are documented, with their defaults, in
``config/joint_estimator.yaml``. ``velocity.cutoff_hz``, ``velocity.max_gap_s`` and
``diagnostics.min_rate_hz`` may be changed at run time. A parameter the node does not declare
(a typo in a parameter file) stops it at start-up, naming the key.
"""

from collections import Counter
import math
import sys
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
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
from spot_gripper.estimation import JointVelocityEstimator, StampOrderError
from spot_gripper.geometry import (
    KEY_DESCRIPTIONS,
    Geometry,
    default_geometry,
    geometry_from_parameters,
    geometry_parameters,
)
from spot_gripper.joints import ALL_JOINTS
from spot_gripper.kinematics import joint_angles, points_from_markers
from spot_gripper_ros.messages import joint_state, marker_arrays, to_seconds
from spot_gripper_ros.node_main import run_node
from spot_gripper_ros.parameters import reject_undeclared

NODE_NAME = 'joint_estimator'
MARKER_TOPIC = 'phasespace/markers'
JOINT_STATE_TOPIC = 'joint_states'
BASE_POSE_TOPIC = 'spot/base_pose'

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


def _pose(x: float, y: float, yaw: float, stamp: Any, frame_id: str) -> PoseStamped:
    msg = PoseStamped()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.pose.position.x = x
    msg.pose.position.y = y
    msg.pose.position.z = 0.0
    msg.pose.orientation.w = math.cos(yaw / 2.0)
    msg.pose.orientation.z = math.sin(yaw / 2.0)
    return msg


class JointEstimator(Node):
    """Joint angles (Eqs. 54-64) and filtered velocities from PhaseSpace marker frames.

    Keyword arguments go to :class:`rclpy.node.Node` (``context``, ``parameter_overrides``,
    ...), so tests can build it in a private context.
    """

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **kwargs)
        self._geometry = self._declare_geometry()
        self._declare_parameters()
        reject_undeclared(self)
        value = self._value
        self._joints = self._check_joints(value('joints'))
        self._frame_id = value('frame_id')
        self._min_base_markers = value('base_pose.min_markers')
        if self._min_base_markers > len(self._geometry.base_markers):
            raise ConfigError(
                f"parameter 'base_pose.min_markers' is {self._min_base_markers}, but the "
                f'geometry has only {len(self._geometry.base_markers)} base LEDs')
        self._max_base_residual = value('base_pose.max_residual_m')
        self._min_rate_hz = value('diagnostics.min_rate_hz')
        self._velocity = JointVelocityEstimator(
            self._joints, value('velocity.cutoff_hz'), value('velocity.max_gap_s'))

        # counters since start, and the diagnostics window's
        self._frames = 0
        self._malformed = 0
        self._out_of_order = 0
        self._base_lost = 0
        self._untracked_total: Counter[int] = Counter()
        self._window = self._new_window()
        self._last_untracked: tuple[int, ...] = ()

        self.add_on_set_parameters_callback(self._on_set_parameters)
        self._joint_states = self.create_publisher(JointState, JOINT_STATE_TOPIC, 10)
        self._base_pose = self.create_publisher(PoseStamped, BASE_POSE_TOPIC, 10)
        self._diagnostics = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self._markers = self.create_subscription(
            PointCloud2, MARKER_TOPIC, self._on_markers, qos_profile_sensor_data)
        self._diagnostics_timer = self.create_timer(value('diagnostics.period_s'),
                                                    self._publish_diagnostics)
        self.get_logger().info(
            f'estimating {", ".join(self._joints)} from {MARKER_TOPIC} '
            f'(LED ids {self._geometry.marker_of_point} for points, base LEDs '
            f'{list(self._geometry.base_marker_ids)}); velocity cut-off '
            f'{self._velocity.cutoff_hz:g} Hz')

    # --- set-up ----------------------------------------------------------------------------

    def _value(self, name: str) -> Any:
        return self.get_parameter(name).value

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
            description=f'joints to publish on {JOINT_STATE_TOPIC}, in order; any of '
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
        self._declare('diagnostics.period_s', 1.0, _double(
            'seconds between status messages on /diagnostics', 0.01, 3600.0, read_only=True))
        self._declare('diagnostics.min_rate_hz', 20.0, _double(
            'WARN on /diagnostics when marker frames arrive slower than this (Hz)',
            *DYNAMIC_RANGES['diagnostics.min_rate_hz'], read_only=False))

    @staticmethod
    def _check_joints(names: Any) -> tuple[str, ...]:
        names = tuple(names)
        unknown = [n for n in names if n not in ALL_JOINTS]
        if unknown:
            raise ConfigError(f"parameter 'joints': unknown joint(s) {unknown}; expected "
                              f'some of {list(ALL_JOINTS)}')
        if not names or len(set(names)) != len(names):
            raise ConfigError(f"parameter 'joints' must list distinct joints, got {list(names)}")
        return names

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
            self._velocity.cutoff_hz = changes['velocity.cutoff_hz']
        if 'velocity.max_gap_s' in changes:
            self._velocity.max_gap_s = changes['velocity.max_gap_s']
        if 'diagnostics.min_rate_hz' in changes:
            self._min_rate_hz = changes['diagnostics.min_rate_hz']
        for name, value in changes.items():
            self.get_logger().info(f'{name} set to {value:g}')
        return SetParametersResult(successful=True)

    # --- frames ----------------------------------------------------------------------------

    @property
    def geometry(self) -> Geometry:
        """Return the geometry the node uses."""
        return self._geometry

    @property
    def counters(self) -> dict[str, int]:
        """Return the counters since start: frames, malformed, out_of_order, base_lost, ...

        ... and time_base_changes.
        """
        return {'frames': self._frames, 'malformed': self._malformed,
                'out_of_order': self._out_of_order, 'base_lost': self._base_lost,
                'time_base_changes': self._velocity.time_base_changes}

    def _on_markers(self, msg: PointCloud2) -> None:
        self._window['frames'] += 1
        try:
            ids, cond, xyz = marker_arrays(msg)
            frame = points_from_markers(ids, cond, xyz, self._geometry, self._min_base_markers,
                                        self._max_base_residual)
        except ValueError as error:
            self._malformed += 1
            self._window['malformed'] += 1
            self.get_logger().warning(f'dropped a malformed marker frame: {error}',
                                      throttle_duration_sec=5.0)
            return
        stamp_s = to_seconds(msg.header.stamp)
        angles = joint_angles(frame.points, frame.base.yaw, self._geometry)
        changes = self._velocity.time_base_changes
        try:
            velocities = self._velocity.update(stamp_s, angles)
        except StampOrderError as error:
            self._out_of_order += 1
            self._window['out_of_order'] += 1
            self.get_logger().warning(
                f'dropped a marker frame: {error} (a restarted or second marker source?)',
                throttle_duration_sec=5.0)
            return
        if self._velocity.time_base_changes != changes:
            self._window['time_base_changes'] += 1
            self._window['stamps'].clear()
            self.get_logger().warning(
                f'marker stamps stepped back for good: a new time base from {stamp_s:.6f} s',
                throttle_duration_sec=5.0)
        self._frames += 1
        self._window['stamps'].append(stamp_s)
        self._joint_states.publish(joint_state(
            self._joints, [angles[n] for n in self._joints],
            [velocities[n] for n in self._joints], stamp=msg.header.stamp))
        if frame.base.valid:
            self._base_pose.publish(_pose(frame.base.x, frame.base.y, frame.base.yaw,
                                          msg.header.stamp, self._frame_id))
        else:
            self._base_lost += 1
            self._window['base_lost'] += 1
        self._last_untracked = frame.untracked
        self._untracked_total.update(frame.untracked)
        self._window['untracked'].update(frame.untracked)
        if frame.untracked:
            self.get_logger().warning(f'untracked LED(s) {list(frame.untracked)}',
                                      throttle_duration_sec=5.0)

    # --- diagnostics -----------------------------------------------------------------------

    def _new_window(self) -> dict[str, Any]:
        return {'start_ns': self.get_clock().now().nanoseconds, 'frames': 0, 'malformed': 0,
                'out_of_order': 0, 'base_lost': 0, 'time_base_changes': 0,
                'untracked': Counter(), 'stamps': []}

    def _publish_diagnostics(self) -> None:
        window, self._window = self._window, self._new_window()
        elapsed = (self._window['start_ns'] - window['start_ns']) * 1e-9
        rate = window['frames'] / elapsed if elapsed > 0.0 else 0.0
        status = DiagnosticStatus(name=f'{self.get_name()}: joint estimation',
                                  hardware_id='phasespace', level=DiagnosticStatus.OK)
        problems = []
        if window['frames'] == 0:
            problems.append(f'no marker frames on {MARKER_TOPIC}')
        elif rate < self._min_rate_hz:
            problems.append(f'frame rate {rate:.1f} Hz below {self._min_rate_hz:g} Hz')
        if window['untracked']:
            problems.append(f'untracked LED(s) {sorted(window["untracked"])}')
        if window['malformed']:
            problems.append(f'{window["malformed"]} malformed frame(s) dropped')
        if window['out_of_order']:
            problems.append(f'{window["out_of_order"]} out-of-order frame(s) dropped')
        if window['time_base_changes']:
            problems.append(f'{window["time_base_changes"]} new time base(s) of the stamps')
        if window['base_lost']:
            problems.append(f'base pose lost in {window["base_lost"]} frame(s)')
        if problems:
            status.level = DiagnosticStatus.WARN
            status.message = '; '.join(problems)
        else:
            status.message = f'{rate:.1f} frames/s'
        stamps = window['stamps']
        span = stamps[-1] - stamps[0] if len(stamps) > 1 else 0.0
        capture_rate = (len(stamps) - 1) / span if span > 0.0 else math.nan
        values: dict[str, Any] = {
            'frame_rate_hz': f'{rate:.2f}',
            'capture_rate_hz': '' if math.isnan(capture_rate) else f'{capture_rate:.2f}',
            'frames_received': self._frames + self._malformed + self._out_of_order,
            'frames_estimated': self._frames,
            'malformed_frames': self._malformed,
            'out_of_order_frames': self._out_of_order,
            'time_base_changes': self._velocity.time_base_changes,
            'base_pose_lost_frames': self._base_lost,
            'untracked_now': ' '.join(str(i) for i in self._last_untracked),
        }
        for marker in self._geometry.marker_ids:
            values[f'untracked_frames.{marker}'] = self._untracked_total[marker]
        status.values = [KeyValue(key=k, value=str(v)) for k, v in values.items()]
        array = DiagnosticArray(status=[status])
        array.header.stamp = self.get_clock().now().to_msg()
        self._diagnostics.publish(array)


def main(args: list[str] | None = None) -> None:
    """Run the ``joint_estimator`` node."""
    sys.exit(run_node(JointEstimator, args, NODE_NAME))
