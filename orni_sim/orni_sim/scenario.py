"""Scenario files (config/scenarios/*.yaml): load, validate, resolve.

This is data only (no controller or pilot objects), so that every layer -- the plant node
included -- can read a scenario.  The pilot object is built by
``orni_control.core.pilot.make_pilot(sc.pilot)``; a CSV pilot's file is read when the run is
resolved (``orni_control.core.specs.PilotSpec.from_scenario``, called by ``orni.runspec.resolve_run``).

A scenario fixes everything a closed-loop run needs.  Keys (units in the names)::

    description: "PI, 50 % Cm_alpha modelling error, ABC on"    # free text
    thesis:                        # optional, for the report
      figures: "Figs 44-46"
      claim: "the ABC reduces the tracking error"
    case: cma_0.5                  # optional grouping key for the campaign table
    controller:
      mode: pi                     # pi | pd
      adaptation: true             # Adaptive Bias Corrector on/off
      feedback: true               # false = inverse only (no PI/PD): the thesis's open loop
      config: control_pi.yaml      # optional; default config/control_<mode>.yaml (name or path)
      overrides: {}                # nested mapping deep-merged into the controller config
    failures:                      # list; each entry takes effect at its onset t_s
      - {t_s: 0.0, cm_alpha_scale: 0.5}
      - {t_s: 12.0, tail_effectiveness: 0.5}
    duration_s: 30.0
    initial_condition:
      type: trim                   # trim (periodic trim from the model) | explicit
      # explicit: any of the keys in EXPLICIT_IC_KEYS, added to / replacing the trim state
    rates:
      physics_dt_s: 0.005          # optional; default from config/slowhawk.yaml simulation:
      substeps: 1                  # physics steps per control step
    pilot:
      type: doublet                # doublet | step | ramp | csv | none
      amplitude_radps: 0.1
      start_s: 20.0
      half_duration_s: 1.5

Every key is validated on load (orni_sim.base.configio.Validator): a missing file, an unknown
key, a wrong type or an out-of-range value raises ConfigError with ONE line naming the
key.  ``load_scenario(name_or_path)`` accepts a bare name (looked up as
``config/scenarios/<name>.yaml``) or a path to a YAML file.
"""
from __future__ import annotations

import copy
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from orni_sim.model.kernels import episode as _ek
from orni_sim.base.configio import Validator, deep_merge, load_yaml  # noqa: F401 (deep_merge re-exported)
from orni_sim.base.errors import ConfigError
from orni_sim.base.resources import config_dir, config_file
from orni_sim.base.schema import as_mapping, load_from, param
from orni_sim.model.kinematics import quat_from_euler, quat_to_euler
from orni_sim.model.state import PlantState

PILOT_TYPES = ("doublet", "step", "ramp", "csv", "none")
#: explicit initial-condition keys (thesis units, FRD body / NED world); unspecified ones come from trim
EXPLICIT_IC_KEYS = ("u_fts", "v_fts", "w_fts", "p_radps", "q_radps", "r_radps",
                    "phi_rad", "theta_rad", "psi_rad", "tail_pitch_rad", "flap_phase_rad")


@dataclass(frozen=True, kw_only=True)
class Failure:
    """One ``failures:`` entry: from ``t_s`` on, the plant's Cm_alpha and/or tail effectiveness are
    scaled (None = left as it is)."""
    t_s: float = param(unit="s", min=0.0, doc="onset (sim time)")
    cm_alpha_scale: "float | None" = param(None, unit="-", min=-10.0, max=10.0,
                                           doc="multiplier on the wing+body dCm/dalpha (1 = nominal)")
    tail_effectiveness: "float | None" = param(None, unit="-", min=0.0, max=10.0,
                                               doc="multiplier on the tail's pitch moment (1 = nominal)")


@dataclass(frozen=True, kw_only=True)
class Rates:
    """``rates:`` section; unset = the aircraft file's ``simulation:`` values."""
    physics_dt_s: "float | None" = param(None, unit="s", min=1e-5, max=0.05, doc="RK4 physics step")
    substeps: "int | None" = param(None, min=1, max=1000, doc="physics steps per control step")


@dataclass(frozen=True, kw_only=True)
class DoubletPilot:
    """``pilot: {type: doublet}``: +A for half_duration_s from start_s, then -A, then 0 (rad/s, FRD nose-up +)."""
    amplitude_radps: float = param(0.1, unit="rad/s", min=-5.0, max=5.0, doc="doublet amplitude A")
    start_s: float = param(20.0, unit="s", min=0.0, doc="start of the first half")
    half_duration_s: float = param(1.5, unit="s", min=0.0, exclusive_min=True, doc="length of each half")


@dataclass(frozen=True, kw_only=True)
class StepPilot:
    """``pilot: {type: step}``: q_cmd = A from start_s on."""
    amplitude_radps: float = param(unit="rad/s", min=-5.0, max=5.0, doc="step size A")
    start_s: float = param(unit="s", min=0.0, doc="step time")


@dataclass(frozen=True, kw_only=True)
class RampPilot:
    """``pilot: {type: ramp}``: q_cmd rises at slope_radps2 from start_s to end_s, then holds."""
    slope_radps2: float = param(unit="rad/s^2", min=-5.0, max=5.0, doc="ramp slope")
    start_s: float = param(unit="s", min=0.0, doc="ramp start")
    end_s: float = param(unit="s", min=0.0, doc="ramp end (> start_s)")


@dataclass(frozen=True, kw_only=True)
class CsvPilot:
    """``pilot: {type: csv}``: q_cmd(t) from a two-column CSV file (t_s, q_cmd_radps)."""
    file: str = param(doc="path, relative to the scenario file")
    interpolation: str = param("linear", choices=("linear", "hold"), doc="between the file's samples")


@dataclass(frozen=True, kw_only=True)
class NoPilot:
    """``pilot: {type: none}``: q_cmd = 0."""


def failure_from_mapping(item: Any, key: str, source: str) -> Failure:
    """One ``failures[i]`` entry through the schema loader (ConfigError: one line naming the key)."""
    if not isinstance(item, dict):
        raise ConfigError(f"{source}: '{key}': must be a mapping, got {type(item).__name__}")
    fv = Validator(item, source=source, key_prefix=key + ".")
    fail = load_from(fv, Failure, "")
    fv.no_unknown_keys()
    if fail.cm_alpha_scale is None and fail.tail_effectiveness is None:
        raise ConfigError(f"{source}: '{key}': needs cm_alpha_scale and/or tail_effectiveness")
    return fail


#: pilot type -> its declarative section
PILOT_CONFIGS = {"doublet": DoubletPilot, "step": StepPilot, "ramp": RampPilot, "csv": CsvPilot, "none": NoPilot}


@dataclass(frozen=True)
class Scenario:
    name: str
    source: str
    description: str
    mode: str
    adaptation: "bool | None"       # None: the controller config decides (controller.adaptation unset)
    feedback: bool
    controller_config: "str | None"
    controller_overrides: dict
    failures: tuple
    duration_s: float
    initial_condition: dict
    physics_dt_s: "float | None"
    substeps: "int | None"
    pilot: dict
    case: str = ""
    thesis: dict = field(default_factory=dict)
    raw: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        """The resolved scenario as plain data (for result files and recordings)."""
        return {
            "name": self.name, "source": self.source, "description": self.description,
            "case": self.case, "mode": self.mode, "adaptation": self.adaptation,
            "feedback": self.feedback, "controller_config": self.controller_config,
            "controller_overrides": copy.deepcopy(self.controller_overrides),
            "failures": [as_mapping(f) for f in self.failures],
            "duration_s": self.duration_s, "initial_condition": dict(self.initial_condition),
            "physics_dt_s": self.physics_dt_s, "substeps": self.substeps,
            "pilot": dict(self.pilot), "thesis": dict(self.thesis),
        }


def scenario_dir() -> Path:
    return config_dir() / "scenarios"


def list_scenarios() -> list[str]:
    """Names of the embedded scenarios (sorted)."""
    d = scenario_dir()
    return sorted(p.stem for p in d.glob("*.yaml")) if d.is_dir() else []


def resolve_scenario_path(name_or_path: "str | Path") -> Path:
    s = str(name_or_path)
    p = Path(s)
    if p.suffix in (".yaml", ".yml") or "/" in s or p.is_file():
        if not p.is_file():
            raise ConfigError(f"scenario {s}: file not found")
        return p
    cand = config_file(f"scenarios/{s}.yaml")
    if not cand.is_file():
        names = list_scenarios()
        hint = f"; available: {', '.join(names)}" if names else ""
        raise ConfigError(f"scenario '{s}': not found in {scenario_dir()}{hint}")
    return cand


def load_scenario(name_or_path: "str | Path") -> Scenario:
    path = resolve_scenario_path(name_or_path)
    raw = load_yaml(path)
    return parse_scenario(raw, source=str(path), name=path.stem)


def parse_scenario(raw: dict, source: str = "scenario", name: str = "scenario") -> Scenario:
    v = Validator(raw, source=source)
    description = v.string("description", "")
    case = v.string("case", "")
    thesis = {}
    if v.has("thesis"):
        v.mapping("thesis")
        for k in ("figures", "claim", "expect"):
            if v.has(f"thesis.{k}"):
                thesis[k] = v.string(f"thesis.{k}")
    nm = v.string("name", name)

    # the controller's registry name (pi, pd, indi, or package.module:Class); orni_control resolves it
    # (orni_control.core.registry: the one list of names), this layer cannot
    mode = v.string("controller.mode")
    if not mode.strip():
        raise ConfigError(f"{source}: 'controller.mode': must name a controller (pi, pd, indi, package.module:Class)")
    adaptation = v.optional("controller.adaptation", v.boolean)
    feedback = v.boolean("controller.feedback", True)
    ctrl_cfg = v.string("controller.config", "") or None
    overrides = copy.deepcopy(v.mapping("controller.overrides", {}))
    # overrides are validated later against the controller schema; mark them read here
    _mark_tree(v, "controller.overrides", overrides)

    failures = []
    fl = v.raw("failures", [])
    if not isinstance(fl, list):
        raise ConfigError(f"{source}: 'failures': must be a list, got {type(fl).__name__}")
    for i, item in enumerate(fl):
        key = f"failures[{i}]"
        if not isinstance(item, dict):
            raise ConfigError(f"{source}: '{key}': must be a mapping, got {type(item).__name__}")
        fail = failure_from_mapping(item, key, source)
        failures.append(fail)
    failures.sort(key=lambda f: f.t_s)

    duration = v.number("duration_s", 30.0, min=0.0, exclusive_min=True, max=3600.0)

    ic_type = v.choice("initial_condition.type", ["trim", "explicit"], "trim")
    ic = {"type": ic_type}
    if ic_type == "explicit":
        for k in EXPLICIT_IC_KEYS:
            if v.has(f"initial_condition.{k}"):
                ic[k] = v.number(f"initial_condition.{k}", min=-1e3, max=1e3)
        if len(ic) == 1:
            raise ConfigError(f"{source}: 'initial_condition': type explicit needs at least one of {', '.join(EXPLICIT_IC_KEYS)}")

    if v.has("rates"):
        v.mapping("rates")
    rates = load_from(v, Rates, "rates")
    dt, sub = rates.physics_dt_s, rates.substeps

    ptype = v.choice("pilot.type", list(PILOT_TYPES), "doublet")
    pilot: dict[str, Any] = {"type": ptype, **as_mapping(load_from(v, PILOT_CONFIGS[ptype], "pilot"))}
    if ptype == "ramp" and not pilot["end_s"] > pilot["start_s"]:
        raise ConfigError(f"{source}: 'pilot.end_s': must be > pilot.start_s")
    if ptype == "csv":
        fp = Path(pilot["file"])
        pilot["file"] = str(fp if fp.is_absolute() else Path(source).resolve().parent / fp)
    v.no_unknown_keys()
    sc = Scenario(name=nm, source=source, description=description, mode=mode, adaptation=adaptation,
                  feedback=feedback, controller_config=ctrl_cfg, controller_overrides=overrides,
                  failures=tuple(failures), duration_s=duration, initial_condition=ic,
                  physics_dt_s=dt, substeps=sub, pilot=pilot, case=case, thesis=thesis, raw=raw)
    return sc


def _mark_tree(v: Validator, prefix: str, node: Any) -> None:
    if isinstance(node, dict):
        for k, val in node.items():
            key = f"{prefix}.{k}"
            v._mark(key)
            _mark_tree(v, key, val)


#: run stops when any of these is exceeded (thesis units); generous: the thesis's plots stay
#: within |alpha| < 0.1 rad, |theta| < 0.2 rad, u in 14.7..15.5 ft/s, |q| < 0.2 rad/s
DIVERGENCE_LIMITS = {
    "abs_alpha_rad": 1.0,
    "abs_theta_rad": 1.2,
    "abs_q_radps": 5.0,
    "min_airspeed_fts": 3.0,
    "max_airspeed_fts": 60.0,
}


def initial_state(plant, sc):
    """The plant's initial state for a scenario: trim, or trim with explicit fields replaced."""
    return initial_state_of(plant, sc.initial_condition)


def initial_state_of(plant, ic: dict):
    """The plant's initial state for a resolved initial condition (None = the periodic trim)."""
    if ic.get("type", "trim") == "trim":
        return None
    tr = plant.trim.state
    vel = list(tr.vel_body_fts)
    om = list(tr.omega_body_radps)
    q = getattr(tr, "quat_ned_frd", None)
    eul = list(quat_to_euler(q)) if q is not None else list(tr.euler_rad)
    for i, k in enumerate(("u_fts", "v_fts", "w_fts")):
        if k in ic:
            vel[i] = ic[k]
    for i, k in enumerate(("p_radps", "q_radps", "r_radps")):
        if k in ic:
            om[i] = ic[k]
    for i, k in enumerate(("phi_rad", "theta_rad", "psi_rad")):
        if k in ic:
            eul[i] = ic[k]
    return PlantState(pos_ned_ft=tuple(tr.pos_ned_ft), quat_ned_frd=tuple(quat_from_euler(*eul)),
                      vel_body_fts=tuple(vel), omega_body_radps=tuple(om),
                      flap_phase_rad=ic.get("flap_phase_rad", getattr(tr, "flap_phase_rad", 0.0)),
                      t_s=0.0, tail_pitch_rad=ic.get("tail_pitch_rad", getattr(tr, "tail_pitch_rad", 0.0)),
                      tail_roll_rad=getattr(tr, "tail_roll_rad", 0.0))


def diverged_reason(out, lim=None) -> str:
    """Why a PlantOutput left the envelope ``lim`` (default DIVERGENCE_LIMITS); "" if it did not.

    The rule is the kernel ``kernels.episode.divergence_code`` (the lane loop runs it compiled)."""
    lim = DIVERGENCE_LIMITS if lim is None else lim
    code = _ek.plain.divergence_code(out.alpha_rad, out.euler_rad[1], out.omega_body_radps[1], out.airspeed_fts,
                                     *divergence_limit_values(lim))
    return divergence_message(code, lim)


def divergence_limit_values(lim=None) -> tuple:
    """The envelope as the kernel takes it: (|alpha|, |theta|, |q|, min airspeed, max airspeed)."""
    lim = DIVERGENCE_LIMITS if lim is None else lim
    return (float(lim["abs_alpha_rad"]), float(lim["abs_theta_rad"]), float(lim["abs_q_radps"]),
            float(lim["min_airspeed_fts"]), float(lim["max_airspeed_fts"]))


def divergence_message(code: int, lim=None) -> str:
    """The one-line reason of a ``kernels.episode.DIV_*`` code ("" for DIV_NONE)."""
    lim = DIVERGENCE_LIMITS if lim is None else lim
    return {_ek.DIV_NONE: "", _ek.DIV_NONFINITE: "non-finite state",
            _ek.DIV_ALPHA: f"|alpha| > {lim['abs_alpha_rad']} rad",
            _ek.DIV_THETA: f"|theta| > {lim['abs_theta_rad']} rad",
            _ek.DIV_Q: f"|q| > {lim['abs_q_radps']} rad/s",
            _ek.DIV_AIRSPEED: f"airspeed outside [{lim['min_airspeed_fts']}, {lim['max_airspeed_fts']}] ft/s"}[int(code)]
