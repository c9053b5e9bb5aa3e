# INDI controller, Cm_alpha x 0.5 (50 % modelling error).  Not a thesis run: INDI beside the thesis's PI and PD on the same case.
# Schema: orni_sim/scenario.py.  Run: orni sim indi_cma_half
description: "INDI, Cm_alpha x 0.5 (50 % modelling error)"
case: cma_half
controller:
  mode: indi
  adaptation: false
failures:
  - {t_s: 0.0, cm_alpha_scale: 0.5}        # from t = 0, as in the thesis's runs
duration_s: 30.0
initial_condition:
  type: trim
rates:
  physics_dt_s: 0.005
  substeps: 1                 # control at 200 Hz
pilot:
  type: doublet               # the thesis's doublet (orni_control/core/pilot.py)
  amplitude_radps: 0.1
  start_s: 20.0
  half_duration_s: 1.5
