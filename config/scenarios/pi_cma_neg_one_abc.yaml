# PI controller, Cm_alpha x -1 (unstable, 100 %), ABC on.  Thesis Figs 54-55.
# Schema: orni_sim/orni_sim/scenario.py.  Run: orni sim pi_cma_neg_one_abc
description: "PI, Cm_alpha x -1 (unstable, 100 %), ABC on"
case: cma_neg_one
thesis:
  figures: "Figs 54-55"
  claim: "the ABC reduces the tracking error"
  expect: abc_reduces
controller:
  mode: pi
  adaptation: true
failures:
  - {t_s: 0.0, cm_alpha_scale: -1.0}        # from t = 0, as in the thesis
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
