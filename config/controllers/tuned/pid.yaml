# joint_controller parameters: the pid law tuned on the simulated plant by
#   spot-gripper tune --controller pid --seeds 10 --validation-seeds 10 --rounds 64 --search-seed 0 --out config/controllers/tuned/pid.yaml
# Tuned gains are a starting point for the hardware, found on a model: check them on
# the robot (experiment, analyze) before relying on them.
# Use: joint_controller --ros-args --params-file <this file>; keys as in pid.yaml.
# commit d9a04fe05367; plant config/plant.yaml sha256 c86c6faa4c9000f0
# searched: kp [0.1, 5], ki [0.05, 10], kd [0.002, 1], derivative_tau [0.02, 0.6]
# search seeds 100-109 (perturbed plants), x straight, bent, moving; 1057 sets scored
# objective (worst of max|e| deg + 3 lag s + RMS deg): search paper 10.101 tuned 3.029; unseen seeds paper 9.986 tuned 2.983
# validation, nominal plant, seeds 1000-1009 (per-trial mean; mean trajectory in brackets):
#   straight: paper max 1.65 (1.38) deg, lag 1.175 (1.175) s; tuned max 0.62 (0.29) deg, lag 0.145 (0.145) s
#   bent: paper max 2.16 (1.82) deg, lag 1.270 (1.270) s; tuned max 0.71 (0.30) deg, lag 0.154 (0.153) s
#   moving: paper max 3.32 (2.91) deg, lag 1.217 (1.217) s; tuned max 1.16 (0.56) deg, lag 0.151 (0.151) s
/**:
  ros__parameters:
    joints: [left_proximal]
    enabled: true                 # global ON/OFF; off passes the reference through
    debug: false                  # true: ~/<joint>/state topics
    diagnostics_period: 1.0       # s
    left_proximal:
      type: pid
      enabled: true
      limits:
        command_min: -1.75        # rad (about -100 deg); the actuator bank clamps again
        command_max: 0.5          # rad
        command_rate_max: 5.0     # rad/s, 0 = no rate limit
        max_dt: 0.5               # s; a longer gap between measurements holds the command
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
      pid:                        # paper Sec. V.B.3; the PID output is the whole command
        kp: 0.2867
        ki: 7.159
        kd: 0.1669
        derivative_tau: 0.03224   # s, low-pass on the derivative (not given in the paper)
        derivative_on: error      # error | measurement
        integral_limit: 1.5       # rad
        feedforward: false        # true: command = reference + PID (not the paper's law)
