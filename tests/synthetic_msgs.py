"""Deterministic synthetic orni messages (for tests, benchmarks and a first look at the viewer).

Not a flight model: closed-form signals of plausible size (4.7 m/s forward flight to the east,
3.24 Hz flapping of +/-0.5 rad, a +/-0.1 rad/s pitch-rate doublet at 20 s, a failure switched at
15 s).  Every field gets a value that depends on the step, so a reader that mixes up fields or
steps fails the comparison.  Needs the generated ``orni_msgs`` (imports rclpy message classes).
"""
from __future__ import annotations

import math

FT = 0.3048
CONTROL_DT_S = 0.005
FLAP_HZ = 3.24
FLAP_AMP_RAD = 0.5


def _stamp(h, t_ns: int):
    h.stamp.sec = t_ns // 1_000_000_000
    h.stamp.nanosec = t_ns % 1_000_000_000


def pitch_cmd_flu(t: float) -> float:
    """Doublet: nose-up 0.1 rad/s for 20..21.5 s, nose-down 21.5..23 s (FLU sign: nose-up < 0)."""
    if 20.0 <= t < 21.5:
        return -0.1
    if 21.5 <= t < 23.0:
        return 0.1
    return 0.0


def step_messages(k: int, dt_s: float = CONTROL_DT_S):
    """Messages of control step ``k``: dict topic -> message (State, TailCommand, ControllerStatus,
    PilotCommand, Clock), all stamped with t_k = k * dt_s."""
    from orni_msgs.msg import ControllerStatus, PilotCommand, State, TailCommand
    from rosgraph_msgs.msg import Clock

    t = k * dt_s
    t_ns = int(round(t * 1e9))
    ph = (2 * math.pi * FLAP_HZ * t) % (2 * math.pi)
    theta = 0.05 + 0.08 * math.sin(2 * math.pi * max(t - 20.0, 0.0) / 6.0) * (t > 20.0) * math.exp(-max(t - 26.0, 0.0))
    u = 4.7 - 0.05 * math.sin(0.3 * t)
    alpha = 0.05 + 0.01 * math.sin(ph) + 0.02 * math.sin(0.5 * t)
    q_flu = -(0.02 * math.sin(ph) + 0.5 * pitch_cmd_flu(-1.0 if t < 0 else t) * -1.0)

    s = State()
    _stamp(s.header, t_ns)
    s.header.frame_id = "world"
    s.step = k
    s.sim_time_s = t
    s.position_enu_m.x = u * t
    s.position_enu_m.y = 0.01 * t
    s.position_enu_m.z = 10.0 + 0.3 * math.sin(0.2 * t)
    # FLU->ENU quaternion for nose-up pitch theta about body -y (w, x, y, z)
    s.orientation_enu_flu.w = math.cos(theta / 2)
    s.orientation_enu_flu.y = -math.sin(theta / 2)
    s.euler_ned_frd_rad.x = 0.001 * math.sin(t)
    s.euler_ned_frd_rad.y = theta
    s.euler_ned_frd_rad.z = 0.002 * t
    s.velocity_body_flu_mps.x = u
    s.velocity_body_flu_mps.y = 0.001 * k % 7
    s.velocity_body_flu_mps.z = -u * math.tan(alpha)
    s.velocity_world_enu_mps.x = u
    s.velocity_world_enu_mps.y = 0.01
    s.velocity_world_enu_mps.z = 0.06 * math.cos(0.2 * t)
    s.angular_velocity_body_flu_radps.x = 0.001 * math.cos(t)
    s.angular_velocity_body_flu_radps.y = q_flu
    s.angular_velocity_body_flu_radps.z = 0.0005 * k % 3
    s.angular_acceleration_body_flu_radps2.x = 1e-4 * k
    s.angular_acceleration_body_flu_radps2.y = -0.02 * 2 * math.pi * FLAP_HZ * math.cos(ph)
    s.angular_acceleration_body_flu_radps2.z = -1e-4 * k
    s.airspeed_mps = u * 1.001
    s.alpha_rad = alpha
    s.beta_rad = 0.001 * math.sin(0.7 * t)
    s.flap_angle_rad = FLAP_AMP_RAD * math.cos(ph)
    s.flap_rate_radps = -FLAP_AMP_RAD * 2 * math.pi * FLAP_HZ * math.sin(ph)
    s.flap_phase_rad = ph
    s.flap_frequency_hz = FLAP_HZ
    for i, w in enumerate((s.wrench_port_wing_flu, s.wrench_starboard_wing_flu, s.wrench_tail_flu)):
        sgn = (1.0, -1.0, 0.0)[i]
        w.force.x = 0.1 * math.sin(2 * ph) + 0.01 * i
        w.force.y = sgn * 0.3 * math.cos(ph)
        w.force.z = (2.2 * (1 + math.cos(ph)) if i < 2 else -0.17)
        w.torque.x = sgn * 0.05 * math.cos(ph)
        w.torque.y = -0.3 * (1 + 0.5 * math.cos(ph)) if i < 2 else 0.66
        w.torque.z = 0.001 * (i + 1) * math.sin(t)
    s.tail_pitch_applied_rad = 0.2 + 0.3 * math.sin(0.4 * t) + 0.02 * math.sin(ph)
    s.tail_roll_applied_rad = 0.01 * math.sin(0.9 * t)
    s.failures.cm_alpha_scale = 0.5 if t >= 15.0 else 1.0
    s.failures.tail_effectiveness = 1.0
    s.failsafe_active = (k % 1000) == 999
    s.commands_rejected = k // 500
    s.commands_late = k // 700
    s.step_overruns = 0

    c = TailCommand()
    _stamp(c.header, t_ns)
    c.step = k
    c.tail_pitch_rad = s.tail_pitch_applied_rad + 1e-3
    c.tail_roll_rad = s.tail_roll_applied_rad - 1e-3

    st = ControllerStatus()
    _stamp(st.header, t_ns)
    st.step = k
    st.mode = "pi" if k % 2 == 0 else "pd"
    st.adaptation_enabled = True
    cmd = pitch_cmd_flu(t)
    st.pitch_rate_cmd_flu_radps = cmd
    st.pitch_rate_model_flu_radps = cmd * (1 - math.exp(-8.0 * ((t - 20.0) % 1.5))) if 20 <= t < 23 else 0.0
    st.pitch_accel_model_flu_radps2 = 0.01 * math.cos(t)
    st.pitch_rate_flu_radps = q_flu
    st.pid_output_flu_radps2 = 0.3 * math.sin(0.3 * t)
    st.adaptive_bias_flu_radps2 = -0.2 * (1 - math.exp(-max(t - 15.0, 0.0) / 3.0))
    st.pseudo_control_flu_radps2 = st.pitch_accel_model_flu_radps2 + st.pid_output_flu_radps2 + st.adaptive_bias_flu_radps2
    st.tracking_error_flu_radps = st.pitch_rate_model_flu_radps - q_flu
    st.modelling_error_flu_radps2 = 0.05 * math.sin(ph)
    st.control_effectiveness_nm_per_rad = -0.7 - 0.01 * math.sin(t)
    st.tail_pitch_cmd_rad = c.tail_pitch_rad
    st.tail_roll_cmd_rad = c.tail_roll_rad
    st.sideslip_error_rad = -s.beta_rad
    st.tail_pitch_saturated = (k % 97) == 0
    st.tail_pitch_rate_limited = (k % 89) == 0
    st.tail_roll_saturated = False
    st.inverse_guard_active = (k % 101) == 0
    st.adaptive_bias_limited = False

    p = PilotCommand()
    _stamp(p.header, t_ns)
    p.pitch_rate_cmd_flu_radps = cmd
    if hasattr(p, "step"):
        p.step = k

    clk = Clock()
    clk.clock.sec = t_ns // 1_000_000_000
    clk.clock.nanosec = t_ns % 1_000_000_000
    return {"/clock": clk, "/orni/state": s, "/orni/tail_cmd": c, "/orni/controller_status": st,
            "/orni/pilot_cmd": p}


def write_synthetic_recording(path, n_steps: int, dt_s: float = CONTROL_DT_S, **writer_kw):
    """Write a recording of ``n_steps`` synthetic steps directly (no ROS graph); returns the writer stats."""
    from rclpy.serialization import serialize_message

    from orni.recording import ORNI_TOPICS
    from orni.recording.mcap_writer import RecordingWriter

    with RecordingWriter(path, **writer_kw) as w:
        for topic, typ in ORNI_TOPICS.items():
            w.add_topic(topic, typ)
        for k in range(n_steps):
            for topic, msg in step_messages(k, dt_s).items():
                w.write(topic, serialize_message(msg), k * int(round(dt_s * 1e9)))
    return w.stats
