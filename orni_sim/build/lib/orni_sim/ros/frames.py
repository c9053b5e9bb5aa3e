"""The ONE converter between the model and ROS.

Model (thesis): body FRD (x fwd, y starboard, z down), world NED, ft, lbf, lbf ft, quaternion (w,x,y,z).
ROS (REP-103):  body FLU (x fwd, y left, z up),       world ENU, m,  N,   N m,    quaternion (x,y,z,w).

Vectors:   FRD -> FLU: (x, -y, -z);  NED -> ENU: (y, x, -z).  Both are involutions (self-inverse).
Attitude:  q_enu_flu = q_enu_ned * q_ned_frd * q_frd_flu  with q_enu_ned = (0, 1/sqrt2, 1/sqrt2, 0)
           (w,x,y,z) and q_frd_flu = (0, 1, 0, 0).
Angles that keep the thesis sign on the wire (alpha, beta, flap angle, tail angles, Euler angles in
``euler_ned_frd_rad``) pass unchanged.

``plant_output_to_ros(out) -> dict`` keys are exactly the orni_msgs/msg/State.msg field names
(nested values as plain floats / tuples); ``ros_to_model(d) -> PlantOutput`` is the inverse
(``ros_to_controller_input`` is the same function: the controller side builds its input from it).
"""
from __future__ import annotations

import math

import numpy as np

from orni_sim.model.kernels import episode as _ek
from orni_sim.model.kinematics import quat_from_euler, quat_mul
from orni_sim.model.plant import PlantOutput

FT_TO_M = 0.3048
M_TO_FT = 1.0 / FT_TO_M
LBF_TO_N = 4.4482216152605
N_TO_LBF = 1.0 / LBF_TO_N
LBFFT_TO_NM = LBF_TO_N * FT_TO_M
NM_TO_LBFFT = 1.0 / LBFFT_TO_NM

_S2 = math.sqrt(0.5)
Q_ENU_NED = (0.0, _S2, _S2, 0.0)    # (w,x,y,z)
Q_FRD_FLU = (0.0, 1.0, 0.0, 0.0)    # (w,x,y,z); FLU->FRD is the same rotation (180 deg about x)


_qmul = quat_mul  # Hamilton product, one definition (orni_sim.model.kinematics)


def _qconj(q):
    return (q[0], -q[1], -q[2], -q[3])


# -- vectors -----------------------------------------------------------------
def frd_to_flu(v):
    """Body vector FRD -> FLU (any unit; the unit is not changed)."""
    return (float(v[0]), -float(v[1]), -float(v[2]))


flu_to_frd = frd_to_flu


def ned_to_enu(v):
    """World vector NED -> ENU (unit unchanged)."""
    return (float(v[1]), float(v[0]), -float(v[2]))


enu_to_ned = ned_to_enu


def _scale(v, k):
    return tuple(float(c) * k for c in v)


def pos_ned_ft_to_enu_m(p):
    return _scale(ned_to_enu(p), FT_TO_M)


def pos_enu_m_to_ned_ft(p):
    return _scale(enu_to_ned(p), M_TO_FT)


def vel_frd_fts_to_flu_mps(v):
    return _scale(frd_to_flu(v), FT_TO_M)


def vel_flu_mps_to_frd_fts(v):
    return _scale(flu_to_frd(v), M_TO_FT)


def force_frd_lbf_to_flu_n(f):
    return _scale(frd_to_flu(f), LBF_TO_N)


def force_flu_n_to_frd_lbf(f):
    return _scale(flu_to_frd(f), N_TO_LBF)


def moment_frd_lbfft_to_flu_nm(m):
    return _scale(frd_to_flu(m), LBFFT_TO_NM)


def moment_flu_nm_to_frd_lbfft(m):
    return _scale(flu_to_frd(m), NM_TO_LBFFT)


def wrench_frd_to_flu(force_lbf, moment_lbf_ft):
    """((fx,fy,fz) N, (tx,ty,tz) N m) in FLU from an FRD force (lbf) and moment (lbf ft)."""
    return (force_frd_lbf_to_flu_n(force_lbf), moment_frd_lbfft_to_flu_nm(moment_lbf_ft))


def wrench_flu_to_frd(wrench):
    f, t = wrench
    return force_flu_n_to_frd_lbf(f), moment_flu_nm_to_frd_lbfft(t)


# -- attitude ------------------------------------------------------------------
def quat_ned_frd_to_enu_flu(q_wxyz):
    """Model quaternion (w,x,y,z) body-FRD->NED  ->  ROS quaternion (x,y,z,w) body-FLU->ENU."""
    q = _qmul(_qmul(Q_ENU_NED, tuple(float(c) for c in q_wxyz)), Q_FRD_FLU)
    if q[0] < 0:
        q = tuple(-c for c in q)
    return (q[1], q[2], q[3], q[0])


def quat_enu_flu_to_ned_frd(q_xyzw):
    """ROS quaternion (x,y,z,w) body-FLU->ENU  ->  model quaternion (w,x,y,z) body-FRD->NED."""
    x, y, z, w = (float(c) for c in q_xyzw)
    q = _qmul(_qmul(_qconj(Q_ENU_NED), (w, x, y, z)), _qconj(Q_FRD_FLU))
    if q[0] < 0:
        q = tuple(-c for c in q)
    return q


def _rot(q, v):
    w, x, y, z = q
    R = ((1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)),
         (2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)),
         (2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)))
    return tuple(R[i][0] * v[0] + R[i][1] * v[1] + R[i][2] * v[2] for i in range(3))


# -- whole messages ------------------------------------------------------------
def plant_output_to_ros(out) -> dict:
    """PlantOutput (thesis units, FRD/NED) -> dict named like orni_msgs/msg/State (SI, FLU/ENU)."""
    vel_ned = _rot(out.quat_ned_frd, out.vel_body_fts)
    return {
        "step": int(out.step),
        "sim_time_s": float(out.t_s),
        "position_enu_m": pos_ned_ft_to_enu_m(out.pos_ned_ft),
        "orientation_enu_flu": quat_ned_frd_to_enu_flu(out.quat_ned_frd),
        "euler_ned_frd_rad": tuple(float(c) for c in out.euler_rad),
        "velocity_body_flu_mps": vel_frd_fts_to_flu_mps(out.vel_body_fts),
        "velocity_world_enu_mps": _scale(ned_to_enu(vel_ned), FT_TO_M),
        "angular_velocity_body_flu_radps": frd_to_flu(out.omega_body_radps),
        "angular_acceleration_body_flu_radps2": frd_to_flu(out.omega_dot_body_radps2),
        "airspeed_mps": float(out.airspeed_fts) * FT_TO_M,
        "alpha_rad": float(out.alpha_rad),
        "beta_rad": float(out.beta_rad),
        "flap_angle_rad": float(out.flap_angle_rad),
        "flap_rate_radps": float(out.flap_rate_radps),
        "flap_phase_rad": float(out.flap_phase_rad),
        "flap_frequency_hz": float(out.flap_freq_hz),
        "wrench_port_wing_flu": wrench_frd_to_flu(out.force_port_lbf, out.moment_port_lbf_ft),
        "wrench_starboard_wing_flu": wrench_frd_to_flu(out.force_stbd_lbf, out.moment_stbd_lbf_ft),
        "wrench_tail_flu": wrench_frd_to_flu(out.force_tail_lbf, out.moment_tail_lbf_ft),
        "tail_pitch_applied_rad": float(out.tail_pitch_rad),
        "tail_roll_applied_rad": float(out.tail_roll_rad),
        "failures": {"cm_alpha_scale": float(out.cm_alpha_scale),
                     "tail_effectiveness": float(out.tail_effectiveness)},
    }


def ros_to_model(d: dict):
    """Inverse of :func:`plant_output_to_ros`: a State-like dict (SI, FLU/ENU) -> PlantOutput (thesis units)."""
    fp, mp = wrench_flu_to_frd(d["wrench_port_wing_flu"])
    fs, ms = wrench_flu_to_frd(d["wrench_starboard_wing_flu"])
    ft, mt = wrench_flu_to_frd(d["wrench_tail_flu"])
    fail = d.get("failures", {}) or {}
    return PlantOutput(
        step=int(d["step"]), t_s=float(d["sim_time_s"]),
        pos_ned_ft=pos_enu_m_to_ned_ft(d["position_enu_m"]),
        quat_ned_frd=quat_enu_flu_to_ned_frd(d["orientation_enu_flu"]),
        euler_rad=tuple(float(c) for c in d["euler_ned_frd_rad"]),
        vel_body_fts=vel_flu_mps_to_frd_fts(d["velocity_body_flu_mps"]),
        omega_body_radps=flu_to_frd(d["angular_velocity_body_flu_radps"]),
        omega_dot_body_radps2=flu_to_frd(d["angular_acceleration_body_flu_radps2"]),
        airspeed_fts=float(d["airspeed_mps"]) * M_TO_FT,
        alpha_rad=float(d["alpha_rad"]), beta_rad=float(d["beta_rad"]),
        flap_angle_rad=float(d["flap_angle_rad"]), flap_rate_radps=float(d["flap_rate_radps"]),
        flap_phase_rad=float(d["flap_phase_rad"]), flap_freq_hz=float(d["flap_frequency_hz"]),
        force_port_lbf=fp, moment_port_lbf_ft=mp, force_stbd_lbf=fs, moment_stbd_lbf_ft=ms,
        force_tail_lbf=ft, moment_tail_lbf_ft=mt,
        tail_pitch_rad=float(d["tail_pitch_applied_rad"]), tail_roll_rad=float(d["tail_roll_applied_rad"]),
        cm_alpha_scale=float(fail.get("cm_alpha_scale", 1.0)),
        tail_effectiveness=float(fail.get("tail_effectiveness", 1.0)))


ros_to_controller_input = ros_to_model


def _rt(v, k, k_back):
    rt = _ek.plain.ros_round_trip
    return (rt(v[0], k, k_back), rt(v[1], k, k_back), rt(v[2], k, k_back))


def controller_view(out) -> dict:
    """The fields of ``ros_to_model(plant_output_to_ros(out))`` that the controller reads, computed
    with the SAME floating-point operations but without building the message dict (the batch
    runner's hot path; ~10x cheaper).  Sign flips are exact, so every scaled value is
    ``(x * k) * (1 / k)`` and every angle passes unchanged -- bit-identical to the round trip
    (tests/test_frames.py checks it on a trajectory)."""
    return {
        "step": int(out.step), "t_s": float(out.t_s),
        "vel_body_fts": _rt(out.vel_body_fts, FT_TO_M, M_TO_FT),
        "omega_body_radps": tuple(float(c) for c in out.omega_body_radps),
        "omega_dot_body_radps2": tuple(float(c) for c in out.omega_dot_body_radps2),
        "euler_rad": tuple(float(c) for c in out.euler_rad),
        "airspeed_fts": _ek.plain.ros_round_trip(float(out.airspeed_fts), FT_TO_M, M_TO_FT),
        "alpha_rad": float(out.alpha_rad), "beta_rad": float(out.beta_rad),
        "flap_angle_rad": float(out.flap_angle_rad), "flap_rate_radps": float(out.flap_rate_radps),
        "flap_phase_rad": float(out.flap_phase_rad), "flap_freq_hz": float(out.flap_freq_hz),
        "moment_port_lbf_ft": _rt(out.moment_port_lbf_ft, LBFFT_TO_NM, NM_TO_LBFFT),
        "moment_stbd_lbf_ft": _rt(out.moment_stbd_lbf_ft, LBFFT_TO_NM, NM_TO_LBFFT),
        "moment_tail_lbf_ft": _rt(out.moment_tail_lbf_ft, LBFFT_TO_NM, NM_TO_LBFFT),
        "tail_pitch_rad": float(out.tail_pitch_rad), "tail_roll_rad": float(out.tail_roll_rad),
    }


# -- the field schema: the wire (orni_msgs, SI, FLU/ENU) <-> the series (thesis units, FRD/NED) ----
#: conversion kinds: thesis value -> wire value is ``sign * value * scale`` (the same operations, in
#: the same order, as the functions above: a flip is exact, then one multiplication)
SAME, FLIP = 1.0, -1.0

#: orni_msgs/State leaf -> (series key of orni.results.SERIES_UNITS, sign, wire-to-thesis scale).
#: Position: NED x/y are ENU y/x, NED z = -ENU z; body FLU y/z = -FRD y/z.
STATE_SCHEMA = (
    ("velocity_body_flu_mps.x", "u_fts", SAME, M_TO_FT),
    ("velocity_body_flu_mps.y", "v_fts", FLIP, M_TO_FT),
    ("velocity_body_flu_mps.z", "w_fts", FLIP, M_TO_FT),
    ("airspeed_mps", "airspeed_fts", SAME, M_TO_FT),
    ("alpha_rad", "alpha_rad", SAME, 1.0),
    ("beta_rad", "beta_rad", SAME, 1.0),
    ("euler_ned_frd_rad.x", "phi_rad", SAME, 1.0),
    ("euler_ned_frd_rad.y", "theta_rad", SAME, 1.0),
    ("euler_ned_frd_rad.z", "psi_rad", SAME, 1.0),
    ("angular_velocity_body_flu_radps.x", "p_radps", SAME, 1.0),
    ("angular_velocity_body_flu_radps.y", "q_radps", FLIP, 1.0),
    ("angular_velocity_body_flu_radps.z", "r_radps", FLIP, 1.0),
    ("angular_acceleration_body_flu_radps2.y", "qdot_radps2", FLIP, 1.0),
    ("position_enu_m.y", "x_ned_ft", SAME, M_TO_FT),
    ("position_enu_m.x", "y_ned_ft", SAME, M_TO_FT),
    ("position_enu_m.z", "z_ned_ft", FLIP, M_TO_FT),
    ("flap_angle_rad", "flap_angle_rad", SAME, 1.0),
    ("wrench_tail_flu.torque.y", "tail_moment_lbf_ft", FLIP, NM_TO_LBFFT),
    ("tail_pitch_applied_rad", "tail_pitch_rad", SAME, 1.0),
    ("tail_roll_applied_rad", "tail_roll_rad", SAME, 1.0),
    ("failures.cm_alpha_scale", "cm_alpha_scale", SAME, 1.0),
    ("failures.tail_effectiveness", "tail_effectiveness", SAME, 1.0),
)
#: summed series: the wings' pitching moment (both wings, FRD, lbf ft)
STATE_SUMS = (("wing_moment_lbf_ft", ("wrench_port_wing_flu.torque.y", "wrench_starboard_wing_flu.torque.y"),
               FLIP, NM_TO_LBFFT),)
#: the State leaves a reader or the viewer needs for the series and the 3-D view
STATE_WIRE_FIELDS = tuple(["sim_time_s"] + [w for w, *_ in STATE_SCHEMA] + [w for _, ws, *_ in STATE_SUMS for w in ws]
                          + [f"orientation_enu_flu.{c}" for c in "xyzw"])

#: orni_msgs/ControllerStatus field -> (orni_control ControllerStatus attribute, series key, sign,
#: thesis-to-wire scale).  The pitch axis is about body FLU +y, so nose-up (thesis +) is negative.
STATUS_SCHEMA = (
    ("pitch_rate_cmd_flu_radps", "q_cmd_radps", "q_cmd_radps", FLIP, 1.0),
    ("pitch_rate_model_flu_radps", "q_model_radps", "q_model_radps", FLIP, 1.0),
    ("pitch_accel_model_flu_radps2", "qdot_model_radps2", "qdot_model_radps2", FLIP, 1.0),
    ("pitch_rate_flu_radps", "q_radps", None, FLIP, 1.0),
    ("pid_output_flu_radps2", "u_pid_radps2", "pid_output_radps2", FLIP, 1.0),
    ("adaptive_bias_flu_radps2", "u_ad_radps2", "adaptive_bias_radps2", FLIP, 1.0),
    ("pseudo_control_flu_radps2", "v_radps2", "pseudo_control_radps2", FLIP, 1.0),
    ("tracking_error_flu_radps", "tracking_error_radps", "tracking_error_radps", FLIP, 1.0),
    ("modelling_error_flu_radps2", "modelling_error_radps2", "modelling_error_radps2", FLIP, 1.0),
    ("control_effectiveness_nm_per_rad", "control_effectiveness_lbf_ft_per_rad",
     "control_effectiveness_lbf_ft_per_rad", SAME, LBFFT_TO_NM),
    ("tail_pitch_cmd_rad", "tail_pitch_cmd_rad", "tail_pitch_cmd_rad", SAME, 1.0),
    ("tail_roll_cmd_rad", "tail_roll_cmd_rad", "tail_roll_cmd_rad", SAME, 1.0),
    ("sideslip_error_rad", "sideslip_error_rad", "sideslip_error_rad", SAME, 1.0),
)
STATUS_FLAGS = ("tail_pitch_saturated", "tail_pitch_rate_limited", "tail_roll_saturated", "inverse_guard_active",
                "adaptive_bias_limited")
STATUS_WIRE_FIELDS = tuple([w for w, *_ in STATUS_SCHEMA] + list(STATUS_FLAGS))
#: the series keys a ControllerStatus carries (orni.results.SERIES_UNITS)
STATUS_SERIES_KEYS = tuple([k for _, _, k, _, _ in STATUS_SCHEMA if k] + list(STATUS_FLAGS))


#: the scale of the way back (wire-to-thesis -> thesis-to-wire), the constants of the functions above
_BACK = {1.0: 1.0, M_TO_FT: FT_TO_M, NM_TO_LBFFT: LBFFT_TO_NM}


def pitch_rate_to_flu(q_radps: float) -> float:
    """A thesis pitch rate or acceleration (nose-up +, FRD) as it goes on the wire (about FLU +y)."""
    return FLIP * q_radps


def pitch_rate_from_flu(q_flu: float) -> float:
    """The way back of :func:`pitch_rate_to_flu`: a wire pitch rate (FLU +y) -> thesis sign (nose-up +)."""
    return FLIP * q_flu


def series_to_state_wire(get) -> dict:
    """One sample of the thesis-unit series (``get(series key)``) -> the orni_msgs/State leaves it
    determines (flattened names, SI, FLU/ENU), by STATE_SCHEMA: the inverse of :func:`state_series`.
    The wings' summed moment is split equally; the orientation comes from the Euler angles."""
    d = {}
    for wire, key, sign, scale in STATE_SCHEMA:
        d[wire] = sign * get(key) * _BACK[scale]
    for key, wires, sign, scale in STATE_SUMS:
        for w in wires:
            d[w] = sign * (get(key) / len(wires)) * _BACK[scale]
    eul = (get("phi_rad"), get("theta_rad"), get("psi_rad"))
    for c, v in zip("xyzw", quat_ned_frd_to_enu_flu(quat_from_euler(*eul))):
        d[f"orientation_enu_flu.{c}"] = v
    return d


def series_to_status_wire(get) -> dict:
    """One sample of the series -> the numeric orni_msgs/ControllerStatus fields (the inverse of
    :func:`status_series`; ``pitch_rate_flu_radps`` is the state's q)."""
    d = {}
    for wire, _attr, key, sign, scale in STATUS_SCHEMA:
        d[wire] = sign * get(key if key is not None else "q_radps") * scale
    for f in STATUS_FLAGS:
        d[f] = bool(get(f))
    return d


def status_to_wire(st) -> dict:
    """A controller status (orni_control.core.mrac.ControllerStatus, thesis units) -> the numeric
    orni_msgs/ControllerStatus fields (SI, FLU sign) by name (``step``, ``adaptation_enabled`` too)."""
    d = {"step": int(st.step), "adaptation_enabled": bool(st.adaptation_enabled)}
    for wire, attr, _key, sign, scale in STATUS_SCHEMA:
        v = getattr(st, attr)
        d[wire] = (sign * v) * scale if scale != 1.0 else sign * v
    for f in STATUS_FLAGS:
        d[f] = bool(getattr(st, f))
    return d


def state_series(cols: dict) -> dict:
    """Recorded State columns (flattened names, SI, FLU/ENU) -> thesis-unit series (keys of
    orni.results.SERIES_UNITS): the array form of :func:`ros_to_model`, driven by STATE_SCHEMA."""
    f = lambda k: np.asarray(cols[k], dtype=np.float64)  # noqa: E731
    out = {"t_s": f("sim_time_s") if "sim_time_s" in cols else np.asarray(cols["t_s"], dtype=np.float64).copy()}
    for wire, key, sign, scale in STATE_SCHEMA:
        x = f(wire) if sign == SAME else -f(wire)
        out[key] = x * scale if scale != 1.0 else x
    for key, wires, sign, scale in STATE_SUMS:
        x = sum(f(w) for w in wires)
        out[key] = (x if sign == SAME else -x) * scale
    return out


def status_series(cols: dict) -> dict:
    """Recorded ControllerStatus columns -> thesis-unit series (keys of orni.results.SERIES_UNITS)
    plus ``t_s``: the inverse of :func:`status_to_wire`, driven by STATUS_SCHEMA."""
    out = {"t_s": np.asarray(cols["t_s"], dtype=np.float64)}
    for wire, _attr, key, sign, scale in STATUS_SCHEMA:
        if key is None:
            continue
        x = np.asarray(cols[wire], dtype=np.float64)
        x = x if sign == SAME else -x
        out[key] = x / scale if scale != 1.0 else x
    for fl in STATUS_FLAGS:
        out[fl] = np.asarray(cols[fl], dtype=np.float64)
    return out
