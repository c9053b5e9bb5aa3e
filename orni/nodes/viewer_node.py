"""``viewer``: stream a running orni simulation to rerun (live viewer, ``.rrd`` file, or both).

    rerun --bind 127.0.0.1 &                          # a viewer, listening on loopback only
    python -m orni.nodes.viewer_node                  # -> rerun+http://127.0.0.1:9876/proxy
    python -m orni.nodes.viewer_node --save run.rrd --no-connect
    python -m orni.nodes.viewer_node --connect rerun+http://127.0.0.1:9876/proxy --save run.rrd

Subscribes to ``/orni/state`` and ``/orni/controller_status``, buffers the messages and every
``--flush-period-s`` (wall; default 0.1 s with a live viewer, 1 s with ``--no-connect``) sends the
buffer with ``rr.send_columns`` (one call per entity) -- no per-message logging in the callback,
which only keeps the serialized bytes.  Memory stays flat: the buffers are emptied at each
flush, the flight path is logged in bounded strips, and the ``.rrd`` is written without its footer
while the run lasts -- rerun's FileSink keeps one manifest entry per chunk in memory until close
(measured: +2.2 MiB/min on a 200 Hz run) -- and finalized at exit by ``rerun rrd merge``, which
rewrites it with the footer (``--rrd-footer finalize``, the default; a 10-min, 48 MB file: 1.1 s,
206 MB peak in that separate process).  ``--rrd-footer live`` keeps the footer in memory instead,
``none`` leaves the file without it.
Views and entities: :mod:`orni.recording.rerun_views`.  This node serves nothing: it connects
out to a viewer (loopback by default) and/or writes a file.
"""
from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

from orni_sim.ros.env import ensure_ros_env
from orni_sim.base.errors import OrniError
from orni_sim.ros.network import LOOPBACK_HOST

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


from orni_sim.ros.wire import field_getter as _getter  # noqa: E402


class ColumnBuffer:
    """Append-only per-field lists of decoded messages, drained into numpy arrays (the rerun batch)."""

    def __init__(self, fields):
        self.fields = list(fields)
        self.getters = [_getter(f) for f in self.fields]
        self.rows = []
        self.t = []

    def add(self, msg, t_s):
        self.rows.append([g(msg) for g in self.getters])
        self.t.append(t_s)

    def __len__(self):
        return len(self.rows)

    def drain(self) -> "dict | None":
        if not self.rows:
            return None
        cols = np.asarray(self.rows, dtype=np.float64).T
        out = {f: cols[i] for i, f in enumerate(self.fields)}
        out["t_s"] = np.asarray(self.t, dtype=np.float64)
        self.rows, self.t = [], []
        return out


# --------------------------------------------------------------------------------------------
# Raw CDR: the callback keeps the serialized bytes; the flush decodes a whole batch with numpy
# --------------------------------------------------------------------------------------------
_PRIM = {"double": "<f8", "float": "<f4", "boolean": "u1", "octet": "u1", "char": "u1", "uint8": "u1",
         "int8": "i1", "uint16": "<u2", "int16": "<i2", "uint32": "<u4", "int32": "<i4", "uint64": "<u8",
         "int64": "<i8"}
_CDR_HEADER = 4          # encapsulation header (CDR_LE: 00 01 00 00); alignment counts from its end


# [(flattened field name, primitive type or 'string')] in wire order: the serialized-message layout
# walker the nodes use too (TypeError on arrays / sequences)
from orni_sim.ros.cdr import leaves as _leaves  # noqa: E402


def _walk(leaves, data: bytes):
    """Byte offsets {field: (offset, numpy dtype)} of one serialized message, and the offsets of
    its string-length words (XCDR1 plain, little endian)."""
    pos = 0
    offs, str_len_offs = {}, []
    for name, typ in leaves:
        if typ == "string":
            pos = (pos + 3) & ~3
            str_len_offs.append(_CDR_HEADER + pos)
            n = int.from_bytes(data[_CDR_HEADER + pos:_CDR_HEADER + pos + 4], "little")
            pos += 4 + n
            continue
        dt = _PRIM[typ]
        size = int(dt[-1])
        pos = (pos + size - 1) & ~(size - 1)
        offs[name] = (_CDR_HEADER + pos, dt)
        pos += size
    return offs, str_len_offs


class RawColumnBuffer:
    """Serialized messages of one type (the subscription's ``raw=True`` bytes), decoded per batch.

    ``add`` only appends the bytes (no message object, no getattr chain).  ``drain`` joins the
    batch and reads every wanted field of every message as one strided numpy view (all messages of
    a batch normally have the same layout: the only variable parts are strings such as
    ``header.frame_id``, checked per message).  The output is the same dict :class:`ColumnBuffer`
    gives (float64 columns + ``t_s`` = header stamp in s), bit for bit: :meth:`self_check` proves it
    on a probe message at start-up, and a message type the decoder cannot handle falls back to
    ``rclpy.serialization.deserialize_message`` at flush time.
    """

    def __init__(self, msg_type, fields):
        self.msg_type = msg_type
        self.fields = list(fields)
        self.raw: list = []
        try:
            self.leaves = _leaves(msg_type)
            names = {n for n, _ in self.leaves}
            missing = [f for f in self.fields + ["header.stamp.sec", "header.stamp.nanosec"] if f not in names]
            if missing:
                raise TypeError(f"no field {missing[0]}")
            self.fast = True
        except TypeError:
            self.leaves, self.fast = [], False
        self._fallback = ColumnBuffer(self.fields)

    def add(self, data: bytes) -> None:
        self.raw.append(data)

    def __len__(self):
        return len(self.raw)

    def self_check(self) -> bool:
        """Decode a probe message with distinct values in every field; False -> use the fallback."""
        if not self.fast:
            return False
        from rclpy.serialization import serialize_message

        m = self.msg_type()
        vals = {}
        for k, (name, typ) in enumerate(self.leaves):
            parts = name.split(".")
            obj = m
            for p_ in parts[:-1]:
                obj = getattr(obj, p_)
            if typ == "string":
                setattr(obj, parts[-1], "x" * (3 + k % 5))
                continue
            v = {"<f8": 0.1 + k * 1.0000001, "<f4": float(np.float32(0.5 + k)), "u1": k % 2 == 1} \
                .get(_PRIM[typ], 7 + k)
            if typ == "boolean":
                v = bool(k % 2)
            elif typ in ("octet", "char"):
                v = bytes([k % 200]) if typ == "octet" else chr(65 + k % 26)
            setattr(obj, parts[-1], v)
            vals[name] = v
        data = serialize_message(m)
        if data[:2] != b"\x00\x01":          # not CDR little endian
            self.fast = False
            return False
        ref = ColumnBuffer(self.fields)
        ref.add(m, m.header.stamp.sec + m.header.stamp.nanosec * 1e-9)
        a = ref.drain()
        self.raw = [data, data]
        b = self.drain()
        ok = all(np.array_equal(np.repeat(a[f], 2), b[f]) for f in self.fields) and \
            np.array_equal(np.repeat(a["t_s"], 2), b["t_s"])
        self.fast = bool(ok)
        return self.fast

    def _decode(self, joined: bytes, n: int, size: int, offs: dict, out: dict, idx=None) -> None:
        def col(name):
            o, dt = offs[name]
            return np.ndarray((n,), dtype=dt, buffer=joined, offset=o, strides=(size,)).astype(np.float64)

        sec, nsec = col("header.stamp.sec"), col("header.stamp.nanosec")
        cols = {f: col(f) for f in self.fields}
        cols["t_s"] = sec + nsec * 1e-9
        for k, v in cols.items():
            if idx is None:
                out[k] = v
            else:
                out[k][idx] = v[0]

    def drain(self) -> "dict | None":
        raw, self.raw = self.raw, []
        if not raw:
            return None
        if not self.fast:
            from rclpy.serialization import deserialize_message

            for d in raw:
                m = deserialize_message(d, self.msg_type)
                self._fallback.add(m, m.header.stamp.sec + m.header.stamp.nanosec * 1e-9)
            return self._fallback.drain()
        n = len(raw)
        offs, slens = _walk(self.leaves, raw[0])
        size = len(raw[0])
        joined = b"".join(raw)
        same = len(joined) == n * size and all(len(d) == size for d in raw)
        if same and slens:
            for o in slens:
                w = np.ndarray((n,), dtype="<u4", buffer=joined, offset=o, strides=(size,))
                if not (w == w[0]).all():
                    same = False
                    break
        out: dict = {}
        if same:
            self._decode(joined, n, size, offs, out)
            return out
        # mixed layouts (strings of different lengths in one batch): decode message by message
        for k in self.fields + ["t_s"]:
            out[k] = np.empty(n, dtype=np.float64)
        for i, d in enumerate(raw):
            o, _ = _walk(self.leaves, d)
            self._decode(d, 1, len(d), o, out, idx=i)
        return out


def make_stream(connect: "str | None", save: "str | None", application_id: str = "orni",
                write_footer: bool = True):
    """RecordingStream with a GrpcSink (``connect``) and/or a FileSink (``save``).

    ``write_footer=False``: the FileSink writes no RRD footer.  With a footer, rerun keeps a
    manifest entry for every chunk in memory until the file is closed (about 0.2 kB per chunk,
    measured), so memory grows with the number of ``send_columns`` calls; without it memory stays
    flat, but ``rerun rrd verify`` rejects the file until ``rerun rrd optimize`` rewrites it.
    """
    import rerun as rr

    from orni.recording.rerun_views import blueprint

    stream = rr.RecordingStream(application_id)
    sinks = []
    if connect:
        sinks.append(rr.GrpcSink(connect))
    if save:
        sinks.append(rr.FileSink(save, write_footer=write_footer))
    if not sinks:
        raise OrniError("viewer: nothing to do: give --connect URL and/or --save FILE.rrd")
    stream.set_sinks(*sinks, default_blueprint=blueprint())
    return stream


def finalize_rrd(path: "str | Path") -> "str | None":
    """Rewrite a footerless ``.rrd`` with its footer (``rerun rrd merge``, atomic rename).
    Returns None, or a one-line reason it was left as it is."""
    import shutil
    import subprocess
    from pathlib import Path

    p = Path(path)
    if not p.is_file():
        return f"{p}: not written"
    exe = Path(sys.prefix) / "bin" / "rerun"
    exe = str(exe) if exe.is_file() else shutil.which("rerun")
    if exe is None:
        return "no `rerun` command to finalize it with"
    tmp = p.with_name(p.name + ".merge.tmp")
    try:
        r = subprocess.run([exe, "rrd", "merge", "-o", str(tmp), str(p)], capture_output=True, text=True,
                           timeout=600, stdin=subprocess.DEVNULL)
    except (OSError, subprocess.TimeoutExpired) as exc:
        tmp.unlink(missing_ok=True)
        return f"`rerun rrd merge` failed ({type(exc).__name__})"
    if r.returncode != 0 or not tmp.is_file():
        tmp.unlink(missing_ok=True)
        last = (r.stderr.strip().splitlines() or ["no output"])[-1]
        return f"`rerun rrd merge` exited {r.returncode} ({last[:200]})"
    os.replace(tmp, p)
    return None


def make_viewer_node(opts):
    from rclpy.node import Node
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    from orni_msgs.msg import ControllerStatus, State

    from orni.recording import rerun_views as rv

    class ViewerNode(Node):
        def __init__(self):
            super().__init__("orni_viewer")
            self.stream = make_stream(None if opts.no_connect else opts.connect, opts.save,
                                      write_footer=opts.rrd_footer == "live")
            rv.log_static(self.stream)
            self.state_buf = RawColumnBuffer(State, STATE_FIELDS)
            self.status_buf = RawColumnBuffer(ControllerStatus, STATUS_FIELDS)
            for b in (self.state_buf, self.status_buf):
                if not b.self_check():
                    print(f"{PROG}: warning: raw decoder off for {b.msg_type.__name__} (slower path)",
                          file=sys.stderr, flush=True)
            self.path = rv.PathLogger(strip_points=PATH_STRIP_POINTS)
            self.pose = rv.PoseDecimator(opts.pose_hz)
            self.rows = 0
            self.status_rows = 0
            self.cpu_first = None          # process CPU time (s) at the first message
            self.cpu_flush = 0.0           # CPU spent in flush() (s, this thread)
            self.wall_first = None
            qos = QoSProfile(depth=opts.queue_depth, reliability=ReliabilityPolicy.RELIABLE)
            self.create_subscription(State, "/orni/state", self._on_state, qos, raw=True)
            self.create_subscription(ControllerStatus, "/orni/controller_status", self.status_buf.add, qos, raw=True)
            self.create_timer(opts.flush_period_s, self.flush)

        def _on_state(self, data):
            if self.cpu_first is None:
                self.cpu_first, self.wall_first = time.process_time(), time.monotonic()
            self.state_buf.add(data)

        def flush(self):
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

        def close(self):
            self.flush()
            self.stream.flush()
            self.stream.disconnect()

        def summary(self) -> str:
            if self.cpu_first is None:
                return f"{PROG}: logged 0 state rows"
            cpu = time.process_time() - self.cpu_first
            wall = time.monotonic() - self.wall_first
            return (f"{PROG}: logged {self.rows} state rows, {self.status_rows} status rows; "
                    f"cpu_streaming_s={cpu:.3f} wall_streaming_s={wall:.3f} cpu_flush_s={self.cpu_flush:.3f} "
                    f"nice={os.nice(0)} sched={'idle' if os.sched_getscheduler(0) == os.SCHED_IDLE else 'normal'}")

    return ViewerNode()


def build_parser():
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
    p.add_argument("--queue-depth", type=int, default=None,
                   help="subscription history depth (messages; default orni_sim.ros.runner.QOS_DEPTH)")
    p.add_argument("--ready-file", help="touch this file once subscribed (tests/launchers)")
    return p


def _fail(msg: str) -> int:
    print(f"{PROG}: error: {msg}", file=sys.stderr)
    return 2


def main(argv=None) -> int:
    try:
        ensure_ros_env()             # the DDS configuration (orni_sim.ros.network), before rclpy.init
    except OrniError as err:
        print(f"{PROG}: error: {err}", file=sys.stderr)
        return err.exit_code
    from orni_sim.ros.network import log_line

    print(log_line(PROG), file=sys.stderr, flush=True)
    import signal
    from pathlib import Path

    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rclpy.signals import SignalHandlerOptions
    from rclpy.utilities import remove_ros_args

    from orni_sim.ros.runner import SPIN_POLL_S, make_executor

    full = sys.argv if argv is None else [PROG] + list(argv)
    opts = build_parser().parse_args(remove_ros_args(full)[1:])
    if opts.flush_period_s is None:
        opts.flush_period_s = FLUSH_PERIOD_FILE_S if opts.no_connect else FLUSH_PERIOD_LIVE_S
    if not opts.flush_period_s > 0:
        return _fail("--flush-period-s must be > 0")
    if not opts.pose_hz >= 0:
        return _fail("--pose-hz must be >= 0")
    if not 0 <= opts.nice <= 19:
        return _fail("--nice must be in 0..19")
    if opts.queue_depth is None:
        from orni_sim.ros.topics import QOS_DEPTH

        opts.queue_depth = QOS_DEPTH
    if opts.queue_depth < 1:
        return _fail("--queue-depth must be >= 1")
    if opts.nice:
        # before rclpy.init: the DDS threads inherit it (Linux nice is per thread, copied at creation)
        os.nice(opts.nice)
    if opts.rrd_footer == "finalize" and "RUST_LOG" not in os.environ:
        # the file is footerless on purpose until finalize_rrd(): silence rerun's warning about it
        os.environ["RUST_LOG"] = "warn,re_log_encoding::rrd::file_sink=error"
    if opts.sched == "idle":
        # also before rclpy.init and rerun's threads: they inherit the policy
        try:
            os.sched_setscheduler(0, os.SCHED_IDLE, os.sched_param(0))
        except (OSError, AttributeError) as exc:
            print(f"{PROG}: warning: --sched idle: cannot use SCHED_IDLE ({type(exc).__name__}); normal scheduling",
                  file=sys.stderr, flush=True)
    term = []
    signal.signal(signal.SIGINT, signal.default_int_handler)
    # SIGINT: KeyboardInterrupt; SIGTERM: a flag polled by the spin loop (as orni_sim.ros.runner)
    rclpy.init(args=full, signal_handler_options=SignalHandlerOptions.SIGINT)
    signal.signal(signal.SIGTERM, lambda signum, frame: term.append(signum))
    node = None
    executor = None
    try:
        executor = make_executor()
        node = make_viewer_node(opts)
        executor.add_node(node)
        if opts.ready_file:
            Path(opts.ready_file).write_text(str(os.getpid()))
        while not term and rclpy.ok():
            executor.spin_once(timeout_sec=SPIN_POLL_S)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except OrniError as err:
        print(f"{PROG}: error: {err}", file=sys.stderr)
        return err.exit_code
    finally:
        if node is not None:
            # everything still queued in DDS (a lockstep run may be ahead of us) is taken first
            try:
                t_end = time.monotonic() + 2.0
                while time.monotonic() < t_end:
                    n0 = len(node.state_buf) + len(node.status_buf)
                    executor.spin_once(timeout_sec=0.05)
                    if len(node.state_buf) + len(node.status_buf) == n0:
                        break
            except Exception:  # noqa: BLE001 -- the context may be shut down already
                pass
            node.close()
            print(node.summary(), file=sys.stderr)
            if opts.save and opts.rrd_footer == "finalize":
                t0 = time.monotonic()
                why = finalize_rrd(opts.save)
                if why is None:
                    print(f"{PROG}: {opts.save}: footer written ({time.monotonic() - t0:.2f} s)", file=sys.stderr)
                else:
                    print(f"{PROG}: warning: {opts.save} left without its footer: {why}; "
                          f"`rerun rrd merge -o OUT.rrd {opts.save}` adds it", file=sys.stderr)
            node.destroy_node()
        if executor is not None:
            executor.shutdown()
        if rclpy.ok():
            rclpy.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
