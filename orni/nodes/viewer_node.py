"""``viewer``: stream a running orni simulation to rerun (live viewer, ``.rrd`` file, or both).

    rerun --bind 127.0.0.1 &                          # a viewer, listening on loopback only
    python -m orni.nodes.viewer_node                  # -> rerun+http://127.0.0.1:9876/proxy
    python -m orni.nodes.viewer_node --save run.rrd --no-connect
    python -m orni.nodes.viewer_node --connect rerun+http://127.0.0.1:9876/proxy --save run.rrd

Subscribes to ``/orni/state`` and ``/orni/controller_status`` (``raw=True``: the callback only keeps
the serialized bytes) and every ``--flush-period-s`` (wall; default 0.1 s with a live viewer, 1 s
with ``--no-connect``) decodes the batch with the nodes' one CDR codec
(``orni_sim.ros.wire.BatchReader``: one strided numpy view per field) and sends it with
``rr.send_columns`` (one call per entity).  Memory stays flat: the buffers are emptied at each
flush, the flight path is logged in bounded strips, and the ``.rrd`` is written without its footer
while the run lasts -- rerun's FileSink keeps one manifest entry per chunk in memory until close
(measured: +2.2 MiB/min on a 200 Hz run) -- and finalized at exit by ``rerun rrd merge``
(``--rrd-footer finalize``, the default; a 10-min, 48 MB file: 1.1 s, 206 MB peak in that separate
process).  ``--rrd-footer live`` keeps the footer in memory instead, ``none`` leaves the file
without it.  Views and entities: :mod:`orni.recording.rerun_views`; sinks:
:mod:`orni.recording.rrd_sink`.  This node serves nothing: it connects out to a viewer (loopback by
default) and/or writes a file.
"""
from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np
import rclpy
from rclpy.node import Node
from rclpy.utilities import remove_ros_args

from orni_msgs.msg import ControllerStatus, State

from orni_sim.ros import topics as T
from orni_sim.ros.network import LOOPBACK_HOST
from orni_sim.ros.runner import SPIN_POLL_S, run_node, stop_requested
from orni_sim.ros.wire import BatchReader, RunFilter

from orni.recording import rerun_views as rv
from orni.recording.rrd_sink import finalize_rrd, make_stream

PROG = "viewer"
#: the viewer this node connects to (a client; this node serves nothing): loopback
DEFAULT_URL = f"rerun+http://{LOOPBACK_HOST}:9876/proxy"
#: default wall seconds between batches: with a live viewer (latency) / file only (fewer, larger chunks)
FLUSH_PERIOD_LIVE_S = 0.1
FLUSH_PERIOD_FILE_S = 1.0
#: flight-path points per strip (rerun_views.PathLogger): 60 s of path at 10 Hz
PATH_STRIP_POINTS = 600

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


class ViewerNode(Node):
    """Buffers the serialized State / ControllerStatus messages and sends them to rerun in batches."""

    def __init__(self, opts):
        super().__init__("orni_viewer")
        self.opts = opts
        self.stream = make_stream(None if opts.no_connect else opts.connect, opts.save,
                                  write_footer=opts.rrd_footer == "live")
        rv.log_static(self.stream)
        # the strings the publishers write (a mode of the same length decodes on the fast path too)
        self.state_buf = BatchReader(State, STATE_FIELDS, {"header.frame_id": T.STATE_FRAME_ID})
        self.status_buf = BatchReader(ControllerStatus, STATUS_FIELDS, {"mode": "pi"})
        for b in (self.state_buf, self.status_buf):
            if not b.fast:
                print(f"{PROG}: warning: raw decoder off for {b.msg_type.__name__} (slower path)",
                      file=sys.stderr, flush=True)
        self.path = rv.PathLogger(strip_points=PATH_STRIP_POINTS)
        self.pose = rv.PoseDecimator(opts.pose_hz)
        self.rows = self.status_rows = 0
        self.cpu_first = self.wall_first = None    # process CPU / wall time (s) at the first message
        self.cpu_flush = 0.0                       # CPU spent in flush() (s, this thread)
        self.executor_ = None
        qos = T.qos_reliable(opts.queue_depth)
        run = None if opts.run_id < 0 else opts.run_id      # --run-id: this run's messages only (topics.RUN_ID)
        self.state_run = RunFilter(State, run, {"header.frame_id": T.STATE_FRAME_ID})
        self.status_run = RunFilter(ControllerStatus, run)
        self.create_subscription(State, T.TOPIC_STATE, self._on_state, qos, raw=True)
        self.create_subscription(ControllerStatus, T.TOPIC_STATUS, self._on_status, qos, raw=True)
        self.create_timer(opts.flush_period_s, self.flush)
        if opts.ready_file:
            Path(opts.ready_file).write_text(str(os.getpid()))

    def _on_status(self, data: bytes) -> None:
        if self.status_run.accept(data):
            self.status_buf.add(data)

    def _on_state(self, data: bytes) -> None:
        if not self.state_run.accept(data):
            return
        if self.cpu_first is None:
            self.cpu_first, self.wall_first = time.process_time(), time.monotonic()
        self.state_buf.add(data)

    def flush(self) -> None:
        c0 = time.thread_time()
        s = self.state_buf.drain()
        if s is not None:
            self.rows += rv.send_state(s, self.stream, pose_mask=self.pose.mask(s["t_s"]))
            pos = np.stack([s["position_enu_m.x"], s["position_enu_m.y"], s["position_enu_m.z"]], axis=1)
            self.path.update(s["t_s"], pos, self.stream)
        st = self.status_buf.drain()
        if st is not None:
            self.status_rows += rv.send_status(st, self.stream)
        self.cpu_flush += time.thread_time() - c0

    def spin_loop(self, executor) -> int:
        self.executor_ = executor
        while not stop_requested() and rclpy.ok():
            executor.spin_once(timeout_sec=SPIN_POLL_S)
        return 0

    def on_shutdown(self) -> None:
        """Take what DDS still holds (a lockstep run may be ahead of us), send it, finalize the file."""
        try:
            t_end = time.monotonic() + 2.0
            while self.executor_ is not None and time.monotonic() < t_end:
                n0 = len(self.state_buf) + len(self.status_buf)
                self.executor_.spin_once(timeout_sec=0.05)
                if len(self.state_buf) + len(self.status_buf) == n0:
                    break
        except Exception:  # noqa: BLE001 -- the context may be shut down already (SIGINT)
            pass
        self.flush()
        self.stream.flush()
        self.stream.disconnect()
        print(self.summary(), file=sys.stderr)
        save = self.opts.save
        if save and self.opts.rrd_footer == "finalize":
            t0 = time.monotonic()
            why = finalize_rrd(save)
            if why is None:
                print(f"{PROG}: {save}: footer written ({time.monotonic() - t0:.2f} s)", file=sys.stderr)
            else:
                print(f"{PROG}: warning: {save} left without its footer: {why}; "
                      f"`rerun rrd merge -o OUT.rrd {save}` adds it", file=sys.stderr)

    def summary(self) -> str:
        if self.cpu_first is None:
            return f"{PROG}: logged 0 state rows"
        cpu = time.process_time() - self.cpu_first
        wall = time.monotonic() - self.wall_first
        foreign = self.state_run.foreign + self.status_run.foreign
        return (f"{PROG}: logged {self.rows} state rows, {self.status_rows} status rows; foreign {foreign}; "
                f"cpu_streaming_s={cpu:.3f} wall_streaming_s={wall:.3f} cpu_flush_s={self.cpu_flush:.3f} "
                f"nice={os.nice(0)} sched={'idle' if os.sched_getscheduler(0) == os.SCHED_IDLE else 'normal'}")


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog=PROG, description="Stream an orni run to rerun (live and/or .rrd).")
    p.add_argument("--connect", default=DEFAULT_URL, help=f"viewer URL (default {DEFAULT_URL})")
    p.add_argument("--no-connect", action="store_true", help="do not stream to a viewer (use with --save)")
    p.add_argument("--save", help="also write everything to this .rrd file")
    p.add_argument("--flush-period-s", type=float, default=None,
                   help=f"wall seconds between batches (default {FLUSH_PERIOD_LIVE_S} with a live viewer, "
                        f"{FLUSH_PERIOD_FILE_S} with --no-connect: every batch is one rerun chunk per entity, and "
                        "chunks cost file size and, with the RRD footer, memory)")
    p.add_argument("--rrd-footer", choices=("finalize", "live", "none"), default="finalize",
                   help="the .rrd footer (chunk manifest): 'finalize' (default) writes the file without it while the "
                        "run lasts (flat memory) and rewrites it with the footer at exit (`rerun rrd merge`); 'live' "
                        "keeps the manifest in memory (about 0.2 kB per chunk) and writes it at close; 'none' leaves "
                        "the file without it (`rerun rrd verify` rejects it until `rerun rrd merge` rewrites it)")
    p.add_argument("--no-rrd-footer", dest="rrd_footer", action="store_const", const="none",
                   help="same as --rrd-footer none")
    p.add_argument("--pose-hz", type=float, default=50.0,
                   help="3-D pose/wing/tail updates per second of SIM time (default 50; 0 = every State). "
                        "Plots always get every sample")
    p.add_argument("--nice", type=int, default=10,
                   help="raise this process's nice value by N (default 10; 0 = unchanged) so that the lockstep "
                        "nodes (plant, mrac, pilot) win the CPU")
    p.add_argument("--sched", choices=("idle", "normal"), default="idle",
                   help="CPU scheduling class of this process and its DDS / rerun threads: 'idle' (default, Linux "
                        "SCHED_IDLE: runs only on CPU time nothing else wants, so it cannot slow the simulation "
                        "down; it catches up from the DDS history, keep-last 10000, when the run pauses or ends) "
                        "or 'normal'")
    p.add_argument("--queue-depth", type=int, default=T.QOS_DEPTH,
                   help=f"subscription history depth (messages; default {T.QOS_DEPTH}, orni_sim.ros.topics.QOS_DEPTH)")
    p.add_argument("--ready-file", help="touch this file once subscribed (tests/launchers)")
    p.add_argument("--run-id", type=int, default=-1, metavar="N",
                   help="show run N only (orni_msgs run_id; -1, the default: every run)")
    return p


def options(argv: list) -> "tuple[argparse.Namespace | None, str]":
    """(options, "") or (None, the one-line reason they are bad)."""
    opts = build_parser().parse_args(remove_ros_args(argv)[1:])
    if opts.flush_period_s is None:
        opts.flush_period_s = FLUSH_PERIOD_FILE_S if opts.no_connect else FLUSH_PERIOD_LIVE_S
    for bad, why in ((not opts.flush_period_s > 0, "--flush-period-s must be > 0"),
                     (not opts.pose_hz >= 0, "--pose-hz must be >= 0"),
                     (not 0 <= opts.nice <= 19, "--nice must be in 0..19"),
                     (opts.queue_depth < 1, "--queue-depth must be >= 1"),
                     (not -1 <= opts.run_id <= T.RUN_ID_MAX, f"--run-id must be in -1..{T.RUN_ID_MAX}")):
        if bad:
            return None, why
    return opts, ""


def lower_priority(opts) -> None:
    """Before rclpy.init and rerun's threads, which inherit it: nice and SCHED_IDLE."""
    if opts.nice:
        os.nice(opts.nice)
    if opts.sched == "idle":
        try:
            os.sched_setscheduler(0, os.SCHED_IDLE, os.sched_param(0))
        except (OSError, AttributeError) as exc:
            print(f"{PROG}: warning: --sched idle: cannot use SCHED_IDLE ({type(exc).__name__}); normal scheduling",
                  file=sys.stderr, flush=True)


def main(argv=None) -> int:
    full = sys.argv if argv is None else [PROG] + list(argv)
    opts, why = options(full)
    if opts is None:
        print(f"{PROG}: error: {why}", file=sys.stderr)
        return 2
    if opts.rrd_footer == "finalize" and "RUST_LOG" not in os.environ:
        # the file is footerless on purpose until finalize_rrd(): silence rerun's warning about it
        os.environ["RUST_LOG"] = "warn,re_log_encoding::rrd::file_sink=error"
    lower_priority(opts)
    return run_node(PROG, lambda: ViewerNode(opts), full, cli_options=True)


if __name__ == "__main__":
    sys.exit(main())
