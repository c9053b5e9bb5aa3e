# Monte Carlo (issue 14): 1000 samples of mass, inertia and cg (+-10 %) and of the ABC learning rate,
# on the default scenario (PI, ABC on, Cm_alpha x 0.5, the 0.1 rad/s doublet at 20 s).
#   orni sweep config/sweeps/mass_inertia_mc.yaml -o sweeps/mass_inertia_mc   (schema: orni/sweep/spec.py)
name: mass_inertia_mc
description: "1000 Monte Carlo samples: mass, inertia, cg +-10 %, ABC learning rate; PI + ABC, Cm_alpha x 0.5"
base: default
seed: 2026
samples: 1000
parameters:
  mass_scale:                      # body and both wings (config/slowhawk.yaml mass.body_lbm, mass.wing_lbm)
    path: [aircraft.mass.body_lbm, aircraft.mass.wing_lbm]
    op: scale
    uniform: {min: 0.9, max: 1.1}
  inertia_scale:                   # every diagonal entry of the body and the wing inertia
    path: [aircraft.mass.body_inertia, aircraft.mass.wing_inertia]
    op: scale
    uniform: {min: 0.9, max: 1.1}
  cg_aft_ft:                       # body cg aft of the wing hinges (ft): the hinges' x moves forward by it.
    path: ["aircraft.mass.hinge_port_ft[0]", "aircraft.mass.hinge_stbd_ft[0]"]   # +-10 % of the 1.18 ft root chord
    op: add
    uniform: {min: -0.118, max: 0.118}
  learning_rate:                   # eta of the ABC (Table 15: 0.02), halved to doubled
    path: controller.adaptive_bias.learning_rate
    uniform: {min: 0.01, max: 0.04}
