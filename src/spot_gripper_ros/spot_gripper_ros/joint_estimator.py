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
(:func:`spot_gripper_ros.marker_messages.marker_frame_from_cdr`; anything but the marker layout is
deserialised and read as a message). A malformed cloud (wrong fields, wrong size, an LED id
twice, bytes that are no PointCloud2, a stamp that is not a time: negative seconds) and a
frame whose stamp is not after the previous one are counted and dropped; a few out-of-order
frames in a row that are in order among themselves are a new time base (a restarted clock,
or one stamp before them far in the future): taken, with the velocity filters restarted, and
counted, so the node never stops on a stamp. A ``/clock`` that is not a time is dropped and
counted (:class:`spot_gripper_ros.clock_guard.ClockGuard`, WARN on ``/diagnostics``). The
geometry comes from the ``geometry.*`` parameters (read-only; defaults from
``config/geometry.yaml``, which is also a valid ``--params-file`` for this node); the other
parameters are documented, with their defaults, in ``config/joint_estimator.yaml``.
``velocity.cutoff_hz``, ``velocity.max_gap_s`` and ``diagnostics.min_rate_hz`` may be changed
at run time. A parameter the node does not declare (a typo in a parameter file) stops it at
start-up, naming the key.
"""

import math
import sys
from typing import Any

from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import PoseStamped
from rclpy.node import Node
from sensor_msgs.msg import JointState, PointCloud2

from spot_gripper.estimation import StampOrderError
from spot_gripper.geometry import Geometry
from spot_gripper.marker_estimator import (
    JOINT_ESTIMATOR_SCHEMA,
    MalformedFrameError,
    estimator_from_values,
    window_health,
)
from spot_gripper.stamps import is_time, stamp_nanoseconds
from spot_gripper.stepping import RateGate
from spot_gripper_ros import endpoints
from spot_gripper_ros.clock_guard import ClockGuard
from spot_gripper_ros.diagnostics import DiagnosticsTimer, diagnostic_status
from spot_gripper_ros.log_gate import log_gate
from spot_gripper_ros.marker_messages import marker_frame_from_cdr
from spot_gripper_ros.messages import SerializedJointState, to_seconds
from spot_gripper_ros.node_main import run_node
from spot_gripper_ros.parameters import DeclaredParameters
from spot_gripper_ros.suite_description import (
    BASE_POSE_TOPIC,
    JOINT_STATES_TOPIC,
    MARKERS_TOPIC,
)

NODE_NAME = 'joint_estimator'


class JointEstimator(Node):
    """Joint angles (Eqs. 54-64) and filtered velocities from PhaseSpace marker frames.

    The node wires :class:`spot_gripper.marker_estimator.MarkerEstimator` to its topics; its
    parameters are :data:`spot_gripper.marker_estimator.JOINT_ESTIMATOR_SCHEMA`.
    Keyword arguments go to :class:`rclpy.node.Node` (``context``, ``parameter_overrides``,
    ...), so tests can build it in a private context.
    """

    SCHEMA = JOINT_ESTIMATOR_SCHEMA

    #: ``joint_states`` serialized (positions and velocities written in place), made at the
    #: first frame
    _states: SerializedJointState | None = None

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **kwargs)
        self._clock_guard = ClockGuard(self)
        self._reported_clock_drops = 0
        parameters = DeclaredParameters(self, JOINT_ESTIMATOR_SCHEMA,
                                        apply=self._apply_parameters)
        self._core = estimator_from_values(parameters.values, self._now_s())
        self._frame_id = parameters['frame_id']
        self._min_rate_hz = parameters['diagnostics.min_rate_hz']
        geometry = self._core.geometry

        # the pose message's fixed fields set once, a frame fills in the rest (joint_states:
        # a serialized template, made at the first frame)
        self._pose = PoseStamped()
        self._pose.header.frame_id = self._frame_id
        self._base_pose_gate = RateGate(parameters['base_pose.rate_hz'])
        self._joint_states = endpoints.publisher(self, NODE_NAME, JOINT_STATES_TOPIC, JointState)
        self._base_pose = endpoints.publisher(self, NODE_NAME, BASE_POSE_TOPIC, PoseStamped)
        self._diagnostics = DiagnosticsTimer(self, parameters['diagnostics.period_s'],
                                             self._diagnostic_status)
        self._markers = endpoints.subscription(self, NODE_NAME, MARKERS_TOPIC, PointCloud2,
                                               self._on_markers, raw=True)
        self.get_logger().info(
            f'estimating {", ".join(self._core.joints)} from {MARKERS_TOPIC} '
            f'(LED ids {geometry.marker_of_point} for points, base LEDs '
            f'{list(geometry.base_marker_ids)}); velocity cut-off '
            f'{self._core.cutoff_hz:g} Hz')

    # --- set-up ----------------------------------------------------------------------------

    def _now_s(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _apply_parameters(self, changed: set[str], values: dict[str, Any]) -> None:
        if 'velocity.cutoff_hz' in changed:
            self._core.cutoff_hz = values['velocity.cutoff_hz']
        if 'velocity.max_gap_s' in changed:
            self._core.max_gap_s = values['velocity.max_gap_s']
        if 'diagnostics.min_rate_hz' in changed:
            self._min_rate_hz = values['diagnostics.min_rate_hz']
        for name in sorted(changed):
            self.get_logger().info(f'{name} set to {values[name]:g}')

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
        if not is_time(stamp):
            self._core.reject_malformed()
            self._dropped_malformed(ValueError(
                f'its stamp {stamp.sec} s {stamp.nanosec} ns is not a time'))
            return
        try:
            estimate = self._core.estimate(to_seconds(stamp), ids, cond, xyz)
        except MalformedFrameError as error:
            self._dropped_malformed(error)
            return
        except StampOrderError as error:
            gate = log_gate(self, 'stamp_order', 5.0)
            if gate.open():
                gate.record(self.get_logger().warning(
                    f'dropped a marker frame: {error} (a restarted or second marker source?)',
                    throttle_duration_sec=5.0))
            return
        if estimate.new_time_base:
            self.get_logger().warning(
                'marker stamps stepped back for good: a new time base from '
                f'{estimate.stamp_s:.6f} s', throttle_duration_sec=5.0)
        states = self._states
        if states is None:
            states = self._states = SerializedJointState(self._core.joints,
                                                         with_velocities=True)
        self._joint_states.publish(states.serialize(
            stamp, tuple(estimate.positions.values()), tuple(estimate.velocities.values())))
        base = estimate.base
        if base.valid and self._base_pose_gate.due(stamp_nanoseconds(stamp)):
            self._publish_base_pose(base.x, base.y, base.yaw, stamp)
        if estimate.untracked:
            gate = log_gate(self, 'untracked', 5.0)  # an occluded LED: every frame
            if gate.open():
                gate.record(self.get_logger().warning(
                    f'untracked LED(s) {list(estimate.untracked)}', throttle_duration_sec=5.0))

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
        gate = log_gate(self, 'malformed', 5.0)
        if gate.open():
            gate.record(self.get_logger().warning(f'dropped a malformed marker frame: {error}',
                                                  throttle_duration_sec=5.0))

    # --- diagnostics -----------------------------------------------------------------------

    def _diagnostic_status(self) -> DiagnosticStatus:
        window = self._core.take_window(self._now_s())
        health = window_health(self._core, window, self._min_rate_hz, MARKERS_TOPIC)
        level, message = health.level, health.message
        dropped = self._clock_guard.dropped
        if dropped > self._reported_clock_drops:
            level = 'warn' if level == 'ok' else level
            message += (f'; {dropped - self._reported_clock_drops} /clock messages not a '
                        'time dropped')
            self._reported_clock_drops = dropped
        return diagnostic_status(f'{self.get_name()}: joint estimation', 'phasespace',
                                 level, message, {**health.values, 'dropped_clock': dropped})


def main(args: list[str] | None = None) -> None:
    """Run the ``joint_estimator`` node."""
    sys.exit(run_node(JointEstimator, args, NODE_NAME))
