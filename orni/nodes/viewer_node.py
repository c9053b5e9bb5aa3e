"""``viewer``: stream a running orni simulation to rerun (live viewer, ``.rrd`` file, or both).

    rerun --bind 127.0.0.1 &                          # a viewer, listening on loopback only
    python -m orni.nodes.viewer_node                  # -> rerun+http://127.0.0.1:9876/proxy
    python -m orni.nodes.viewer_node --save run.rrd --no-connect
    python -m orni.nodes.viewer_node --connect rerun+http://127.0.0.1:9876/proxy --save run.rrd

Subscribes to ``/orni/state`` and ``/orni/controller_status``, buffers the messages and every
``--flush-period-s`` (wall, default 0.1 s) sends the buffer with ``rr.send_columns`` (one call per
entity) -- no per-message logging in the callback, which only appends a few floats to lists.
Views and entities: :mod:`orni.recording.rerun_views`.  This node serves nothing: it connects
out to a viewer (loopback by default) and/or writes a file.
"""
from __future__ import annotations

import argparse
import sys

import numpy as np

from orni_sim.env import ensure_ros_env
from orni_sim.errors import OrniError

PROG = "viewer"
DEFAULT_URL = "rerun+http://127.0.0.1:9876/proxy"

#: State fields the views need (flattened names as in orni.recording.mcap_reader)
STATE_FIELDS = [
    "sim_time_s", "velocity_body_flu_mps.x", "velocity_body_flu_mps.y", "velocity_body_flu_mps.z", "airspeed_mps",
    "alpha_rad", "beta_rad", "euler_ned_frd_rad.x", "euler_ned_frd_rad.y", "euler_ned_frd_rad.z",
    "angular_velocity_body_flu_radps.x", "angular_velocity_body_flu_radps.y", "angular_velocity_body_flu_radps.z",
    "angular_acceleration_body_flu_radps2.y", "position_enu_m.x", "position_enu_m.y", "position_enu_m.z",
    "orientation_enu_flu.x", "orientation_enu_flu.y", "orientation_enu_flu.z", "orientation_enu_flu.w",
    "flap_angle_rad", "wrench_port_wing_flu.torque.y", "wrench_starboard_wing_flu.torque.y",
    "wrench_tail_flu.torque.y", "tail_pitch_applied_rad", "tail_roll_applied_rad",
    "failures.cm_alpha_scale", "failures.tail_effectiveness",
]
STATUS_FIELDS = [
    "pitch_rate_cmd_flu_radps", "pitch_rate_model_flu_radps", "pitch_accel_model_flu_radps2",
    "pitch_rate_flu_radps", "pid_output_flu_radps2", "adaptive_bias_flu_radps2", "pseudo_control_flu_radps2",
    "tracking_error_flu_radps", "modelling_error_flu_radps2", "control_effectiveness_nm_per_rad",
    "tail_pitch_cmd_rad", "tail_roll_cmd_rad", "sideslip_error_rad", "tail_pitch_saturated",
    "tail_pitch_rate_limited", "tail_roll_saturated", "inverse_guard_active", "adaptive_bias_limited",
]


def _getter(path):
    parts = path.split(".")

    def get(m):
        for p in parts:
            m = getattr(m, p)
        return m
    return get


class ColumnBuffer:
    """Append-only per-field lists, drained into numpy arrays (the rerun batch)."""

    def __init__(self, fields):
        self.fields = list(fields)
        self.getters = [_getter(f) for f in self.fields]
        self.rows = []
        self.t = []

    def add(self, msg, t_s):
        self.rows.append([g(msg) for g in self.getters])
        self.t.append(t_s)

    def drain(self) -> "dict | None":
        if not self.rows:
            return None
        cols = np.asarray(self.rows, dtype=np.float64).T
        out = {f: cols[i] for i, f in enumerate(self.fields)}
        out["t_s"] = np.asarray(self.t, dtype=np.float64)
        self.rows, self.t = [], []
        return out


def make_stream(connect: "str | None", save: "str | None", application_id: str = "orni"):
    import rerun as rr

    from orni.recording.rerun_views import blueprint

    stream = rr.RecordingStream(application_id)
    sinks = []
    if connect:
        sinks.append(rr.GrpcSink(connect))
    if save:
        sinks.append(rr.FileSink(save))
    if not sinks:
        raise OrniError("viewer: nothing to do: give --connect URL and/or --save FILE.rrd")
    stream.set_sinks(*sinks, default_blueprint=blueprint())
    return stream


def make_viewer_node(opts):
    from rclpy.node import Node
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    from orni_msgs.msg import ControllerStatus, State

    from orni.recording import rerun_views as rv

    class ViewerNode(Node):
        def __init__(self):
            super().__init__("orni_viewer")
            self.stream = make_stream(None if opts.no_connect else opts.connect, opts.save)
            rv.log_static(self.stream)
            self.state_buf = ColumnBuffer(STATE_FIELDS)
            self.status_buf = ColumnBuffer(STATUS_FIELDS)
            self.path = rv.PathLogger()
            self.rows = 0
            qos = QoSProfile(depth=opts.queue_depth, reliability=ReliabilityPolicy.RELIABLE)
            self.create_subscription(State, "/orni/state", self._on_state, qos)
            self.create_subscription(ControllerStatus, "/orni/controller_status", self._on_status, qos)
            self.create_timer(opts.flush_period_s, self.flush)

        def _on_state(self, m):
            self.state_buf.add(m, m.header.stamp.sec + m.header.stamp.nanosec * 1e-9)

        def _on_status(self, m):
            self.status_buf.add(m, m.header.stamp.sec + m.header.stamp.nanosec * 1e-9)

        def flush(self):
            s = self.state_buf.drain()
            if s is not None:
                self.rows += rv.send_state(s, self.stream)
                pos = np.stack([s["position_enu_m.x"], s["position_enu_m.y"], s["position_enu_m.z"]], axis=1)
                self.path.update(s["t_s"], pos, self.stream)
            st = self.status_buf.drain()
            if st is not None:
                rv.send_status(st, self.stream)

        def close(self):
            self.flush()
            self.stream.flush()
            self.stream.disconnect()

    return ViewerNode()


def build_parser():
    p = argparse.ArgumentParser(prog=PROG, description="Stream an orni run to rerun (live and/or .rrd).")
    p.add_argument("--connect", default=DEFAULT_URL, help=f"viewer URL (default {DEFAULT_URL})")
    p.add_argument("--no-connect", action="store_true", help="do not stream to a viewer (use with --save)")
    p.add_argument("--save", help="also write everything to this .rrd file")
    p.add_argument("--flush-period-s", type=float, default=0.1, help="wall seconds between batches")
    p.add_argument("--queue-depth", type=int, default=1000)
    p.add_argument("--ready-file", help="touch this file once subscribed (tests/launchers)")
    return p


def main(argv=None) -> int:
    ensure_ros_env()
    import os
    from pathlib import Path

    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rclpy.utilities import remove_ros_args

    full = sys.argv if argv is None else [PROG] + list(argv)
    opts = build_parser().parse_args(remove_ros_args(full)[1:])
    if opts.flush_period_s <= 0:
        print(f"{PROG}: error: --flush-period-s must be > 0", file=sys.stderr)
        return 2
    rclpy.init(args=full)
    node = None
    try:
        node = make_viewer_node(opts)
        if opts.ready_file:
            Path(opts.ready_file).write_text(str(os.getpid()))
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except OrniError as err:
        print(f"{PROG}: error: {err}", file=sys.stderr)
        return err.exit_code
    finally:
        if node is not None:
            node.close()
            print(f"{PROG}: logged {node.rows} state rows", file=sys.stderr)
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
