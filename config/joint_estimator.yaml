# joint_estimator: phasespace/markers -> joint_states, spot/base_pose, /diagnostics.
# Use: joint_estimator --ros-args --params-file config/geometry.yaml \
#                                 --params-file config/joint_estimator.yaml
# (geometry.yaml holds the geometry.* parameters; the values below are also the defaults, so
# geometry.yaml alone is enough.)
/**:
  ros__parameters:
    # joints published on joint_states, in this order
    joints: [shoulder, elbow, wrist, left_proximal, left_distal, right_proximal, right_distal]
    frame_id: phasespace        # frame_id of spot/base_pose
    velocity:
      cutoff_hz: 5.0            # first-order low-pass on the backward difference; dynamic
      max_gap_s: 0.5            # a longer gap between a joint's angles restarts its filter
    base_pose:
      min_markers: 3            # base LEDs needed to fit the pose: 3 of 4 survives one loss
      max_residual_m: 0.01      # RMS LED misfit above this rejects the fit (a reflection?)
      rate_hz: 50.0             # most spot/base_pose per second of capture time (0: every frame)
    diagnostics:
      period_s: 1.0
      min_rate_hz: 20.0         # WARN below this frame rate (the paper streamed at 50 Hz)
