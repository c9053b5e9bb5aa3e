"""THE controller and pilot implementation: every per-step equation of the MRAC and the pilot, once.

Reference model (eq 76-78), PI with anti-windup (eq 79-80), PD with its derivative forms (eq 79a),
the Adaptive Bias Corrector with its options (eq 82-83), the dynamic inverse with the mid-step
prediction, the rigid / multibody inertia terms, the authority guard and the rate and angle limits
(eq 81), the lateral PI, the MRAC step that chains them, and the pilot command.  The classes of
``orni_control.core`` (``ReferenceModel``, ``PIController``, ``PDController``, ``AdaptiveBiasCorrector``,
``DynamicInverse``, ``LateralPI``, ``MRAC``, the pilots) only pack parameters and call these functions;
the lane loop (``orni._lane_kernels``) calls :func:`mrac_step` and :func:`pilot_command` compiled.

One source, run two ways (``orni_sim.base.kernelkit``, as the flight model): ``njit(cache=True,
fastmath=False)`` when numba is importable, and :func:`kernels` ``("python")`` -- the same functions'
code objects as plain Python, calling the flight model's plain kernels (the nominal tail moment, the
multibody pitch inertia) through the alias ``_sk``.

Units: thesis units (ft, slug, lbf, s, rad), body FRD (nose-up q > 0).

Flat arrays (float64; flags are 0.0 / 1.0):

* ``cp`` -- parameters, layout ``CP_*``, built once by ``orni_control.core.mrac.pack_controller``;
* ``cs`` -- state, layout ``CS_*`` (the parts' attributes are views of it);
* ``inp`` -- the controller input of one step, layout ``IN_*`` (``mrac.ControllerInput``'s fields);
* ``st`` -- the step's status, layout ``ST_*`` (``mrac.ControllerStatus``'s numbers);
* ``Pc`` -- the NOMINAL flight-model parameter vector (``orni_sim.model._kernels.pack_params`` of the
  controller's aircraft): the tail model the inverse inverts and the multibody inertia;
* pilot ``pp`` (layout ``PP_*``) and ``tab`` (2 x n: times, commands of a CSV pilot).
"""
from __future__ import annotations

import math
import sys

import numpy as np

from orni_sim.base.kernelkit import KernelSet
from orni_sim.model import kernels as _sk
from orni_sim.model.backend import kernels as _physics_kernels, resolve_backend

kernel = KernelSet(__name__, __file__, depends_on=(_sk,))

# ---------------------------------------------------------------- codes
#: PD derivative sources (index = code; ``pid.DERIVATIVE_SOURCES``)
SRC_MEASURED_ACCEL, SRC_DIFFERENCE, SRC_MEASUREMENT, SRC_IMPLICIT = range(4)
#: pilot kinds (``pilot.*.kind``)
PILOT_NONE, PILOT_DOUBLET, PILOT_STEP, PILOT_RAMP, PILOT_CSV = range(5)

# ---------------------------------------------------------------- cp: parameters
(CP_DT, CP_MODE_PD, CP_FEEDBACK, CP_DESIRED_ERROR,
 CP_REF_OMEGA, CP_REF_A,
 CP_PI_KP, CP_PI_KI, CP_PI_ANTI_WINDUP,
 CP_PD_KP, CP_PD_KD, CP_PD_SOURCE, CP_PD_B,
 CP_ABC_ENABLED, CP_ABC_ETA, CP_ABC_STEP_GAIN, CP_ABC_DEAD_ZONE, CP_ABC_SIGMA, CP_ABC_LIMIT, CP_ABC_ANTI_WINDUP,
 CP_LAT_ENABLED, CP_LAT_KP, CP_LAT_KI, CP_LAT_KR, CP_LAT_LIMIT, CP_LAT_BETA_REF) = range(26)
CP_INV = 26           # the dynamic inverse's parameters, layout IP_* (``DynamicInverse`` owns such a block)
(IP_MIN, IP_MAX, IP_RATE_MAX, IP_FLOOR, IP_COUPLING, IP_MULTIBODY, IP_PREDICT, IP_DESIGN_SIGN,
 IP_IB_XX, IP_IB_YY, IP_IB_ZZ, IP_IW_XX, IP_IW_YY, IP_IW_ZZ, IP_PAR_YY, IP_PAR_XX, IP_PAR_ZZ) = range(17)
N_IP = 17
N_CP = CP_INV + N_IP

# ---------------------------------------------------------------- cs: state
(CS_REF_QM,
 CS_PI_INTEGRAL, CS_PI_FREEZE,
 CS_PD_E_PREV, CS_PD_HAS_E_PREV, CS_PD_Y, CS_PD_HAS_Y,
 CS_ABC_U, CS_ABC_LIMITED,
 CS_LAT_INTEGRAL, CS_LAT_SATURATED, CS_LAT_ERROR,
 CS_V_PREV, CS_HAS_V_PREV, CS_UAD_PREV, CS_IT_PREV, CS_HAS_IT_PREV, CS_SAT_SIGN) = range(18)
CS_INV = 18           # the dynamic inverse's state, layout IS_*
IS_HAS_PREV = 0
IS_PREV = 1           # 6: airspeed, alpha, beta, wing moment, flap angle, flap rate of the previous sample
N_IS = 7
N_CS = CS_INV + N_IS
#: each part's slice of cs (a part's state attributes are views of it)
CS_PI, N_CS_PI = CS_PI_INTEGRAL, 2
CS_PD, N_CS_PD = CS_PD_E_PREV, 4
CS_ABC, N_CS_ABC = CS_ABC_U, 2
CS_LAT, N_CS_LAT = CS_LAT_INTEGRAL, 3

# ---------------------------------------------------------------- inp: the controller input
(IN_STEP, IN_T, IN_U, IN_V, IN_W, IN_P, IN_Q, IN_R, IN_PDOT, IN_QDOT, IN_RDOT, IN_PHI, IN_THETA, IN_PSI,
 IN_AIRSPEED, IN_ALPHA, IN_BETA, IN_FLAP, IN_FLAP_RATE, IN_FLAP_PHASE, IN_FLAP_FREQ,
 IN_MPORT_X, IN_MPORT_Y, IN_MPORT_Z, IN_MSTBD_X, IN_MSTBD_Y, IN_MSTBD_Z, IN_MTAIL_X, IN_MTAIL_Y, IN_MTAIL_Z,
 IN_IT, IN_ROLL) = range(32)
N_IN = 32

# ---------------------------------------------------------------- st: the status of a step
(ST_Q_CMD, ST_Q_M, ST_QDOT_M, ST_Q, ST_U_PID, ST_U_AD, ST_V, ST_E, ST_E_M, ST_EFFECTIVENESS,
 ST_IT_CMD, ST_ROLL_CMD, ST_SIDESLIP_ERROR,
 ST_SATURATED, ST_RATE_LIMITED, ST_ROLL_SATURATED, ST_GUARD, ST_ABC_LIMITED,
 ST_IT_UNLIMITED, ST_M_REQ, ST_IYY, ST_SAT_DIR) = range(22)
N_ST = 22

# ---------------------------------------------------------------- pilot parameters
(PP_KIND, PP_AMPLITUDE, PP_START, PP_HALF, PP_SLOPE, PP_END, PP_HOLD, PP_N) = range(8)
N_PP = 8


# ================================================================= the parts
@kernel
def reference_step(omega_radps, a, q_m_radps, q_cmd_radps):
    """Reference model (eq 76-78, exact ZOH): (dq_m/dt at this sample (rad/s^2), q_m of the next sample)."""
    qdot_m = omega_radps * (q_cmd_radps - q_m_radps)
    q_next = a * q_m_radps + (1.0 - a) * q_cmd_radps
    return qdot_m, q_next


@kernel
def pi_step(kp, ki, dt_s, integral_rad, freeze, e_radps):
    """PI (eq 79-80): u = Kp e + Ki I, I[k] = I[k-1] + e[k] dt unless frozen -> (u rad/s^2, I rad)."""
    if freeze == 0.0:
        integral_rad = integral_rad + e_radps * dt_s
    return kp * e_radps + ki * integral_rad, integral_rad


@kernel
def pd_step(kp, kd, dt_s, source, b, e_prev, has_e_prev, y_prev, has_y, e_radps, qdot_m_radps2, qdot_meas_radps2):
    """PD (eq 79a): u = Kp e + Kd de/dt with de/dt per ``source`` (``SRC_*``), low-passed by b.

    Returns (u rad/s^2, e_prev, has_e_prev, y, has_y): the state after the step."""
    if source == SRC_IMPLICIT:
        return kp * e_radps / (1.0 + kd), e_prev, has_e_prev, 0.0, 1.0
    if source == SRC_MEASURED_ACCEL:
        x = qdot_m_radps2 - qdot_meas_radps2
    elif source == SRC_MEASUREMENT:
        x = -qdot_meas_radps2
    else:  # difference
        x = 0.0 if has_e_prev == 0.0 else (e_radps - e_prev) / dt_s
        e_prev = e_radps
        has_e_prev = 1.0
    if has_y == 0.0:
        y = x
    else:
        y = b * y_prev + (1.0 - b) * x
    return kp * e_radps + kd * y, e_prev, has_e_prev, y, 1.0


@kernel
def abc_step(enabled, eta, step_gain, dead_zone, sigma, limit, anti_windup, u_ad, e_m, saturation_sign):
    """Adaptive Bias Corrector (eq 82-83) one control step -> (u_ad rad/s^2, limited 0/1).

    ``step_gain``: dt (continuous integral) or 1 (the discrete reading); ``saturation_sign``: +1 / -1
    when more u_ad would push the tail further into its limit (anti-windup), else 0."""
    limited = 0.0
    if enabled == 0.0:
        return u_ad, limited
    e = e_m
    if dead_zone > 0.0:
        if abs(e) <= dead_zone:
            e = 0.0
        else:
            e = e - dead_zone if e > 0.0 else e + dead_zone
    rate = eta * e
    if sigma > 0.0:
        rate = rate - sigma * u_ad
    if anti_windup != 0.0 and saturation_sign != 0.0 and rate * saturation_sign > 0.0:
        rate = 0.0
        limited = 1.0
    u = u_ad + step_gain * rate
    if limit > 0.0:
        if u > limit:
            u = limit
            limited = 1.0
        elif u < -limit:
            u = -limit
            limited = 1.0
    return u, limited


@kernel
def _wing_yy(Iyy, Izz, g):
    """yy element of R_x(g) diag(I) R_x(g)^T and its d/dgamma."""
    c = math.cos(g)
    s = math.sin(g)
    return Iyy * c * c + Izz * s * s, (Izz - Iyy) * 2.0 * s * c


@kernel
def rigid_inertia_terms(ip, flap_angle_rad, flap_rate_radps, p_radps, q_radps, r_radps):
    """(I_yy slug ft^2, M_other lbf ft) of the nominal body + wings at the flap state (closed form,
    wing cgs at the hinges; wing 1 rotated by R_x(+gamma), wing 2 by R_x(-gamma)); ``ip``: IP_*."""
    g = flap_angle_rad
    gd = flap_rate_radps
    Iw_yy = ip[IP_IW_YY]
    Iw_zz = ip[IP_IW_ZZ]
    yy1, d1 = _wing_yy(Iw_yy, Iw_zz, g)
    yy2, d2 = _wing_yy(Iw_yy, Iw_zz, -g)
    Iyy = ip[IP_IB_YY] + yy1 + yy2 + ip[IP_PAR_YY]
    if ip[IP_COUPLING] == 0.0:
        return Iyy, 0.0
    Iyy_dot = d1 * gd + d2 * (-gd)
    c = math.cos(g)
    s = math.sin(g)
    wxx = ip[IP_IW_XX]
    wzz = Iw_yy * s * s + Iw_zz * c * c
    Ixx = ip[IP_IB_XX] + 2.0 * wxx + ip[IP_PAR_XX]
    Izz = ip[IP_IB_ZZ] + 2.0 * wzz + ip[IP_PAR_ZZ]
    M_other = -Iyy_dot * q_radps - (Ixx - Izz) * p_radps * r_radps
    return Iyy, M_other


@kernel
def inverse_solve(ip, ist, Pc, inp, v_radps2, it_prev_rad, dt_s, res):
    """Dynamic inverse (eq 81): pseudo-control v (rad/s^2) -> tail angle (rad) into ``res`` (the ST_*
    slots ST_EFFECTIVENESS, ST_IT_CMD, ST_SATURATED, ST_RATE_LIMITED, ST_GUARD, ST_IT_UNLIMITED, ST_M_REQ,
    ST_IYY, ST_SAT_DIR).  ``ip``: parameters (IP_*); ``ist``: state (IS_*: the previous sample, for the
    mid-step prediction x_k + (x_k - x_{k-1}) / 2, kept whether the prediction is on or not)."""
    p = inp[IN_P]
    q = inp[IN_Q]
    r = inp[IN_R]
    V = inp[IN_AIRSPEED]
    alpha = inp[IN_ALPHA]
    beta = inp[IN_BETA]
    Mw = inp[IN_MPORT_Y] + inp[IN_MSTBD_Y]
    gam = inp[IN_FLAP]
    gdot = inp[IN_FLAP_RATE]
    had = ist[IS_HAS_PREV] != 0.0
    pV = ist[IS_PREV]
    pa = ist[IS_PREV + 1]
    pb = ist[IS_PREV + 2]
    pM = ist[IS_PREV + 3]
    pg = ist[IS_PREV + 4]
    pgd = ist[IS_PREV + 5]
    ist[IS_HAS_PREV] = 1.0
    ist[IS_PREV] = V
    ist[IS_PREV + 1] = alpha
    ist[IS_PREV + 2] = beta
    ist[IS_PREV + 3] = Mw
    ist[IS_PREV + 4] = gam
    ist[IS_PREV + 5] = gdot
    if had and ip[IP_PREDICT] != 0.0:
        V = V + 0.5 * (V - pV)
        alpha = alpha + 0.5 * (alpha - pa)
        beta = beta + 0.5 * (beta - pb)
        Mw = Mw + 0.5 * (Mw - pM)
        gam = gam + 0.5 * (gam - pg)
        gdot = gdot + 0.5 * (gdot - pgd)
    if ip[IP_MULTIBODY] != 0.0:
        om = 2.0 * math.pi * inp[IN_FLAP_FREQ]
        Iyy, M_other = _sk.pitch_inertia_terms(Pc, p, q, r, inp[IN_U], inp[IN_V], inp[IN_W], gam, gdot,
                                               -om * om * gam, 0.0, 0.0, 0.0)
        if ip[IP_COUPLING] == 0.0:
            M_other = 0.0
    else:
        Iyy, M_other = rigid_inertia_terms(ip, gam, gdot, p, q, r)
    M_req = Iyy * v_radps2 - Mw - M_other
    M0, dM = _sk.tail_pitch_moment(Pc, V, alpha, beta, 0.0, 1.0, 1.0)
    floor = ip[IP_FLOOR]
    guard = abs(dM) < floor
    if guard:
        sgn = ip[IP_DESIGN_SIGN] if dM == 0.0 else (1.0 if dM > 0.0 else -1.0)
        d_use = sgn * floor
    else:
        d_use = dM
    it_raw = (M_req - M0) / d_use
    it = it_raw
    rate_limited = 0.0
    sat_dir = 0.0
    rate_max = ip[IP_RATE_MAX]
    if rate_max > 0.0:
        dmax = rate_max * dt_s
        if it > it_prev_rad + dmax:
            it = it_prev_rad + dmax
            rate_limited = 1.0
            sat_dir = 1.0
        elif it < it_prev_rad - dmax:
            it = it_prev_rad - dmax
            rate_limited = 1.0
            sat_dir = -1.0
    saturated = 0.0
    if it > ip[IP_MAX]:
        it = ip[IP_MAX]
        saturated = 1.0
        sat_dir = 1.0
    elif it < ip[IP_MIN]:
        it = ip[IP_MIN]
        saturated = 1.0
        sat_dir = -1.0
    if not math.isfinite(it):
        it = it_prev_rad if math.isfinite(it_prev_rad) else 0.0
        saturated = 1.0
    res[ST_EFFECTIVENESS] = dM
    res[ST_IT_CMD] = it
    res[ST_SATURATED] = saturated
    res[ST_RATE_LIMITED] = rate_limited
    res[ST_GUARD] = 1.0 if guard else 0.0
    res[ST_IT_UNLIMITED] = it_raw
    res[ST_M_REQ] = M_req
    res[ST_IYY] = Iyy
    res[ST_SAT_DIR] = sat_dir


@kernel
def lateral_step(enabled, kp, ki, kr, dt_s, limit, beta_ref_rad, integral, beta_rad, r_radps):
    """Lateral PI on the tail roll (sec 5.7.3), clamping anti-windup -> (roll rad, integral, saturated, err)."""
    err = beta_ref_rad - beta_rad
    if enabled == 0.0:
        return 0.0, integral, 0.0, err
    integ = integral + err * dt_s
    u = kp * err + ki * integ + kr * r_radps
    if u > limit:
        if err < 0.0:  # the error pulls back inside: keep integrating
            integral = integ
        return limit, integral, 1.0, err
    if u < -limit:
        if err > 0.0:
            integral = integ
        return -limit, integral, 1.0, err
    return u, integ, 0.0, err


# ================================================================= the MRAC step
@kernel
def mrac_step(cp, cs, Pc, inp, q_cmd_radps, st):
    """One MRAC step (``mrac.MRAC.update``): state ``cs`` advanced, the status into ``st``.

    ABC on the modelling error of the pseudo-control in force over the last step, reference model,
    PI/PD, v = dq_m/dt + u_pid + u_ad, dynamic inverse, PI anti-windup, lateral PI."""
    dt = cp[CP_DT]
    q = inp[IN_Q]
    qdot_meas = inp[IN_QDOT]
    if cs[CS_HAS_IT_PREV] == 0.0:
        cs[CS_IT_PREV] = inp[IN_IT]
        cs[CS_HAS_IT_PREV] = 1.0
    # Adaptive Bias Corrector: modelling error of the pseudo-control in force over the last step
    if cs[CS_HAS_V_PREV] == 0.0:
        e_m = 0.0
    elif cp[CP_DESIRED_ERROR] != 0.0:
        e_m = cs[CS_V_PREV] - cs[CS_UAD_PREV] - qdot_meas
    else:
        e_m = cs[CS_V_PREV] - qdot_meas
    en = cp[CP_ABC_ENABLED]
    u_new, lim = abc_step(en, cp[CP_ABC_ETA], cp[CP_ABC_STEP_GAIN], cp[CP_ABC_DEAD_ZONE], cp[CP_ABC_SIGMA],
                          cp[CP_ABC_LIMIT], cp[CP_ABC_ANTI_WINDUP], cs[CS_ABC_U], e_m, cs[CS_SAT_SIGN])
    cs[CS_ABC_U] = u_new
    cs[CS_ABC_LIMITED] = lim
    u_ad = u_new if en != 0.0 else 0.0
    # reference model and PI/PD
    q_m = cs[CS_REF_QM]
    qdot_m, q_next = reference_step(cp[CP_REF_OMEGA], cp[CP_REF_A], q_m, q_cmd_radps)
    cs[CS_REF_QM] = q_next
    e = q_m - q
    if cp[CP_FEEDBACK] == 0.0:
        u_pid = 0.0
    elif cp[CP_MODE_PD] == 0.0:
        u_pid, integ = pi_step(cp[CP_PI_KP], cp[CP_PI_KI], dt, cs[CS_PI_INTEGRAL], cs[CS_PI_FREEZE], e)
        cs[CS_PI_INTEGRAL] = integ
    else:
        u_pid, ep, hep, y, hy = pd_step(cp[CP_PD_KP], cp[CP_PD_KD], dt, cp[CP_PD_SOURCE], cp[CP_PD_B],
                                        cs[CS_PD_E_PREV], cs[CS_PD_HAS_E_PREV], cs[CS_PD_Y], cs[CS_PD_HAS_Y],
                                        e, qdot_m, qdot_meas)
        cs[CS_PD_E_PREV] = ep
        cs[CS_PD_HAS_E_PREV] = hep
        cs[CS_PD_Y] = y
        cs[CS_PD_HAS_Y] = hy
    v = qdot_m + u_pid + u_ad
    # dynamic inverse
    inverse_solve(cp[CP_INV:CP_INV + N_IP], cs[CS_INV:CS_INV + N_IS], Pc, inp, v, cs[CS_IT_PREV], dt, st)
    it_cmd = st[ST_IT_CMD]
    sat_dir = st[ST_SAT_DIR]
    eff = st[ST_EFFECTIVENESS]
    if sat_dir != 0.0 and eff != 0.0:
        cs[CS_SAT_SIGN] = sat_dir if eff > 0.0 else -sat_dir
    else:
        cs[CS_SAT_SIGN] = 0.0
    if cp[CP_MODE_PD] == 0.0 and cp[CP_PI_ANTI_WINDUP] != 0.0:
        # no integration while the tail is on a limit or its authority is below the floor
        cs[CS_PI_FREEZE] = 1.0 if (sat_dir != 0.0 or st[ST_GUARD] != 0.0) else 0.0
    # lateral
    roll, integ, sat, err = lateral_step(cp[CP_LAT_ENABLED], cp[CP_LAT_KP], cp[CP_LAT_KI], cp[CP_LAT_KR], dt,
                                         cp[CP_LAT_LIMIT], cp[CP_LAT_BETA_REF], cs[CS_LAT_INTEGRAL],
                                         inp[IN_BETA], inp[IN_R])
    cs[CS_LAT_INTEGRAL] = integ
    cs[CS_LAT_SATURATED] = sat
    cs[CS_LAT_ERROR] = err
    cs[CS_V_PREV] = v
    cs[CS_HAS_V_PREV] = 1.0
    cs[CS_UAD_PREV] = u_ad
    cs[CS_IT_PREV] = it_cmd
    st[ST_Q_CMD] = q_cmd_radps
    st[ST_Q_M] = q_m
    st[ST_QDOT_M] = qdot_m
    st[ST_Q] = q
    st[ST_U_PID] = u_pid
    st[ST_U_AD] = u_ad
    st[ST_V] = v
    st[ST_E] = e
    st[ST_E_M] = e_m
    st[ST_ROLL_CMD] = roll
    st[ST_SIDESLIP_ERROR] = err
    st[ST_ROLL_SATURATED] = sat
    st[ST_ABC_LIMITED] = lim


# ================================================================= the pilot
@kernel
def pilot_command(pp, tab, t_s):
    """The pilot's pitch-rate command q_cmd(t) (rad/s, nose-up +) for parameters ``pp`` (``PP_*``).

    doublet: +A on [start, start + half), -A on [start + half, start + 2 half), else 0; step: A from
    start; ramp: slope (min(t, end) - start) from start; csv: ``tab`` (times row 0, commands row 1, the
    first ``PP_N`` columns) interpolated linearly or held, held constant outside; none: 0."""
    kind = pp[PP_KIND]
    if kind == PILOT_DOUBLET:
        t1 = pp[PP_START] + pp[PP_HALF]
        t2 = t1 + pp[PP_HALF]
        if t_s < pp[PP_START] or t_s >= t2:
            return 0.0
        return pp[PP_AMPLITUDE] if t_s < t1 else -pp[PP_AMPLITUDE]
    if kind == PILOT_STEP:
        return pp[PP_AMPLITUDE] if t_s >= pp[PP_START] else 0.0
    if kind == PILOT_RAMP:
        if t_s < pp[PP_START]:
            return 0.0
        return pp[PP_SLOPE] * (min(t_s, pp[PP_END]) - pp[PP_START])
    if kind == PILOT_CSV:
        n = int(pp[PP_N])
        if t_s <= tab[0, 0]:
            return tab[1, 0]
        if t_s >= tab[0, n - 1]:
            return tab[1, n - 1]
        lo = 0
        hi = n - 1
        while hi - lo > 1:   # binary search for t[lo] <= t < t[hi]
            mid = (lo + hi) // 2
            if tab[0, mid] <= t_s:
                lo = mid
            else:
                hi = mid
        if pp[PP_HOLD] != 0.0:
            return tab[1, lo]
        w = (t_s - tab[0, lo]) / (tab[0, hi] - tab[0, lo])
        return tab[1, lo] + w * (tab[1, hi] - tab[1, lo])
    return 0.0


# ================================================================= the two forms
def kernels(backend: "str | None" = None):
    """The controller kernels of a backend (``orni_sim.model.backend.resolve_backend``): this module
    (compiled) for ``numba``, the plain-Python twin (the same code objects) for ``python``."""
    if resolve_backend(backend) == "numba":
        return sys.modules[__name__]
    return kernel.plain_module({"_sk": _physics_kernels("python")})


#: an empty pilot table (pilots without one)
NO_TABLE = np.zeros((2, 1))


_DEFAULT = None


def default_kernels():
    """The controller kernels of the default backend (``$ORNI_BACKEND`` or numba), chosen at the first call."""
    global _DEFAULT
    if _DEFAULT is None:
        _DEFAULT = kernels(None)
    return _DEFAULT


def kernels_for(backend: "str | None"):
    """``default_kernels()`` for None, else ``kernels(backend)``."""
    return default_kernels() if backend is None else kernels(backend)


# ================================================================= packing (plain Python)
def pack_input(inp, out: "np.ndarray | None" = None) -> np.ndarray:
    """A ``ControllerInput``-like object (thesis units, FRD) as the IN_* array."""
    a = np.empty(N_IN) if out is None else out
    a[:] = (inp.step, inp.t_s, *inp.vel_body_fts, *inp.omega_body_radps, *inp.omega_dot_body_radps2,
            *inp.euler_rad, inp.airspeed_fts, inp.alpha_rad, inp.beta_rad, inp.flap_angle_rad,
            inp.flap_rate_radps, inp.flap_phase_rad, inp.flap_freq_hz, *inp.moment_port_lbf_ft,
            *inp.moment_stbd_lbf_ft, *inp.moment_tail_lbf_ft, inp.tail_pitch_rad, inp.tail_roll_rad)
    return a


class StateSlots:
    """A part's state as a float array: its own, or a view of the MRAC's ``cs`` after :meth:`bind_state`
    (so that the part's attributes show the state the compiled MRAC step advances)."""

    N_STATE = 0

    def _init_state(self) -> None:
        self._s = np.zeros(self.N_STATE)

    def bind_state(self, cs: np.ndarray, offset: int) -> None:
        """Move this part's state into ``cs[offset:offset + N_STATE]`` and keep a view of it."""
        view = cs[offset:offset + self.N_STATE]
        view[:] = self._s
        self._s = view
