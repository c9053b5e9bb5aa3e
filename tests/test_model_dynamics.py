"""Multibody dynamics: the kernels against the independent 6x6 oracle (tests/oracles/multibody.py),
invariants (momentum, angular momentum), free fall, step halving, determinism."""
import math

import numpy as np
import pytest

from orni_sim.ros.env import ensure_ros_env
from orni_sim.model.aircraft import load_aircraft
from orni_sim.model.fastdyn import FastDynamics, pitch_inertia_terms
from orni_sim.model.kinematics import quat_to_dcm
from orni_sim.model.plant import Plant, PlantState

from oracles.multibody import MultiBody

ensure_ros_env()
AC = load_aircraft()
AC_RHO = AC.replace(**{"mass.wing_cg_port_ft": (0.05, -0.6, 0.03), "mass.wing_cg_stbd_ft": (-0.02, 0.5, -0.04)})
OM = 2 * math.pi * 3.24


def _momenta(ac, x, om):
    mb = MultiBody(ac)
    G = ac.wing.flap_amplitude_rad
    gam, gd = G * math.cos(x[13]), -G * om * math.sin(x[13])
    R = np.array(quat_to_dcm(tuple(x[3:7])))
    return mb.momentum(np.array(x[0:3]), R, np.array(x[7:10]), np.array(x[10:13]), gam, gd)


def test_fast_equations_match_general_solve():
    """The kernels' accelerations (scalar Schur complement) and the inverse's pitch inertia terms equal the
    oracle's general 6x6 solve / inverse on random states, rho = 0 and rho != 0."""
    rng = np.random.default_rng(1)
    for ac in (AC, AC_RHO):
        fd, mb = FastDynamics(ac), MultiBody(ac)
        for _ in range(20):
            v, w = rng.normal(size=3) * 5, rng.normal(size=3)
            g, gd, gdd = rng.normal(), rng.normal() * 10, rng.normal() * 100
            F, M = rng.normal(size=3), rng.normal(size=3)
            a1 = fd.accelerations(tuple(v), tuple(w), g, gd, gdd, tuple(F), tuple(M))
            a2 = mb.accelerations(v, w, g, gd, gdd, F, M)
            assert np.allclose(np.concatenate(a1), np.concatenate(a2), rtol=1e-11, atol=1e-11)
            gb = rng.normal(size=3) * 20
            for g_body in (None, gb):
                p1 = fd.pitch_inertia_terms(w, v, g, gd, gdd, g_body)
                p2 = mb.pitch_inertia_terms(w, v, g, gd, gdd, g_body)
                assert p1[0] == pytest.approx(p2[0], rel=1e-13) and p1[1] == pytest.approx(p2[1], rel=1e-11, abs=1e-13)


@pytest.mark.parametrize("app", ["strips", "hinge"])
def test_derivative_matches_the_oracle(app):
    """The kernel's 14-state derivative on random states (rho != 0, loads on): its accelerations equal the
    oracle's 6x6 solve for the loads it reports plus the oracle's gravity loads (1e-11), and the position
    rate is R(q) v."""
    ac = AC_RHO.replace(**{"wing.load_application": app})
    fd, mb = FastDynamics(ac), MultiBody(ac)
    rng = np.random.default_rng(4)
    G = ac.wing.flap_amplitude_rad
    for _ in range(40):
        x = np.zeros(14)
        q = rng.normal(size=4)
        x[3:7] = q / np.linalg.norm(q)
        x[7:10] = (15 + 3 * rng.normal(), rng.normal(), 2 * rng.normal())
        x[10:13] = rng.normal(size=3)
        x[13] = rng.uniform(0, 7)
        par = (0.2 * rng.normal(), 0.1 * rng.normal(), 1.0, 1.0, OM)
        xd, L = fd.deriv(x, par)
        assert L["wing"] is not None
        R = np.array(quat_to_dcm(tuple(x[3:7])))
        gb = R.T @ np.array([0.0, 0.0, mb.g])
        gam, gd, gdd = G * math.cos(x[13]), -G * OM * math.sin(x[13]), -OM * OM * G * math.cos(x[13])
        Fg, Mg = mb.gravity_loads(gb, gam)
        F = np.add(np.add(L["F_port"], L["F_stbd"]), L["F_tail"]) + Fg
        M = np.add(np.add(L["M_port"], L["M_stbd"]), L["M_tail"]) + Mg
        vd, wd = mb.accelerations(x[7:10], x[10:13], gam, gd, gdd, F, M)
        assert np.allclose(xd[7:13], np.concatenate([vd, wd]), rtol=1e-11, atol=1e-11)
        assert np.allclose(xd[0:3], R @ x[7:10], rtol=1e-13, atol=1e-13) and xd[13] == OM


def _cm_ned(ac, x, om):
    """System centre of mass (NED, ft) at state x."""
    mb = MultiBody(ac)
    G = ac.wing.flap_amplitude_rad
    R = np.array(quat_to_dcm(tuple(x[3:7])))
    frames = mb.wing_frames(G * math.cos(x[13]), -G * om * math.sin(x[13]), 0.0)
    p = np.array(x[0:3])
    M = ac.mass.total_slug
    return (ac.mass.body_slug * p + sum(mi * (p + R @ f[0]) for f, mi in zip(frames, mb.m_w))) / M


@pytest.mark.parametrize("ac", [AC, AC_RHO], ids=["rho0", "rho_offset"])
def test_momentum_and_angular_momentum_conserved(ac):
    """Loads off, flapping on, tumbling start, 2 s.  Linear momentum and the angular momentum about the
    system's centre of mass (the spin part, H_O - p_cm x P: the orbital part p_cm x P would hide a drift
    behind the distance to the NED origin) are conserved to integrator accuracy."""
    errs = []
    for dt in (0.005, 0.0025):
        fd = FastDynamics(ac, aero=False, gravity=False, flapping=True)
        x = np.array([1.0, -2.0, 0.5, 1, 0, 0, 0, 3.0, 1.0, -2.0, 0.3, -0.5, 0.7, 0.4])
        x[3:7] = np.array([0.9, 0.1, -0.3, 0.2]) / np.linalg.norm([0.9, 0.1, -0.3, 0.2])
        P0, H0 = _momenta(ac, x, OM)
        y = fd.integrate(x, dt, int(round(2.0 / dt)), (0.0, 0.0, 1.0, 1.0, OM))
        P1, H1 = _momenta(ac, y, OM)
        S0 = H0 - np.cross(_cm_ned(ac, x, OM), P0)
        S1 = H1 - np.cross(_cm_ned(ac, y, OM), P1)
        errs.append((np.linalg.norm(P1 - P0) / np.linalg.norm(P0), np.linalg.norm(S1 - S0) / np.linalg.norm(S0)))
        # the flapping body really moves differently from a rigid one: same start, no flapping
        rigid = FastDynamics(ac, aero=False, gravity=False, flapping=False).integrate(
            x, dt, int(round(2.0 / dt)), (0.0, 0.0, 1.0, 1.0, 0.0))
        assert np.linalg.norm(y[10:13] - rigid[10:13]) > 1e-2, (ac.mass.wing_cg_port_ft, y[10:13], rigid[10:13])
    (p5, h5), (p25, h25) = errs
    assert p5 < 3e-6 and h5 < 3e-6, errs      # measured 3.4e-7 / 1.1e-6 (rho != 0, table13 masses, dt 5 ms)
    # the residual drift is integrator error: it shrinks ~16x with half the step (RK4)
    assert h25 < h5 / 8 or h5 < 1e-12, errs
    assert p25 < p5 / 8 or p5 < 1e-12, errs


@pytest.mark.parametrize("app", ["strips", "hinge"])
def test_applied_loads_integrate_to_the_angular_momentum_change(app):
    """Loads ON (wings, tail, gravity), flapping, from the trim, one flap period at 1 ms: the moment of
    every applied load about the NED origin, integrated (Simpson), equals the change of the system's
    angular momentum about that point -- so the loads the plant reports are the loads it flies with,
    for both wing-load applications."""
    ac = AC.replace(**{"wing.load_application": app})
    p = Plant(ac, physics_dt_s=0.001, substeps=1)
    out = p.reset()
    it = p.trim.it_rad
    om = 2 * math.pi * p.flap_freq_hz
    mb = MultiBody(ac)
    G = ac.wing.flap_amplitude_rad
    g = np.array([0.0, 0.0, mb.g])
    out = p.step(it, 0.0)            # the output loads now use the held command
    Hs, Ms = [], []
    for k in range(309):             # ~ one flap period (0.3086 s): 308 intervals (even, for Simpson)
        x = p.state_vector
        R = np.array(quat_to_dcm(tuple(x[3:7])))
        pos = np.array(x[0:3])
        _, H = _momenta(ac, x, om)
        F = np.add(np.add(out.force_port_lbf, out.force_stbd_lbf), out.force_tail_lbf)
        Mcg = np.add(np.add(out.moment_port_lbf_ft, out.moment_stbd_lbf_ft), out.moment_tail_lbf_ft)
        M = np.cross(pos, R @ F) + R @ Mcg + np.cross(pos, ac.mass.body_slug * g)
        frames = mb.wing_frames(G * math.cos(x[13]), -G * om * math.sin(x[13]), 0.0)
        for f, mi in zip(frames, mb.m_w):
            M = M + np.cross(pos + R @ f[0], mi * g)
        Hs.append(H)
        Ms.append(M)
        out = p.step(it, 0.0)
    Hs, Ms = np.array(Hs), np.array(Ms)
    h = 0.001
    integ = h / 3 * (Ms[0] + Ms[-1] + 4 * Ms[1:-1:2].sum(axis=0) + 2 * Ms[2:-1:2].sum(axis=0))
    dH = Hs[-1] - Hs[0]
    scale = np.abs(Ms).sum(axis=0).max() * h           # size of the integrated moment swings
    # measured 3.7e-4 (the stall switches make the quadrature first order); leaving out 1 % of the tail
    # moment alone adds ~2.5e-3
    assert np.linalg.norm(dH - integ) < 1e-3 * scale, (dH, integ, scale)
    assert np.linalg.norm(dH) > 0.05 * scale              # something really happened


@pytest.mark.parametrize("reading,g_cg", [("table13", 1.0), ("physical", 32.174)])
def test_free_fall_gives_the_weight_over_the_inertial_mass(reading, g_cg):
    """Aero off: the system cg falls at W / m -- 32.174 ft/s^2 for the physical masses, 1.0 for Table 13's
    numbers used as slugs (the same 0.9324-lbf weight on 32.174 times the inertial mass)."""
    for ac0, flap in ((AC, False), (AC, True), (AC_RHO, True)):
        ac = ac0.replace(**{"mass.reading": reading})
        p = Plant(ac, aero=False, flapping=flap)
        p.reset(PlantState(vel_body_fts=(0.0, 0.0, 0.0)))
        x0 = p.state_vector
        P0, _ = _momenta(ac, x0, p.flap_freq_hz * 2 * math.pi)
        for _ in range(200):
            p.step(0.0, 0.0)
        x = p.state_vector
        P1, _ = _momenta(ac, x, p.flap_freq_hz * 2 * math.pi)
        M = ac.mass.total_slug
        a_cg = (P1 - P0) / M / 1.0          # system cg acceleration over 1 s (NED)
        assert abs(a_cg[2] - g_cg) < 1e-6 and abs(a_cg[0]) < 1e-6 and abs(a_cg[1]) < 1e-6, a_cg
        if not flap:
            assert abs(x[2] - 0.5 * g_cg) < 1e-9 and abs(x[9] - g_cg) < 1e-9


def _traj(dt, ns, seconds=5.0):
    p = Plant(AC, physics_dt_s=dt, substeps=ns)
    out = p.reset()
    it = p.trim.it_rad
    rows = []
    for _ in range(int(round(seconds / p.control_dt_s))):
        out = p.step(it, 0.0)
        rows.append([out.vel_body_fts[0], out.vel_body_fts[2], out.omega_body_radps[1], out.euler_rad[1]])
    return np.array(rows)


def test_halving_step_changes_5s_trajectory_below_0p1pct():
    a = _traj(0.005, 1)
    b = _traj(0.0025, 2)
    rel = np.linalg.norm(a - b) / np.linalg.norm(b)
    assert rel < 1e-3, rel
    # and the per-signal worst case is small against each signal's scale
    assert np.abs(a[:, 0] - b[:, 0]).max() < 0.05 and np.abs(a[:, 3] - b[:, 3]).max() < 0.005


def test_deterministic_bit_identical():
    def run():
        p = Plant(AC)
        p.reset()
        p.set_failures(cm_alpha_scale=0.5)
        outs = [p.step(0.1 + 0.05 * math.sin(0.01 * k), 0.01) for k in range(300)]
        return np.array([[*o.vel_body_fts, *o.omega_body_radps, *o.quat_ned_frd, *o.pos_ned_ft, *o.force_port_lbf,
                          *o.moment_tail_lbf_ft, *o.omega_dot_body_radps2] for o in outs])
    a, b = run(), run()
    assert a.tobytes() == b.tobytes()


def test_pitch_inertia_terms_predict_qdot():
    p = Plant(AC)
    p.reset()
    for k in range(37):
        out = p.step(p.trim.it_rad + 0.02, 0.0)
    I_eff, other = pitch_inertia_terms(AC, out)
    om = 2 * math.pi * out.flap_freq_hz
    g_body = np.array(quat_to_dcm(out.quat_ned_frd)).T @ np.array([0.0, 0.0, AC.air.gravity_fts2])
    Io, oo = MultiBody(AC).pitch_inertia_terms(out.omega_body_radps, out.vel_body_fts, out.flap_angle_rad,
                                               out.flap_rate_radps, -om * om * out.flap_angle_rad, g_body)
    assert I_eff == pytest.approx(Io, rel=1e-14) and other == pytest.approx(oo, rel=1e-11)
    My = out.moment_port_lbf_ft[1] + out.moment_stbd_lbf_ft[1] + out.moment_tail_lbf_ft[1]
    qdot = (My + other) / I_eff
    assert abs(qdot - out.omega_dot_body_radps2[1]) < 1e-9 * max(1.0, abs(qdot))
    Jb = AC.mass.body_inertia_slug_ft2[1][1]
    Jw = AC.mass.wing_inertia_slug_ft2
    g = out.flap_angle_rad
    expect = Jb + 2 * (Jw[1][1] * math.cos(g) ** 2 + Jw[2][2] * math.sin(g) ** 2) + 2 * AC.mass.wing_slug * 0.0
    assert abs(I_eff - expect) < 1e-12


def test_plant_contract_and_failures():
    p = Plant(AC)
    out = p.reset()
    assert p.failures == {"cm_alpha_scale": 1.0, "tail_effectiveness": 1.0}
    assert out.step == 0 and out.t_s == 0.0 and abs(out.airspeed_fts - p.trim.airspeed_fts) < 1e-12
    out = p.step(0.1, 0.0)
    assert out.step == 1 and abs(out.t_s - 0.005) < 1e-15 and out.tail_pitch_rad == 0.1
    p.set_failures(tail_effectiveness=0.5)
    assert p.failures["tail_effectiveness"] == 0.5 and p.step(0.1, 0.0).tail_effectiveness == 0.5
    from orni_sim.base.errors import OrniError
    with pytest.raises(OrniError):
        p.set_failures(cm_alpha_scale=float("nan"))
    with pytest.raises(OrniError):
        p.step(float("inf"), 0.0)
