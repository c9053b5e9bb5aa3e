"""Dynamic inverse (thesis section 5.4, eq 81): pseudo-control v -> tail setting angle i_t.

The pitch equation of the body + two flapping wings (body FRD, about the system cg)::

    I_yy(gamma) dq/dt = M_wings + M_tail(i_t) + M_other
    M_other = - dI_yy/dt q - (I_xx - I_zz) p r

is solved for the tail moment the commanded pitch acceleration v (rad/s^2) needs,

    M_tail_req = I_yy v - M_wings - M_other,

and the NOMINAL tail model (``orni_sim.model.tail.tail_pitch_moment``, s_A = s_B = 1) is
inverted for i_t.  That model is affine in i_t, M_tail = M0 + (dM/di_t) i_t, so
i_t = (M_tail_req - M0) / (dM/di_t) is exact.  Inputs:

* ``M_wings`` -- the LIVE wing pitching moments the plant publishes (port + starboard, the
  thesis's "Out 1 / Out 2", Table 12), taken at the latest sample;
* ``I_yy``, ``dI_yy/dt`` and the coupling term -- the nominal mass properties from the
  aircraft config at the measured flap angle/rate: each wing's inertia rotated by
  R_x(+-gamma).  ``inertia_model: rigid`` uses the closed-form expressions below (1.3 us a
  call); ``multibody`` calls the flight model's kernel ``kernels.pitch_inertia_terms`` through
  ``orni_sim.model.dynamics.FlightDynamics.pitch_inertia_terms`` (the plant's own equations, general
  wing-cg offsets, 1.5 us a call; the former numpy 6x6 form took ~500 us); ``auto`` (default)
  picks rigid when the wing cg offsets rho_i are zero, as in Table 14: then the wing cgs stay
  fixed and the two agree to 1e-16 (checked in tests/test_control_inverse.py, both also against
  the 6x6 oracle tests/oracles/multibody.py);
* airspeed, alpha, beta from the state.

Mid-step evaluation (``predict_half_step``, on in config/control_*.yaml): the command is
held over the control step [t_k, t_k + dt] while the wings keep flapping, so the inverse is
evaluated at the state extrapolated half a step ahead, x_k + (x_k - x_{k-1}) / 2, for
airspeed, alpha, beta, the wing moments and the flap angle/rate.  Evaluated at t_k instead,
the inverse leaves a one-sided error of dM/dt dt/2 whose correlation with the tail's own
state dependence gives a small DC bias (~0.03 rad/s^2 here): harmless for the PI (its
integral removes it) but, with no integral, it makes the PD hold a steady q offset, theta
ramps up, the airspeed decays and the tail loses its authority (measured: PD nominal
diverged at t = 22.8 s without it, tracks with it; see the campaign report).

Guard: dM/di_t = 5 qSc k slope(V) vanishes at V = 3.3182/0.3053 = 10.87 ft/s.  When
|dM/di_t| < ``effectiveness_floor_lbf_ft_per_rad`` the inverse divides by the floor with
the sign of dM/di_t (sign at V -> 0 side kept when exactly zero: the sign at the design
speed, negative, is used) and sets ``guard_active``.

Limits, applied in this order: rate (|i_t - i_t_prev| <= rate_max dt, if rate_max > 0),
then angle [min, max].  Flags ``rate_limited`` and ``saturated``; ``saturation_direction``
is +1 / -1 when the angle (or rate) limit held the command below / above what the inverse
asked for, 0 otherwise (used by the optional anti-windup).

The equations are the kernels ``kernels.inverse_solve`` and ``kernels.rigid_inertia_terms`` (one
source with the compiled MRAC step); this class derives their parameter block once
(:func:`inverse_params`) and keeps the previous sample (its state).
"""
from __future__ import annotations

from dataclasses import asdict, dataclass, replace

import numpy as np

from orni_sim.base.schema import param
from orni_sim.model import kernels as _sk
from orni_sim.model import tail as tail_model
from orni_sim.model.dynamics import FlightDynamics

from orni_control.core import kernels as K
from orni_control.core.kernels import StateSlots, kernels_for
from orni_control.core.controller import pack_input


@dataclass(frozen=True, kw_only=True)
class InverseConfig:
    """``inverse:`` section.  The angle / rate limits are not read from it: None = the aircraft's
    actuator limits (tail.actuator in config/slowhawk.yaml, the one place they are set); tests pass
    others; a rate of 0 = no rate limit."""
    tail_pitch_min_rad: "float | None" = None
    tail_pitch_max_rad: "float | None" = None
    tail_pitch_rate_max_radps: "float | None" = None
    effectiveness_floor_lbf_ft_per_rad: float = param(0.05, unit="lbf ft/rad", min=0.0, exclusive_min=True,
                                                      doc="|dM/di_t| below which the inverse divides by the floor")
    include_inertia_coupling: bool = param(True, doc="use M_other (dI/dt q, (Ixx - Izz) p r)")
    inertia_model: str = param("auto", choices=("auto", "rigid", "multibody"),
                               doc="rigid (closed form) | multibody (kernel) | auto (rigid when wing cg offsets are 0)")
    predict_half_step: bool = param(False, doc="evaluate at the mid-step state, extrapolated linearly")

    def as_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class InverseSolution:
    tail_pitch_rad: float
    tail_pitch_unlimited_rad: float
    effectiveness_lbf_ft_per_rad: float          # dM/di_t of the nominal tail (unguarded), FRD
    required_tail_moment_lbf_ft: float
    inertia_slug_ft2: float
    saturated: bool
    rate_limited: bool
    guard_active: bool
    saturation_direction: int


def resolved_inverse_config(aircraft, config: InverseConfig) -> InverseConfig:
    """``config`` with the limits left None taken from the aircraft's actuator (tail.actuator)."""
    tp = aircraft.tail
    return replace(config, **{k: v for k, v in (
        ("tail_pitch_min_rad", tp.pitch_min_rad), ("tail_pitch_max_rad", tp.pitch_max_rad),
        ("tail_pitch_rate_max_radps", tp.pitch_rate_max_radps)) if getattr(config, k) is None})


def uses_multibody(aircraft, config: InverseConfig) -> bool:
    """``inertia_model``: multibody, or auto with wing cg offsets (rigid when they are zero, as in Table 14)."""
    m = aircraft.mass
    rho0 = not any(any(x) for x in (m.wing_cg_port_ft, m.wing_cg_stbd_ft))
    mode = config.inertia_model
    return mode == "multibody" or (mode == "auto" and not rho0)


def inverse_params(aircraft, config: InverseConfig) -> np.ndarray:
    """The inverse's parameter block (``kernels.INV_PARAMS``) of a RESOLVED config and the nominal aircraft."""
    m = aircraft.mass
    Ib, Iw = m.body_inertia_slug_ft2, m.wing_inertia_slug_ft2
    hp, hs, mw = m.hinge_port_ft, m.hinge_stbd_ft, m.wing_slug
    # sign used when dM/di_t is exactly zero: its sign at the trim airspeed
    _, d_design = tail_model.tail_pitch_moment(aircraft.sim.trim_airspeed_fts, 0.0, 0.0, 0.0, aircraft.tail)
    return K.INV_PARAMS.pack({
        "min_rad": config.tail_pitch_min_rad, "max_rad": config.tail_pitch_max_rad,
        "rate_max_radps": config.tail_pitch_rate_max_radps,
        "floor_lbf_ft_per_rad": config.effectiveness_floor_lbf_ft_per_rad,
        "coupling": config.include_inertia_coupling, "multibody": uses_multibody(aircraft, config),
        "predict": config.predict_half_step, "design_sign": 1.0 if d_design >= 0.0 else -1.0,
        "ib_xx": Ib[0][0], "ib_yy": Ib[1][1], "ib_zz": Ib[2][2], "iw_xx": Iw[0][0], "iw_yy": Iw[1][1], "iw_zz": Iw[2][2],
        # parallel-axis terms of the wing cgs (at the hinges) about the body cg
        "par_yy": mw * (hp[0] ** 2 + hp[2] ** 2 + hs[0] ** 2 + hs[2] ** 2),
        "par_xx": mw * (hp[1] ** 2 + hp[2] ** 2 + hs[1] ** 2 + hs[2] ** 2),
        "par_zz": mw * (hp[0] ** 2 + hp[1] ** 2 + hs[0] ** 2 + hs[1] ** 2)})


class DynamicInverse(StateSlots):
    PARAMS, STATE = K.INV_PARAMS, K.INV_STATE    # its blocks of a controller's cp / cs (the previous sample)
    N_STATE = STATE.size

    def __init__(self, aircraft, config: InverseConfig, dt_s: float, *, backend: "str | None" = None):
        self.ac = aircraft
        self.cfg = resolved_inverse_config(aircraft, config)
        self.dt_s = float(dt_s)
        self._ip = inverse_params(aircraft, self.cfg)
        self._use_multibody = bool(self._ip[K.IP_MULTIBODY])
        self._design_sign = float(self._ip[K.IP_DESIGN_SIGN])
        #: the nominal flight-model parameter vector (tail model and multibody inertia of the kernels)
        self._Pc = _sk.pack_params(aircraft)
        self._mb = FlightDynamics(aircraft) if self._use_multibody else None
        self._K = kernels_for(backend)
        self._in = np.empty(K.N_IN)
        self._res = np.empty(K.N_ST)
        self._init_state()

    def pitch_inertia_terms(self, flap_angle_rad: float, flap_rate_radps: float, p_radps: float,
                            q_radps: float, r_radps: float) -> tuple[float, float]:
        """(I_yy slug ft^2, M_other lbf ft) of the nominal body + wings at the flap state.

        Wing 1 (port) rotated by R_x(+gamma), wing 2 (starboard) by R_x(-gamma) (Appendix C);
        wing cg at the hinge; the hinges' parallel-axis contribution m (x^2 + z^2) to I_yy.
        """
        Iyy, M_other = self._K.rigid_inertia_terms(self._ip, float(flap_angle_rad), float(flap_rate_radps),
                                                   float(p_radps), float(q_radps), float(r_radps))
        return float(Iyy), float(M_other)

    def reset(self) -> None:
        self._s[:] = 0.0

    @property
    def _prev(self) -> "tuple | None":
        """(airspeed, alpha, beta, M_wings, flap angle, flap rate) of the previous sample, or None."""
        s = self._s
        if s[K.IS_HAS_PREV] == 0.0:
            return None
        return tuple(float(x) for x in s[K.IS_PREV:K.IS_PREV + 6])

    @_prev.setter
    def _prev(self, value: "tuple | None") -> None:
        s = self._s
        if value is None:
            s[:] = 0.0
        else:
            s[K.IS_HAS_PREV] = 1.0
            s[K.IS_PREV:K.IS_PREV + 6] = [float(x) for x in value]

    def solve(self, inp, v_radps2: float, it_prev_rad: float) -> InverseSolution:
        r = self._res
        self._K.inverse_solve(self._ip, self._s, self._Pc, pack_input(inp, self._in), float(v_radps2),
                              float(it_prev_rad), self.dt_s, r)
        return InverseSolution(float(r[K.ST_TAIL_PITCH_CMD_RAD]), float(r[K.ST_INTERNAL_TAIL_PITCH_UNLIMITED_RAD]),
                               float(r[K.ST_CONTROL_EFFECTIVENESS_LBF_FT_PER_RAD]),
                               float(r[K.ST_INTERNAL_TAIL_MOMENT_REQUIRED_LBF_FT]),
                               float(r[K.ST_INTERNAL_PITCH_INERTIA_SLUG_FT2]), bool(r[K.ST_TAIL_PITCH_SATURATED]),
                               bool(r[K.ST_TAIL_PITCH_RATE_LIMITED]), bool(r[K.ST_INVERSE_GUARD_ACTIVE]),
                               int(r[K.ST_INTERNAL_SATURATION_DIRECTION]))
