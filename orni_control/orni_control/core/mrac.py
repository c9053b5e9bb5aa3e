"""MRAC facade: reference model + PI/PD + Adaptive Bias Corrector + dynamic inverse + lateral PI.

    from orni_control.core.mrac import MRAC, load_controller_config, ControllerInput
    ctrl = MRAC(load_controller_config("pi"), aircraft, dt_s=0.005)
    cmd = ctrl.update(inp, q_cmd_radps)    # ControllerCommand: tail_pitch_rad, tail_roll_rad, status

Thesis units, body FRD (nose-up q positive), thesis Chapter 5:

    q_m, dq_m/dt = reference_model(q_cmd)               (rad/s, rad/s^2)
    e   = q_m - q                                        (rad/s)
    u_pid = PI(e) or PD(e)                                (rad/s^2)
    e_m = (dq_m/dt + u_pid)[k-1] - dq/dt_measured[k]     (rad/s^2; default error_signal "desired")
       or  v[k-1] - dq/dt_measured[k]                      (error_signal "pseudo_control")
    u_ad += dt * eta * e_m                                 (ABC, continuous integral)
    v   = dq_m/dt + u_pid + u_ad                           (pseudo-control, rad/s^2)
    i_t = inverse(v, state, live wing moments)             (rad, nominal tail model)
    tail_roll = lateral PI(beta)                           (rad)

Modelling error (``adaptive_bias.error_signal``).  Eq 83 defines e_m as the difference
between the commanded and the achieved pitch acceleration; section 5.7.1 says the error
the ABC adapts on compares "the signal from the PI controller" with the aircraft's
response.  Two readings:

* ``desired`` (default): e_m = (dq_m/dt + u_pid) - dq/dt, the acceleration asked for
  BEFORE the adaptive correction minus the one achieved.  If the inverse delivers
  dq/dt = v - d (a constant inversion error d), e_m = d - u_ad and u_ad -> d: the ABC is a
  bias estimator that removes the error (time constant 1/eta = 50 s at eta = 0.02).
* ``pseudo_control``: e_m = v - dq/dt with v including u_ad.  Then e_m = d whatever u_ad
  is, so u_ad ramps at eta d without bound (the PI has to fight it); kept for comparison.

The pseudo-control in force over the last step is v[k-1]; the plant's published pitch
acceleration at sample k is the response to it.

``feedback: false`` (scenario ``controller.feedback``) drops u_pid: the thesis's
"open loop" (inverse only, section 12.3).

The input is a :class:`ControllerInput` built by :func:`controller_input_from_model`
from whatever ``orni_sim.ros.frames.ros_to_model()`` reconstructs from a State message, so
the batch runner and the SIL mrac node feed the controller identical numbers.

One source: the step is the kernel ``_kernels.mrac_step`` (compiled by numba, or the same code as
plain Python), on the parameter vector :func:`pack_controller` builds -- the ONE place that reads the
fields of a :class:`ControllerConfig` -- and a state vector the parts' attributes are views of.  The
lane engine (``orni.lanes``) runs the same kernel for every lane.
"""
from __future__ import annotations

from dataclasses import dataclass, fields, replace
from pathlib import Path
from typing import Any

import numpy as np

from orni_sim.base.configio import deep_merge, load_yaml
from orni_sim.base.errors import ConfigError
from orni_sim.base.resources import config_file
from orni_sim.base.schema import as_mapping, load, param, section

from orni_control.core import _kernels as K
from orni_control.core.adaptive_bias import ABCConfig, AdaptiveBiasCorrector
from orni_control.core.dynamic_inverse import DynamicInverse, InverseConfig
from orni_control.core.lateral import LateralConfig, LateralPI
from orni_control.core.pid import PDConfig, PDController, PIConfig, PIController
from orni_control.core.reference_model import ReferenceModel, ReferenceModelConfig

MODES = ("pi", "pd")


# ---------------------------------------------------------------------------------------------
# configuration
@dataclass(frozen=True, kw_only=True)
class ControllerConfig:
    """config/control_<mode>.yaml, resolved (thesis units).  One field per file key, each with its
    unit and range (``orni_sim.base.schema``); ``describe(ControllerConfig)`` lists them."""
    mode: str = param(choices=MODES, doc="pi (Table 15) | pd (Table 16)")
    reference_model: ReferenceModelConfig = section(ReferenceModelConfig, doc="sec 5.2")
    pi: PIConfig = section(PIConfig, required=False, doc="sec 5.3, Table 15 (required when mode is pi)")
    pd: PDConfig = section(PDConfig, required=False, doc="sec 5.6, Table 16 (required when mode is pd)")
    adaptive_bias: ABCConfig = section(ABCConfig, doc="sec 5.5")
    feedback: bool = param(True, doc="false = inverse only, no PI/PD (the thesis's open loop, sec 12.3)")
    inverse: InverseConfig = section(InverseConfig, doc="sec 5.4")
    lateral: LateralConfig = section(LateralConfig, doc="sec 5.7.3")
    notes: str = param("", doc="free text")
    source: str = ""               # where it came from (not a file key)

    @property
    def omega_m_radps(self) -> float:
        return self.reference_model.omega_m_radps

    @property
    def adaptation(self) -> bool:
        return self.adaptive_bias.enabled

    @property
    def kp(self) -> float:
        return self.pi.kp_per_s if self.mode == "pi" else self.pd.kp_per_s

    def as_dict(self) -> dict:
        return as_mapping(self)


def controller_config_path(mode_or_path: "str | Path") -> Path:
    s = str(mode_or_path)
    if s in MODES:
        return config_file(f"control_{s}.yaml")
    p = Path(s)
    if not p.suffix and "/" not in s:
        p = config_file(s if s.endswith(".yaml") else f"{s}.yaml")
    elif "/" not in s and not p.is_file():
        p = config_file(s)
    if not p.is_file():
        raise ConfigError(f"controller config {s}: file not found")
    return p


def load_controller_mapping(mode_or_path: "str | Path" = "pi") -> tuple[dict, str]:
    """(raw mapping, source path) of config/control_<mode>.yaml (or a path), its sections checked."""
    path = controller_config_path(mode_or_path)
    raw = load_yaml(path)
    src = str(path)
    mode_key = raw.get("mode") if raw.get("mode") in MODES else None
    for sec in ("reference_model", *((mode_key,) if mode_key else ()), "adaptive_bias", "inverse", "lateral"):
        if not isinstance(raw.get(sec), dict):
            what = "missing required section" if sec not in raw else f"must be a mapping, got {raw[sec]!r}"
            raise ConfigError(f"{src}: '{sec}': {what} (truncated file?)")
    return raw, src


def load_controller_config(mode_or_path: "str | Path" = "pi", overrides: "dict | None" = None,
                           *, adaptation: "bool | None" = None, feedback: "bool | None" = None) -> ControllerConfig:
    """Load config/control_<mode>.yaml (or a path), deep-merge ``overrides``, validate.

    ``adaptation`` / ``feedback`` (when not None) override the file's values (the scenario
    decides them).  ConfigError (one line, naming the key) on any bad value.
    """
    raw, src = load_controller_mapping(mode_or_path)
    if overrides:
        raw = deep_merge(raw, overrides)
        src = f"{src} (+ scenario overrides)"
    return config_from_mapping(raw, src, adaptation=adaptation, feedback=feedback)


def config_from_mapping(raw: dict, source: str = "controller config", *,
                        adaptation: "bool | None" = None, feedback: "bool | None" = None) -> ControllerConfig:
    """The one loader (``orni_sim.base.schema.load``); the mode's own gain section must be named."""
    cfg = load(ControllerConfig, raw, source)
    if not isinstance(raw.get(cfg.mode), dict):
        raise ConfigError(f"{source}: '{cfg.mode}': missing required section for mode {cfg.mode}")
    if adaptation is not None:
        cfg = replace(cfg, adaptive_bias=replace(cfg.adaptive_bias, enabled=bool(adaptation)))
    if feedback is not None:
        cfg = replace(cfg, feedback=bool(feedback))
    return replace(cfg, source=source)


# ---------------------------------------------------------------------------------------------
# input / output
def _vec3(x) -> tuple:
    return (float(x[0]), float(x[1]), float(x[2]))


@dataclass(frozen=True)
class ControllerInput:
    """What the controller reads each step.  Thesis units, body FRD, nose-up q > 0."""
    step: int
    t_s: float
    vel_body_fts: tuple            # (u, v, w) ft/s
    omega_body_radps: tuple        # (p, q, r) rad/s
    omega_dot_body_radps2: tuple   # (pdot, qdot, rdot) rad/s^2 (measured / published by the plant)
    euler_rad: tuple               # (phi, theta, psi) rad
    airspeed_fts: float
    alpha_rad: float
    beta_rad: float
    flap_angle_rad: float
    flap_rate_radps: float
    flap_phase_rad: float
    flap_freq_hz: float
    moment_port_lbf_ft: tuple      # port wing moment about the body cg, FRD (lbf ft)
    moment_stbd_lbf_ft: tuple      # starboard wing moment about the body cg, FRD (lbf ft)
    moment_tail_lbf_ft: tuple      # tail moment about the body cg, FRD (lbf ft)
    tail_pitch_rad: float          # applied i_t during the last step (rad)
    tail_roll_rad: float           # applied tail roll during the last step (rad)


_VEC_FIELDS = {"vel_body_fts", "omega_body_radps", "omega_dot_body_radps2", "euler_rad",
               "moment_port_lbf_ft", "moment_stbd_lbf_ft", "moment_tail_lbf_ft"}


_INPUT_FIELDS = tuple(f.name for f in fields(ControllerInput))


def controller_input_from_model(obj: Any) -> ControllerInput:
    """Build a ControllerInput from a PlantOutput-like object or mapping (thesis units, FRD).

    Used on the result of ``orni_sim.ros.frames.ros_to_model()`` by both the batch runner and the
    SIL mrac node.  Missing fields raise ConfigError naming the field.
    """
    if isinstance(obj, dict):
        get = obj.get
    else:
        def get(k, d=None):
            return getattr(obj, k, d)
    vals = []
    for name in _INPUT_FIELDS:
        val = get(name, None)
        if val is None:
            raise ConfigError(f"controller input: missing field '{name}'")
        if name in _VEC_FIELDS:
            vals.append((float(val[0]), float(val[1]), float(val[2])))
        elif name == "step":
            vals.append(int(val))
        else:
            vals.append(float(val))
    return ControllerInput(*vals)


@dataclass(frozen=True)
class ControllerStatus:
    """Every orni_msgs/ControllerStatus field, thesis units (FRD: nose-up +); the node converts."""
    step: int
    t_s: float
    mode: str
    adaptation_enabled: bool
    q_cmd_radps: float
    q_model_radps: float
    qdot_model_radps2: float
    q_radps: float
    u_pid_radps2: float
    u_ad_radps2: float
    v_radps2: float
    tracking_error_radps: float
    modelling_error_radps2: float
    control_effectiveness_lbf_ft_per_rad: float
    tail_pitch_cmd_rad: float
    tail_roll_cmd_rad: float
    sideslip_error_rad: float
    tail_pitch_saturated: bool
    tail_pitch_rate_limited: bool
    tail_roll_saturated: bool
    inverse_guard_active: bool
    adaptive_bias_limited: bool


@dataclass(frozen=True)
class ControllerCommand:
    tail_pitch_rad: float
    tail_roll_rad: float
    status: ControllerStatus


# ---------------------------------------------------------------------------------------------
@dataclass
class ControllerParts:
    """The MRAC's parts built from a config, and its parameter vector (``_kernels.CP_*``)."""
    mode: str
    ref: ReferenceModel
    pid: "PIController | PDController"
    abc: AdaptiveBiasCorrector
    inverse: DynamicInverse
    lateral: LateralPI
    cp: np.ndarray


def pack_controller(config: ControllerConfig, aircraft, dt_s: float, backend: "str | None" = None) -> ControllerParts:
    """THE one place that reads the fields of a ControllerConfig: builds the parts (reference model,
    PI or PD, ABC, dynamic inverse, lateral PI) and packs their parameters into ``cp`` (``CP_*``)."""
    c = config
    dt = float(dt_s)
    ref = ReferenceModel(c.reference_model.omega_m_radps, dt, backend=backend)
    if c.mode == "pi":
        pid = PIController(c.pi.kp_per_s, c.pi.ki_per_s2, dt, backend=backend)
    else:
        pid = PDController(c.pd.kp_per_s, c.pd.kd, dt, c.pd.derivative_source, c.pd.derivative_cutoff_hz,
                           backend=backend)
    a = c.adaptive_bias
    abc = AdaptiveBiasCorrector(a.learning_rate, dt, a.enabled, dead_zone_radps2=a.dead_zone_radps2,
                                sigma_per_s=a.sigma_per_s, limit_radps2=a.projection_limit_radps2,
                                anti_windup=a.anti_windup, update=a.update, backend=backend)
    inverse = DynamicInverse(aircraft, c.inverse, dt, backend=backend)
    lat = c.lateral
    lateral = LateralPI(lat.kp, lat.ki_per_s, dt, aircraft.tail.roll_limit_rad, enabled=lat.enabled,
                        kr_s=lat.yaw_rate_gain_s, backend=backend)
    f = lambda b: 1.0 if b else 0.0  # noqa: E731
    cp = np.zeros(K.N_CP)
    cp[K.CP_DT] = dt
    cp[K.CP_MODE_PD] = f(c.mode == "pd")
    cp[K.CP_FEEDBACK] = f(c.feedback)
    cp[K.CP_DESIRED_ERROR] = f(a.error_signal == "desired")
    cp[K.CP_REF_OMEGA], cp[K.CP_REF_A] = ref.omega_radps, ref.a
    if c.mode == "pi":
        cp[K.CP_PI_KP], cp[K.CP_PI_KI], cp[K.CP_PI_ANTI_WINDUP] = pid.kp, pid.ki, f(c.pi.anti_windup)
    else:
        cp[K.CP_PD_KP], cp[K.CP_PD_KD], cp[K.CP_PD_SOURCE], cp[K.CP_PD_B] = pid.kp, pid.kd, pid.source_code, pid.b
    cp[K.CP_ABC_ENABLED] = f(abc.enabled)
    cp[K.CP_ABC_ETA], cp[K.CP_ABC_STEP_GAIN] = abc.eta, abc.step_gain
    cp[K.CP_ABC_DEAD_ZONE], cp[K.CP_ABC_SIGMA], cp[K.CP_ABC_LIMIT] = abc.dead_zone, abc.sigma, abc.limit
    cp[K.CP_ABC_ANTI_WINDUP] = f(abc.anti_windup)
    cp[K.CP_LAT_ENABLED] = f(lateral.enabled)
    cp[K.CP_LAT_KP], cp[K.CP_LAT_KI], cp[K.CP_LAT_KR] = lateral.kp, lateral.ki, lateral.kr
    cp[K.CP_LAT_LIMIT], cp[K.CP_LAT_BETA_REF] = lateral.limit, lateral.beta_ref_rad
    cp[K.CP_INV:K.CP_INV + K.N_IP] = inverse._ip
    return ControllerParts(c.mode, ref, pid, abc, inverse, lateral, cp)


class MRAC:
    """The pitch-rate MRAC with lateral sideslip hold.  Deterministic: same inputs -> same outputs.

    ``update`` is one call of the kernel ``_kernels.mrac_step``; the parts (``ref``, ``pid``, ``abc``,
    ``inverse``, ``lateral``) show its state (their state attributes are views of the MRAC's state
    vector).  Their gains are fixed at construction (they are packed once).  ``backend``: numba |
    python (``orni_sim.model.backend``; default ``$ORNI_BACKEND`` or numba).
    """

    def __init__(self, config: ControllerConfig, aircraft, dt_s: float, *, backend: "str | None" = None):
        self.config = config
        self.aircraft = aircraft
        self.dt_s = float(dt_s)
        parts = pack_controller(config, aircraft, self.dt_s, backend)
        self.mode = parts.mode
        self.ref, self.pid, self.abc, self.inverse, self.lateral = (parts.ref, parts.pid, parts.abc, parts.inverse,
                                                                    parts.lateral)
        self._cp = parts.cp
        self._cs = np.zeros(K.N_CS)
        self.ref.bind_state(self._cs, K.CS_REF_QM)
        self.pid.bind_state(self._cs, K.CS_PI if self.mode == "pi" else K.CS_PD)
        self.abc.bind_state(self._cs, K.CS_ABC)
        self.inverse.bind_state(self._cs, K.CS_INV)
        self.lateral.bind_state(self._cs, K.CS_LAT)
        self._Pc = self.inverse._Pc
        self._K = K.kernels_for(backend)
        self._in = np.empty(K.N_IN)
        self._st = np.empty(K.N_ST)
        self.reset()

    def reset(self) -> None:
        self.ref.reset()
        self.pid.reset()
        self.abc.reset()
        self.lateral.reset()
        self.inverse.reset()
        cs = self._cs
        cs[K.CS_V_PREV] = cs[K.CS_HAS_V_PREV] = cs[K.CS_UAD_PREV] = 0.0
        cs[K.CS_IT_PREV] = cs[K.CS_HAS_IT_PREV] = cs[K.CS_SAT_SIGN] = 0.0

    def kernel_arrays(self) -> tuple:
        """Copies of (cp, cs, Pc): the parameters, the current state and the nominal flight-model vector,
        as ``_kernels.mrac_step`` takes them (the lane engine packs a lane from these)."""
        return self._cp.copy(), self._cs.copy(), self._Pc.copy()

    @property
    def v_prev(self) -> "float | None":
        return float(self._cs[K.CS_V_PREV]) if self._cs[K.CS_HAS_V_PREV] != 0.0 else None

    @property
    def u_ad_prev(self) -> float:
        return float(self._cs[K.CS_UAD_PREV])

    @property
    def it_prev(self) -> "float | None":
        return float(self._cs[K.CS_IT_PREV]) if self._cs[K.CS_HAS_IT_PREV] != 0.0 else None

    @property
    def sat_sign_uad(self) -> int:
        return int(self._cs[K.CS_SAT_SIGN])

    def update(self, inp: ControllerInput, q_cmd_radps: float) -> ControllerCommand:
        st = self._st
        self._K.mrac_step(self._cp, self._cs, self._Pc, K.pack_input(inp, self._in), float(q_cmd_radps), st)
        return command_from_status(st.tolist(), inp.step, inp.t_s, self.mode, self.abc.enabled)


def command_from_status(v: list, step: int, t_s: float, mode: str, adaptation_enabled: bool) -> ControllerCommand:
    """The ControllerCommand of a ``_kernels.mrac_step`` status (``v``: the ST_* values as a list)."""
    status = ControllerStatus(
        step=step, t_s=t_s, mode=mode, adaptation_enabled=adaptation_enabled,
        q_cmd_radps=v[K.ST_Q_CMD], q_model_radps=v[K.ST_Q_M], qdot_model_radps2=v[K.ST_QDOT_M], q_radps=v[K.ST_Q],
        u_pid_radps2=v[K.ST_U_PID], u_ad_radps2=v[K.ST_U_AD], v_radps2=v[K.ST_V], tracking_error_radps=v[K.ST_E],
        modelling_error_radps2=v[K.ST_E_M], control_effectiveness_lbf_ft_per_rad=v[K.ST_EFFECTIVENESS],
        tail_pitch_cmd_rad=v[K.ST_IT_CMD], tail_roll_cmd_rad=v[K.ST_ROLL_CMD],
        sideslip_error_rad=v[K.ST_SIDESLIP_ERROR],
        tail_pitch_saturated=v[K.ST_SATURATED] != 0.0, tail_pitch_rate_limited=v[K.ST_RATE_LIMITED] != 0.0,
        tail_roll_saturated=v[K.ST_ROLL_SATURATED] != 0.0, inverse_guard_active=v[K.ST_GUARD] != 0.0,
        adaptive_bias_limited=v[K.ST_ABC_LIMITED] != 0.0)
    return ControllerCommand(v[K.ST_IT_CMD], v[K.ST_ROLL_CMD], status)
