# MRAC controller, PI mode (thesis Chapter 5, Table 15).  Thesis units, body FRD, nose-up +.
# Loaded by orni_control.core.mrac.load_controller_config("pi"); unknown keys are rejected.
mode: pi

reference_model:
  rise_time_s: 0.275          # sec 5.2: w_m = 2.2 / t_r = 8.0 rad/s (time constant 0.125 s)

pi:                           # sec 5.3, eq 79-80: Kp = 2 zeta w_n, Ki = w_n^2 with zeta 0.9, w_n 5.77 rad/s
  kp_per_s: 10.386            # proportional gain (1/s) = 2 x 0.9 x 5.77 (Table 15 prints 10.38)
  ki_per_s2: 33.292899999999996   # integral gain (1/s^2) = 5.77^2 as a float (Table 15 prints 33.25)
  anti_windup: true           # freeze the integrator while the tail is saturated or its authority is low
                              # (designed low-airspeed behaviour; no verdict changes: docs/model.md sec 9)

adaptive_bias:                # sec 5.5, eq 82-83: u_ad <- u_ad + eta e_m every control step (docs/model.md sec 9)
  enabled: true               # scenarios set this (controller.adaptation)
  learning_rate: 0.02         # eta, Table 15
  dead_zone_radps2: 0.0       # extensions, all OFF (0 / false) so the thesis runs reproduce
  sigma_per_s: 0.0
  projection_limit_radps2: 0.0
  anti_windup: false
  error_signal: desired       # e_m = (dq_m/dt + u_pid) - dq/dt (sec 5.7.1); pseudo_control: v - dq/dt (see mrac.py)
  update: discrete            # discrete: u_ad += eta e_m per step (eq 82's recursion; the text: it acts within the
                              # doublet) | continuous: u_ad += dt eta e_m (a 50-s integrator). docs/model.md sec 9

inverse:                      # sec 5.4, eq 81.  Angle and rate limits: tail.actuator in config/slowhawk.yaml
  effectiveness_floor_lbf_ft_per_rad: 0.15   # tail authority low below this |dM/di_t| (25 % of 0.60 at 15.65 ft/s;
                                             # reached at V = 12.7 ft/s; 0 at 10.87): the inverse divides by the floor and
                                             # ControllerStatus.inverse_guard_active is set (dynamic_inverse.py)
  include_inertia_coupling: true
  inertia_model: auto        # rigid (closed form) | multibody | auto (rigid when wing cg offsets are 0)
  predict_half_step: true     # evaluate at the mid-step state (the ZOH-held tail acts over [t_k, t_k+dt]); see dynamic_inverse.py

lateral:                      # sec 5.7.3: tail roll holds beta -> 0.  The thesis auto-tuned a PI and gives no gains.
  enabled: true               # Our airframe is directionally unstable (tail cn_beta < 0): a 0.5 ft/s side-velocity
  kp: -5.0                    # perturbation departs within 10 s open loop.  Sign: +roll tilts the tail's Z force to +y,
  ki_per_s: -0.5              # N = 2 F_y > 0 opposes beta > 0, so roll = -kp beta with kp < 0.  A pure PI is an
  yaw_rate_gain_s: -2.0       # undamped yaw spring, so a yaw-rate term Kr r damps it.  Grid search at the default
                              # operating point (level trim, 20 ft/s), 0.5 ft/s perturbation, kp in -1..-5, ki 0..-1,
                              # kr -0.25..-2: (-5, -0.5, -2) keeps |beta| < 0.029 rad, 2e-4 rad at 20 s, and holds a
                              # 2 ft/s one (|beta| < 0.114).  The gains tuned at 15.65 ft/s (-5, -1, -1) depart at 14 s
                              # here.  Symmetric thesis runs: beta = 0.

notes: >
  Gains: Tables 15/16; derivative filter and inverse choices are documented in orni_control/core/*.py.
