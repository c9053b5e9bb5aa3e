"""``orni replay FILE.mcap [--rate X]``: republish a recording onto the ROS topics, with /clock.

    orni replay run.mcap                    # real time
    orni replay run.mcap --rate 5           # 5x real time; --rate 0: as fast as possible
    orni replay run.mcap --to-rerun out.rrd # no ROS: write the rerun views offline instead

(On a ROS 2 install, ``ros2 bag play run.mcap --clock`` plays the same file.)
"""
from __future__ import annotations

import json
import sys

from orni.recording.mcap_writer import RecordingError
from orni.recording.replay import replay
from orni.recording.rerun_views import recording_to_rrd
from orni_sim.ros.network import log_line


def add_arguments(p) -> None:
    p.add_argument("file", help="recording (.mcap)")
    p.add_argument("--rate", type=float, default=1.0, help="playback speed factor (0 = unthrottled; default %(default)g)")
    p.add_argument("--topics", nargs="*", help="only these topics (default: all)")
    p.add_argument("--wait-subscribers", type=int, default=0, metavar="N",
                   help="before starting, wait until each topic of --wait-topics has N subscribers (default: "
                        "every /orni topic of the recording); one line names them")
    p.add_argument("--wait-topics", nargs="+", metavar="TOPIC",
                   help="the topics --wait-subscribers waits for (e.g. /orni/state)")
    p.add_argument("--wait-timeout-s", type=float, default=30.0,
                   help="how long --wait-subscribers waits (s, default %(default)g), then one error line, exit 2")
    p.add_argument("--to-rerun", metavar="OUT.rrd", help="write the rerun views to OUT.rrd instead of publishing")
    p.add_argument("--json", action="store_true", help="print what was done as JSON on stdout")


def run(args) -> int:
    if args.rate < 0:
        raise RecordingError(f"--rate {args.rate}: must be >= 0")
    if args.wait_subscribers < 0 or not args.wait_timeout_s > 0:
        raise RecordingError("--wait-subscribers must be >= 0 and --wait-timeout-s > 0")
    if args.wait_topics and not args.wait_subscribers:
        raise RecordingError("--wait-topics: give --wait-subscribers N too")
    if args.to_rerun:
        res = recording_to_rrd(args.file, args.to_rerun)
        if args.json:
            print(json.dumps(res))
        else:
            print(f"wrote {res['rrd']} ({res['state_rows']} state rows, {res['status_rows']} status rows)",
                  file=sys.stderr)
        return 0

    import rclpy
    from rclpy.executors import ExternalShutdownException

    rclpy.init()
    node = rclpy.create_node("orni_replay")
    try:
        def started(waiting_for):
            print(log_line("orni replay"), file=sys.stderr, flush=True)
            if waiting_for:
                print(f"orni replay: waiting up to {args.wait_timeout_s:g} s for {args.wait_subscribers} subscriber(s) "
                      f"on {', '.join(waiting_for)}", file=sys.stderr, flush=True)

        st = replay(node, args.file, rate=args.rate, topics=set(args.topics) if args.topics else None,
                    wait_subscribers=args.wait_subscribers, wait_timeout_s=args.wait_timeout_s,
                    wait_topics=args.wait_topics, on_start=started)
        # give reliable delivery a moment before the publishers go away
        end = __import__("time").monotonic() + 0.5
        while __import__("time").monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.05)
    except ExternalShutdownException:
        return 130
    finally:
        node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    if args.json:
        print(json.dumps(st.as_dict()))
    else:
        print(f"replayed {st.messages} messages, {st.sim_span_s:.3f} s of recording in {st.wall_s:.3f} s "
              f"({st.speed_x:.1f}x real time)" + (f"; {st.dropped} refused by the middleware (a subscriber too slow "
              f"for this --rate) and dropped" if st.dropped else ""), file=sys.stderr)
    return 0
