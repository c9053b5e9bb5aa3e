"""orni_sim: the Slow Hawk ornithopter plant.

Layers (imports point downwards only):
  orni_sim.model   pure numpy flight model (no rclpy)
  orni_sim.ros.frames  the one FRD/US-customary <-> FLU/ENU/SI conversion
  orni_sim.nodes   thin rclpy nodes
"""
