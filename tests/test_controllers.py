"""A controller is one file (issue 18): the registry, the interface, INDI, and a controller from outside the
packages (examples/controllers/rate_p.py) run by every engine with PYTHONPATH alone."""
from __future__ import annotations

import json
import math
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from orni_sim.ros.env import ensure_ros_env

ensure_ros_env()

from orni_sim.base.errors import ConfigError  # noqa: E402
from orni_sim.model import kernels as SK  # noqa: E402
from orni_sim.model.aircraft import load_aircraft  # noqa: E402
from orni_sim.model.plant import Plant  # noqa: E402
from orni_sim.ros import frames  # noqa: E402

from orni_control.core import kernels as CK  # noqa: E402
from orni_control.core import registry  # noqa: E402
from orni_control.core.controller import (INPUT, STATUS, ControllerStatus, controller_input_from_model,  # noqa: E402
                                          input_from_array, pack_input)
from orni_control.core.indi import INDI, biquad_coefficients  # noqa: E402
from orni_control.core.mrac import MRAC  # noqa: E402

from orni import lanes as L  # noqa: E402
from orni.runspec import resolve_run  # noqa: E402
from orni_sim.scenario import parse_scenario  # noqa: E402

from test_lanes import _same_series, sil_loop  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
EXAMPLE = REPO / "examples" / "controllers" / "rate_p.py"
DOUBLET = {"type": "doublet", "amplitude_radps": 0.1, "start_s": 1.0, "half_duration_s": 0.75}


def _spec(mode, dur=3.0, fail=(), adapt=None, over=None):
    raw = {"controller": {"mode": mode, "overrides": over or {}}, "duration_s": dur, "failures": list(fail),
           "pilot": DOUBLET}
    if adapt is not None:
        raw["controller"]["adaptation"] = adapt
    return resolve_run(parse_scenario(raw, f"{mode}.yaml", "x"))


# ------------------------------------------------------------------ the registry
def test_the_registry_names_every_shipped_controller_once():
    assert registry.names() == ("pi", "pd", "indi")
    assert registry.controller_class("pi") is registry.controller_class("pd") is MRAC
    assert registry.controller_class("indi") is INDI
    assert registry.engine_of(MRAC) == registry.engine_of(INDI) == "compiled"


@pytest.mark.parametrize("name,expect", [
    ("pid", "'pid' is not a controller: one of pi, pd, indi, or package.module:Class"),
    ("no_such_module_xyz:Ctl", "cannot import module 'no_such_module_xyz' (ModuleNotFoundError"),
    ("math:Nope", "module 'math' has no 'Nope'"),
    ("orni_sim.base.errors:ConfigError", "ConfigError is not an orni_control.core.controller.Controller"),
    (":Ctl", "a controller outside the packages is named package.module:Class"),
])
def test_a_bad_controller_name_is_one_line_naming_it(name, expect):
    with pytest.raises(ConfigError) as e:
        registry.controller_class(name)
    assert expect in str(e.value) and "\n" not in str(e.value) and "'controller.mode'" in str(e.value)


# ------------------------------------------------------------------ layouts
def test_controller_input_and_status_follow_their_layouts_by_name():
    out = Plant(load_aircraft()).reset()
    inp = controller_input_from_model(frames.controller_view(out))
    a = pack_input(inp)
    assert len(a) == INPUT.size == CK.N_IN
    assert a[CK.IN_OMEGA_BODY_RADPS_Q] == inp.omega_body_radps[1] and a[CK.IN_AIRSPEED_FTS] == inp.airspeed_fts
    assert a[CK.IN_MOMENT_STBD_LBF_FT_Y] == inp.moment_stbd_lbf_ft[1] and a[CK.IN_TAIL_PITCH_RAD] == inp.tail_pitch_rad
    assert input_from_array(a) == inp
    names = [f for f in ControllerStatus.__dataclass_fields__][4:]
    assert tuple(names) == tuple(s.path for s in STATUS.slots() if not s.path.startswith("internal."))
    # frames.STATUS_SCHEMA (the ROS mapping) names only status fields that exist
    for _wire, attr, _key, _sign, _scale in frames.STATUS_SCHEMA:
        assert attr in names, attr
    assert set(frames.STATUS_FLAGS) <= set(names)


def test_the_mrac_packs_each_part_block_by_name():
    spec = _spec("pd", over={"pd": {"kp_per_s": 12.5, "kd": 0.8}})
    ctrl = spec.controller.build()
    cp, cs, _Pc = ctrl.kernel_arrays()
    v = CK.MRAC_PARAMS.unpack(cp)
    assert v["law"] == CK.LAW_PD and v["pd.kp_per_s"] == 12.5 and v["pd.kd"] == 0.8
    assert v["pi.kp_per_s"] == 0.0                              # the other law's block stays empty
    assert v["ref.omega_radps"] == pytest.approx(8.0) and v["abc.eta"] == 0.02 and v["lat.kp"] == -5.0
    assert v["inv.max_rad"] == 1.4 and v["inv.min_rad"] == -0.8
    # each part's state is a view of its block of cs
    ctrl.abc.u_ad_radps2 = 0.25
    assert ctrl._cs[CK.CS_ABC_U_AD_RADPS2] == 0.25 and CK.MRAC_STATE.unpack(ctrl._cs)["abc.u_ad_radps2"] == 0.25


def test_every_recorded_status_series_means_what_its_name_says():
    """The columns the lane loop fills from the status (frames.STATUS_SCHEMA -> orni.results.SERIES): checked
    by their relations, so a swapped column fails: v = dq_m/dt + u_pid + u_ad, e = q_m - q, the applied
    i_t is the previous step's command, q_m follows the reference model on q_cmd."""
    r = L.run_lane(_spec("pi", fail=[{"t_s": 0.0, "cm_alpha_scale": 0.5}], adapt=True))
    s = r.series
    np.testing.assert_allclose(s["pseudo_control_radps2"],
                               s["qdot_model_radps2"] + s["pid_output_radps2"] + s["adaptive_bias_radps2"], atol=1e-12)
    np.testing.assert_allclose(s["tracking_error_radps"], s["q_model_radps"] - s["q_radps"], atol=1e-15)
    assert np.array_equal(s["tail_pitch_rad"][1:], s["tail_pitch_cmd_rad"][:-1])
    w = 8.0
    a = math.exp(-w * 0.005)
    qm = s["q_model_radps"]
    np.testing.assert_allclose(qm[1:], a * qm[:-1] + (1 - a) * s["q_cmd_radps"][:-1], atol=1e-15)
    np.testing.assert_allclose(s["qdot_model_radps2"], w * (s["q_cmd_radps"] - qm), rtol=1e-12, atol=1e-15)
    assert np.max(np.abs(s["adaptive_bias_radps2"])) > 0.0 and np.max(s["q_cmd_radps"]) == 0.1
    assert s["cm_alpha_scale"][0] == 0.5 and np.all(s["tail_effectiveness"] == 1.0)


# ------------------------------------------------------------------ INDI
def test_indi_law_on_one_step():
    """i_t = i_t,f + (v - dq/dt_f) / G, G = (dM/di_t) / I_yy of the nominal model (unfiltered: the first step)."""
    ac = load_aircraft()
    spec = _spec("indi")
    ctrl = spec.controller.build(ac)
    out = Plant(ac).reset()
    inp = controller_input_from_model(frames.controller_view(out))
    cmd = ctrl.update(inp, 0.1)
    st = cmd.status
    _, dM = SK.tail_pitch_moment(SK.pack_params(ac), inp.airspeed_fts, inp.alpha_rad, inp.beta_rad, 0.0, 1.0, 1.0)
    Iyy, _ = ctrl_iyy(ac, inp)
    q_m, qdot_m = 0.0, 8.0 * 0.1
    v = qdot_m + 10.0 * (q_m - inp.omega_body_radps[1])
    expect = inp.tail_pitch_rad + (v - inp.omega_dot_body_radps2[1]) * Iyy / dM
    assert st.v_radps2 == pytest.approx(v, rel=1e-14) and st.control_effectiveness_lbf_ft_per_rad == dM
    assert ctrl._st[CK.ST_INTERNAL_TAIL_PITCH_UNLIMITED_RAD] == pytest.approx(expect, rel=1e-12)
    # the 30 rad/s servo limit holds the first step to 0.15 rad from the trim angle
    assert st.tail_pitch_rate_limited and cmd.tail_pitch_rad == pytest.approx(inp.tail_pitch_rad + 30.0 * 0.005)
    assert st.u_ad_radps2 == 0.0 and not st.adaptation_enabled and st.mode == "indi"


def ctrl_iyy(ac, inp):
    from orni_control.core.dynamic_inverse import DynamicInverse, InverseConfig
    return DynamicInverse(ac, InverseConfig(), 0.005).pitch_inertia_terms(inp.flap_angle_rad, inp.flap_rate_radps,
                                                                          *inp.omega_body_radps)


def test_indi_filters_are_the_designed_ones():
    """Butterworth low-pass: unit DC gain, -3 dB at the cutoff; notch: zero gain at its centre, unit DC."""
    dt = 0.005
    for kind, f in (("lowpass", 2.0), ("notch", 3.24)):
        b0, b1, b2, a1, a2 = biquad_coefficients(kind, dt, 2.0, 3.24, 1.0)
        H = lambda fr: abs(np.polyval([b0, b1, b2], np.exp(2j * np.pi * fr * dt)) /  # noqa: E731
                           np.polyval([1.0, a1, a2], np.exp(2j * np.pi * fr * dt)))
        assert H(0.0) == pytest.approx(1.0, abs=1e-12)
        if kind == "lowpass":
            assert H(f) == pytest.approx(1 / math.sqrt(2), rel=1e-9)
        else:
            assert H(f) < 1e-9
    assert biquad_coefficients("none", dt, 2.0, 3.24, 1.0) == (1.0, 0.0, 0.0, 0.0, 0.0)


@pytest.mark.parametrize("mode,fail,adapt", [("indi", [{"t_s": 0.0, "cm_alpha_scale": -1.0}], None),
                                             ("indi", [{"t_s": 0.5, "tail_effectiveness": 0.5}], True)])
def test_indi_lane_is_bit_identical_to_the_sil_loop(mode, fail, adapt):
    spec = _spec(mode, fail=fail, adapt=adapt)
    lane = L.run_lane(spec)
    ref, end, gate = sil_loop(spec)
    assert _same_series(lane.series, ref) == [] and lane.meta["engine"] == "compiled lane"
    py = L.run_lane(spec, backend="python")
    assert _same_series(py.series, lane.series) == []


def test_indi_ignores_the_cm_alpha_error_that_the_pd_does_not():
    """INDI needs no moment model: a Cm_alpha x -1 error leaves its tracking within 50 % of nominal, where
    the PD (Table 16) departs (docs/model.md sec 9)."""
    e = {}
    for mode, fail in (("indi", []), ("indi", [{"t_s": 0.0, "cm_alpha_scale": -1.0}]),
                       ("pd", [{"t_s": 0.0, "cm_alpha_scale": -1.0}])):
        r = L.run_lane(_spec(mode, dur=30.0, fail=fail, adapt=False if mode == "pd" else None)
                       if mode == "pd" else _spec(mode, dur=30.0, fail=fail))
        e[(mode, bool(fail))] = r
    nom, bad, pd = e[("indi", False)], e[("indi", True)], e[("pd", True)]
    assert not nom.diverged and not bad.diverged and pd.diverged
    assert bad.metrics["rms_tracking_error_cycleavg_radps"] < 1.5 * nom.metrics["rms_tracking_error_cycleavg_radps"]


def test_adaptation_is_refused_by_a_controller_without_an_abc(tmp_path, monkeypatch):
    monkeypatch.syspath_prepend(str(EXAMPLE.parent))
    with pytest.raises(ConfigError, match="'controller.adaptation': true, but this controller has no"):
        _spec("rate_p:RateP", adapt=True)


# ------------------------------------------------------------------ a controller from outside the packages
@pytest.fixture(scope="module")
def outside(tmp_path_factory):
    """rate_p.py copied to a folder of its own (anywhere), and an environment with only PYTHONPATH added."""
    d = tmp_path_factory.mktemp("my_controllers")
    shutil.copy(EXAMPLE, d / "rate_p.py")
    env = dict(os.environ, PYTHONPATH=str(d))
    return d, env


def test_rate_p_is_about_forty_lines():
    code = [ln for ln in EXAMPLE.read_text().splitlines() if ln.strip() and not ln.strip().startswith("#")]
    doc_end = next(i for i, ln in enumerate(code[1:], 1) if ln.strip().endswith('"""'))
    assert 30 <= len(code) - doc_end - 1 <= 50, len(code)


def test_rate_p_python_lane_is_bit_identical_to_the_sil_loop(outside, monkeypatch):
    d, _env = outside
    monkeypatch.syspath_prepend(str(d))
    spec = _spec("rate_p:RateP", fail=[{"t_s": 0.0, "cm_alpha_scale": 0.5}])
    lane = L.run_lane(spec)
    ref, end, gate = sil_loop(spec)
    assert lane.meta["engine"] == "python lane" and not lane.diverged
    assert _same_series(lane.series, ref) == []
    assert np.max(np.abs(lane.series["q_cmd_radps"])) == 0.1


def test_rate_p_runs_in_orni_sim_and_a_bad_name_is_one_line(outside, tmp_path):
    d, env = outside
    sc = tmp_path / "rp.yaml"
    sc.write_text(json.dumps({"controller": {"mode": "rate_p:RateP"}, "duration_s": 30.0,
                              "failures": [{"t_s": 0.0, "cm_alpha_scale": 0.5}],
                              "pilot": {"type": "doublet", "amplitude_radps": 0.1, "start_s": 20.0,
                                        "half_duration_s": 1.5}}))
    orni = [sys.executable, "-m", "orni"]
    r = subprocess.run(orni + ["sim", str(sc), "-o", str(tmp_path / "rp.npz"), "--json"], env=env, cwd=tmp_path,
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["controller"] == "rate_p:RateP" and out["engine"] == "python lane"
    assert not out["metrics"]["diverged"] and out["metrics"]["rms_tracking_error_cycleavg_radps"] < 0.03
    bad = dict(env, PYTHONPATH="")
    r = subprocess.run(orni + ["sim", str(sc), "-o", str(tmp_path / "x.npz")], env=bad, cwd=tmp_path,
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert r.stderr.strip().count("\n") == 0 and "cannot import module 'rate_p'" in r.stderr


def test_rate_p_runs_in_orni_sweep(outside, tmp_path):
    d, env = outside
    spec = tmp_path / "sw.yaml"
    spec.write_text(json.dumps({
        "name": "rp_sweep", "base": "default",
        "set": {"scenario.controller.mode": "rate_p:RateP", "scenario.controller.adaptation": None,
                "scenario.duration_s": 4.0},
        "parameters": {"kp": {"path": "controller.kp_per_s", "values": [6.0, 12.0]}}}))
    r = subprocess.run([sys.executable, "-m", "orni", "sweep", str(spec), "-o", str(tmp_path / "out"), "--jobs", "1",
                        "--json"], env=env, cwd=tmp_path, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    summary = json.loads(r.stdout)
    assert summary["samples"] == 2
    assert "python lane" in json.dumps(summary.get("engines", summary))


def test_rate_p_runs_in_orni_run_bit_identical_to_orni_sim(outside, tmp_path, venv_prefix, ros_env, monkeypatch):
    """The same outside controller in the ROS graph: `orni run` (lockstep, five nodes) with PYTHONPATH alone
    gives the batch lane's numbers bit for bit."""
    from sil_util import assert_bit_identical_to_batch, load_run, orni_run

    d, _env = outside
    sc = tmp_path / "rp_run.yaml"
    sc.write_text(json.dumps({"controller": {"mode": "rate_p:RateP"}, "duration_s": 2.0, "pilot": DOUBLET}))
    monkeypatch.syspath_prepend(str(d))
    S = L.run_scenario(sc).series
    env = {k: v for k, v in ros_env.items() if k != "ROS_DOMAIN_ID"}
    env["PYTHONPATH"] = str(d)
    r = orni_run(venv_prefix, [sc, "-o", tmp_path / "run", "--no-viewer", "--no-report", "--json"], env)
    assert r.returncode == 0, r.stderr[-3000:]
    st, cs = load_run(tmp_path / "run")
    assert_bit_identical_to_batch(S, st, cs)
    assert np.max(np.abs(cs["pitch_rate_cmd_flu_radps"])) == 0.1
    # without its folder on PYTHONPATH: the scenario file's own one-line error (no '-p' in it), nothing started
    env.pop("PYTHONPATH")
    r = orni_run(venv_prefix, [sc, "-o", tmp_path / "run2", "--no-viewer"], env)
    assert r.returncode == 2 and not (tmp_path / "run2").exists(), r.stderr
    assert r.stderr.strip() == (f"orni run: error: {sc}: 'controller.mode': 'rate_p:RateP': cannot import module "
                                "'rate_p' (ModuleNotFoundError: No module named 'rate_p'); is its folder on "
                                "PYTHONPATH?"), r.stderr


def test_mrac_node_takes_an_outside_controller_by_parameter(outside, tmp_path, ros_env):
    """`ros2 run orni_control mrac --ros-args -p mode:=rate_p:RateP` builds the outside controller; a bad
    name is one line and exit 2."""
    from sil_util import start, stop, wait_log

    d, _env = outside
    env = dict(ros_env, PYTHONPATH=str(d))
    log = tmp_path / "mrac.log"
    proc = start("orni_control", "mrac", {"mode": "rate_p:RateP"}, env, log)
    try:
        text = wait_log(log, "resolved parameters", proc, timeout_s=120)
        line = text.split("resolved parameters")[1].splitlines()[0]
        assert line.endswith("; in force (from RateP defaults): mode=rate_p:RateP"), line
    finally:
        assert stop(proc) in (0, 130)
    bad = tmp_path / "bad.log"
    proc = start("orni_control", "mrac", {"mode": "no_such_mod:Ctl"}, env, bad)
    assert proc.wait(timeout=120) == 2
    err = [ln for ln in bad.read_text().splitlines() if ln.strip()]
    assert any("cannot import module 'no_such_mod'" in ln for ln in err) and "Traceback" not in bad.read_text(), err
