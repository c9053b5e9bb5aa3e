"""Publish synthetic orni steps onto the ROS graph (a stand-in plant for recorder tests/benchmarks).

    python tests/pubtool.py --steps 600 --rate 200 [--wait-subs 1] [--done-file F]

Waits until every publisher has ``--wait-subs`` subscribers, publishes ``--steps`` control steps
(State, TailCommand, ControllerStatus, PilotCommand, /clock) at ``--rate`` Hz (0 = as fast as
possible), prints one JSON line with what it published, then keeps the node alive
``--linger-s`` seconds so reliable delivery completes.
"""
from __future__ import annotations

import argparse
import json
import sys
import time


def main(argv=None) -> int:
    from orni_sim.ros.env import ensure_ros_env

    ensure_ros_env()
    ap = argparse.ArgumentParser(prog="pubtool")
    ap.add_argument("--steps", type=int, default=600)
    ap.add_argument("--rate", type=float, default=200.0, help="steps per wall second (0: unthrottled)")
    ap.add_argument("--wait-subs", type=int, default=1)
    ap.add_argument("--linger-s", type=float, default=1.0)
    ap.add_argument("--depth", type=int, default=1000)
    ap.add_argument("--done-file")
    ap.add_argument("--wait-topics", nargs="*", help="topics whose subscribers to wait for (default: all)")
    a = ap.parse_args(argv)

    import rclpy
    from rclpy.node import Node
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    from synthetic_msgs import step_messages

    rclpy.init()
    node = Node("orni_pubtool")
    qos = QoSProfile(depth=a.depth, reliability=ReliabilityPolicy.RELIABLE)
    pubs = {t: node.create_publisher(type(m), t, qos) for t, m in step_messages(0).items()}
    t0 = time.monotonic()
    waited = [pubs[t] for t in (a.wait_topics or pubs)]
    while any(p.get_subscription_count() < a.wait_subs for p in waited):
        rclpy.spin_once(node, timeout_sec=0.02)
        if time.monotonic() - t0 > 30:
            print("pubtool: error: no subscriber within 30 s", file=sys.stderr)
            return 2
    time.sleep(0.3)  # let discovery settle on both sides
    t_start = time.monotonic()
    for k in range(a.steps):
        for topic, msg in step_messages(k).items():
            pubs[topic].publish(msg)
        if a.rate > 0:
            d = t_start + (k + 1) / a.rate - time.monotonic()
            if d > 0:
                time.sleep(d)
    wall = time.monotonic() - t_start
    print(json.dumps({"steps": a.steps, "per_topic": {t: a.steps for t in pubs}, "wall_s": wall}), flush=True)
    if a.done_file:
        open(a.done_file, "w").write(str(a.steps))
    end = time.monotonic() + a.linger_s
    while time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.05)
    node.destroy_node()
    rclpy.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
