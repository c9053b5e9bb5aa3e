"""``ros2 run orni_control mrac`` -- the MRAC controller node (foundation STUB).

Declares, validates and logs its parameters, then spins until Ctrl-C / SIGTERM
(exit 0).  The SIL behaviour (subscribe /orni/state and /orni/pilot_cmd,
publish /orni/tail_cmd and /orni/controller_status) replaces the body of
:class:`MracNode` later; keep ``main`` as the entry point
(orni_control/setup.py: ``mrac = orni_control.nodes.mrac_node:main``).

Parameters (``--ros-args -p name:=value`` or ``--params-file FILE``):

==================  =========  ================================================
name                default    meaning (unit)
==================  =========  ================================================
mode                pi         ``pi`` or ``pd`` (thesis Tables 15 / 16)
adaptation          true       Adaptive Bias Corrector on/off
controller_config   ""         gains YAML ("" = embedded config/control_<mode>.yaml)
scenario            ""         scenario YAML path ("" = none)
timing              lockstep   ``lockstep`` or ``realtime``
==================  =========  ================================================
"""
from __future__ import annotations

import sys

from orni_sim.nodes.common import declare_parameters, format_params, run_node

PROG = "mrac"
NODE_NAME = "mrac"
MODES = ("pi", "pd")

PARAMETERS = [
    ("mode", "pi", "controller mode: pi | pd"),
    ("adaptation", True, "Adaptive Bias Corrector on (true) or off (false)"),
    ("controller_config", "", "gains YAML path; empty = embedded config/control_<mode>.yaml"),
    ("scenario", "", "scenario YAML path; empty = none"),
    ("timing", "lockstep", "lockstep | realtime"),
]


def resolve(v) -> dict:
    """Validated parameter values (raises ConfigError naming the bad parameter)."""
    return {
        "mode": v.choice("mode", MODES),
        "adaptation": v.boolean("adaptation"),
        "controller_config": v.string("controller_config"),
        "scenario": v.string("scenario"),
        "timing": v.choice("timing", ["lockstep", "realtime"]),
    }


def _make_node_class():
    from rclpy.node import Node

    class MracNode(Node):
        def __init__(self):
            super().__init__(NODE_NAME)
            self.params = resolve(declare_parameters(self, PARAMETERS))
            self.get_logger().info(f"resolved parameters: {format_params(self.params)}")
            self.get_logger().info("foundation stub: spinning until Ctrl-C/SIGTERM "
                                   "(the SIL controller replaces this body)")

    return MracNode


def main(argv: "list[str] | None" = None) -> int:
    return run_node(PROG, lambda: _make_node_class()(), argv)


if __name__ == "__main__":
    sys.exit(main())
