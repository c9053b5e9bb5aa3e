"""THE controller and pilot implementation: every per-step equation of the MRAC and the pilot, once.

Reference model (eq 76-78), PI with anti-windup (eq 79-80), PD with its derivative forms (eq 79a),
the Adaptive Bias Corrector with its options (eq 82-83), the dynamic inverse with the mid-step
prediction, the rigid / multibody inertia terms, the authority guard and the rate and angle limits
(eq 81), the lateral PI, the MRAC step that chains them, and the pilot command.  The classes of
``orni_control.core`` (``ReferenceModel``, ``PIController``, ``PDController``, ``AdaptiveBiasCorrector``,
``DynamicInverse``, ``LateralPI``, ``MRAC``, the pilots) only pack parameters and call these functions;
the lane loop (``orni.lane_kernels``) calls :func:`mrac_step` and :func:`pilot_command` compiled.

One source, run two ways (``orni_sim.base.kernelkit``, as the flight model): ``njit(cache=True,
fastmath=False)`` when numba is importable, and :func:`kernels` ``("python")`` -- the same functions'
code objects as plain Python, calling the flight model's plain kernels (the nominal tail moment, the
multibody pitch inertia) through the alias ``_sk``.

Units: thesis units (ft, slug, lbf, s, rad), body FRD (nose-up q > 0).

Flat arrays (float64; flags are 0.0 / 1.0):

* ``cp`` -- the MRAC's parameters, layout :data:`MRAC_PARAMS` (``CP_*``; the parts' blocks), built once by
  ``orni_control.core.mrac.pack_controller``;
* ``cs`` -- its state, layout :data:`MRAC_STATE` (``CS_*``; the parts' attributes are views of their blocks);
* ``inp`` -- the controller input of one step, layout ``controller.INPUT`` (``IN_*``);
* ``st`` -- the step's status, layout ``controller.STATUS`` (``ST_*``; ``ControllerStatus``'s numbers);
* ``Pc`` -- the NOMINAL flight-model parameter vector (``orni_sim.model.kernels.pack_params`` of the
  controller's aircraft): the tail model the inverse inverts and the multibody inertia;
* pilot ``pp`` (layout :data:`PILOT_PARAMS`, ``PP_*``) and ``tab`` (2 x n: times, commands of a CSV pilot).

Every offset is generated from the layouts below (``Layout.export``): no slot is numbered by hand.
"""
from __future__ import annotations

import math
import sys

import numpy as np

from orni_sim.base.kernelkit import KernelSet
from orni_sim.base.layout import Block, F, Layout
from orni_sim.model import kernels as _sk
from orni_sim.model.backend import kernels as _physics_kernels, resolve_backend

from orni_control.core import controller as _controller
from orni_control.core.controller import INPUT, STATUS, STEP_SIGNATURE

# the kernels read the flight model's kernels and the layouts of controller.py (INPUT, STATUS): editing
# either recompiles these (orni_sim.base.kernelkit's cache stamps)
kernel = KernelSet(__name__, __file__, depends_on=(_sk, _controller))

# ---------------------------------------------------------------- codes
#: PD derivative sources (index = code; ``pid.DERIVATIVE_SOURCES``)
SRC_MEASURED_ACCEL, SRC_DIFFERENCE, SRC_MEASUREMENT, SRC_IMPLICIT = range(4)
#: the MRAC's error-feedback law (``CP_LAW``): PI (Table 15) or PD (Table 16)
LAW_PI, LAW_PD = range(2)
#: pilot kinds (``pilot.*.kind``)
PILOT_NONE, PILOT_DOUBLET, PILOT_STEP, PILOT_RAMP, PILOT_CSV = range(5)

# ---------------------------------------------------------------- the parts' parameter and state blocks
# Each part owns its blocks; a controller's cp / cs are built of them (orni_sim.base.layout).
REF_PARAMS = Layout("reference model", [F("omega_radps", unit="rad/s", doc="w_m = 2.2 / t_r"),
                                        F("a", doc="exp(-w_m dt), the exact ZOH pole")])
REF_STATE = Layout("reference model state", [F("q_m_radps", unit="rad/s")])
PI_PARAMS = Layout("PI", [F("kp_per_s", unit="1/s"), F("ki_per_s2", unit="1/s^2"),
                          F("anti_windup", kind="flag", doc="freeze on a tail limit or low authority")])
PI_STATE = Layout("PI state", [F("integral_rad", unit="rad"), F("freeze", kind="flag")])
PD_PARAMS = Layout("PD", [F("kp_per_s", unit="1/s"), F("kd"), F("source", kind="code", doc="SRC_*"),
                          F("b", doc="the derivative low-pass pole exp(-2 pi f_c dt)")])
PD_STATE = Layout("PD state", [F("e_prev_radps", unit="rad/s"), F("has_e_prev", kind="flag"),
                               F("y_radps2", unit="rad/s^2", doc="the filtered derivative"), F("has_y", kind="flag")])
ABC_PARAMS = Layout("ABC", [F("enabled", kind="flag"), F("eta"), F("step_gain", doc="dt (continuous) or 1 (per step)"),
                            F("dead_zone_radps2", unit="rad/s^2"), F("sigma_per_s", unit="1/s"),
                            F("limit_radps2", unit="rad/s^2"), F("anti_windup", kind="flag")])
ABC_STATE = Layout("ABC state", [F("u_ad_radps2", unit="rad/s^2"), F("limited", kind="flag")])
LAT_PARAMS = Layout("lateral PI", [F("enabled", kind="flag"), F("kp"), F("ki_per_s", unit="1/s"),
                                   F("kr_s", unit="s", doc="yaw-rate gain"), F("limit_rad", unit="rad"),
                                   F("beta_ref_rad", unit="rad")])
LAT_STATE = Layout("lateral PI state", [F("integral_rad_s", unit="rad s"), F("saturated", kind="flag"),
                                        F("error_rad", unit="rad")])
INV_PARAMS = Layout("dynamic inverse", [
    F("min_rad", unit="rad"), F("max_rad", unit="rad"), F("rate_max_radps", unit="rad/s", doc="0 = none"),
    F("floor_lbf_ft_per_rad", unit="lbf ft/rad"), F("coupling", kind="flag"), F("multibody", kind="flag"),
    F("predict", kind="flag", doc="mid-step prediction"), F("design_sign", doc="sign of dM/di_t at the design speed"),
    F("ib_xx", unit="slug ft^2"), F("ib_yy", unit="slug ft^2"), F("ib_zz", unit="slug ft^2"),
    F("iw_xx", unit="slug ft^2"), F("iw_yy", unit="slug ft^2"), F("iw_zz", unit="slug ft^2"),
    F("par_yy", unit="slug ft^2", doc="the wing cgs' parallel-axis terms"), F("par_xx", unit="slug ft^2"),
    F("par_zz", unit="slug ft^2")])
INV_STATE = Layout("dynamic inverse state", [F("has_prev", kind="flag"),
                                             F("prev", 6, doc="airspeed, alpha, beta, wing moment, flap angle, flap rate")])
INV_PARAMS.export(globals(), "IP_")
INV_STATE.export(globals(), "IS_")

# ---------------------------------------------------------------- the MRAC's cp (parameters) and cs (state)
MRAC_PARAMS = Layout("MRAC parameters", [
    F("dt", unit="s"), F("law", kind="code", doc="LAW_PI | LAW_PD"), F("feedback", kind="flag"),
    F("desired_error", kind="flag", doc="e_m from (dq_m/dt + u_pid), not v"),
    Block("ref", REF_PARAMS), Block("pi", PI_PARAMS), Block("pd", PD_PARAMS), Block("abc", ABC_PARAMS),
    Block("lat", LAT_PARAMS), Block("inv", INV_PARAMS)])
MRAC_STATE = Layout("MRAC state", [
    Block("ref", REF_STATE), Block("pi", PI_STATE), Block("pd", PD_STATE), Block("abc", ABC_STATE),
    Block("lat", LAT_STATE),
    F("v_prev_radps2", unit="rad/s^2", doc="the pseudo-control in force over the last step"),
    F("has_v_prev", kind="flag"), F("u_ad_prev_radps2", unit="rad/s^2"), F("it_prev_rad", unit="rad"),
    F("has_it_prev", kind="flag"), F("sat_sign", kind="code", doc="the ABC anti-windup's push direction"),
    Block("inv", INV_STATE)])
MRAC_PARAMS.export(globals(), "CP_")
MRAC_STATE.export(globals(), "CS_")
# the controller input and the status of a step (orni_control.core.controller)
INPUT.export(globals(), "IN_")
STATUS.export(globals(), "ST_")

# ---------------------------------------------------------------- pilot parameters
PILOT_PARAMS = Layout("pilot", [
    F("kind", kind="code", doc="PILOT_*"), F("amplitude_radps", unit="rad/s"), F("start_s", unit="s"),
    F("half_duration_s", unit="s"), F("slope_radps2", unit="rad/s^2"), F("end_s", unit="s"),
    F("hold", kind="flag", doc="csv: hold between samples"), F("n", kind="int", doc="csv: samples in tab")])
PILOT_PARAMS.export(globals(), "PP_")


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
def abc_modelling_error(has_v_prev, desired_error, v_prev_radps2, u_ad_prev_radps2, qdot_radps2):
    """The ABC's modelling error (rad/s^2) of the pseudo-control in force over the last step: v - dq/dt, or
    (v - u_ad) - dq/dt with ``desired_error`` (the MRAC with its measured dq/dt, INDI with its filtered one);
    0 before a first pseudo-control exists."""
    if has_v_prev == 0.0:
        return 0.0
    if desired_error != 0.0:
        return v_prev_radps2 - u_ad_prev_radps2 - qdot_radps2
    return v_prev_radps2 - qdot_radps2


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
def guarded_effectiveness(ip, dM):
    """(dM/di_t to divide by, guard 0/1): dM itself, or the floor with dM's sign (the design sign when dM is
    exactly 0) when |dM| is below it (lbf ft/rad; ``ip``: INV_PARAMS)."""
    floor = ip[IP_FLOOR_LBF_FT_PER_RAD]
    if abs(dM) < floor:
        sgn = ip[IP_DESIGN_SIGN] if dM == 0.0 else (1.0 if dM > 0.0 else -1.0)
        return sgn * floor, 1.0
    return dM, 0.0


@kernel
def limit_tail(ip, it_raw, it_prev_rad, dt_s):
    """The tail command's limits, in this order: rate (|i_t - i_t_prev| <= rate_max dt, if rate_max > 0),
    then angle [min, max]; a non-finite demand holds the previous command.  Returns (i_t rad,
    rate_limited, saturated, saturation direction +1 / -1 / 0); ``ip``: INV_PARAMS."""
    it = it_raw
    rate_limited = 0.0
    sat_dir = 0.0
    rate_max = ip[IP_RATE_MAX_RADPS]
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
    if it > ip[IP_MAX_RAD]:
        it = ip[IP_MAX_RAD]
        saturated = 1.0
        sat_dir = 1.0
    elif it < ip[IP_MIN_RAD]:
        it = ip[IP_MIN_RAD]
        saturated = 1.0
        sat_dir = -1.0
    if not math.isfinite(it):
        it = it_prev_rad if math.isfinite(it_prev_rad) else 0.0
        saturated = 1.0
    return it, rate_limited, saturated, sat_dir


@kernel
def inverse_solve(ip, ist, Pc, inp, v_radps2, it_prev_rad, dt_s, res):
    """Dynamic inverse (eq 81): pseudo-control v (rad/s^2) -> tail angle (rad) into ``res`` (the STATUS
    slots control_effectiveness, tail_pitch_cmd, the saturation / rate-limit / guard flags and the
    ``internal`` block).  ``ip``: parameters (IP_*); ``ist``: state (IS_*: the previous sample, for the
    mid-step prediction x_k + (x_k - x_{k-1}) / 2, kept whether the prediction is on or not)."""
    p = inp[IN_OMEGA_BODY_RADPS_P]
    q = inp[IN_OMEGA_BODY_RADPS_Q]
    r = inp[IN_OMEGA_BODY_RADPS_R]
    V = inp[IN_AIRSPEED_FTS]
    alpha = inp[IN_ALPHA_RAD]
    beta = inp[IN_BETA_RAD]
    Mw = inp[IN_MOMENT_PORT_LBF_FT_Y] + inp[IN_MOMENT_STBD_LBF_FT_Y]
    gam = inp[IN_FLAP_ANGLE_RAD]
    gdot = inp[IN_FLAP_RATE_RADPS]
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
        om = 2.0 * math.pi * inp[IN_FLAP_FREQ_HZ]
        Iyy, M_other = _sk.pitch_inertia_terms(Pc, p, q, r, inp[IN_VEL_BODY_FTS_U], inp[IN_VEL_BODY_FTS_V], inp[IN_VEL_BODY_FTS_W], gam, gdot,
                                               -om * om * gam, 0.0, 0.0, 0.0)
        if ip[IP_COUPLING] == 0.0:
            M_other = 0.0
    else:
        Iyy, M_other = rigid_inertia_terms(ip, gam, gdot, p, q, r)
    M_req = Iyy * v_radps2 - Mw - M_other
    M0, dM = _sk.tail_pitch_moment(Pc, V, alpha, beta, 0.0, 1.0, 1.0)
    d_use, guard = guarded_effectiveness(ip, dM)
    it_raw = (M_req - M0) / d_use
    it, rate_limited, saturated, sat_dir = limit_tail(ip, it_raw, it_prev_rad, dt_s)
    res[ST_CONTROL_EFFECTIVENESS_LBF_FT_PER_RAD] = dM
    res[ST_TAIL_PITCH_CMD_RAD] = it
    res[ST_TAIL_PITCH_SATURATED] = saturated
    res[ST_TAIL_PITCH_RATE_LIMITED] = rate_limited
    res[ST_INVERSE_GUARD_ACTIVE] = guard
    res[ST_INTERNAL_TAIL_PITCH_UNLIMITED_RAD] = it_raw
    res[ST_INTERNAL_TAIL_MOMENT_REQUIRED_LBF_FT] = M_req
    res[ST_INTERNAL_PITCH_INERTIA_SLUG_FT2] = Iyy
    res[ST_INTERNAL_SATURATION_DIRECTION] = sat_dir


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
@kernel.typed(STEP_SIGNATURE)
def mrac_step(cp, cs, Pc, inp, q_cmd_radps, st):
    """One MRAC step (``mrac.MRAC.update``): state ``cs`` advanced, the status into ``st``.

    ABC on the modelling error of the pseudo-control in force over the last step, reference model,
    PI/PD, v = dq_m/dt + u_pid + u_ad, dynamic inverse, PI anti-windup, lateral PI."""
    dt = cp[CP_DT]
    q = inp[IN_OMEGA_BODY_RADPS_Q]
    qdot_meas = inp[IN_OMEGA_DOT_BODY_RADPS2_Q]
    if cs[CS_HAS_IT_PREV] == 0.0:
        cs[CS_IT_PREV_RAD] = inp[IN_TAIL_PITCH_RAD]
        cs[CS_HAS_IT_PREV] = 1.0
    # Adaptive Bias Corrector: modelling error of the pseudo-control in force over the last step
    e_m = abc_modelling_error(cs[CS_HAS_V_PREV], cp[CP_DESIRED_ERROR], cs[CS_V_PREV_RADPS2], cs[CS_U_AD_PREV_RADPS2],
                              qdot_meas)
    en = cp[CP_ABC_ENABLED]
    u_new, lim = abc_step(en, cp[CP_ABC_ETA], cp[CP_ABC_STEP_GAIN], cp[CP_ABC_DEAD_ZONE_RADPS2], cp[CP_ABC_SIGMA_PER_S],
                          cp[CP_ABC_LIMIT_RADPS2], cp[CP_ABC_ANTI_WINDUP], cs[CS_ABC_U_AD_RADPS2], e_m, cs[CS_SAT_SIGN])
    cs[CS_ABC_U_AD_RADPS2] = u_new
    cs[CS_ABC_LIMITED] = lim
    u_ad = u_new if en != 0.0 else 0.0
    # reference model and PI/PD
    q_m = cs[CS_REF_Q_M_RADPS]
    qdot_m, q_next = reference_step(cp[CP_REF_OMEGA_RADPS], cp[CP_REF_A], q_m, q_cmd_radps)
    cs[CS_REF_Q_M_RADPS] = q_next
    e = q_m - q
    if cp[CP_FEEDBACK] == 0.0:
        u_pid = 0.0
    elif cp[CP_LAW] == LAW_PI:
        u_pid, integ = pi_step(cp[CP_PI_KP_PER_S], cp[CP_PI_KI_PER_S2], dt, cs[CS_PI_INTEGRAL_RAD], cs[CS_PI_FREEZE], e)
        cs[CS_PI_INTEGRAL_RAD] = integ
    else:
        u_pid, ep, hep, y, hy = pd_step(cp[CP_PD_KP_PER_S], cp[CP_PD_KD], dt, cp[CP_PD_SOURCE], cp[CP_PD_B],
                                        cs[CS_PD_E_PREV_RADPS], cs[CS_PD_HAS_E_PREV], cs[CS_PD_Y_RADPS2], cs[CS_PD_HAS_Y],
                                        e, qdot_m, qdot_meas)
        cs[CS_PD_E_PREV_RADPS] = ep
        cs[CS_PD_HAS_E_PREV] = hep
        cs[CS_PD_Y_RADPS2] = y
        cs[CS_PD_HAS_Y] = hy
    v = qdot_m + u_pid + u_ad
    # dynamic inverse
    inverse_solve(cp[CP_INV:CP_INV + N_IP], cs[CS_INV:CS_INV + N_IS], Pc, inp, v, cs[CS_IT_PREV_RAD], dt, st)
    it_cmd = st[ST_TAIL_PITCH_CMD_RAD]
    sat_dir = st[ST_INTERNAL_SATURATION_DIRECTION]
    eff = st[ST_CONTROL_EFFECTIVENESS_LBF_FT_PER_RAD]
    if sat_dir != 0.0 and eff != 0.0:
        cs[CS_SAT_SIGN] = sat_dir if eff > 0.0 else -sat_dir
    else:
        cs[CS_SAT_SIGN] = 0.0
    if cp[CP_LAW] == LAW_PI and cp[CP_PI_ANTI_WINDUP] != 0.0:
        # no integration while the tail is on a limit or its authority is below the floor
        cs[CS_PI_FREEZE] = 1.0 if (sat_dir != 0.0 or st[ST_INVERSE_GUARD_ACTIVE] != 0.0) else 0.0
    # lateral
    roll, integ, sat, err = lateral_step(cp[CP_LAT_ENABLED], cp[CP_LAT_KP], cp[CP_LAT_KI_PER_S], cp[CP_LAT_KR_S], dt,
                                         cp[CP_LAT_LIMIT_RAD], cp[CP_LAT_BETA_REF_RAD], cs[CS_LAT_INTEGRAL_RAD_S],
                                         inp[IN_BETA_RAD], inp[IN_OMEGA_BODY_RADPS_R])
    cs[CS_LAT_INTEGRAL_RAD_S] = integ
    cs[CS_LAT_SATURATED] = sat
    cs[CS_LAT_ERROR_RAD] = err
    cs[CS_V_PREV_RADPS2] = v
    cs[CS_HAS_V_PREV] = 1.0
    cs[CS_U_AD_PREV_RADPS2] = u_ad
    cs[CS_IT_PREV_RAD] = it_cmd
    st[ST_Q_CMD_RADPS] = q_cmd_radps
    st[ST_Q_MODEL_RADPS] = q_m
    st[ST_QDOT_MODEL_RADPS2] = qdot_m
    st[ST_Q_RADPS] = q
    st[ST_U_PID_RADPS2] = u_pid
    st[ST_U_AD_RADPS2] = u_ad
    st[ST_V_RADPS2] = v
    st[ST_TRACKING_ERROR_RADPS] = e
    st[ST_MODELLING_ERROR_RADPS2] = e_m
    st[ST_TAIL_ROLL_CMD_RAD] = roll
    st[ST_SIDESLIP_ERROR_RAD] = err
    st[ST_TAIL_ROLL_SATURATED] = sat
    st[ST_ADAPTIVE_BIAS_LIMITED] = lim


# ================================================================= the pilot
@kernel
def pilot_command(pp, tab, t_s):
    """The pilot's pitch-rate command q_cmd(t) (rad/s, nose-up +) for parameters ``pp`` (``PP_*``).

    doublet: +A on [start, start + half), -A on [start + half, start + 2 half), else 0; step: A from
    start; ramp: slope (min(t, end) - start) from start; csv: ``tab`` (times row 0, commands row 1, the
    first ``PP_N`` columns) interpolated linearly or held, held constant outside; none: 0."""
    kind = pp[PP_KIND]
    if kind == PILOT_DOUBLET:
        t1 = pp[PP_START_S] + pp[PP_HALF_DURATION_S]
        t2 = t1 + pp[PP_HALF_DURATION_S]
        if t_s < pp[PP_START_S] or t_s >= t2:
            return 0.0
        return pp[PP_AMPLITUDE_RADPS] if t_s < t1 else -pp[PP_AMPLITUDE_RADPS]
    if kind == PILOT_STEP:
        return pp[PP_AMPLITUDE_RADPS] if t_s >= pp[PP_START_S] else 0.0
    if kind == PILOT_RAMP:
        if t_s < pp[PP_START_S]:
            return 0.0
        return pp[PP_SLOPE_RADPS2] * (min(t_s, pp[PP_END_S]) - pp[PP_START_S])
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
