# Open loop, thesis section 12.3: the inverse controller alone (no PI/PD, no ABC) fed with the
# reference model's pitch acceleration for the doublet.  The thesis: "the system was not able to trim".
description: "inverse only (no PI/PD, no ABC), nominal aircraft"
case: open_loop
thesis:
  figures: "(none; section 12.3)"
  claim: "in open loop (inverse only) the aircraft cannot hold trim"
  expect: no_trim
controller:
  mode: pi                     # only the inverse/limits of control_pi.yaml are used
  adaptation: false
  feedback: false
failures: []
duration_s: 30.0
initial_condition:
  type: trim
rates:
  physics_dt_s: 0.005
  substeps: 1
pilot:
  type: doublet
  amplitude_radps: 0.1
  start_s: 20.0
  half_duration_s: 1.5
