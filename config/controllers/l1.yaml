# joint_controller parameters: the L1 adaptive controller.
# Use: joint_controller --ros-args --params-file config/controllers/l1.yaml
#  or: spot-gripper simulate --controller l1 --params config/controllers/l1.yaml
# Only this law's section is written here: the other laws take their defaults (the paper's
# gains), so the law can be switched at run time (`ros2 param set /joint_controller
# left_proximal.type pid`) and a gain is written in one place; `ros2 param describe
# /joint_controller <name>` and `joint_controller --help` list every key and its default.
# Angles in radians; the command is the CSTM input as a joint-equivalent angle. Missing keys
# take their defaults.
/**:
  ros__parameters:
    joints: [left_proximal]
    enabled: true                 # global ON/OFF; off passes the reference through
    debug: false                  # true: ~/<joint>/state topics
    diagnostics_period: 1.0       # s
    left_proximal:
      type: l1
      enabled: true
      limits:
        command_min: -1.75        # rad (about -100 deg); the actuator bank clamps again
        command_max: 0.5          # rad
        command_rate_max: 5.0     # rad/s (> 0, at most 10): every command, the first included
        max_dt: 0.5               # s; a longer gap between measurements holds the command
        state_timeout_s: 0.25     # s; no actuator_bank/state this long: commands not followed
        lag_max: 0.3              # rad; the servo this far from the command ...
        lag_time_s: 0.5           # s; ... this long: commands not followed (the law stops and
                                  # starts again where the servo holds)
      supervisor:                 # the law watched; a trip switches to the fallback, latched
        enabled: true             # false: nothing trips
        armed: true               # a trip sets false; re-arm: ~/<joint>/rearm or set true
        fallback: pid             # pid: an adaptive law hands over to the pid section (the
                                  # paper's PID); a pid or none law holds | hold: always holds
        error_max: 0.35           # rad (20 deg): |error| beyond it ...
        error_time_s: 6.0         # s; ... this long trips (twice the slowest preset's 2.8 s)
        swing_min: 0.035          # rad (2 deg): error swings across zero beyond it count ...
        swing_window_s: 2.0       # s; ... each within this of the last; one swing at least
        swing_growth: 0.8         # this share of both swings before it trips
        swing_overshoot: 0.25     # a step overshot by more than this share of it ...
        swing_third: 0.93         # ... trips on its third swing reaching this share of that
        limited_time_s: 1.0       # s; every command cut by the limits this long trips
        pinned_time_s: 10.0       # s; an estimate at its bound this long trips
        range_margin: 0.26        # rad (15 deg) outside [command_min, command_max] ...
        range_time_s: 0.2         # s; ... this long trips (one bad marker fit does not)
      l1:                         # paper Sec. V.B.5, Eqs. 26-46, D(s) = 1/s
        gamma: 2.5                # adaptation rate Gamma
        k: 1.0
        order: 1                  # 1: the angle; 2: angle and velocity
        settling_time: 2.0        # t_s (s)
        psi: 0.1111111111111111   # 1/9; second pole -4/(t_s psi), order 2 only
        input_gain_min: 0.5       # gamma_l
        input_gain_max: 5.0       # gamma_u
        input_gain_initial: 1.0
        theta_max: 1.0            # |theta_hat_i| bound; L = order * theta_max
        sigma_max: 2.0            # Delta_o
        projection_epsilon: 0.1
        q: 1.0                    # Q = q I
        velocity_tau: 0.05        # s, order 2 only
        allow_unstable: false     # refuse a configuration with ||G||_L1 L >= 1
