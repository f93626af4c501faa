# joint_controller parameters: the indirect law tuned on the simulated plant by
#   spot-gripper tune --controller indirect --seeds 10 --validation-seeds 10 --rounds 91 --search-seed 0 --out config/controllers/tuned/indirect.yaml
# Tuned gains are a starting point for the hardware, found on a model: check them on
# the robot (experiment, analyze) before relying on them.
# Use: joint_controller --ros-args --params-file <this file>; keys as in indirect.yaml.
# commit d9a04fe05367; plant config/plant.yaml sha256 c86c6faa4c9000f0
# searched: k1 [0.3, 20], k2 [0.05, 10], alpha [0.1, 10], delta [0.0001, 0.3]
# search seeds 100-109 (perturbed plants), x straight, bent, moving; 1489 sets scored
# objective (worst of max|e| deg + 3 lag s + RMS deg): search paper inf tuned 3.554; unseen seeds paper inf tuned 3.615
# validation, nominal plant, seeds 1000-1009 (per-trial mean; mean trajectory in brackets):
#   straight: paper max 1.14 (0.92) deg, lag 0.379 (0.379) s; tuned max 1.03 (0.83) deg, lag 0.154 (0.154) s
#   bent: paper max 1.57 (1.26) deg, lag 0.400 (0.400) s; tuned max 1.35 (1.02) deg, lag 0.162 (0.162) s
#   moving: paper max 2.66 (2.28) deg, lag 0.498 (0.498) s; tuned max 1.74 (1.35) deg, lag 0.205 (0.205) s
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
        command_rate_max: 5.0     # rad/s, 0 = no rate limit
        max_dt: 0.5               # s; a longer gap between measurements holds the command
      none:
        transfer_time: 0.5        # s, fade from the previous command on a switch to none
      pid:                        # paper Sec. V.B.3; the PID output is the whole command
        kp: 0.5
        ki: 0.9
        kd: 0.15
        derivative_tau: 0.3       # s, low-pass on the derivative (not given in the paper)
        derivative_on: error      # error | measurement
        integral_limit: 1.5       # rad
        feedforward: false        # true: command = reference + PID (not the paper's law)
      indirect:                   # paper Sec. V.B.4, Eqs. 7-25
        k1: 0.4619
        k2: 0.3391
        delta: [0.001722, 0.001722, 0.001722]
        sigma: [0.01, 0.01, 0.01]
        epsilon: 0.05
        alpha: 7.985
        edot_term: none           # none | filtered | raw: the -de/dt/alpha term of Eq. 20
        edot_tau: 2.0             # s, for edot_term: filtered (must be slow: 0.5 s rings)
        eq24_leakage: chi2        # chi2 (corrected) | chi1 (Eq. 24 as printed)
        initial_estimates: [1.0, 1.0, 0.0]   # chi1_hat, chi2_hat, D_hat (rad)
        chi_min: 0.05
        chi_max: 20.0
        disturbance_max: 1.0      # rad
        integral_limit: 10.0      # rad s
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
