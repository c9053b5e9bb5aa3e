"""Grauer tail / body aerodynamics (thesis sec. 2.4, eq 45-48, Appendix B ``mdlOutputs``).

Units: ft/s, rad, lbf, lbf ft.  Axes: body FRD.  Moments are about the body cg (Grauer's
coefficients are whole-aircraft coefficients; Appendix B applies them as given).

Signatures (the controller uses these as its NOMINAL model, with scales = 1)::

    tail_loads(vel_body_fts, alpha_rad, beta_rad, it_rad, roll_rad, params,
               cm_alpha_scale=1.0, tail_effectiveness=1.0)
        -> (force_lbf (3-tuple, FRD), moment_lbf_ft (3-tuple, FRD, about cg))

    tail_pitch_moment(airspeed_fts, alpha_rad, beta_rad, it_rad, params,
                      cm_alpha_scale=1.0, tail_effectiveness=1.0)
        -> (M_lbf_ft, dM_dit_lbf_ft_per_rad)       # pitching moment and its partial w.r.t. i_t

    solve_tail_pitch(M_required_lbf_ft, airspeed_fts, alpha_rad, beta_rad, params,
                     cm_alpha_scale=1.0, tail_effectiveness=1.0)
        -> i_t (rad) with tail_pitch_moment(...)[0] == M_required (exact: M is affine in i_t);
           raises ZeroDivisionError-free: returns nan when |dM/di_t| == 0 (V = 10.87 ft/s).

``vel_body_fts`` is (u, v, w); V = |v|, beta = asin(v/V) are recomputed from it in ``tail_loads``
(the ``beta_rad`` argument is used only if V == 0); ``alpha_rad`` is the body angle of attack.

Model (Appendix B, with the choices documented in docs/model.md):
    qS = 0.5 rho V^2 S_t,  qSc = qS c_t
    alpha_F = alpha_body + k s_B i_t                           (force angle; k = tail_angle_gain)
    X = qS (cx0 + cx_alpha2 alpha_F^2),  Y = qS cy_ab alpha_F beta,  Z = qS (cz0 + cz_a alpha_F + cz_b beta)
    F = [[1,0,0],[0,cos r, sin r],[0,-sin r, cos r]] [X,Y,Z]    (eq 47, r = tail roll angle)
    Cm = cm0 cm0_scale + slope(V) (s_A alpha_body + k s_B i_t) + cm_beta beta + cm_beta2 beta^2
         slope(V) = cm_alpha + cm_alpha_v V          ("original"),   -(cm_alpha + cm_alpha_v V) ("changed")
    M = moment_scale qSc Cm,   N = moment_scale qSc cn_beta beta + yaw_arm F_y,   L = 0
s_A = cm_alpha_scale (the "A-matrix" error), s_B = tail_effectiveness (the "B-matrix" error).
"""
from __future__ import annotations

import math

from orni_sim.model.aircraft import TailParams


def cm_slope(V_fts: float, p: TailParams) -> float:
    """dCm/d(alpha_t) (1/rad) at airspeed V (ft/s), including the alpha_t*V term."""
    s = p.cm_alpha + p.cm_alpha_v_per_fts * V_fts
    return s if p.cm_form == "original" else -s


def tail_loads(vel_body_fts, alpha_rad, beta_rad, it_rad, roll_rad, params: TailParams,
               cm_alpha_scale=1.0, tail_effectiveness=1.0):
    """Tail force (lbf, FRD) and moment (lbf ft, FRD, about cg); see the module docstring."""
    p = params
    u, v, w = vel_body_fts
    V = math.sqrt(u * u + v * v + w * w)
    if V > 0.0:
        beta = math.asin(max(-1.0, min(1.0, v / V)))
    else:
        beta = beta_rad
    kit = p.tail_angle_gain * tail_effectiveness * it_rad
    aF = alpha_rad + kit
    qS = 0.5 * p.density_slug_ft3 * V * V * p.ref_area_ft2
    qSc = qS * p.ref_chord_ft
    X = qS * (p.cx0 + p.cx_alpha2 * aF * aF)
    Y = qS * p.cy_alpha_beta * aF * beta
    Z = qS * (p.cz0 + p.cz_alpha * aF + p.cz_beta * beta)
    cr, sr = math.cos(roll_rad), math.sin(roll_rad)
    Fy = cr * Y + sr * Z
    Fz = -sr * Y + cr * Z
    cm = (p.cm0 * p.cm0_scale + cm_slope(V, p) * (cm_alpha_scale * alpha_rad + kit)
          + p.cm_beta * beta + p.cm_beta2 * beta * beta)
    M = p.moment_scale * qSc * cm
    N = p.moment_scale * qSc * p.cn_beta * beta + p.yaw_arm_ft * Fy
    return (X, Fy, Fz), (0.0, M, N)


def command_within_limits(it_rad: float, roll_rad: float, pitch_min_rad: float, pitch_max_rad: float,
                          roll_limit_rad: float) -> bool:
    """The actuator rule, shared by ``Plant.step`` and the plant node: a command ON a limit is
    accepted, one beyond it (or NaN / inf) is rejected.  Angles in rad."""
    return (math.isfinite(it_rad) and math.isfinite(roll_rad)
            and pitch_min_rad <= it_rad <= pitch_max_rad and abs(roll_rad) <= roll_limit_rad)


def tail_pitch_moment(airspeed_fts, alpha_rad, beta_rad, it_rad, params: TailParams,
                      cm_alpha_scale=1.0, tail_effectiveness=1.0):
    """(M_lbf_ft, dM/di_t in lbf ft/rad) of the tail at the given state."""
    p = params
    V = airspeed_fts
    qSc = 0.5 * p.density_slug_ft3 * V * V * p.ref_area_ft2 * p.ref_chord_ft
    slope = cm_slope(V, p)
    kB = p.tail_angle_gain * tail_effectiveness
    cm = (p.cm0 * p.cm0_scale + slope * (cm_alpha_scale * alpha_rad + kB * it_rad)
          + p.cm_beta * beta_rad + p.cm_beta2 * beta_rad * beta_rad)
    return p.moment_scale * qSc * cm, p.moment_scale * qSc * slope * kB


def solve_tail_pitch(M_required_lbf_ft, airspeed_fts, alpha_rad, beta_rad, params: TailParams,
                     cm_alpha_scale=1.0, tail_effectiveness=1.0):
    """i_t (rad) giving the required tail pitching moment; nan when dM/di_t == 0."""
    M0, dM = tail_pitch_moment(airspeed_fts, alpha_rad, beta_rad, 0.0, params, cm_alpha_scale, tail_effectiveness)
    if dM == 0.0:
        return float("nan")
    return (M_required_lbf_ft - M0) / dM
