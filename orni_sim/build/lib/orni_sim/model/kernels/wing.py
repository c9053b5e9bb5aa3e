"""The wing of Appendix A (DeLaurier's modified strip theory, thesis ch. 2): kernels (docs/model.md sec 1).

The strip-independent factors of one instant, each section's flow and stall criterion, ONE wing's loads
(attached, separated and held-mask branches, with the stall margins if asked), the stall margins alone,
the strip first moments and the moment of the strips at their own positions (``load_application:
strips``), a wing's body-axis force, both wings over a cycle, the flap kinematics, and numpy's pairwise
summation order.  The parameter vector is :data:`~orni_sim.model.kernels.layout.PARAMS` (``I_*``, the
section table ``A_*``).  The Python API is ``orni_sim.model.wing_mst.WingMST``.

sin / cos: the kernels take the flap phase, the flap angle and alpha_b as (cos, sin) pairs where the
derivative shares them (``flap_kinematics``, ``wing_loads``, ``strip_arm_moment``, ``wing_body_force``;
docs/model.md sec 7), the angle itself elsewhere.

Units: ft, slug, lbf, s, rad.
"""
from __future__ import annotations

import math

import numpy as np

from orni_sim.base.kernelkit import KernelSet
from orni_sim.model.kernels import layout
from orni_sim.model.kernels.layout import (A_C, A_C05, A_C025, A_C075, A_CS_C, A_DF_C, A_LOG10CNU, A_NA_C, A_Y,
                                           C_ATTACHED_FRACTION, C_FLAP_ANGLE_RAD, C_LIFT_LBF, C_MOMENT_LBF_FT,
                                           C_PHASE_RAD, C_THRUST_LBF, I_ALPHA0, I_AR, I_ARF, I_ARR, I_B0, I_C1,
                                           I_C2, I_DY, I_ETA_S, I_K_DY_NC, I_MAC_K, I_MOM_FACTOR, I_N, I_RHO,
                                           I_STALL, I_SUM_C, I_SUM_C3Y, I_SUM_C4Y, I_THETA_A, I_THETA_W, I_USE_Q,
                                           I_WGAMMA)

kernel = KernelSet(__name__, __file__, depends_on=(layout,))

_PI = math.pi


@kernel
def _pw_block(a, start, n):
    """numpy's pairwise_sum of a[start:start+n] for n <= 128 (8 accumulators, then the tail)."""
    if n < 8:
        res = 0.0
        for i in range(n):
            res += a[start + i]
        return res
    r0 = a[start]; r1 = a[start + 1]; r2 = a[start + 2]; r3 = a[start + 3]
    r4 = a[start + 4]; r5 = a[start + 5]; r6 = a[start + 6]; r7 = a[start + 7]
    i = 8
    while i < n - (n % 8):
        j = start + i
        r0 += a[j]; r1 += a[j + 1]; r2 += a[j + 2]; r3 += a[j + 3]
        r4 += a[j + 4]; r5 += a[j + 5]; r6 += a[j + 6]; r7 += a[j + 7]
        i += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < n:
        res += a[start + i]
        i += 1
    return res


@kernel
def pairwise_sum(a, n):
    """Sum of a[:n] in exactly numpy's order (``np.add.reduce`` pairwise summation; n <= 256 exact)."""
    zero = np.int64(0)            # not a literal: one compiled specialisation of _pw_block
    if n <= 128:
        return _pw_block(a, zero, n)
    n2 = n // 2
    n2 -= n2 % 8
    return _pw_block(a, zero, n2) + _pw_block(a, n2, n - n2)


@kernel
def _wing_instant(P, U, alpha_b, cph, sph, omega):
    """The strip-independent factors of Appendix A at one instant (shared by the loads and the stall margin).

    Returns (a_h, a_hdd, a_dt, a_td, a_tdd, tbq, theta_bar, k_s, g_s, downwash, arfi, crit_s):
    hDot = a_h y, hDotDot = a_hdd y, dTheta = a_dt y, ThetaDot = a_td y, ThetaDotDot = a_tdd y,
    q' = dTheta + tbq, k = k_s c, c G'/(2 U k) = g_s c / z, alpha' = arfi (F' aU + ...) - downwash,
    criterion = alpha' + theta_bar - crit_s c ThetaDot; ``cph``, ``sph``: cos, sin of the flap phase (the
    derivative shares them with the flap kinematics: the same values, computed once).
    """
    G = P[I_WGAMMA]
    b0 = P[I_B0]
    w2 = omega * omega
    theta_a = P[I_THETA_A]
    theta_bar = theta_a + P[I_THETA_W] + alpha_b
    a_h = omega * G * sph
    a_hdd = w2 * G * cph
    a_dt = -b0 * sph
    a_td = -omega * b0 * cph
    a_tdd = w2 * b0 * sph
    tbq = theta_bar - theta_a
    invU = 1.0 / U
    C1 = P[I_C1]
    C2 = P[I_C2]
    k_s = 0.5 * omega * invU
    g_s = -C1 * C2 * 0.5 * invU
    downwash = 2.0 * (P[I_ALPHA0] + theta_bar) / (2.0 + P[I_AR])
    arfi = P[I_ARF] * invU
    crit_s = 0.75 * invU
    return a_h, a_hdd, a_dt, a_td, a_tdd, tbq, theta_bar, k_s, g_s, downwash, arfi, crit_s


@kernel
def _strip_flow(P, i, U, q_radps, inst):
    """Section i: plunge/pitch motion, relative angle of attack alpha' + theta_bar and the stall criterion.

    ``inst`` is :func:`_wing_instant`'s tuple.  Returns (crit, apt, TDP, dTheta, ThetaDD, hcq, hsq, adU):
    crit = the Appendix A criterion (rad; attached iff crit <= stall angle), apt = alpha' + theta_bar,
    TDP = ThetaDot (+ q with ``pitch_rate_in_aero``), hcq / hsq = hDot cos q' / hDot sin q',
    adU = U alphaDot.
    """
    a_h, a_hdd, a_dt, a_td, a_tdd, tbq, theta_bar, k_s, g_s, downwash, arfi, crit_s = inst
    n = int(P[I_N])
    o = I_ARR
    y = P[o + A_Y * n + i]
    c = P[o + A_C * n + i]
    c075 = P[o + A_C075 * n + i]
    hDot = a_h * y
    hDD = a_hdd * y
    dTheta = a_dt * y
    ThetaDot = a_td * y
    ThetaDD = a_tdd * y
    TDP = ThetaDot + q_radps if P[I_USE_Q] != 0.0 else ThetaDot
    qa = dTheta + tbq
    cq = math.cos(qa)
    sq = math.sin(qa)
    hcq = hDot * cq
    hsq = hDot * sq
    aU = hcq + c075 * TDP + U * dTheta
    adU = hDD * cq - hsq * TDP + c075 * ThetaDD + U * ThetaDot
    C1 = P[I_C1]
    C2 = P[I_C2]
    k = k_s * c
    z = k * k + C2 * C2
    Fk = 1.0 - C1 * (k * k) / z
    gterm = g_s * c / z
    ap = arfi * (Fk * aU + gterm * adU) - downwash
    apt = ap + theta_bar
    crit = apt - crit_s * c * TDP
    return crit, apt, TDP, dTheta, ThetaDD, hcq, hsq, adU


@kernel
def wing_loads(P, U, alpha_b, cph, sph, omega, q_radps, mask, use_mask, dL, dT, marg, cgam, sgam, have_gam):
    """ONE wing at one instant -> (lift_lbf, side_lbf, thrust_lbf, moment_lbf_ft).

    lift = cos(gamma) sum dL (vertical part, + up), side = sin(gamma) sum dL (inboard dihedral component),
    thrust = sum dT (+ forward), moment = this wing's share of moment_wings x Appendix A dM_t (+ nose up).
    ``use_mask`` (float flag, != 0: yes; floats are never numba literals, so one specialisation): take
    attached/separated from ``mask`` (bool[n]) instead of the Appendix A criterion; without it the
    criterion's flags are written INTO ``mask``.
    ``dL``, ``dT``: work arrays (n) that receive the section lift/thrust (lbf).  ``marg``: empty, or n
    values that receive the stall margins (rad; :func:`stall_margin`'s values, the same operations).
    ``cph``, ``sph``: cos, sin of the flap phase; ``have_gam`` (float flag) != 0: ``cgam``, ``sgam`` are cos,
    sin of this wing's flap angle P[I_WGAMMA] cph (the derivative has them for the 3-body system), else the
    wing computes them.
    """
    n = int(P[I_N])
    o = I_ARR
    want_marg = marg.shape[0] > 0
    inst = _wing_instant(P, U, alpha_b, cph, sph, omega)
    a_td = inst[3]
    a_tdd = inst[4]
    theta_bar = inst[6]
    alpha0 = P[I_ALPHA0]
    invU = 1.0 / U
    les_s = 0.25 * invU
    stall = P[I_STALL]
    kdync = P[I_K_DY_NC]
    kts = P[I_RHO] * _PI * P[I_DY]
    eta_s = P[I_ETA_S]
    lU = math.log10(U)
    for i in range(n):
        crit, apt, TDP, dTheta, ThetaDD, hcq, hsq, adU = _strip_flow(P, i, U, q_radps, inst)
        if want_marg:
            marg[i] = crit - P[I_STALL]
        c = P[o + A_C * n + i]
        c05 = P[o + A_C05 * n + i]
        c025 = P[o + A_C025 * n + i]
        Theta = dTheta + theta_bar
        cT = math.cos(Theta)
        sT = math.sin(Theta)
        Vat = U * cT - hsq
        vn = U * apt - c05 * TDP
        V = math.sqrt(Vat * Vat + vn * vn)
        Van = hcq + c05 * TDP + U * sT
        vDot = adU - c025 * ThetaDD
        if use_mask != 0.0:
            att = mask[i]
        else:
            att = crit <= stall
            mask[i] = att
        UVc = (U * V) * c
        dNa = P[o + A_NA_C * n + i] * vDot
        if att:
            dNc = kdync * UVc * (apt + alpha0)
            lesx = apt - les_s * c * TDP
            dTsc = kts * UVc * (eta_s * lesx * lesx + alpha0 * apt)
            lre = lU + P[o + A_LOG10CNU * n + i]
            cdf = 0.89 / lre ** 2.58
            dDf = P[o + A_DF_C * n + i] * cdf * (Vat * Vat)
            dN = dNc + dNa
            dFx = dTsc - dDf
        else:
            Va = math.sqrt(Vat * Vat + Van * Van)
            dN = P[o + A_CS_C * n + i] * Va * Van + 0.5 * dNa
            dFx = 0.0
        dL[i] = dN * cT + dFx * sT
        dT[i] = dFx * cT - dN * sT
    if have_gam == 0.0:
        gam = P[I_WGAMMA] * cph
        cgam = math.cos(gam)
        sgam = math.sin(gam)
    sL = pairwise_sum(dL, n)
    lift = cgam * sL
    side = sgam * sL
    thrust = pairwise_sum(dT, n)
    # sum(dMa) + sum(dMac) (Appendix A dM_t) in closed form over the sections (ThetaDot, ThetaDotDot ~ y)
    rho = P[I_RHO]
    dMa = -rho * _PI * P[I_DY] * ((U / 16.0) * a_td * P[I_SUM_C3Y] + (1.0 / 128.0) * a_tdd * P[I_SUM_C4Y])
    dMac = P[I_MAC_K] * U * U * P[I_SUM_C]
    moment = P[I_MOM_FACTOR] * (dMa + dMac)
    return lift, side, thrust, moment


@kernel
def stall_margin_one(P, i, U, alpha_b, phase, omega, q_radps):
    """Appendix A criterion minus the stall angle (rad) of section i (> 0: separated)."""
    inst = _wing_instant(P, U, alpha_b, math.cos(phase), math.sin(phase), omega)
    return _strip_flow(P, i, U, q_radps, inst)[0] - P[I_STALL]


@kernel
def stall_margin(P, U, alpha_b, phase, omega, q_radps, out):
    """All sections' stall margins (rad) into out[n]."""
    n = int(P[I_N])
    inst = _wing_instant(P, U, alpha_b, math.cos(phase), math.sin(phase), omega)
    for i in range(n):
        out[i] = _strip_flow(P, i, U, q_radps, inst)[0] - P[I_STALL]


@kernel
def strip_first_moments(P, dL, dT):
    """(sum y_i dL_i, sum y_i dT_i) (lbf ft) of wing_loads' section loads; OVERWRITES dL, dT with y_i dL_i, y_i dT_i."""
    n = int(P[I_N])
    for i in range(n):
        yi = P[I_ARR + A_Y * n + i]
        dL[i] = yi * dL[i]
        dT[i] = yi * dT[i]
    return pairwise_sum(dL, n), pairwise_sum(dT, n)


@kernel
def strip_arm_moment(yL, yT, cg, sg, ca, sa, sy):
    """Moment (lbf ft, body FRD, about the hinge) of one wing's strip forces at their own positions.

    ``cg``, ``sg``: cos, sin of the flap angle gamma; ``ca``, ``sa``: cos, sin of alpha_b.  Strip i sits
    at ``R_x(+-gamma) (0, sy y_i, 0)`` from the hinge (``sy`` = -1 port, +1 starboard; both tips rise for
    gamma > 0, so its z is -y_i sin(gamma)); its force in body axes is
    ``(dT_i cos a + cos(gamma) dL_i sin a, -sy sin(gamma) dL_i, dT_i sin a - cos(gamma) dL_i cos a)``
    (the dihedral side force points inboard).  Summing r_i x F_i needs only ``yL = sum y_i dL_i`` and
    ``yT = sum y_i dT_i``.  Pitch: thrust on a raised wing acts above the cg -> nose down.
    """
    fx = ca * yT + cg * sa * yL
    return sy * (cg * sa * yT - (cg * cg * ca + sg * sg) * yL), -sg * fx, -sy * (cg * fx)


@kernel
def wing_body_force(lift, side, thrust, ca, sa, sign):
    """One wing's body-FRD force (lbf) from its wind-axis lift/thrust and dihedral side force.

    thrust along the flight path (cos a, 0, sin a) + lift perpendicular, up (sin a, 0, -cos a)
    + sign*side along +y (sign +1 port, -1 starboard); ``ca``, ``sa``: cos, sin of alpha_b.
    """
    return thrust * ca + lift * sa, sign * side, thrust * sa - lift * ca


@kernel
def wing_cycle(P, U, alpha_b, omega, npts, out):
    """BOTH wings over one flapping cycle at npts equally spaced phases (Appendix A outputs), body frozen.

    out[N_CYCLE, npts] rows (``C_*``): phase (rad), lift (lbf), thrust (lbf), moment (lbf ft) of both wings,
    flap angle (rad), attached fraction of the sections.
    """
    n = int(P[I_N])
    dL = np.empty(n)
    dT = np.empty(n)
    mask = np.empty(n, dtype=np.bool_)
    step = 2.0 * _PI / npts
    G = P[I_WGAMMA]
    for j in range(npts):
        ph = j * step
        lift, side, thrust, mom = wing_loads(P, U, alpha_b, math.cos(ph), math.sin(ph), omega, 0.0, mask, 0.0,
                                             dL, dT, dL[0:0], 0.0, 0.0, 0.0)
        na = 0
        for i in range(n):
            if mask[i]:
                na += 1
        out[C_PHASE_RAD, j] = ph
        out[C_LIFT_LBF, j] = 2.0 * lift
        out[C_THRUST_LBF, j] = 2.0 * thrust
        out[C_MOMENT_LBF_FT, j] = 2.0 * mom
        out[C_FLAP_ANGLE_RAD, j] = G * math.cos(ph)
        out[C_ATTACHED_FRACTION, j] = na / n


@kernel
def flap_kinematics(G, c, s, omega):
    """(gamma, gamma_dot, gamma_ddot) (rad, rad/s, rad/s^2) of gamma = G cos(phase), phase_dot = omega;
    ``c``, ``s``: cos, sin of the flap phase."""
    return G * c, -G * omega * s, -omega * omega * G * c




#: the plain-Python form of these kernels (the same code objects; orni_sim.base.kernelkit)
plain = kernel.plain_module()
