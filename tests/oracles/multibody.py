"""TEST ORACLE (tests only): 2-panel multibody dynamics in the general 6x6 numpy form.

Body + two wings with a prescribed flapping rotation, derived from first principles in docs/model.md
section 4 (Newton-Euler for the three bodies, hinge reactions eliminated by summing) and solved with
``np.linalg.solve`` / ``np.linalg.inv``.  The implementation is ``orni_sim.model._kernels``
(``accelerations``, ``pitch_inertia_terms``: scalar Schur complement); this independent form checks it
(tests/test_model_dynamics.py, tests/test_control_inverse.py) and gives the momenta of the invariant tests.
Units: ft, slug, lbf, s, rad.  Axes: body FRD at the BODY cg O.

Notation (body-frame components throughout):
  v, w        velocity of O and angular velocity of the body
  sigma_i     +1 port (wing 1), -1 starboard (wing 2);  R_i = Rx(sigma_i gamma)   (Appendix C)
  s_i         O -> wing-i cg = r_i + R_i rho_i;  s_i' = sigma_i gdot e_x x R_i rho_i (relative rate)
  w_i         = w + sigma_i gdot e_x;   J_i = R_i Jw R_i^T;  J_i' = sigma_i gdot ([e_x]x J_i - J_i [e_x]x)
Equations (M = m_b + m_1 + m_2, C = sum m_i [s_i]x, J = J_b + sum (J_i - m_i [s_i]x^2)):
  M vdot - C wdot = F - M w x v - sum m_i (w x (w x s_i) + 2 w x s_i' + s_i'')
  C vdot + J wdot = M_O - w x J_b w - sum [J_i' w_i + sigma_i gddot J_i e_x + w x J_i w_i
                                          + m_i s_i x (w x v + w x (w x s_i) + 2 w x s_i' + s_i'')]
F and M_O: all external forces and their moments about O (wing forces act at the wing cgs, gravity
m_k g_body at each cg).

Public API
----------
``MultiBody(aircraft)``; ``.wing_frames(gamma, gdot, gddot)``; ``.accelerations(...)`` -> (vdot, wdot);
``.momentum(pos, R_nb, v, w, gamma, gdot)`` -> (P_ned, H_ned about the NED origin);
``.pitch_inertia_terms(omega, vel, gamma, gdot, gddot, g_body=None)`` -> (I_eff_slug_ft2, other_moment_lbf_ft)
"""
from __future__ import annotations

import math

import numpy as np

from orni_sim.model.aircraft import Aircraft

_EX = np.array([1.0, 0.0, 0.0])


def skew(a):
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


def rot_x(angle):
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


class MultiBody:
    """Mass properties and the 6-equation Newton-Euler solve of the 3-body system."""

    def __init__(self, aircraft: Aircraft):
        m = aircraft.mass
        self.m_b = m.body_slug
        self.m_w = (m.wing_slug, m.wing_slug)
        self.M = m.body_slug + 2.0 * m.wing_slug
        self.J_b = np.array(m.body_inertia_slug_ft2, dtype=float)
        self.J_w = np.array(m.wing_inertia_slug_ft2, dtype=float)
        self.r = (np.array(m.hinge_port_ft, dtype=float), np.array(m.hinge_stbd_ft, dtype=float))
        self.rho = (np.array(m.wing_cg_port_ft, dtype=float), np.array(m.wing_cg_stbd_ft, dtype=float))
        self.sigma = (1.0, -1.0)
        # the weight (lbf) of Table 13's pound-mass figures at gravity g, over the inertial mass of the reading
        m = aircraft.mass
        weight_lbf = (m.body_lbm + 2.0 * m.wing_lbm) * aircraft.air.gravity_fts2 / 32.174
        self.g = weight_lbf / self.M      #: the weight's acceleration of the inertial mass (ft/s^2)
        self.rho_zero = all(not np.any(p) for p in self.rho)
        self._Jb_w_cache = None

    # -- wing geometry ----------------------------------------------------
    def wing_frames(self, gamma, gdot, gddot):
        """Per wing: (s_i, s_i', s_i'', J_i, J_i', sigma_i) in body axes."""
        out = []
        ex = skew(_EX)
        for i in range(2):
            sg = self.sigma[i]
            R = rot_x(sg * gamma)
            Rp = R @ self.rho[i]
            s = self.r[i] + Rp
            sd = sg * gdot * np.cross(_EX, Rp)
            sdd = sg * gddot * np.cross(_EX, Rp) + gdot * gdot * np.cross(_EX, np.cross(_EX, Rp))
            J = R @ self.J_w @ R.T
            Jd = sg * gdot * (ex @ J - J @ ex)
            out.append((s, sd, sdd, J, Jd, sg))
        return out

    def system(self, v, w, gamma, gdot, gddot):
        """(A 6x6, bias_F 3, bias_M 3, frames): A [vdot; wdot] = [F - bias_F; M_O - bias_M]."""
        frames = self.wing_frames(gamma, gdot, gddot)
        M = self.M
        C = np.zeros((3, 3))
        J = self.J_b.copy()
        bF = M * np.cross(w, v)
        bM = np.cross(w, self.J_b @ w)
        wxv = np.cross(w, v)
        for (s, sd, sdd, Ji, Jdi, sg), mi in zip(frames, self.m_w):
            S = skew(s)
            C += mi * S
            J += Ji - mi * (S @ S)
            a_rel = np.cross(w, np.cross(w, s)) + 2.0 * np.cross(w, sd) + sdd
            bF = bF + mi * a_rel
            wi = w + sg * gdot * _EX
            bM = bM + Jdi @ wi + sg * gddot * (Ji @ _EX) + np.cross(w, Ji @ wi) + mi * np.cross(s, wxv + a_rel)
        A = np.zeros((6, 6))
        A[:3, :3] = M * np.eye(3)
        A[:3, 3:] = -C
        A[3:, :3] = C
        A[3:, 3:] = J
        return A, bF, bM, frames

    def accelerations(self, v, w, gamma, gdot, gddot, F_ext, M_ext_O):
        """(vdot, wdot) in body axes given total external force (lbf) and moment about O (lbf ft)."""
        A, bF, bM, _ = self.system(v, w, gamma, gdot, gddot)
        rhs = np.concatenate([np.asarray(F_ext) - bF, np.asarray(M_ext_O) - bM])
        x = np.linalg.solve(A, rhs)
        return x[:3], x[3:]

    def gravity_loads(self, g_body, gamma):
        """Total weight (lbf, body) and its moment about O (lbf ft)."""
        F = self.M * np.asarray(g_body)
        Mo = np.zeros(3)
        for i in range(2):
            s = self.r[i] + rot_x(self.sigma[i] * gamma) @ self.rho[i]
            Mo += self.m_w[i] * np.cross(s, g_body)
        return F, Mo

    # -- invariants --------------------------------------------------------
    def momentum(self, pos_ned, R_nb, v, w, gamma, gdot):
        """Total linear momentum (slug ft/s, NED) and angular momentum about the NED origin (slug ft^2/s)."""
        frames = self.wing_frames(gamma, gdot, 0.0)
        P = self.m_b * (R_nb @ v)
        H = np.cross(pos_ned, P) + R_nb @ (self.J_b @ w)
        for (s, sd, _sdd, Ji, _Jd, sg), mi in zip(frames, self.m_w):
            vi = R_nb @ (v + np.cross(w, s) + sd)
            pi = pos_ned + R_nb @ s
            P = P + mi * vi
            H = H + mi * np.cross(pi, vi) + R_nb @ (Ji @ (w + sg * gdot * _EX))
        return P, H

    # -- what the dynamic inverse needs ------------------------------------
    def pitch_inertia_terms(self, omega_body_radps, vel_body_fts, gamma, gdot, gddot, g_body_fts2=None):
        """Pitch axis of the solved dynamics:  qdot = (M_y,ext + other) / I_eff.

        I_eff (slug ft^2) = 1 / (A^-1)[4,4]: the pitch-acceleration response to a pure pitching moment
        about O.  other_moment (lbf ft) = I_eff * qdot obtained with zero external aerodynamic loads
        (gyroscopic / inertia-coupling / flapping-inertia terms, plus the wing-weight moment when
        g_body is given).  With external pitching moment M_y (wings + tail, about O) and no other
        aerodynamic load coupling into q (exact for the symmetric aircraft), qdot = (M_y + other)/I_eff.
        """
        v = np.asarray(vel_body_fts, dtype=float)
        w = np.asarray(omega_body_radps, dtype=float)
        A, bF, bM, _ = self.system(v, w, gamma, gdot, gddot)
        Ainv = np.linalg.inv(A)
        I_eff = 1.0 / Ainv[4, 4]
        F = np.zeros(3)
        Mo = np.zeros(3)
        if g_body_fts2 is not None:
            F, Mo = self.gravity_loads(g_body_fts2, gamma)
        acc = Ainv @ np.concatenate([F - bF, Mo - bM])
        return float(I_eff), float(I_eff * acc[4])

