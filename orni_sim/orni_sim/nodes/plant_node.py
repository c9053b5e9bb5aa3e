"""``ros2 run orni_sim plant`` -- the plant node (foundation STUB).

This stub declares, validates and logs the plant's parameters and then spins
until Ctrl-C / SIGTERM (exit 0).  The SIL behaviour (stepping the model,
publishing /orni/state and /clock, the set_failure service, lockstep and real
time) replaces the body of :class:`PlantNode` later; keep ``main`` as the entry
point (orni_sim/setup.py: ``plant = orni_sim.nodes.plant_node:main``).

Parameters (``--ros-args -p name:=value`` or ``--params-file FILE``):

=====================  =========  ===========================================
name                   default    meaning (unit)
=====================  =========  ===========================================
scenario               ""         scenario YAML path ("" = none)
aircraft_config        ""         aircraft YAML path ("" = embedded config/slowhawk.yaml)
timing                 lockstep   ``lockstep`` or ``realtime``
physics_dt_s           0.005      RK4 physics step (s)
substeps               1          physics steps per control step (control step = substeps * physics_dt_s)
command_timeout_s      0.5        tail-command wait before the failsafe (s, wall time)
cm_alpha_scale         1.0        initial failure s_A (unitless, 1 = nominal)
tail_effectiveness     1.0        initial failure s_B (unitless, 1 = nominal)
duration_s             30.0       sim time to run (s); 0 = until stopped
=====================  =========  ===========================================
"""
from __future__ import annotations

import sys

from orni_sim.nodes.common import declare_parameters, format_params, run_node

PROG = "plant"
NODE_NAME = "plant"

PARAMETERS = [
    ("scenario", "", "scenario YAML path; empty = none"),
    ("aircraft_config", "", "aircraft YAML path; empty = embedded config/slowhawk.yaml"),
    ("timing", "lockstep", "lockstep | realtime"),
    ("physics_dt_s", 0.005, "RK4 physics step (s)"),
    ("substeps", 1, "physics steps per control step (control step = substeps * physics_dt_s)"),
    ("command_timeout_s", 0.5, "tail-command wait before the failsafe (s)"),
    ("cm_alpha_scale", 1.0, "initial failure s_A, scale on tail Cm_alpha (unitless, 1 = nominal)"),
    ("tail_effectiveness", 1.0, "initial failure s_B, tail effectiveness (unitless, 1 = nominal)"),
    ("duration_s", 30.0, "sim time to run (s); 0 = until stopped"),
]


def resolve(v) -> dict:
    """Validated parameter values (raises ConfigError naming the bad parameter)."""
    out = {
        "scenario": v.string("scenario"),
        "aircraft_config": v.string("aircraft_config"),
        "timing": v.choice("timing", ["lockstep", "realtime"]),
        "physics_dt_s": v.number("physics_dt_s", min=1e-5, max=0.05),
        "substeps": v.integer("substeps", min=1, max=1000),
        "command_timeout_s": v.number("command_timeout_s", min=0.0, exclusive_min=True, max=3600.0),
        "cm_alpha_scale": v.number("cm_alpha_scale", min=-10.0, max=10.0),
        "tail_effectiveness": v.number("tail_effectiveness", min=-10.0, max=10.0),
        "duration_s": v.number("duration_s", min=0.0),
    }
    out["control_rate_hz"] = 1.0 / (out["physics_dt_s"] * out["substeps"])  # derived
    return out


def _make_node_class():
    from rclpy.node import Node

    class PlantNode(Node):
        def __init__(self):
            super().__init__(NODE_NAME)
            self.params = resolve(declare_parameters(self, PARAMETERS))
            self.get_logger().info(f"resolved parameters: {format_params(self.params)}")
            self.get_logger().info("foundation stub: spinning until Ctrl-C/SIGTERM "
                                   "(the SIL plant replaces this body)")

    return PlantNode


def main(argv: "list[str] | None" = None) -> int:
    return run_node(PROG, lambda: _make_node_class()(), argv)


if __name__ == "__main__":
    sys.exit(main())
