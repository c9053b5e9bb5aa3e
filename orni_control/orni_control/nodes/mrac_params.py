"""The mrac node's parameters: the table, their validation, and the controller they resolve to.

==========================  ==========  ====================================================
name                        default     meaning (unit)
==========================  ==========  ====================================================
run_spec                    ""          a resolved run (``orni run`` writes it); when set, the scenario, mode,
                                        config, aircraft, rate and gain parameters must stay unset
scenario                    default     scenario name or YAML path (mode, adaptation, gains, rates)
mode                        (scenario)  a controller of the registry (``pi``, ``pd``, ``indi``) or
                                        ``package.module:Class`` (orni_control.core.registry)
adaptation                  (scenario)  Adaptive Bias Corrector on/off
controller_config           (scenario)  gains YAML ("" = config/control_<mode>.yaml)
aircraft_config             ""          aircraft YAML path ("" = embedded config/slowhawk.yaml)
physics_dt_s, substeps      (scenario)  rates: the control step is substeps * physics_dt_s (s)
<section>.<key>             (config)    gains: every number of the shipped controllers' config files, by its
                                        own key (``pi.kp_per_s``, ``indi.gain_per_s``, ...; one way to set
                                        each: file < scenario ``controller.overrides`` < this parameter)
timing                      lockstep    ``lockstep`` or ``realtime``
pilot_timeout_s             0.5         lockstep: wall time to wait for PilotCommand k (s)
pilot_startup_timeout_s     10.0        lockstep: the same until the first pilot command has come (s; docs/faults.md)
run_id                      0           the run's id (orni_sim.ros.topics.RUN_ID): messages of another run are
                                        counted and ignored
status_file                 ""          write every ControllerStatus here at exit (.npz; "" = none)
min_cmd_subscribers         1           lockstep: /orni/tail_cmd subscriptions (plant + recorders) before
                                        subscribing to /orni/state
min_status_subscribers      0           lockstep: /orni/controller_status subscriptions (recorders, viewers) first
==========================  ==========  ====================================================
"""
from __future__ import annotations

import typing
from dataclasses import fields, is_dataclass

from orni_sim.base.configio import load_yaml
from orni_sim.base.errors import ConfigError
from orni_sim.base.schema import bounds
from orni_sim.plant_run import PlantSpec
from orni_sim.ros.topics import RUN_ID_MAX
from orni_sim.scenario import Rates, load_scenario

from orni_control.core.registry import controller_class, names as controller_names
from orni_control.core.specs import ControllerSpec


def _gain_table() -> dict:
    """{``section.key``: its Validator range} for every number of every section of the shipped controllers'
    Configs (the registry's, each key once): the gain parameters the node declares, with the ranges the
    config files are checked with."""
    out = {}
    for name in controller_names():
        cfg = controller_class(name).Config
        for sec, sub in typing.get_type_hints(cfg).items():
            if not is_dataclass(sub):
                continue
            hints = typing.get_type_hints(sub)
            for f in fields(sub):
                key = f"{sec}.{f.name}"
                if "orni" in f.metadata and hints[f.name] in (float, int) and key not in out:
                    out[key] = bounds(sub, f.name)
    return out


#: gain parameters: the controller configs' own dotted keys, with their ranges (from the Config schemas)
GAIN_RANGES = _gain_table()
GAIN_KEYS = tuple(GAIN_RANGES)
#: parameters that define the controller; with ``run_spec`` they come from the spec
RUN_PARAMS = ("mode", "adaptation", "controller_config", "physics_dt_s", "substeps", *GAIN_KEYS)

PARAMETERS = [
    ("run_spec", "", "resolved run spec YAML (orni run writes it); empty = from the parameters below"),
    ("scenario", "default", "scenario name or YAML path"),
    ("mode", None, f"controller: {' | '.join(controller_names())} | package.module:Class; unset = from the scenario"),
    ("adaptation", None, "Adaptive Bias Corrector on (true) or off (false); unset = from the scenario"),
    ("controller_config", None, "gains YAML path; unset = scenario / embedded config/control_<mode>.yaml"),
    ("aircraft_config", "", "aircraft YAML path; empty = embedded config/slowhawk.yaml"),
    ("timing", "lockstep", "lockstep | realtime"),
    ("physics_dt_s", None, "physics step (s); unset = from the scenario"),
    ("substeps", None, "physics steps per control step; unset = from the scenario"),
    *[(k, None, f"controller config key {k}; unset = from the controller config") for k in GAIN_KEYS],
    ("pilot_timeout_s", 0.5, "lockstep: wall time to wait for the pilot command of a state (s)"),
    ("pilot_startup_timeout_s", 10.0, "lockstep: wall time to wait for a state's pilot command until the first "
                                      "one has come (s; a loaded machine needs seconds: docs/faults.md)"),
    ("run_id", 0, "the run's id (orni run sets it); messages of another run are counted and ignored"),
    ("status_file", "", "every ControllerStatus at exit (.npz); empty = none"),
    ("min_cmd_subscribers", 1, "lockstep: matched /orni/tail_cmd subscriptions (plant + recorders) before "
                               "subscribing to /orni/state"),
    ("min_status_subscribers", 0, "lockstep: matched /orni/controller_status subscriptions (recorders, viewers) "
                                  "before subscribing to /orni/state"),
]


def _mode(name: "str | None") -> "str | None":
    """The mode parameter, resolved through the registry now (one line naming 'mode' if it is no controller)."""
    if name is not None:
        controller_class(name, where="mode")
    return name


def resolve(v) -> dict:
    """Validated parameter values (raises ConfigError naming the bad parameter)."""
    out = {
        "run_spec": v.string("run_spec"),
        "scenario": v.string("scenario"),
        "mode": _mode(v.optional("mode", v.string)),
        "adaptation": v.optional("adaptation", v.boolean),
        "controller_config": v.optional("controller_config", v.string),
        "aircraft_config": v.string("aircraft_config"),
        "timing": v.choice("timing", ["lockstep", "realtime"]),
        "physics_dt_s": v.optional("physics_dt_s", v.number, **bounds(Rates, "physics_dt_s")),
        "substeps": v.optional("substeps", v.integer, **bounds(Rates, "substeps")),
        "pilot_timeout_s": v.number("pilot_timeout_s", min=0.0, exclusive_min=True, max=3600.0),
        "pilot_startup_timeout_s": v.number("pilot_startup_timeout_s", min=0.0, exclusive_min=True, max=3600.0),
        "run_id": v.integer("run_id", min=0, max=RUN_ID_MAX),
        "status_file": v.string("status_file"),
        "min_cmd_subscribers": v.integer("min_cmd_subscribers", min=0, max=100),
        "min_status_subscribers": v.integer("min_status_subscribers", min=0, max=100),
    }
    for k in GAIN_KEYS:            # flat ROS parameter names with dots (not nested config paths)
        val = v.data.get(k)
        out[k] = None if val is None else v.check_number(k, val, **GAIN_RANGES[k])
    return out


def in_force(spec: ControllerSpec) -> dict:
    """The controller values in force (for the log): mode, ABC switch, and every gain parameter its
    merged config holds (``pi.kp_per_s`` ...; the other controllers' keys are not in force)."""
    out = {"mode": spec.mode, "adaptation": spec.adaptation}
    for k in GAIN_KEYS:
        sec, key = k.split(".")
        if isinstance(spec.mapping.get(sec), dict) and key in spec.mapping[sec]:
            out[k] = spec.mapping[sec][key]
    return {k: v for k, v in out.items() if v is not None}


def controller_spec(p: dict) -> ControllerSpec:
    """The controller the node runs: the ``run_spec`` file's controller section as it is, or the
    scenario resolved here (standalone ``ros2 run orni_control mrac``), with the same override
    order as ``orni.runspec``: config file < scenario overrides < the gain parameters."""
    if p["run_spec"]:
        given = [k for k in RUN_PARAMS if p[k] is not None] + (["aircraft_config"] if p["aircraft_config"] else [])
        if given:
            raise ConfigError(f"parameters: '{given[0]}': comes from run_spec ({p['run_spec']}); leave it unset")
        d = load_yaml(p["run_spec"])
        if "controller" not in d:
            raise ConfigError(f"{p['run_spec']}: 'controller': missing required key (not an orni run spec)")
        return ControllerSpec.from_dict(d["controller"], p["run_spec"])
    sc = load_scenario(p["scenario"] or "default")
    mode = p["mode"] or sc.mode
    changes = {}
    if mode != sc.mode or p["controller_config"]:
        changes["controller_config"] = p["controller_config"]     # None: the controller's own config file
        changes["mode"] = mode
    if mode != sc.mode:
        # the scenario's ABC switch and overrides were its own controller's: the new one starts from its file
        changes.update(adaptation=None, controller_overrides={})
    if p["adaptation"] is not None:
        changes["adaptation"] = p["adaptation"]
    if changes:
        import dataclasses

        sc = dataclasses.replace(sc, **changes)
    overrides: dict = {}
    for k in GAIN_KEYS:
        if p[k] is not None:
            sec, key = k.split(".")
            overrides.setdefault(sec, {})[key] = p[k]
    plant = PlantSpec.from_scenario(sc, p["aircraft_config"], None, p["physics_dt_s"], p["substeps"])
    return ControllerSpec.from_scenario(sc, plant.control_dt_s, overrides, p["aircraft_config"], None)
