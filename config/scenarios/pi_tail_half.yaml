# PI controller, 50 % tail effectiveness, ABC off.  Thesis Figs 70-71.
# Schema: orni_sim/orni_sim/scenario.py.  Run: orni sim pi_tail_half
description: "PI, 50 % tail effectiveness, ABC off"
case: tail_half
thesis:
  figures: "Figs 70-71"
  claim: "larger q oscillations; the PI does not remove the error"
  expect: error
controller:
  mode: pi
  adaptation: false
failures:
  - {t_s: 0.0, tail_effectiveness: 0.5}        # from t = 0, as in the thesis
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
