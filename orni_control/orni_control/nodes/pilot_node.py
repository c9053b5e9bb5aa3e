"""``ros2 run orni_control pilot`` -- the pilot command node (foundation STUB).

Declares, validates and logs its parameters, then spins until Ctrl-C / SIGTERM
(exit 0).  The SIL behaviour (publish /orni/pilot_cmd on sim time) replaces the
body of :class:`PilotNode` later; keep ``main`` as the entry point
(orni_control/setup.py: ``pilot = orni_control.nodes.pilot_node:main``).

Parameters (``--ros-args -p name:=value`` or ``--params-file FILE``):

=================  =======  ===================================================
name               default  meaning (unit)
=================  =======  ===================================================
scenario           ""       scenario YAML whose ``pilot`` section is used ("" = the parameters below)
command            doublet  ``doublet``, ``step``, ``ramp``, ``csv`` or ``none``
amplitude_radps    0.1      command amplitude, nose-up positive, thesis sign (rad/s)
start_s            5.0      sim time the command starts (s)
half_duration_s    1.0      doublet: duration of each half (s)
ramp_rate_radps2   0.1      ramp: slope (rad/s^2)
csv_file           ""       csv: file of ``t_s, q_cmd_radps`` rows
rate_hz            200.0    publish rate of /orni/pilot_cmd (Hz)
=================  =======  ===================================================
"""
from __future__ import annotations

import sys

from orni_sim.nodes.common import declare_parameters, format_params, run_node

PROG = "pilot"
NODE_NAME = "pilot"
COMMANDS = ("doublet", "step", "ramp", "csv", "none")

PARAMETERS = [
    ("scenario", "", "scenario YAML whose pilot section is used; empty = the parameters below"),
    ("command", "doublet", "doublet | step | ramp | csv | none"),
    ("amplitude_radps", 0.1, "command amplitude, nose-up positive, thesis sign (rad/s)"),
    ("start_s", 5.0, "sim time the command starts (s)"),
    ("half_duration_s", 1.0, "doublet: duration of each half (s)"),
    ("ramp_rate_radps2", 0.1, "ramp: slope (rad/s^2)"),
    ("csv_file", "", "csv: file of t_s, q_cmd_radps rows"),
    ("rate_hz", 200.0, "publish rate of /orni/pilot_cmd (Hz)"),
]


def resolve(v) -> dict:
    """Validated parameter values (raises ConfigError naming the bad parameter)."""
    out = {
        "scenario": v.string("scenario"),
        "command": v.choice("command", COMMANDS),
        "amplitude_radps": v.number("amplitude_radps", min=-10.0, max=10.0),
        "start_s": v.number("start_s", min=0.0),
        "half_duration_s": v.number("half_duration_s", min=0.0, exclusive_min=True),
        "ramp_rate_radps2": v.number("ramp_rate_radps2", min=-100.0, max=100.0),
        "csv_file": v.string("csv_file"),
        "rate_hz": v.number("rate_hz", min=0.0, exclusive_min=True, max=10000.0),
    }
    if out["command"] == "csv" and not out["csv_file"]:
        from orni_sim.errors import ConfigError
        raise ConfigError("parameters: 'csv_file': required when command is csv")
    return out


def _make_node_class():
    from rclpy.node import Node

    class PilotNode(Node):
        def __init__(self):
            super().__init__(NODE_NAME)
            self.params = resolve(declare_parameters(self, PARAMETERS))
            self.get_logger().info(f"resolved parameters: {format_params(self.params)}")
            self.get_logger().info("foundation stub: spinning until Ctrl-C/SIGTERM "
                                   "(the SIL pilot replaces this body)")

    return PilotNode


def main(argv: "list[str] | None" = None) -> int:
    return run_node(PROG, lambda: _make_node_class()(), argv)


if __name__ == "__main__":
    sys.exit(main())
