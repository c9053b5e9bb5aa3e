"""Frames: FRD/NED/US <-> FLU/ENU/SI round trips and sign checks."""
import math
import os

from orni_sim.ros.env import ensure_ros_env

ensure_ros_env()
os.environ.setdefault("ROS_DOMAIN_ID", str(os.getpid() % 200 + 20))

from orni_sim.ros import frames  # noqa: E402
from orni_sim.model.kinematics import quat_from_euler, quat_rotate  # noqa: E402


def _close(a, b, tol=1e-12):
    if isinstance(a, (tuple, list)):
        return all(_close(x, y, tol) for x, y in zip(a, b)) and len(a) == len(b)
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(_close(a[k], b[k], tol) for k in a)
    return abs(float(a) - float(b)) <= tol * max(1.0, abs(float(a)))


def test_vector_conventions():
    assert frames.frd_to_flu((1.0, 2.0, 3.0)) == (1.0, -2.0, -3.0)
    assert frames.ned_to_enu((1.0, 2.0, 3.0)) == (2.0, 1.0, -3.0)
    assert frames.pos_ned_ft_to_enu_m((10.0, 0.0, -5.0)) == (0.0, 3.048, 1.524)
    assert abs(frames.force_frd_lbf_to_flu_n((0.0, 0.0, -1.0))[2] - 4.4482216152605) < 1e-12


def test_quaternion_matches_vector_maps():
    for eul in [(0.0, 0.0, 0.0), (0.1, -0.3, 1.2), (-2.0, 0.7, -2.5), (3.0, 1.4, 0.2)]:
        q = quat_from_euler(*eul)
        qr = frames.quat_ned_frd_to_enu_flu(q)          # (x,y,z,w)
        qwxyz = (qr[3], qr[0], qr[1], qr[2])
        v = (0.3, -1.7, 2.2)                             # a body FRD vector
        v_enu_direct = frames.ned_to_enu(quat_rotate(q, v))
        v_enu_ros = quat_rotate(qwxyz, frames.frd_to_flu(v))
        assert _close(v_enu_direct, v_enu_ros, 1e-12)
        back = frames.quat_enu_flu_to_ned_frd(qr)
        sgn = 1.0 if back[0] * q[0] >= 0 else -1.0
        assert _close(tuple(sgn * c for c in back), q, 1e-12)


def test_level_north_is_identity_rotated():
    # level, heading north: body x (fwd) = north = ENU +y; body FLU y (left) = west = ENU -x
    qr = frames.quat_ned_frd_to_enu_flu((1.0, 0.0, 0.0, 0.0))
    q = (qr[3], qr[0], qr[1], qr[2])
    assert _close(quat_rotate(q, (1.0, 0.0, 0.0)), (0.0, 1.0, 0.0))
    assert _close(quat_rotate(q, (0.0, 1.0, 0.0)), (-1.0, 0.0, 0.0))
    assert _close(quat_rotate(q, (0.0, 0.0, 1.0)), (0.0, 0.0, 1.0))


def test_plant_output_round_trip():
    from orni_sim.model.aircraft import load_aircraft
    from orni_sim.model.plant import Plant, PlantState

    p = Plant(load_aircraft())
    p.reset(PlantState(euler_rad=(0.05, 0.1, 0.3), vel_body_fts=(15.0, 0.4, 1.0), omega_body_radps=(0.01, 0.2, -0.03),
                       flap_phase_rad=0.7))
    p.set_failures(cm_alpha_scale=0.5, tail_effectiveness=0.5)
    out = p.step(0.15, 0.02)
    d = frames.plant_output_to_ros(out)
    # names exactly as State.msg
    msg = open(os.path.join(os.path.dirname(__file__), "..", "orni_msgs", "msg", "State.msg")).read()
    for key in d:
        assert f" {key}" in msg, key
    assert d["angular_velocity_body_flu_radps"][1] == -out.omega_body_radps[1]   # nose-up q is -y on the wire
    assert abs(d["airspeed_mps"] - out.airspeed_fts * 0.3048) < 1e-15
    back = frames.ros_to_model(d)
    for name in ["pos_ned_ft", "vel_body_fts", "omega_body_radps", "omega_dot_body_radps2", "force_port_lbf",
                 "moment_port_lbf_ft", "force_stbd_lbf", "moment_stbd_lbf_ft", "force_tail_lbf", "moment_tail_lbf_ft",
                 "quat_ned_frd", "euler_rad"]:
        assert _close(getattr(back, name), getattr(out, name), 1e-12), name
    for name in ["step", "t_s", "airspeed_fts", "alpha_rad", "beta_rad", "flap_angle_rad", "flap_rate_radps",
                 "flap_phase_rad", "flap_freq_hz", "tail_pitch_rad", "tail_roll_rad", "cm_alpha_scale",
                 "tail_effectiveness"]:
        assert _close(getattr(back, name), getattr(out, name), 1e-12), name
    # world velocity: ENU from body velocity
    vn = quat_rotate(out.quat_ned_frd, out.vel_body_fts)
    assert _close(d["velocity_world_enu_mps"], tuple(c * 0.3048 for c in frames.ned_to_enu(vn)))
    assert _close(frames.plant_output_to_ros(back), d, 1e-12)


def test_series_to_wire_is_the_inverse_of_the_reader_schema():
    """frames.series_to_state_wire / series_to_status_wire (the batch-to-recording writer) and
    frames.state_series / status_series (the reader) are one schema both ways, and agree with the
    per-vector converters the plant node uses."""
    import numpy as np

    from orni.lanes import run_scenario

    res = run_scenario("default")
    S = res.series
    rows = [0, 1, 100, 2000, 4500]
    state_cols, status_cols = {}, {}
    for i in rows:
        get = lambda k, i=i: float(S[k][i])  # noqa: E731
        for k, v in frames.series_to_state_wire(get).items():
            state_cols.setdefault(k, []).append(v)
        for k, v in frames.series_to_status_wire(get).items():
            status_cols.setdefault(k, []).append(v)
        w = frames.series_to_state_wire(get)
        assert (w["position_enu_m.x"], w["position_enu_m.y"], w["position_enu_m.z"]) == \
            frames.pos_ned_ft_to_enu_m((get("x_ned_ft"), get("y_ned_ft"), get("z_ned_ft")))
        assert w["angular_velocity_body_flu_radps.y"] == -get("q_radps") != 0.0
        assert frames.series_to_status_wire(get)["pitch_rate_cmd_flu_radps"] == frames.pitch_rate_to_flu(get("q_cmd_radps"))
    state_cols["sim_time_s"] = [float(S["t_s"][i]) for i in rows]
    status_cols["t_s"] = state_cols["sim_time_s"]
    back = {**frames.state_series(state_cols), **frames.status_series(status_cols)}
    for k, v in back.items():
        if k == "t_s":
            continue
        np.testing.assert_allclose(v, S[k][rows], rtol=1e-14, atol=1e-15, err_msg=k)
    assert frames.pitch_rate_from_flu(frames.pitch_rate_to_flu(0.1)) == 0.1 and frames.pitch_rate_to_flu(0.1) == -0.1
