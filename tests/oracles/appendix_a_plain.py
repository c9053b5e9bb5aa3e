"""TEST ORACLE (tests and benchmarks only): plain, line-by-line numpy transcription of thesis Appendix A
(``Lift_wing_mov``).

This is the *baseline*: the MATLAB function evaluated at one time instant over the
section arrays, statement by statement, with no precomputation.  The implementation, the strip loop
of ``orni_sim.model.kernels.wing_loads``, is tested against it (tests/test_model_wing.py) and
benchmarked against it (benchmarks/bench_model.py).

Units: US customary (ft, lbf, s); angles as in the MATLAB (``...In`` in deg, Beta0 in deg/ft).
Returns (dL_t, dT_t, dM_t, c1, c1_dot, gamma, gammasin) exactly as Appendix A:
  dL_t  per-section lift of BOTH wings incl. the dihedral projection, 2 cos(gamma) dL  (lbf)
  dT_t  per-section thrust of both wings, 2 dT (lbf)
  dM_t  sum(dMa) + sum(dMac): the section pitching moments of ONE semi-span, not doubled (lbf ft)
With ``full=True`` it returns instead a dict of those and the per-section ``dL``, ``dT`` (one wing, wind
axes, before the 2 cos(gamma) of dL_t), ``Criterion`` (rad) and ``Attached``.
"""
from __future__ import annotations

import numpy as np
from numpy import pi, sin, cos, log10


def lift_wing_mov(cs, ys, Alpha0In, EtaS, Cmac, MaxAlphaStallIn, time, dy, ThetaWIn, Beta0, U, f, alpha_b,
                  *, Density=0.00238, Viscosity=1.57e-4, GammaIn=35.0, ThetaAIn=5.2, full=False):
    cs = np.asarray(cs, dtype=float)
    y = np.asarray(ys, dtype=float)
    Alpha0 = (pi / 180) * Alpha0In
    MaxAlphaStall = (pi / 180) * MaxAlphaStallIn
    ThetaW = (pi / 180) * ThetaWIn
    Gamma = (pi / 180) * GammaIn
    ThetaA = (pi / 180) * ThetaAIn
    t = time
    c = cs
    w = 2 * pi * f
    k = w * c / (2 * U)
    SurfaceArea = 3.22917
    AR = 4.40
    ThetaAVal = ThetaA
    GammaVal = Gamma
    Beta0Val = Beta0
    h = -(GammaVal * cos(w * t)) * y  # noqa: F841  (unused in the MATLAB too)
    hDot = w * GammaVal * y * sin(w * t)
    hDotDot = (w ** 2) * GammaVal * y * cos(w * t)
    ThetaBar = ThetaAVal + ThetaW + alpha_b
    dTheta = -Beta0Val * y * (sin(w * t)) * (pi / 180)
    Theta = dTheta + ThetaBar
    ThetaDot = -w * Beta0Val * y * cos(w * t) * (pi / 180)
    ThetaDotDot = (w ** 2) * Beta0Val * y * sin(w * t) * (pi / 180)
    q = Theta - ThetaAVal
    PlungeVel = hDot * cos(q)
    PitchVel = 0.75 * c * ThetaDot
    ForwardVel = U * dTheta
    PlungeVelDot = hDotDot * cos(q) - hDot * sin(q) * ThetaDot
    PitchVelDot = 0.75 * c * ThetaDotDot
    ForwardVelDot = U * ThetaDot
    Alpha = (PlungeVel + PitchVel + ForwardVel) / U
    AlphaDot = (PlungeVelDot + PitchVelDot + ForwardVelDot) / U
    C1 = 0.5 * AR / (2.32 + AR)
    C2 = 0.181 + (0.772 / AR)
    z = (k ** 2) + (C2 ** 2)
    Fk = 1 - C1 * (k ** 2) / z
    Gk = -C1 * C2 * k / z
    DownWash = 2 * (Alpha0 + ThetaBar) / (2 + AR)
    AlphaPrime = (AR / (2 + AR)) * (Fk * Alpha + c * Gk * AlphaDot / (2 * U * k)) - DownWash
    V = ((U * cos(Theta) - hDot * sin(q)) ** 2 + (U * (AlphaPrime + ThetaBar) - 0.5 * c * ThetaDot) ** 2) ** 0.5
    Vat = U * cos(Theta) - hDot * sin(q)
    Van = hDot * cos(q) + 0.5 * c * ThetaDot + U * sin(Theta)
    Va = (Vat ** 2 + Van ** 2) ** 0.5
    vDot = U * AlphaDot - 0.25 * c * ThetaDotDot
    Criterion = AlphaPrime + ThetaBar - 0.75 * (c * ThetaDot / U)
    Attached = (Criterion <= MaxAlphaStall)
    Separated = (Criterion > MaxAlphaStall)
    Cn = 2 * pi * (AlphaPrime + Alpha0 + ThetaBar)
    dNc = Density * U * V * Cn * c * dy / 2
    dNa = Density * pi * (c ** 2) * vDot * dy / 4
    dNattach = Attached * (dNc + dNa)
    dDcamber = -pi * Alpha0 * (AlphaPrime + ThetaBar) * Density * U * V * c * dy
    dTs = EtaS * pi * ((AlphaPrime + ThetaBar - 0.25 * c * ThetaDot / U) ** 2) * Density * U * V * c * dy
    Re = U * c / Viscosity
    Cdf = 0.89 / ((log10(Re)) ** 2.58)
    dDf = Cdf * Density * (Vat ** 2) * c * dy / 2
    dFx = Attached * (dTs - dDcamber - dDf)
    Ccfd = 1.98
    dNcsep = Ccfd * Density * Va * Van * c * dy / 2
    dNasep = 0.5 * dNa
    dNsep = Separated * (dNcsep + dNasep)
    dN = dNattach + dNsep
    dL = dN * cos(Theta) + dFx * sin(Theta)
    dT = dFx * cos(Theta) - dN * sin(Theta)
    gammat = GammaVal * cos(w * t)
    dMa = -Density * pi * (c ** 3) * dy * ((1 / 16) * ThetaDot * U + (1 / 128) * c * ThetaDotDot)
    dMac = Cmac * Density * (U ** 2) * SurfaceArea * c / 2
    DM = np.sum(dMa)
    DMac = np.sum(dMac)
    dL_t = 2 * cos(gammat) * dL
    dT_t = 2 * dT
    dM_t = DM + DMac
    c1 = -GammaVal * w * sin(w * t)
    c1_dot = -w * w * GammaVal * cos(w * t)
    gamma = GammaVal * cos(w * t)
    gammasin = GammaVal * sin(w * t)
    if full:
        return dict(dL_t=dL_t, dT_t=dT_t, dM_t=dM_t, c1=c1, c1_dot=c1_dot, gamma=gamma, dL=dL, dT=dT,
                    Criterion=Criterion, Attached=Attached)
    return dL_t, dT_t, dM_t, c1, c1_dot, gamma, gammasin


def jones_scherer_ck(k, aspect_ratio: float):
    """C'(k) = F'(k) + i G'(k) (Scherer 1968 approximation of Jones's function), eq 10-13, as in the lines
    ``C1 = ...`` to ``Gk = ...`` above.  Returns (F, G, c1, c2); the full Jones function is AR/(2+AR) C'(k)."""
    c1 = 0.5 * aspect_ratio / (2.32 + aspect_ratio)
    c2 = 0.181 + 0.772 / aspect_ratio
    k = np.asarray(k, dtype=float)
    z = k * k + c2 * c2
    F = 1.0 - c1 * k * k / z
    G = -c1 * c2 * k / z
    return F, G, c1, c2


def slowhawk_args(time, U=15.65, f=3.24, alpha_b=0.0):
    """Appendix A arguments for the Table 9 operating point (dy = semi-span/12, centres at (i-1/2) dy)."""
    cs = [1.18, 1.14, 1.11, 1.082, 1.049, 1.01, 0.984, 0.95, 0.91, 0.88, 0.78, 0.49]
    semi = 2.001
    dy = semi / 12
    ys = [(i + 0.5) * dy for i in range(12)]
    return (cs, ys, 0.5, 0.98, 0.025, 13.0, time, dy, 5.0, 35.0, U, f, alpha_b)


if __name__ == "__main__":
    ts = np.linspace(0, 1 / 3.24, 400, endpoint=False)
    L = np.array([lift_wing_mov(*slowhawk_args(t))[0].sum() for t in ts])
    T = np.array([lift_wing_mov(*slowhawk_args(t))[1].sum() for t in ts])
    M = np.array([lift_wing_mov(*slowhawk_args(t))[2] for t in ts])
    print(f"lift mean {L.mean():.4f} lbf [{L.min():.3f}, {L.max():.3f}]; thrust mean {T.mean():.4f} "
          f"[{T.min():.3f}, {T.max():.3f}]; dM_t mean {M.mean():.4f} [{M.min():.3f}, {M.max():.3f}] lbf ft")
