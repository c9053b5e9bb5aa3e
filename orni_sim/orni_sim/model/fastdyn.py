"""Fast evaluation of the plant derivative and the RK4 integrator.

Implements exactly the equations of :mod:`orni_sim.model.multibody` (tested against it).  Two backends
(``FastDynamics(..., backend=)``, see :mod:`orni_sim.model.backend`):

* ``"numpy"`` -- the REFERENCE: scalar Python floats for the 3-body part (the 3-vectors and 3x3
  matrices are too small for numpy calls to pay off) + the vectorised numpy wing ``WingMST.loads``.
* ``"numba"`` (default) -- the same equations, operation by operation, compiled by numba
  (:mod:`orni_sim.model._kernels`); one control step (all RK4 sub-steps, the stall-switch location and
  the output evaluation) is ONE call into compiled code.  Equal to the reference to <= 1e-12 (tests).

Units: ft, slug, lbf, s, rad; body FRD, world NED.

params = (it_rad, tail_roll_rad, cm_alpha_scale, tail_effectiveness, flap_omega_radps)
"""
from __future__ import annotations

import math

import numpy as np

from orni_sim.model.aircraft import Aircraft
from orni_sim.model.backend import kernels, resolve_backend
from orni_sim.model.tail import tail_loads
from orni_sim.model.wing_mst import WingMST, strip_arm_moment


def _cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _mv(A, v):
    return (A[0][0] * v[0] + A[0][1] * v[1] + A[0][2] * v[2],
            A[1][0] * v[0] + A[1][1] * v[1] + A[1][2] * v[2],
            A[2][0] * v[0] + A[2][1] * v[1] + A[2][2] * v[2])


def _solve3(A, b):
    """Solve the 3x3 system A x = b (Cramer's rule)."""
    (a, b_, c), (d, e, f), (g, h, i) = A
    co0 = e * i - f * h
    co1 = f * g - d * i
    co2 = d * h - e * g
    det = a * co0 + b_ * co1 + c * co2
    inv = 1.0 / det
    x0 = (b[0] * co0 + b_ * (f * b[2] - b[1] * i) + c * (b[1] * h - e * b[2])) * inv
    x1 = (a * (b[1] * i - f * b[2]) + b[0] * co1 + c * (d * b[2] - b[1] * g)) * inv
    x2 = (a * (e * b[2] - b[1] * h) + b_ * (b[1] * g - d * b[2]) + b[0] * co2) * inv
    return (x0, x1, x2)


class FastDynamics:
    """Derivative of the 14-state plant and a fixed-step RK4 integrator."""

    def __init__(self, ac: Aircraft, *, aero=True, gravity=True, flapping=True, backend: "str | None" = None):
        self.ac = ac
        self.wing = WingMST(ac.wing, ac.air)
        self.tailp = ac.tail
        self.aero = aero
        self.g = ac.air.gravity_fts2 if gravity else 0.0
        self.Gamma = ac.wing.flap_amplitude_rad if flapping else 0.0
        m = ac.mass
        self.mb = m.body_slug
        self.mw = m.wing_slug
        self.M = m.body_slug + 2.0 * m.wing_slug
        self.Jb = m.body_inertia_slug_ft2
        self.Jw = m.wing_inertia_slug_ft2
        self.r = (m.hinge_port_ft, m.hinge_stbd_ft)
        self.rho = (m.wing_cg_port_ft, m.wing_cg_stbd_ft)
        self.sig = (1.0, -1.0)
        self.use_q = bool(ac.wing.pitch_rate_in_aero)
        self.arms = ac.wing.load_application == "strips"   # strip forces at their own positions
        self.hold_mask = True     # hold the stall mask inside each (sub-)step (docs/model.md, "Integration")
        self.locate_stall = True  # split steps at stall switching instants
        self.backend = resolve_backend(backend)
        if self.backend == "numba":
            self._K = kernels()
            self._P = pack_params(self)
            self._out = np.empty(self._K.N_OUT)

    # ------------------------------------------------------------------
    def _wing_geom(self, gamma, gd, gdd):
        """Per wing (s, s', s'', J, sigma) in body axes (see multibody.py)."""
        out = []
        c = math.cos(gamma)
        sn = math.sin(gamma)
        Jw = self.Jw
        for i in range(2):
            sg = self.sig[i]
            s_ = sg * sn
            rx, ry, rz = self.rho[i]
            Rp = (rx, c * ry - s_ * rz, s_ * ry + c * rz)
            hx, hy, hz = self.r[i]
            s = (hx + Rp[0], hy + Rp[1], hz + Rp[2])
            exRp = (0.0, -Rp[2], Rp[1])
            k1 = sg * gd
            sd = (0.0, k1 * exRp[1], k1 * exRp[2])
            k2 = sg * gdd
            g2 = gd * gd
            sdd = (0.0, k2 * exRp[1] - g2 * Rp[1], k2 * exRp[2] - g2 * Rp[2])
            # J = R Jw R^T, R = Rx(sg*gamma)
            R = ((1.0, 0.0, 0.0), (0.0, c, -s_), (0.0, s_, c))
            RJ = [[sum(R[a][k] * Jw[k][b] for k in range(3)) for b in range(3)] for a in range(3)]
            J = tuple(tuple(sum(RJ[a][k] * R[b][k] for k in range(3)) for b in range(3)) for a in range(3))
            out.append((s, sd, sdd, J, sg))
        return out

    def accelerations(self, v, w, gamma, gd, gdd, F, Mo):
        """(vdot, wdot) for total external force F (lbf) and moment about O Mo (lbf ft)."""
        M = self.M
        mw = self.mw
        geo = self._wing_geom(gamma, gd, gdd)
        wxv = _cross(w, v)
        Jb = self.Jb
        Jbw = _mv(Jb, w)
        wxJbw = _cross(w, Jbw)
        bF = [M * wxv[0], M * wxv[1], M * wxv[2]]
        bM = [wxJbw[0], wxJbw[1], wxJbw[2]]
        Jt = [list(Jb[0]), list(Jb[1]), list(Jb[2])]
        Cv = [0.0, 0.0, 0.0]   # sum m_i s_i  (C = [Cv]x)
        for (s, sd, sdd, J, sg) in geo:
            wxs = _cross(w, s)
            wxwxs = _cross(w, wxs)
            wxsd = _cross(w, sd)
            a_rel = (wxwxs[0] + 2.0 * wxsd[0] + sdd[0], wxwxs[1] + 2.0 * wxsd[1] + sdd[1],
                     wxwxs[2] + 2.0 * wxsd[2] + sdd[2])
            for k in range(3):
                bF[k] += mw * a_rel[k]
                Cv[k] += mw * s[k]
            wi = (w[0] + sg * gd, w[1], w[2])
            Jwi = _mv(J, wi)
            # Jdot wi = sg gd ([ex]x J - J [ex]x) wi = sg gd (ex x (J wi) - J (ex x wi))
            exJwi = (0.0, -Jwi[2], Jwi[1])
            exwi = (0.0, -wi[2], wi[1])
            Jexwi = _mv(J, exwi)
            k1 = sg * gd
            Jex = (J[0][0], J[1][0], J[2][0])
            wxJwi = _cross(w, Jwi)
            sxa = _cross(s, (wxv[0] + a_rel[0], wxv[1] + a_rel[1], wxv[2] + a_rel[2]))
            k2 = sg * gdd
            for k in range(3):
                bM[k] += k1 * (exJwi[k] - Jexwi[k]) + k2 * Jex[k] + wxJwi[k] + mw * sxa[k]
            ss = s[0] * s[0] + s[1] * s[1] + s[2] * s[2]
            for a in range(3):
                for b in range(3):
                    Jt[a][b] += J[a][b] + mw * ((ss if a == b else 0.0) - s[a] * s[b])
        Fp = (F[0] - bF[0], F[1] - bF[1], F[2] - bF[2])
        Mp = (Mo[0] - bM[0], Mo[1] - bM[1], Mo[2] - bM[2])
        if Cv[0] == 0.0 and Cv[1] == 0.0 and Cv[2] == 0.0:
            wdot = _solve3(Jt, Mp)
            vdot = (Fp[0] / M, Fp[1] / M, Fp[2] / M)
            return vdot, wdot
        # Schur complement: vdot = (Fp + C wdot)/M ; (J + C C / M) wdot = Mp - C Fp / M ; C x = Cv x x
        c0, c1, c2 = Cv
        Cm = ((0.0, -c2, c1), (c2, 0.0, -c0), (-c1, c0, 0.0))
        CC = [[sum(Cm[a][k] * Cm[k][b] for k in range(3)) for b in range(3)] for a in range(3)]
        S = tuple(tuple(Jt[a][b] + CC[a][b] / M for b in range(3)) for a in range(3))
        CFp = _cross(Cv, Fp)
        wdot = _solve3(S, (Mp[0] - CFp[0] / M, Mp[1] - CFp[1] / M, Mp[2] - CFp[2] / M))
        Cw = _cross(Cv, wdot)
        vdot = ((Fp[0] + Cw[0]) / M, (Fp[1] + Cw[1]) / M, (Fp[2] + Cw[2]) / M)
        return vdot, wdot

    # ------------------------------------------------------------------
    def loads(self, x, params, wing_cache=None, mask=None):
        """External loads at state x: dict with per-part FRD forces/moments about O and flow angles."""
        it, troll, sA, sB, om = params
        u, v, w = x[7], x[8], x[9]
        V = math.sqrt(u * u + v * v + w * w)
        alpha = math.atan2(w, u)
        beta = math.asin(max(-1.0, min(1.0, v / V))) if V > 0 else 0.0
        phase = x[13]
        G = self.Gamma
        cph, sph = math.cos(phase), math.sin(phase)
        gamma = G * cph
        gd = -G * om * sph
        gdd = -om * om * G * cph
        qw, qx, qy, qz = x[3], x[4], x[5], x[6]
        g = self.g
        gb = (2 * (qx * qz - qw * qy) * g, 2 * (qy * qz + qw * qx) * g, (1 - 2 * (qx * qx + qy * qy)) * g)
        geo = self._wing_geom(gamma, 0.0, 0.0) if (self.rho[0] != (0.0, 0.0, 0.0) or self.rho[1] != (0.0, 0.0, 0.0)) else None
        arm = ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
        if self.aero and V > 0.0:
            if wing_cache is not None:
                wc = wing_cache
            else:
                wc = self.wing.loads(V, alpha, phase, om, x[11], mask, with_arms=self.arms)
            lift, side, thrust, mom = wc[0], wc[1], wc[2], wc[3]
            ca, sa = math.cos(alpha), math.sin(alpha)
            Fx = thrust * ca + lift * sa
            Fz = thrust * sa - lift * ca
            Fw = ((Fx, side, Fz), (Fx, -side, Fz))
            Ft, Mt = tail_loads((u, v, w), alpha, beta, it, troll, self.tailp, sA, sB)
            if self.arms:
                arm = (strip_arm_moment(wc[4], wc[5], gamma, alpha, -1.0),
                       strip_arm_moment(wc[4], wc[5], gamma, alpha, 1.0))
        else:
            Fw = ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
            mom = 0.0
            Ft, Mt = (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)
            wc = None
        Mw = []
        for i in range(2):
            # load_application "strips": the resultant acts at the hinge plus each strip's own arm;
            # "hinge": at the wing cg (= the hinge for rho = 0, Table 14)
            s = self.r[i] if (self.arms or geo is None) else geo[i][0]
            sxF = _cross(s, Fw[i])
            a = arm[i]
            Mw.append((sxF[0] + a[0], sxF[1] + mom + a[1], sxF[2] + a[2]))
        return dict(V=V, alpha=alpha, beta=beta, gamma=gamma, gd=gd, gdd=gdd, gb=gb,
                    F_port=Fw[0], F_stbd=Fw[1], M_port=tuple(Mw[0]), M_stbd=tuple(Mw[1]),
                    F_tail=tuple(Ft), M_tail=tuple(Mt), wing=None if wc is None else tuple(wc[:4]), wing_cache=wc)

    def deriv(self, x, params, wing_cache=None, mask=None):
        """(xdot as a list of 14 floats, loads dict); on the numba backend (without wing_cache) the kernel."""
        if self.backend == "numba" and wing_cache is None:
            return self._deriv_numba(x, params, mask)
        return self._deriv_numpy(x, params, wing_cache, mask)

    def _deriv_numba(self, x, params, mask=None):
        K = self._K
        xa = np.ascontiguousarray(x, dtype=np.float64)
        n = self.wing.y.size
        m = np.zeros(n, dtype=np.bool_) if mask is None else np.ascontiguousarray(mask, dtype=np.bool_)
        xd = np.empty(14)
        out = np.empty(K.N_OUT)
        K.deriv(self._P, xa, _fparams(params), m, 0.0 if mask is None else 1.0, np.empty(n), np.empty(n), xd, out)
        return xd.tolist(), _loads_dict(out)

    def _deriv_numpy(self, x, params, wing_cache=None, mask=None):
        """Reference (numpy) derivative: (xdot as a list of 14 floats, loads dict)."""
        L = self.loads(x, params, wing_cache, mask)
        gb = L["gb"]
        M = self.M
        Fp, Fs, Ft = L["F_port"], L["F_stbd"], L["F_tail"]
        Mp, Ms, Mt = L["M_port"], L["M_stbd"], L["M_tail"]
        F = (Fp[0] + Fs[0] + Ft[0] + M * gb[0], Fp[1] + Fs[1] + Ft[1] + M * gb[1], Fp[2] + Fs[2] + Ft[2] + M * gb[2])
        Mo = [Mp[0] + Ms[0] + Mt[0], Mp[1] + Ms[1] + Mt[1], Mp[2] + Ms[2] + Mt[2]]
        gamma, gd, gdd = L["gamma"], L["gd"], L["gdd"]
        if self.rho[0] != (0.0, 0.0, 0.0) or self.rho[1] != (0.0, 0.0, 0.0) or self.r[0][0] != -self.r[1][0] \
                or self.r[0][1] != -self.r[1][1] or self.r[0][2] != -self.r[1][2]:
            geo = self._wing_geom(gamma, gd, gdd)
            for (s, _sd, _sdd, _J, _sg) in geo:
                sxg = _cross(s, gb)
                for k in range(3):
                    Mo[k] += self.mw * sxg[k]
        else:
            for i in range(2):
                sxg = _cross(self.r[i], gb)
                for k in range(3):
                    Mo[k] += self.mw * sxg[k]
        v = (x[7], x[8], x[9])
        w = (x[10], x[11], x[12])
        vdot, wdot = self.accelerations(v, w, gamma, gd, gdd, F, Mo)
        qw, qx, qy, qz = x[3], x[4], x[5], x[6]
        p, q, r = w
        # position: R(q) v
        R00 = 1 - 2 * (qy * qy + qz * qz); R01 = 2 * (qx * qy - qw * qz); R02 = 2 * (qx * qz + qw * qy)
        R10 = 2 * (qx * qy + qw * qz); R11 = 1 - 2 * (qx * qx + qz * qz); R12 = 2 * (qy * qz - qw * qx)
        R20 = 2 * (qx * qz - qw * qy); R21 = 2 * (qy * qz + qw * qx); R22 = 1 - 2 * (qx * qx + qy * qy)
        xd = [R00 * v[0] + R01 * v[1] + R02 * v[2], R10 * v[0] + R11 * v[1] + R12 * v[2],
              R20 * v[0] + R21 * v[1] + R22 * v[2],
              -0.5 * (qx * p + qy * q + qz * r), 0.5 * (qw * p + qy * r - qz * q),
              0.5 * (qw * q + qz * p - qx * r), 0.5 * (qw * r + qx * q - qy * p),
              vdot[0], vdot[1], vdot[2], wdot[0], wdot[1], wdot[2], params[4]]
        L["vel_dot"] = vdot
        L["omega_dot"] = wdot
        return xd, L

    def evaluate(self, x, params):
        """Loads + accelerations at state x (for outputs): dict (keys as ``loads`` + vel_dot, omega_dot)."""
        if self.backend == "numba":
            out = self._out
            self._K.evaluate(self._P, np.ascontiguousarray(x, dtype=np.float64), _fparams(params), out)
            return _loads_dict(out)
        xl = [float(c) for c in x]
        _xd, L = self._deriv_numpy(xl, params)
        mask = None
        if L["wing"] is not None:
            u, v, w = xl[7], xl[8], xl[9]
            mask = self.wing.attached_mask(L["V"], L["alpha"], xl[13], params[4], xl[11])
        self._cache = (tuple(xl), L["wing_cache"], mask)
        return L

    def _rk4(self, xs, h, params, mask, wc=None, k1=None):
        rng = range(14)
        h2 = 0.5 * h
        if k1 is None:
            k1, _ = self._deriv_numpy(xs, params, wc, mask)
        x2 = [xs[i] + h2 * k1[i] for i in rng]
        k2, _ = self._deriv_numpy(x2, params, None, mask)
        x3 = [xs[i] + h2 * k2[i] for i in rng]
        k3, _ = self._deriv_numpy(x3, params, None, mask)
        x4 = [xs[i] + h * k3[i] for i in rng]
        k4, _ = self._deriv_numpy(x4, params, None, mask)
        h6 = h / 6.0
        xs = [xs[i] + h6 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]) for i in rng]
        qn = math.sqrt(xs[3] * xs[3] + xs[4] * xs[4] + xs[5] * xs[5] + xs[6] * xs[6])
        xs[3] /= qn; xs[4] /= qn; xs[5] /= qn; xs[6] /= qn
        return xs

    def _margin_at(self, xs, k1, tau):
        """Stall margins at the Euler-predicted state xs + tau k1 (tau in s)."""
        u = xs[7] + tau * k1[7]
        v = xs[8] + tau * k1[8]
        w = xs[9] + tau * k1[9]
        V = math.sqrt(u * u + v * v + w * w)
        return self.wing.stall_margin(V, math.atan2(w, u), xs[13] + tau * k1[13], k1[13], xs[11] + tau * k1[11])

    def integrate(self, x, dt, n, params):
        """n RK4 steps of size dt (s) with params held; returns the new state (numpy array).

        Dispatches to the backend; :meth:`_integrate_numpy` is the reference, ``_kernels.integrate`` the
        compiled transcription of it.
        """
        if self.backend == "numba":
            self._cache = None
            return self._K.integrate(self._P, np.ascontiguousarray(x, dtype=np.float64), float(dt), int(n),
                                     _fparams(params), bool(self.locate_stall))
        return self._integrate_numpy(x, dt, n, params)

    def step_eval(self, x, dt, n, params):
        """ONE control step: (new state ndarray, loads dict at it) -- a single compiled call on numba."""
        if self.backend == "numba":
            out = self._out
            xn = self._K.step_eval(self._P, np.ascontiguousarray(x, dtype=np.float64), float(dt), int(n),
                                   _fparams(params), bool(self.locate_stall), out)
            return xn, _loads_dict(out)
        xn = self._integrate_numpy(x, dt, n, params)
        return xn, self.evaluate(xn, params)

    def wing_loads(self, U, alpha_b, phase, omega, q_radps=0.0, mask=None):
        """ONE wing (lift_lbf, side_lbf, thrust_lbf, moment_lbf_ft) on this backend (= WingMST.loads)."""
        if self.backend == "numba":
            n = self.wing.y.size
            m = np.zeros(n, dtype=np.bool_) if mask is None else np.ascontiguousarray(mask, dtype=np.bool_)
            return self._K.wing_loads_masked(self._P, float(U), float(alpha_b), float(phase), float(omega),
                                             float(q_radps), m, 0.0 if mask is None else 1.0)
        return self.wing.loads(U, alpha_b, phase, omega, q_radps, mask)

    def _integrate_numpy(self, x, dt, n, params):
        """Reference integrator: n RK4 steps of size dt with params held; returns the new state (numpy array).

        Stall switching (each section's attached/separated flag, Appendix A) is a discontinuity of the
        right-hand side.  With ``locate_stall`` (default) each physics step is split at the switching
        instants: the stall margin of every section is evaluated at the start of the (remaining) step
        and at its end on the Euler-predicted state (x + h k1); the earliest sign change is located by
        regula falsi on the predicted state, an RK4 sub-step with the start mask held is taken just
        past it, and the step continues.  Inside every sub-step the right-hand side is smooth, which
        restores the accuracy of RK4 (docs/model.md, "Integration").
        """
        xs = [float(c) for c in x]
        cache = getattr(self, "_cache", None)
        om = params[4]
        wing = self.wing
        for j in range(n):
            wc_ok = j == 0 and cache is not None and cache[0] == tuple(xs) and cache[1] is not None
            if not (self.aero and self.locate_stall and om != 0.0):
                xs = self._rk4(xs, dt, params, None, cache[1] if wc_ok else None)
                continue
            rem = dt
            guard = 0
            while rem > 0.0:
                u, v, w = xs[7], xs[8], xs[9]
                V = math.sqrt(u * u + v * v + w * w)
                if V <= 0.0:
                    xs = self._rk4(xs, rem, params, None)
                    break
                m0 = wing.stall_margin(V, math.atan2(w, u), xs[13], om, xs[11])
                mask = m0 <= 0.0
                wc = cache[1] if (wc_ok and bool(np.array_equal(mask, cache[2]))) else None
                wc_ok = False
                k1, _ = self._deriv_numpy(xs, params, wc, mask)
                m1 = self._margin_at(xs, k1, rem)
                flip = (m1 <= 0.0) != mask
                h = rem
                if flip.any() and guard < 64:
                    guard += 1
                    idx = np.nonzero(flip)[0]
                    taus = m0[idx] / (m0[idx] - m1[idx])
                    jj = int(np.argmin(taus))
                    sec = int(idx[jj])
                    ta, fa = 0.0, float(m0[sec])
                    tb, fb = 1.0, float(m1[sec])
                    t = float(taus[jj])
                    for _it in range(3):
                        ft = float(self._margin_at(xs, k1, rem * t)[sec])
                        if (ft <= 0.0) == (fa <= 0.0):
                            ta, fa = t, ft
                        else:
                            tb, fb = t, ft
                        t = ta - fa * (tb - ta) / (fb - fa) if fb != fa else 0.5 * (ta + tb)
                    t = min(t + 1e-9, 1.0)
                    h = rem * t
                xs = self._rk4(xs, h, params, mask, None, k1)
                rem = rem - h if h < rem else 0.0
        self._cache = None
        return np.array(xs)


# ---------------------------------------------------------------------- numba backend glue
def _fparams(params):
    """params as a tuple of 5 floats (one compiled signature whatever the caller passes)."""
    a, b, c, d, e = params
    return (float(a), float(b), float(c), float(d), float(e))


def _loads_dict(out):
    """The kernel's output array (``_kernels.O_*`` layout) -> the loads dict of FastDynamics.deriv."""
    o = out.tolist()
    return dict(V=o[0], alpha=o[1], beta=o[2], gamma=o[3], gd=o[4], gdd=o[5], gb=(o[6], o[7], o[8]),
                F_port=(o[9], o[10], o[11]), M_port=(o[12], o[13], o[14]),
                F_stbd=(o[15], o[16], o[17]), M_stbd=(o[18], o[19], o[20]),
                F_tail=(o[21], o[22], o[23]), M_tail=(o[24], o[25], o[26]),
                wing=(o[27], o[28], o[29], o[30]) if o[31] != 0.0 else None,
                vel_dot=(o[32], o[33], o[34]), omega_dot=(o[35], o[36], o[37]))


def pack_params(dyn: FastDynamics) -> np.ndarray:
    """Parameter vector P of the kernels (layout ``_kernels.I_*``) from the reference objects' own values."""
    K = kernels()
    w = dyn.wing
    tp = dyn.tailp
    n = int(w.y.size)
    P = np.zeros(K.I_ARR + K.NARR * n)
    sc = {
        K.I_N: n, K.I_RHO: w.rho, K.I_DY: w.dy, K.I_C1: w.C1, K.I_C2: w.C2, K.I_ARF: w.ARf,
        K.I_AR: w.p.aspect_ratio, K.I_ALPHA0: w.alpha0, K.I_WGAMMA: w.Gamma, K.I_THETA_A: w.theta_a,
        K.I_THETA_W: w.theta_w, K.I_B0: w.b0, K.I_STALL: w.stall, K.I_ETA_S: w.eta_s, K.I_K_DY_NC: w.k_dy_nc,
        K.I_SUM_C3Y: w.sum_c3y, K.I_SUM_C4Y: w.sum_c4y, K.I_SUM_C: w.sum_c, K.I_MAC_K: w.mac_k,
        K.I_MOM_FACTOR: w.moment_factor, K.I_USE_Q: 1.0 if w.use_q else 0.0,
        K.I_T_DENS: tp.density_slug_ft3, K.I_T_AREA: tp.ref_area_ft2, K.I_T_CHORD: tp.ref_chord_ft,
        K.I_CX0: tp.cx0, K.I_CX_A2: tp.cx_alpha2, K.I_CY_AB: tp.cy_alpha_beta, K.I_CZ0: tp.cz0,
        K.I_CZ_A: tp.cz_alpha, K.I_CZ_B: tp.cz_beta, K.I_CM0: tp.cm0, K.I_CM0_SCALE: tp.cm0_scale,
        K.I_CM_A: tp.cm_alpha, K.I_CM_AV: tp.cm_alpha_v_per_fts, K.I_CM_B: tp.cm_beta, K.I_CM_B2: tp.cm_beta2,
        K.I_CN_B: tp.cn_beta, K.I_MOM_SCALE: tp.moment_scale, K.I_YAW_ARM: tp.yaw_arm_ft,
        K.I_CM_SIGN: 1.0 if tp.cm_form == "original" else -1.0, K.I_TAIL_K: tp.tail_angle_gain,
        K.I_MB: dyn.mb, K.I_MW: dyn.mw, K.I_MTOT: dyn.M, K.I_G: dyn.g, K.I_DGAMMA: dyn.Gamma,
        K.I_AERO: 1.0 if dyn.aero else 0.0,
    }
    for k, v in sc.items():
        P[k] = v
    rho_nz = dyn.rho[0] != (0.0, 0.0, 0.0) or dyn.rho[1] != (0.0, 0.0, 0.0)
    P[K.I_RHO_NZ] = 1.0 if rho_nz else 0.0
    gen = rho_nz or dyn.r[0][0] != -dyn.r[1][0] or dyn.r[0][1] != -dyn.r[1][1] or dyn.r[0][2] != -dyn.r[1][2]
    P[K.I_GEOM_GEN] = 1.0 if gen else 0.0
    P[K.I_ARMS] = 1.0 if dyn.arms else 0.0
    P[K.I_JB:K.I_JB + 9] = np.array(dyn.Jb, dtype=float).reshape(9)
    P[K.I_JW:K.I_JW + 9] = np.array(dyn.Jw, dtype=float).reshape(9)
    P[K.I_R:K.I_R + 6] = np.array(dyn.r, dtype=float).reshape(6)
    P[K.I_RHOV:K.I_RHOV + 6] = np.array(dyn.rho, dtype=float).reshape(6)
    for k, arr in ((K.A_Y, w.y), (K.A_C, w.c), (K.A_C075, w.c075), (K.A_C05, w.c05), (K.A_C025, w.c025),
                   (K.A_LOG10CNU, w.log10_c_nu), (K.A_NA_C, w.na_c), (K.A_CS_C, w.cs_c), (K.A_DF_C, w.df_c)):
        P[K.I_ARR + k * n:K.I_ARR + (k + 1) * n] = arr
    return P
