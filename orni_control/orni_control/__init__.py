"""orni_control: the MRAC pitch-rate flight controller for the Slow Hawk ornithopter.

Layers (imports point downwards only):
  orni_control.core   pure numpy controller (NO rclpy): reference model, PI/PD,
                      dynamic inverse, Adaptive Bias Corrector, lateral PI, pilot commands
  orni_control.nodes  thin rclpy nodes (mrac, pilot)

The core works in the thesis's US-customary units and body FRD axes (ft, slug,
lbf, s, rad; nose-up pitch rate positive).  Nodes convert through orni_sim.ros.frames.
"""
