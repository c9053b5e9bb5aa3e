"""Republish a recording onto ROS topics, with ``/clock`` (for people without ``ros2 bag play``).

Messages go out raw (the recorded CDR bytes, no decode/encode) in ``log_time`` order, paced so
that ``rate`` s of recording take 1 s of wall time (``rate <= 0``: as fast as possible).  If the
recording has no ``/clock``, one is synthesized from each message's ``log_time``.
Publishers offer the recorded reliability/durability (from ``offered_qos_profiles``), depth 1000.
"""
from __future__ import annotations

import importlib
import time
from dataclasses import dataclass, field

from orni.recording.mcap_file import McapFile
from orni.recording.mcap_writer import RecordingError


@dataclass
class ReplayStats:
    messages: int = 0
    dropped: int = 0          # refused by the middleware PUBLISH_RETRIES times in a row
    per_topic: dict = field(default_factory=dict)
    sim_span_s: float = 0.0
    wall_s: float = 0.0

    @property
    def speed_x(self) -> float:
        return self.sim_span_s / self.wall_s if self.wall_s > 0 else float("inf")

    def as_dict(self) -> dict:
        return {"messages": self.messages, "dropped": self.dropped, "per_topic": dict(self.per_topic),
                "sim_span_s": self.sim_span_s,
                "wall_s": self.wall_s, "speed_x_real_time": self.speed_x}


def _msg_class(type_name: str):
    pkg, ns, name = type_name.split("/")
    try:
        return getattr(importlib.import_module(f"{pkg}.{ns}"), name)
    except (ImportError, AttributeError):
        raise RecordingError(f"type {type_name}: not importable here (is {pkg} built and on PYTHONPATH?)") from None


def _qos_for(channel, depth: int):
    import yaml
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    rel, dur = ReliabilityPolicy.RELIABLE, DurabilityPolicy.VOLATILE
    try:
        profiles = yaml.safe_load(channel.metadata.get("offered_qos_profiles", "") or "[]") or []
        if profiles:
            p = profiles[0]
            if str(p.get("reliability")) in ("best_effort", "2"):
                rel = ReliabilityPolicy.BEST_EFFORT
            if str(p.get("durability")) in ("transient_local", "1"):
                dur = DurabilityPolicy.TRANSIENT_LOCAL
    except yaml.YAMLError:
        pass
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth, reliability=rel, durability=dur)


#: publish retries when the DDS writer's history is full of unacknowledged samples (a reliable
#: subscriber lagging an unthrottled replay): Fast DDS then fails the write after blocking ~0.1 s
PUBLISH_RETRIES = 50


def _publish_with_backpressure(pub, data: bytes, should_stop) -> bool:
    """Publish; when the writer refuses (history full of unacknowledged samples), wait and retry:
    an unthrottled replay then slows to what its slowest reliable subscriber takes.  False after
    PUBLISH_RETRIES refusals (the message is counted as dropped)."""
    import rclpy._rclpy_pybind11 as _c  # RCLError: "cannot publish data"

    for _ in range(PUBLISH_RETRIES):
        try:
            pub.publish(data)
            return True
        except _c.RCLError:
            if should_stop():
                return False
            time.sleep(0.01)
    return False


def replay(node, path, rate: float = 1.0, topics=None, wait_subscribers: int = 0, wait_timeout_s: float = 30.0,
           depth: int = 1000, should_stop=lambda: False, on_start=None, wait_topics=None) -> ReplayStats:
    """Publish ``path`` through ``node`` (an rclpy Node); returns what was sent.  ``on_start()`` is
    called once the file has been checked, before anything is published.  ``wait_subscribers`` N:
    first wait until each of ``wait_topics`` (default: every /orni topic replayed) has N matched
    subscribers -- ``on_start(waiting_for)`` names them -- else RecordingError after
    ``wait_timeout_s`` naming the topics still short of N."""
    import rclpy
    from rosgraph_msgs.msg import Clock

    stats = ReplayStats()
    with McapFile(path) as m:
        p, summary = m.path, m.summary
        pubs = {}
        for cid, ch in summary.channels.items():
            if topics is not None and ch.topic not in topics:
                continue
            sch = summary.schemas.get(ch.schema_id)
            if sch is None or ch.message_encoding != "cdr":
                continue
            pubs[cid] = (ch.topic, node.create_publisher(_msg_class(sch.name), ch.topic, _qos_for(ch, depth)))
            stats.per_topic[ch.topic] = 0
        if not pubs:
            raise RecordingError(f"{p}: no CDR topics to replay")
        # every chunk's CRC before anything is published: a damaged file is refused whole, in one
        # line, rather than half replayed (decompressing is a small part of a replay's cost)
        m.raise_if_damaged()
        watch = {}
        if wait_subscribers > 0:
            by_topic = {t: pb for t, pb in pubs.values()}
            if wait_topics:
                missing = [t for t in wait_topics if t not in by_topic]
                if missing:
                    raise RecordingError(f"--wait-topics: {missing[0]} is not among the replayed topics "
                                         f"({', '.join(sorted(by_topic))})")
                watch = {t: by_topic[t] for t in wait_topics}
            else:
                watch = {t: pb for t, pb in by_topic.items() if t.startswith("/orni/")} or by_topic
        if on_start is not None:
            on_start(sorted(watch))
        has_clock = any(t == "/clock" for t, _ in pubs.values())
        clock_pub = None if has_clock else node.create_publisher(Clock, "/clock", 10)
        if watch:
            end = time.monotonic() + wait_timeout_s
            while any(pb.get_subscription_count() < wait_subscribers for pb in watch.values()):
                rclpy.spin_once(node, timeout_sec=0.02)
                if time.monotonic() > end:
                    short = [f"{t} ({pb.get_subscription_count()})" for t, pb in watch.items()
                             if pb.get_subscription_count() < wait_subscribers]
                    raise RecordingError(f"replay: after {wait_timeout_s:g} s these topics have fewer than "
                                         f"{wait_subscribers} subscriber(s): {', '.join(short)} (--wait-topics "
                                         f"chooses which to wait for)")
            time.sleep(0.3)
        t0_log = None
        t_last = None
        w0 = time.monotonic()
        clk = Clock()
        for _schema, channel, message in m.messages(topics=None if topics is None else sorted(topics)):
            if channel.id not in pubs:
                continue
            if should_stop():
                break
            if t0_log is None:
                t0_log = message.log_time
            if rate > 0:
                due = w0 + (message.log_time - t0_log) * 1e-9 / rate
                d = due - time.monotonic()
                if d > 0:
                    time.sleep(d)
            if clock_pub is not None and message.log_time != t_last:
                clk.clock.sec, clk.clock.nanosec = divmod(message.log_time, 1_000_000_000)
                clock_pub.publish(clk)
            topic, pub = pubs[channel.id]
            if not _publish_with_backpressure(pub, message.data, should_stop):
                stats.dropped += 1
                continue
            stats.per_topic[topic] += 1
            stats.messages += 1
            t_last = message.log_time
        stats.wall_s = time.monotonic() - w0
        stats.sim_span_s = 0.0 if t0_log is None else (t_last - t0_log) * 1e-9
    return stats
