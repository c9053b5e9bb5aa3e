"""THE flight-model implementation: every equation of the plant, once (docs/model.md sections 1-5, 7).

The wing strips of Appendix A (with the stall criterion and margin, the held-mask branch and the
``load_application: strips`` arm sums), the Grauer tail of Appendix B, the 3-body Newton-Euler
accelerations, the pitch-axis inertia terms of the dynamic inverse, the 14-state derivative, RK4 with
stall-switch location, the output evaluation and the wing cycle statistics.  The Python API
(``WingMST``, ``FastDynamics``, ``Plant``, ``tail.tail_loads`` ...) only wraps these functions.

One source, run two ways (:mod:`orni_sim.model.backend`):

* ``numba`` (default): every function here is ``@njit(cache=True, fastmath=False)`` (IEEE semantics, no
  reassociation, no parallel).  The compiled code is cached in ``__pycache__`` next to this file (or in
  ``$NUMBA_CACHE_DIR``); numba writes cache files atomically, so concurrent processes may compile and
  load at the same time.
* ``python``: the SAME functions' ``py_func`` -- their code objects, re-bound by :func:`python_module`
  to a namespace in which every kernel name is its plain twin, so a kernel calls plain kernels.  Without
  numba the decorator returns the function itself and this module already is the plain form.
  Tests: the two agree bit for bit (tests/test_model_backend.py).

The independent oracles these functions are tested against live in ``tests/oracles/`` (the general 6x6
Newton-Euler form, the statement-by-statement Appendix A transcription), not here.

Units: thesis US customary (ft, slug, lbf, s, rad); body FRD at the body cg, world NED.

Parameter vector ``P`` (float64) built by :func:`pack_params` (or :func:`pack_wing` / :func:`pack_tail`
for the wing / tail slots alone): the scalar slots ``I_*`` below, then ``NARR`` per-section arrays of
length n (``A_*`` blocks) from offset I_ARR.

State x (14): pos_ned_ft[3], quat_ned_frd[4] (w,x,y,z), vel_body_fts[3], omega_body_radps[3],
flap_phase_rad.  params: (it_rad, tail_roll_rad, cm_alpha_scale, tail_effectiveness, flap_omega_radps).
"""
from __future__ import annotations

import math
import sys
import types

import numpy as np

try:                                   # numba is optional: without it the kernels run as plain Python
    from numba import njit as _njit
    NUMBA_ERROR: "str | None" = None
except ImportError as _e:              # numba (or llvmlite) missing or broken
    _njit = None
    NUMBA_ERROR = str(_e).splitlines()[0] if str(_e) else type(_e).__name__

#: names of the kernels, in definition order (python_module() re-binds each of them)
KERNEL_NAMES: list = []


def kernel(fn):
    """``@njit(cache=True, fastmath=False)`` when numba is importable, else ``fn`` itself (plain Python)."""
    KERNEL_NAMES.append(fn.__name__)
    if _njit is None:
        return fn
    return _njit(cache=True, fastmath=False)(fn)


# ---------------------------------------------------------------- layout of P (scalar slots)
(I_N, I_RHO, I_DY, I_C1, I_C2, I_ARF, I_AR, I_ALPHA0, I_WGAMMA, I_THETA_A, I_THETA_W, I_B0, I_STALL, I_ETA_S,
 I_K_DY_NC, I_SUM_C3Y, I_SUM_C4Y, I_SUM_C, I_MAC_K, I_MOM_FACTOR, I_USE_Q,
 I_T_DENS, I_T_AREA, I_T_CHORD, I_CX0, I_CX_A2, I_CY_AB, I_CZ0, I_CZ_A, I_CZ_B, I_CM0, I_CM0_SCALE, I_CM_A,
 I_CM_AV, I_CM_B, I_CM_B2, I_CN_B, I_MOM_SCALE, I_YAW_ARM, I_CM_SIGN, I_TAIL_K,
 I_MB, I_MW, I_MTOT, I_G, I_DGAMMA, I_AERO, I_RHO_NZ, I_GEOM_GEN, I_ARMS,
 I_CMA_ABOUT, I_CMA_REF) = range(52)
# I_G: the acceleration the weight gives the inertial mass, W / m (ft/s^2; Aircraft.weight_accel_fts2)
# I_CMA_ABOUT: 1.0 when a Cm_alpha failure acts about I_CMA_REF, the trim's cycle-mean alpha (rad; set
# by Plant.reset), 0.0 when it scales the whole alpha_body term (tail.cm_alpha_error)
I_JB = 52      # 9 values, row-major, body inertia about the body cg (slug ft^2)
I_JW = 61      # 9 values, wing inertia about the wing cg, wing axes (slug ft^2)
I_R = 70       # hinge port (3), hinge starboard (3) (ft)
I_RHOV = 76    # wing cg offset port (3), starboard (3) (ft)
I_ARR = 82     # start of the per-section arrays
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

# ---------------------------------------------------------------- the wing cache (``wc``, step_eval_cached)
# The output evaluation at the end of a control step and the first RK4 stage of the next one evaluate the
# wing at the SAME state (the tail command, Cm_alpha and tail effectiveness act on the tail only), so the
# lane loop keeps the output evaluation's wing results and the next step takes them instead of evaluating
# the wing strips and the stall margins again: the same values, one wing evaluation less per step.
WC_VALID = 0      # 1.0: the entries below belong to the state WC_X and omega WC_OM
WC_X = 1          # 14: the state they were evaluated at (compared bit for bit)
WC_OM = 15        # flap rate (rad/s)
WC_WING = 16      # lift, side, thrust, moment (wing_loads), yL, yT (strip_first_moments) (6)
WC_MARG = 22      # n: the stall margins (rad, stall_margin's), then n: the criterion's flags (1.0 attached)


@kernel
def wing_cache_size(n):
    """Length of the ``wc`` array for n sections (an integer)."""
    return WC_MARG + 2 * n


# rows of wing_cycle()'s output
(C_PHASE, C_LIFT, C_THRUST, C_MOMENT, C_GAMMA, C_ATTACHED) = range(6)
N_CYCLE = 6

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


# ================================================================= wing (Appendix A)
@kernel
def _wing_instant(P, U, alpha_b, phase, omega):
    """:func:`_wing_instant_sc` at flap phase ``phase`` (rad)."""
    return _wing_instant_sc(P, U, alpha_b, math.sin(phase), math.cos(phase), omega)


@kernel
def _wing_instant_sc(P, U, alpha_b, s, co, omega):
    """The strip-independent factors of Appendix A at one instant (shared by the loads and the stall margin).

    Returns (a_h, a_hdd, a_dt, a_td, a_tdd, tbq, theta_bar, k_s, g_s, downwash, arfi, crit_s, co):
    hDot = a_h y, hDotDot = a_hdd y, dTheta = a_dt y, ThetaDot = a_td y, ThetaDotDot = a_tdd y,
    q' = dTheta + tbq, k = k_s c, c G'/(2 U k) = g_s c / z, alpha' = arfi (F' aU + ...) - downwash,
    criterion = alpha' + theta_bar - crit_s c ThetaDot, co = cos(phase); ``s``, ``co``: sin, cos of the
    flap phase (the derivative shares them with the flap kinematics: the same values, computed once).
    """
    G = P[I_WGAMMA]
    b0 = P[I_B0]
    w2 = omega * omega
    theta_a = P[I_THETA_A]
    theta_bar = theta_a + P[I_THETA_W] + alpha_b
    a_h = omega * G * s
    a_hdd = w2 * G * co
    a_dt = -b0 * s
    a_td = -omega * b0 * co
    a_tdd = w2 * b0 * s
    tbq = theta_bar - theta_a
    invU = 1.0 / U
    C1 = P[I_C1]
    C2 = P[I_C2]
    k_s = 0.5 * omega * invU
    g_s = -C1 * C2 * 0.5 * invU
    downwash = 2.0 * (P[I_ALPHA0] + theta_bar) / (2.0 + P[I_AR])
    arfi = P[I_ARF] * invU
    crit_s = 0.75 * invU
    return a_h, a_hdd, a_dt, a_td, a_tdd, tbq, theta_bar, k_s, g_s, downwash, arfi, crit_s, co


@kernel
def _strip_flow(P, i, U, q_radps, inst):
    """Section i: plunge/pitch motion, relative angle of attack alpha' + theta_bar and the stall criterion.

    ``inst`` is :func:`_wing_instant`'s tuple.  Returns (crit, apt, TDP, dTheta, ThetaDD, hcq, hsq, adU):
    crit = the Appendix A criterion (rad; attached iff crit <= stall angle), apt = alpha' + theta_bar,
    TDP = ThetaDot (+ q with ``pitch_rate_in_aero``), hcq / hsq = hDot cos q' / hDot sin q',
    adU = U alphaDot.
    """
    a_h, a_hdd, a_dt, a_td, a_tdd, tbq, theta_bar, k_s, g_s, downwash, arfi, crit_s, co = inst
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
def wing_loads(P, U, alpha_b, phase, omega, q_radps, mask, use_mask, dL, dT):
    """ONE wing at one instant -> (lift_lbf, side_lbf, thrust_lbf, moment_lbf_ft): :func:`_wing_loads_sc`
    at flap phase ``phase`` (rad), without the stall margins."""
    return _wing_loads_sc(P, U, alpha_b, math.sin(phase), math.cos(phase), omega, q_radps, mask, use_mask, dL, dT,
                          dL[0:0], 0.0, 0.0, 0.0)


@kernel
def _wing_loads_sc(P, U, alpha_b, sph, cph, omega, q_radps, mask, use_mask, dL, dT, marg, cgam, sgam, have_gam):
    """ONE wing at one instant -> (lift_lbf, side_lbf, thrust_lbf, moment_lbf_ft).

    lift = cos(gamma) sum dL (vertical part, + up), side = sin(gamma) sum dL (inboard dihedral component),
    thrust = sum dT (+ forward), moment = this wing's share of moment_wings x Appendix A dM_t (+ nose up).
    ``use_mask`` (float flag, != 0: yes; floats are never numba literals, so one specialisation): take
    attached/separated from ``mask`` (bool[n]) instead of the Appendix A criterion; without it the
    criterion's flags are written INTO ``mask``.
    ``dL``, ``dT``: work arrays (n) that receive the section lift/thrust (lbf).  ``marg``: empty, or n
    values that receive the stall margins (rad; :func:`stall_margin`'s values, the same operations).
    ``sph``, ``cph``: sin, cos of the flap phase; ``have_gam`` (float flag) != 0: ``cgam``, ``sgam`` are
    cos, sin of this wing's flap angle P[I_WGAMMA] cos(phase) (the caller computed them for the same angle).
    """
    n = int(P[I_N])
    o = I_ARR
    want_marg = marg.shape[0] > 0
    inst = _wing_instant_sc(P, U, alpha_b, sph, cph, omega)
    a_td = inst[3]
    a_tdd = inst[4]
    theta_bar = inst[6]
    co = inst[12]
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
        gam = P[I_WGAMMA] * co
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
    inst = _wing_instant(P, U, alpha_b, phase, omega)
    return _strip_flow(P, i, U, q_radps, inst)[0] - P[I_STALL]


@kernel
def stall_margin(P, U, alpha_b, phase, omega, q_radps, out):
    """All sections' stall margins (rad) into out[n]."""
    n = int(P[I_N])
    inst = _wing_instant(P, U, alpha_b, phase, omega)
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
def strip_arm_moment(yL, yT, gamma, alpha_b, sy):
    """Moment (lbf ft, body FRD, about the hinge) of one wing's strip forces at their own positions.

    Strip i sits at ``R_x(+-gamma) (0, sy y_i, 0)`` from the hinge (``sy`` = -1 port, +1 starboard; both
    tips rise for gamma > 0, so its z is -y_i sin(gamma)); its force in body axes is
    ``(dT_i cos a + cos(gamma) dL_i sin a, -sy sin(gamma) dL_i, dT_i sin a - cos(gamma) dL_i cos a)``
    (the dihedral side force points inboard).  Summing r_i x F_i needs only ``yL = sum y_i dL_i`` and
    ``yT = sum y_i dT_i``.  Pitch: thrust on a raised wing acts above the cg -> nose down.
    """
    return _arm_moment_cs(yL, yT, math.cos(gamma), math.sin(gamma), math.cos(alpha_b), math.sin(alpha_b), sy)


@kernel
def _arm_moment_cs(yL, yT, cg, sg, ca, sa, sy):
    """:func:`strip_arm_moment` from cos, sin of gamma (cg, sg) and of alpha_b (ca, sa)."""
    fx = ca * yT + cg * sa * yL
    return sy * (cg * sa * yT - (cg * cg * ca + sg * sg) * yL), -sg * fx, -sy * (cg * fx)


@kernel
def wing_body_force(lift, side, thrust, alpha_b, sign):
    """One wing's body-FRD force (lbf) from its wind-axis lift/thrust and dihedral side force.

    thrust along the flight path (cos a, 0, sin a) + lift perpendicular, up (sin a, 0, -cos a)
    + sign*side along +y (sign +1 port, -1 starboard).
    """
    return _body_force_cs(lift, side, thrust, math.cos(alpha_b), math.sin(alpha_b), sign)


@kernel
def _body_force_cs(lift, side, thrust, ca, sa, sign):
    """:func:`wing_body_force` from cos, sin of alpha_b (ca, sa)."""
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
        lift, side, thrust, mom = wing_loads(P, U, alpha_b, ph, omega, 0.0, mask, 0.0, dL, dT)
        na = 0
        for i in range(n):
            if mask[i]:
                na += 1
        out[C_PHASE, j] = ph
        out[C_LIFT, j] = 2.0 * lift
        out[C_THRUST, j] = 2.0 * thrust
        out[C_MOMENT, j] = 2.0 * mom
        out[C_GAMMA, j] = G * math.cos(ph)
        out[C_ATTACHED, j] = na / n


@kernel
def flap_kinematics(G, phase, omega):
    """(gamma, gamma_dot, gamma_ddot) (rad, rad/s, rad/s^2) of gamma = G cos(phase), phase_dot = omega."""
    return _flap_kinematics_cs(G, math.cos(phase), math.sin(phase), omega)


@kernel
def _flap_kinematics_cs(G, c, s, omega):
    """:func:`flap_kinematics` from c = cos(phase), s = sin(phase)."""
    return G * c, -G * omega * s, -omega * omega * G * c


# ================================================================= tail (Appendix B)
@kernel
def tail_cm_slope(P, V):
    """dCm/d(alpha_t) (1/rad) at airspeed V (ft/s): cm_alpha + cm_alpha_v V ("original"), negated ("changed")."""
    slope = P[I_CM_A] + P[I_CM_AV] * V
    if P[I_CM_SIGN] < 0.0:
        slope = -slope
    return slope


@kernel
def tail_pitch_moment(P, V, alpha_rad, beta_rad, it_rad, cm_alpha_scale, tail_effectiveness):
    """(M lbf ft, dM/di_t lbf ft/rad) of the tail at airspeed V; M is affine in i_t.

    The Cm_alpha failure s_A scales the alpha_body term: the whole of it, or (``I_CMA_ABOUT``) its
    departure from the trim alpha a_0, s_A alpha + (1 - s_A) a_0, which is alpha itself at a_0."""
    qSc = 0.5 * P[I_T_DENS] * V * V * P[I_T_AREA] * P[I_T_CHORD]
    slope = tail_cm_slope(P, V)
    kB = P[I_TAIL_K] * tail_effectiveness
    a_eff = cm_alpha_scale * alpha_rad
    if P[I_CMA_ABOUT] != 0.0:
        a_eff = a_eff + (1.0 - cm_alpha_scale) * P[I_CMA_REF]
    cm = (P[I_CM0] * P[I_CM0_SCALE] + slope * (a_eff + kB * it_rad)
          + P[I_CM_B] * beta_rad + P[I_CM_B2] * beta_rad * beta_rad)
    return P[I_MOM_SCALE] * qSc * cm, P[I_MOM_SCALE] * qSc * slope * kB


@kernel
def tail_loads(P, u, v, w, alpha_rad, beta_rad, it_rad, roll_rad, cm_alpha_scale, tail_effectiveness):
    """Tail (Fx, Fy, Fz) lbf FRD and (M, N) lbf ft about the cg (L = 0); beta from v/V (beta_rad if V = 0)."""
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
    M, _dM = tail_pitch_moment(P, V, alpha_rad, beta, it_rad, cm_alpha_scale, tail_effectiveness)
    N = P[I_MOM_SCALE] * qSc * P[I_CN_B] * beta + P[I_YAW_ARM] * Fy
    return X, Fy, Fz, M, N


# ================================================================= multibody (docs/model.md section 4)
@kernel
def _cross(a0, a1, a2, b0, b1, b2):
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
def wing_geom(P, i, gamma, gd, gdd, J):
    """Wing i (0 port, 1 starboard): s, s', s'' (ft, ft/s, ft/s^2, body axes) and J (3x3 into ``J``)."""
    return _wing_geom_cs(P, i, math.cos(gamma), math.sin(gamma), gd, gdd, J)


@kernel
def _wing_geom_cs(P, i, c, sn, gd, gdd, J):
    """:func:`wing_geom` from c = cos(gamma), sn = sin(gamma)."""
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
def _system(P, v0, v1, v2, w0, w1, w2, gamma, gd, gdd, Jt, Cv, bF, bM):
    """:func:`_system_cs` at flap angle gamma (rad)."""
    _system_cs(P, v0, v1, v2, w0, w1, w2, math.cos(gamma), math.sin(gamma), gd, gdd, Jt, Cv, bF, bM)


@kernel
def _system_cs(P, v0, v1, v2, w0, w1, w2, cgm, sgm, gd, gdd, Jt, Cv, bF, bM):
    """The 6x6 system [[M I, -C], [C, J]] [vdot; wdot] = [F - bF; M_O - bM] (docs/model.md section 4).

    Fills Jt (3x3) = J_b + sum (J_i - m_i [s_i]x^2), Cv (3) = sum m_i s_i (C = [Cv]x) and the bias
    terms bF (3), bM (3).  (Scalar arithmetic rather than 3-vectors: the same operations, and as plain
    Python much faster than numpy element access.)
    """
    M = P[I_MTOT]
    mw = P[I_MW]
    wxv0, wxv1, wxv2 = _cross(w0, w1, w2, v0, v1, v2)
    Jb = P[I_JB:I_JB + 9]
    Jbw0 = Jb[0] * w0 + Jb[1] * w1 + Jb[2] * w2
    Jbw1 = Jb[3] * w0 + Jb[4] * w1 + Jb[5] * w2
    Jbw2 = Jb[6] * w0 + Jb[7] * w1 + Jb[8] * w2
    bM0, bM1, bM2 = _cross(w0, w1, w2, Jbw0, Jbw1, Jbw2)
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
        s0, s1, s2, sd0, sd1, sd2, sdd0, sdd1, sdd2 = _wing_geom_cs(P, iw, cgm, sgm, gd, gdd, J)
        j00 = J[0, 0]; j01 = J[0, 1]; j02 = J[0, 2]
        j10 = J[1, 0]; j11 = J[1, 1]; j12 = J[1, 2]
        j20 = J[2, 0]; j21 = J[2, 1]; j22 = J[2, 2]
        wxs0, wxs1, wxs2 = _cross(w0, w1, w2, s0, s1, s2)
        wxwxs0, wxwxs1, wxwxs2 = _cross(w0, w1, w2, wxs0, wxs1, wxs2)
        wxsd0, wxsd1, wxsd2 = _cross(w0, w1, w2, sd0, sd1, sd2)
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
        wxJwi0, wxJwi1, wxJwi2 = _cross(w0, w1, w2, Jwi0, Jwi1, Jwi2)
        sxa0, sxa1, sxa2 = _cross(s0, s1, s2, wxv0 + ar0, wxv1 + ar1, wxv2 + ar2)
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
    CFp0, CFp1, CFp2 = _cross(c0, c1, c2, Fp0, Fp1, Fp2)
    wd0, wd1, wd2 = _solve3(S, Mp0 - CFp0 / M, Mp1 - CFp1 / M, Mp2 - CFp2 / M)
    Cw0, Cw1, Cw2 = _cross(c0, c1, c2, wd0, wd1, wd2)
    return (Fp0 + Cw0) / M, (Fp1 + Cw1) / M, (Fp2 + Cw2) / M, wd0, wd1, wd2


@kernel
def accelerations(P, v0, v1, v2, w0, w1, w2, gamma, gd, gdd, F0, F1, F2, Mo0, Mo1, Mo2):
    """(vdot[3], wdot[3]) for total external force F (lbf) and moment about O Mo (lbf ft)."""
    return _accelerations_cs(P, v0, v1, v2, w0, w1, w2, math.cos(gamma), math.sin(gamma), gd, gdd,
                             F0, F1, F2, Mo0, Mo1, Mo2)


@kernel
def _accelerations_cs(P, v0, v1, v2, w0, w1, w2, cgm, sgm, gd, gdd, F0, F1, F2, Mo0, Mo1, Mo2):
    """:func:`accelerations` from cos, sin of the flap angle (cgm, sgm)."""
    Jt = np.empty((3, 3))
    Cv = np.empty(3)
    bF = np.empty(3)
    bM = np.empty(3)
    _system_cs(P, v0, v1, v2, w0, w1, w2, cgm, sgm, gd, gdd, Jt, Cv, bF, bM)
    return _solve_system(P, Jt, Cv, F0 - bF[0], F1 - bF[1], F2 - bF[2], Mo0 - bM[0], Mo1 - bM[1], Mo2 - bM[2])


@kernel
def _add_gravity_moment(P, gamma, gd, gdd, gb0, gb1, gb2, J, Mo0, Mo1, Mo2):
    """Mo + sum m_w s_i x g_b (the wings' weight about O; s_i = the hinge unless the geometry is general)."""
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
    _system(P, v0, v1, v2, w0, w1, w2, gamma, gd, gdd, Jt, Cv, bF, bM)
    _a, _b, _c, _d, unit, _f = _solve_system(P, Jt, Cv, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0)
    I_eff = 1.0 / unit
    M = P[I_MTOT]
    J = np.empty((3, 3))
    Mo0, Mo1, Mo2 = _add_gravity_moment(P, gamma, gd, gdd, gb0, gb1, gb2, J, 0.0, 0.0, 0.0)
    _a, _b, _c, _d, qd, _f = _solve_system(P, Jt, Cv, M * gb0 - bF[0], M * gb1 - bF[1], M * gb2 - bF[2],
                                           Mo0 - bM[0], Mo1 - bM[1], Mo2 - bM[2])
    return I_eff, I_eff * qd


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
    gamma, gd, gdd = _flap_kinematics_cs(G, cph, sph, om)
    cgm = math.cos(gamma)
    sgm = math.sin(gamma)
    same_gam = 1.0 if P[I_WGAMMA] == G else 0.0
    qw = x[3]
    qx = x[4]
    qy = x[5]
    qz = x[6]
    gb0, gb1, gb2 = gravity_body(qw, qx, qy, qz, P[I_G])
    J = np.empty((3, 3))
    rho_nz = P[I_RHO_NZ] != 0.0
    sp0 = P[I_R]; sp1 = P[I_R + 1]; sp2 = P[I_R + 2]
    ss0 = P[I_R + 3]; ss1 = P[I_R + 4]; ss2 = P[I_R + 5]
    arms = P[I_ARMS] != 0.0
    if rho_nz and not arms:
        # load_application "hinge": each wing's resultant at its cg
        for iw in range(2):
            t0, t1, t2, _a, _b, _c, _d, _e, _f = _wing_geom_cs(P, iw, cgm, sgm, 0.0, 0.0, J)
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
            lift = wc[WC_WING]; side = wc[WC_WING + 1]; thrust = wc[WC_WING + 2]; mom = wc[WC_WING + 3]
            yL = wc[WC_WING + 4]; yT = wc[WC_WING + 5]
        else:
            n = int(P[I_N])
            fill = wmode == 1.0
            marg = wc[WC_MARG:WC_MARG + n] if fill else dL[0:0]
            lift, side, thrust, mom = _wing_loads_sc(P, V, alpha, sph, cph, om, x[11], mask, use_mask, dL, dT,
                                                     marg, cgm, sgm, same_gam)
            if arms:
                yL, yT = strip_first_moments(P, dL, dT)
            if fill:
                for i in range(n):
                    wc[WC_MARG + n + i] = 1.0 if mask[i] else 0.0
                wc[WC_WING] = lift; wc[WC_WING + 1] = side; wc[WC_WING + 2] = thrust; wc[WC_WING + 3] = mom
                wc[WC_WING + 4] = yL; wc[WC_WING + 5] = yT
                for i in range(14):
                    wc[WC_X + i] = x[i]
                wc[WC_OM] = om
                wc[WC_VALID] = 1.0
        ca = math.cos(alpha)
        sa = math.sin(alpha)
        Fp0, Fp1, Fp2 = _body_force_cs(lift, side, thrust, ca, sa, 1.0)
        Fs0, Fs1, Fs2 = Fp0, -Fp1, Fp2
        Ft0, Ft1, Ft2, Mt1, Mt2 = tail_loads(P, u, v, w, alpha, beta, it, troll, sA, sB)
        Mt0 = 0.0
    else:
        if wmode == 1.0:
            wc[WC_VALID] = 0.0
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
        # load_application "strips": every strip's force at its own position; port sy = -1, starboard +1
        a0, a1, a2 = _arm_moment_cs(yL, yT, cgm, sgm, ca, sa, -1.0)
        Mp0 = Mp0 + a0
        Mp1 = Mp1 + a1
        Mp2 = Mp2 + a2
        a0, a1, a2 = _arm_moment_cs(yL, yT, cgm, sgm, ca, sa, 1.0)
        Ms0 = Ms0 + a0
        Ms1 = Ms1 + a1
        Ms2 = Ms2 + a2
    M = P[I_MTOT]
    F0 = Fp0 + Fs0 + Ft0 + M * gb0
    F1 = Fp1 + Fs1 + Ft1 + M * gb1
    F2 = Fp2 + Fs2 + Ft2 + M * gb2
    Mo0, Mo1, Mo2 = _add_gravity_moment(P, gamma, gd, gdd, gb0, gb1, gb2, J,
                                        Mp0 + Ms0 + Mt0, Mp1 + Ms1 + Mt1, Mp2 + Ms2 + Mt2)
    vd0, vd1, vd2, wd0, wd1, wd2 = _accelerations_cs(P, u, v, w, x[10], x[11], x[12], cgm, sgm, gd, gdd,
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
    return stall_margin_one(P, sec, V, math.atan2(w, u), xs[13] + tau * k1[13], k1[13], xs[11] + tau * k1[11])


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
                    stall_margin(P, V, al, xs[13], om, xs[11], m0)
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
                stall_margin(P, Ve, ale, phe, k1[13], qe, m1)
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


# ================================================================= attitude and the actuator rule
@kernel
def quat_to_euler(w, x, y, z):
    """Quaternion (w, x, y, z) -> ZYX Euler angles (phi, theta, psi) (rad); ``kinematics.quat_to_euler``."""
    phi = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    s = 2 * (w * y - z * x)
    theta = math.asin(max(-1.0, min(1.0, s)))
    psi = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return phi, theta, psi


@kernel
def command_within_limits(it_rad, roll_rad, pitch_min_rad, pitch_max_rad, roll_limit_rad):
    """The actuator rule (``tail.command_within_limits``): a command ON a limit is accepted, one beyond
    it (or NaN / inf) is rejected.  Angles in rad."""
    return (math.isfinite(it_rad) and math.isfinite(roll_rad)
            and pitch_min_rad <= it_rad <= pitch_max_rad and abs(roll_rad) <= roll_limit_rad)


# ================================================================= parameter vector (plain Python)
def pack_wing(wing, air, P=None) -> np.ndarray:
    """Fill the wing slots of P (layout ``I_*`` / ``A_*``) from ``WingParams`` and ``AirParams``.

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
    sc = {
        I_N: n, I_RHO: rho, I_DY: dy,
        I_C1: 0.5 * AR / (2.32 + AR), I_C2: 0.181 + 0.772 / AR, I_ARF: AR / (2.0 + AR), I_AR: AR,
        I_ALPHA0: wing.alpha0_rad, I_WGAMMA: wing.flap_amplitude_rad, I_THETA_A: wing.flap_axis_pitch_rad,
        I_THETA_W: wing.chord_pitch_rad, I_B0: wing.dynamic_twist_deg_per_ft * (_PI / 180.0),   # rad/ft
        I_STALL: wing.stall_angle_rad, I_ETA_S: wing.eta_s,
        I_K_DY_NC: rho * _PI * dy,              # dNc = rho U V 2pi(..) c dy/2 = (rho pi dy) U V c (..)
        # sum(dMa) in closed form (ThetaDot, ThetaDotDot are const * y), sum(dMac)
        I_SUM_C3Y: float(np.sum(c ** 3 * y)), I_SUM_C4Y: float(np.sum(c ** 4 * y)), I_SUM_C: float(np.sum(c)),
        I_MAC_K: wing.cmac * rho * wing.surface_area_ft2 / 2.0,
        I_MOM_FACTOR: wing.moment_wings / 2.0,  # per-wing share of moment_wings x dM_t
        I_USE_Q: 1.0 if wing.pitch_rate_in_aero else 0.0,
    }
    for k, v in sc.items():
        P[k] = v
    arrays = ((A_Y, y), (A_C, c), (A_C075, 0.75 * c), (A_C05, 0.5 * c), (A_C025, 0.25 * c),
              (A_LOG10CNU, np.log10(c / air.kinematic_viscosity_ft2_s)),
              (A_NA_C, rho * _PI * dy / 4.0 * c * c),               # dNa = rho pi c^2 vDot dy / 4
              (A_CS_C, wing.crossflow_drag_coeff * rho * dy / 2.0 * c),
              (A_DF_C, rho * dy / 2.0 * c))
    for k, arr in arrays:
        P[I_ARR + k * n:I_ARR + (k + 1) * n] = arr
    return P


def pack_tail(tp, P=None) -> np.ndarray:
    """Fill the tail slots of P from ``TailParams``; returns P (a new vector of size I_ARR if None)."""
    if P is None:
        P = np.zeros(I_ARR)
    sc = {
        I_T_DENS: tp.density_slug_ft3, I_T_AREA: tp.ref_area_ft2, I_T_CHORD: tp.ref_chord_ft,
        I_CX0: tp.cx0, I_CX_A2: tp.cx_alpha2, I_CY_AB: tp.cy_alpha_beta, I_CZ0: tp.cz0,
        I_CZ_A: tp.cz_alpha, I_CZ_B: tp.cz_beta, I_CM0: tp.cm0, I_CM0_SCALE: tp.cm0_scale,
        I_CM_A: tp.cm_alpha, I_CM_AV: tp.cm_alpha_v_per_fts, I_CM_B: tp.cm_beta, I_CM_B2: tp.cm_beta2,
        I_CN_B: tp.cn_beta, I_MOM_SCALE: tp.moment_scale, I_YAW_ARM: tp.yaw_arm_ft,
        I_CM_SIGN: 1.0 if tp.cm_form == "original" else -1.0, I_TAIL_K: tp.tail_angle_gain,
        I_CMA_ABOUT: 1.0 if tp.cm_alpha_error == "about_trim" else 0.0, I_CMA_REF: 0.0,
    }
    for k, v in sc.items():
        P[k] = v
    return P


def pack_params(ac, *, aero: bool = True, gravity: bool = True, flapping: bool = True) -> np.ndarray:
    """The whole parameter vector P of an ``Aircraft``; ``aero``, ``gravity``, ``flapping`` switch parts off."""
    P = pack_wing(ac.wing, ac.air)
    pack_tail(ac.tail, P)
    m = ac.mass
    rho = (m.wing_cg_port_ft, m.wing_cg_stbd_ft)
    r = (m.hinge_port_ft, m.hinge_stbd_ft)
    P[I_MB] = m.body_slug
    P[I_MW] = m.wing_slug
    P[I_MTOT] = m.body_slug + 2.0 * m.wing_slug
    P[I_G] = ac.weight_accel_fts2 if gravity else 0.0
    P[I_DGAMMA] = ac.wing.flap_amplitude_rad if flapping else 0.0
    P[I_AERO] = 1.0 if aero else 0.0
    rho_nz = tuple(rho[0]) != (0.0, 0.0, 0.0) or tuple(rho[1]) != (0.0, 0.0, 0.0)
    P[I_RHO_NZ] = 1.0 if rho_nz else 0.0
    gen = rho_nz or r[0][0] != -r[1][0] or r[0][1] != -r[1][1] or r[0][2] != -r[1][2]
    P[I_GEOM_GEN] = 1.0 if gen else 0.0
    P[I_ARMS] = 1.0 if ac.wing.load_application == "strips" else 0.0   # strip forces at their own positions
    P[I_JB:I_JB + 9] = np.array(m.body_inertia_slug_ft2, dtype=float).reshape(9)
    P[I_JW:I_JW + 9] = np.array(m.wing_inertia_slug_ft2, dtype=float).reshape(9)
    P[I_R:I_R + 6] = np.array(r, dtype=float).reshape(6)
    P[I_RHOV:I_RHOV + 6] = np.array(rho, dtype=float).reshape(6)
    return P


# ================================================================= the same kernels as plain Python
_PYTHON_MODULE = None


def python_module():
    """This module with every kernel as plain Python (the ``python`` backend).

    Without numba the kernels already are plain functions: this module itself.  With numba, a module
    object whose kernels are ``types.FunctionType(k.py_func.__code__, <its own globals>)``: the same code
    objects, with every kernel name in their globals bound to the plain twin, so a plain kernel calls
    plain kernels (a bare ``k.py_func`` would call the compiled callees).
    """
    global _PYTHON_MODULE
    if _PYTHON_MODULE is None:
        if _njit is None:
            _PYTHON_MODULE = sys.modules[__name__]
        else:
            mod = types.ModuleType(__name__ + "[python]", __doc__)
            g = mod.__dict__
            g.update({k: v for k, v in globals().items() if k not in ("__name__", "__doc__", "__spec__")})
            for name in KERNEL_NAMES:
                f = globals()[name].py_func
                g[name] = types.FunctionType(f.__code__, g, f.__name__, f.__defaults__, f.__closure__)
            _PYTHON_MODULE = mod
    return _PYTHON_MODULE
