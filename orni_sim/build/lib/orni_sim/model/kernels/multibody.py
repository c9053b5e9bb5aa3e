"""The three bodies (body + two wing panels) of docs/model.md sec 4, and the attitude: kernels.

The 6x6 Newton-Euler system about the body cg O, [[M I, -C], [C, J]] [vdot; wdot] = [F - bF; M_O - bM],
assembled in scalars (``_system``: each wing's position, velocity, acceleration and inertia from
``wing_geom``) and solved by the Schur complement (``_solve_system``); ``accelerations`` for given loads;
the pitch axis of it for the dynamic inverse (``pitch_inertia_terms``); gravity in body axes and the
quaternion's ZYX Euler angles.  The parameter vector is :data:`~orni_sim.model.kernels.layout.PARAMS`
(the ``P_BODY`` slots).  The general 6x6 form they are tested against is ``tests/oracles/multibody.py``.

sin / cos of the flap angle: the kernels the derivative calls take the pair (``cgm``, ``sgm``), computed
once per derivative (docs/model.md sec 7); ``pitch_inertia_terms`` takes the angle.

Units: ft, slug, lbf, s, rad; body FRD, world NED.
"""
from __future__ import annotations

import math

import numpy as np

from orni_sim.base.kernelkit import KernelSet
from orni_sim.model.kernels import layout
from orni_sim.model.kernels.layout import I_GEOM_GEN, I_JB, I_JW, I_MTOT, I_MW, I_R, I_RHOV

kernel = KernelSet(__name__, __file__, depends_on=(layout,))


@kernel
def cross(a0, a1, a2, b0, b1, b2):
    return a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0


@kernel
def _solve3(A, b0, b1, b2):
    """Solve the 3x3 system A x = b (Cramer's rule)."""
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


@kernel
def gravity_body(qw, qx, qy, qz, g):
    """Gravity (ft/s^2) in body axes: R(q)^T (0, 0, g), the third row of R(q) times g."""
    return 2 * (qx * qz - qw * qy) * g, 2 * (qy * qz + qw * qx) * g, (1 - 2 * (qx * qx + qy * qy)) * g


@kernel
def wing_geom(P, i, c, sn, gd, gdd, J):
    """Wing i (0 port, 1 starboard): s, s', s'' (ft, ft/s, ft/s^2, body axes) and J (3x3 into ``J``);
    ``c``, ``sn``: cos, sin of the flap angle gamma."""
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
    # J = (R Jw) R^T with R = Rx(sg gamma) = [[1, 0, 0], [0, c, -s_], [0, s_, c]], every sum in the order
    # 0 + t0 + t1 + t2 with all nine products (scalars, not 3x3 arrays: the same operations, faster as Python)
    ms = -s_
    o = I_JW
    jw00 = P[o]; jw01 = P[o + 1]; jw02 = P[o + 2]
    jw10 = P[o + 3]; jw11 = P[o + 4]; jw12 = P[o + 5]
    jw20 = P[o + 6]; jw21 = P[o + 7]; jw22 = P[o + 8]
    rj00 = 0.0 + 1.0 * jw00 + 0.0 * jw10 + 0.0 * jw20
    rj01 = 0.0 + 1.0 * jw01 + 0.0 * jw11 + 0.0 * jw21
    rj02 = 0.0 + 1.0 * jw02 + 0.0 * jw12 + 0.0 * jw22
    rj10 = 0.0 + 0.0 * jw00 + c * jw10 + ms * jw20
    rj11 = 0.0 + 0.0 * jw01 + c * jw11 + ms * jw21
    rj12 = 0.0 + 0.0 * jw02 + c * jw12 + ms * jw22
    rj20 = 0.0 + 0.0 * jw00 + s_ * jw10 + c * jw20
    rj21 = 0.0 + 0.0 * jw01 + s_ * jw11 + c * jw21
    rj22 = 0.0 + 0.0 * jw02 + s_ * jw12 + c * jw22
    J[0, 0] = 0.0 + rj00 * 1.0 + rj01 * 0.0 + rj02 * 0.0
    J[0, 1] = 0.0 + rj00 * 0.0 + rj01 * c + rj02 * ms
    J[0, 2] = 0.0 + rj00 * 0.0 + rj01 * s_ + rj02 * c
    J[1, 0] = 0.0 + rj10 * 1.0 + rj11 * 0.0 + rj12 * 0.0
    J[1, 1] = 0.0 + rj10 * 0.0 + rj11 * c + rj12 * ms
    J[1, 2] = 0.0 + rj10 * 0.0 + rj11 * s_ + rj12 * c
    J[2, 0] = 0.0 + rj20 * 1.0 + rj21 * 0.0 + rj22 * 0.0
    J[2, 1] = 0.0 + rj20 * 0.0 + rj21 * c + rj22 * ms
    J[2, 2] = 0.0 + rj20 * 0.0 + rj21 * s_ + rj22 * c
    return s0, s1, s2, 0.0, sd1, sd2, 0.0, sdd1, sdd2


@kernel
def _system(P, v0, v1, v2, w0, w1, w2, cgm, sgm, gd, gdd, Jt, Cv, bF, bM):
    """The 6x6 system [[M I, -C], [C, J]] [vdot; wdot] = [F - bF; M_O - bM] (docs/model.md section 4).

    Fills Jt (3x3) = J_b + sum (J_i - m_i [s_i]x^2), Cv (3) = sum m_i s_i (C = [Cv]x) and the bias
    terms bF (3), bM (3).  (Scalar arithmetic rather than 3-vectors: the same operations, and as plain
    Python much faster than numpy element access.)
    """
    M = P[I_MTOT]
    mw = P[I_MW]
    wxv0, wxv1, wxv2 = cross(w0, w1, w2, v0, v1, v2)
    Jb = P[I_JB:I_JB + 9]
    Jbw0 = Jb[0] * w0 + Jb[1] * w1 + Jb[2] * w2
    Jbw1 = Jb[3] * w0 + Jb[4] * w1 + Jb[5] * w2
    Jbw2 = Jb[6] * w0 + Jb[7] * w1 + Jb[8] * w2
    bM0, bM1, bM2 = cross(w0, w1, w2, Jbw0, Jbw1, Jbw2)
    bF0 = M * wxv0
    bF1 = M * wxv1
    bF2 = M * wxv2
    t00 = Jb[0]; t01 = Jb[1]; t02 = Jb[2]
    t10 = Jb[3]; t11 = Jb[4]; t12 = Jb[5]
    t20 = Jb[6]; t21 = Jb[7]; t22 = Jb[8]
    cv0 = 0.0
    cv1 = 0.0
    cv2 = 0.0
    J = np.empty((3, 3))
    for iw in range(2):
        sg = 1.0 if iw == 0 else -1.0
        s0, s1, s2, sd0, sd1, sd2, sdd0, sdd1, sdd2 = wing_geom(P, iw, cgm, sgm, gd, gdd, J)
        j00 = J[0, 0]; j01 = J[0, 1]; j02 = J[0, 2]
        j10 = J[1, 0]; j11 = J[1, 1]; j12 = J[1, 2]
        j20 = J[2, 0]; j21 = J[2, 1]; j22 = J[2, 2]
        wxs0, wxs1, wxs2 = cross(w0, w1, w2, s0, s1, s2)
        wxwxs0, wxwxs1, wxwxs2 = cross(w0, w1, w2, wxs0, wxs1, wxs2)
        wxsd0, wxsd1, wxsd2 = cross(w0, w1, w2, sd0, sd1, sd2)
        # s_i'' relative to O: omega x (omega x s_i) + 2 omega x s_i' + s_i''
        ar0 = wxwxs0 + 2.0 * wxsd0 + sdd0
        ar1 = wxwxs1 + 2.0 * wxsd1 + sdd1
        ar2 = wxwxs2 + 2.0 * wxsd2 + sdd2
        bF0 += mw * ar0
        bF1 += mw * ar1
        bF2 += mw * ar2
        cv0 += mw * s0
        cv1 += mw * s1
        cv2 += mw * s2
        # omega_i = omega + sg gd e_x;  J_i' omega_i = sg gd (e_x x (J omega_i) - J (e_x x omega_i))
        wi0 = w0 + sg * gd
        wi1 = w1
        wi2 = w2
        Jwi0 = j00 * wi0 + j01 * wi1 + j02 * wi2
        Jwi1 = j10 * wi0 + j11 * wi1 + j12 * wi2
        Jwi2 = j20 * wi0 + j21 * wi1 + j22 * wi2
        exJwi0 = 0.0
        exJwi1 = -Jwi2
        exJwi2 = Jwi1
        exwi1 = -wi2
        exwi2 = wi1
        Jexwi0 = j00 * 0.0 + j01 * exwi1 + j02 * exwi2
        Jexwi1 = j10 * 0.0 + j11 * exwi1 + j12 * exwi2
        Jexwi2 = j20 * 0.0 + j21 * exwi1 + j22 * exwi2
        k1 = sg * gd
        wxJwi0, wxJwi1, wxJwi2 = cross(w0, w1, w2, Jwi0, Jwi1, Jwi2)
        sxa0, sxa1, sxa2 = cross(s0, s1, s2, wxv0 + ar0, wxv1 + ar1, wxv2 + ar2)
        k2 = sg * gdd
        # + sg gddot J_i e_x (the first column of J_i) + omega x J_i omega_i + m_i s_i x a_i
        bM0 += k1 * (exJwi0 - Jexwi0) + k2 * j00 + wxJwi0 + mw * sxa0
        bM1 += k1 * (exJwi1 - Jexwi1) + k2 * j10 + wxJwi1 + mw * sxa1
        bM2 += k1 * (exJwi2 - Jexwi2) + k2 * j20 + wxJwi2 + mw * sxa2
        # J_i - m_i [s_i]x^2 = J_i + m_i (|s_i|^2 I - s_i s_i^T)
        ss = s0 * s0 + s1 * s1 + s2 * s2
        t00 += j00 + mw * (ss - s0 * s0)
        t01 += j01 + mw * (0.0 - s0 * s1)
        t02 += j02 + mw * (0.0 - s0 * s2)
        t10 += j10 + mw * (0.0 - s1 * s0)
        t11 += j11 + mw * (ss - s1 * s1)
        t12 += j12 + mw * (0.0 - s1 * s2)
        t20 += j20 + mw * (0.0 - s2 * s0)
        t21 += j21 + mw * (0.0 - s2 * s1)
        t22 += j22 + mw * (ss - s2 * s2)
    Jt[0, 0] = t00; Jt[0, 1] = t01; Jt[0, 2] = t02
    Jt[1, 0] = t10; Jt[1, 1] = t11; Jt[1, 2] = t12
    Jt[2, 0] = t20; Jt[2, 1] = t21; Jt[2, 2] = t22
    Cv[0], Cv[1], Cv[2] = cv0, cv1, cv2
    bF[0], bF[1], bF[2] = bF0, bF1, bF2
    bM[0], bM[1], bM[2] = bM0, bM1, bM2


@kernel
def _solve_system(P, Jt, Cv, Fp0, Fp1, Fp2, Mp0, Mp1, Mp2):
    """(vdot, wdot) of [[M I, -C], [C, Jt]] [vdot; wdot] = [Fp; Mp] by the Schur complement:
    (Jt + C C / M) wdot = Mp - C Fp / M,  vdot = (Fp + C wdot) / M  (C = 0: decoupled)."""
    M = P[I_MTOT]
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
    CFp0, CFp1, CFp2 = cross(c0, c1, c2, Fp0, Fp1, Fp2)
    wd0, wd1, wd2 = _solve3(S, Mp0 - CFp0 / M, Mp1 - CFp1 / M, Mp2 - CFp2 / M)
    Cw0, Cw1, Cw2 = cross(c0, c1, c2, wd0, wd1, wd2)
    return (Fp0 + Cw0) / M, (Fp1 + Cw1) / M, (Fp2 + Cw2) / M, wd0, wd1, wd2


@kernel
def accelerations(P, v0, v1, v2, w0, w1, w2, cgm, sgm, gd, gdd, F0, F1, F2, Mo0, Mo1, Mo2):
    """(vdot[3], wdot[3]) for total external force F (lbf) and moment about O Mo (lbf ft); ``cgm``, ``sgm``:
    cos, sin of the flap angle."""
    Jt = np.empty((3, 3))
    Cv = np.empty(3)
    bF = np.empty(3)
    bM = np.empty(3)
    _system(P, v0, v1, v2, w0, w1, w2, cgm, sgm, gd, gdd, Jt, Cv, bF, bM)
    return _solve_system(P, Jt, Cv, F0 - bF[0], F1 - bF[1], F2 - bF[2], Mo0 - bM[0], Mo1 - bM[1], Mo2 - bM[2])


@kernel
def add_gravity_moment(P, cgm, sgm, gd, gdd, gb0, gb1, gb2, J, Mo0, Mo1, Mo2):
    """Mo + sum m_w s_i x g_b (the wings' weight about O; s_i = the hinge unless the geometry is general)."""
    mw = P[I_MW]
    for iw in range(2):
        if P[I_GEOM_GEN] != 0.0:
            r0, r1, r2, _a, _b, _c, _d, _e, _f = wing_geom(P, iw, cgm, sgm, gd, gdd, J)
        else:
            r0 = P[I_R + 3 * iw]; r1 = P[I_R + 3 * iw + 1]; r2 = P[I_R + 3 * iw + 2]
        sxg0, sxg1, sxg2 = cross(r0, r1, r2, gb0, gb1, gb2)
        Mo0 += mw * sxg0
        Mo1 += mw * sxg1
        Mo2 += mw * sxg2
    return Mo0, Mo1, Mo2


@kernel
def pitch_inertia_terms(P, w0, w1, w2, v0, v1, v2, gamma, gd, gdd, gb0, gb1, gb2):
    """Pitch axis of the solved dynamics, qdot = (M_y,ext + other) / I_eff (the dynamic inverse's terms).

    I_eff (slug ft^2) = 1 / (A^-1)[4,4], the pitch-acceleration response to a pure pitching moment about O;
    other (lbf ft) = I_eff x qdot with no aerodynamic load (gyroscopic / inertia-coupling / flapping-inertia
    terms, plus the weight's moment for g_b != 0; pass g_b = 0 to leave it out).
    """
    Jt = np.empty((3, 3))
    Cv = np.empty(3)
    bF = np.empty(3)
    bM = np.empty(3)
    cgm = math.cos(gamma)
    sgm = math.sin(gamma)
    _system(P, v0, v1, v2, w0, w1, w2, cgm, sgm, gd, gdd, Jt, Cv, bF, bM)
    _a, _b, _c, _d, unit, _f = _solve_system(P, Jt, Cv, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0)
    I_eff = 1.0 / unit
    M = P[I_MTOT]
    J = np.empty((3, 3))
    Mo0, Mo1, Mo2 = add_gravity_moment(P, cgm, sgm, gd, gdd, gb0, gb1, gb2, J, 0.0, 0.0, 0.0)
    _a, _b, _c, _d, qd, _f = _solve_system(P, Jt, Cv, M * gb0 - bF[0], M * gb1 - bF[1], M * gb2 - bF[2],
                                           Mo0 - bM[0], Mo1 - bM[1], Mo2 - bM[2])
    return I_eff, I_eff * qd



@kernel
def quat_to_euler(w, x, y, z):
    """Quaternion (w, x, y, z) -> ZYX Euler angles (phi, theta, psi) (rad); ``kinematics.quat_to_euler``."""
    phi = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    s = 2 * (w * y - z * x)
    theta = math.asin(max(-1.0, min(1.0, s)))
    psi = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return phi, theta, psi


#: the plain-Python form of these kernels (the same code objects; orni_sim.base.kernelkit)
plain = kernel.plain_module()
