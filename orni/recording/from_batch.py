"""Write an ``orni.episode`` run (series dict, thesis units) as an orni recording (MCAP).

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

from orni.episode import run_scenario
from orni.recording import ORNI_TOPICS
from orni.recording.mcap_writer import RecordingWriter
from orni.scenario import resolve_scenario_path
from orni_msgs.msg import ControllerStatus, PilotCommand, State, TailCommand
from orni_sim.base.errors import OrniError
from orni_sim.model.kinematics import quat_from_euler
from orni_sim.ros import frames
from orni_sim.ros.env import ensure_ros_env


def _stamp(h, t_ns):
    h.stamp.sec, h.stamp.nanosec = divmod(int(t_ns), 1_000_000_000)


def write_batch_recording(series: dict, path, metadata: "dict | None" = None, control_dt_s: "float | None" = None):
    from rclpy.serialization import serialize_message
    from rosgraph_msgs.msg import Clock

    t = np.asarray(series["t_s"], dtype=float)
    n = int(np.count_nonzero(np.isfinite(t)))
    g = lambda k, i, d=0.0: float(series[k][i]) if k in series and math.isfinite(series[k][i]) else d  # noqa: E731
    with RecordingWriter(path, metadata=metadata) as w:
        for topic, typ in ORNI_TOPICS.items():
            w.add_topic(topic, typ)
        for i in range(n):
            t_ns = int(round(t[i] * 1e9))
            s = State()
            _stamp(s.header, t_ns)
            s.header.frame_id = "world"
            s.step = i
            s.sim_time_s = float(t[i])
            p = frames.pos_ned_ft_to_enu_m((g("x_ned_ft", i), g("y_ned_ft", i), g("z_ned_ft", i)))
            s.position_enu_m.x, s.position_enu_m.y, s.position_enu_m.z = p
            eul = (g("phi_rad", i), g("theta_rad", i), g("psi_rad", i))
            q = frames.quat_ned_frd_to_enu_flu(quat_from_euler(*eul))
            s.orientation_enu_flu.x, s.orientation_enu_flu.y, s.orientation_enu_flu.z, s.orientation_enu_flu.w = q
            s.euler_ned_frd_rad.x, s.euler_ned_frd_rad.y, s.euler_ned_frd_rad.z = eul
            v = frames.vel_frd_fts_to_flu_mps((g("u_fts", i), g("v_fts", i), g("w_fts", i)))
            s.velocity_body_flu_mps.x, s.velocity_body_flu_mps.y, s.velocity_body_flu_mps.z = v
            om = frames.frd_to_flu((g("p_radps", i), g("q_radps", i), g("r_radps", i)))
            (s.angular_velocity_body_flu_radps.x, s.angular_velocity_body_flu_radps.y,
             s.angular_velocity_body_flu_radps.z) = om
            s.angular_acceleration_body_flu_radps2.y = -g("qdot_radps2", i)
            s.airspeed_mps = g("airspeed_fts", i) * frames.FT_TO_M
            s.alpha_rad = g("alpha_rad", i)
            s.beta_rad = g("beta_rad", i)
            s.flap_angle_rad = g("flap_angle_rad", i)
            wm = frames.moment_frd_lbfft_to_flu_nm((0.0, g("wing_moment_lbf_ft", i) / 2, 0.0))
            s.wrench_port_wing_flu.torque.y = wm[1]
            s.wrench_starboard_wing_flu.torque.y = wm[1]
            s.wrench_tail_flu.torque.y = frames.moment_frd_lbfft_to_flu_nm((0.0, g("tail_moment_lbf_ft", i), 0.0))[1]
            s.tail_pitch_applied_rad = g("tail_pitch_rad", i)
            s.tail_roll_applied_rad = g("tail_roll_rad", i)
            s.failures.cm_alpha_scale = g("cm_alpha_scale", i, 1.0)
            s.failures.tail_effectiveness = g("tail_effectiveness", i, 1.0)

            st = ControllerStatus()
            _stamp(st.header, t_ns)
            st.step = i
            st.pitch_rate_cmd_flu_radps = -g("q_cmd_radps", i)
            st.pitch_rate_model_flu_radps = -g("q_model_radps", i)
            st.pitch_accel_model_flu_radps2 = -g("qdot_model_radps2", i)
            st.pitch_rate_flu_radps = om[1]
            st.pid_output_flu_radps2 = -g("pid_output_radps2", i)
            st.adaptive_bias_flu_radps2 = -g("adaptive_bias_radps2", i)
            st.pseudo_control_flu_radps2 = -g("pseudo_control_radps2", i)
            st.tracking_error_flu_radps = -g("tracking_error_radps", i)
            st.modelling_error_flu_radps2 = -g("modelling_error_radps2", i)
            st.control_effectiveness_nm_per_rad = g("control_effectiveness_lbf_ft_per_rad", i) * frames.LBFFT_TO_NM
            st.tail_pitch_cmd_rad = g("tail_pitch_cmd_rad", i)
            st.tail_roll_cmd_rad = g("tail_roll_cmd_rad", i)
            st.sideslip_error_rad = g("sideslip_error_rad", i)
            for k in ("tail_pitch_saturated", "tail_pitch_rate_limited", "tail_roll_saturated",
                      "inverse_guard_active", "adaptive_bias_limited"):
                setattr(st, k, bool(g(k, i)))
            c = TailCommand()
            _stamp(c.header, t_ns)
            c.step = i
            c.tail_pitch_rad = st.tail_pitch_cmd_rad
            c.tail_roll_rad = st.tail_roll_cmd_rad
            pc = PilotCommand()
            _stamp(pc.header, t_ns)
            pc.pitch_rate_cmd_flu_radps = st.pitch_rate_cmd_flu_radps
            if hasattr(pc, "step"):
                pc.step = i
            clk = Clock()
            clk.clock.sec, clk.clock.nanosec = divmod(t_ns, 1_000_000_000)
            for topic, m in (("/clock", clk), ("/orni/state", s), ("/orni/pilot_cmd", pc),
                             ("/orni/controller_status", st), ("/orni/tail_cmd", c)):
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
