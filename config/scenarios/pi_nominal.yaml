# PI controller, nominal (no failure), ABC off.  Thesis Figs 40-41.
# Schema: orni_sim/orni_sim/scenario.py.  Run: orni sim pi_nominal
description: "PI, nominal (no failure), ABC off"
case: nominal
thesis:
  figures: "Figs 40-41"
  claim: "tracks the doublet, with oscillations at the flapping frequency"
  expect: tracks
controller:
  mode: pi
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
