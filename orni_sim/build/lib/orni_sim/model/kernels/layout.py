"""The flight model's flat arrays, each declared once (:mod:`orni_sim.base.layout`), and their packers.

Every array the flight-model kernels take or fill is one :class:`~orni_sim.base.layout.Layout` here; the
integer offsets the kernels index with are exported from it as module constants (numba folds them), so
no slot is numbered by hand:

* ``P`` -- the parameter vector (:data:`PARAMS`, constants ``I_*``, ``N_I`` slots): the wing's scalars
  (:data:`P_WING`, :func:`pack_wing`), the tail's (:data:`P_TAIL`, :func:`pack_tail`), the mass properties
  and the switches (:data:`P_BODY`, :func:`pack_params`), then from ``I_ARR`` = ``N_I`` the per-section
  table (:data:`SECTIONS`, constants ``A_*``): field ``A_k`` of section i is ``P[I_ARR + A_k n + i]``, n =
  ``P[I_N]`` sections (a structure of arrays over the sections, ``NARR`` = ``N_A`` rows of n);
* ``out`` of ``evaluate`` / ``deriv`` (:data:`OUTPUT`, ``O_*``, ``N_OUT`` values): the loads, accelerations
  and xdot at a state; the Python API reads it by name (``orni_sim.model.dynamics.loads_dict``);
* ``wc``, the wing cache of ``step_eval_cached`` (:data:`WING_CACHE`, ``WC_*``): its fixed part (``N_WC``
  values) is followed from ``WC_MARG`` = ``N_WC`` by n stall margins and n criterion flags;
* ``wing_cycle``'s rows (:data:`CYCLE`, ``C_*``, ``N_CYCLE`` rows): their names are ``WingMST.cycle``'s keys.

Lanes: one lane's arrays are 1-D (``P[I]``); the lane engine stacks them lane-major (``P[lane, I]``,
zero-padded to the widest lane).  A structure-of-arrays batch (``P[I, lane]``, one field contiguous over
the lanes, for SIMD across lanes) takes the same offsets on the other axis; its lanes share one section
count n (the section table's stride), as a SIMD batch of one aircraft geometry does.

Units: thesis US customary (ft, slug, lbf, s, rad); body FRD at the body cg, world NED.
"""
from __future__ import annotations

import math

import numpy as np

from orni_sim.base import layout as _base_layout
from orni_sim.base.kernelkit import KernelSet
from orni_sim.base.layout import Block, F, Layout

#: no kernels here: the cache stamp of every kernel that indexes these layouts covers the offsets' source
kernel = KernelSet(__name__, __file__, depends_on=(_base_layout,))

#: the wing's scalar slots of P (:func:`pack_wing`; Appendix A's constants, per wing)
P_WING = Layout("P.wing", [
    F("n", kind="int", doc="sections per wing"),
    F("rho", unit="slug/ft^3", doc="air density"),
    F("dy", unit="ft", doc="section width"),
    F("c1", doc="Jones' C1 = AR / (2 (2.32 + AR))"),
    F("c2", doc="Jones' C2 = 0.181 + 0.772 / AR"),
    F("arf", doc="AR / (2 + AR)"),
    F("ar", doc="aspect ratio"),
    F("alpha0", unit="rad", doc="zero-lift angle"),
    F("wgamma", unit="rad", doc="flap amplitude the wing aerodynamics see"),
    F("theta_a", unit="rad", doc="flap axis pitch"),
    F("theta_w", unit="rad", doc="chord pitch to the flap axis"),
    F("b0", unit="rad/ft", doc="dynamic twist per unit span"),
    F("stall", unit="rad", doc="stall angle of the criterion"),
    F("eta_s", doc="leading-edge suction efficiency"),
    F("k_dy_nc", unit="slug/ft^2", doc="rho pi dy: dNc = k U V c (alpha' + theta_bar + alpha0)"),
    F("sum_c3y", unit="ft^4", doc="sum c^3 y (sum dMa in closed form)"),
    F("sum_c4y", unit="ft^5", doc="sum c^4 y (sum dMa in closed form)"),
    F("sum_c", unit="ft", doc="sum c (sum dMac)"),
    F("mac_k", unit="slug/ft", doc="cmac rho S / 2"),
    F("mom_factor", doc="moment_wings / 2: this wing's share of dM_t"),
    F("use_q", kind="flag", doc="pitch_rate_in_aero: the body pitch rate in the section pitch rate"),
])

#: the tail's slots of P (:func:`pack_tail`; Appendix B, Grauer's coefficients)
P_TAIL = Layout("P.tail", [
    F("t_dens", unit="slug/ft^3", doc="air density of the tail"),
    F("t_area", unit="ft^2", doc="reference area"),
    F("t_chord", unit="ft", doc="reference chord"),
    F("cx0"), F("cx_a2", unit="1/rad^2"), F("cy_ab", unit="1/rad^2"), F("cz0"), F("cz_a", unit="1/rad"),
    F("cz_b", unit="1/rad"), F("cm0"), F("cm0_scale"), F("cm_a", unit="1/rad"), F("cm_av", unit="s/(ft rad)"),
    F("cm_b", unit="1/rad"), F("cm_b2", unit="1/rad^2"), F("cn_b", unit="1/rad"),
    F("mom_scale", doc="moment scale of sec 5.7.2"),
    F("yaw_arm", unit="ft", doc="N = ... + yaw_arm F_y"),
    F("cm_sign", doc="+1 cm_form original, -1 changed"),
    F("tail_k", doc="tail_angle_gain k: alpha_F = alpha + k s_B i_t"),
    F("cma_about", kind="flag", doc="a Cm_alpha failure acts about cma_ref (1) or scales the whole term (0)"),
    F("cma_ref", unit="rad", doc="the trim's cycle-mean alpha (set by Plant.reset)"),
])

#: the mass properties and the model switches of P (:func:`pack_params`)
P_BODY = Layout("P.body", [
    F("mb", unit="slug", doc="body mass"),
    F("mw", unit="slug", doc="one wing's mass"),
    F("mtot", unit="slug", doc="mb + 2 mw"),
    F("g", unit="ft/s^2", doc="W / m, the weight's acceleration of the inertial mass (0: gravity off)"),
    F("dgamma", unit="rad", doc="flap amplitude of the kinematics (0: flapping off)"),
    F("aero", kind="flag", doc="aerodynamics on"),
    F("rho_nz", kind="flag", doc="a wing cg off its hinge"),
    F("geom_gen", kind="flag", doc="general geometry (cg offsets or asymmetric hinges)"),
    F("arms", kind="flag", doc="load_application strips: every strip's force at its own position"),
    F("jb", 9, unit="slug ft^2", doc="body inertia about the body cg, row-major"),
    F("jw", 9, unit="slug ft^2", doc="wing inertia about the wing cg, wing axes, row-major"),
    F("r", 6, unit="ft", doc="hinge port (3), hinge starboard (3), from the body cg"),
    F("rhov", 6, unit="ft", doc="wing cg offset port (3), starboard (3), from the hinge, wing axes"),
])

#: the parameter vector's fixed slots: the three groups in this order
PARAMS = Layout("P", P_WING.fields + P_TAIL.fields + P_BODY.fields)
PARAMS.export(globals(), "I_")
I_ARR = N_I                                # noqa: F821 -- start of the per-section table (exported just above)

#: the per-section table of P: row k (constant A_k) holds n values from I_ARR + k n
SECTIONS = Layout("sections", [
    F("y", unit="ft", doc="section centre from the hinge, along the wing"),
    F("c", unit="ft", doc="chord"),
    F("c075", unit="ft", doc="0.75 c"),
    F("c05", unit="ft", doc="0.5 c"),
    F("c025", unit="ft", doc="0.25 c"),
    F("log10cnu", doc="log10(c / nu), nu in ft^2/s"),
    F("na_c", unit="slug/ft", doc="rho pi c^2 dy / 4: dNa = na_c vDot"),
    F("cs_c", unit="slug/ft^2", doc="crossflow drag coeff rho dy c / 2"),
    F("df_c", unit="slug/ft^2", doc="rho dy c / 2 (friction drag)"),
])
SECTIONS.export(globals(), "A_")
NARR = SECTIONS.size
_SECTION_ROW = {f.name: SECTIONS.offset(f.name) for f in SECTIONS.fields}

#: one wing's loads at one instant (``wing_loads``'s result)
WING_LOADS = Layout("wing_loads", [
    F("lift", unit="lbf", doc="cos(gamma) sum dL, + up"),
    F("side", unit="lbf", doc="sin(gamma) sum dL, inboard"),
    F("thrust", unit="lbf", doc="sum dT, + forward"),
    F("moment", unit="lbf ft", doc="this wing's pitching moment, + nose up"),
])

#: the output of evaluate / deriv (body FRD; moments about O, the body cg)
OUTPUT = Layout("O", [
    F("V", unit="ft/s", doc="airspeed"),
    F("alpha", unit="rad"),
    F("beta", unit="rad"),
    F("gamma", unit="rad", doc="flap angle"),
    F("gd", unit="rad/s", doc="flap rate"),
    F("gdd", unit="rad/s^2", doc="flap acceleration"),
    F("gb", 3, unit="ft/s^2", doc="gravity in body axes"),
    F("F_port", 3, unit="lbf"),
    F("M_port", 3, unit="lbf ft"),
    F("F_stbd", 3, unit="lbf"),
    F("M_stbd", 3, unit="lbf ft"),
    F("F_tail", 3, unit="lbf"),
    F("M_tail", 3, unit="lbf ft"),
    Block("wing", WING_LOADS, doc="one wing's loads"),
    F("wing_ok", kind="flag", doc="the wing was evaluated (aero on and V > 0)"),
    F("vdot", 3, unit="ft/s^2", doc="body acceleration"),
    F("wdot", 3, unit="rad/s^2", doc="body angular acceleration"),
    F("xdot", 14, doc="the state's derivative"),
])
OUTPUT.export(globals(), "O_")
N_OUT = OUTPUT.size

# The output evaluation at the end of a control step and the first RK4 stage of the next one evaluate the
# wing at the SAME state (the tail command, Cm_alpha and tail effectiveness act on the tail only), so the
# lane loop keeps the output evaluation's wing results and the next step takes them instead of evaluating
# the wing strips and the stall margins again: the same values, one wing evaluation less per step.
#: the wing cache of step_eval_cached: this fixed part, then n stall margins (rad) and n criterion flags
WING_CACHE = Layout("wc", [
    F("valid", kind="flag", doc="the entries belong to the state x and flap rate om"),
    F("x", 14, doc="the state they were evaluated at (compared bit for bit)"),
    F("om", unit="rad/s", doc="flap rate"),
    Block("wing", WING_LOADS),
    F("yl", unit="lbf ft", doc="sum y_i dL_i (strip_first_moments)"),
    F("yt", unit="lbf ft", doc="sum y_i dT_i"),
])
WING_CACHE.export(globals(), "WC_")
WC_MARG = WING_CACHE.size        # n stall margins (rad, stall_margin's), then n criterion flags (1.0 attached)

#: the rows of wing_cycle's output (both wings over one cycle); the names are WingMST.cycle's keys
CYCLE = Layout("C", [
    F("phase_rad", unit="rad"),
    F("lift_lbf", unit="lbf", doc="both wings"),
    F("thrust_lbf", unit="lbf", doc="both wings"),
    F("moment_lbf_ft", unit="lbf ft", doc="both wings"),
    F("flap_angle_rad", unit="rad"),
    F("attached_fraction", doc="attached sections / n"),
])
CYCLE.export(globals(), "C_")
N_CYCLE = CYCLE.size

_PI = math.pi


# ================================================================= packing (plain Python)
#: {group: ((field, offset in P, size), ...)}: the groups' slots by name, resolved once (packing runs per lane)
_GROUP_SLOTS = {g.name: tuple((s.path, PARAMS.offset(s.path), s.size) for s in g.slots())
                for g in (P_WING, P_TAIL, P_BODY)}


def _put(P: np.ndarray, group: Layout, values: dict) -> None:
    """Write one group of P's fixed slots by name: every field of the group, nothing else (a KeyError
    names what is missing or unknown); a flag from a bool, a field of size > 1 from a sequence."""
    slots = _GROUP_SLOTS[group.name]
    if len(values) != len(slots) or any(name not in values for name, _, _ in slots):
        names = {name for name, _, _ in slots}
        raise KeyError(f"layout {group.name}: missing {sorted(names - set(values))}, "
                       f"unknown {sorted(set(values) - names)}")
    for name, off, size in slots:
        if size == 1:
            P[off] = float(values[name])
        else:
            P[off:off + size] = np.asarray(values[name], dtype=float).reshape(size)


def section_rows(P, n: int) -> np.ndarray:
    """The per-section table of P as a (NARR, n) view: row ``A_k`` is field k over the sections."""
    return np.asarray(P)[I_ARR:I_ARR + NARR * n].reshape(NARR, n)


def pack_wing(wing, air, P=None) -> np.ndarray:
    """Fill the wing slots of P (:data:`P_WING`, :data:`SECTIONS`) from ``WingParams`` and ``AirParams``.

    The strip constants are the factors of Appendix A's section loads (e.g. dNc = rho pi dy U V c (...)).
    Returns P (a new vector of the right size if None).
    """
    n = wing.n_sections
    if P is None:
        P = np.zeros(I_ARR + NARR * n)
    dy = wing.dy_ft
    y = np.array(wing.ys_ft, dtype=float)
    c = np.array(wing.chords_ft, dtype=float)
    rho = air.density_slug_ft3
    AR = wing.aspect_ratio
    _put(P, P_WING, dict(
        n=n, rho=rho, dy=dy, c1=0.5 * AR / (2.32 + AR), c2=0.181 + 0.772 / AR, arf=AR / (2.0 + AR), ar=AR,
        alpha0=wing.alpha0_rad, wgamma=wing.flap_amplitude_rad, theta_a=wing.flap_axis_pitch_rad,
        theta_w=wing.chord_pitch_rad, b0=wing.dynamic_twist_deg_per_ft * (_PI / 180.0),
        stall=wing.stall_angle_rad, eta_s=wing.eta_s,
        k_dy_nc=rho * _PI * dy,                 # dNc = rho U V 2pi(..) c dy/2 = (rho pi dy) U V c (..)
        # sum(dMa) in closed form (ThetaDot, ThetaDotDot are const * y), sum(dMac)
        sum_c3y=float(np.sum(c ** 3 * y)), sum_c4y=float(np.sum(c ** 4 * y)), sum_c=float(np.sum(c)),
        mac_k=wing.cmac * rho * wing.surface_area_ft2 / 2.0,
        mom_factor=wing.moment_wings / 2.0,     # per-wing share of moment_wings x dM_t
        use_q=bool(wing.pitch_rate_in_aero)))
    rows = dict(y=y, c=c, c075=0.75 * c, c05=0.5 * c, c025=0.25 * c,
                log10cnu=np.log10(c / air.kinematic_viscosity_ft2_s),
                na_c=rho * _PI * dy / 4.0 * c * c,                     # dNa = rho pi c^2 vDot dy / 4
                cs_c=wing.crossflow_drag_coeff * rho * dy / 2.0 * c,
                df_c=rho * dy / 2.0 * c)
    if set(rows) != set(SECTIONS.names):
        raise KeyError(f"layout sections: packed {sorted(rows)}, layout has {sorted(SECTIONS.names)}")
    tab = section_rows(P, n)
    for name, arr in rows.items():
        tab[_SECTION_ROW[name]] = arr
    return P


def pack_tail(tp, P=None) -> np.ndarray:
    """Fill the tail slots of P (:data:`P_TAIL`) from ``TailParams``; returns P (a new vector of size
    I_ARR if None).  ``cma_ref`` starts at 0 (``FlightDynamics.set_cm_alpha_reference`` sets it)."""
    if P is None:
        P = np.zeros(I_ARR)
    _put(P, P_TAIL, dict(
        t_dens=tp.density_slug_ft3, t_area=tp.ref_area_ft2, t_chord=tp.ref_chord_ft,
        cx0=tp.cx0, cx_a2=tp.cx_alpha2, cy_ab=tp.cy_alpha_beta, cz0=tp.cz0, cz_a=tp.cz_alpha, cz_b=tp.cz_beta,
        cm0=tp.cm0, cm0_scale=tp.cm0_scale, cm_a=tp.cm_alpha, cm_av=tp.cm_alpha_v_per_fts, cm_b=tp.cm_beta,
        cm_b2=tp.cm_beta2, cn_b=tp.cn_beta, mom_scale=tp.moment_scale, yaw_arm=tp.yaw_arm_ft,
        cm_sign=1.0 if tp.cm_form == "original" else -1.0, tail_k=tp.tail_angle_gain,
        cma_about=tp.cm_alpha_error == "about_trim", cma_ref=0.0))
    return P


def pack_params(ac, *, aero: bool = True, gravity: bool = True, flapping: bool = True) -> np.ndarray:
    """The whole parameter vector P of an ``Aircraft``; ``aero``, ``gravity``, ``flapping`` switch parts off."""
    P = pack_wing(ac.wing, ac.air)
    pack_tail(ac.tail, P)
    m = ac.mass
    rho = (m.wing_cg_port_ft, m.wing_cg_stbd_ft)
    r = (m.hinge_port_ft, m.hinge_stbd_ft)
    rho_nz = tuple(rho[0]) != (0.0, 0.0, 0.0) or tuple(rho[1]) != (0.0, 0.0, 0.0)
    _put(P, P_BODY, dict(
        mb=m.body_slug, mw=m.wing_slug, mtot=m.body_slug + 2.0 * m.wing_slug,
        g=ac.weight_accel_fts2 if gravity else 0.0,
        dgamma=ac.wing.flap_amplitude_rad if flapping else 0.0,
        aero=bool(aero), rho_nz=rho_nz,
        geom_gen=rho_nz or r[0][0] != -r[1][0] or r[0][1] != -r[1][1] or r[0][2] != -r[1][2],
        arms=ac.wing.load_application == "strips",      # strip forces at their own positions
        jb=m.body_inertia_slug_ft2, jw=m.wing_inertia_slug_ft2, r=r, rhov=rho))
    return P
