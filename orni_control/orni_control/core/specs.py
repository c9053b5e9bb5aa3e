"""The controller and pilot sides of a run, resolved (the ``controller`` and ``pilot`` sections of a
run spec).  ``orni.runspec.resolve_run`` builds them from the scenario and the configs; the mrac and
pilot nodes read them from the run-spec file; both build the same objects from them.

    spec = ControllerSpec.from_dict(d["controller"]);  mrac = spec.build()
    pilot = PilotSpec.from_dict(d["pilot"]).build()
"""
from __future__ import annotations

import copy
import json
from dataclasses import dataclass

from orni_sim.base.configio import Validator, deep_merge
from orni_sim.base.errors import ConfigError
from orni_sim.model.aircraft import freeze_overrides, resolve_aircraft, thaw
from orni_sim.scenario import PILOT_TYPES, Scenario

from orni_control.core.pilot import make_pilot
from orni_control.core.registry import controller_class


_CONFIGS: dict = {}     # ControllerSpec.config's cache: (mapping as JSON, source, adaptation, feedback) -> config


def controller_mapping(mode: str, config: "str | None" = None, source: str = "") -> tuple[dict, str]:
    """(raw mapping, source) a controller starts from: the YAML ``config`` names, else a shipped
    controller's own file (``config/control_<mode>.yaml``), else ``{"mode": mode}`` (its Config's
    defaults).  The mapping's ``mode`` is the name asked for.  ``source``: the file that names the
    controller, for the one-line error."""
    try:
        cls = controller_class(mode)
    except ConfigError as exc:
        raise ConfigError(f"{source}: {exc}" if source else str(exc)) from None
    raw, src = cls.base_mapping(mode, config)
    raw = dict(raw)
    raw.setdefault("mode", mode)
    return raw, src


@dataclass(frozen=True)
class ControllerSpec:
    """The controller's config mapping merged once (file < scenario overrides < run overrides)."""
    mapping: dict                  # the merged controller-config mapping (its Config's keys)
    source: str                    # where it came from, for errors and logs
    adaptation: "bool | None"      # the scenario's controller.adaptation (None: the controller's default)
    feedback: "bool | None"
    aircraft_source: str
    aircraft_overrides: tuple
    control_dt_s: float

    @property
    def mode(self) -> str:
        """The controller's registry name (``pi``, ``pd``, ``indi``, or ``package.module:Class``)."""
        return str(self.mapping.get("mode", ""))

    @property
    def controller_class(self) -> type:
        return controller_class(self.mode)

    @classmethod
    def from_scenario(cls, sc: Scenario, control_dt_s: float, overrides: "dict | None" = None,
                      aircraft_source: str = "", aircraft_overrides=None) -> "ControllerSpec":
        raw, src = controller_mapping(sc.mode, sc.controller_config, sc.source)
        if sc.controller_overrides:
            raw = deep_merge(raw, sc.controller_overrides)
            src += " (+ scenario overrides)"
        if overrides:
            raw = deep_merge(raw, overrides)
            src += " (+ run overrides)"
        spec = cls(mapping=raw, source=src, adaptation=sc.adaptation, feedback=sc.feedback,
                   aircraft_source=aircraft_source, aircraft_overrides=freeze_overrides(aircraft_overrides),
                   control_dt_s=float(control_dt_s))
        cfg = spec.config()
        if getattr(cfg, "mode", sc.mode) != sc.mode:
            raise ConfigError(f"{sc.source}: 'controller.mode': {sc.mode!r} but the controller config "
                              f"{src} is mode {cfg.mode!r}")
        return spec

    def config(self):
        """The validated config (frozen; built once per distinct mapping in a process: a sweep packs
        thousands of lanes from a handful of controller mappings, 1 ms each to validate)."""
        key = (json.dumps(self.mapping, sort_keys=True, default=repr), self.source, self.adaptation, self.feedback)
        cfg = _CONFIGS.get(key)
        if cfg is None:
            kind = self.controller_class
            cfg = kind.load_config(copy.deepcopy(self.mapping), self.source)
            cfg = kind.configure(cfg, adaptation=self.adaptation, feedback=self.feedback)
            if len(_CONFIGS) >= 256:
                _CONFIGS.clear()
            _CONFIGS[key] = cfg
        return cfg

    def build(self, aircraft=None, *, backend: "str | None" = None):
        """The controller (an ``orni_control.core.controller.Controller``)."""
        ac = aircraft or resolve_aircraft(self.aircraft_source, dict(self.aircraft_overrides))
        ctrl = self.controller_class(self.config(), ac, self.control_dt_s, backend=backend)
        ctrl.name = self.mode
        return ctrl

    def to_dict(self) -> dict:
        return {"mapping": copy.deepcopy(self.mapping), "source": self.source, "adaptation": self.adaptation,
                "feedback": self.feedback, "aircraft_source": self.aircraft_source,
                "aircraft_overrides": {k: thaw(v) for k, v in self.aircraft_overrides},
                "control_dt_s": self.control_dt_s}

    @classmethod
    def from_dict(cls, d: dict, source: str = "run spec") -> "ControllerSpec":
        v = Validator({"controller": d}, source=source)
        spec = cls(mapping=copy.deepcopy(v.mapping("controller.mapping")), source=v.string("controller.source"),
                   adaptation=v.optional("controller.adaptation", v.boolean),
                   feedback=v.optional("controller.feedback", v.boolean),
                   aircraft_source=v.string("controller.aircraft_source", ""),
                   aircraft_overrides=freeze_overrides(v.mapping("controller.aircraft_overrides", {})),
                   control_dt_s=v.number("controller.control_dt_s", min=1e-5, max=1.0))
        spec.config()                      # validates the mapping now: one line naming the key
        return spec


@dataclass(frozen=True)
class PilotSpec:
    """The pilot command schedule: the scenario's validated ``pilot`` section and the control step."""
    pilot: dict
    control_dt_s: float
    duration_s: float

    @property
    def n_steps(self) -> "int | None":
        return int(round(self.duration_s / self.control_dt_s)) if self.duration_s > 0 else None

    @classmethod
    def from_scenario(cls, sc: Scenario, control_dt_s: float) -> "PilotSpec":
        """The scenario's pilot at the run's control step; a CSV pilot's file is read now, so a missing
        or malformed file is a one-line ConfigError before anything runs."""
        if sc.pilot.get("type") == "csv":
            make_pilot(sc.pilot, sc.source)
        return cls(pilot=dict(sc.pilot), control_dt_s=float(control_dt_s), duration_s=float(sc.duration_s))

    def build(self):
        return make_pilot(self.pilot, "run spec")

    def to_dict(self) -> dict:
        return {"pilot": dict(self.pilot), "control_dt_s": self.control_dt_s, "duration_s": self.duration_s}

    @classmethod
    def from_dict(cls, d: dict, source: str = "run spec") -> "PilotSpec":
        v = Validator({"pilot": d}, source=source)
        p = v.mapping("pilot.pilot")
        if p.get("type") not in PILOT_TYPES:
            raise ConfigError(f"{source}: 'pilot.pilot.type': {p.get('type')!r} is not one of {', '.join(PILOT_TYPES)}")
        return cls(pilot=dict(p), control_dt_s=v.number("pilot.control_dt_s", min=1e-5, max=1.0),
                   duration_s=v.number("pilot.duration_s", min=0.0, max=1e6))
