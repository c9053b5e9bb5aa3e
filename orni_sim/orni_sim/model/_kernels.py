"""numba-compiled kernels of the flight model (the ``numba`` backend; issue 3, performance).

The SAME equations as the numpy/Python reference path (``wing_mst.WingMST.loads`` /
``stall_margin``, ``tail.tail_loads``, ``fastdyn.FastDynamics`` deriv / RK4 / stall location),
transcribed operation by operation in the same order of floating-point operations, so that the
results agree with the reference to the last bits (tests: <= 1e-12 relative; in practice the only
differences are the ULP-level ones of numpy's SIMD ``x ** 2.58`` against libm ``pow``).

Units: thesis US customary (ft, slug, lbf, s, rad); body FRD at the body cg, world NED.

All functions are ``@njit(cache=True, fastmath=False)`` (IEEE semantics, deterministic; no
parallel).  The compiled code is cached in ``__pycache__`` next to this file (or in
``$NUMBA_CACHE_DIR`` if set).  numba writes cache files atomically (temp file + ``os.replace``),
so concurrent processes may compile and load at the same time.

Parameter vector ``P`` (float64) built by :func:`orni_sim.model.fastdyn.pack_params`: the scalar
slots ``I_*`` below, then ``NARR`` per-section arrays of length n (``A_*`` blocks) from offset I_ARR.

State x (14): pos_ned_ft[3], quat_ned_frd[4] (w,x,y,z), vel_body_fts[3], omega_body_radps[3],
flap_phase_rad.  params: (it_rad, tail_roll_rad, cm_alpha_scale, tail_effectiveness, flap_omega_radps).
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

# ---------------------------------------------------------------- layout of P (scalar slots)
(I_N, I_RHO, I_DY, I_C1, I_C2, I_ARF, I_AR, I_ALPHA0, I_WGAMMA, I_THETA_A, I_THETA_W, I_B0, I_STALL, I_ETA_S,
 I_K_DY_NC, I_SUM_C3Y, I_SUM_C4Y, I_SUM_C, I_MAC_K, I_MOM_FACTOR, I_USE_Q,
 I_T_DENS, I_T_AREA, I_T_CHORD, I_CX0, I_CX_A2, I_CY_AB, I_CZ0, I_CZ_A, I_CZ_B, I_CM0, I_CM0_SCALE, I_CM_A,
 I_CM_AV, I_CM_B, I_CM_B2, I_CN_B, I_MOM_SCALE, I_YAW_ARM, I_CM_SIGN, I_TAIL_K,
 I_MB, I_MW, I_MTOT, I_G, I_DGAMMA, I_AERO, I_RHO_NZ, I_GEOM_GEN, I_ARMS) = range(50)
I_JB = 50      # 9 values, row-major, body inertia about the body cg (slug ft^2)
I_JW = 59      # 9 values, wing inertia about the wing cg, wing axes (slug ft^2)
I_R = 68       # hinge port (3), hinge starboard (3) (ft)
I_RHOV = 74    # wing cg offset port (3), starboard (3) (ft)
I_ARR = 80     # start of the per-section arrays
# per-section arrays (block k starts at I_ARR + k n)
(A_Y, A_C, A_C075, A_C05, A_C025, A_LOG10CNU, A_NA_C, A_CS_C, A_DF_C) = range(9)
NARR = 9

# ---------------------------------------------------------------- output layout of evaluate()
(O_V, O_ALPHA, O_BETA, O_GAMMA, O_GD, O_GDD) = range(6)
O_GB = 6          # 3
O_F_PORT = 9      # 3
O_M_PORT = 12     # 3
O_F_STBD = 15     # 3
O_M_STBD = 18     # 3
O_F_TAIL = 21     # 3
O_M_TAIL = 24     # 3
O_WING = 27       # lift, side, thrust, moment (4)
O_WING_OK = 31    # 1.0 if the wing was evaluated (aero on and V > 0)
O_VDOT = 32       # 3
O_WDOT = 35       # 3
O_XDOT = 38       # 14
N_OUT = 52

_PI = math.pi


@njit(cache=True, fastmath=False)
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


@njit(cache=True, fastmath=False)
def pairwise_sum(a, n):
    """Sum of a[:n] in exactly numpy's order (``np.add.reduce`` pairwise summation; n <= 256 exact)."""
    zero = np.int64(0)            # not a literal: one compiled specialisation of _pw_block
    if n <= 128:
        return _pw_block(a, zero, n)
    n2 = n // 2
    n2 -= n2 % 8
    return _pw_block(a, zero, n2) + _pw_block(a, n2, n - n2)


# ================================================================= wing (Appendix A)
@njit(cache=True, fastmath=False)
def wing_loads(P, U, alpha_b, phase, omega, q_radps, mask, use_mask, dL, dT):
    """ONE wing at one instant -> (lift_lbf, side_lbf, thrust_lbf, moment_lbf_ft) = WingMST.loads.

    ``use_mask`` (float flag, != 0: yes; floats are never numba literals, so one specialisation): take
    attached/separated from ``mask`` (bool[n]) instead of the Appendix A criterion.
    ``dL``, ``dT``: work arrays (n) that receive the section lift/thrust (lbf).
    """
    n = int(P[I_N])
    o = I_ARR
    s = math.sin(phase)
    co = math.cos(phase)
    G = P[I_WGAMMA]
    b0 = P[I_B0]
    w2 = omega * omega
    theta_a = P[I_THETA_A]
    theta_bar = theta_a + P[I_THETA_W] + alpha_b
    use_q = P[I_USE_Q] != 0.0
    a_h = omega * G * s
    a_hdd = w2 * G * co
    a_dt = -b0 * s
    a_td = -omega * b0 * co
    a_tdd = w2 * b0 * s
    tbq = theta_bar - theta_a
    invU = 1.0 / U
    C1 = P[I_C1]
    C2 = P[I_C2]
    C22 = C2 * C2
    k_s = 0.5 * omega * invU
    g_s = -C1 * C2 * 0.5 * invU
    alpha0 = P[I_ALPHA0]
    downwash = 2.0 * (alpha0 + theta_bar) / (2.0 + P[I_AR])
    arfi = P[I_ARF] * invU
    crit_s = 0.75 * invU
    les_s = 0.25 * invU
    stall = P[I_STALL]
    kdync = P[I_K_DY_NC]
    kts = P[I_RHO] * _PI * P[I_DY]
    eta_s = P[I_ETA_S]
    lU = math.log10(U)
    for i in range(n):
        y = P[o + A_Y * n + i]
        c = P[o + A_C * n + i]
        c075 = P[o + A_C075 * n + i]
        c05 = P[o + A_C05 * n + i]
        c025 = P[o + A_C025 * n + i]
        hDot = a_h * y
        hDD = a_hdd * y
        dTheta = a_dt * y
        ThetaDot = a_td * y
        ThetaDD = a_tdd * y
        TDP = ThetaDot + q_radps if use_q else ThetaDot
        Theta = dTheta + theta_bar
        qa = dTheta + tbq
        cq = math.cos(qa)
        sq = math.sin(qa)
        cT = math.cos(Theta)
        sT = math.sin(Theta)
        hcq = hDot * cq
        hsq = hDot * sq
        aU = hcq + c075 * TDP + U * dTheta
        adU = hDD * cq - hsq * TDP + c075 * ThetaDD + U * ThetaDot
        k = k_s * c
        z = k * k + C22
        Fk = 1.0 - C1 * (k * k) / z
        gterm = g_s * c / z
        ap = arfi * (Fk * aU + gterm * adU) - downwash
        apt = ap + theta_bar
        Vat = U * cT - hsq
        vn = U * apt - c05 * TDP
        V = math.sqrt(Vat * Vat + vn * vn)
        Van = hcq + c05 * TDP + U * sT
        vDot = adU - c025 * ThetaDD
        if use_mask != 0.0:
            att = mask[i]
        else:
            crit = apt - crit_s * c * TDP
            att = crit <= stall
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
    gam = G * co
    sL = pairwise_sum(dL, n)
    lift = math.cos(gam) * sL
    side = math.sin(gam) * sL
    thrust = pairwise_sum(dT, n)
    rho = P[I_RHO]
    dMa = -rho * _PI * P[I_DY] * ((U / 16.0) * (-omega * b0 * co) * P[I_SUM_C3Y]
                                 + (1.0 / 128.0) * (w2 * b0 * s) * P[I_SUM_C4Y])
    dMac = P[I_MAC_K] * U * U * P[I_SUM_C]
    moment = P[I_MOM_FACTOR] * (dMa + dMac)
    return lift, side, thrust, moment


@njit(cache=True, fastmath=False)
def stall_margin_one(P, i, U, alpha_b, phase, omega, q_radps):
    """Appendix A criterion minus the stall angle (rad) of section i (> 0: separated) = WingMST.stall_margin[i]."""
    n = int(P[I_N])
    o = I_ARR
    s = math.sin(phase)
    co = math.cos(phase)
    G = P[I_WGAMMA]
    b0 = P[I_B0]
    w2 = omega * omega
    theta_a = P[I_THETA_A]
    theta_bar = theta_a + P[I_THETA_W] + alpha_b
    y = P[o + A_Y * n + i]
    c = P[o + A_C * n + i]
    c075 = P[o + A_C075 * n + i]
    hDot = (omega * G * s) * y
    hDD = (w2 * G * co) * y
    dTheta = (-b0 * s) * y
    ThetaDot = (-omega * b0 * co) * y
    ThetaDD = (w2 * b0 * s) * y
    TDP = ThetaDot + q_radps if P[I_USE_Q] != 0.0 else ThetaDot
    qa = dTheta + (theta_bar - theta_a)
    cq = math.cos(qa)
    sq = math.sin(qa)
    invU = 1.0 / U
    aU = hDot * cq + c075 * TDP + U * dTheta
    adU = hDD * cq - hDot * sq * TDP + c075 * ThetaDD + U * ThetaDot
    k = (0.5 * omega * invU) * c
    C1 = P[I_C1]
    C2 = P[I_C2]
    z = k * k + C2 * C2
    Fk = 1.0 - C1 * (k * k) / z
    gterm = (-C1 * C2 * 0.5 * invU) * c / z
    downwash = 2.0 * (P[I_ALPHA0] + theta_bar) / (2.0 + P[I_AR])
    apt = P[I_ARF] * invU * (Fk * aU + gterm * adU) - downwash + theta_bar
    return (apt - (0.75 * invU) * c * TDP) - P[I_STALL]


@njit(cache=True, fastmath=False)
def stall_margin(P, U, alpha_b, phase, omega, q_radps, out):
    """All sections' stall margins (rad) into out[n]."""
    n = int(P[I_N])
    for i in range(n):
        out[i] = stall_margin_one(P, i, U, alpha_b, phase, omega, q_radps)


# ================================================================= tail (Appendix B)
@njit(cache=True, fastmath=False)
def tail_loads(P, u, v, w, alpha_rad, beta_rad, it_rad, roll_rad, cm_alpha_scale, tail_effectiveness):
    """Tail (Fx, Fy, Fz) lbf FRD and (M, N) lbf ft about the cg (L = 0) = tail.tail_loads."""
    V = math.sqrt(u * u + v * v + w * w)
    if V > 0.0:
        beta = math.asin(max(-1.0, min(1.0, v / V)))
    else:
        beta = beta_rad
    kit = P[I_TAIL_K] * tail_effectiveness * it_rad
    aF = alpha_rad + kit
    qS = 0.5 * P[I_T_DENS] * V * V * P[I_T_AREA]
    qSc = qS * P[I_T_CHORD]
    X = qS * (P[I_CX0] + P[I_CX_A2] * aF * aF)
    Y = qS * P[I_CY_AB] * aF * beta
    Z = qS * (P[I_CZ0] + P[I_CZ_A] * aF + P[I_CZ_B] * beta)
    cr = math.cos(roll_rad)
    sr = math.sin(roll_rad)
    Fy = cr * Y + sr * Z
    Fz = -sr * Y + cr * Z
    slope = P[I_CM_A] + P[I_CM_AV] * V
    if P[I_CM_SIGN] < 0.0:
        slope = -slope
    cm = (P[I_CM0] * P[I_CM0_SCALE] + slope * (cm_alpha_scale * alpha_rad + kit)
          + P[I_CM_B] * beta + P[I_CM_B2] * beta * beta)
    M = P[I_MOM_SCALE] * qSc * cm
    N = P[I_MOM_SCALE] * qSc * P[I_CN_B] * beta + P[I_YAW_ARM] * Fy
    return X, Fy, Fz, M, N


# ================================================================= multibody (docs/model.md section 4)
@njit(cache=True, fastmath=False)
def _cross(a0, a1, a2, b0, b1, b2):
    return a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0


@njit(cache=True, fastmath=False)
def _solve3(A, b0, b1, b2):
    """Solve the 3x3 system A x = b (Cramer's rule, as fastdyn._solve3)."""
    a = A[0, 0]; b_ = A[0, 1]; c = A[0, 2]
    d = A[1, 0]; e = A[1, 1]; f = A[1, 2]
    g = A[2, 0]; h = A[2, 1]; i = A[2, 2]
    co0 = e * i - f * h
    co1 = f * g - d * i
    co2 = d * h - e * g
    det = a * co0 + b_ * co1 + c * co2
    inv = 1.0 / det
    x0 = (b0 * co0 + b_ * (f * b2 - b1 * i) + c * (b1 * h - e * b2)) * inv
    x1 = (a * (b1 * i - f * b2) + b0 * co1 + c * (d * b2 - b1 * g)) * inv
    x2 = (a * (e * b2 - b1 * h) + b_ * (b1 * g - d * b2) + b0 * co2) * inv
    return x0, x1, x2


@njit(cache=True, fastmath=False)
def wing_geom(P, i, gamma, gd, gdd, J):
    """Wing i (0 port, 1 starboard): s, s', s'' (ft, ft/s, ft/s^2, body axes) and J (3x3 into ``J``)."""
    c = math.cos(gamma)
    sn = math.sin(gamma)
    sg = 1.0 if i == 0 else -1.0
    s_ = sg * sn
    rx = P[I_RHOV + 3 * i]
    ry = P[I_RHOV + 3 * i + 1]
    rz = P[I_RHOV + 3 * i + 2]
    Rp0 = rx
    Rp1 = c * ry - s_ * rz
    Rp2 = s_ * ry + c * rz
    s0 = P[I_R + 3 * i] + Rp0
    s1 = P[I_R + 3 * i + 1] + Rp1
    s2 = P[I_R + 3 * i + 2] + Rp2
    exRp1 = -Rp2
    exRp2 = Rp1
    k1 = sg * gd
    sd1 = k1 * exRp1
    sd2 = k1 * exRp2
    k2 = sg * gdd
    g2 = gd * gd
    sdd1 = k2 * exRp1 - g2 * Rp1
    sdd2 = k2 * exRp2 - g2 * Rp2
    # J = R Jw R^T with R = Rx(sg gamma); sums in the reference's order (0 + t0 + t1 + t2)
    R = np.empty((3, 3))
    R[0, 0] = 1.0; R[0, 1] = 0.0; R[0, 2] = 0.0
    R[1, 0] = 0.0; R[1, 1] = c; R[1, 2] = -s_
    R[2, 0] = 0.0; R[2, 1] = s_; R[2, 2] = c
    RJ = np.empty((3, 3))
    for a in range(3):
        for b in range(3):
            acc = 0.0
            for k in range(3):
                acc = acc + R[a, k] * P[I_JW + 3 * k + b]
            RJ[a, b] = acc
    for a in range(3):
        for b in range(3):
            acc = 0.0
            for k in range(3):
                acc = acc + RJ[a, k] * R[b, k]
            J[a, b] = acc
    return s0, s1, s2, 0.0, sd1, sd2, 0.0, sdd1, sdd2


@njit(cache=True, fastmath=False)
def accelerations(P, v0, v1, v2, w0, w1, w2, gamma, gd, gdd, F0, F1, F2, Mo0, Mo1, Mo2):
    """(vdot[3], wdot[3]) for total external force F (lbf) and moment about O Mo (lbf ft) = FastDynamics.accelerations."""
    M = P[I_MTOT]
    mw = P[I_MW]
    wxv0, wxv1, wxv2 = _cross(w0, w1, w2, v0, v1, v2)
    Jb = P[I_JB:I_JB + 9]
    Jbw0 = Jb[0] * w0 + Jb[1] * w1 + Jb[2] * w2
    Jbw1 = Jb[3] * w0 + Jb[4] * w1 + Jb[5] * w2
    Jbw2 = Jb[6] * w0 + Jb[7] * w1 + Jb[8] * w2
    bM = np.empty(3)
    bF = np.empty(3)
    bM[0], bM[1], bM[2] = _cross(w0, w1, w2, Jbw0, Jbw1, Jbw2)
    bF[0] = M * wxv0
    bF[1] = M * wxv1
    bF[2] = M * wxv2
    Jt = np.empty((3, 3))
    for a in range(3):
        for b in range(3):
            Jt[a, b] = Jb[3 * a + b]
    Cv = np.zeros(3)
    J = np.empty((3, 3))
    s = np.empty(3)
    a_rel = np.empty(3)
    Jwi = np.empty(3)
    Jexwi = np.empty(3)
    exJwi = np.empty(3)
    Jex = np.empty(3)
    wxJwi = np.empty(3)
    sxa = np.empty(3)
    for iw in range(2):
        sg = 1.0 if iw == 0 else -1.0
        s[0], s[1], s[2], sd0, sd1, sd2, sdd0, sdd1, sdd2 = wing_geom(P, iw, gamma, gd, gdd, J)
        wxs0, wxs1, wxs2 = _cross(w0, w1, w2, s[0], s[1], s[2])
        wxwxs0, wxwxs1, wxwxs2 = _cross(w0, w1, w2, wxs0, wxs1, wxs2)
        wxsd0, wxsd1, wxsd2 = _cross(w0, w1, w2, sd0, sd1, sd2)
        a_rel[0] = wxwxs0 + 2.0 * wxsd0 + sdd0
        a_rel[1] = wxwxs1 + 2.0 * wxsd1 + sdd1
        a_rel[2] = wxwxs2 + 2.0 * wxsd2 + sdd2
        for k in range(3):
            bF[k] += mw * a_rel[k]
            Cv[k] += mw * s[k]
        wi0 = w0 + sg * gd
        wi1 = w1
        wi2 = w2
        for a in range(3):
            Jwi[a] = J[a, 0] * wi0 + J[a, 1] * wi1 + J[a, 2] * wi2
        exJwi[0] = 0.0
        exJwi[1] = -Jwi[2]
        exJwi[2] = Jwi[1]
        exwi1 = -wi2
        exwi2 = wi1
        for a in range(3):
            Jexwi[a] = J[a, 0] * 0.0 + J[a, 1] * exwi1 + J[a, 2] * exwi2
        k1 = sg * gd
        Jex[0] = J[0, 0]
        Jex[1] = J[1, 0]
        Jex[2] = J[2, 0]
        wxJwi[0], wxJwi[1], wxJwi[2] = _cross(w0, w1, w2, Jwi[0], Jwi[1], Jwi[2])
        sxa[0], sxa[1], sxa[2] = _cross(s[0], s[1], s[2], wxv0 + a_rel[0], wxv1 + a_rel[1], wxv2 + a_rel[2])
        k2 = sg * gdd
        for k in range(3):
            bM[k] += k1 * (exJwi[k] - Jexwi[k]) + k2 * Jex[k] + wxJwi[k] + mw * sxa[k]
        ss = s[0] * s[0] + s[1] * s[1] + s[2] * s[2]
        for a in range(3):
            for b in range(3):
                Jt[a, b] += J[a, b] + mw * ((ss if a == b else 0.0) - s[a] * s[b])
    Fp0 = F0 - bF[0]
    Fp1 = F1 - bF[1]
    Fp2 = F2 - bF[2]
    Mp0 = Mo0 - bM[0]
    Mp1 = Mo1 - bM[1]
    Mp2 = Mo2 - bM[2]
    if Cv[0] == 0.0 and Cv[1] == 0.0 and Cv[2] == 0.0:
        wd0, wd1, wd2 = _solve3(Jt, Mp0, Mp1, Mp2)
        return Fp0 / M, Fp1 / M, Fp2 / M, wd0, wd1, wd2
    c0 = Cv[0]
    c1 = Cv[1]
    c2 = Cv[2]
    Cm = np.empty((3, 3))
    Cm[0, 0] = 0.0; Cm[0, 1] = -c2; Cm[0, 2] = c1
    Cm[1, 0] = c2; Cm[1, 1] = 0.0; Cm[1, 2] = -c0
    Cm[2, 0] = -c1; Cm[2, 1] = c0; Cm[2, 2] = 0.0
    S = np.empty((3, 3))
    for a in range(3):
        for b in range(3):
            acc = 0.0
            for k in range(3):
                acc = acc + Cm[a, k] * Cm[k, b]
            S[a, b] = Jt[a, b] + acc / M
    CFp0, CFp1, CFp2 = _cross(c0, c1, c2, Fp0, Fp1, Fp2)
    wd0, wd1, wd2 = _solve3(S, Mp0 - CFp0 / M, Mp1 - CFp1 / M, Mp2 - CFp2 / M)
    Cw0, Cw1, Cw2 = _cross(c0, c1, c2, wd0, wd1, wd2)
    return (Fp0 + Cw0) / M, (Fp1 + Cw1) / M, (Fp2 + Cw2) / M, wd0, wd1, wd2


# ================================================================= derivative (FastDynamics.loads + deriv)
@njit(cache=True, fastmath=False)
def deriv(P, x, params, mask, use_mask, dL, dT, xd, lo):
    """Plant derivative: xdot (14) into ``xd``; the loads (output layout ``O_*``) into ``lo`` (>= N_OUT).

    ``use_mask`` (float flag): hold ``mask`` as the attached/separated state (see wing_loads).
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
    G = P[I_DGAMMA]
    cph = math.cos(phase)
    sph = math.sin(phase)
    gamma = G * cph
    gd = -G * om * sph
    gdd = -om * om * G * cph
    qw = x[3]
    qx = x[4]
    qy = x[5]
    qz = x[6]
    g = P[I_G]
    gb0 = 2 * (qx * qz - qw * qy) * g
    gb1 = 2 * (qy * qz + qw * qx) * g
    gb2 = (1 - 2 * (qx * qx + qy * qy)) * g
    J = np.empty((3, 3))
    rho_nz = P[I_RHO_NZ] != 0.0
    sp0 = P[I_R]; sp1 = P[I_R + 1]; sp2 = P[I_R + 2]
    ss0 = P[I_R + 3]; ss1 = P[I_R + 4]; ss2 = P[I_R + 5]
    arms = P[I_ARMS] != 0.0
    if rho_nz and not arms:
        for iw in range(2):
            t0, t1, t2, _a, _b, _c, _d, _e, _f = wing_geom(P, iw, gamma, 0.0, 0.0, J)
            if iw == 0:
                sp0 = t0; sp1 = t1; sp2 = t2
            else:
                ss0 = t0; ss1 = t1; ss2 = t2
    wing_ok = P[I_AERO] != 0.0 and V > 0.0
    ax0 = 0.0
    ay = 0.0
    az = 0.0
    if wing_ok:
        lift, side, thrust, mom = wing_loads(P, V, alpha, phase, om, x[11], mask, use_mask, dL, dT)
        ca = math.cos(alpha)
        sa = math.sin(alpha)
        Fx = thrust * ca + lift * sa
        Fz = thrust * sa - lift * ca
        Fp0, Fp1, Fp2 = Fx, side, Fz
        Fs0, Fs1, Fs2 = Fx, -side, Fz
        Ft0, Ft1, Ft2, Mt1, Mt2 = tail_loads(P, u, v, w, alpha, beta, it, troll, sA, sB)
        Mt0 = 0.0
        if arms:
            # WingMST.loads(with_arms=True) / wing_mst.strip_arm_moment: strip forces at their own positions
            n = int(P[I_N])
            for i in range(n):
                yi = P[I_ARR + A_Y * n + i]
                dL[i] = yi * dL[i]
                dT[i] = yi * dT[i]
            yL = pairwise_sum(dL, n)
            yT = pairwise_sum(dT, n)
            cg = math.cos(gamma)
            sg = math.sin(gamma)
            fxa = ca * yT + cg * sa * yL
            ax0 = cg * sa * yT - (cg * cg * ca + sg * sg) * yL
            ay = -sg * fxa
            az = cg * fxa
    else:
        lift = 0.0; side = 0.0; thrust = 0.0; mom = 0.0
        Fp0 = 0.0; Fp1 = 0.0; Fp2 = 0.0
        Fs0 = 0.0; Fs1 = 0.0; Fs2 = 0.0
        Ft0 = 0.0; Ft1 = 0.0; Ft2 = 0.0
        Mt0 = 0.0; Mt1 = 0.0; Mt2 = 0.0
    Mp0, Mp1, Mp2 = _cross(sp0, sp1, sp2, Fp0, Fp1, Fp2)
    Mp1 = Mp1 + mom
    Ms0, Ms1, Ms2 = _cross(ss0, ss1, ss2, Fs0, Fs1, Fs2)
    Ms1 = Ms1 + mom
    if arms and wing_ok:
        # port sy = -1, starboard sy = +1 (strip_arm_moment)
        Mp0 = Mp0 - ax0
        Mp1 = Mp1 + ay
        Mp2 = Mp2 + az
        Ms0 = Ms0 + ax0
        Ms1 = Ms1 + ay
        Ms2 = Ms2 - az
    M = P[I_MTOT]
    F0 = Fp0 + Fs0 + Ft0 + M * gb0
    F1 = Fp1 + Fs1 + Ft1 + M * gb1
    F2 = Fp2 + Fs2 + Ft2 + M * gb2
    Mo0 = Mp0 + Ms0 + Mt0
    Mo1 = Mp1 + Ms1 + Mt1
    Mo2 = Mp2 + Ms2 + Mt2
    mw = P[I_MW]
    for iw in range(2):
        if P[I_GEOM_GEN] != 0.0:
            r0, r1, r2, _a, _b, _c, _d, _e, _f = wing_geom(P, iw, gamma, gd, gdd, J)
        else:
            r0 = P[I_R + 3 * iw]; r1 = P[I_R + 3 * iw + 1]; r2 = P[I_R + 3 * iw + 2]
        sxg0, sxg1, sxg2 = _cross(r0, r1, r2, gb0, gb1, gb2)
        Mo0 += mw * sxg0
        Mo1 += mw * sxg1
        Mo2 += mw * sxg2
    vd0, vd1, vd2, wd0, wd1, wd2 = accelerations(P, u, v, w, x[10], x[11], x[12], gamma, gd, gdd,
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
    lo[O_WING] = lift; lo[O_WING + 1] = side; lo[O_WING + 2] = thrust; lo[O_WING + 3] = mom
    lo[O_WING_OK] = 1.0 if wing_ok else 0.0
    lo[O_VDOT] = vd0; lo[O_VDOT + 1] = vd1; lo[O_VDOT + 2] = vd2
    lo[O_WDOT] = wd0; lo[O_WDOT + 1] = wd1; lo[O_WDOT + 2] = wd2
    for k in range(14):
        lo[O_XDOT + k] = xd[k]


# ================================================================= integration (FastDynamics.integrate)
@njit(cache=True, fastmath=False)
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


@njit(cache=True, fastmath=False)
def _margin_at_one(P, xs, k1, tau, sec):
    """Stall margin of section ``sec`` at the Euler-predicted state xs + tau k1 (tau in s)."""
    u = xs[7] + tau * k1[7]
    v = xs[8] + tau * k1[8]
    w = xs[9] + tau * k1[9]
    V = math.sqrt(u * u + v * v + w * w)
    return stall_margin_one(P, sec, V, math.atan2(w, u), xs[13] + tau * k1[13], k1[13], xs[11] + tau * k1[11])


@njit(cache=True, fastmath=False)
def integrate(P, x, dt, nsteps, params, locate_stall):
    """nsteps RK4 steps of size dt (s) with params held, splitting at stall-switch instants; returns the new x.

    Same algorithm as FastDynamics.integrate (docs/model.md section 5): per (sub-)step the stall margins at
    the start and at the Euler-predicted end; the earliest sign change by regula falsi (3 iterations); an
    RK4 sub-step with the start mask held to just past it (+1e-9 of the remaining step); at most 64 splits
    per physics step.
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
            if plain:
                # no stall location: the Appendix A criterion inside every stage
                deriv(P, xs, params, mask, 0.0, wk[0], wk[1], k1, lo)
            else:
                al = math.atan2(xs[9], xs[7])
                for i in range(n):
                    m0[i] = stall_margin_one(P, i, V, al, xs[13], om, xs[11])
                    mask[i] = m0[i] <= 0.0
                deriv(P, xs, params, mask, 1.0, wk[0], wk[1], k1, lo)
                # margins at the Euler-predicted end of the remaining step
                ue = xs[7] + rem * k1[7]
                ve = xs[8] + rem * k1[8]
                we = xs[9] + rem * k1[9]
                Ve = math.sqrt(ue * ue + ve * ve + we * we)
                ale = math.atan2(we, ue)
                phe = xs[13] + rem * k1[13]
                qe = xs[11] + rem * k1[11]
                any_flip = False
                tmin = 0.0
                sec = np.int64(0)      # (np.int64: not a literal, one specialisation of the callees)
                for i in range(n):
                    m1[i] = stall_margin_one(P, i, Ve, ale, phe, k1[13], qe)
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


@njit(cache=True, fastmath=False)
def evaluate(P, x, params, out):
    """Loads, accelerations and xdot at state x (criterion mask) into out (layout ``O_*``, N_OUT values)."""
    n = int(P[I_N])
    dL = np.empty(n)
    dT = np.empty(n)
    mask = np.empty(n, dtype=np.bool_)
    xd = np.empty(14)
    deriv(P, x, params, mask, 0.0, dL, dT, xd, out)


@njit(cache=True, fastmath=False)
def step_eval(P, x, dt, nsteps, params, locate_stall, out):
    """ONE control step: integrate nsteps physics steps, then evaluate the outputs at the new state.

    Returns the new state; ``out`` receives the loads at it (layout ``O_*``).
    """
    xs = integrate(P, x, dt, nsteps, params, locate_stall)
    evaluate(P, xs, params, out)
    return xs


@njit(cache=True, fastmath=False)
def wing_loads_masked(P, U, alpha_b, phase, omega, q_radps, mask, use_mask):
    """Convenience for tests/benchmarks: wing_loads with its own work arrays."""
    n = int(P[I_N])
    dL = np.empty(n)
    dT = np.empty(n)
    return wing_loads(P, U, alpha_b, phase, omega, q_radps, mask, use_mask, dL, dT)
