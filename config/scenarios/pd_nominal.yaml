# PD controller, nominal (no failure), ABC off.  Thesis Figs 56-57.
# Schema: orni_sim/orni_sim/scenario.py.  Run: orni sim pd_nominal
description: "PD, nominal (no failure), ABC off"
case: nominal
thesis:
  figures: "Figs 56-57"
  claim: "tracks the doublet, with oscillations at the flapping frequency"
  expect: tracks
controller:
  mode: pd
  adaptation: false
failures: []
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
