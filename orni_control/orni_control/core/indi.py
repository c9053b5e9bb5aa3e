"""Incremental nonlinear dynamic inversion (INDI) of the pitch rate: the second shipped controller.

After Sieberling, Chu and Mulder (2010) and Smeur, Chu and de Croon (2016).  Thesis units, body FRD:

    q_m, dq_m/dt = reference_model(q_cmd)                         (the MRAC's, sec 5.2)
    v    = dq_m/dt + K (q_m - q) + u_ad                            (virtual control, rad/s^2)
    G    = (dM/di_t) / I_yy                                        (the NOMINAL tail model and inertia)
    i_t  = i_t,f + (v - dq/dt_f) / G                               (rad), then the rate and angle limits

``dq/dt_f`` is the measured pitch acceleration and ``i_t,f`` the applied tail angle, both through the SAME
filter (synchronisation: the increment compares the acceleration with the tail angle that produced it).
The filter takes the 3.24-Hz flapping out of the measurement: a second-order low-pass or a notch at the
flapping frequency (``indi.filter``), chosen on the campaign (docs/model.md sec 9).  INDI needs no model
of the aerodynamic moments: whatever moment the aircraft has, the increment acts on top of it; only
the control effectiveness G comes from the model (guarded where dM/di_t vanishes, as the MRAC's inverse).
The Adaptive Bias Corrector is available (``controller.adaptation``; e_m = (v - u_ad) - dq/dt_f) and off
in the shipped scenarios; the lateral PI is the MRAC's.

Config: ``config/control_indi.yaml`` (:class:`INDIConfig`).  The step is the kernel :func:`indi_step`
(the lanes run it compiled); :class:`INDI` packs its parameter and state blocks and calls it.
"""
from __future__ import annotations

import math
import sys
from dataclasses import dataclass, replace

import numpy as np

from orni_sim.base.kernelkit import KernelSet
from orni_sim.base.layout import Block, F, Layout
from orni_sim.base.schema import as_mapping, param, section
from orni_sim.model import kernels as _sk
from orni_sim.model.backend import kernels as _physics_kernels, resolve_backend

from orni_control.core import kernels as K
from orni_control.core import controller as _controller
from orni_control.core.adaptive_bias import ABCConfig, AdaptiveBiasCorrector
from orni_control.core.controller import STEP_SIGNATURE, Controller, ControllerCommand, command_from_status, pack_input
from orni_control.core.dynamic_inverse import InverseConfig, inverse_params, resolved_inverse_config
from orni_control.core.lateral import LateralConfig, LateralPI
from orni_control.core.reference_model import ReferenceModel, ReferenceModelConfig

kernel = KernelSet(__name__, __file__, depends_on=(K, _sk, _controller))

FILTERS = ("lowpass", "notch", "none")


# ---------------------------------------------------------------------------------------------
# configuration
@dataclass(frozen=True, kw_only=True)
class INDIGains:
    """``indi:`` section."""
    gain_per_s: float = param(10.0, unit="1/s", min=0.0, max=1e4, doc="K on q_m - q (1/s)")
    filter: str = param("lowpass", choices=FILTERS, doc="the filter on dq/dt and i_t: lowpass | notch | none")
    cutoff_hz: float = param(2.0, unit="Hz", min=0.01, max=90.0, doc="lowpass: second-order Butterworth cutoff")
    notch_hz: float = param(3.24, unit="Hz", min=0.01, max=90.0, doc="notch: centre (the flapping frequency)")
    notch_q: float = param(1.0, min=0.05, max=100.0, doc="notch: quality factor (centre / bandwidth)")


@dataclass(frozen=True, kw_only=True)
class INDIConfig:
    """config/control_indi.yaml, resolved (thesis units)."""
    mode: str = param(choices=("indi",), doc="indi")
    reference_model: ReferenceModelConfig = section(ReferenceModelConfig, doc="sec 5.2 (the MRAC's)")
    indi: INDIGains = section(INDIGains, doc="the INDI law and its filter")
    adaptive_bias: ABCConfig = section(ABCConfig, doc="sec 5.5 (off unless the scenario turns it on)")
    inverse: InverseConfig = section(InverseConfig, doc="the nominal effectiveness's guard and the tail limits")
    lateral: LateralConfig = section(LateralConfig, doc="sec 5.7.3 (the MRAC's)")
    notes: str = param("", doc="free text")
    source: str = ""

    def as_dict(self) -> dict:
        return as_mapping(self)


def biquad_coefficients(kind: str, dt_s: float, cutoff_hz: float, notch_hz: float, notch_q: float) -> tuple:
    """(b0, b1, b2, a1, a2) of the filter, bilinear transform with the frequency prewarped (the digital
    filter's cutoff / notch is exactly the one asked for); ``none``: the identity."""
    if kind == "none":
        return (1.0, 0.0, 0.0, 0.0, 0.0)
    f = cutoff_hz if kind == "lowpass" else notch_hz
    w = 2.0 * math.pi * f * dt_s
    if not 0.0 < w < math.pi:
        raise ValueError(f"indi filter at {f} Hz is at or above the Nyquist frequency of a {dt_s} s step")
    k = math.tan(w / 2.0)
    if kind == "lowpass":            # Butterworth: H(s) = 1 / (s^2 + sqrt2 s + 1)
        n = 1.0 / (1.0 + math.sqrt(2.0) * k + k * k)
        return (k * k * n, 2.0 * k * k * n, k * k * n, 2.0 * (k * k - 1.0) * n, (1.0 - math.sqrt(2.0) * k + k * k) * n)
    n = 1.0 / (1.0 + k / notch_q + k * k)     # notch: H(s) = (s^2 + 1) / (s^2 + s / Q + 1)
    return ((1.0 + k * k) * n, 2.0 * (k * k - 1.0) * n, (1.0 + k * k) * n, 2.0 * (k * k - 1.0) * n,
            (1.0 - k / notch_q + k * k) * n)


# ---------------------------------------------------------------------------------------------
# layouts: each part's block
BIQUAD = Layout("biquad", [F("b0"), F("b1"), F("b2"), F("a1"), F("a2")])
BIQUAD_STATE = Layout("biquad state", [F("x1"), F("x2"), F("y1"), F("y2"), F("started", kind="flag")])
INDI_PARAMS = Layout("INDI parameters", [
    F("dt", unit="s"), F("gain_per_s", unit="1/s"), F("desired_error", kind="flag"),
    Block("ref", K.REF_PARAMS), Block("filt", BIQUAD), Block("abc", K.ABC_PARAMS), Block("lat", K.LAT_PARAMS),
    Block("inv", K.INV_PARAMS)])
INDI_STATE = Layout("INDI state", [
    Block("ref", K.REF_STATE), Block("fq", BIQUAD_STATE, doc="the filter on dq/dt"),
    Block("fi", BIQUAD_STATE, doc="the same filter on the applied i_t"), Block("abc", K.ABC_STATE),
    Block("lat", K.LAT_STATE), F("v_prev_radps2", unit="rad/s^2"), F("has_v_prev", kind="flag"),
    F("u_ad_prev_radps2", unit="rad/s^2"), F("qdot_f_radps2", unit="rad/s^2", doc="the last filtered dq/dt"),
    F("it_prev_rad", unit="rad"), F("has_it_prev", kind="flag"), F("sat_sign", kind="code")])
INDI_PARAMS.export(globals(), "NP_")
INDI_STATE.export(globals(), "NS_")


# ---------------------------------------------------------------------------------------------
# the kernels
@kernel
def biquad_step(c, s, x):
    """One sample of the second-order filter (direct form I); ``c``: BIQUAD, ``s``: BIQUAD_STATE.  The first
    sample starts the filter in its steady state at x (no start-up transient for a constant input)."""
    if s[4] == 0.0:
        g = (c[0] + c[1] + c[2]) / (1.0 + c[3] + c[4])      # the DC gain
        s[0] = x
        s[1] = x
        s[2] = g * x
        s[3] = g * x
        s[4] = 1.0
    y = c[0] * x + c[1] * s[0] + c[2] * s[1] - c[3] * s[2] - c[4] * s[3]
    s[1] = s[0]
    s[0] = x
    s[3] = s[2]
    s[2] = y
    return y


@kernel.typed(STEP_SIGNATURE)
def indi_step(cp, cs, Pc, inp, q_cmd_radps, st):
    """One INDI step (``INDI.update``): state ``cs`` advanced, the status into ``st`` (controller.STATUS)."""
    dt = cp[NP_DT]
    q = inp[K.IN_OMEGA_BODY_RADPS_Q]
    if cs[NS_HAS_IT_PREV] == 0.0:
        cs[NS_IT_PREV_RAD] = inp[K.IN_TAIL_PITCH_RAD]
        cs[NS_HAS_IT_PREV] = 1.0
    # the measured acceleration and the applied tail angle, through the same filter
    filt = cp[NP_FILT:NP_FILT + N_NP_FILT]
    qdot_f = biquad_step(filt, cs[NS_FQ:NS_FQ + N_NS_FQ], inp[K.IN_OMEGA_DOT_BODY_RADPS2_Q])
    it_f = biquad_step(filt, cs[NS_FI:NS_FI + N_NS_FI], inp[K.IN_TAIL_PITCH_RAD])
    cs[NS_QDOT_F_RADPS2] = qdot_f
    # Adaptive Bias Corrector on the filtered modelling error of the last step's virtual control
    e_m = K.abc_modelling_error(cs[NS_HAS_V_PREV], cp[NP_DESIRED_ERROR], cs[NS_V_PREV_RADPS2],
                                cs[NS_U_AD_PREV_RADPS2], qdot_f)
    en = cp[NP_ABC_ENABLED]
    u_new, lim = K.abc_step(en, cp[NP_ABC_ETA], cp[NP_ABC_STEP_GAIN], cp[NP_ABC_DEAD_ZONE_RADPS2],
                            cp[NP_ABC_SIGMA_PER_S], cp[NP_ABC_LIMIT_RADPS2], cp[NP_ABC_ANTI_WINDUP],
                            cs[NS_ABC_U_AD_RADPS2], e_m, cs[NS_SAT_SIGN])
    cs[NS_ABC_U_AD_RADPS2] = u_new
    cs[NS_ABC_LIMITED] = lim
    u_ad = u_new if en != 0.0 else 0.0
    # reference model, the gain on the rate error, the virtual control
    q_m = cs[NS_REF_Q_M_RADPS]
    qdot_m, q_next = K.reference_step(cp[NP_REF_OMEGA_RADPS], cp[NP_REF_A], q_m, q_cmd_radps)
    cs[NS_REF_Q_M_RADPS] = q_next
    e = q_m - q
    u_fb = cp[NP_GAIN_PER_S] * e
    v = qdot_m + u_fb + u_ad
    # the control effectiveness G = (dM/di_t) / I_yy of the nominal model at the measured state
    ip = cp[NP_INV:NP_INV + N_NP_INV]
    Iyy, _m_other = K.rigid_inertia_terms(ip, inp[K.IN_FLAP_ANGLE_RAD], inp[K.IN_FLAP_RATE_RADPS],
                                          inp[K.IN_OMEGA_BODY_RADPS_P], q, inp[K.IN_OMEGA_BODY_RADPS_R])
    _M0, dM = _sk.tail_pitch_moment(Pc, inp[K.IN_AIRSPEED_FTS], inp[K.IN_ALPHA_RAD], inp[K.IN_BETA_RAD], 0.0,
                                    1.0, 1.0)
    d_use, guard = K.guarded_effectiveness(ip, dM)
    it_raw = it_f + (v - qdot_f) * Iyy / d_use
    it_cmd, rate_limited, saturated, sat_dir = K.limit_tail(ip, it_raw, cs[NS_IT_PREV_RAD], dt)
    cs[NS_SAT_SIGN] = (sat_dir if dM > 0.0 else -sat_dir) if (sat_dir != 0.0 and dM != 0.0) else 0.0
    # lateral
    roll, integ, sat, err = K.lateral_step(cp[NP_LAT_ENABLED], cp[NP_LAT_KP], cp[NP_LAT_KI_PER_S], cp[NP_LAT_KR_S],
                                           dt, cp[NP_LAT_LIMIT_RAD], cp[NP_LAT_BETA_REF_RAD],
                                           cs[NS_LAT_INTEGRAL_RAD_S], inp[K.IN_BETA_RAD],
                                           inp[K.IN_OMEGA_BODY_RADPS_R])
    cs[NS_LAT_INTEGRAL_RAD_S] = integ
    cs[NS_LAT_SATURATED] = sat
    cs[NS_LAT_ERROR_RAD] = err
    cs[NS_V_PREV_RADPS2] = v
    cs[NS_HAS_V_PREV] = 1.0
    cs[NS_U_AD_PREV_RADPS2] = u_ad
    cs[NS_IT_PREV_RAD] = it_cmd
    st[K.ST_Q_CMD_RADPS] = q_cmd_radps
    st[K.ST_Q_MODEL_RADPS] = q_m
    st[K.ST_QDOT_MODEL_RADPS2] = qdot_m
    st[K.ST_Q_RADPS] = q
    st[K.ST_U_PID_RADPS2] = u_fb
    st[K.ST_U_AD_RADPS2] = u_ad
    st[K.ST_V_RADPS2] = v
    st[K.ST_TRACKING_ERROR_RADPS] = e
    st[K.ST_MODELLING_ERROR_RADPS2] = e_m
    st[K.ST_CONTROL_EFFECTIVENESS_LBF_FT_PER_RAD] = dM
    st[K.ST_TAIL_PITCH_CMD_RAD] = it_cmd
    st[K.ST_TAIL_ROLL_CMD_RAD] = roll
    st[K.ST_SIDESLIP_ERROR_RAD] = err
    st[K.ST_TAIL_PITCH_SATURATED] = saturated
    st[K.ST_TAIL_PITCH_RATE_LIMITED] = rate_limited
    st[K.ST_TAIL_ROLL_SATURATED] = sat
    st[K.ST_INVERSE_GUARD_ACTIVE] = guard
    st[K.ST_ADAPTIVE_BIAS_LIMITED] = lim
    st[K.ST_INTERNAL_TAIL_PITCH_UNLIMITED_RAD] = it_raw
    st[K.ST_INTERNAL_TAIL_MOMENT_REQUIRED_LBF_FT] = Iyy * (v - qdot_f)
    st[K.ST_INTERNAL_PITCH_INERTIA_SLUG_FT2] = Iyy
    st[K.ST_INTERNAL_SATURATION_DIRECTION] = sat_dir


def kernels(backend: "str | None" = None):
    """This module's kernels of a backend: compiled, or the plain twin calling plain kernels."""
    if resolve_backend(backend) == "numba":
        return sys.modules[__name__]
    return kernel.plain_module({"K": K.kernels("python"), "_sk": _physics_kernels("python")})


# ---------------------------------------------------------------------------------------------
# the controller
class INDI(Controller):
    """Pitch-rate INDI with the MRAC's reference model and lateral PI (module docstring)."""

    Config = INDIConfig
    config_file = "control_{name}.yaml"
    step_kernel = indi_step
    supports_adaptation = True

    def __init__(self, config: INDIConfig, aircraft, dt_s: float, *, backend: "str | None" = None):
        super().__init__(config, aircraft, dt_s, backend=backend)
        c = config
        dt = self.dt_s
        self.ref = ReferenceModel(c.reference_model.omega_m_radps, dt, backend=backend)
        a = c.adaptive_bias
        self.abc = AdaptiveBiasCorrector(a.learning_rate, dt, a.enabled, dead_zone_radps2=a.dead_zone_radps2,
                                         sigma_per_s=a.sigma_per_s, limit_radps2=a.projection_limit_radps2,
                                         anti_windup=a.anti_windup, update=a.update, backend=backend)
        lat = c.lateral
        self.lateral = LateralPI(lat.kp, lat.ki_per_s, dt, aircraft.tail.roll_limit_rad, enabled=lat.enabled,
                                 kr_s=lat.yaw_rate_gain_s, backend=backend)
        inv = resolved_inverse_config(aircraft, c.inverse)
        g = c.indi
        coeffs = biquad_coefficients(g.filter, dt, g.cutoff_hz, g.notch_hz, g.notch_q)
        values = {f"ref.{k}": v for k, v in self.ref.params().items()}
        values.update({f"abc.{k}": v for k, v in self.abc.params().items()})
        values.update({f"lat.{k}": v for k, v in self.lateral.params().items()})
        values.update({f"filt.{k}": v for k, v in zip(BIQUAD.names, coeffs)})
        values.update({"dt": dt, "gain_per_s": g.gain_per_s, "desired_error": a.error_signal == "desired"})
        self._cp = INDI_PARAMS.pack(values, complete=False)
        self._cp[NP_INV:NP_INV + N_NP_INV] = inverse_params(aircraft, inv)
        self._cs = INDI_STATE.zeros()
        self.ref.bind_state(self._cs, NS_REF)
        self.abc.bind_state(self._cs, NS_ABC)
        self.lateral.bind_state(self._cs, NS_LAT)
        self._Pc = _sk.pack_params(aircraft)
        self._K = kernels(backend)
        self._in = np.empty(K.N_IN)
        self._st = np.empty(K.N_ST)

    @property
    def adaptation(self) -> bool:
        return self.abc.enabled

    @classmethod
    def configure(cls, config, *, adaptation: "bool | None" = None, feedback: "bool | None" = None):
        if feedback is False:
            return super().configure(config, feedback=False)
        if adaptation is not None:
            config = replace(config, adaptive_bias=replace(config.adaptive_bias, enabled=bool(adaptation)))
        return config

    @classmethod
    def step_function(cls, backend: str):
        return kernels(backend).indi_step

    def reset(self) -> None:
        self._cs[:] = 0.0

    def kernel_arrays(self) -> tuple:
        return self._cp.copy(), self._cs.copy(), self._Pc.copy()

    @property
    def qdot_filtered_radps2(self) -> float:
        return float(self._cs[NS_QDOT_F_RADPS2])

    def update(self, inp, q_cmd_radps: float) -> ControllerCommand:
        st = self._st
        self._K.indi_step(self._cp, self._cs, self._Pc, pack_input(inp, self._in), float(q_cmd_radps), st)
        return command_from_status(st, inp.step, inp.t_s, self.mode, self.abc.enabled)
