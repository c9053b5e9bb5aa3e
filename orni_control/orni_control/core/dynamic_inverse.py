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
  call); ``multibody`` calls the flight model's kernel ``_kernels.pitch_inertia_terms`` through
  ``orni_sim.model.fastdyn.FastDynamics.pitch_inertia_terms`` (the plant's own equations, general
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
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass, replace

from orni_sim.base.schema import param

from orni_sim.model import tail as tail_model
from orni_sim.model.fastdyn import FastDynamics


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


def _wing_yy(I, g):
    """yy element and d/dgamma of R_x(g) I R_x(g)^T for a diagonal I = (Ixx, Iyy, Izz)."""
    c, s = math.cos(g), math.sin(g)
    Iyy, Izz = I[1][1], I[2][2]
    return Iyy * c * c + Izz * s * s, (Izz - Iyy) * 2.0 * s * c


class DynamicInverse:
    def __init__(self, aircraft, config: InverseConfig, dt_s: float):
        self.ac = aircraft
        tp = aircraft.tail
        config = replace(config, **{k: v for k, v in (
            ("tail_pitch_min_rad", tp.pitch_min_rad), ("tail_pitch_max_rad", tp.pitch_max_rad),
            ("tail_pitch_rate_max_radps", tp.pitch_rate_max_radps)) if getattr(config, k) is None})
        self.cfg = config
        self.dt_s = float(dt_s)
        m = aircraft.mass
        self._Ib = m.body_inertia_slug_ft2
        self._Iw = m.wing_inertia_slug_ft2
        # parallel-axis terms of the wing cgs about the body cg (constant with rho = 0: hinges on y)
        self._mw = m.wing_slug
        self._hp = m.hinge_port_ft
        self._hs = m.hinge_stbd_ft
        self._Ixx_zz_const = None
        # sign used when dM/di_t is exactly zero: its sign at the trim airspeed
        rho0 = not any(any(x) for x in (m.wing_cg_port_ft, m.wing_cg_stbd_ft))
        mode = config.inertia_model
        self._use_multibody = mode == "multibody" or (mode == "auto" and not rho0)
        self._mb = FastDynamics(aircraft) if self._use_multibody else None
        _, d_design = tail_model.tail_pitch_moment(aircraft.sim.trim_airspeed_fts, 0.0, 0.0, 0.0, aircraft.tail)
        self._design_sign = 1.0 if d_design >= 0.0 else -1.0

    def pitch_inertia_terms(self, flap_angle_rad: float, flap_rate_radps: float, p_radps: float,
                            q_radps: float, r_radps: float) -> tuple[float, float]:
        """(I_yy slug ft^2, M_other lbf ft) of the nominal body + wings at the flap state.

        Wing 1 (port) rotated by R_x(+gamma), wing 2 (starboard) by R_x(-gamma) (Appendix C);
        wing cg at the hinge; the hinges' parallel-axis contribution m (x^2 + z^2) to I_yy.
        """
        g, gd = flap_angle_rad, flap_rate_radps
        Ib, Iw = self._Ib, self._Iw
        yy1, d1 = _wing_yy(Iw, g)
        yy2, d2 = _wing_yy(Iw, -g)
        hp, hs, mw = self._hp, self._hs, self._mw
        par = mw * (hp[0] ** 2 + hp[2] ** 2 + hs[0] ** 2 + hs[2] ** 2)
        Iyy = Ib[1][1] + yy1 + yy2 + par
        if not self.cfg.include_inertia_coupling:
            return Iyy, 0.0
        Iyy_dot = d1 * gd + d2 * (-gd)
        # Ixx and Izz of the system (rotated wing inertias: xx unchanged, zz = Iyy s^2 + Izz c^2)
        c, s = math.cos(g), math.sin(g)
        wxx = Iw[0][0]
        wzz = Iw[1][1] * s * s + Iw[2][2] * c * c
        par_xx = mw * (hp[1] ** 2 + hp[2] ** 2 + hs[1] ** 2 + hs[2] ** 2)
        par_zz = mw * (hp[0] ** 2 + hp[1] ** 2 + hs[0] ** 2 + hs[1] ** 2)
        Ixx = Ib[0][0] + 2.0 * wxx + par_xx
        Izz = Ib[2][2] + 2.0 * wzz + par_zz
        M_other = -Iyy_dot * q_radps - (Ixx - Izz) * p_radps * r_radps
        return Iyy, M_other

    def reset(self) -> None:
        self._prev = None

    def _mid_step(self, inp):
        """(airspeed, alpha, beta, M_wings, flap angle, flap rate) extrapolated half a control step
        ahead from this sample and the previous one: the command is held over [t_k, t_k+dt], so the
        mid-step state is what the zero-order-held tail acts on on average."""
        now = (inp.airspeed_fts, inp.alpha_rad, inp.beta_rad,
               inp.moment_port_lbf_ft[1] + inp.moment_stbd_lbf_ft[1], inp.flap_angle_rad, inp.flap_rate_radps)
        prev = getattr(self, "_prev", None)
        self._prev = now
        if prev is None or not self.cfg.predict_half_step:
            return now
        return tuple(a + 0.5 * (a - b) for a, b in zip(now, prev))

    def solve(self, inp, v_radps2: float, it_prev_rad: float) -> InverseSolution:
        cfg = self.cfg
        p, q, r = inp.omega_body_radps
        V, alpha, beta, M_wings, gam, gdot = self._mid_step(inp)
        if self._use_multibody:
            om = 2.0 * math.pi * inp.flap_freq_hz
            Iyy, M_other = self._mb.pitch_inertia_terms(inp.omega_body_radps, inp.vel_body_fts, gam,
                                                        gdot, -om * om * gam)
            if not self.cfg.include_inertia_coupling:
                M_other = 0.0
        else:
            Iyy, M_other = self.pitch_inertia_terms(gam, gdot, p, q, r)
        M_req = Iyy * v_radps2 - M_wings - M_other
        M0, dM = tail_model.tail_pitch_moment(V, alpha, beta, 0.0, self.ac.tail)
        floor = cfg.effectiveness_floor_lbf_ft_per_rad
        guard = abs(dM) < floor
        if guard:
            sgn = self._design_sign if dM == 0.0 else (1.0 if dM > 0.0 else -1.0)
            d_use = sgn * floor
        else:
            d_use = dM
        it_raw = (M_req - M0) / d_use
        it = it_raw
        rate_limited = False
        sat_dir = 0
        if cfg.tail_pitch_rate_max_radps > 0.0:
            dmax = cfg.tail_pitch_rate_max_radps * self.dt_s
            if it > it_prev_rad + dmax:
                it = it_prev_rad + dmax
                rate_limited = True
                sat_dir = 1
            elif it < it_prev_rad - dmax:
                it = it_prev_rad - dmax
                rate_limited = True
                sat_dir = -1
        saturated = False
        if it > cfg.tail_pitch_max_rad:
            it = cfg.tail_pitch_max_rad
            saturated = True
            sat_dir = 1
        elif it < cfg.tail_pitch_min_rad:
            it = cfg.tail_pitch_min_rad
            saturated = True
            sat_dir = -1
        if not math.isfinite(it):
            it = it_prev_rad if math.isfinite(it_prev_rad) else 0.0
            saturated = True
        return InverseSolution(float(it), float(it_raw), float(dM), float(M_req), float(Iyy),
                               saturated, rate_limited, guard, sat_dir)
