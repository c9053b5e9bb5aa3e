"""Grauer tail / body aerodynamics (thesis sec. 2.4, eq 45-48, Appendix B ``mdlOutputs``): the Python API.

The equations are :mod:`orni_sim.model.kernels.tail` (``tail_loads``, ``tail_pitch_moment``, ``tail_cm_slope``);
these functions wrap them (the kernels of the default backend, :func:`orni_sim.model.backend.default_kernels`).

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

from orni_sim.model import kernels as _kernels
from orni_sim.model.aircraft import TailParams
from orni_sim.model.backend import default_kernels

_TAIL_P: dict = {}     # id(TailParams) -> (TailParams, its parameter vector as the default kernels take it)


def _tail_params(p: TailParams):
    hit = _TAIL_P.get(id(p))
    if hit is None or hit[0] is not p:
        P = _kernels.pack_tail(p)
        hit = (p, P if default_kernels() is _kernels else P.tolist())
        if len(_TAIL_P) > 256:
            _TAIL_P.clear()
        _TAIL_P[id(p)] = hit
    return hit[1]


def cm_slope(V_fts: float, p: TailParams) -> float:
    """dCm/d(alpha_t) (1/rad) at airspeed V (ft/s), including the alpha_t*V term."""
    return default_kernels().tail_cm_slope(_tail_params(p), float(V_fts))


def tail_loads(vel_body_fts, alpha_rad, beta_rad, it_rad, roll_rad, params: TailParams,
               cm_alpha_scale=1.0, tail_effectiveness=1.0):
    """Tail force (lbf, FRD) and moment (lbf ft, FRD, about cg); see the module docstring."""
    u, v, w = vel_body_fts
    X, Fy, Fz, M, N = default_kernels().tail_loads(
        _tail_params(params), float(u), float(v), float(w), float(alpha_rad), float(beta_rad), float(it_rad),
        float(roll_rad), float(cm_alpha_scale), float(tail_effectiveness))
    return (X, Fy, Fz), (0.0, M, N)


def command_within_limits(it_rad: float, roll_rad: float, pitch_min_rad: float, pitch_max_rad: float,
                          roll_limit_rad: float) -> bool:
    """The actuator rule, shared by ``Plant.step``, the plant node and the lane loop: a command ON a limit
    is accepted, one beyond it (or NaN / inf) is rejected.  Angles in rad.  The kernel
    ``kernels.command_within_limits`` (its plain-Python form, the same code)."""
    return bool(_kernels.plain.command_within_limits(it_rad, roll_rad, pitch_min_rad, pitch_max_rad,
                                                                roll_limit_rad))


def tail_pitch_moment(airspeed_fts, alpha_rad, beta_rad, it_rad, params: TailParams,
                      cm_alpha_scale=1.0, tail_effectiveness=1.0):
    """(M_lbf_ft, dM/di_t in lbf ft/rad) of the tail at the given state."""
    return default_kernels().tail_pitch_moment(
        _tail_params(params), float(airspeed_fts), float(alpha_rad), float(beta_rad), float(it_rad),
        float(cm_alpha_scale), float(tail_effectiveness))


def solve_tail_pitch(M_required_lbf_ft, airspeed_fts, alpha_rad, beta_rad, params: TailParams,
                     cm_alpha_scale=1.0, tail_effectiveness=1.0):
    """i_t (rad) giving the required tail pitching moment; nan when dM/di_t == 0."""
    M0, dM = tail_pitch_moment(airspeed_fts, alpha_rad, beta_rad, 0.0, params, cm_alpha_scale, tail_effectiveness)
    if dM == 0.0:
        return float("nan")
    return (M_required_lbf_ft - M0) / dM
