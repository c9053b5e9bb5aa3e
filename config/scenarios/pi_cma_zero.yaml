# PI controller, Cm_alpha = 0, ABC off.  Thesis Fig 47.
# Schema: orni_sim/orni_sim/scenario.py.  Run: orni sim pi_cma_zero
description: "PI, Cm_alpha = 0, ABC off"
case: cma_zero
thesis:
  figures: "Fig 47"
  claim: "visible tracking error 20-25 s"
  expect: error
controller:
  mode: pi
  adaptation: false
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
