# Geometry of the SPOT arm and gripper as the PhaseSpace LEDs see it (paper Sec. V.A.2,
# Figs. 8-9, Table 1), and which LED id sits on which point of the kinematic model.
#
# The file is in --params-file form for the joint_estimator node; the core reads the same
# section (spot_gripper.geometry.load_geometry), and so does the mock hardware.
#
# Points (paper numbering): p0 base reference point, p1 shoulder joint, p2 elbow LED (on the
# elbow axis), p3 forearm LED, p4 wrist joint (l1 beyond p3 along the forearm), p5 palm LED,
# p6 / p9 left / right proximal joint (l2 from p5 at +/- beta1 to the wrist link),
# p7 / p10 left / right distal joint LED, p8 / p11 left / right fingertip LED.
/**:
  ros__parameters:
    geometry:
      # --- Table 1 (measured on the hardware) -------------------------------------------
      l0_mm: 230.4          # p0 -> p1, at beta0 to the base x axis
      l1_mm: 38.35          # p3 -> p4, along the forearm
      l2_mm: 34.27          # p5 -> p6 and p5 -> p9
      beta0_deg: 68.3       # direction of p0 -> p1 in the base frame
      beta1_deg: 57.0       # p5 -> p6 / p5 -> p9 at +/- beta1 to the wrist link
      beta2_deg: 10.0       # inward bend of a distal link at zero distal angle
      # --- Link lengths the paper does not give ------------------------------------------
      # Only the forward model (mock hardware, tests) uses these; the inverse (joint angles
      # from markers) needs directions only. Values are believable for the SPOT arm (links
      # of a few tenths of a metre on a 0.3 m platform) and a finger of about 0.1 m; measure
      # them on the hardware before using the mock for anything quantitative.
      upper_arm_mm: 180.0   # p1 -> p2, shoulder joint to elbow LED
      forearm_mm: 150.0     # p2 -> p3, elbow to forearm LED
      wrist_link_mm: 50.0   # p4 -> p5, wrist joint to palm LED
      proximal_link_mm: 55.0  # p6 -> p7 and p9 -> p10, proximal joint to distal joint LED
      distal_link_mm: 45.0    # p7 -> p8 and p10 -> p11, distal joint to fingertip LED
      # --- LED ids -----------------------------------------------------------------------
      # One PhaseSpace LED id per measured point of the model.
      point_marker_ids:
        p2: 4
        p3: 5
        p5: 6
        p7: 7
        p8: 8
        p10: 9
        p11: 10
      # The four base LEDs at the platform corners, in the base frame (origin p0, x axis at
      # base yaw 0): the estimator fits the base pose (x0, y0, yaw) to them. Same order in
      # the three lists.
      base_marker_ids: [0, 1, 2, 3]
      base_marker_x_mm: [150.0, -150.0, -150.0, 150.0]
      base_marker_y_mm: [150.0, 150.0, -150.0, -150.0]
