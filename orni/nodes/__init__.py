"""Thin rclpy nodes of the orchestration layer: recorder and viewer (they use orni.recording)."""
