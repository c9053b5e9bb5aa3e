"""RunSpec: everything one closed-loop run needs, resolved ONCE from the scenario, the aircraft,
the controller config and the rates.

    from orni.runspec import resolve_run, load_spec
    spec = resolve_run("pi_cma_half_abc")                         # name, path or Scenario
    spec = resolve_run(sc, aircraft_overrides={"simulation.trim_mode": "frequency"},
                       controller_overrides={"pi": {"kp_per_s": 8.0}})
    spec.save("spec.yaml");  load_spec("spec.yaml") == spec        # what `orni run` hands the nodes

One way to set each value, in this override order (later wins):

1. the config files: ``config/slowhawk.yaml`` (the aircraft, including ``simulation.physics_dt_s`` /
   ``substeps``, the trim mode and the actuator limits) and ``config/control_<mode>.yaml`` (gains);
2. the scenario: ``rates``, ``controller.mode`` / ``adaptation`` / ``feedback`` / ``config`` /
   ``overrides``, ``failures``, ``pilot``, ``duration_s``, ``initial_condition``;
3. the run's overrides given to :func:`resolve_run`: a campaign variant or a sweep sample (aircraft keys
   as in the aircraft file, ``simulation.trim_mode``), or ``orni run -p
   mrac:pi.kp_per_s:=8`` (the same dotted key as in the controller file) and ``-p
   plant:physics_dt_s:=...``.

A spec has three parts, each built in its own layer and each the only input of its side of the loop:
``plant`` (:class:`orni_sim.plant_run.PlantSpec` -> PlantEpisode), ``controller``
(:class:`orni_control.core.specs.ControllerSpec` -> MRAC) and ``pilot`` (``PilotSpec`` -> the pilot).
The batch runner (``orni.lanes.run_lane``) and the three nodes build from the same spec file, so
no node parses the scenario or the configs again (tests/test_runspec.py).
"""
from __future__ import annotations

import copy
from dataclasses import dataclass
from pathlib import Path

import yaml

from orni_sim.base.configio import load_yaml
from orni_sim.plant_run import PlantSpec
from orni_sim.base.errors import ConfigError
from orni_sim.model.aircraft import Aircraft
from orni_sim.scenario import Scenario, load_scenario  # tests patch load_scenario: no second parse

from orni_control.core.specs import ControllerSpec, PilotSpec

SPEC_VERSION = 1


@dataclass(frozen=True)
class RunSpec:
    name: str                 # the scenario's name
    description: str
    scenario: dict            # the scenario as plain data (Scenario.to_dict: for result files and reports)
    plant: PlantSpec
    controller: ControllerSpec
    pilot: PilotSpec

    @property
    def control_dt_s(self) -> float:
        return self.plant.control_dt_s

    @property
    def n_steps(self) -> "int | None":
        return self.plant.n_steps

    def to_dict(self) -> dict:
        return {"version": SPEC_VERSION, "name": self.name, "description": self.description,
                "scenario": copy.deepcopy(self.scenario), "plant": self.plant.to_dict(),
                "controller": self.controller.to_dict(), "pilot": self.pilot.to_dict()}

    def save(self, path: "str | Path") -> Path:
        p = Path(path)
        p.write_text(yaml.safe_dump(self.to_dict(), sort_keys=False), encoding="utf-8")
        return p


def resolve_run(scenario, *, aircraft: "Aircraft | None" = None, aircraft_source: str = "",
                aircraft_overrides: "dict | None" = None, controller_overrides: "dict | None" = None,
                physics_dt_s: "float | None" = None, substeps: "int | None" = None) -> RunSpec:
    """Resolve a run; ConfigError (one line, naming the key) on any bad value.

    ``aircraft``: an already built Aircraft to use as is (a campaign variant's, with its overrides);
    otherwise ``aircraft_source`` ("" = embedded) with ``aircraft_overrides`` (dotted keys of the aircraft
    YAML, in its units: ``orni_sim.model.aircraft.resolve_aircraft``).
    """
    sc = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
    plant = PlantSpec.from_scenario(sc, aircraft_source, aircraft_overrides, physics_dt_s, substeps, aircraft=aircraft)
    ctrl = ControllerSpec.from_scenario(sc, plant.control_dt_s, controller_overrides, aircraft_source,
                                        aircraft_overrides)
    pilot = PilotSpec.from_scenario(sc, plant.control_dt_s)
    return RunSpec(name=sc.name, description=sc.description, scenario=sc.to_dict(), plant=plant,
                   controller=ctrl, pilot=pilot)


def spec_from_dict(d: dict, source: str = "run spec") -> RunSpec:
    if not isinstance(d, dict) or d.get("version") != SPEC_VERSION:
        raise ConfigError(f"{source}: 'version': not an orni run spec (version {SPEC_VERSION})")
    for key in ("name", "plant", "controller", "pilot"):
        if key not in d:
            raise ConfigError(f"{source}: '{key}': missing required key")
    return RunSpec(name=str(d["name"]), description=str(d.get("description", "")),
                   scenario=dict(d.get("scenario") or {}), plant=PlantSpec.from_dict(d["plant"], source),
                   controller=ControllerSpec.from_dict(d["controller"], source),
                   pilot=PilotSpec.from_dict(d["pilot"], source))


def load_spec(path: "str | Path") -> RunSpec:
    return spec_from_dict(load_yaml(path), source=str(path))
