"""MRAC facade: reference model + PI/PD + Adaptive Bias Corrector + dynamic inverse + lateral PI.

    from orni_control.core.mrac import MRAC, load_controller_config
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

The input is a ``controller.ControllerInput`` built by ``controller.controller_input_from_model``
from whatever ``orni_sim.ros.frames.ros_to_model()`` reconstructs from a State message, so
the batch runner and the SIL mrac node feed the controller identical numbers.

One source: the step is the kernel ``kernels.mrac_step`` (compiled by numba, or the same code as
plain Python), on the parameter vector :func:`pack_controller` builds -- the ONE place that reads the
fields of a :class:`ControllerConfig` -- and a state vector the parts' attributes are views of.  The
lane engine (``orni.lanes``) runs the same kernel for every lane.
"""
from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from orni_sim.base.configio import deep_merge, load_yaml
from orni_sim.base.errors import ConfigError
from orni_sim.base.resources import config_file
from orni_sim.base.schema import as_mapping, load, param, section

from orni_control.core import kernels as K
from orni_control.core.adaptive_bias import ABCConfig, AdaptiveBiasCorrector
from orni_control.core.controller import (Controller, ControllerCommand, ControllerInput, command_from_status,
                                          pack_input)
from orni_control.core.dynamic_inverse import DynamicInverse, InverseConfig
from orni_control.core.lateral import LateralConfig, LateralPI
from orni_control.core.pid import PDConfig, PDController, PIConfig, PIController
from orni_control.core.reference_model import ReferenceModel, ReferenceModelConfig

#: the registry names the MRAC answers to (``orni_control.core.registry``): its error-feedback law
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
@dataclass
class ControllerParts:
    """The MRAC's parts built from a config, and its parameter vector (``kernels.CP_*``)."""
    mode: str
    ref: ReferenceModel
    pid: "PIController | PDController"
    abc: AdaptiveBiasCorrector
    inverse: DynamicInverse
    lateral: LateralPI
    cp: np.ndarray


def pack_controller(config: ControllerConfig, aircraft, dt_s: float, backend: "str | None" = None) -> ControllerParts:
    """THE one place that reads the fields of a ControllerConfig: builds the parts (reference model,
    PI or PD, ABC, dynamic inverse, lateral PI) and packs their parameter blocks into ``cp`` by name
    (``kernels.MRAC_PARAMS``)."""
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
    blocks = {"ref": ref.params(), "abc": abc.params(), "lat": lateral.params(),
              "pi": pid.params(c.pi.anti_windup) if c.mode == "pi" else {},
              "pd": pid.params() if c.mode == "pd" else {}}
    values = {f"{b}.{k}": v for b, kv in blocks.items() for k, v in kv.items()}
    values.update({"dt": dt, "law": K.LAW_PD if c.mode == "pd" else K.LAW_PI, "feedback": c.feedback,
                   "desired_error": a.error_signal == "desired"})
    cp = K.MRAC_PARAMS.pack(values, complete=False)      # the law's other block stays zero
    cp[K.CP_INV:K.CP_INV + K.N_IP] = inverse._ip
    return ControllerParts(c.mode, ref, pid, abc, inverse, lateral, cp)


class MRAC(Controller):
    """The pitch-rate MRAC with lateral sideslip hold.  Deterministic: same inputs -> same outputs.

    ``update`` is one call of the kernel ``kernels.mrac_step``; the parts (``ref``, ``pid``, ``abc``,
    ``inverse``, ``lateral``) show its state (their state attributes are views of the MRAC's state
    vector).  Their gains are fixed at construction (they are packed once).  ``backend``: numba |
    python (``orni_sim.model.backend``; default ``$ORNI_BACKEND`` or numba).
    """

    Config = None                      # set below (ControllerConfig)
    config_file = "control_{name}.yaml"
    step_kernel = None                 # set below (kernels.mrac_step)
    supports_adaptation = True

    def __init__(self, config: "ControllerConfig", aircraft, dt_s: float, *, backend: "str | None" = None):
        super().__init__(config, aircraft, dt_s, backend=backend)
        parts = pack_controller(config, aircraft, self.dt_s, backend)
        self.ref, self.pid, self.abc, self.inverse, self.lateral = (parts.ref, parts.pid, parts.abc, parts.inverse,
                                                                    parts.lateral)
        self._cp = parts.cp
        self._cs = np.zeros(K.N_CS)
        self.ref.bind_state(self._cs, K.CS_REF)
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
        cs[K.CS_V_PREV_RADPS2] = cs[K.CS_HAS_V_PREV] = cs[K.CS_U_AD_PREV_RADPS2] = 0.0
        cs[K.CS_IT_PREV_RAD] = cs[K.CS_HAS_IT_PREV] = cs[K.CS_SAT_SIGN] = 0.0

    @property
    def adaptation(self) -> bool:
        return self.abc.enabled

    @classmethod
    def step_function(cls, backend: str):
        return K.kernels(backend).mrac_step

    @classmethod
    def base_mapping(cls, name: str, config: "str | None" = None) -> tuple:
        """config/control_<name>.yaml (or the YAML ``config`` names), its sections checked."""
        return load_controller_mapping(config or name)

    @classmethod
    def load_config(cls, mapping: dict, source: str) -> "ControllerConfig":
        return config_from_mapping(mapping, source)

    @classmethod
    def configure(cls, config, *, adaptation: "bool | None" = None, feedback: "bool | None" = None):
        """The scenario's ``adaptation`` (the ABC) and ``feedback`` (PI/PD on or off) applied to the config."""
        if adaptation is not None:
            config = replace(config, adaptive_bias=replace(config.adaptive_bias, enabled=bool(adaptation)))
        if feedback is not None:
            config = replace(config, feedback=bool(feedback))
        return config

    def kernel_arrays(self) -> tuple:
        """Copies of (cp, cs, Pc): the parameters, the current state and the nominal flight-model vector,
        as ``kernels.mrac_step`` takes them (the lane engine packs a lane from these)."""
        return self._cp.copy(), self._cs.copy(), self._Pc.copy()

    @property
    def v_prev(self) -> "float | None":
        return float(self._cs[K.CS_V_PREV_RADPS2]) if self._cs[K.CS_HAS_V_PREV] != 0.0 else None

    @property
    def u_ad_prev(self) -> float:
        return float(self._cs[K.CS_U_AD_PREV_RADPS2])

    @property
    def it_prev(self) -> "float | None":
        return float(self._cs[K.CS_IT_PREV_RAD]) if self._cs[K.CS_HAS_IT_PREV] != 0.0 else None

    @property
    def sat_sign_uad(self) -> int:
        return int(self._cs[K.CS_SAT_SIGN])

    def update(self, inp: ControllerInput, q_cmd_radps: float) -> ControllerCommand:
        st = self._st
        self._K.mrac_step(self._cp, self._cs, self._Pc, pack_input(inp, self._in), float(q_cmd_radps), st)
        return command_from_status(st, inp.step, inp.t_s, self.mode, self.abc.enabled)


MRAC.Config = ControllerConfig
MRAC.step_kernel = K.mrac_step
