"""Thin rclpy nodes of orni_sim (plant; recorder and viewer later).

Nodes only convert messages, keep time and call the pure core in
``orni_sim.model``.  ``orni_sim.ros.runner`` holds the shared entry-point
plumbing (environment, parameter validation, clean shutdown).
"""
