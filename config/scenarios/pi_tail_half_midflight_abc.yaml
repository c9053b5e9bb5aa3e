# Beyond the thesis: the tail loses half its effectiveness in mid-flight (t = 12 s), PI + ABC.
description: "PI, 50 % tail effectiveness from t = 12 s (mid-flight), ABC on"
case: tail_half_midflight
controller:
  mode: pi
  adaptation: true
failures:
  - {t_s: 12.0, tail_effectiveness: 0.5}
duration_s: 30.0
initial_condition:
  type: trim
pilot:
  type: doublet
  amplitude_radps: 0.1
  start_s: 20.0
  half_duration_s: 1.5
