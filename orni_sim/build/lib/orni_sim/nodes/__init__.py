"""The plant node (``ros2 run orni_sim plant``).  The console-script entry is :func:`plant`."""
from orni_sim.ros.runner import node_main


def plant() -> int:
    return node_main("plant", "orni_sim.nodes.plant_node", "PlantNode")
