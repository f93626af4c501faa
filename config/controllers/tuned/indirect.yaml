# joint_controller parameters: the indirect law tuned on the simulated plant by
#   spot-gripper tune --controller indirect --seeds 10 --validation-seeds 10 --rounds 40 --search-seed 0 --out tuned_indirect.yaml
# Tuned gains are a starting point for the hardware, found on a model: check them on
# the robot (experiment, analyze) before relying on them.
# Use: joint_controller --ros-args --params-file <this file>; keys as in indirect.yaml.
# commit 2fb9a9575cc0; plant config/plant.yaml sha256 398c1a3ef1a5f152
# searched: k1 [0.3, 20], k2 [0.05, 10], alpha [0.1, 10], delta [0.0001, 0.3]
# search seeds 100-109 (perturbed plants), x straight, bent, moving; 673 sets scored
# objective (worst of max|e| deg + 3 lag s + RMS deg): search paper inf tuned 3.475; unseen seeds paper inf tuned 3.446
# validation on config/plant.yaml (not perturbed), seeds 1000-1009 (per-trial mean; mean trajectory in brackets):
#   straight: paper max 1.14 (0.92) deg, lag 0.379 (0.379) s; tuned max 0.98 (0.76) deg, lag 0.104 (0.104) s
#   bent: paper max 1.57 (1.26) deg, lag 0.400 (0.400) s; tuned max 1.32 (0.95) deg, lag 0.106 (0.106) s
#   moving: paper max 2.66 (2.28) deg, lag 0.498 (0.498) s; tuned max 1.54 (1.17) deg, lag 0.144 (0.144) s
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
        k1: 0.516
        k2: 0.2111
        delta: [0.003462, 0.003462, 0.003462]
        sigma: [0.01, 0.01, 0.01]
        epsilon: 0.05
        alpha: 7.55
        edot_term: none           # none | filtered | raw: the -de/dt/alpha term of Eq. 20
        edot_tau: 2.0             # s, for edot_term: filtered (must be slow: 0.5 s rings)
        eq24_leakage: chi2        # chi2 (corrected) | chi1 (Eq. 24 as printed)
        initial_estimates: [1.0, 1.0, 0.0]   # chi1_hat, chi2_hat, D_hat (rad)
        chi_min: 0.05
        chi_max: 20.0
        disturbance_max: 1.0      # rad
        integral_limit: 10.0      # rad s
