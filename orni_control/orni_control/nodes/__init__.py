"""Thin rclpy nodes of orni_control (mrac, pilot); plumbing in orni_sim.ros.runner."""
