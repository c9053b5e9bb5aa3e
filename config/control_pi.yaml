# MRAC controller, PI mode (thesis Chapter 5, Table 15).  Thesis units, body FRD, nose-up +.
# Loaded by orni_control.core.mrac.load_controller_config("pi"); unknown keys are rejected.
mode: pi

reference_model:
  rise_time_s: 0.275          # sec 5.2: w_m = 2.2 / t_r = 8.0 rad/s (time constant 0.125 s)

pi:                           # sec 5.3, eq 79-80: Kp = 2 zeta w_n, Ki = w_n^2
  zeta: 0.9                   # damping ratio (sec 5.3)
  omega_n_radps: 5.77         # natural frequency -> Kp = 10.386 /s, Ki = 33.29 /s^2 (Table 15 prints 10.38, 33.25)
  anti_windup: false          # freeze the integrator while the tail is saturated (extension, off)

adaptive_bias:                # sec 5.5, eq 82-83: du_ad/dt = eta e_m (continuous integral, MODEL_NOTES sec 9)
  enabled: true               # scenarios set this (controller.adaptation)
  learning_rate: 0.02         # eta, Table 15
  dead_zone_radps2: 0.0       # extensions, all OFF (0 / false) so the thesis runs reproduce
  sigma_per_s: 0.0
  projection_limit_radps2: 0.0
  anti_windup: false
  error_signal: desired       # e_m = (dq_m/dt + u_pid) - dq/dt (sec 5.7.1); pseudo_control: v - dq/dt (see mrac.py)
  update: continuous          # continuous: u_ad += dt eta e_m (MODEL_NOTES sec 9); discrete: u_ad += eta e_m per step

inverse:                      # sec 5.4, eq 81.  The thesis gives no limits; these do not bind in its runs
  tail_pitch_min_rad: -1.57   # +-90 deg mechanical stop
  tail_pitch_max_rad: 1.57
  tail_pitch_rate_max_radps: 30.0   # cancelling the 3.24 Hz wing-moment ripple needs ~10 rad/s
  effectiveness_floor_lbf_ft_per_rad: 0.05   # |dM/di_t| floor; dM/di_t = 0 at V = 10.87 ft/s (0.60 at 15.65 ft/s)
  include_inertia_coupling: true
  inertia_model: auto        # rigid (closed form) | multibody | auto (rigid when wing cg offsets are 0)
  predict_half_step: true     # evaluate at the mid-step state (the ZOH-held tail acts over [t_k, t_k+dt]); see dynamic_inverse.py

lateral:                      # sec 5.7.3: tail roll holds beta -> 0.  The thesis auto-tuned a PI and gives no gains.
  enabled: true               # Our airframe is directionally unstable (tail cn_beta < 0): a 0.5 ft/s side-velocity
  kp: -5.0                    # perturbation diverges in 4.6 s open loop.  Sign: +roll tilts the tail's Z force to +y,
  ki_per_s: -1.0              # N = 2 F_y > 0 opposes beta > 0, so roll = -kp beta with kp < 0.  A pure PI (kp -5..-10)
  yaw_rate_gain_s: -1.0       # is an undamped yaw spring (diverged at 7-8.5 s), so a yaw-rate term Kr r damps it.
  roll_limit_rad: 0.5         # Hand search on that perturbation (kp, ki, kr): (-5,-1,-1) keeps |beta| < 0.088 rad and
                              # beta = -0.008 rad at 20 s; (-5,-1,-3) diverged at 13.2 s.  Symmetric thesis runs: beta = 0.

notes: >
  Gains: Tables 15/16; derivative filter and inverse choices are documented in orni_control/core/*.py.
