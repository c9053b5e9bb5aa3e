"""What every controller is: its input, its status, its command, and the class a controller derives from.

A controller is ONE class (one file; ``docs/controllers.md``):

    class RateP(Controller):
        Config = RatePConfig                  # a frozen dataclass of orni_sim.base.schema fields (typed, units)
        def __init__(self, config, aircraft, dt_s, *, backend=None): ...
        def reset(self): ...
        def update(self, inp: ControllerInput, q_cmd_radps: float) -> ControllerCommand: ...

and optionally a compiled step for the lanes (``step_kernel``: a numba function of :data:`STEP_SIGNATURE`
on the flat arrays ``cp`` (parameters), ``cs`` (state), ``Pc`` (the nominal flight-model vector), ``inp``
(:data:`INPUT`), ``st`` (:data:`STATUS`); :meth:`Controller.kernel_arrays` gives the first three).
The registry (``orni_control.core.registry``) finds a controller by name (``pi``, ``pd``, ``indi``) or
as ``package.module:Class``; every engine -- ``orni sim``, ``orni campaign``, ``orni sweep``, the lanes,
the mrac node -- builds it through ``ControllerSpec`` and runs it through this interface.

Units: thesis units (ft, slug, lbf, s, rad), body FRD, nose-up q > 0.  The node converts to the ROS
message (SI, FLU) with ``orni_sim.ros.frames`` (``STATUS_SCHEMA`` is checked against :data:`STATUS`).

The flat layouts are declared once here (``orni_sim.base.layout``): :data:`INPUT` (the fields of
:class:`ControllerInput`) and :data:`STATUS` (its public block is :class:`ControllerStatus`'s numbers; its
``internal`` block carries the inverse's working values a kernel reports to its own class).
"""
from __future__ import annotations

from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np

from orni_sim.base.configio import load_yaml
from orni_sim.base.errors import ConfigError
from orni_sim.base.layout import Block, F, Layout
from orni_sim.base.resources import config_file
from orni_sim.base.schema import load

# ---------------------------------------------------------------------------------------------
# the controller input
def _vec(name: str, comps: str, unit: str, doc: str) -> Block:
    return Block(name, Layout(name, [F(c, unit=unit) for c in comps.split()]), doc=doc)


INPUT = Layout("controller input", [
    F("step", kind="int", doc="step index k of the State answered"),
    F("t_s", unit="s", doc="sim time of the State"),
    _vec("vel_body_fts", "u v w", "ft/s", "body FRD velocity"),
    _vec("omega_body_radps", "p q r", "rad/s", "body FRD angular rate"),
    _vec("omega_dot_body_radps2", "p q r", "rad/s^2", "body angular acceleration, measured / published by the plant"),
    _vec("euler_rad", "phi theta psi", "rad", "ZYX of body FRD w.r.t. NED"),
    F("airspeed_fts", unit="ft/s"),
    F("alpha_rad", unit="rad"),
    F("beta_rad", unit="rad"),
    F("flap_angle_rad", unit="rad"),
    F("flap_rate_radps", unit="rad/s"),
    F("flap_phase_rad", unit="rad"),
    F("flap_freq_hz", unit="Hz"),
    _vec("moment_port_lbf_ft", "x y z", "lbf ft", "port wing moment about the body cg, FRD"),
    _vec("moment_stbd_lbf_ft", "x y z", "lbf ft", "starboard wing moment about the body cg, FRD"),
    _vec("moment_tail_lbf_ft", "x y z", "lbf ft", "tail moment about the body cg, FRD"),
    F("tail_pitch_rad", unit="rad", doc="applied i_t during the last step"),
    F("tail_roll_rad", unit="rad", doc="applied tail roll during the last step"),
])


@dataclass(frozen=True)
class ControllerInput:
    """What the controller reads each step (the fields of :data:`INPUT`).  Thesis units, body FRD."""
    step: int
    t_s: float
    vel_body_fts: tuple
    omega_body_radps: tuple
    omega_dot_body_radps2: tuple
    euler_rad: tuple
    airspeed_fts: float
    alpha_rad: float
    beta_rad: float
    flap_angle_rad: float
    flap_rate_radps: float
    flap_phase_rad: float
    flap_freq_hz: float
    moment_port_lbf_ft: tuple
    moment_stbd_lbf_ft: tuple
    moment_tail_lbf_ft: tuple
    tail_pitch_rad: float
    tail_roll_rad: float


#: (field, offset, size, kind) of each ControllerInput field: a vector is a block of 3
_INPUT_SLOTS = [(f.name, INPUT.offset(f.name), f.size, getattr(f, "kind", "vector")) for f in INPUT.fields]
assert tuple(f.name for f in fields(ControllerInput)) == INPUT.names, "ControllerInput must follow INPUT"


def controller_input_from_model(obj: Any) -> ControllerInput:
    """Build a ControllerInput from a PlantOutput-like object or mapping (thesis units, FRD).

    Used on the result of ``orni_sim.ros.frames.ros_to_model()`` by both the batch runner and the SIL
    mrac node.  Missing fields raise ConfigError naming the field."""
    get = obj.get if isinstance(obj, dict) else (lambda k, d=None: getattr(obj, k, d))
    vals = []
    for name, _off, size, kind in _INPUT_SLOTS:
        val = get(name, None)
        if val is None:
            raise ConfigError(f"controller input: missing field '{name}'")
        if size > 1:
            vals.append(tuple(float(val[i]) for i in range(size)))
        else:
            vals.append(int(val) if kind == "int" else float(val))
    return ControllerInput(*vals)


def pack_input(inp: ControllerInput, out: "np.ndarray | None" = None) -> np.ndarray:
    """A ControllerInput as the :data:`INPUT` array."""
    a = np.empty(INPUT.size) if out is None else out
    for name, off, size, _kind in _INPUT_SLOTS:
        v = getattr(inp, name)
        if size == 1:
            a[off] = v
        else:
            a[off:off + size] = v
    return a


def input_from_array(a) -> ControllerInput:
    """The :data:`INPUT` array back as a ControllerInput (the Python lanes hand it to ``update``)."""
    v = a.tolist() if isinstance(a, np.ndarray) else list(a)
    return ControllerInput(*[(int(v[off]) if kind == "int" else v[off]) if size == 1 else tuple(v[off:off + size])
                             for _name, off, size, kind in _INPUT_SLOTS])


# ---------------------------------------------------------------------------------------------
# the status of a step
_PUBLIC = Layout("controller status", [
    F("q_cmd_radps", unit="rad/s", doc="pilot command q_cmd"),
    F("q_model_radps", unit="rad/s", doc="reference-model output q_m"),
    F("qdot_model_radps2", unit="rad/s^2", doc="reference-model derivative dq_m/dt, fed forward"),
    F("q_radps", unit="rad/s", doc="measured body pitch rate q"),
    F("u_pid_radps2", unit="rad/s^2", doc="the feedback law's output (PI, PD, the INDI gain term)"),
    F("u_ad_radps2", unit="rad/s^2", doc="Adaptive Bias Corrector output u_ad"),
    F("v_radps2", unit="rad/s^2", doc="pseudo-control / virtual control v, commanded pitch acceleration"),
    F("tracking_error_radps", unit="rad/s", doc="e = q_m - q"),
    F("modelling_error_radps2", unit="rad/s^2", doc="e_m, the ABC's error (INDI: v - filtered dq/dt)"),
    F("control_effectiveness_lbf_ft_per_rad", unit="lbf ft/rad", doc="dM/di_t of the nominal tail model"),
    F("tail_pitch_cmd_rad", unit="rad", doc="commanded tail setting angle i_t"),
    F("tail_roll_cmd_rad", unit="rad", doc="commanded tail roll angle"),
    F("sideslip_error_rad", unit="rad", doc="lateral loop error, beta_ref - beta"),
    F("tail_pitch_saturated", kind="flag", doc="i_t hit its angle limit"),
    F("tail_pitch_rate_limited", kind="flag", doc="i_t hit its rate limit"),
    F("tail_roll_saturated", kind="flag", doc="tail roll hit its angle limit"),
    F("inverse_guard_active", kind="flag", doc="|dM/di_t| below its floor: the guarded value was used"),
    F("adaptive_bias_limited", kind="flag", doc="projection or anti-windup held u_ad"),
])
_INTERNAL = Layout("inverse internals", [
    F("tail_pitch_unlimited_rad", unit="rad", doc="i_t before the rate and angle limits"),
    F("tail_moment_required_lbf_ft", unit="lbf ft", doc="the tail moment v needs"),
    F("pitch_inertia_slug_ft2", unit="slug ft^2", doc="I_yy of the nominal body + wings"),
    F("saturation_direction", kind="code", doc="+1 / -1: a limit held i_t below / above the demand, 0: none"),
])
STATUS = Layout("st", [*_PUBLIC.fields, Block("internal", _INTERNAL)])
#: the public status fields, in order (ControllerStatus's numbers and flags)
STATUS_FIELDS = _PUBLIC.names
_STATUS_SLOTS = [(s.path, s.offset, s.kind) for s in _PUBLIC.slots()]


@dataclass(frozen=True)
class ControllerStatus:
    """Every orni_msgs/ControllerStatus field, thesis units (FRD: nose-up +); the node converts.
    The numbers and flags are :data:`STATUS`'s public block, in its order."""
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


assert tuple(f.name for f in fields(ControllerStatus))[4:] == STATUS_FIELDS, "ControllerStatus must follow STATUS"


@dataclass(frozen=True)
class ControllerCommand:
    tail_pitch_rad: float
    tail_roll_rad: float
    status: ControllerStatus


def command_from_status(st, step: int, t_s: float, mode: str, adaptation_enabled: bool) -> ControllerCommand:
    """The ControllerCommand of a step's :data:`STATUS` array (or its values as a list), by name."""
    v = st.tolist() if isinstance(st, np.ndarray) else st
    vals = [v[off] != 0.0 if kind == "flag" else v[off] for _name, off, kind in _STATUS_SLOTS]
    status = ControllerStatus(step, t_s, mode, adaptation_enabled, *vals)
    return ControllerCommand(status.tail_pitch_cmd_rad, status.tail_roll_cmd_rad, status)


def status_array(status: ControllerStatus, out: "np.ndarray | None" = None) -> np.ndarray:
    """A ControllerStatus as the :data:`STATUS` array (the internal block zero): the Python lanes record it."""
    a = np.zeros(STATUS.size) if out is None else out
    for name, off, kind in _STATUS_SLOTS:
        x = getattr(status, name)
        a[off] = (1.0 if x else 0.0) if kind == "flag" else x
    return a


# ---------------------------------------------------------------------------------------------
# the controller interface
class Controller:
    """Base class of a controller (see the module docstring and docs/controllers.md).

    Class attributes a controller sets:

    * ``Config`` -- its configuration dataclass (``orni_sim.base.schema`` fields: type, unit, range, doc);
      the scenario's ``controller.overrides`` and the run's ``-p`` overrides merge into it.  It must have
      a ``mode`` field (the name the controller was asked for).
    * ``config_file`` -- for a shipped controller, the embedded ``config/<file>`` with its every key, as
      a format string of the name (``"control_{name}.yaml"``); None: the ``Config`` defaults.
    * ``step_kernel`` -- the compiled step of :data:`STEP_SIGNATURE` (``kernel_arrays`` required), or None:
      the lanes then run it as a Python lane (the same loop, the controller's ``update`` per step).
    * ``supports_adaptation`` -- whether ``controller.adaptation: true`` means something (an ABC).

    Instances: ``mode`` (the name), ``config``, ``adaptation`` (bool), ``update``, ``reset``.
    """

    Config: type = None
    config_file: "str | None" = None
    step_kernel = None
    supports_adaptation: bool = False
    #: the name it was built as (``ControllerSpec.build`` sets it; a Config may also carry ``mode``)
    name: str = ""

    def __init__(self, config, aircraft, dt_s: float, *, backend: "str | None" = None):
        self.config = config
        self.aircraft = aircraft
        self.dt_s = float(dt_s)
        self.backend = backend

    @property
    def mode(self) -> str:
        """The name the controller was asked for (its config's ``mode``, else the name it was built as)."""
        return getattr(self.config, "mode", "") or self.name

    @property
    def adaptation(self) -> bool:
        return False

    @classmethod
    def base_mapping(cls, name: str, config: "str | None" = None) -> tuple:
        """(mapping, source) the controller's config starts from: the YAML ``config`` (a path, or a file of
        the embedded config/), else its ``config_file``, else an empty mapping (the Config's defaults)."""
        if config:
            p = Path(config)
            if not p.is_file() and "/" not in str(config):
                p = config_file(str(config) if str(config).endswith(".yaml") else f"{config}.yaml")
            if not p.is_file():
                raise ConfigError(f"controller config {config}: file not found")
            return load_yaml(p), str(p)
        if cls.config_file:
            p = config_file(cls.config_file.format(name=name))
            return load_yaml(p), str(p)
        return {}, f"{cls.__name__} defaults"

    @classmethod
    def load_config(cls, mapping: dict, source: str):
        """The validated Config of a mapping (``orni_sim.base.schema.load``: one line naming a bad key).
        A Config without a ``mode`` field does not see the mapping's ``mode`` (the registry name)."""
        if "mode" not in {f.name for f in fields(cls.Config)}:
            mapping = {k: v for k, v in mapping.items() if k != "mode"}
        return load(cls.Config, mapping, source)

    @classmethod
    def configure(cls, config, *, adaptation: "bool | None" = None, feedback: "bool | None" = None):
        """The config with the scenario's ``adaptation`` / ``feedback`` applied (controllers without an
        ABC or a feedback switch refuse ``true`` / ``false`` for them)."""
        if adaptation:
            raise ConfigError(f"controller {cls.__name__}: 'controller.adaptation': true, but this controller has no "
                              "Adaptive Bias Corrector")
        if feedback is False:
            raise ConfigError(f"controller {cls.__name__}: 'controller.feedback': false is not supported by this "
                              "controller")
        return config

    def reset(self) -> None:
        raise NotImplementedError

    def update(self, inp: ControllerInput, q_cmd_radps: float) -> ControllerCommand:
        raise NotImplementedError

    def kernel_arrays(self) -> tuple:
        """(cp, cs, Pc) copies for ``step_kernel`` (compiled controllers only)."""
        raise NotImplementedError(f"controller {self.mode} has no compiled step")

    @classmethod
    def step_function(cls, backend: str):
        """The step the lane loop calls: ``step_kernel`` compiled (``numba``), or its plain-Python code
        (``python``).  A controller whose kernels call other kernels overrides this with its kernel
        module's plain twin (a plain kernel then calls only plain kernels)."""
        k = cls.step_kernel
        return k if backend == "numba" else getattr(k, "py_func", k)

    @classmethod
    def step_function_key(cls):
        """Lanes whose controllers share this key share a call of the compiled loop (one step function)."""
        return cls.step_kernel


def _step_signature():
    try:
        from numba import types
    except ImportError:                      # without numba the lanes run every controller as plain Python
        return None
    a = types.float64[::1]
    return types.void(a, a, a, a, types.float64, a)


#: the compiled step's signature: step(cp, cs, Pc, inp, q_cmd_radps, st) -- None without numba
STEP_SIGNATURE = _step_signature()
