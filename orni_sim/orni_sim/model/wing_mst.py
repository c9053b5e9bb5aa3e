"""DeLaurier modified strip theory wing (thesis ch. 2, Appendix A ``Lift_wing_mov``).

Units: ft, lbf, s, rad (Beta0 in deg/ft as the thesis).  Outputs are wind-axis lift/thrust as in
Appendix A plus the per-wing body-axis (FRD) force and moment used by the flight dynamics.

Public API
----------
``jones_scherer_ck(k, aspect_ratio) -> (F, G, c1, c2)``
    Scherer's approximation of Jones's finite-AR Theodorsen function C'(k) = F' + i G' (eq 8-13).
``WingMST(wing: WingParams, air: AirParams)``
    ``.loads(U_fts, alpha_b_rad, phase_rad, omega_radps, q_radps=0.0) -> (lift_lbf, side_lbf, thrust_lbf, moment_lbf_ft)``
        ONE wing at one instant (fast path).  lift = sum(cos(gamma) dL) (the vertical, wind-axis part,
        positive up), side = sum(sin(gamma) dL) (magnitude of the inboard dihedral component; the port
        wing pushes +y, the starboard wing -y), thrust = sum(dT) (along the flight path, positive forward),
        moment = the pitching moment of this wing (lbf ft, positive nose-up) = moment_wings/2 x Appendix A dM_t.
    ``.sections(U, alpha_b, phase, omega, q=0)`` -> dict of per-section arrays (broadcasts phase of shape (N,1)).
    ``.cycle(U_fts, alpha_b_rad, freq_hz, n=...)`` -> dict of BOTH-wing totals over one cycle
        (``lift_lbf``, ``thrust_lbf``, ``moment_lbf_ft``, ``phase_rad``), the Appendix A outputs.
``wing_body_loads(lift, side, thrust, moment, alpha_b, sign)`` -> (F_frd[3], M_frd[3]) of one wing
    (sign = +1 port, -1 starboard); the force acts at the wing cg (the multibody adds s x F).

Phase: ``phase = omega t`` (integrated by the plant when the frequency varies); flapping angle
gamma = Gamma cos(phase), rate = -Gamma omega sin(phase) (Appendix A ``c1``).
"""
from __future__ import annotations

import math

import numpy as np

from orni_sim.model.aircraft import AirParams, WingParams

_PI = math.pi


def jones_scherer_ck(k, aspect_ratio: float):
    """C'(k) = F'(k) + i G'(k) (Scherer 1968 approximation of Jones's function), eq 10-13.

    Returns (F, G, c1, c2); the full Jones function is AR/(2+AR) C'(k).
    """
    c1 = 0.5 * aspect_ratio / (2.32 + aspect_ratio)
    c2 = 0.181 + 0.772 / aspect_ratio
    k = np.asarray(k, dtype=float)
    z = k * k + c2 * c2
    F = 1.0 - c1 * k * k / z
    G = -c1 * c2 * k / z
    return F, G, c1, c2


class WingMST:
    """One wing panel (12 strips) of the DeLaurier model; both wings see the same flow (Appendix A)."""

    def __init__(self, wing: WingParams, air: AirParams):
        self.p = wing
        self.air = air
        n = wing.n_sections
        dy = wing.dy_ft
        self.dy = dy
        self.y = np.array(wing.ys_ft, dtype=float)
        self.c = np.array(wing.chords_ft, dtype=float)
        c = self.c
        rho = air.density_slug_ft3
        AR = wing.aspect_ratio
        self.rho = rho
        self.C1 = 0.5 * AR / (2.32 + AR)
        self.C2 = 0.181 + 0.772 / AR
        self.ARf = AR / (2.0 + AR)
        self.alpha0 = wing.alpha0_rad
        self.Gamma = wing.flap_amplitude_rad
        self.theta_a = wing.flap_axis_pitch_rad
        self.theta_w = wing.chord_pitch_rad
        self.b0 = wing.dynamic_twist_deg_per_ft * (_PI / 180.0)   # rad/ft
        self.stall = wing.stall_angle_rad
        self.eta_s = wing.eta_s
        self.ccfd = wing.crossflow_drag_coeff
        # precomputed section constants
        self.c075 = 0.75 * c
        self.c05 = 0.5 * c
        self.c025 = 0.25 * c
        self.cc = c * c
        self.log10_c_nu = np.log10(c / air.kinematic_viscosity_ft2_s)
        self.k_dy_nc = rho * _PI * dy            # dNc = rho U V 2pi(..) c dy/2 = (rho pi dy) U V c (..)
        self.na_c = rho * _PI * dy / 4.0 * c * c  # dNa = rho pi c^2 vDot dy / 4
        self.cs_c = self.ccfd * rho * dy / 2.0 * c
        self.df_c = rho * dy / 2.0 * c
        # moments: sum(dMa) closed form (ThetaDot, ThetaDotDot are const * y), sum(dMac)
        self.sum_c3y = float(np.sum(c ** 3 * self.y))
        self.sum_c4y = float(np.sum(c ** 4 * self.y))
        self.sum_c = float(np.sum(c))
        self.mac_k = wing.cmac * rho * wing.surface_area_ft2 / 2.0
        self.moment_factor = wing.moment_wings / 2.0   # per-wing share of moment_wings x dM_t
        self.use_q = bool(wing.pitch_rate_in_aero)

    # ------------------------------------------------------------------
    def flap_kinematics(self, phase_rad, omega_radps):
        """(gamma_rad, gamma_dot_radps, gamma_ddot_radps2) for constant omega."""
        s, co = math.sin(phase_rad), math.cos(phase_rad)
        G = self.Gamma
        return G * co, -G * omega_radps * s, -omega_radps * omega_radps * G * co

    def attached_mask(self, U, alpha_b, phase, omega, q_radps=0.0):
        """Boolean array: which sections have attached flow (Appendix A criterion) at this instant."""
        return self.stall_margin(U, alpha_b, phase, omega, q_radps) <= 0.0

    def stall_margin(self, U, alpha_b, phase, omega, q_radps=0.0):
        """Appendix A criterion minus the stall angle (rad) per section: > 0 means separated."""
        s = math.sin(phase)
        co = math.cos(phase)
        y, c = self.y, self.c
        G, b0 = self.Gamma, self.b0
        w2 = omega * omega
        theta_bar = self.theta_a + self.theta_w + alpha_b
        hDot = (omega * G * s) * y
        hDD = (w2 * G * co) * y
        dTheta = (-b0 * s) * y
        ThetaDot = (-omega * b0 * co) * y
        ThetaDD = (w2 * b0 * s) * y
        ThetaDotP = ThetaDot + q_radps if self.use_q else ThetaDot
        qa = dTheta + (theta_bar - self.theta_a)
        cq = np.cos(qa)
        sq = np.sin(qa)
        invU = 1.0 / U
        aU = hDot * cq + self.c075 * ThetaDotP + U * dTheta
        adU = hDD * cq - hDot * sq * ThetaDotP + self.c075 * ThetaDD + U * ThetaDot
        k = (0.5 * omega * invU) * c
        z = k * k + self.C2 * self.C2
        Fk = 1.0 - self.C1 * (k * k) / z
        gterm = (-self.C1 * self.C2 * 0.5 * invU) * c / z
        downwash = 2.0 * (self.alpha0 + theta_bar) / (2.0 + self.p.aspect_ratio)
        apt = self.ARf * invU * (Fk * aU + gterm * adU) - downwash + theta_bar
        return (apt - (0.75 * invU) * c * ThetaDotP) - self.stall

    def loads(self, U, alpha_b, phase, omega, q_radps=0.0, mask=None, with_arms=False):
        """One wing at one instant -> (lift_lbf, side_lbf, thrust_lbf, moment_lbf_ft); see module doc.

        ``mask`` (bool array) overrides the attached/separated criterion (the integrator holds the
        mask over a physics step so the right-hand side is smooth inside the step).
        ``with_arms``: also return the spanwise first moments of the strip loads,
        ``sum(y_i dL_i)`` and ``sum(y_i dT_i)`` (lbf ft, y from the hinge along the wing), for the
        ``load_application: strips`` option (each strip's force at its own position).
        """
        s = math.sin(phase)
        co = math.cos(phase)
        y = self.y
        c = self.c
        G = self.Gamma
        b0 = self.b0
        w2 = omega * omega
        theta_bar = self.theta_a + self.theta_w + alpha_b
        hDot = (omega * G * s) * y
        hDD = (w2 * G * co) * y
        dTheta = (-b0 * s) * y
        ThetaDot = (-omega * b0 * co) * y
        ThetaDD = (w2 * b0 * s) * y
        ThetaDotP = ThetaDot + q_radps if self.use_q else ThetaDot
        Theta = dTheta + theta_bar
        qa = dTheta + (theta_bar - self.theta_a)
        cq = np.cos(qa)
        sq = np.sin(qa)
        cT = np.cos(Theta)
        sT = np.sin(Theta)
        hcq = hDot * cq
        hsq = hDot * sq
        invU = 1.0 / U
        # relative AoA at 3/4 chord due to the motion and its rate (times U)
        aU = hcq + self.c075 * ThetaDotP + U * dTheta
        adU = hDD * cq - hsq * ThetaDotP + self.c075 * ThetaDD + U * ThetaDot
        # C'(k): k = omega c / (2U); Fk = 1 - C1 k^2/z; c Gk/(2 U k) = -C1 C2 c /(2 U z)
        k = (0.5 * omega * invU) * c
        z = k * k + self.C2 * self.C2
        Fk = 1.0 - self.C1 * (k * k) / z
        gterm = (-self.C1 * self.C2 * 0.5 * invU) * c / z
        downwash = 2.0 * (self.alpha0 + theta_bar) / (2.0 + self.p.aspect_ratio)
        ap = self.ARf * invU * (Fk * aU + gterm * adU) - downwash     # AlphaPrime
        apt = ap + theta_bar
        Vat = U * cT - hsq
        vn = U * apt - self.c05 * ThetaDotP
        V = np.sqrt(Vat * Vat + vn * vn)
        Van = hcq + self.c05 * ThetaDotP + U * sT
        vDot = adU - self.c025 * ThetaDD
        crit = apt - (0.75 * invU) * c * ThetaDotP
        att = crit <= self.stall if mask is None else mask
        UVc = (U * V) * c
        dNc = self.k_dy_nc * UVc * (apt + self.alpha0)
        dNa = self.na_c * vDot
        lesx = apt - (0.25 * invU) * c * ThetaDotP
        # dTs - dDcamber = rho pi U V c dy (eta_s lesx^2 + alpha0 apt)
        dTsc = (self.rho * _PI * self.dy) * UVc * (self.eta_s * lesx * lesx + self.alpha0 * apt)
        lre = math.log10(U) + self.log10_c_nu
        cdf = 0.89 / lre ** 2.58
        dDf = self.df_c * cdf * (Vat * Vat)
        if att.all():
            dN = dNc + dNa
            dFx = dTsc - dDf
        else:
            Va = np.sqrt(Vat * Vat + Van * Van)
            dN = np.where(att, dNc + dNa, self.cs_c * Va * Van + 0.5 * dNa)
            dFx = np.where(att, dTsc - dDf, 0.0)
        dL = dN * cT + dFx * sT
        dT = dFx * cT - dN * sT
        gam = G * co
        sL = float(dL.sum())
        lift = math.cos(gam) * sL
        side = math.sin(gam) * sL
        thrust = float(dT.sum())
        # sum(dMa) + sum(dMac) (Appendix A dM_t), in closed form over the sections
        rho = self.rho
        dMa = -rho * _PI * self.dy * ((U / 16.0) * (-omega * b0 * co) * self.sum_c3y
                                      + (1.0 / 128.0) * (w2 * b0 * s) * self.sum_c4y)
        dMac = self.mac_k * U * U * self.sum_c
        moment = self.moment_factor * (dMa + dMac)
        if with_arms:
            return lift, side, thrust, moment, float((y * dL).sum()), float((y * dT).sum())
        return lift, side, thrust, moment

    # ------------------------------------------------------------------
    def sections(self, U, alpha_b, phase, omega, q_radps=0.0):
        """Per-section Appendix A quantities (arrays); ``phase`` may be an (N,1) array."""
        y, c = self.y, self.c
        s, co = np.sin(phase), np.cos(phase)
        G, b0 = self.Gamma, self.b0
        theta_bar = self.theta_a + self.theta_w + alpha_b
        hDot = omega * G * s * y
        hDD = omega ** 2 * G * co * y
        dTheta = -b0 * s * y
        ThetaDot = -omega * b0 * co * y + (q_radps if self.use_q else 0.0)
        ThetaDD = omega ** 2 * b0 * s * y
        Theta = dTheta + theta_bar
        qa = Theta - self.theta_a
        alpha = (hDot * np.cos(qa) + 0.75 * c * ThetaDot + U * dTheta) / U
        alpha_dot = (hDD * np.cos(qa) - hDot * np.sin(qa) * ThetaDot + 0.75 * c * ThetaDD + U * (ThetaDot - (q_radps if self.use_q else 0.0))) / U
        k = omega * c / (2 * U)
        Fk, Gk, _, _ = jones_scherer_ck(k, self.p.aspect_ratio)
        AR = self.p.aspect_ratio
        downwash = 2 * (self.alpha0 + theta_bar) / (2 + AR)
        with np.errstate(divide="ignore", invalid="ignore"):
            gk_term = np.where(k > 0, c * Gk * alpha_dot / (2 * U * np.where(k > 0, k, 1.0)),
                               -self.C1 * self.C2 * c * alpha_dot / (2 * U * self.C2 ** 2))
        ap = AR / (2 + AR) * (Fk * alpha + gk_term) - downwash
        apt = ap + theta_bar
        Vat = U * np.cos(Theta) - hDot * np.sin(qa)
        V = np.sqrt(Vat ** 2 + (U * apt - 0.5 * c * ThetaDot) ** 2)
        Van = hDot * np.cos(qa) + 0.5 * c * ThetaDot + U * np.sin(Theta)
        Va = np.sqrt(Vat ** 2 + Van ** 2)
        vDot = U * alpha_dot - 0.25 * c * ThetaDD
        crit = apt - 0.75 * c * ThetaDot / U
        att = crit <= self.stall
        rho, dy = self.rho, self.dy
        dNc = rho * U * V * 2 * _PI * (apt + self.alpha0) * c * dy / 2
        dNa = rho * _PI * c ** 2 * vDot * dy / 4
        dDcamber = -_PI * self.alpha0 * apt * rho * U * V * c * dy
        dTs = self.eta_s * _PI * (apt - 0.25 * c * ThetaDot / U) ** 2 * rho * U * V * c * dy
        cdf = 0.89 / np.log10(U * c / self.air.kinematic_viscosity_ft2_s) ** 2.58
        dDf = cdf * rho * Vat ** 2 * c * dy / 2
        dN = np.where(att, dNc + dNa, self.ccfd * rho * Va * Van * c * dy / 2 + 0.5 * dNa)
        dFx = np.where(att, dTs - dDcamber - dDf, 0.0)
        dL = dN * np.cos(Theta) + dFx * np.sin(Theta)
        dT = dFx * np.cos(Theta) - dN * np.sin(Theta)
        gam = G * co
        dMa = -rho * _PI * c ** 3 * dy * (ThetaDot * U / 16 + c * ThetaDD / 128)
        dMac = self.p.cmac * rho * U ** 2 * self.p.surface_area_ft2 * c / 2 + 0 * dMa
        return dict(dL=dL, dT=dT, dN=dN, dFx=dFx, alpha_prime=ap, attached=att, gamma=gam * np.ones_like(dL[..., :1]),
                    dMa=dMa, dMac=dMac, Fk=Fk, Gk=Gk, k=k)

    def cycle(self, U, alpha_b, freq_hz, n=360):
        """Both-wing totals over one flapping cycle at n equally spaced phases (Appendix A outputs)."""
        phase = np.arange(n, dtype=float)[:, None] * (2 * _PI / n)
        omega = 2 * _PI * freq_hz
        d = self.sections(U, alpha_b, phase, omega)
        gam = self.Gamma * np.cos(phase[:, 0])
        lift = 2.0 * np.cos(gam) * d["dL"].sum(axis=1)
        thrust = 2.0 * d["dT"].sum(axis=1)
        moment = self.p.moment_wings * (d["dMa"].sum(axis=1) + d["dMac"].sum(axis=1))
        return dict(phase_rad=phase[:, 0], lift_lbf=lift, thrust_lbf=thrust, moment_lbf_ft=moment,
                    flap_angle_rad=gam, attached_fraction=d["attached"].mean(axis=1))


def strip_arm_moment(yL, yT, gamma, alpha_b, sy):
    """Moment (lbf ft, body FRD, about the hinge) of one wing's strip forces at their own positions.

    Strip i sits at ``R_x(+-gamma) (0, sy y_i, 0)`` from the hinge (``sy`` = -1 port, +1 starboard; both
    tips rise for gamma > 0, so its z is -y_i sin(gamma)); its force in body axes is
    ``(dT_i cos a + cos(gamma) dL_i sin a, -sy sin(gamma) dL_i, dT_i sin a - cos(gamma) dL_i cos a)``
    (the dihedral side force points inboard).  Summing r_i x F_i needs only ``yL = sum y_i dL_i`` and
    ``yT = sum y_i dT_i``.  Pitch: thrust on a raised wing acts above the cg -> nose down.
    """
    cg, sg = math.cos(gamma), math.sin(gamma)
    ca, sa = math.cos(alpha_b), math.sin(alpha_b)
    fx = ca * yT + cg * sa * yL
    return (sy * (cg * sa * yT - (cg * cg * ca + sg * sg) * yL), -sg * fx, -sy * cg * fx)


def wing_body_loads(lift, side, thrust, moment, alpha_b, sign):
    """Per-wing body-FRD force (lbf) and aerodynamic moment (lbf ft) from wind-axis lift/thrust.

    Force = thrust along the flight path (cos a, 0, sin a) + lift perpendicular, up (sin a, 0, -cos a)
    + dihedral side force sign*side along +y (sign +1 port, -1 starboard).  Moment = (0, moment, 0).
    """
    ca, sa = math.cos(alpha_b), math.sin(alpha_b)
    return ((thrust * ca + lift * sa, sign * side, thrust * sa - lift * ca), (0.0, moment, 0.0))
