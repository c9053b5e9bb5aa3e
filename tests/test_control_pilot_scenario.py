"""Pilot commands, scenario files and the controller config: values, validation, one-line errors."""
import math
import os
import subprocess
import sys
from pathlib import Path

import pytest

from orni_sim.base.errors import ConfigError

from orni_sim.scenario import list_scenarios, load_scenario, parse_scenario
from orni_control.core.mrac import load_controller_config
from orni_control.core.pilot import Doublet, Ramp, Step, TimeSeries

ROOT = Path(__file__).resolve().parents[1]


def test_doublet_shape_and_thesis_reconstruction():
    d = Doublet()  # defaults: 0.1 rad/s, start 20 s, halves of 1.5 s
    assert (d.amplitude_radps, d.start_s, d.half_duration_s) == (0.1, 20.0, 1.5)
    assert d.command(19.999) == 0.0
    assert d.command(20.0) == 0.1 and d.command(21.499) == 0.1
    assert d.command(21.5) == -0.1 and d.command(22.999) == -0.1
    assert d.command(23.0) == 0.0
    # integrated over the first half the commanded pitch change is 0.15 rad (theta rises ~0.15 in the figures)
    dt = 0.005
    th = sum(d.command(k * dt) * dt for k in range(int(21.5 / dt)))
    assert th == pytest.approx(0.15, abs=1e-9)
    assert sum(d.command(k * dt) * dt for k in range(int(30 / dt))) == pytest.approx(0.0, abs=1e-9)
    assert d.window_s() == (20.0, 23.0)


def test_step_ramp():
    s = Step(0.05, 2.0)
    assert (s.command(1.99), s.command(2.0), s.command(9.0)) == (0.0, 0.05, 0.05)
    r = Ramp(0.02, 1.0, 3.0)
    assert r.command(0.5) == 0.0 and r.command(2.0) == pytest.approx(0.02) and r.command(10.0) == pytest.approx(0.04)


def test_csv_time_series(tmp_path):
    f = tmp_path / "cmd.csv"
    f.write_text("t_s,q_cmd_radps\n0,0\n1,0.1\n2,0.1\n3,-0.05\n")
    ts = TimeSeries.from_csv(f)
    assert ts.command(-1) == 0.0 and ts.command(0.5) == pytest.approx(0.05)
    assert ts.command(2.5) == pytest.approx(0.025) and ts.command(10) == -0.05
    hold = TimeSeries.from_csv(f, "hold")
    assert hold.command(2.5) == 0.1


@pytest.mark.parametrize("text,needle", [
    ("time,q\n0,0\n", "header"),
    ("t_s,q_cmd_radps\n0,0\n1,abc\n", "line 3: 'q_cmd_radps': not a number"),
    ("t_s,q_cmd_radps\n0,0\n0,1\n", "strictly increasing"),
    ("t_s,q_cmd_radps\n0,nan\n", "must be finite"),
])
def test_csv_errors_are_one_line(tmp_path, text, needle):
    f = tmp_path / "bad.csv"
    f.write_text(text)
    with pytest.raises(ConfigError) as ei:
        TimeSeries.from_csv(f)
    assert needle in str(ei.value) and "\n" not in str(ei.value)


def test_every_embedded_scenario_loads_and_covers_the_thesis_matrix():
    names = set(list_scenarios())
    for mode in ("pi", "pd"):
        for case in ("nominal", "cma_half", "cma_zero", "cma_neg_half", "cma_neg_one", "tail_half"):
            assert f"{mode}_{case}" in names and f"{mode}_{case}_abc" in names
    assert {"default", "open_loop"} <= names
    for n in names:
        load_scenario(n)
    d = load_scenario("default")
    assert d.mode == "pi" and d.adaptation is True
    assert d.failures[0].cm_alpha_scale == 0.5 and d.failures[0].t_s == 0.0
    assert d.duration_s == 30.0
    scales = {load_scenario(f"pi_{c}").failures[0].cm_alpha_scale
              for c in ("cma_half", "cma_zero", "cma_neg_half", "cma_neg_one")}
    assert scales == {0.5, 0.0, -0.5, -1.0}
    assert load_scenario("pd_tail_half").failures[0].tail_effectiveness == 0.5
    assert load_scenario("open_loop").feedback is False


def _base():
    return {"controller": {"mode": "pi", "adaptation": True}, "pilot": {"type": "doublet"}}


@pytest.mark.parametrize("patch,needle", [
    ({"controller": {"mode": "pid", "adaptation": True}}, "'controller.mode': 'pid' is not a controller: one of pi, pd, indi"),
    ({"controller": {"mode": "pi", "adaptation": "yes"}}, "'controller.adaptation': must be true or false"),
    ({"duration_s": "long"}, "'duration_s': must be a number"),
    ({"duration_s": -1}, "'duration_s'"),
    ({"durations": 3}, "'durations': unknown key"),
    ({"failures": [{"t_s": 1.0, "cm_alpha": 0.5}]}, "'failures[0].cm_alpha"),
    ({"failures": [{"t_s": -1.0, "cm_alpha_scale": 0.5}]}, "'failures[0].t_s'"),
    ({"pilot": {"type": "sine"}}, "'pilot.type'"),
    ({"pilot": {"type": "csv", "file": "/nonexistent/x.csv"}}, "file not found"),
    ({"rates": {"substeps": 1.5}}, "'rates.substeps': must be an integer"),
])
def test_scenario_validation_names_the_key(patch, needle):
    """Parsing and resolving (the controller's name is resolved by the registry, in orni_control)."""
    from orni.runspec import resolve_run

    raw = _base()
    raw.update(patch)
    with pytest.raises(ConfigError) as ei:
        resolve_run(parse_scenario(raw, source="s.yaml"))
    msg = str(ei.value)
    assert needle in msg and "\n" not in msg


def test_controller_config_overrides_and_errors():
    c = load_controller_config("pd", {"pd": {"kd": 2.0}})
    assert c.pd.kd == 2.0 and c.pd.kp_per_s == 10.0
    with pytest.raises(ConfigError, match="'pd.kdd': unknown key"):
        load_controller_config("pd", {"pd": {"kdd": 2.0}})
    with pytest.raises(ConfigError, match="'pd.derivative_source'"):
        load_controller_config("pd", {"pd": {"derivative_source": "magic"}})
    with pytest.raises(ConfigError, match="file not found"):
        load_controller_config("/nonexistent/c.yaml")


def _orni(*args, cwd):
    env = dict(os.environ)                      # the test run's DDS configuration (conftest)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), str(ROOT / "orni_sim"), str(ROOT / "orni_control"),
                                         env.get("PYTHONPATH", "")])
    return subprocess.run([sys.executable, "-m", "orni", *args], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=120)


@pytest.mark.parametrize("content,needle", [
    (None, "not found"),
    ("controller: {mode: pi, adaptation: true}\nbogus_key: 1\n", "'bogus_key': unknown key"),
    ("controller: {mode: pi, adaptation: true}\nduration_s: [1, 2]\n", "'duration_s': must be a number"),
    ("controller: {mode: pi, adaptation: true}\npilot: {type: doublet, amplitude_radps: fast}\n",
     "'pilot.amplitude_radps': must be a number"),
])
def test_orni_sim_bad_input_one_line_nonzero(tmp_path, content, needle):
    if content is None:
        arg = "no_such_scenario"
    else:
        f = tmp_path / "bad.yaml"
        f.write_text(content)
        arg = str(f)
    r = _orni("sim", arg, "--json", cwd=tmp_path)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("orni sim: error:") and needle in lines[0], r.stderr
    assert "Traceback" not in r.stderr and r.stdout == ""
