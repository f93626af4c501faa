# The reference trajectories of the paper's Table 2 (spot_gripper.maneuvers), for the maneuver
# node and `spot-gripper simulate`. Gripper angles are positive in the closing direction, so
# -45 deg and -70 deg are opened positions (the paper's values, used as printed).
/**:
  ros__parameters:
    kind: hold                       # hold | sine
    joints: [left_proximal]          # the joints that follow; the others hold initial_deg
    publish_rate_hz: 50.0
    start_s: 20.0                    # r = initial for t < start_s; controller on at start_s
    duration_s: 500.0                # end of the experiment
    initial_deg: 0.0
    upper_deg: -45.0                 # transient phase between upper and lower
    lower_deg: -70.0
    speed_deg_s: 5.0                 # "oscillations ... at a frequency of 5 deg/s"
    speed_meaning: angular_frequency # angular_frequency (sinusoid, 72 s period) | ramp_rate
    transient_cycles: 4              # hold: whole cycles before the steady state
    steady_deg: -45.0                # hold: the steady-state reference
