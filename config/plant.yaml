# The simulated gripper (spot_gripper.plant), read by `spot-gripper simulate` and by the
# mock_hardware node. Calibrated so that, with no control, the left-proximal joint shows the
# paper's uncontrolled behaviour (Sec. V.B.2): max error ~5 deg / lag ~2.5 s (straight arm, hold),
# ~9 deg / ~3.8 s (bent arm, hold), mean error up to ~18 deg (moving arm, sine).
# Gripper angles are positive in the closing direction; tendon displacements in mm.
/**:
  ros__parameters:
    plant:
      seed: 0                      # default seed of the noise and trial variation
      moment_arm_mm: 10.0          # tendon mm per joint radian (winch and joint alike)
      servo:                       # MX-28 position loop, joint-equivalent angles
        time_constant_s: 0.03
        rate_limit_deg_s: 300.0
        min_deg: -150.0
        max_deg: 150.0
      link:                        # the link's response to the tendon
        natural_frequency_rad_s: 10.0
        damping_ratio: 0.7
      straight:                    # arm straight: least sheath bend, least friction
        alpha1: 0.955              # Bouc-Wen shape (paper Eqs. 1-3), x in mm
        alpha2: 0.978
        A: -0.8745
        nu: 5.034
        delta: 0.1452
        play_deg: 2.5              # total width of the output dead band
      bent:                        # arm fully bent: most friction
        alpha1: 0.90
        alpha2: 0.945
        A: -0.8745
        nu: 5.034
        delta: 0.25
        play_deg: 5.0
      bent_arm_deg: 90.0           # shoulder = elbow = wrist angle of the bent arm
      moving:                      # all three arm joints sweep low -> high -> low
        low_deg: 0.0
        high_deg: 90.0
        period_s: 40.0
        start_s: 20.0
        path_length_mm_per_rad: 0.7   # tendon released at the output per rad of total bend
        play_reduction: 0.6           # dead zones shrink while the sheath is shaken
        jitter_deg: 0.3               # link jitter at full sweep speed (std)
        jitter_bandwidth_hz: 2.0
      measurement:                 # PhaseSpace-like joint angles
        noise_deg: 0.1
        latency_s: 0.02            # s, capture to measurement (one sample at 50 Hz)
      variation:                   # what differs between trials
        play_fraction: 0.1         # relative std of the play
        zeta0_mm: 0.1              # initial hysteresis state, uniform in +-this
        zero_offset_deg: 0.3       # std of the joint's zero after start-up (pretension)
      spring:                      # the joints' torsion springs
        rest_deg: -90.0            # where the spring is relaxed (fully open)
        load_per_rad: 0.3          # servo load (actuator_bank/state effort) per rad
        nominal_deg: -57.5         # where the play is as given above
        play_exponent: 0.5         # dead band ~ (spring torque)^-exponent; 0 = constant
