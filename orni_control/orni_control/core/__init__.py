"""Pure numpy MRAC controller core (thesis Chapter 5).  No rclpy import anywhere here.

Modules:
  reference_model  first-order model follower  dq_m/dt = w_m (q_cmd - q_m)
  pid              PI (Table 15) and PD (Table 16) on the tracking error e = q_m - q
  dynamic_inverse  solve the pitch-moment equation for the tail setting angle i_t (eq 81)
  adaptive_bias    Adaptive Bias Corrector  du_ad/dt = eta * e_m  (eq 82-83)
  lateral          PI on the tail roll angle holding sideslip beta -> 0 (section 5.7.3)
  mrac             the facade (MRAC, ControllerInput, ControllerCommand, load_controller_config)
  pilot            pilot pitch-rate commands: doublet, step, ramp, CSV time series
"""
