"""The plant's derivative, its integration and its outputs: kernels (docs/model.md sec 4-5, 7).

``deriv`` / ``deriv_c``: the 14-state derivative and the loads (the wing of :mod:`.wing`, the tail of
:mod:`.tail`, the three bodies of :mod:`.multibody`); ``integrate`` / ``integrate_c``: RK4 with the
stall-switch location; ``evaluate`` / ``evaluate_c``: the outputs at a state; ``step_eval`` /
``step_eval_cached``: ONE control step in one call, with the wing cache ``wc`` (``WC_*``) carrying the
output evaluation's wing results to the next step's first stage.  The arrays are the layouts of
:mod:`.layout` (P: ``I_*``, the outputs: ``O_*``, the cache: ``WC_*``).  The Python API is
``orni_sim.model.dynamics.FlightDynamics``.

State x (14): pos_ned_ft[3], quat_ned_frd[4] (w,x,y,z), vel_body_fts[3], omega_body_radps[3],
flap_phase_rad.  params: (it_rad, tail_roll_rad, cm_alpha_scale, tail_effectiveness, flap_omega_radps).

Units: thesis US customary (ft, slug, lbf, s, rad); body FRD at the body cg, world NED.
"""
from __future__ import annotations

import math

import numpy as np

from orni_sim.base.kernelkit import KernelSet
from orni_sim.model.kernels import layout
from orni_sim.model.kernels import multibody as _mb
from orni_sim.model.kernels import tail as _t
from orni_sim.model.kernels import wing as _w
from orni_sim.model.kernels.layout import (I_AERO, I_ARMS, I_DGAMMA, I_G, I_MTOT, I_N, I_R, I_RHO_NZ, I_WGAMMA,
                                           N_OUT, O_ALPHA, O_BETA, O_F_PORT, O_F_STBD, O_F_TAIL, O_GAMMA, O_GB, O_GD,
                                           O_GDD, O_M_PORT, O_M_STBD, O_M_TAIL, O_V, O_VDOT, O_WDOT, O_WING_LIFT,
                                           O_WING_MOMENT, O_WING_OK, O_WING_SIDE, O_WING_THRUST, O_XDOT, WC_MARG,
                                           WC_OM, WC_VALID, WC_WING_LIFT, WC_WING_MOMENT, WC_WING_SIDE,
                                           WC_WING_THRUST, WC_X, WC_YL, WC_YT)

kernel = KernelSet(__name__, __file__, depends_on=(layout, _w, _t, _mb))


@kernel
def wing_cache_size(n):
    """Length of the ``wc`` array for n sections (an integer)."""
    return WC_MARG + 2 * n


# ================================================================= derivative (loads + accelerations)
@kernel
def deriv(P, x, params, mask, use_mask, dL, dT, xd, lo):
    """Plant derivative: xdot (14) into ``xd``; the loads (output layout ``O_*``) into ``lo`` (>= N_OUT).

    ``use_mask`` (float flag): hold ``mask`` as the attached/separated state (see wing_loads).
    """
    deriv_c(P, x, params, mask, use_mask, dL, dT, xd, lo, dL[0:0], 0.0)


@kernel
def deriv_c(P, x, params, mask, use_mask, dL, dT, xd, lo, wc, wmode):
    """:func:`deriv` with the wing cache ``wc`` (layout ``WC_*``); ``wmode`` (float flag): 0 leave it,
    1 fill it (the wing results, the stall margins and the criterion's flags at x; ``use_mask`` 0),
    2 take the wing results from it (the caller checked that they belong to x, omega and ``mask``).
    """
    it = params[0]
    troll = params[1]
    sA = params[2]
    sB = params[3]
    om = params[4]
    u = x[7]
    v = x[8]
    w = x[9]
    V = math.sqrt(u * u + v * v + w * w)
    alpha = math.atan2(w, u)
    beta = math.asin(max(-1.0, min(1.0, v / V))) if V > 0 else 0.0
    phase = x[13]
    # the phase's and the flap angle's sin and cos once, for the kinematics, the wing, the strip arms
    # and the 3-body system
    cph = math.cos(phase)
    sph = math.sin(phase)
    G = P[I_DGAMMA]
    gamma, gd, gdd = _w.flap_kinematics(G, cph, sph, om)
    cgm = math.cos(gamma)
    sgm = math.sin(gamma)
    same_gam = 1.0 if P[I_WGAMMA] == G else 0.0       # the wing's flap angle is gamma: it takes (cgm, sgm)
    qw = x[3]
    qx = x[4]
    qy = x[5]
    qz = x[6]
    gb0, gb1, gb2 = _mb.gravity_body(qw, qx, qy, qz, P[I_G])
    J = np.empty((3, 3))
    rho_nz = P[I_RHO_NZ] != 0.0
    sp0 = P[I_R]; sp1 = P[I_R + 1]; sp2 = P[I_R + 2]
    ss0 = P[I_R + 3]; ss1 = P[I_R + 4]; ss2 = P[I_R + 5]
    arms = P[I_ARMS] != 0.0
    if rho_nz and not arms:
        # load_application "hinge": each wing's resultant at its cg
        for iw in range(2):
            t0, t1, t2, _a, _b, _c, _d, _e, _f = _mb.wing_geom(P, iw, cgm, sgm, 0.0, 0.0, J)
            if iw == 0:
                sp0 = t0; sp1 = t1; sp2 = t2
            else:
                ss0 = t0; ss1 = t1; ss2 = t2
    wing_ok = P[I_AERO] != 0.0 and V > 0.0
    yL = 0.0
    yT = 0.0
    ca = 1.0
    sa = 0.0
    if wing_ok:
        if wmode == 2.0:
            lift = wc[WC_WING_LIFT]; side = wc[WC_WING_SIDE]; thrust = wc[WC_WING_THRUST]; mom = wc[WC_WING_MOMENT]
            yL = wc[WC_YL]; yT = wc[WC_YT]
        else:
            n = int(P[I_N])
            fill = wmode == 1.0
            marg = wc[WC_MARG:WC_MARG + n] if fill else dL[0:0]
            lift, side, thrust, mom = _w.wing_loads(P, V, alpha, cph, sph, om, x[11], mask, use_mask, dL, dT, marg,
                                                    cgm, sgm, same_gam)
            if arms:
                yL, yT = _w.strip_first_moments(P, dL, dT)
            if fill:
                for i in range(n):
                    wc[WC_MARG + n + i] = 1.0 if mask[i] else 0.0
                wc[WC_WING_LIFT] = lift; wc[WC_WING_SIDE] = side; wc[WC_WING_THRUST] = thrust
                wc[WC_WING_MOMENT] = mom; wc[WC_YL] = yL; wc[WC_YT] = yT
                for i in range(14):
                    wc[WC_X + i] = x[i]
                wc[WC_OM] = om
                wc[WC_VALID] = 1.0
        ca = math.cos(alpha)
        sa = math.sin(alpha)
        Fp0, Fp1, Fp2 = _w.wing_body_force(lift, side, thrust, ca, sa, 1.0)
        Fs0, Fs1, Fs2 = Fp0, -Fp1, Fp2
        Ft0, Ft1, Ft2, Mt1, Mt2 = _t.tail_loads(P, u, v, w, alpha, beta, it, troll, sA, sB)
        Mt0 = 0.0
    else:
        if wmode == 1.0:
            wc[WC_VALID] = 0.0
        lift = 0.0; side = 0.0; thrust = 0.0; mom = 0.0
        Fp0 = 0.0; Fp1 = 0.0; Fp2 = 0.0
        Fs0 = 0.0; Fs1 = 0.0; Fs2 = 0.0
        Ft0 = 0.0; Ft1 = 0.0; Ft2 = 0.0
        Mt0 = 0.0; Mt1 = 0.0; Mt2 = 0.0
    Mp0, Mp1, Mp2 = _mb.cross(sp0, sp1, sp2, Fp0, Fp1, Fp2)
    Mp1 = Mp1 + mom
    Ms0, Ms1, Ms2 = _mb.cross(ss0, ss1, ss2, Fs0, Fs1, Fs2)
    Ms1 = Ms1 + mom
    if arms and wing_ok:
        # load_application "strips": every strip's force at its own position; port sy = -1, starboard +1
        a0, a1, a2 = _w.strip_arm_moment(yL, yT, cgm, sgm, ca, sa, -1.0)
        Mp0 = Mp0 + a0
        Mp1 = Mp1 + a1
        Mp2 = Mp2 + a2
        a0, a1, a2 = _w.strip_arm_moment(yL, yT, cgm, sgm, ca, sa, 1.0)
        Ms0 = Ms0 + a0
        Ms1 = Ms1 + a1
        Ms2 = Ms2 + a2
    M = P[I_MTOT]
    F0 = Fp0 + Fs0 + Ft0 + M * gb0
    F1 = Fp1 + Fs1 + Ft1 + M * gb1
    F2 = Fp2 + Fs2 + Ft2 + M * gb2
    Mo0, Mo1, Mo2 = _mb.add_gravity_moment(P, cgm, sgm, gd, gdd, gb0, gb1, gb2, J,
                                           Mp0 + Ms0 + Mt0, Mp1 + Ms1 + Mt1, Mp2 + Ms2 + Mt2)
    vd0, vd1, vd2, wd0, wd1, wd2 = _mb.accelerations(P, u, v, w, x[10], x[11], x[12], cgm, sgm, gd, gdd,
                                                     F0, F1, F2, Mo0, Mo1, Mo2)
    p = x[10]
    q = x[11]
    r = x[12]
    R00 = 1 - 2 * (qy * qy + qz * qz); R01 = 2 * (qx * qy - qw * qz); R02 = 2 * (qx * qz + qw * qy)
    R10 = 2 * (qx * qy + qw * qz); R11 = 1 - 2 * (qx * qx + qz * qz); R12 = 2 * (qy * qz - qw * qx)
    R20 = 2 * (qx * qz - qw * qy); R21 = 2 * (qy * qz + qw * qx); R22 = 1 - 2 * (qx * qx + qy * qy)
    xd[0] = R00 * u + R01 * v + R02 * w
    xd[1] = R10 * u + R11 * v + R12 * w
    xd[2] = R20 * u + R21 * v + R22 * w
    xd[3] = -0.5 * (qx * p + qy * q + qz * r)
    xd[4] = 0.5 * (qw * p + qy * r - qz * q)
    xd[5] = 0.5 * (qw * q + qz * p - qx * r)
    xd[6] = 0.5 * (qw * r + qx * q - qy * p)
    xd[7] = vd0
    xd[8] = vd1
    xd[9] = vd2
    xd[10] = wd0
    xd[11] = wd1
    xd[12] = wd2
    xd[13] = om
    lo[O_V] = V
    lo[O_ALPHA] = alpha
    lo[O_BETA] = beta
    lo[O_GAMMA] = gamma
    lo[O_GD] = gd
    lo[O_GDD] = gdd
    lo[O_GB] = gb0; lo[O_GB + 1] = gb1; lo[O_GB + 2] = gb2
    lo[O_F_PORT] = Fp0; lo[O_F_PORT + 1] = Fp1; lo[O_F_PORT + 2] = Fp2
    lo[O_M_PORT] = Mp0; lo[O_M_PORT + 1] = Mp1; lo[O_M_PORT + 2] = Mp2
    lo[O_F_STBD] = Fs0; lo[O_F_STBD + 1] = Fs1; lo[O_F_STBD + 2] = Fs2
    lo[O_M_STBD] = Ms0; lo[O_M_STBD + 1] = Ms1; lo[O_M_STBD + 2] = Ms2
    lo[O_F_TAIL] = Ft0; lo[O_F_TAIL + 1] = Ft1; lo[O_F_TAIL + 2] = Ft2
    lo[O_M_TAIL] = Mt0; lo[O_M_TAIL + 1] = Mt1; lo[O_M_TAIL + 2] = Mt2
    lo[O_WING_LIFT] = lift; lo[O_WING_SIDE] = side; lo[O_WING_THRUST] = thrust; lo[O_WING_MOMENT] = mom
    lo[O_WING_OK] = 1.0 if wing_ok else 0.0
    lo[O_VDOT] = vd0; lo[O_VDOT + 1] = vd1; lo[O_VDOT + 2] = vd2
    lo[O_WDOT] = wd0; lo[O_WDOT + 1] = wd1; lo[O_WDOT + 2] = wd2
    for k in range(14):
        lo[O_XDOT + k] = xd[k]


# ================================================================= integration (docs/model.md section 5)
@kernel
def _rk4(P, xs, h, params, mask, use_mask, k1, wk, lo, out):
    """One RK4 step of size h (s) from xs into ``out`` (quaternion renormalised), k1 = f(xs) given.

    Stages 2-4 go through ONE call site of ``deriv`` (keeps the compiled code, and the JIT time, small).
    """
    dL = wk[0]
    dT = wk[1]
    xt = wk[7, :14]
    h2 = 0.5 * h
    prev = k1
    for st in range(1, 4):
        fac = h if st == 3 else h2
        for i in range(14):
            xt[i] = xs[i] + fac * prev[i]
        kst = wk[3 + st, :14]
        deriv(P, xt, params, mask, use_mask, dL, dT, kst, lo)
        prev = kst
    k2 = wk[4, :14]
    k3 = wk[5, :14]
    k4 = wk[6, :14]
    h6 = h / 6.0
    for i in range(14):
        out[i] = xs[i] + h6 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
    qn = math.sqrt(out[3] * out[3] + out[4] * out[4] + out[5] * out[5] + out[6] * out[6])
    out[3] /= qn
    out[4] /= qn
    out[5] /= qn
    out[6] /= qn


@kernel
def _margin_at_one(P, xs, k1, tau, sec):
    """Stall margin of section ``sec`` at the Euler-predicted state xs + tau k1 (tau in s)."""
    u = xs[7] + tau * k1[7]
    v = xs[8] + tau * k1[8]
    w = xs[9] + tau * k1[9]
    V = math.sqrt(u * u + v * v + w * w)
    return _w.stall_margin_one(P, sec, V, math.atan2(w, u), xs[13] + tau * k1[13], k1[13], xs[11] + tau * k1[11])


@kernel
def integrate(P, x, dt, nsteps, params, locate_stall):
    """:func:`integrate_c` without a wing cache."""
    return integrate_c(P, x, dt, nsteps, params, locate_stall, np.zeros(1))


@kernel
def _cache_holds(wc, xs, om):
    """True if the wing cache ``wc`` belongs to state xs (bit for bit) and flap rate om."""
    if wc.shape[0] < WC_MARG or wc[WC_VALID] != 1.0 or wc[WC_OM] != om:
        return False
    for i in range(14):
        if wc[WC_X + i] != xs[i]:
            return False
    return True


@kernel
def integrate_c(P, x, dt, nsteps, params, locate_stall, wc):
    """nsteps RK4 steps of size dt (s) with params held, splitting at stall-switch instants; returns the new x.

    docs/model.md section 5: per (sub-)step the stall margins at the start and at the Euler-predicted end;
    the earliest sign change by regula falsi (3 iterations); an RK4 sub-step with the start mask held to
    just past it (+1e-9 of the remaining step); at most 64 splits per physics step.  Without stall location
    (``locate_stall`` false, aero off, no flapping, V = 0) plain RK4 with the criterion inside every stage.
    ``wc``: the wing cache (``WC_*``; :func:`step_eval_cached`): if it holds the wing at x, the first
    stage takes the wing loads and the stall margins from it (when its criterion flags are the margins'
    mask) instead of evaluating them again: the same values.
    """
    n = int(P[I_N])
    m = n if n > 14 else 14
    wk = np.empty((8, m))
    m0 = wk[2, :n]
    m1 = wk[3, :n]
    mask = np.empty(n, dtype=np.bool_)
    lo = np.empty(N_OUT)
    k1 = np.empty(14)
    xs = np.empty(14)
    xn = np.empty(14)
    for i in range(14):
        xs[i] = x[i]
    om = params[4]
    do_locate = P[I_AERO] != 0.0 and locate_stall and om != 0.0
    for _j in range(nsteps):
        rem = dt
        guard = 0
        while rem > 0.0:
            plain = not do_locate
            V = 0.0
            if not plain:
                u = xs[7]
                v = xs[8]
                w = xs[9]
                V = math.sqrt(u * u + v * v + w * w)
                plain = V <= 0.0
            h = rem
            cached = _cache_holds(wc, xs, om)
            if plain:
                # no stall location: the Appendix A criterion inside every stage
                if cached:
                    for i in range(n):
                        mask[i] = wc[WC_MARG + n + i] != 0.0
                deriv_c(P, xs, params, mask, 0.0, wk[0], wk[1], k1, lo, wc, 2.0 if cached else 0.0)
            else:
                if cached:
                    for i in range(n):
                        m0[i] = wc[WC_MARG + i]
                else:
                    al = math.atan2(xs[9], xs[7])
                    _w.stall_margin(P, V, al, xs[13], om, xs[11], m0)
                for i in range(n):
                    mask[i] = m0[i] <= 0.0
                    if cached and mask[i] != (wc[WC_MARG + n + i] != 0.0):
                        cached = False         # (non-finite margins only) evaluate the wing as usual
                deriv_c(P, xs, params, mask, 1.0, wk[0], wk[1], k1, lo, wc, 2.0 if cached else 0.0)
                # margins at the Euler-predicted end of the remaining step
                ue = xs[7] + rem * k1[7]
                ve = xs[8] + rem * k1[8]
                we = xs[9] + rem * k1[9]
                Ve = math.sqrt(ue * ue + ve * ve + we * we)
                ale = math.atan2(we, ue)
                phe = xs[13] + rem * k1[13]
                qe = xs[11] + rem * k1[11]
                _w.stall_margin(P, Ve, ale, phe, k1[13], qe, m1)
                any_flip = False
                tmin = 0.0
                sec = np.int64(0)      # (np.int64: not a literal, one specialisation of the callees)
                for i in range(n):
                    if (m1[i] <= 0.0) != mask[i]:
                        tau = m0[i] / (m0[i] - m1[i])
                        if not any_flip or tau < tmin:
                            tmin = tau
                            sec = i
                        any_flip = True
                if any_flip and guard < 64:
                    guard += 1
                    ta = 0.0
                    fa = m0[sec]
                    tb = 1.0
                    fb = m1[sec]
                    t = tmin
                    for _it in range(3):
                        ft = _margin_at_one(P, xs, k1, rem * t, sec)
                        if (ft <= 0.0) == (fa <= 0.0):
                            ta = t
                            fa = ft
                        else:
                            tb = t
                            fb = ft
                        t = ta - fa * (tb - ta) / (fb - fa) if fb != fa else 0.5 * (ta + tb)
                    t = min(t + 1e-9, 1.0)
                    h = rem * t
            _rk4(P, xs, h, params, mask, 0.0 if plain else 1.0, k1, wk, lo, xn)
            for i in range(14):
                xs[i] = xn[i]
            if plain:
                break
            rem = rem - h if h < rem else 0.0
    return xs


@kernel
def evaluate(P, x, params, out):
    """Loads, accelerations and xdot at state x (criterion mask) into out (layout ``O_*``, N_OUT values)."""
    evaluate_c(P, x, params, out, np.empty(0), 0.0)


@kernel
def evaluate_c(P, x, params, out, wc, wmode):
    """:func:`evaluate`; ``wmode`` 1.0: also fill the wing cache ``wc`` (``WC_*``) at x."""
    n = int(P[I_N])
    dL = np.empty(n)
    dT = np.empty(n)
    mask = np.empty(n, dtype=np.bool_)
    xd = np.empty(14)
    deriv_c(P, x, params, mask, 0.0, dL, dT, xd, out, wc, wmode)


@kernel
def step_eval(P, x, dt, nsteps, params, locate_stall, out):
    """ONE control step: integrate nsteps physics steps, then evaluate the outputs at the new state.

    Returns the new state; ``out`` receives the loads at it (layout ``O_*``).
    """
    xs = integrate(P, x, dt, nsteps, params, locate_stall)
    evaluate(P, xs, params, out)
    return xs


@kernel
def step_eval_cached(P, x, dt, nsteps, params, locate_stall, out, wc):
    """:func:`step_eval` for a caller that steps one trajectory: ``wc`` (``wing_cache_size(n)`` values,
    WC_VALID 0 at the start) carries the output evaluation's wing results to the next step's first stage
    (module note at ``WC_VALID``).  The same bits as :func:`step_eval`, one wing evaluation less per step."""
    xs = integrate_c(P, x, dt, nsteps, params, locate_stall, wc)
    evaluate_c(P, xs, params, out, wc, 1.0)
    return xs


#: the plain-Python form of these kernels (the same code objects), calling the plain wing, tail and multibody
plain = kernel.plain_module({"_w": _w.plain, "_t": _t.plain, "_mb": _mb.plain})
