# PI controller, Cm_alpha x -0.5 (unstable, 50 %), ABC on.  Thesis Figs 51-52.
# Schema: orni_sim/orni_sim/scenario.py.  Run: orni sim pi_cma_neg_half_abc
description: "PI, Cm_alpha x -0.5 (unstable, 50 %), ABC on"
case: cma_neg_half
thesis:
  figures: "Figs 51-52"
  claim: "the ABC reduces the tracking error"
  expect: abc_reduces
controller:
  mode: pi
  adaptation: true
failures:
  - {t_s: 0.0, cm_alpha_scale: -0.5}        # from t = 0, as in the thesis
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
