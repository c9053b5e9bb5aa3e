"""Scenarios for the orchestration layer.

The loader and validator live in :mod:`orni_sim.scenario` (data only, so every layer can
read a scenario).  This module re-exports it, and additionally checks at load time that the
pilot can be built -- e.g. that a CSV pilot file exists and parses -- with
:func:`orni_control.core.pilot.make_pilot`.
"""
from __future__ import annotations

from orni_control.core.pilot import make_pilot
from orni_sim import scenario as _base
from orni_sim.scenario import *  # noqa: F401,F403
from orni_sim.scenario import (EXPLICIT_IC_KEYS, PILOT_TYPES, DIVERGENCE_LIMITS, Failure,  # noqa: F401
                               Scenario, deep_merge, diverged_reason, initial_state, list_scenarios,
                               resolve_scenario_path, scenario_dir)


def _check_pilot(sc: Scenario) -> Scenario:
    if sc.pilot.get("type") == "csv":
        make_pilot(sc.pilot, sc.source)  # missing / malformed file -> one-line ConfigError now
    return sc


def parse_scenario(raw: dict, source: str = "scenario", name: str = "scenario") -> Scenario:
    return _check_pilot(_base.parse_scenario(raw, source=source, name=name))


def load_scenario(name_or_path) -> Scenario:
    return _check_pilot(_base.load_scenario(name_or_path))
