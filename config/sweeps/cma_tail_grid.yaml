# Robustness map (issue 14): Cm_alpha modelling error x tail effectiveness, for PI, PD and INDI, each
# with the Adaptive Bias Corrector off and on.  20 x 20 grid x 3 controllers x 2 = 2400 runs of the 30-s
# default doublet (0.1 rad/s at 20 s), both failures present from t = 0 as in the thesis.
#   orni sweep config/sweeps/cma_tail_grid.yaml -o sweeps/cma_tail_grid     (schema: orni/sweep/spec.py)
name: cma_tail_grid
description: "Cm_alpha scale -1.5 .. 1.5 x tail effectiveness 0.2 .. 1.0, PI, PD and INDI, ABC off and on"
base: default                      # PI, ABC on, Cm_alpha x 0.5: every key below replaces the default's
set:
  scenario.failures: [{t_s: 0.0, cm_alpha_scale: 1.0, tail_effectiveness: 1.0}]
parameters:
  cm_alpha_scale:                  # the plant's Cm_alpha / the model's (1 = no modelling error)
    path: scenario.failures[0].cm_alpha_scale
    grid: {min: -1.5, max: 1.5, n: 20}
  tail_effectiveness:              # the tail's moment / the model's (1 = intact)
    path: scenario.failures[0].tail_effectiveness
    grid: {min: 0.2, max: 1.0, n: 20}
  mode:
    path: scenario.controller.mode
    values: [pi, pd, indi]
  adaptation:                      # the ABC
    path: scenario.controller.adaptation
    values: [false, true]
