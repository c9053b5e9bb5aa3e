"""Write a batch run (``orni.lanes``) (series dict, thesis units) as an orni recording (MCAP).

Lets a batch run be watched (``orni replay X.mcap --to-rerun``), replayed onto ROS and reported
exactly like a SIL recording.  Conversions go through ``orni_sim.ros.frames`` (the one converter).
Fields a batch run does not keep (wing/tail forces, flapping phase and rate, world velocity)
are written as 0; the attitude quaternion is rebuilt from the Euler angles.

    python -m orni.recording.from_batch SCENARIO OUT.mcap
"""
from __future__ import annotations

import math
import sys

import numpy as np
from rclpy.serialization import serialize_message
from rosgraph_msgs.msg import Clock

from orni.lanes import run_scenario
from orni.recording import ORNI_TOPICS
from orni.recording.mcap_writer import RecordingWriter
from orni_sim.scenario import resolve_scenario_path
from orni_msgs.msg import ControllerStatus, PilotCommand, State, TailCommand
from orni_sim.base.errors import OrniError
from orni_sim.ros import frames
from orni_sim.ros import topics as T
from orni_sim.ros.env import ensure_ros_env


def _stamp(h, t_ns):
    h.stamp.sec, h.stamp.nanosec = divmod(int(t_ns), 1_000_000_000)


def _set(msg, path: str, value) -> None:
    *parents, leaf = path.split(".")
    for p in parents:
        msg = getattr(msg, p)
    setattr(msg, leaf, type(getattr(msg, leaf))(value))


def write_batch_recording(series: dict, path, metadata: "dict | None" = None, control_dt_s: "float | None" = None):
    """A batch result's series written as the recording a SIL run of it would leave: every message
    built from the series by the field schema (``frames.series_to_state_wire`` /
    ``series_to_status_wire``), so the conversion is the one of the nodes and the reader."""
    t = np.asarray(series["t_s"], dtype=float)
    n = int(np.count_nonzero(np.isfinite(t)))
    with RecordingWriter(path, metadata=metadata) as w:
        for topic, typ in ORNI_TOPICS.items():
            w.add_topic(topic, typ)
        for i in range(n):
            def get(k, i=i):
                v = float(series[k][i]) if k in series else float("nan")
                return v if math.isfinite(v) else (1.0 if k in ("cm_alpha_scale", "tail_effectiveness") else 0.0)

            t_ns = int(round(t[i] * 1e9))
            s = State()
            _stamp(s.header, t_ns)
            s.header.frame_id = T.STATE_FRAME_ID
            s.step = i
            s.sim_time_s = float(t[i])
            for leaf, v in frames.series_to_state_wire(get).items():
                _set(s, leaf, v)
            st = ControllerStatus()
            _stamp(st.header, t_ns)
            st.step = i
            for leaf, v in frames.series_to_status_wire(get).items():
                _set(st, leaf, v)
            c = TailCommand()
            _stamp(c.header, t_ns)
            c.step = i
            c.tail_pitch_rad = st.tail_pitch_cmd_rad
            c.tail_roll_rad = st.tail_roll_cmd_rad
            pc = PilotCommand()
            _stamp(pc.header, t_ns)
            pc.pitch_rate_cmd_flu_radps = st.pitch_rate_cmd_flu_radps
            pc.step = i
            clk = Clock()
            clk.clock.sec, clk.clock.nanosec = divmod(t_ns, 1_000_000_000)
            for topic, m in ((T.TOPIC_CLOCK, clk), (T.TOPIC_STATE, s), (T.TOPIC_PILOT_CMD, pc),
                             (T.TOPIC_STATUS, st), (T.TOPIC_TAIL_CMD, c)):
                w.write(topic, serialize_message(m), t_ns)
    return w.stats


def main(argv=None) -> int:
    import yaml

    ensure_ros_env()
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) != 2:
        print("usage: python -m orni.recording.from_batch SCENARIO OUT.mcap", file=sys.stderr)
        return 2
    try:
        from pathlib import Path

        src = resolve_scenario_path(argv[0])
        res = run_scenario(argv[0])
        meta = {"recorded_by": "orni.recording.from_batch", "scenario_file": str(src),
                "scenario_yaml": Path(src).read_text(encoding="utf-8"),
                "scenario_resolved_yaml": yaml.safe_dump(res.scenario),
                "parameters_yaml": yaml.safe_dump(res.meta)}
        st = write_batch_recording(res.series, argv[1], metadata=meta)
    except OrniError as err:
        print(f"from_batch: error: {err}", file=sys.stderr)
        return 2
    print(f"from_batch: {st.messages} messages to {argv[1]} (batch rms tracking error "
          f"{res.metrics.get('rms_tracking_error_radps')})", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
