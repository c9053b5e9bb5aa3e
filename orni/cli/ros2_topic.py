"""``ros2 topic list | echo | hz`` for the pip-only venv (the ``ros2`` shim, tools/ros2, runs this).

ros2cli is not on PyPI, so the first verbs a ROS user reaches for are provided here, on rclpy, with
the same DDS policy as every orni process (loopback unless the user chose otherwise), on the domain the
environment names (``ROS_DOMAIN_ID``; ``orni run`` prints its own).  The output follows ros2cli's:

    ros2 topic list [-t]                       # every topic seen on the domain ([type] with -t)
    ros2 topic echo TOPIC [--once] [-n N]      # each message as YAML, '---' between them
    ros2 topic hz TOPIC [--window N]           # average rate, min / max period, std dev, window, once a second

With a full ROS 2 install the real ``ros2`` is used instead (the shim never shadows it).
"""
from __future__ import annotations

import argparse
import importlib
import math
import sys
import time

PROG = "ros2 topic"
DISCOVERY_S = 2.0      #: how long ``list`` and the type lookup wait for discovery (s)


def _node(name: str):
    import rclpy

    rclpy.init(args=None)
    return rclpy, rclpy.create_node(name, start_parameter_services=False)


def _spin_for(rclpy, node, seconds: float) -> None:
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=min(0.1, max(0.0, end - time.monotonic())))


def _topic_types(rclpy, node, wait_s: float = DISCOVERY_S) -> dict:
    _spin_for(rclpy, node, wait_s)
    return {n: t for n, t in node.get_topic_names_and_types()}


def _msg_class(type_name: str):
    pkg, kind, name = type_name.split("/")
    return getattr(importlib.import_module(f"{pkg}.{kind}"), name)


def to_yaml(msg, indent: int = 0) -> list:
    """A ROS message as ros2cli's YAML lines (nested messages indented, arrays in [ ])."""
    pad = "  " * indent
    out = []
    for field in msg.get_fields_and_field_types():
        v = getattr(msg, field)
        if hasattr(v, "get_fields_and_field_types"):
            out.append(f"{pad}{field}:")
            out += to_yaml(v, indent + 1)
        elif isinstance(v, (list, tuple)) or type(v).__name__ == "ndarray" or hasattr(v, "typecode"):
            items = list(v)
            if items and hasattr(items[0], "get_fields_and_field_types"):
                out.append(f"{pad}{field}:")
                for it in items:
                    sub = to_yaml(it, indent + 2)
                    if sub:
                        out.append(f"{pad}- " + sub[0].lstrip())
                        out += sub[1:]
            else:
                out.append(f"{pad}{field}: [{', '.join(_scalar(x) for x in items)}]")
        else:
            out.append(f"{pad}{field}: {_scalar(v)}")
    return out


def _scalar(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return f"'{v}'" if v == "" or any(c in v for c in ":#{}[],") else v
    if isinstance(v, float):
        return repr(v) if math.isfinite(v) else (".nan" if math.isnan(v) else (".inf" if v > 0 else "-.inf"))
    return str(v)


def _subscribe(rclpy, node, topic: str, cb):
    from rclpy.qos import qos_profile_sensor_data

    types = _topic_types(rclpy, node)
    if topic not in types:
        seen = ", ".join(sorted(types)) or "none"
        raise SystemExit(f"{PROG}: error: no topic {topic!r} on ROS_DOMAIN_ID "
                         f"{_domain()} (seen: {seen}); is the graph running on this domain?")
    cls = _msg_class(types[topic][0])
    # best effort reads a reliable publisher too, and never slows it down
    return node.create_subscription(cls, topic, cb, qos_profile_sensor_data)


def _domain() -> str:
    import os

    return os.environ.get("ROS_DOMAIN_ID", "0")


def cmd_list(args) -> int:
    rclpy, node = _node("orni_topic_list")
    try:
        for n, t in sorted(_topic_types(rclpy, node).items()):
            print(f"{n} [{', '.join(t)}]" if args.show_types else n)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


def cmd_echo(args) -> int:
    rclpy, node = _node("orni_topic_echo")
    seen = [0]

    def cb(msg):
        print("\n".join(to_yaml(msg)) + "\n---", flush=True)
        seen[0] += 1

    try:
        _subscribe(rclpy, node, args.topic, cb)
        limit = 1 if args.once else args.n
        while rclpy.ok() and (limit is None or seen[0] < limit):
            rclpy.spin_once(node, timeout_sec=0.2)
    except KeyboardInterrupt:
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


def cmd_hz(args) -> int:
    rclpy, node = _node("orni_topic_hz")
    stamps: list = []

    def cb(_msg):
        stamps.append(time.monotonic())
        del stamps[:-args.window - 1]

    try:
        _subscribe(rclpy, node, args.topic, cb)
        next_print = time.monotonic() + 1.0
        while rclpy.ok():
            rclpy.spin_once(node, timeout_sec=0.05)
            if time.monotonic() >= next_print:
                next_print += 1.0
                if len(stamps) < 2:
                    continue
                d = [b - a for a, b in zip(stamps, stamps[1:])]
                mean = sum(d) / len(d)
                sd = math.sqrt(sum((x - mean) ** 2 for x in d) / len(d))
                print(f"average rate: {1.0 / mean:.3f}\n\tmin: {min(d):.3f}s max: {max(d):.3f}s std dev: "
                      f"{sd:.5f}s window: {len(d)}", flush=True)
                if args.count is not None:
                    args.count -= 1
                    if args.count <= 0:
                        break
    except KeyboardInterrupt:
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog=PROG, description=__doc__.split("\n\n")[0])
    sub = p.add_subparsers(dest="verb", required=True)
    a = sub.add_parser("list", help="the topics on the domain")
    a.add_argument("-t", "--show-types", action="store_true", help="with their types")
    a.set_defaults(fn=cmd_list)
    a = sub.add_parser("echo", help="print a topic's messages as YAML")
    a.add_argument("topic")
    a.add_argument("--once", action="store_true", help="print one message and exit")
    a.add_argument("-n", type=int, default=None, help="print N messages and exit")
    a.set_defaults(fn=cmd_echo)
    a = sub.add_parser("hz", help="a topic's publishing rate, once a second")
    a.add_argument("topic")
    a.add_argument("--window", "-w", type=int, default=1000, help="messages the statistics cover")
    a.add_argument("--count", type=int, default=None, help="stop after this many reports")
    a.set_defaults(fn=cmd_hz)
    args = p.parse_args(argv)
    return args.fn(args)


if __name__ == "__main__":
    sys.exit(main())
