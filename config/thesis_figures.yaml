# The thesis's Chapter 6 figures as the text extraction kept them: the AXIS ranges of each plot
# (the tick labels), per campaign run.  The data lie inside these ranges; they are drawn as shaded
# bands behind our curves (orni.report.plot_run) and set beside our numbers in the report.
# Units: u ft/s, alpha/theta/i_t rad, q rad/s, ABC output ("ANN input") rad/s^2.
# Source: ../thesis text, pages 68-92 (tick labels read in order; see docs/model.md sec 6).
# A key absent from a run means the thesis has no such plot for it.
# pre_doublet_theta_rad: every theta axis runs from about 0 and the +0.1 rad/s doublet adds 0.15 rad,
# so theta sits near 0 before the doublet (Figs 40-69); the reduced-tail-effectiveness runs start higher.

pi_nominal:        {figures: "Figs 40-41", u: [14.9, 15.5], alpha: [-0.1, 0.05], theta: [0.0, 0.15], q: [-0.1, 0.15], it: [-0.4, 0.8]}
pi_cma_half:       {figures: "Figs 42-43", u: [14.9, 15.5], alpha: [-0.1, 0.05], theta: [0.0, 0.15], q: [-0.1, 0.15], it: [-0.2, 0.8]}
pi_cma_half_abc:   {figures: "Figs 44-46", u: [15.0, 15.4], alpha: [-0.1, 0.05], theta: [0.0, 0.15], q: [-0.1, 0.15], it: [-0.2, 0.8], abc: [-0.2, 0.7]}
pi_cma_zero:       {figures: "Fig 47",     u: [15.0, 15.4], alpha: [-0.1, 0.05], theta: [0.0, 0.15], q: [-0.1, 0.15]}
pi_cma_zero_abc:   {figures: "Figs 48-49", u: [14.9, 15.5], alpha: [-0.1, 0.05], theta: [0.0, 0.15], q: [-0.1, 0.15], abc: [-0.2, 0.8]}
pi_cma_neg_half:   {figures: "Fig 50",     u: [15.0, 15.4], alpha: [-0.1, 0.05], theta: [0.0, 0.15], q: [-0.1, 0.15]}
pi_cma_neg_half_abc: {figures: "Figs 51-52", u: [15.0, 15.4], alpha: [-0.1, 0.05], theta: [0.0, 0.15], q: [-0.1, 0.15], abc: [-0.4, 0.8]}
pi_cma_neg_one:    {figures: "Fig 53",     u: [15.0, 15.4], alpha: [-0.1, 0.05], theta: [0.0, 0.15], q: [-0.1, 0.15]}
pi_cma_neg_one_abc: {figures: "Figs 54-55", u: [15.0, 15.4], alpha: [-0.1, 0.05], theta: [0.0, 0.15], q: [-0.1, 0.15], abc: [-0.4, 1.2]}
pi_tail_half:      {figures: "Figs 70-71", u: [14.7, 15.3], alpha: [-0.1, 0.05], theta: [0.05, 0.3], q: [-0.2, 0.2], it: [-0.2, 1.4]}
pi_tail_half_abc:  {figures: "Figs 72-73", u: [15.1, 15.6], alpha: [-0.1, 0.05], theta: [0.0, 0.3], q: [-0.2, 0.2], abc: [-1.6, -0.4]}
pd_nominal:        {figures: "Figs 56-57", u: [15.0, 15.5], alpha: [-0.1, 0.05], theta: [0.0, 0.15], q: [-0.1, 0.15], it: [-0.2, 0.8]}
pd_cma_half:       {figures: "Fig 58",     u: [15.1, 15.5], alpha: [-0.1, 0.05], theta: [0.0, 0.15], q: [-0.1, 0.15]}
pd_cma_half_abc:   {figures: "Figs 59-60", u: [14.9, 15.4], alpha: [-0.1, 0.05], theta: [0.0, 0.15], q: [-0.1, 0.15], abc: [-0.2, 0.6]}
pd_cma_zero:       {figures: "Fig 61",     u: [15.1, 15.5], alpha: [-0.05, 0.05], theta: [-0.05, 0.1], q: [-0.1, 0.1]}
pd_cma_zero_abc:   {figures: "Figs 62-63", u: [14.9, 15.4], alpha: [-0.1, 0.05], theta: [0.0, 0.15], q: [-0.1, 0.15], abc: [-0.2, 0.8]}
pd_cma_neg_half:   {figures: "Fig 64",     u: [15.2, 15.5], alpha: [-0.05, 0.05], theta: [-0.05, 0.1], q: [-0.1, 0.1]}
pd_cma_neg_half_abc: {figures: "Figs 65-66", u: [14.9, 15.4], alpha: [-0.1, 0.05], theta: [0.0, 0.15], q: [-0.1, 0.15], abc: [-0.2, 0.8]}
pd_cma_neg_one:    {figures: "Fig 67",     u: [15.2, 15.5], alpha: [-0.05, 0.05], theta: [-0.05, 0.1], q: [-0.1, 0.1]}
pd_cma_neg_one_abc: {figures: "Figs 68-69", u: [14.9, 15.4], alpha: [-0.1, 0.05], theta: [0.0, 0.15], q: [-0.1, 0.15], abc: [-0.4, 1.2]}
pd_tail_half_abc:  {figures: "Figs 74-75", u: [14.7, 15.3], alpha: [-0.1, 0.05], theta: [0.05, 0.2], q: [-0.1, 0.15], abc: [-1.4, -0.4]}
