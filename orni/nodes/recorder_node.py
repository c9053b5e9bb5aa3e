"""``recorder``: record every orni topic plus ``/clock`` into one rosbag2-profile MCAP file.

    python -m orni.nodes.recorder_node -o run.mcap [--scenario FILE] [--params FILE ...]
    ros2 run orni recorder --ros-args -p output:=run.mcap

ROS parameters (each also a command-line option): ``output`` (path, default
``orni_<UTC date-time>.mcap``), ``topics`` (extra topics), ``discover`` (bool, default true: also
record any other ``/orni/...`` topic that appears), ``chunk_size_bytes`` (default 65536),
``chunk_period_s`` (default 1.0, sim time), ``compression`` (zstd|lz4|none), ``scenario_file``,
``params_files`` (embedded in the ``orni`` metadata record), ``queue_depth`` (default 10000, as orni_sim.ros.runner.QOS_DEPTH),
``run_id`` (default -1: every run; ``orni run`` gives its own).

With a ``run_id`` the recorder keeps its run only (:data:`orni_sim.ros.topics.RUN_ID`): State,
TailCommand, PilotCommand and ControllerStatus of another run are counted ("foreign") and not
written; per topic a step is written once (a State the plant published again, the answer repeated
for it, a pilot window re-sent to a late subscriber: counted as "repeats"); and ``/clock``, which
cannot say which run it belongs to, is not subscribed but written from the run's own States -- one
tick per State with its stamp, the bytes the plant's Clock carries.

Messages are taken raw (CDR bytes, no deserialization); ``log_time`` is the sim time read from
each message's own stamp (bytes 4..12; every orni type and ``/clock`` starts with one).
SIGINT and SIGTERM finish the file; a SIGKILL leaves every complete chunk, which
``orni mcap recover`` restores.
"""
from __future__ import annotations

import argparse
import datetime as _dt
import importlib
import os
import sys
from pathlib import Path

import yaml
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.utilities import remove_ros_args

from orni.recording import ORNI_TOPICS
from orni.recording.mcap_writer import (
    RecordingWriter,
    cdr_stamp_ns,
    first_field_is_stamp,
    normalize_type,
    qos_from_rclpy,
    schema_text,
)
from orni_sim.base.errors import OrniError
from orni_sim.ros import topics as T
from orni_sim.ros.cdr import FixedCodec
from orni_sim.ros.runner import run_node
from orni_sim.ros.wire import RunFilter

PROG = "recorder"


def _import_msg_class(type_name: str):
    pkg, ns, name = type_name.split("/")
    try:
        return getattr(importlib.import_module(f"{pkg}.{ns}"), name)
    except (ImportError, AttributeError):
        return None


def _build_metadata(scenario_file: str, params_files: list, argv: list) -> dict:
    meta = {"recorded_by": "orni recorder", "command_line": " ".join(argv)}
    if scenario_file:
        p = Path(scenario_file)
        if not p.is_file():
            raise OrniError(f"scenario_file: {p}: file not found")
        meta["scenario_file"] = str(p)
        meta["scenario_yaml"] = p.read_text(encoding="utf-8")
    params = {}
    for f in params_files:
        p = Path(f)
        if not p.is_file():
            raise OrniError(f"params_files: {p}: file not found")
        try:
            params[p.name] = yaml.safe_load(p.read_text(encoding="utf-8"))
        except yaml.YAMLError:
            raise OrniError(f"params_files: {p}: invalid YAML") from None
    if params:
        meta["parameters_yaml"] = yaml.safe_dump(params, sort_keys=True)
        meta["parameters_files"] = ",".join(str(f) for f in params_files)
    return meta


class RecorderNode(Node):
    """Subscribes raw to every orni topic (and any new /orni/... one) and writes the bytes to MCAP."""

    def __init__(self, opts):
        super().__init__("orni_recorder")
        d = self.declare_parameter
        self.output = Path(d("output", opts.output).value)
        extra = list(d("topics", list(opts.topics) or [""]).value)
        self.discover = bool(d("discover", opts.discover).value)
        chunk = int(d("chunk_size_bytes", opts.chunk_size_bytes).value)
        period = float(d("chunk_period_s", opts.chunk_period_s).value)
        comp = str(d("compression", opts.compression).value)
        scen = str(d("scenario_file", opts.scenario or "").value)
        pfiles = [p for p in d("params_files", list(opts.params) or [""]).value if p]
        self.depth = int(d("queue_depth", opts.queue_depth).value)
        run_id = int(d("run_id", opts.run_id).value)
        if not -1 <= run_id <= T.RUN_ID_MAX:
            raise OrniError(f"run_id: {run_id} is not in -1..{T.RUN_ID_MAX}")
        self.run_id = None if run_id < 0 else run_id
        self.filters: dict = {}       # topic -> RunFilter (with a run_id)
        self.last_step: dict = {}     # topic -> last step written (with a run_id)
        self.repeats = 0
        meta = _build_metadata(scen, pfiles, sys.argv)
        self.writer = RecordingWriter(self.output, chunk_size_bytes=chunk, chunk_period_s=period,
                                      compression=comp, metadata=meta)
        self.subs = {}
        self.stamped = {}
        self.sub_reliable = {}
        self.last_clock_ns = 0
        self.wanted = dict(ORNI_TOPICS)
        if self.run_id is not None:
            self.wanted.pop(T.TOPIC_CLOCK, None)          # written from the run's States (module docstring)
            from rosgraph_msgs.msg import Clock

            self.clock_codec = FixedCodec(Clock)
            self.clock_codec.self_check()
        for t in extra:
            if t:
                self.wanted.setdefault(t, "")
        for topic, typ in self.wanted.items():
            if typ:
                self._subscribe(topic, typ)
        self.timer = self.create_timer(0.5, self._discover)
        self._discover()
        self.get_logger().info(f"recording to {self.output}")

    def _qos_for(self, topic):
        infos = self.get_publishers_info_by_topic(topic)
        offered = [qos_from_rclpy(i.qos_profile) for i in infos]
        reliable = all(o.reliability == "reliable" for o in offered) if offered else True
        qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=self.depth,
                         reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
                         durability=DurabilityPolicy.VOLATILE)
        return qos, offered, reliable

    def _subscribe(self, topic, typ):
        typ = normalize_type(typ)
        cls = _import_msg_class(typ)
        if cls is None:
            self.get_logger().warning(f"{topic}: type {typ} not importable; not recorded")
            return
        qos, offered, reliable = self._qos_for(topic)
        try:
            # the channel itself is registered at the first message, when the offering
            # publishers are known (their QoS goes into offered_qos_profiles)
            schema_text(typ)
            self.stamped[topic] = first_field_is_stamp(typ)
        except OrniError as err:
            self.get_logger().warning(f"{topic}: {err}; not recorded")
            return
        if topic in self.subs:
            self.destroy_subscription(self.subs[topic])
        if self.run_id is not None and "run_id" in cls.get_fields_and_field_types():
            strings = {"header.frame_id": T.STATE_FRAME_ID} if topic == T.TOPIC_STATE else None
            self.filters[topic] = RunFilter(cls, self.run_id, strings)
        self.subs[topic] = self.create_subscription(cls, topic, self._make_cb(topic), qos, raw=True)
        self.sub_reliable[topic] = reliable
        self.wanted[topic] = typ

    def _make_cb(self, topic):
        w = self.writer
        stamped = self.stamped[topic]
        is_clock = topic == "/clock"
        flt = self.filters.get(topic)
        clock_from_state = flt is not None and topic == T.TOPIC_STATE

        def cb(data):
            if flt is not None:
                if not flt.accept(data):
                    return
                step = flt.codec.peek(data, "step")
                if step is not None:
                    if step <= self.last_step.get(topic, -1):
                        self.repeats += 1
                        return
                    self.last_step[topic] = step
            if not w.has_topic(topic):
                offered = self._qos_for(topic)[1]
                w.add_topic(topic, self.wanted[topic], offered or None)
            if stamped:
                t = cdr_stamp_ns(data)
                if is_clock or clock_from_state:
                    self.last_clock_ns = t
            else:
                t = self.last_clock_ns
            w.write(topic, data, t)
            if clock_from_state:
                self._write_clock(t)
        return cb

    def _write_clock(self, t_ns: int) -> None:
        """The run's /clock tick of a State stamped ``t_ns`` (the plant publishes one per State)."""
        w = self.writer
        if not w.has_topic(T.TOPIC_CLOCK):
            w.add_topic(T.TOPIC_CLOCK, ORNI_TOPICS[T.TOPIC_CLOCK], self._qos_for(T.TOPIC_CLOCK)[1] or None)
        sec, nsec = divmod(t_ns, 1_000_000_000)
        if self.clock_codec.ok:
            data = self.clock_codec.encode((sec, nsec))
        else:
            from rclpy.serialization import serialize_message
            from rosgraph_msgs.msg import Clock

            m = Clock()
            m.clock.sec, m.clock.nanosec = sec, nsec
            data = serialize_message(m)
        w.write(T.TOPIC_CLOCK, data, t_ns)

    def _discover(self):
        for topic, types in self.get_topic_names_and_types():
            if not types:
                continue
            if topic in self.subs:
                # a best-effort publisher appeared on a topic we subscribed reliably: follow it
                if self.sub_reliable.get(topic) and any(
                        o.reliability != "reliable" for o in self._qos_for(topic)[1]):
                    self._subscribe(topic, self.wanted[topic])
                continue
            if topic in self.wanted or (self.discover and topic.startswith("/orni/")):
                self._subscribe(topic, types[0])

    def close(self):
        self.writer.close()

    def on_shutdown(self) -> None:
        """SIGINT / SIGTERM / a normal end: finish the file (every message taken so far)."""
        self.close()
        st = self.writer.stats
        foreign = sum(f.foreign for f in self.filters.values())
        print(f"{PROG}: wrote {st.messages} messages in {st.chunks} chunks to {self.output} "
              f"({', '.join(f'{k} {v}' for k, v in st.per_topic.items())})"
              + (f"; run {self.run_id}: foreign {foreign}, repeats {self.repeats} (not written)"
                 if self.run_id is not None else ""), file=sys.stderr)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog=PROG, description="Record the orni topics and /clock to one MCAP file.")
    stamp = _dt.datetime.now(_dt.timezone.utc).strftime("%Y%m%dT%H%M%SZ")
    p.add_argument("-o", "--output", default=f"orni_{stamp}.mcap", help="output .mcap path")
    p.add_argument("--topics", nargs="*", default=[], help="extra topics to record")
    p.add_argument("--no-discover", dest="discover", action="store_false",
                   help="record only the fixed topic list (default: also any /orni/... topic)")
    p.add_argument("--chunk-size-bytes", type=int, default=64 * 1024)
    p.add_argument("--chunk-period-s", type=float, default=1.0, help="sim seconds per chunk at most")
    p.add_argument("--compression", choices=["zstd", "lz4", "none"], default="zstd")
    p.add_argument("--scenario", help="scenario YAML to embed")
    p.add_argument("--params", nargs="*", default=[], help="parameter YAML files to embed")
    p.add_argument("--queue-depth", type=int, default=10000, help="subscription queue depth (messages)")
    p.add_argument("--ready-file", help="touch this file once the subscriptions exist (for tests/launchers)")
    p.add_argument("--run-id", type=int, default=-1, metavar="N",
                   help="record run N only (orni_msgs run_id; -1, the default: every run); /clock from its States")
    return p


def main(argv: "list[str] | None" = None) -> int:
    full = sys.argv if argv is None else [PROG] + list(argv)
    opts = build_parser().parse_args(remove_ros_args(full)[1:])

    def make():
        node = RecorderNode(opts)
        if opts.ready_file:
            Path(opts.ready_file).write_text(str(os.getpid()))
        return node

    return run_node(PROG, make, full, cli_options=True)


if __name__ == "__main__":
    sys.exit(main())
