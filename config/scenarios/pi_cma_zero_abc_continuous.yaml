# PI controller, Cm_alpha = 0, ABC on.  Thesis Figs 48-49.
# Schema: orni_sim/orni_sim/scenario.py.  Run: orni sim pi_cma_zero_abc_continuous
description: "PI, Cm_alpha = 0, ABC on, CONTINUOUS ABC update (sensitivity, not the thesis reading)"
case: sensitivity
controller:
  mode: pi
  adaptation: true
  overrides:
    adaptive_bias: {update: continuous}   # du_ad/dt = eta e_m: u_ad += dt eta e_m (1/200 of the per-step update)
failures:
  - {t_s: 0.0, cm_alpha_scale: 0.0}        # from t = 0, as in the thesis
duration_s: 30.0
initial_condition:
  type: trim
rates:
  physics_dt_s: 0.005
  substeps: 1                 # control at 200 Hz
pilot:
  type: doublet               # reconstructed from Figs 40-75 (orni_control/core/pilot.py)
  amplitude_radps: 0.1
  start_s: 20.0
  half_duration_s: 1.5
