# INDI controller, nominal.  Not a thesis run: INDI beside the thesis's PI and PD on the same case.
# Schema: orni_sim/scenario.py.  Run: orni sim indi_nominal
description: "INDI, nominal"
case: nominal
controller:
  mode: indi
  adaptation: false
failures: []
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
