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
      none:
        transfer_time: 0.5        # s, fade from the previous command on a switch to none
      pid:                        # paper Sec. V.B.3; the PID output is the whole command
        kp: 0.2867
        ki: 7.159
        kd: 0.1669
        derivative_tau: 0.03224   # s, low-pass on the derivative (not given in the paper)
        derivative_on: error      # error | measurement
        integral_limit: 1.5       # rad
        feedforward: false        # true: command = reference + PID (not the paper's law)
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
