"""The flight model's flat arrays are declared once (orni_sim/model/kernels/layout.py) and every writer and
reader follows the tables by name.

What a swapped column breaks: if two fields of a table swap places and some writer or reader does not
follow (one that packs or reads by position, or a kernel compiled against the old offsets), the value
under a name is another field's value.  So every array is read here BY NAME and each field is checked
against a value computed without the array (the aircraft's own numbers, the Appendix A transcription,
the 6x6 multibody oracle, the state's kinematics, the Python API's separate packings), and the same
check, given the array read through a table with two fields swapped, blames exactly those two fields.
"""
import math

import numpy as np
import pytest

from orni_sim.ros.env import ensure_ros_env
from orni_sim.base.layout import Block, Layout
from orni_sim.model import kernels as K
from orni_sim.model.aircraft import load_aircraft
from orni_sim.model.backend import kernels
from orni_sim.model.dynamics import LOADS_KEYS, FlightDynamics, loads_dict
from orni_sim.model.kernels import layout as L
from orni_sim.model.kinematics import quat_to_dcm
from orni_sim.model.wing_mst import WingMST, wing_body_loads
from orni_sim.model.tail import tail_loads

from oracles.appendix_a_plain import lift_wing_mov, slowhawk_args
from oracles.multibody import MultiBody

ensure_ros_env()
AC = load_aircraft()                                             # hinge, wing cgs on the hinges
AC_GEN = AC.replace(**{"mass.wing_cg_port_ft": (0.05, -0.6, 0.03), "mass.wing_cg_stbd_ft": (-0.02, 0.5, -0.04),
                       "wing.load_application": "strips", "wing.pitch_rate_in_aero": True})
OM = 2 * math.pi * 3.24
LAYOUTS = ((L.PARAMS, "I_"), (L.SECTIONS, "A_"), (L.OUTPUT, "O_"), (L.WING_CACHE, "WC_"), (L.CYCLE, "C_"))


def _close(a, b) -> bool:
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return a.shape == b.shape and bool(np.allclose(a, b, rtol=1e-10, atol=1e-12))


def _read(arr, lay: Layout) -> dict:
    """{top-level field: its value (float, or an array for a field of size > 1)} of ``arr`` (the field axis
    first, so a 2-D array gives rows) read through ``lay``."""
    a = np.asarray(arr, dtype=float)
    out = {}
    for f in lay.fields:
        o = lay.offset(f.name)
        out[f.name] = a[o] if f.size == 1 else a[o:o + f.size]
    return out


def _swapped(lay: Layout, a: str, b: str) -> Layout:
    fs = list(lay.fields)
    i, j = lay.names.index(a), lay.names.index(b)
    fs[i], fs[j] = fs[j], fs[i]
    return Layout(lay.name + "_swapped", fs)


def _blame(read: dict, expect: dict) -> set:
    assert set(read) == set(expect)
    return {k for k in expect if not _close(read[k], expect[k])}


def _assert_swaps_are_blamed(arr, lay: Layout, expect: dict):
    """Read through the table: nothing blamed.  Read through the table with any two fields swapped (a
    reader that did not follow the swap): exactly those two are blamed when they have the same size
    (unless they hold the same value: such a swap changes nothing); a swap of different sizes shifts the
    fields between them as well, and at least one of the two reads wrong."""
    assert _blame(_read(arr, lay), expect) == set()
    blamed_pairs = 0
    for i, a in enumerate(lay.names):
        for b in lay.names[i + 1:]:
            blamed = _blame(_read(arr, _swapped(lay, a, b)), expect)
            if lay.field(a).size == lay.field(b).size:
                assert blamed == (set() if _close(expect[a], expect[b]) else {a, b}), (a, b, blamed)
            else:
                assert blamed & {a, b}, (a, b, blamed)
            blamed_pairs += bool(blamed)
    pairs = len(lay.names) * (len(lay.names) - 1) // 2
    assert blamed_pairs >= 0.9 * pairs, (lay.name, blamed_pairs, pairs)     # equal values are the exception


# ------------------------------------------------------------------ the tables and the constants
def test_the_kernels_constants_are_the_tables_offsets():
    for lay, prefix in LAYOUTS:
        c = lay.constants(prefix)
        assert all(getattr(K, k) == v for k, v in c.items()), prefix
        end = 0                                                  # the slots tile the array: no gap, no overlap
        for s in lay.slots():
            assert s.offset == end, (lay.name, s.path)
            end += s.size
        assert end == lay.size
    assert L.PARAMS.fields == L.P_WING.fields + L.P_TAIL.fields + L.P_BODY.fields
    assert (K.I_ARR, K.NARR, K.N_OUT, K.WC_MARG, K.N_CYCLE) == (L.PARAMS.size, L.SECTIONS.size, L.OUTPUT.size,
                                                                L.WING_CACHE.size, L.CYCLE.size)
    assert K.wing_cache_size(12) == K.WC_MARG + 24
    assert K.pack_params(AC).size == K.I_ARR + K.NARR * AC.wing.n_sections


# ------------------------------------------------------------------ P: written by name, read by name
def _params_expected(ac) -> dict:
    """P's slots by name, from the aircraft's own fields (the derived constants from their definitions)."""
    w, t, m = ac.wing, ac.tail, ac.mass
    rho = ac.air.density_slug_ft3
    AR = w.aspect_ratio
    c, y = np.array(w.chords_ft), np.array(w.ys_ft)
    cgs = (m.wing_cg_port_ft, m.wing_cg_stbd_ft)
    hinges = (m.hinge_port_ft, m.hinge_stbd_ft)
    return dict(
        n=w.n_sections, rho=rho, dy=w.dy_ft, c1=AR / (2 * (2.32 + AR)), c2=0.181 + 0.772 / AR, arf=AR / (2 + AR),
        ar=AR, alpha0=w.alpha0_rad, wgamma=w.flap_amplitude_rad, theta_a=w.flap_axis_pitch_rad,
        theta_w=w.chord_pitch_rad, b0=math.radians(w.dynamic_twist_deg_per_ft), stall=w.stall_angle_rad,
        eta_s=w.eta_s, k_dy_nc=rho * math.pi * w.dy_ft, sum_c3y=np.sum(c ** 3 * y), sum_c4y=np.sum(c ** 4 * y),
        sum_c=np.sum(c), mac_k=w.cmac * rho * w.surface_area_ft2 / 2, mom_factor=w.moment_wings / 2,
        use_q=float(w.pitch_rate_in_aero),
        t_dens=t.density_slug_ft3, t_area=t.ref_area_ft2, t_chord=t.ref_chord_ft, cx0=t.cx0, cx_a2=t.cx_alpha2,
        cy_ab=t.cy_alpha_beta, cz0=t.cz0, cz_a=t.cz_alpha, cz_b=t.cz_beta, cm0=t.cm0, cm0_scale=t.cm0_scale,
        cm_a=t.cm_alpha, cm_av=t.cm_alpha_v_per_fts, cm_b=t.cm_beta, cm_b2=t.cm_beta2, cn_b=t.cn_beta,
        mom_scale=t.moment_scale, yaw_arm=t.yaw_arm_ft, cm_sign=1.0 if t.cm_form == "original" else -1.0,
        tail_k=t.tail_angle_gain, cma_about=float(t.cm_alpha_error == "about_trim"), cma_ref=0.0,
        mb=m.body_slug, mw=m.wing_slug, mtot=m.body_slug + 2 * m.wing_slug, g=ac.weight_accel_fts2,
        dgamma=w.flap_amplitude_rad, aero=1.0, rho_nz=float(any(v != 0.0 for cg in cgs for v in cg)),
        geom_gen=float(any(v != 0.0 for cg in cgs for v in cg) or hinges[0] != tuple(-v for v in hinges[1])),
        arms=float(w.load_application == "strips"), jb=np.ravel(m.body_inertia_slug_ft2),
        jw=np.ravel(m.wing_inertia_slug_ft2), r=np.ravel(hinges), rhov=np.ravel(cgs))


def _sections_expected(ac) -> dict:
    w, c = ac.wing, np.array(ac.wing.chords_ft)
    rho, dy = ac.air.density_slug_ft3, w.dy_ft
    return dict(y=np.array(w.ys_ft), c=c, c075=0.75 * c, c05=0.5 * c, c025=0.25 * c,
                log10cnu=np.log10(c / ac.air.kinematic_viscosity_ft2_s), na_c=rho * math.pi * dy / 4 * c * c,
                cs_c=w.crossflow_drag_coeff * rho * dy / 2 * c, df_c=rho * dy / 2 * c)


@pytest.mark.parametrize("ac", [AC, AC_GEN], ids=["default", "general"])
def test_params_are_packed_by_name(ac):
    """pack_params writes every slot of P under its name (and the section table row by row); the check
    blames exactly the two fields of any swap a writer did not follow."""
    P = K.pack_params(ac)
    exp = _params_expected(ac)
    _assert_swaps_are_blamed(P, L.PARAMS, exp)
    n = ac.wing.n_sections
    _assert_swaps_are_blamed(K.section_rows(P, n), L.SECTIONS, _sections_expected(ac))
    # the partial packers write their own group only, by the same names
    Pw, Pt = K.pack_wing(ac.wing, ac.air), K.pack_tail(ac.tail)
    assert all(_close(_read(Pw, L.PARAMS)[f.name], exp[f.name]) for f in L.P_WING.fields)
    assert all(_close(_read(Pt, L.PARAMS)[f.name], exp[f.name]) for f in L.P_TAIL.fields)
    assert not Pw[K.I_ARR - L.P_TAIL.size - L.P_BODY.size:K.I_ARR].any() and not Pt[:L.P_WING.size].any()


def _tail_oracle(tp, vel, alpha, it, roll, sA, sB, a0):
    """Appendix B (the formulas of orni_sim/model/tail.py's docstring) from TailParams by name."""
    u, v, w = vel
    V = math.sqrt(u * u + v * v + w * w)
    beta = math.asin(v / V)
    aF = alpha + tp.tail_angle_gain * sB * it
    qS = 0.5 * tp.density_slug_ft3 * V * V * tp.ref_area_ft2
    X, Y = qS * (tp.cx0 + tp.cx_alpha2 * aF ** 2), qS * tp.cy_alpha_beta * aF * beta
    Z = qS * (tp.cz0 + tp.cz_alpha * aF + tp.cz_beta * beta)
    Fy, Fz = math.cos(roll) * Y + math.sin(roll) * Z, -math.sin(roll) * Y + math.cos(roll) * Z
    slope = (tp.cm_alpha + tp.cm_alpha_v_per_fts * V) * (1.0 if tp.cm_form == "original" else -1.0)
    a_eff = sA * alpha + ((1 - sA) * a0 if tp.cm_alpha_error == "about_trim" else 0.0)
    cm = tp.cm0 * tp.cm0_scale + slope * (a_eff + tp.tail_angle_gain * sB * it) + tp.cm_beta * beta \
        + tp.cm_beta2 * beta ** 2
    qSc = qS * tp.ref_chord_ft
    N = tp.moment_scale * qSc * tp.cn_beta * beta + tp.yaw_arm_ft * Fy
    return (X, Fy, Fz), (0.0, tp.moment_scale * qSc * cm, N)


def _physics_disagrees(K_, P, ac) -> set:
    """Which of the kernels, run on the parameter vector P, disagree with the oracles that read the
    aircraft itself: the wing (Appendix A transcription), the tail (Appendix B), the 3-body accelerations."""
    bad = set()
    n = ac.wing.n_sections
    dL, dT, mask = np.empty(n), np.empty(n), np.zeros(n, dtype=np.bool_)
    for t, U, ab in ((0.03, 15.65, 0.0), (0.11, 12.0, 0.08), (0.2, 20.0, -0.1), (0.0, 15.65, 0.25)):
        oL, oT, oM, *_ = lift_wing_mov(*slowhawk_args(t, U=U, alpha_b=ab))
        ph = OM * t
        r = K_.wing_loads(P, U, ab, math.cos(ph), math.sin(ph), OM, 0.0, mask, 0.0, dL, dT, dL[0:0], 0.0, 0.0,
                           0.0)
        if not _close((2 * r[0], 2 * r[2], r[3]), (oL.sum(), oT.sum(), oM)):
            bad.add("wing")
    for vel, it, roll, sA, sB in (((15.0, 0.4, 1.1), 0.12, 0.05, 0.5, 1.0), ((18.0, -0.7, 0.3), -0.05, -0.1, 1.0, 0.5)):
        al, a0 = math.atan2(vel[2], vel[0]), 0.031
        P[K.I_CMA_REF] = a0
        X, Fy, Fz, M, N = K_.tail_loads(P, *vel, al, 0.0, it, roll, sA, sB)
        P[K.I_CMA_REF] = 0.0
        (oX, oY, oZ), (_, oM, oN) = _tail_oracle(ac.tail, vel, al, it, roll, sA, sB, a0)
        if not _close((X, Fy, Fz, M, N), (oX, oY, oZ, oM, oN)):
            bad.add("tail")
    mb, rng = MultiBody(ac), np.random.default_rng(2)
    for _ in range(3):
        v, w, F, Mo = rng.normal(size=3) * 5, rng.normal(size=3), rng.normal(size=3), rng.normal(size=3)
        g, gd, gdd = rng.normal(), rng.normal() * 10, rng.normal() * 100
        r = K_.accelerations(P, *v, *w, math.cos(g), math.sin(g), gd, gdd, *F, *Mo)
        if not _close(r, np.concatenate(mb.accelerations(v, w, g, gd, gdd, F, Mo))):
            bad.add("accelerations")
    return bad


def test_the_kernels_read_the_params_by_name():
    """The kernels, on P packed by name, agree with the oracles (which read the aircraft, not P); a P whose
    two slots were swapped behind the kernels' back (a stale kernel, a writer by position) does not."""
    for ac in (AC, AC_GEN):
        assert _physics_disagrees(K, K.pack_params(ac), ac) == set()
    py = kernels("python")              # plain Python: a nonsense section count raises instead of reading past P
    P0 = K.pack_params(AC_GEN)
    for (a, b), hit in ((("c1", "c2"), "wing"), (("alpha0", "theta_w"), "wing"), (("b0", "stall"), "wing"),
                        (("cz_a", "cz_b"), "tail"), (("cm_a", "cm_b"), "tail"), (("t_area", "t_chord"), "tail"),
                        (("mb", "mtot"), "accelerations"), (("mw", "g"), "accelerations"),
                        (("jb", "jw"), "accelerations"), (("r", "rhov"), "accelerations")):
        P = P0.copy()
        i, j, s = L.PARAMS.offset(a), L.PARAMS.offset(b), L.PARAMS.field(a).size
        P[i:i + s], P[j:j + s] = P0[j:j + s], P0[i:i + s]
        assert hit in _physics_disagrees(py, P.tolist(), AC_GEN), (a, b)
    P = P0.copy()
    rows = K.section_rows(P, AC_GEN.wing.n_sections)
    rows[[K.A_C05, K.A_C025]] = rows[[K.A_C025, K.A_C05]]
    assert "wing" in _physics_disagrees(py, P.tolist(), AC_GEN)


# ------------------------------------------------------------------ the outputs, read by name
def _state(rng):
    x = np.zeros(14)
    q = rng.normal(size=4)
    x[3:7] = q / np.linalg.norm(q)
    x[7:10] = (15 + 2 * rng.normal(), rng.normal(), 1.5 + rng.normal())
    x[10:13] = rng.normal(size=3)
    x[13] = rng.uniform(0.3, 6.0)
    return x


def _outputs_expected(ac, x, par, xd) -> dict:
    """Every output field at state x from the state itself, the wing and tail APIs (their own packings),
    the aircraft's hinges and the derivative's own xd array (hinge load application, cgs on the hinges)."""
    u, v, w = x[7:10]
    V = math.sqrt(u * u + v * v + w * w)
    alpha, beta = math.atan2(w, u), math.asin(v / V)
    G, ph, om = ac.wing.flap_amplitude_rad, x[13], par[4]
    lift, side, thrust, mom = WingMST(ac.wing, ac.air).loads(V, alpha, ph, om, x[11])
    Fp, _ = wing_body_loads(lift, side, thrust, mom, alpha, +1)
    Fs, _ = wing_body_loads(lift, side, thrust, mom, alpha, -1)
    Ft, Mt = tail_loads((u, v, w), alpha, beta, par[0], par[1], ac.tail, par[2], par[3])
    R = np.array(quat_to_dcm(tuple(x[3:7])))
    arm = (0.0, mom, 0.0)
    return dict(V=V, alpha=alpha, beta=beta, gamma=G * math.cos(ph), gd=-G * om * math.sin(ph),
                gdd=-om * om * G * math.cos(ph), gb=R.T @ (0.0, 0.0, ac.weight_accel_fts2), F_port=Fp,
                M_port=np.cross(ac.mass.hinge_port_ft, Fp) + arm, F_stbd=Fs,
                M_stbd=np.cross(ac.mass.hinge_stbd_ft, Fs) + arm, F_tail=Ft, M_tail=Mt,
                wing=(lift, side, thrust, mom), wing_ok=1.0, vdot=xd[7:10], wdot=xd[10:13], xdot=xd)


def test_outputs_are_read_by_name():
    """The kernel's output array, read by name, is what each name means (a swap a reader does not follow
    is blamed on exactly its two fields); the Python API's loads dict is that reading; the accelerations
    in it are the 6x6 oracle's for the loads in it."""
    rng = np.random.default_rng(8)
    dyn, mbo = FlightDynamics(AC), MultiBody(AC)
    P, n = K.pack_params(AC), AC.wing.n_sections
    for _ in range(4):
        x = _state(rng)
        par = (0.1 * rng.normal(), 0.05 * rng.normal(), rng.uniform(0.5, 1.5), rng.uniform(0.5, 1.5), OM)
        xd, out = np.empty(14), np.empty(K.N_OUT)
        K.deriv(P, x, par, np.zeros(n, dtype=np.bool_), 0.0, np.empty(n), np.empty(n), xd, out)
        exp = _outputs_expected(AC, x, par, xd)
        _assert_swaps_are_blamed(out, L.OUTPUT, exp)
        got = dict(_read(out, L.OUTPUT))
        for name in ("wing_ok", "xdot"):
            got.pop(name)
        d = loads_dict(out)
        assert set(d) == {LOADS_KEYS.get(k, k) for k in got} and all(_close(d[LOADS_KEYS.get(k, k)], v)
                                                                     for k, v in got.items())
        xd2, d2 = dyn.deriv(x, par)
        assert xd2 == xd.tolist() and d2 == d
        gam, gd, gdd = d["gamma"], d["gd"], d["gdd"]
        Fg, Mg = mbo.gravity_loads(np.array(d["gb"]), gam)
        F = np.sum([d["F_port"], d["F_stbd"], d["F_tail"]], axis=0) + Fg
        M = np.sum([d["M_port"], d["M_stbd"], d["M_tail"]], axis=0) + Mg
        vd, wd = mbo.accelerations(x[7:10], x[10:13], gam, gd, gdd, F, M)
        assert _close(d["vel_dot"], vd) and _close(d["omega_dot"], wd)
    assert FlightDynamics(AC, aero=False).deriv(x, par)[1]["wing"] is None          # wing_ok 0


def test_wing_cache_is_read_by_name():
    """The wing cache after an output evaluation holds, under each name, the wing at that state (loads,
    strip first moments, stall margins, criterion flags) with the state and flap rate it belongs to."""
    ac, rng = AC_GEN, np.random.default_rng(3)
    P, n = K.pack_params(ac), ac.wing.n_sections
    wing = WingMST(ac.wing, ac.air)
    for _ in range(3):
        x = _state(rng)
        par = (0.1, 0.0, 1.0, 1.0, OM)
        wc = np.zeros(K.wing_cache_size(n))
        K.evaluate_c(P, x, par, np.empty(K.N_OUT), wc, 1.0)
        u, v, w = x[7:10]
        V, alpha = math.sqrt(u * u + v * v + w * w), math.atan2(w, u)
        lift, side, thrust, mom, yl, yt = wing.loads(V, alpha, x[13], OM, x[11], with_arms=True)
        exp = dict(valid=1.0, x=x, om=OM, wing=(lift, side, thrust, mom), yl=yl, yt=yt)
        _assert_swaps_are_blamed(wc, L.WING_CACHE, exp)
        marg = wing.stall_margin(V, alpha, x[13], OM, x[11])
        assert _close(wc[K.WC_MARG:K.WC_MARG + n], marg)
        assert np.array_equal(wc[K.WC_MARG + n:] != 0.0, marg <= 0.0)


def test_cycle_rows_are_read_by_name():
    """wing_cycle's rows, read by name (WingMST.cycle's keys are the row names), are both wings' loads at
    each phase, the flap angle and the attached fraction."""
    wing, n = WingMST(AC.wing, AC.air), 24
    out = np.empty((K.N_CYCLE, n))
    K.wing_cycle(wing.P, 15.65, 0.12, OM, n, out)
    ph = 2 * math.pi * np.arange(n) / n
    per = np.array([wing.loads(15.65, 0.12, p, OM) for p in ph])
    att = np.array([wing.attached_mask(15.65, 0.12, p, OM).mean() for p in ph])
    exp = dict(phase_rad=ph, lift_lbf=2 * per[:, 0], thrust_lbf=2 * per[:, 2], moment_lbf_ft=2 * per[:, 3],
               flap_angle_rad=wing.Gamma * np.cos(ph), attached_fraction=att)
    assert att.min() < att.max()                                    # the row is not constant
    _assert_swaps_are_blamed(out, L.CYCLE, exp)
    cy = wing.cycle(15.65, 0.12, 3.24, n=n)
    assert list(cy) == list(L.CYCLE.names) and all(_close(cy[k], exp[k]) for k in cy)


def test_a_block_field_of_the_outputs_reads_as_its_parts():
    """The wing's block (lift, side, thrust, moment) is one table embedded twice (outputs, cache)."""
    assert isinstance(L.OUTPUT.field("wing"), Block) and L.OUTPUT.field("wing").layout is L.WING_LOADS
    assert L.WING_CACHE.field("wing").layout is L.WING_LOADS
    assert [K.O_WING_LIFT, K.O_WING_SIDE, K.O_WING_THRUST, K.O_WING_MOMENT] == \
        [K.O_WING + L.WING_LOADS.offset(f) for f in ("lift", "side", "thrust", "moment")]
