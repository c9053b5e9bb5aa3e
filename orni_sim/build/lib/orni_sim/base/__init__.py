"""The bottom of the project: errors, config loading and validation, package resources.

Imports nothing of the project; everything else (physics, controller, ROS plumbing, orchestration)
may import it.
"""
