"""The tail of Appendix B (Grauer's coefficients, thesis sec 2.4) and the actuator rule: kernels.

``tail_cm_slope``, ``tail_pitch_moment`` (M and dM/di_t: the dynamic inverse's nominal tail model),
``tail_loads`` (forces and moments about the cg) and ``command_within_limits``.  The parameter vector is
:data:`~orni_sim.model.kernels.layout.PARAMS` (the ``P_TAIL`` slots).  The Python API is
``orni_sim.model.tail``.

Units: ft/s, rad, lbf, lbf ft; body FRD.
"""
from __future__ import annotations

import math

from orni_sim.base.kernelkit import KernelSet
from orni_sim.model.kernels import layout
from orni_sim.model.kernels.layout import (I_CM0, I_CM0_SCALE, I_CM_A, I_CM_AV, I_CM_B, I_CM_B2, I_CM_SIGN,
                                           I_CMA_ABOUT, I_CMA_REF, I_CN_B, I_CX0, I_CX_A2, I_CY_AB, I_CZ0, I_CZ_A,
                                           I_CZ_B, I_MOM_SCALE, I_T_AREA, I_T_CHORD, I_T_DENS, I_TAIL_K,
                                           I_YAW_ARM)

kernel = KernelSet(__name__, __file__, depends_on=(layout,))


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


@kernel
def command_within_limits(it_rad, roll_rad, pitch_min_rad, pitch_max_rad, roll_limit_rad):
    """The actuator rule (``tail.command_within_limits``): a command ON a limit is accepted, one beyond
    it (or NaN / inf) is rejected.  Angles in rad."""
    return (math.isfinite(it_rad) and math.isfinite(roll_rad)
            and pitch_min_rad <= it_rad <= pitch_max_rad and abs(roll_rad) <= roll_limit_rad)


#: the plain-Python form of these kernels (the same code objects; orni_sim.base.kernelkit)
plain = kernel.plain_module()
