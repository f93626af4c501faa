# joint_controller parameters: the l1 law tuned on the simulated plant by
#   spot-gripper tune --controller l1 --seeds 10 --validation-seeds 10 --rounds 54 --search-seed 0 --out tuned_l1_r54.yaml
# Tuned gains are a starting point for the hardware, found on a model: check them on
# the robot (experiment, analyze) before relying on them.
# Use: joint_controller --ros-args --params-file <this file>; keys as in l1.yaml.
# commit ef7ee576d0ba; plant config/plant.yaml sha256 398c1a3ef1a5f152
# searched: gamma [1, 400], k [0.5, 40], settling_time [0.2, 4], input_gain_max [1, 8]
# search seeds 100-109 (perturbed plants), x straight, bent, moving; 897 sets scored
# objective (worst of max|e| deg + 3 lag s + RMS deg): search paper 7.999 tuned 3.661; unseen seeds paper 7.493 tuned 3.132
# validation on config/plant.yaml (not perturbed), seeds 1000-1009 (per-trial mean; mean trajectory in brackets):
#   straight: paper max 2.18 (1.96) deg, lag 0.625 (0.625) s; tuned max 0.92 (0.72) deg, lag -0.047 (-0.047) s
#   bent: paper max 2.93 (2.71) deg, lag 0.773 (0.772) s; tuned max 1.18 (0.95) deg, lag -0.011 (-0.011) s
#   moving: paper max 3.77 (3.53) deg, lag 0.646 (0.646) s; tuned max 1.51 (1.23) deg, lag -0.046 (-0.046) s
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
        gamma: 8.095              # adaptation rate Gamma
        k: 9.91
        order: 1                  # 1: the angle; 2: angle and velocity
        settling_time: 1.344      # t_s (s)
        psi: 0.1111111111111111   # 1/9; second pole -4/(t_s psi), order 2 only
        input_gain_min: 0.5       # gamma_l
        input_gain_max: 3.077     # gamma_u
        input_gain_initial: 1.0
        theta_max: 1.0            # |theta_hat_i| bound; L = order * theta_max
        sigma_max: 2.0            # Delta_o
        projection_epsilon: 0.1
        q: 1.0                    # Q = q I
        velocity_tau: 0.05        # s, order 2 only
        allow_unstable: false     # refuse a configuration with ||G||_L1 L >= 1
