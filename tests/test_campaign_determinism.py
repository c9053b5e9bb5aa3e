"""Determinism of the batch runner, and that it feeds the controller the numbers the SIL node would."""
import dataclasses
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

from orni_sim.ros import frames

from orni.lanes import run_scenario
from orni_sim.scenario import load_scenario
from orni_control.core.controller import controller_input_from_model

ROOT = Path(__file__).resolve().parents[1]


def _short(name, t=2.0):
    sc = load_scenario(name)
    return dataclasses.replace(sc, duration_s=t, pilot={"type": "doublet", "amplitude_radps": 0.1,
                                                         "start_s": 0.5, "half_duration_s": 0.5})


def test_two_runs_bit_identical():
    a = run_scenario(_short("pd_cma_half_abc"))
    b = run_scenario(_short("pd_cma_half_abc"))
    for k in a.series:
        assert np.array_equal(a.series[k], b.series[k], equal_nan=True), k
    assert a.series["q_radps"].tobytes() == b.series["q_radps"].tobytes()


def test_controller_input_goes_through_the_ros_conversion():
    from orni_sim.model.aircraft import load_aircraft
    from orni_sim.model.plant import Plant

    plant = Plant(load_aircraft())
    out = plant.reset()
    out = plant.step(out.tail_pitch_rad, 0.0)
    via_ros = controller_input_from_model(frames.ros_to_model(frames.plant_output_to_ros(out)))
    direct = controller_input_from_model(out)
    # SI/FLU round trip changes the numbers by at most a few ulps; the batch runner uses via_ros
    for f in dataclasses.fields(direct):
        x, y = np.asarray(getattr(direct, f.name), float), np.asarray(getattr(via_ros, f.name), float)
        assert np.allclose(x, y, rtol=1e-12, atol=1e-12), f.name


def test_orni_sim_cli_writes_results_and_json(tmp_path):
    sc = tmp_path / "short.yaml"
    sc.write_text("controller: {mode: pi, adaptation: true}\nfailures: [{t_s: 0.5, cm_alpha_scale: 0.0}]\n"
                  "duration_s: 3.0\npilot: {type: doublet, amplitude_radps: 0.1, start_s: 1.0, half_duration_s: 0.5}\n")
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), str(ROOT / "orni_sim"), str(ROOT / "orni_control"),
                                         env.get("PYTHONPATH", "")])
    for out in ("r.npz", "r.csv"):
        r = subprocess.run([sys.executable, "-m", "orni", "sim", str(sc), "-o", str(tmp_path / out), "--json"],
                           env=env, capture_output=True, text=True, timeout=120)
        assert r.returncode == 0, r.stderr
        j = json.loads(r.stdout)
        m = j["metrics"]
        for key in ("rms_tracking_error_radps", "max_abs_tracking_error_radps", "max_abs_alpha_rad",
                    "airspeed_drop_fts", "tail_pitch_range_rad", "tail_pitch_rate_max_abs_radps",
                    "adaptive_bias_min_radps2", "adaptive_bias_max_radps2", "diverged", "divergence_time_s"):
            assert key in m, key
        assert m["diverged"] is False and 0.0 < m["rms_tracking_error_radps"] < 0.1
        assert (tmp_path / out).stat().st_size > 1000
    from orni.results import load_result
    header, series = load_result(tmp_path / "r.npz")
    assert series["cm_alpha_scale"][0] == 1.0 and series["cm_alpha_scale"][-1] == 0.0  # mid-flight onset
    t_on = series["t_s"][np.argmax(series["cm_alpha_scale"] == 0.0)]
    assert abs(t_on - 0.5) < 1e-9
