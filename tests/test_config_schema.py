"""Declarative configs (orni_sim.base.schema): typed frozen sections with units and ranges, one loader."""
from __future__ import annotations

import copy
import dataclasses

import pytest

from orni_sim.base.configio import load_yaml
from orni_sim.base.errors import ConfigError
from orni_sim.base.resources import config_file
from orni_sim.base.schema import as_mapping, describe, load
from orni_sim.scenario import PILOT_CONFIGS, Failure, failure_from_mapping, parse_scenario

from orni_control.core.mrac import ControllerConfig, config_from_mapping, load_controller_config


def _leaves(d, prefix=""):
    for k, v in d.items():
        if isinstance(v, dict):
            yield from _leaves(v, f"{prefix}{k}.")
        else:
            yield f"{prefix}{k}"


@pytest.mark.parametrize("mode", ["pi", "pd"])
def test_every_file_key_is_a_described_field_with_its_unit(mode):
    raw = load_yaml(config_file(f"control_{mode}.yaml"))
    rows = {r["key"]: r for r in describe(ControllerConfig)}
    for key in _leaves(raw):
        assert key in rows, key
    # every float field states a unit (the '-' of a dimensionless gain counts)
    floats = [r for r in rows.values() if r["type"] == "float"]
    assert len(floats) >= 14
    assert all(r["unit"] for r in floats), [r["key"] for r in floats if not r["unit"]]
    assert rows["pi.kp_per_s"]["unit"] == "1/s" and rows["pi.kp_per_s"]["range"] == "[0, 10000]"
    assert rows["adaptive_bias.error_signal"]["range"] == "desired | pseudo_control"


@pytest.mark.parametrize("mode", ["pi", "pd"])
def test_loaded_configs_are_frozen_and_round_trip(mode):
    cfg = load_controller_config(mode)
    assert cfg.mode == mode
    with pytest.raises(dataclasses.FrozenInstanceError):
        cfg.pi.kp_per_s = 1.0
    back = load(ControllerConfig, as_mapping(cfg), cfg.source)
    assert dataclasses.replace(back, source=cfg.source) == cfg
    assert cfg.pi.kp_per_s == pytest.approx(2 * 0.9 * 5.77, abs=1e-12)   # Table 15 design, the one key


def _bad(path_value):
    raw = load_yaml(config_file("control_pi.yaml"))
    node = raw
    *parents, leaf = path_value[0].split(".")
    for p in parents:
        node = node[p]
    if path_value[1] is KeyError:
        del node[leaf]
    else:
        node[leaf] = path_value[1]
    return raw


@pytest.mark.parametrize("key,value,msg", [
    ("pi.kp_per_s", -1.0, "'pi.kp_per_s': -1.0 out of range: must be >= 0.0"),
    ("pi.kp_per_s", "fast", "'pi.kp_per_s': must be a number, got str 'fast'"),
    ("pi.anti_windup", "yes", "'pi.anti_windup': must be true or false"),
    ("adaptive_bias.update", "sometimes", "'adaptive_bias.update': 'sometimes' is not one of continuous, discrete"),
    ("reference_model.rise_time_s", 0.0, "'reference_model.rise_time_s': 0.0 out of range: must be > 0.0"),
    ("reference_model.rise_time_s", KeyError, "'reference_model.rise_time_s': missing required key"),
    ("lateral.kq", 1.0, "'lateral.kq': unknown key"),
    ("inverse.inertia_model", "exact", "'inverse.inertia_model': 'exact' is not one of auto, rigid, multibody"),
    ("lateral", KeyError, "'lateral': missing required section"),
    ("pi", KeyError, "'pi': missing required section for mode pi"),
])
def test_bad_values_give_one_line_naming_the_key(key, value, msg):
    with pytest.raises(ConfigError) as ei:
        config_from_mapping(_bad((key, value)), "control_pi.yaml")
    text = str(ei.value)
    assert "\n" not in text and text.startswith("control_pi.yaml: ") and msg in text, text


def test_scenario_overrides_set_the_same_field():
    cfg = load_controller_config("pi", {"pi": {"kp_per_s": 8.0}, "adaptive_bias": {"learning_rate": 0.05}},
                                 adaptation=False)
    assert (cfg.pi.kp_per_s, cfg.adaptive_bias.learning_rate, cfg.adaptation) == (8.0, 0.05, False)
    assert cfg.kp == 8.0


def test_failure_entries_through_the_loader():
    f = failure_from_mapping({"t_s": 3.0, "tail_effectiveness": 0.5}, "failures[0]", "s.yaml")
    assert f == Failure(t_s=3.0, tail_effectiveness=0.5) and f.cm_alpha_scale is None
    assert failure_from_mapping(as_mapping(f), "plant.failures[0]", "spec") == f     # None round-trips
    for item, msg in [({"t_s": -1.0, "cm_alpha_scale": 0.5}, "'failures[0].t_s': -1.0 out of range: must be >= 0.0"),
                      ({"cm_alpha_scale": 0.5}, "'failures[0].t_s': missing required key"),
                      ({"t_s": 1.0, "cm_alpha_scale": 20.0}, "'failures[0].cm_alpha_scale': 20.0 out of range"),
                      ({"t_s": 1.0, "tail_eff": 0.5}, "'failures[0].tail_eff': unknown key"),
                      ({"t_s": 1.0}, "'failures[0]': needs cm_alpha_scale and/or tail_effectiveness")]:
        with pytest.raises(ConfigError, match=r"^s\.yaml: ") as ei:
            failure_from_mapping(item, "failures[0]", "s.yaml")
        assert msg in str(ei.value), str(ei.value)


def test_pilot_sections_through_the_loader():
    base = {"controller": {"mode": "pi", "adaptation": True}}
    sc = parse_scenario({**base, "pilot": {"type": "doublet", "amplitude_radps": 0.2}})
    assert sc.pilot == {"type": "doublet", "amplitude_radps": 0.2, "start_s": 20.0, "half_duration_s": 1.5}
    assert parse_scenario({**base, "pilot": {"type": "none"}}).pilot == {"type": "none"}
    assert set(PILOT_CONFIGS) == {"doublet", "step", "ramp", "csv", "none"}
    for pilot, msg in [({"type": "step", "start_s": 1.0}, "'pilot.amplitude_radps': missing required key"),
                       ({"type": "doublet", "half_duration_s": 0.0}, "'pilot.half_duration_s': 0.0 out of range"),
                       ({"type": "ramp", "slope_radps2": 0.1, "start_s": 2.0, "end_s": 1.0}, "'pilot.end_s': must be >"),
                       ({"type": "doublet", "amplitude": 0.1}, "'pilot.amplitude': unknown key")]:
        with pytest.raises(ConfigError) as ei:
            parse_scenario({**base, "pilot": copy.deepcopy(pilot)}, source="s.yaml")
        assert msg in str(ei.value), str(ei.value)
