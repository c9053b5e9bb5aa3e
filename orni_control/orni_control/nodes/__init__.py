"""The mrac and pilot nodes (``ros2 run orni_control mrac | pilot``); their console-script entries."""
from orni_sim.ros.runner import node_main


def mrac() -> int:
    return node_main("mrac", "orni_control.nodes.mrac_node", "MracNode")


def pilot() -> int:
    return node_main("pilot", "orni_control.nodes.pilot_node", "PilotNode")
