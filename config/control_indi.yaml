# INDI controller (incremental nonlinear dynamic inversion of the pitch rate; orni_control/core/indi.py).
# Not in the thesis: the second controller beside the MRAC (Sieberling, Chu and Mulder 2010; Smeur, Chu and
# de Croon 2016).  Thesis units, body FRD, nose-up +.  Loaded by the registry ("indi"); unknown keys are rejected.
mode: indi

reference_model:
  rise_time_s: 0.275          # the MRAC's (sec 5.2): w_m = 8.0 rad/s

indi:                         # i_t = i_t,f + (v - dq/dt_f) / G,  v = dq_m/dt + K (q_m - q) + u_ad,  G = (dM/di_t) / I_yy
  gain_per_s: 10.0            # K on q_m - q (1/s): the PD's Kp (Table 16), so the outer loops compare
  filter: none                # the filter on dq/dt and on the applied i_t (the same one: synchronisation).
                              # Chosen on the campaign (docs/model.md sec 9): the plant publishes its exact
                              # dq/dt, and the 3.24-Hz wing-moment ripple in it is a disturbance INDI cancels,
                              # not noise; every low-pass or notch tried tracks worse (nominal cycle-avg RMS
                              # 0.0003 rad/s unfiltered, 0.0009-0.0082 filtered).  lowpass | notch for a noisy dq/dt
  cutoff_hz: 2.0              # lowpass: second-order Butterworth cutoff (Hz)
  notch_hz: 3.24              # notch: the flapping frequency (Table 9)
  notch_q: 1.0

adaptive_bias:                # the MRAC's ABC, on the filtered modelling error; scenarios set enabled
  enabled: false
  learning_rate: 0.02
  dead_zone_radps2: 0.0
  sigma_per_s: 0.0
  projection_limit_radps2: 0.0
  anti_windup: false
  error_signal: desired
  update: discrete

inverse:                      # only the effectiveness guard and the limits are used (no moment model: INDI)
  effectiveness_floor_lbf_ft_per_rad: 0.15
  include_inertia_coupling: true
  inertia_model: rigid
  predict_half_step: false

lateral:                      # the MRAC's lateral PI (config/control_pi.yaml)
  enabled: true
  kp: -5.0
  ki_per_s: -0.5
  yaw_rate_gain_s: -2.0
