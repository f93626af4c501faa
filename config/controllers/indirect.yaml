# joint_controller parameters: the indirect adaptive controller.
# Use: joint_controller --ros-args --params-file config/controllers/indirect.yaml
#  or: spot-gripper simulate --controller indirect --params config/controllers/indirect.yaml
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
      type: indirect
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
      indirect:                   # paper Sec. V.B.4, Eqs. 7-25
        k1: 2.0
        k2: 1.0
        delta: [0.005, 0.005, 0.005]
        sigma: [0.01, 0.01, 0.01]
        epsilon: 0.05
        alpha: 1.0
        edot_term: none           # none | filtered | raw: the -de/dt/alpha term of Eq. 20
        edot_tau: 2.0             # s, for edot_term: filtered (must be slow: 0.5 s rings)
        eq24_leakage: chi2        # chi2 (corrected) | chi1 (Eq. 24 as printed)
        initial_estimates: [1.0, 1.0, 0.0]   # chi1_hat, chi2_hat, D_hat (rad)
        chi_min: 0.05
        chi_max: 20.0
        disturbance_max: 1.0      # rad
        integral_limit: 10.0      # rad s
