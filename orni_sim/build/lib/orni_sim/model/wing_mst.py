"""DeLaurier modified strip theory wing (thesis ch. 2, Appendix A ``Lift_wing_mov``): the Python API.

The equations are :mod:`orni_sim.model.kernels.wing` (``wing_loads``, ``stall_margin``, ``wing_cycle``,
``strip_arm_moment``, ``wing_body_force``, ``flap_kinematics``); this module only wraps them.  The kernels
take the flap phase, the flap angle and alpha_b as (cos, sin) pairs; the wrappers take the angles.  Their
test oracle, the statement-by-statement transcription of Appendix A, is ``tests/oracles/appendix_a_plain.py``.

Units: ft, lbf, s, rad (Beta0 in deg/ft as the thesis).

Public API
----------
``WingMST(wing: WingParams, air: AirParams, backend=None)``
    ``.loads(U_fts, alpha_b_rad, phase_rad, omega_radps, q_radps=0.0, mask=None, with_arms=False)``
        -> (lift_lbf, side_lbf, thrust_lbf, moment_lbf_ft) of ONE wing at one instant.  lift = cos(gamma) sum dL
        (the vertical, wind-axis part, positive up), side = sin(gamma) sum dL (magnitude of the inboard dihedral
        component; the port wing pushes +y, the starboard wing -y), thrust = sum dT (along the flight path,
        positive forward), moment = the pitching moment of this wing (lbf ft, positive nose-up) =
        moment_wings/2 x Appendix A dM_t.  ``with_arms`` appends sum(y_i dL_i), sum(y_i dT_i) (lbf ft).
    ``.strips(U, alpha_b, phase, omega, q=0, mask=None)`` -> (dL[n], dT[n], attached[n]) section loads (lbf).
    ``.stall_margin(...)`` / ``.attached_mask(...)``: the Appendix A criterion per section.
    ``.cycle(U_fts, alpha_b_rad, freq_hz, n=360)`` -> dict of BOTH-wing totals over one cycle
        (``phase_rad``, ``lift_lbf``, ``thrust_lbf``, ``moment_lbf_ft``, ``flap_angle_rad``,
        ``attached_fraction``), the Appendix A outputs.
``strip_arm_moment(yL, yT, gamma, alpha_b, sy)`` -> moment (lbf ft) about the hinge of the strip forces at
    their own positions (``load_application: strips``).
``wing_body_loads(lift, side, thrust, moment, alpha_b, sign)`` -> (F_frd[3], M_frd[3]) of one wing
    (sign = +1 port, -1 starboard).

Phase: ``phase = omega t`` (integrated by the plant when the frequency varies); flapping angle
gamma = Gamma cos(phase), rate = -Gamma omega sin(phase) (Appendix A ``c1``).
"""
from __future__ import annotations

import math

import numpy as np

from orni_sim.model import kernels as _kernels
from orni_sim.model.aircraft import AirParams, WingParams
from orni_sim.model.backend import as_params, default_kernels, kernels, resolve_backend


#: (name, row) of wing_cycle's output (``kernels.CYCLE``): the keys of WingMST.cycle
_CYCLE_ROWS = tuple((f.name, _kernels.CYCLE.offset(f.name)) for f in _kernels.CYCLE.fields)


class WingMST:
    """One wing panel (12 strips) of the DeLaurier model; both wings see the same flow (Appendix A)."""

    def __init__(self, wing: WingParams, air: AirParams, backend: "str | None" = None):
        self.p = wing
        self.air = air
        self.backend = resolve_backend(backend)
        self.K = kernels(self.backend)
        self.P = _kernels.pack_wing(wing, air)
        self._Pk = as_params(self.backend, self.P)
        self._compiled = self.K is _kernels and _kernels.NUMBA_ERROR is None   # results already Python floats
        n = wing.n_sections
        self.n = n
        self.y = np.array(wing.ys_ft, dtype=float)
        self.c = np.array(wing.chords_ft, dtype=float)
        self.Gamma = wing.flap_amplitude_rad
        self._dL = np.empty(n)
        self._dT = np.empty(n)
        self._mask = np.zeros(n, dtype=np.bool_)
        self._nomarg = self._dL[0:0]                # no stall margins wanted

    # ------------------------------------------------------------------
    def flap_kinematics(self, phase_rad, omega_radps):
        """(gamma_rad, gamma_dot_radps, gamma_ddot_radps2) for constant omega."""
        ph = float(phase_rad)
        return self.K.flap_kinematics(float(self.Gamma), math.cos(ph), math.sin(ph), float(omega_radps))

    def stall_margin(self, U, alpha_b, phase, omega, q_radps=0.0):
        """Appendix A criterion minus the stall angle (rad) per section: > 0 means separated."""
        out = np.empty(self.n)
        self.K.stall_margin(self._Pk, float(U), float(alpha_b), float(phase), float(omega), float(q_radps), out)
        return out

    def attached_mask(self, U, alpha_b, phase, omega, q_radps=0.0):
        """Boolean array: which sections have attached flow (Appendix A criterion) at this instant."""
        return self.stall_margin(U, alpha_b, phase, omega, q_radps) <= 0.0

    def _eval(self, U, alpha_b, phase, omega, q_radps, mask):
        if mask is None:
            m, use = self._mask, 0.0
        else:
            m, use = np.ascontiguousarray(mask, dtype=np.bool_), 1.0
        ph = float(phase)
        r = self.K.wing_loads(self._Pk, float(U), float(alpha_b), math.cos(ph), math.sin(ph), float(omega),
                              float(q_radps), m, use, self._dL, self._dT, self._nomarg, 0.0, 0.0, 0.0)
        return (r if self._compiled else tuple(map(float, r))), m

    def loads(self, U, alpha_b, phase, omega, q_radps=0.0, mask=None, with_arms=False):
        """One wing at one instant -> (lift_lbf, side_lbf, thrust_lbf, moment_lbf_ft); see module doc.

        ``mask`` (bool array) overrides the attached/separated criterion (the integrator holds the
        mask over a physics step so the right-hand side is smooth inside the step).
        ``with_arms``: also return the spanwise first moments of the strip loads,
        ``sum(y_i dL_i)`` and ``sum(y_i dT_i)`` (lbf ft, y from the hinge along the wing), for the
        ``load_application: strips`` option (each strip's force at its own position).
        """
        r, _ = self._eval(U, alpha_b, phase, omega, q_radps, mask)
        if with_arms:
            yL, yT = self.K.strip_first_moments(self._Pk, self._dL, self._dT)
            return tuple(r) + (float(yL), float(yT))
        return r

    def strips(self, U, alpha_b, phase, omega, q_radps=0.0, mask=None):
        """(dL, dT, attached): the section lift and thrust (lbf, wind axes, one wing) and the attached flags."""
        _, m = self._eval(U, alpha_b, phase, omega, q_radps, mask)
        return self._dL.copy(), self._dT.copy(), m.copy()

    def cycle(self, U, alpha_b, freq_hz, n=360):
        """Both-wing totals over one flapping cycle at n equally spaced phases (Appendix A outputs)."""
        out = np.empty((_kernels.N_CYCLE, int(n)))
        self.K.wing_cycle(self._Pk, float(U), float(alpha_b), float(2 * math.pi * freq_hz), int(n), out)
        return {name: out[row] for name, row in _CYCLE_ROWS}                             # rows by name


def strip_arm_moment(yL, yT, gamma, alpha_b, sy):
    """Moment (lbf ft, body FRD, about the hinge) of one wing's strip forces at their own positions
    (``sy`` = -1 port, +1 starboard; see ``kernels.strip_arm_moment``)."""
    g, a = float(gamma), float(alpha_b)
    return default_kernels().strip_arm_moment(float(yL), float(yT), math.cos(g), math.sin(g), math.cos(a),
                                              math.sin(a), float(sy))


def wing_body_loads(lift, side, thrust, moment, alpha_b, sign):
    """Per-wing body-FRD force (lbf) and aerodynamic moment (lbf ft) from wind-axis lift/thrust.

    Force = thrust along the flight path (cos a, 0, sin a) + lift perpendicular, up (sin a, 0, -cos a)
    + dihedral side force sign*side along +y (sign +1 port, -1 starboard).  Moment = (0, moment, 0).
    """
    a = float(alpha_b)
    F = default_kernels().wing_body_force(float(lift), float(side), float(thrust), math.cos(a), math.sin(a),
                                          float(sign))
    return (tuple(F), (0.0, moment, 0.0))
