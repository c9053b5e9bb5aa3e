"""The thesis operating point (issue 11): trim modes, tail limits, wing-load application, the
batch controller view, and the claim judging -- all without ROS."""
import dataclasses
import math

import numpy as np
import pytest

from orni_sim.ros import frames
from orni_sim.ros.env import ensure_ros_env
from orni_sim.base.errors import OrniError
from orni_sim.model.aircraft import load_aircraft
from orni_sim.model.dynamics import FlightDynamics
from orni_sim.model.plant import Plant
from orni_sim.model.tail import command_within_limits
from orni_sim.model.trim import TRIM_MODES, periodic_trim
from orni_sim.model.wing_mst import WingMST, strip_arm_moment

from orni_control.core.dynamic_inverse import DynamicInverse, InverseConfig
from orni_control.core.controller import controller_input_from_model

from orni import campaign as C

ensure_ros_env()
AC = load_aircraft()


# ------------------------------------------------------------------ trim modes: periodic orbits
@pytest.mark.parametrize("mode", TRIM_MODES)
def test_trim_mode_is_a_periodic_orbit(mode):
    """From the trim state at phase 0, hold the trim tail angle and integrate 3 flap periods with the
    plant's integrator (at the shooting step T/n): u, w, q, theta return to 1e-6 after every period,
    the phase advances by 2 pi, and the level modes neither climb nor sink (< 1e-6 ft/s)."""
    from orni_sim.model.kinematics import quat_from_euler, quat_to_euler

    ac = AC.replace(**{"sim.trim_mode": mode})
    tr = periodic_trim(ac)
    f = tr.cycle_means["flap_freq_hz"]
    n = tr.cycle_means["shooting_steps"]
    T = 1.0 / f
    st = tr.state
    x = np.zeros(14)
    x[3:7] = quat_from_euler(*st.euler_rad)
    x[7:10] = st.vel_body_fts
    x[10:13] = st.omega_body_radps
    dyn = FlightDynamics(ac)
    ref = (x[7], x[9], x[11], st.euler_rad[1])
    for k in range(1, 4):
        x = dyn.integrate(x, T / n, n, (tr.it_rad, 0.0, 1.0, 1.0, 2 * math.pi * f))
        th = quat_to_euler(tuple(x[3:7]))[1]
        assert np.max(np.abs(np.subtract((x[7], x[9], x[11], th), ref))) < 1e-6, (mode, k)
        assert abs(x[13] - 2 * math.pi * k) < 1e-9
    climb = -x[2] / (3 * T)
    assert abs(climb - tr.cycle_means["climb_rate_fts"]) < 1e-6
    if mode in ("level", "frequency"):
        assert abs(climb) < 1e-6, climb
    if mode in ("airspeed", "frequency"):   # the cycle-mean airspeed is the one asked for
        assert abs(tr.cycle_means["airspeed_mean_fts"] - ac.sim.trim_airspeed_fts) < 1e-6
    # the plant starts on this orbit (its own trim at its own step)
    p = Plant(ac)
    o0 = p.reset()
    assert o0.tail_pitch_rad == p.trim.it_rad and o0.flap_phase_rad == 0.0
    assert o0.vel_body_fts == p.trim.state.vel_body_fts


def test_default_operating_point_is_level_at_the_thesis_frequency():
    """Table 13's masses as given, loads at the hinge: level at 3.24 Hz at the thesis's speed, theta and alpha
    near 0, i_t at the quasi-steady value; level flight at Table 9's 15.65 ft/s needs Table 9's 3.24 Hz."""
    tr = Plant(AC).trim
    m = tr.cycle_means
    assert AC.sim.trim_mode == "level" and m["flap_freq_hz"] == 3.24
    assert AC.mass.reading == "table13" and AC.wing.load_application == "hinge"
    assert abs(m["climb_rate_fts"]) < 1e-8
    assert abs(m["theta_mean_rad"]) < 0.01 and abs(m["alpha_mean_rad"]) < 0.01
    assert 15.6 < m["airspeed_mean_fts"] < 15.75
    assert abs(tr.it_rad - tr.quasi_steady.it_rad) < 0.005                      # 0.192 vs 0.1935
    assert m["u_range_fts"][1] - m["u_range_fts"][0] < 0.1                       # +-0.04 ft/s ripple
    f = periodic_trim(AC, mode="frequency").cycle_means["flap_freq_hz"]
    assert abs(f - 3.24) < 0.005, f


# ------------------------------------------------------------------ tail limits
def test_tail_limits_are_enforced_in_the_core():
    tp = AC.tail
    assert (tp.pitch_min_rad, tp.pitch_max_rad) == (-0.8, 1.4)
    p = Plant(AC)
    p.reset()
    o = p.step(tp.pitch_max_rad, tp.roll_limit_rad)            # ON the limit: applied
    assert o.tail_pitch_rad == tp.pitch_max_rad and o.tail_roll_rad == tp.roll_limit_rad
    o = p.step(tp.pitch_min_rad, -tp.roll_limit_rad)
    assert o.tail_pitch_rad == tp.pitch_min_rad
    k = p.k
    for it, roll in ((tp.pitch_max_rad + 1e-9, 0.0), (tp.pitch_min_rad - 1e-9, 0.0), (0.0, tp.roll_limit_rad + 1e-9),
                     (float("nan"), 0.0)):
        with pytest.raises(OrniError, match="actuator limits|finite"):
            p.step(it, roll)
    assert p.k == k                                          # a rejected command does not advance the plant
    # the plant node uses the same rule (orni_sim.model.tail.command_within_limits)
    lim = (tp.pitch_min_rad, tp.pitch_max_rad, tp.roll_limit_rad)
    assert command_within_limits(1.4, 0.5, *lim) and not command_within_limits(1.4000001, 0.0, *lim)
    assert not command_within_limits(0.0, float("inf"), *lim)


def test_plant_node_limits_default_to_the_aircraft_and_override_it():
    from orni_sim.base.configio import Validator
    from orni_sim.nodes import plant_params

    raw = {name: default for name, default, _ in plant_params.PARAMETERS}
    run = plant_params.plant_run(plant_params.resolve(Validator(dict(raw))))
    assert (run.limits.pitch_min_rad, run.limits.pitch_max_rad, run.limits.roll_limit_rad) == (-0.8, 1.4, 0.5)
    raw.update(tail_pitch_min_rad=-0.6, tail_pitch_max_rad=0.6)
    run = plant_params.plant_run(plant_params.resolve(Validator(dict(raw))))
    assert (run.aircraft.tail.pitch_min_rad, run.aircraft.tail.pitch_max_rad) == (-0.6, 0.6)   # the plant's too


def test_inverse_saturates_at_the_aircraft_limits():
    inv = DynamicInverse(AC, InverseConfig(), 0.005)
    assert (inv.cfg.tail_pitch_min_rad, inv.cfg.tail_pitch_max_rad) == (AC.tail.pitch_min_rad, AC.tail.pitch_max_rad)
    assert inv.cfg.tail_pitch_rate_max_radps == AC.tail.pitch_rate_max_radps
    p = Plant(AC)
    inp = controller_input_from_model(frames.controller_view(p.reset()))
    hi = inv.solve(inp, -500.0, 1.39)          # a huge nose-down demand: dM/di_t < 0 -> i_t up to its stop
    lo = inv.solve(inp, +500.0, -0.79)
    assert hi.tail_pitch_rad == AC.tail.pitch_max_rad and hi.saturated and hi.saturation_direction == 1
    assert lo.tail_pitch_rad == AC.tail.pitch_min_rad and lo.saturated and lo.saturation_direction == -1
    # low tail authority: below the floor the guard flag is set (ControllerStatus.inverse_guard_active)
    slow = inv.solve(dataclasses.replace(inp, airspeed_fts=11.0), 0.0, 0.0)
    assert slow.guard_active and abs(slow.effectiveness_lbf_ft_per_rad) < 0.15


# ------------------------------------------------------------------ wing loads at the strips
def test_strip_arm_moment_physics():
    """Each strip's force at its own place: with the wings up, thrust acts above the cg -> nose down;
    the roll and yaw parts of the two wings cancel; the result equals sum r_i x F_i done by hand."""
    w = WingMST(AC.wing, AC.air)
    om = 2 * math.pi * 3.24
    U, ab, phase = 15.65, 0.03, 0.4
    lift, side, thrust, mom, yL, yT = w.loads(U, ab, phase, om, with_arms=True)
    assert (lift, side, thrust, mom) == w.loads(U, ab, phase, om)
    gam = AC.wing.flap_amplitude_rad * math.cos(phase)
    # hand sum over the strips
    import orni_sim.model.wing_mst as wm
    dL, dT, _att = w.strips(U, ab, phase, om)
    ca, sa, cg, sg = math.cos(ab), math.sin(ab), math.cos(gam), math.sin(gam)
    for sy in (-1.0, 1.0):
        M = np.zeros(3)
        for y, l, t in zip(w.y, dL, dT):
            r = np.array([0.0, sy * y * cg, -y * sg])
            F = np.array([t * ca + cg * l * sa, -sy * sg * l, t * sa - cg * l * ca])
            M += np.cross(r, F)
        assert np.allclose(strip_arm_moment(float(dL @ w.y), float(dT @ w.y), gam, ab, sy), M, rtol=1e-9, atol=1e-12)
    mp = strip_arm_moment(yL, yT, gam, ab, -1.0)
    ms = strip_arm_moment(yL, yT, gam, ab, 1.0)
    assert abs(mp[0] + ms[0]) < 1e-12 and abs(mp[2] + ms[2]) < 1e-12 and mp[1] == ms[1]
    assert wm.strip_arm_moment(yL, yT, 0.0, ab, 1.0)[1] == 0.0   # wings level: no pitch arm
    # forward thrust on raised wings acts above the cg: nose down; on lowered wings: nose up
    seen = set()
    for ph in np.linspace(0.0, 2 * math.pi, 73):
        *_, yL, yT = w.loads(U, 0.0, ph, om, with_arms=True)
        g = AC.wing.flap_amplitude_rad * math.cos(ph)
        if yT > 0.05 and abs(g) > 0.1:
            My = strip_arm_moment(yL, yT, g, 0.0, 1.0)[1]
            assert (My < 0) == (g > 0), (ph, g, yT, My)
            seen.add(g > 0)
    assert seen == {True, False}


def test_strip_arms_numba_equals_python_and_changes_only_the_moment():
    ac_s = AC.replace(**{"wing.load_application": "strips"})
    ac_h = AC.replace(**{"wing.load_application": "hinge"})
    rng = np.random.default_rng(7)
    for _ in range(6):
        x = np.zeros(14)
        x[3] = 1.0
        x[7], x[9], x[11], x[13] = 15 + rng.normal(), rng.normal(), 0.1 * rng.normal(), rng.uniform(0, 6.28)
        par = (0.2, 0.01, 1.0, 1.0, 2 * math.pi * 3.24)
        a, La = FlightDynamics(ac_s, backend="numba").deriv(x, par)
        b, Lb = FlightDynamics(ac_s, backend="python").deriv(x, par)
        assert a == b and La["M_port"] == Lb["M_port"] and La["M_stbd"] == Lb["M_stbd"]
        _, Lh = FlightDynamics(ac_h, backend="numba").deriv(x, par)
        assert La["F_port"] == Lh["F_port"] and La["F_tail"] == Lh["F_tail"]   # forces unchanged
        assert La["M_port"] != Lh["M_port"]


# ------------------------------------------------------------------ the batch controller view
def test_controller_view_is_bit_identical_to_the_ros_round_trip():
    p = Plant(AC)
    out = p.reset()
    p.set_failures(cm_alpha_scale=0.5)
    for k in range(400):
        a = controller_input_from_model(frames.controller_view(out))
        b = controller_input_from_model(frames.ros_to_model(frames.plant_output_to_ros(out)))
        assert a == b, k
        out = p.step(0.1 + 0.3 * math.sin(0.05 * k), 0.02 * math.cos(0.03 * k))


# ------------------------------------------------------------------ claims from synthetic runs
def _run(name, *, diverged=False, t_div=None, rms=0.01, cyc=0.005, uad_pre=0.0):
    return {"name": name, "scenario": {"pilot": {"amplitude_radps": 0.1}}, "diverged": diverged,
            "divergence_time_s": t_div,
            "metrics": {"doublet_window_start_s": 20.0, "rms_tracking_error_radps": None if diverged else rms,
                        "rms_tracking_error_cycleavg_radps": None if diverged else cyc,
                        "doublet_window_complete": not diverged, "adaptive_bias_pre_doublet_radps2": uad_pre,
                        "theta_drift_pre_doublet_rad": 0.0}}


def test_claims_are_computed_from_the_run_data():
    runs = {n: _run(n) for n in C.matrix_scenarios()}
    runs["pi_nominal"] = _run("pi_nominal", cyc=0.004)
    runs["pi_cma_zero"] = _run("pi_cma_zero", rms=0.05, cyc=0.02)          # visible (5x), reduced by the ABC
    runs["pi_cma_zero_abc"] = _run("pi_cma_zero_abc", rms=0.03, cyc=0.01)
    runs["pi_cma_half"] = _run("pi_cma_half", rms=0.05, cyc=0.0045)        # not visible (1.1x)
    runs["pi_cma_half_abc"] = _run("pi_cma_half_abc", rms=0.03, cyc=0.0045)   # raw lower, cycle-averaged not
    runs["pi_cma_neg_half_abc"] = _run("pi_cma_neg_half_abc", cyc=0.0045 * 0.985)   # -1.5 %: reduced, marginal
    runs["pi_cma_neg_half"] = _run("pi_cma_neg_half", cyc=0.0045)
    runs["pd_cma_zero"] = _run("pd_cma_zero", diverged=True, t_div=3.5)
    runs["pd_cma_zero_abc"] = _run("pd_cma_zero_abc", rms=0.02)            # the ABC saves it
    runs["pd_tail_half"] = _run("pd_tail_half", diverged=True, t_div=24.0)
    runs["pd_tail_half_abc"] = _run("pd_tail_half_abc", cyc=0.03, uad_pre=-0.4)   # survives, not tracking
    runs["open_loop"] = _run("open_loop", diverged=True, t_div=5.0)
    c = {r["id"]: r for r in C.claims(runs)}
    assert c["pi_nominal_tracks"]["reproduced"] is True
    assert c["pi_cma_zero_visible"]["reproduced"] is True and c["pi_cma_zero_abc_reduces"]["reproduced"] is True
    assert c["pi_cma_half_visible"]["reproduced"] is False
    assert c["pi_cma_half_abc_reduces"]["reproduced"] is False         # judged on the cycle-averaged RMS
    assert "(raw 0.0500 -> 0.0300)" in c["pi_cma_half_abc_reduces"]["ours"]   # the raw figure beside it
    r = c["pi_cma_neg_half_abc_reduces"]
    assert r["reproduced"] is True and r["verdict"]["marginal"] and 0 < r["verdict"]["margin"] < 0.1
    assert c["pd_cma_zero_flies"]["reproduced"] is False          # departs without the ABC
    # strict: a departure is never the "visible error" of a figure whose run completes, and the ABC's
    # "reduction" of a departure is not comparable
    assert c["pd_cma_zero_visible"]["reproduced"] is False and "where the thesis's run completes" in \
        c["pd_cma_zero_visible"]["ours"]
    assert c["pd_cma_zero_abc_reduces"]["reproduced"] is False
    assert "not comparable" in c["pd_cma_zero_abc_reduces"]["ours"]
    assert "departs at 3.5 s" in c["pd_cma_zero_flies"]["ours"]
    assert c["pd_tail_half_unstable"]["reproduced"] is True       # departs at 24 s, after the doublet (20 s)
    runs["pd_tail_half"] = _run("pd_tail_half", diverged=True, t_div=17.0)
    assert {r["id"]: r for r in C.claims(runs)}["pd_tail_half_unstable"]["reproduced"] is False   # before it
    assert c["pd_tail_half_abc_tracks"]["reproduced"] is False    # 0.03 > 20 % of 0.1
    assert c["pd_tail_half_abc_early"]["reproduced"] is True
    assert c["open_loop_no_trim"]["reproduced"] is True
    # the synthetic runs carry no pre-doublet ranges: those claims are not judged (not counted as agreement)
    assert c["pi_nominal_pre_doublet_in_axes"]["reproduced"] is None
    assert c["pi_cma_zero_abc_starts_near_zero"]["reproduced"] is None
    assert len(c) == 39
    # a missing run leaves its claims out rather than guessing
    del runs["pd_cma_neg_one"], runs["pd_cma_neg_one_abc"]
    ids = {r["id"] for r in C.claims(runs)}
    assert "pd_cma_neg_one_flies" not in ids and len(ids) == 35


def test_inside_axes_and_near_zero_rules():
    from orni import verdicts as V

    r = _run("x")
    r["metrics"].update(u_min_pre_doublet_fts=15.0, u_max_pre_doublet_fts=15.4, alpha_min_pre_doublet_rad=-0.02,
                        alpha_max_pre_doublet_rad=0.01, theta_min_pre_doublet_rad=0.01, theta_max_pre_doublet_rad=0.02,
                        adaptive_bias_max_abs_pre_doublet_radps2=0.04)
    ax = {"u": [14.9, 15.5], "alpha": [-0.1, 0.05], "theta": [0.0, 0.15]}
    v = V.inside_axes(r, ax)
    assert v.ok and v.margin == pytest.approx(min(0.1 / 0.6, 0.04 / 0.15, 0.01 / 0.15))
    r["metrics"]["theta_min_pre_doublet_rad"] = -0.003                   # just below the axis: out
    v = V.inside_axes(r, ax)
    assert v.ok is False and v.margin == pytest.approx(-0.003 / 0.15) and v.marginal
    assert V.abc_near_zero(r).ok and V.abc_near_zero(r).margin == pytest.approx(0.2)
    r["metrics"]["adaptive_bias_max_abs_pre_doublet_radps2"] = 0.06
    assert V.abc_near_zero(r).ok is False
    dep = _run("y", diverged=True, t_div=12.0)
    assert V.abc_near_zero(dep).ok is False and V.inside_axes(dep, ax).ok is False   # departed before 20 s


def test_sensitivity_variants_cover_every_choice_of_the_issue():
    vs = C.sensitivity_variants()
    groups = {v.group for v in vs}
    assert {"trim mode", "tail limits", "PD derivative", "ABC error signal", "wing loads", "mass reading",
            "Cm_alpha error", "PI anti-windup", "ABC update", "tail authority guard"} <= groups
    keys = [v.key for v in vs]
    assert len(keys) == len(set(keys)) and keys[0] == "default"
    trims = {v.aircraft.get("simulation.trim_mode") for v in vs if v.group == "trim mode"}
    assert trims == set(TRIM_MODES) - {AC.sim.trim_mode}
    # a variant really changes what it says: the PD derivative variant reaches the controller config
    v = next(v for v in vs if v.key == "pd=meas_2hz")
    sc = v.scenario("pd_nominal")
    assert sc.controller_overrides["pd"]["derivative_source"] == "measured_accel"
    assert v.scenario("pi_nominal").controller_overrides == {}
    ac = next(v for v in vs if v.group == "wing loads").build_aircraft()
    assert ac.wing.load_application != AC.wing.load_application
