# joint_controller parameters: the pid law tuned on the simulated plant by
#   spot-gripper tune --controller pid --set feedforward=true --seeds 10 --validation-seeds 10 --rounds 40 --search-seed 0 --out tuned_pid.yaml
# Tuned gains are a starting point for the hardware, found on a model: check them on
# the robot (experiment, analyze) before relying on them.
# Use: joint_controller --ros-args --params-file <this file>; keys as in pid.yaml.
# commit 2fb9a9575cc0; plant config/plant.yaml sha256 398c1a3ef1a5f152
# searched: kp [0.1, 5], ki [0.05, 10], kd [0.002, 1], derivative_tau [0.02, 0.6]
# search seeds 100-109 (perturbed plants), x straight, bent, moving; 673 sets scored
# set (the start set too): feedforward=true
# objective (worst of max|e| deg + 3 lag s + RMS deg): search start 5.199 tuned 2.427; unseen seeds start 5.112 tuned 2.493
# validation on config/plant.yaml (not perturbed), seeds 1000-1009 (per-trial mean; mean trajectory in brackets):
#   straight: start max 1.12 (0.88) deg, lag 0.075 (0.075) s; tuned max 0.51 (0.26) deg, lag 0.008 (0.008) s
#   bent: start max 1.70 (1.41) deg, lag 0.170 (0.170) s; tuned max 0.69 (0.42) deg, lag 0.020 (0.020) s
#   moving: start max 2.36 (1.91) deg, lag 0.118 (0.118) s; tuned max 1.07 (0.50) deg, lag 0.016 (0.015) s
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
        command_rate_max: 5.0     # rad/s (> 0, at most 10): every command, the first included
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
        kp: 0.2301
        ki: 5.353
        kd: 0.1764
        derivative_tau: 0.04339   # s, low-pass on the derivative (not given in the paper)
        derivative_on: error      # error | measurement
        integral_limit: 1.5       # rad
        feedforward: true         # true: command = reference + PID (not the paper's law)
