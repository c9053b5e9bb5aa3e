"""Sweep specs (issue 14): parsing, sampling (deterministic given the seed, bounds respected),
resolving every path into the RunSpec, and bad specs rejected with one line naming the key."""
from __future__ import annotations

import copy
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from orni_sim.base.errors import ConfigError
from orni_sim.model.aircraft import load_aircraft

from orni.sweep.spec import Sweep, draw_seeds, load_sweep, parse_sweep

ROOT = Path(__file__).resolve().parents[1]

FAIL0 = [{"t_s": 0.0, "cm_alpha_scale": 1.0, "tail_effectiveness": 1.0}]


def mc_spec(**over):
    raw = {"base": "default", "seed": 7, "samples": 500,
           "parameters": {
               "mass_scale": {"path": ["aircraft.mass.body_lbm", "aircraft.mass.wing_lbm"], "op": "scale",
                              "uniform": {"min": 0.9, "max": 1.1}},
               "inertia": {"path": ["aircraft.mass.body_inertia", "aircraft.mass.wing_inertia"], "op": "scale",
                           "normal": {"mean": 1.0, "std": 0.05, "min": 0.92, "max": 1.08}},
               "amp": {"path": "scenario.pilot.amplitude_radps", "lhs": {"min": 0.05, "max": 0.2}},
               "u0": {"path": "scenario.initial_condition.u_fts", "lhs": {"min": 13.0, "max": 18.0}},
               "eta": {"path": "controller.adaptive_bias.learning_rate", "uniform": {"min": 0.01, "max": 0.04}},
           },
           "set": {"scenario.initial_condition.type": "explicit"}}
    raw.update(over)
    return raw


def grid_spec():
    return {"base": "default", "set": {"scenario.failures": copy.deepcopy(FAIL0)},
            "parameters": {
                "cm_alpha_scale": {"path": "scenario.failures[0].cm_alpha_scale", "grid": {"min": -1.5, "max": 1.5, "n": 4}},
                "tail_effectiveness": {"path": "scenario.failures[0].tail_effectiveness", "grid": {"min": 0.2, "max": 1.0, "n": 3}},
                "mode": {"path": "scenario.controller.mode", "values": ["pi", "pd"]},
                "adaptation": {"path": "scenario.controller.adaptation", "values": [False, True]}}}


# ---------------------------------------------------------------------------------------------
def test_same_spec_and_seed_give_the_same_samples_and_another_seed_others():
    a = parse_sweep(mc_spec(), "a.yaml").samples()
    b = parse_sweep(mc_spec(), "b.yaml").samples()
    c = parse_sweep(mc_spec(seed=8), "c.yaml").samples()
    assert list(a) == ["sample", "draw", "seed", "mass_scale", "inertia", "amp", "u0", "eta"]
    for k in a:
        np.testing.assert_array_equal(a[k], b[k])
    for k in ("seed", "mass_scale", "inertia", "amp", "u0", "eta"):
        assert not np.array_equal(a[k], c[k]), k
    # the seeds are distinct, non-negative int64, and a pure function of (seed, draw)
    assert len(np.unique(a["seed"])) == 500 and a["seed"].dtype == np.int64 and (a["seed"] >= 0).all()
    np.testing.assert_array_equal(a["seed"], draw_seeds(7, 500))


def test_samples_do_not_depend_on_which_rows_are_asked_for():
    sw = parse_sweep(mc_spec(), "a.yaml")
    full = sw.samples()
    rows = np.array([499, 3, 250, 0, 17])
    part = sw.samples(rows)
    for k in full:
        np.testing.assert_array_equal(part[k], full[k][rows], err_msg=k)


def test_bounds_respected_and_distributions_sampled():
    sw = parse_sweep(mc_spec(samples=2000), "a.yaml")
    t = sw.samples()
    assert ((t["mass_scale"] >= 0.9) & (t["mass_scale"] < 1.1)).all()
    assert ((t["inertia"] >= 0.92) & (t["inertia"] <= 1.08)).all()
    assert ((t["amp"] >= 0.05) & (t["amp"] < 0.2)).all() and ((t["u0"] >= 13.0) & (t["u0"] < 18.0)).all()
    # uniform: mean 1.0, std 0.2 / sqrt(12) = 0.0577 (n = 2000: se of the mean 0.0013)
    assert abs(t["mass_scale"].mean() - 1.0) < 0.005 and abs(t["mass_scale"].std() - 0.0577) < 0.004
    # truncated normal (+-1.6 sigma): std 0.05 x 0.79 = 0.0395
    assert abs(t["inertia"].mean() - 1.0) < 0.004 and 0.036 < t["inertia"].std() < 0.043
    # Latin hypercube: every one of the n strata holds exactly one draw, in each dimension
    for name, lo, hi in (("amp", 0.05, 0.2), ("u0", 13.0, 18.0)):
        strata = np.floor((t[name] - lo) / (hi - lo) * 2000).astype(int)
        assert sorted(strata) == list(range(2000)), name
    # the two LHS dimensions are not the same permutation
    assert abs(np.corrcoef(t["amp"], t["u0"])[0, 1]) < 0.1


def test_grid_is_the_full_factorial_in_row_order():
    sw = parse_sweep(grid_spec(), "g.yaml")
    assert sw.n_samples == 4 * 3 * 2 * 2 and sw.n_draws == 1
    t = sw.samples()
    np.testing.assert_allclose(np.unique(t["cm_alpha_scale"]), np.linspace(-1.5, 1.5, 4))
    np.testing.assert_allclose(np.unique(t["tail_effectiveness"]), [0.2, 0.6, 1.0])
    # last parameter fastest: rows 0..3 are (pi, off), (pi, on), (pd, off), (pd, on) at the first point
    assert list(t["mode"][:4]) == ["pi", "pi", "pd", "pd"] and list(t["adaptation"][:4]) == [False, True, False, True]
    assert t["adaptation"].dtype == bool
    combos = {(a, b, c, d) for a, b, c, d in zip(t["cm_alpha_scale"], t["tail_effectiveness"], t["mode"], t["adaptation"])}
    assert len(combos) == 48


def test_shipped_specs():
    g = load_sweep(ROOT / "config" / "sweeps" / "cma_tail_grid.yaml")
    assert g.n_samples == 2400
    t = g.samples()
    np.testing.assert_allclose(np.unique(t["cm_alpha_scale"]), np.linspace(-1.5, 1.5, 20))
    np.testing.assert_allclose(np.unique(t["tail_effectiveness"]), np.linspace(0.2, 1.0, 20))
    assert set(t["mode"]) == {"pi", "pd", "indi"} and set(t["adaptation"]) == {False, True}
    mc = load_sweep("mass_inertia_mc")               # by name, from config/sweeps
    assert mc.n_samples == 1000 and mc.seed == 2026
    t = mc.samples()
    for k, lo, hi in (("mass_scale", 0.9, 1.1), ("inertia_scale", 0.9, 1.1), ("cg_aft_ft", -0.118, 0.118),
                      ("learning_rate", 0.01, 0.04)):
        assert lo <= t[k].min() < lo + 0.01 * (hi - lo) * 5 and hi - 0.05 * (hi - lo) < t[k].max() <= hi, k


def test_each_sample_resolves_to_the_runspec_it_names():
    sw = parse_sweep(mc_spec(samples=4), "a.yaml")
    t = sw.samples()
    ac = load_aircraft()
    for i in range(4):
        vals = Sweep.sample_values(t, i)
        spec = sw.resolve(vals)
        over = dict(spec.plant.aircraft_overrides)
        assert over == dict(spec.controller.aircraft_overrides)
        assert over["mass.body_lbm"] == pytest.approx(ac.mass.body_lbm * vals["mass_scale"], rel=1e-12)
        assert over["mass.wing_lbm"] == pytest.approx(ac.mass.wing_lbm * vals["mass_scale"], rel=1e-12)
        assert over["mass.body_inertia"][1] == pytest.approx(                 # the YAML's keys and units
            ac.mass.body_inertia_slug_ft2[1][1] * vals["inertia"], rel=1e-12)
        assert spec.scenario["pilot"]["amplitude_radps"] == vals["amp"]
        assert spec.plant.initial_condition == {"type": "explicit", "u_fts": vals["u0"]}
        assert spec.controller.mapping["adaptive_bias"]["learning_rate"] == vals["eta"]
        assert spec.controller.config().adaptive_bias.learning_rate == vals["eta"]
        # the aircraft the plant builds is the overridden one
        assert spec.plant.aircraft().mass.body_lbm == pytest.approx(over["mass.body_lbm"])


def test_grid_sample_sets_failures_mode_and_abc():
    sw = parse_sweep(grid_spec(), "g.yaml")
    t = sw.samples()
    i = int(np.flatnonzero((t["mode"] == "pd") & t["adaptation"] & (t["cm_alpha_scale"] == -1.5))[0])
    spec = sw.resolve(Sweep.sample_values(t, i))
    assert spec.scenario["mode"] == "pd" and spec.scenario["adaptation"] is True
    assert spec.plant.failures[0].cm_alpha_scale == -1.5 and spec.plant.failures[0].t_s == 0.0
    assert spec.controller.config().mode == "pd" and spec.controller.adaptation is True
    assert spec.plant.aircraft_overrides == ()


def test_mode_scoped_controller_key_applies_to_its_mode_only():
    raw = grid_spec()
    raw["parameters"]["kp"] = {"path": "controller.pi.kp_per_s", "op": "scale", "values": [0.5, 2.0]}
    sw = parse_sweep(raw, "g.yaml")
    t = sw.samples()
    for i in range(sw.n_samples):
        vals = Sweep.sample_values(t, i)
        spec = sw.resolve(vals)
        if vals["mode"] == "pi":
            assert spec.controller.mapping["pi"]["kp_per_s"] == pytest.approx(10.386 * vals["kp"])
        else:
            assert "pi" not in spec.controller.mapping


# ---------------------------------------------------------------------------------------------
def _mut(path, value):
    def f(raw):
        node = raw
        keys = path.split("/")
        for k in keys[:-1]:
            node = node[k]
        if value is _DEL:
            del node[keys[-1]]
        else:
            node[keys[-1]] = value
        return raw
    return f


_DEL = object()

BAD = [
    ("unknown scenario key", grid_spec, _mut("parameters/cm_alpha_scale/path", "scenario.pilot.amplitud"),
     ["'parameters.cm_alpha_scale'", "pilot.amplitud", "unknown key"]),
    ("unknown aircraft key", mc_spec, _mut("parameters/mass_scale/path", "aircraft.mass.body_lb"),
     ["'parameters.mass_scale'", "mass.body_lb"]),
    ("unknown controller key", mc_spec, _mut("parameters/eta/path", "controller.adaptive_bias.learning_rat"),
     ["'parameters.eta'", "adaptive_bias.learning_rat", "unknown key"]),
    ("bad root", grid_spec, _mut("parameters/mode/path", "plant.mode"), ["'parameters.mode.path'", "scenario."]),
    ("value out of range", grid_spec, _mut("parameters/cm_alpha_scale/grid", {"min": -1.5, "max": 20.0, "n": 3}),
     ["'parameters.cm_alpha_scale'", "failures[0].cm_alpha_scale", "out of range"]),
    ("bad choice", grid_spec, _mut("parameters/mode/values", ["pi", "pid"]), ["'parameters.mode'", "controller.mode", "'pid'"]),
    ("no list entry", grid_spec, _mut("parameters/cm_alpha_scale/path", "scenario.failures[3].cm_alpha_scale"),
     ["'parameters.cm_alpha_scale'", "[3]"]),
    ("random without seed", lambda: mc_spec(seed=None), lambda r: {k: v for k, v in r.items() if k != "seed"}, ["'seed'"]),
    ("random without samples", mc_spec, _mut("samples", _DEL), ["'samples'"]),
    ("samples on a grid", grid_spec, _mut("samples", 10), ["'samples'", "only for"]),
    ("grid max < min", grid_spec, _mut("parameters/cm_alpha_scale/grid", {"min": 1.0, "max": -1.0, "n": 3}),
     ["'parameters.cm_alpha_scale.grid.max'"]),
    ("grid n not integer", grid_spec, _mut("parameters/cm_alpha_scale/grid", {"min": 0, "max": 1, "n": 2.5}),
     ["'parameters.cm_alpha_scale.grid.n'", "integer"]),
    ("two kinds", grid_spec, _mut("parameters/mode/uniform", {"min": 0, "max": 1}), ["'parameters.mode'", "exactly one of"]),
    ("no kind", grid_spec, _mut("parameters/mode/values", _DEL), ["'parameters.mode'", "exactly one of"]),
    ("unknown top-level key", grid_spec, _mut("sampels", 3), ["'sampels'", "unknown key"]),
    ("unknown parameter key", grid_spec, _mut("parameters/mode/opp", "scale"), ["'parameters.mode.opp'", "unknown key"]),
    ("reserved name", grid_spec, lambda r: (r["parameters"].update(seed=r["parameters"].pop("mode")), r)[1],
     ["'parameters.seed'", "reserved"]),
    ("normal std 0", mc_spec, _mut("parameters/inertia/normal", {"mean": 1.0, "std": 0.0}),
     ["'parameters.inertia.normal.std'"]),
    ("normal bounds hold nothing", mc_spec, _mut("parameters/inertia/normal", {"mean": 1.0, "std": 0.01, "min": 2.0, "max": 3.0}),
     ["'parameters.inertia.normal'", "holds"]),
    ("duplicate value", grid_spec, _mut("parameters/mode/values", ["pi", "pi"]), ["'parameters.mode.values'", "twice"]),
    ("scale on text", grid_spec, _mut("parameters/mode/op", "scale"), ["'parameters.mode.op'", "numeric"]),
    ("bad op", grid_spec, _mut("parameters/mode/op", "times"), ["'parameters.mode.op'", "'times'"]),
    ("scale of a key the file sets", mc_spec, _mut("parameters/eta/op", "scale"), None),   # valid: learning_rate is in the file
    ("scale of a key the scenario sets", mc_spec, _mut("parameters/amp/op", "scale"), None),  # the default sets it
    ("mode key without that mode", mc_spec, _mut("parameters/eta/path", "controller.pd.kd"),
     ["'parameters.eta'", "applies only to pd"]),
    ("no such base", grid_spec, _mut("base", "no_such_scenario"), ["'base'", "no_such_scenario"]),
    ("no parameters", grid_spec, _mut("parameters", {}), ["'parameters'"]),
    ("bad set path", grid_spec, _mut("set", {"scenario.pilot.amplitude_radps": 99.0}),
     ["'set.scenario.pilot.amplitude_radps'", "out of range"]),
    ("bad column name", grid_spec, lambda r: (r["parameters"].update({"cm alpha": r["parameters"].pop("mode")}), r)[1],
     ["'parameters.cm alpha'"]),
]


@pytest.mark.parametrize("what,make,mutate,expect", BAD, ids=[b[0] for b in BAD])
def test_bad_specs_are_rejected_in_one_line_naming_the_key(what, make, mutate, expect):
    raw = mutate(make())
    if expect is None:
        parse_sweep(raw, "bad.yaml")          # these are fine
        return
    with pytest.raises(ConfigError) as ei:
        parse_sweep(raw, "bad.yaml")
    msg = str(ei.value)
    assert "\n" not in msg and msg.startswith("bad.yaml"), msg
    for s in expect:
        assert s in msg, f"{s!r} not in {msg!r}"


def test_scale_of_a_key_no_file_sets_is_rejected():
    raw = grid_spec()
    raw["parameters"]["g"] = {"path": "controller.adaptive_bias.no_such", "op": "scale", "values": [1.0]}
    with pytest.raises(ConfigError, match=r"'parameters.g' \(controller.adaptive_bias.no_such\): op scale: the controller config has no value here"):
        parse_sweep(raw, "bad.yaml")


def test_cli_bad_spec_one_line_exit_2(tmp_path, venv_python):
    raw = grid_spec()
    raw["parameters"]["cm_alpha_scale"]["path"] = "aircraft.mass.body_lbs"
    p = tmp_path / "bad.yaml"
    p.write_text(yaml.safe_dump(raw))
    r = subprocess.run([venv_python, "-m", "orni", "sweep", str(p), "-o", str(tmp_path / "out")],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2, r.stderr
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and "Traceback" not in r.stderr, r.stderr
    assert lines[0].startswith("orni sweep: error: ") and "'parameters.cm_alpha_scale'" in lines[0] \
        and "mass.body_lbs" in lines[0], lines[0]
    assert not (tmp_path / "out").exists()          # nothing written for a bad spec
    r = subprocess.run([venv_python, "-m", "orni", "sweep", str(tmp_path / "missing.yaml")],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and r.stderr.strip().count("\n") == 0 and "file not found" in r.stderr
