"""The aircraft's flight dynamics -- derivative, integrator, control step, loads: a thin Python API over
the kernels of :mod:`orni_sim.model.kernels` (its ``dynamics``, ``multibody`` and ``tail`` modules).

No equation lives here.  ``FlightDynamics(aircraft, backend=)`` packs the parameter vector once and calls
the kernels of its backend (:mod:`orni_sim.model.backend`): ``"numba"`` (compiled, default) or
``"python"`` (the same kernel code as plain Python).  One control step (all RK4 sub-steps, the
stall-switch location and the output evaluation) is ONE kernel call (``step_eval``).

Units: ft, slug, lbf, s, rad; body FRD, world NED.

params = (it_rad, tail_roll_rad, cm_alpha_scale, tail_effectiveness, flap_omega_radps)

The general 6x6 Newton-Euler form the kernels are tested against is the test oracle
``tests/oracles/multibody.py`` (not part of the package).
"""
from __future__ import annotations

import math

import numpy as np

from orni_sim.model import kernels as _kernels
from orni_sim.model.aircraft import Aircraft
from orni_sim.model.backend import as_params, kernels, resolve_backend
from orni_sim.model.wing_mst import WingMST


def _fparams(params):
    """params as a tuple of 5 floats (one compiled signature whatever the caller passes)."""
    a, b, c, d, e = params
    return (float(a), float(b), float(c), float(d), float(e))


#: the loads dict's names of the output fields whose names differ (the rest are the field names)
LOADS_KEYS = {"vdot": "vel_dot", "wdot": "omega_dot"}
#: the output fields the loads dict leaves out (xdot is deriv's first result; wing_ok makes "wing" None)
_NOT_IN_LOADS = ("wing_ok", "xdot")
#: (key, offset, size) of every loads-dict entry, in the output layout's order (``kernels.OUTPUT``)
_LOAD_SLOTS = tuple((LOADS_KEYS.get(f.name, f.name), _kernels.OUTPUT.offset(f.name), f.size)
                    for f in _kernels.OUTPUT.fields if f.name not in _NOT_IN_LOADS)


def loads_dict(out) -> dict:
    """The kernels' output array (layout ``kernels.OUTPUT``, ``O_*``) -> the loads dict of
    :meth:`FlightDynamics.deriv`, by field name: scalars as floats, vectors as tuples; ``wing`` (one
    wing's lift, side, thrust, moment) is None when the wing was not evaluated (``wing_ok`` 0)."""
    o = out.tolist()
    d = {k: (o[a] if n == 1 else tuple(o[a:a + n])) for k, a, n in _LOAD_SLOTS}
    if o[_kernels.O_WING_OK] == 0.0:
        d["wing"] = None
    return d


class FlightDynamics:
    """Derivative of the 14-state plant, a fixed-step RK4 integrator with stall location, and the loads.

    ``aero``, ``gravity``, ``flapping`` switch parts off (invariant tests).  ``locate_stall`` (default
    True) splits the physics steps at stall-switch instants (docs/model.md section 5).
    """

    def __init__(self, ac: Aircraft, *, aero=True, gravity=True, flapping=True, backend: "str | None" = None):
        self.ac = ac
        self.aero = bool(aero)
        self.backend = resolve_backend(backend)
        self.K = kernels(self.backend)
        self.P = _kernels.pack_params(ac, aero=aero, gravity=gravity, flapping=flapping)
        self._Pk = as_params(self.backend, self.P)
        self.wing = WingMST(ac.wing, ac.air, backend=self.backend)
        self.n = ac.wing.n_sections
        self.g = ac.weight_accel_fts2 if gravity else 0.0    # W / m (ft/s^2)
        self.locate_stall = True
        self._out = np.empty(_kernels.N_OUT)
        self._wc = np.zeros(_kernels.wing_cache_size(self.n))   # step_eval's wing cache (bit-checked per step)

    def set_cm_alpha_reference(self, alpha_rad: float) -> None:
        """The trim alpha (rad) about which a Cm_alpha failure acts (``tail.cm_alpha_error: about_trim``;
        no effect under ``whole``, nor at s_A = 1)."""
        self.P[_kernels.I_CMA_REF] = float(alpha_rad)
        self._Pk = as_params(self.backend, self.P)

    # ------------------------------------------------------------------
    def deriv(self, x, params, mask=None):
        """(xdot as a list of 14 floats, loads dict) at state x; ``mask`` holds the attached/separated flags."""
        xa = np.ascontiguousarray(x, dtype=np.float64)
        n = self.n
        m = np.zeros(n, dtype=np.bool_) if mask is None else np.ascontiguousarray(mask, dtype=np.bool_)
        xd = np.empty(14)
        out = np.empty(_kernels.N_OUT)
        self.K.deriv(self._Pk, xa, _fparams(params), m, 0.0 if mask is None else 1.0, np.empty(n), np.empty(n),
                     xd, out)
        return xd.tolist(), loads_dict(out)

    def loads(self, x, params, mask=None):
        """External loads at state x: dict with per-part FRD forces/moments about O, flow angles, accelerations."""
        return self.deriv(x, params, mask)[1]

    def evaluate(self, x, params):
        """Loads + accelerations at state x (for outputs): dict (keys as ``loads``)."""
        out = self._out
        self.K.evaluate(self._Pk, np.ascontiguousarray(x, dtype=np.float64), _fparams(params), out)
        return loads_dict(out)

    def integrate(self, x, dt, n, params):
        """n RK4 steps of size dt (s) with params held; returns the new state (numpy array)."""
        return self.K.integrate(self._Pk, np.ascontiguousarray(x, dtype=np.float64), float(dt), int(n),
                                _fparams(params), bool(self.locate_stall))

    def step_eval(self, x, dt, n, params):
        """ONE control step: (new state ndarray, loads dict at it) -- a single kernel call
        (``step_eval_cached``: the wing results of the last output evaluation are reused when x is its state)."""
        out = self._out
        xn = self.K.step_eval_cached(self._Pk, np.ascontiguousarray(x, dtype=np.float64), float(dt), int(n),
                                     _fparams(params), bool(self.locate_stall), out, self._wc)
        return xn, loads_dict(out)

    def wing_loads(self, U, alpha_b, phase, omega, q_radps=0.0, mask=None):
        """ONE wing (lift_lbf, side_lbf, thrust_lbf, moment_lbf_ft) (= WingMST.loads)."""
        return self.wing.loads(U, alpha_b, phase, omega, q_radps, mask)

    def tail_loads(self, vel_body_fts, alpha_rad, beta_rad, it_rad, roll_rad, cm_alpha_scale=1.0,
                   tail_effectiveness=1.0):
        """Tail force (lbf, FRD) and moment (lbf ft, about the cg) (= tail.tail_loads)."""
        u, v, w = vel_body_fts
        X, Fy, Fz, M, N = self.K.tail_loads(self._Pk, float(u), float(v), float(w), float(alpha_rad),
                                            float(beta_rad), float(it_rad), float(roll_rad),
                                            float(cm_alpha_scale), float(tail_effectiveness))
        return (X, Fy, Fz), (0.0, M, N)

    def accelerations(self, v, w, gamma, gd, gdd, F, Mo):
        """(vdot, wdot) (body axes) for total external force F (lbf) and moment about O Mo (lbf ft)."""
        g = float(gamma)
        r = self.K.accelerations(self._Pk, float(v[0]), float(v[1]), float(v[2]), float(w[0]), float(w[1]),
                                 float(w[2]), math.cos(g), math.sin(g), float(gd), float(gdd), float(F[0]),
                                 float(F[1]), float(F[2]), float(Mo[0]), float(Mo[1]), float(Mo[2]))
        return tuple(r[:3]), tuple(r[3:])

    def pitch_inertia_terms(self, omega_body_radps, vel_body_fts, gamma, gdot, gddot, g_body_fts2=None):
        """Pitch axis of the solved dynamics: qdot = (M_y,ext + other) / I_eff -> (I_eff slug ft^2, other lbf ft).

        I_eff = 1 / (A^-1)[4,4] (the pitch response to a pure pitching moment about O); other = I_eff qdot
        with no aerodynamic load (gyroscopic / inertia-coupling / flapping-inertia terms, plus the wings'
        weight moment when ``g_body_fts2`` is given).  Exact for the symmetric aircraft.
        """
        w0, w1, w2 = omega_body_radps
        v0, v1, v2 = vel_body_fts
        g0, g1, g2 = (0.0, 0.0, 0.0) if g_body_fts2 is None else g_body_fts2
        I_eff, other = self.K.pitch_inertia_terms(
            self._Pk, float(w0), float(w1), float(w2), float(v0), float(v1), float(v2), float(gamma), float(gdot),
            float(gddot), float(g0), float(g1), float(g2))
        return float(I_eff), float(other)


def pitch_inertia_terms(model, out):
    """(I_eff_slug_ft2, other_moment_lbf_ft) at a PlantOutput-like ``out`` (thesis units).

    ``model`` is an Aircraft or a FlightDynamics.  Uses out.omega_body_radps, out.vel_body_fts,
    out.flap_angle_rad, out.flap_rate_radps, out.flap_freq_hz (gddot = -(2 pi f)^2 gamma) and
    the attitude (out.quat_ned_frd) for the wing-weight moment.
    """
    dyn = model if isinstance(model, FlightDynamics) else FlightDynamics(model)
    om = 2.0 * math.pi * out.flap_freq_hz
    gam = out.flap_angle_rad
    qw, qx, qy, qz = out.quat_ned_frd
    g_body = dyn.K.gravity_body(float(qw), float(qx), float(qy), float(qz), float(dyn.ac.weight_accel_fts2))
    return dyn.pitch_inertia_terms(out.omega_body_radps, out.vel_body_fts, gam, out.flap_rate_radps,
                                   -om * om * gam, g_body)
