# PD controller, nominal (no failure), ABC on.  Thesis -.
# Schema: orni_sim/orni_sim/scenario.py.  Run: orni sim pd_nominal_abc
description: "PD, nominal (no failure), ABC on"
case: nominal
thesis:
  figures: "-"
  claim: "(not run in the thesis)"
  expect: tracks
controller:
  mode: pd
  adaptation: true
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
