"""Bad configuration of the SIL graph: one clear line naming the bad field, non-zero exit, no
traceback -- through `orni run` (nothing is started) and through the nodes themselves."""
from __future__ import annotations

import subprocess

import pytest
import yaml

from sil_util import SHORT, exe, nonblank, orni_run, ros_args, write_scenario


def _errors(text):
    return [ln for ln in nonblank(text) if ": error: " in ln]


@pytest.mark.parametrize("over,needle", [
    ({"durration_s": 3.0}, "'durration_s'"),                                   # unknown key (typo)
    ({"duration_s": "long"}, "'duration_s'"),                                  # wrong type
    ({"controller": {"mode": "xyz", "adaptation": True}}, "'controller.mode'"),
    ({"failures": [{"t_s": -1.0, "cm_alpha_scale": 0.5}]}, "'failures[0].t_s'"),
    ({"pilot": {"type": "doublet", "amplitude_radps": "big"}}, "'pilot.amplitude_radps'"),
])
def test_orni_run_bad_scenario(tmp_path, venv_prefix, ros_env, over, needle):
    sc = write_scenario(tmp_path, **over)
    r = orni_run(venv_prefix, [sc, "-o", tmp_path / "out"], ros_env, timeout=60)
    assert r.returncode == 2, r.stderr
    errs = _errors(r.stderr)
    assert len(errs) == 1 and errs[0].startswith("orni run: error: ") and needle in errs[0], r.stderr
    assert "Traceback" not in r.stderr and not (tmp_path / "out").exists()  # nothing started, nothing written


def test_orni_run_missing_scenario(tmp_path, venv_prefix, ros_env):
    r = orni_run(venv_prefix, ["no_such_scenario", "-o", tmp_path / "o"], ros_env, timeout=60)
    assert r.returncode == 2 and len(_errors(r.stderr)) == 1 and "no_such_scenario" in r.stderr


@pytest.mark.parametrize("pkg,node,params,needle", [
    ("orni_control", "mrac", {"mode": "xyz"}, "'mode': 'xyz' is not a controller: one of pi, pd, indi"),
    ("orni_control", "mrac", {"pilot_timeout_s": "soon"}, "'pilot_timeout_s'"),
    ("orni_control", "mrac", {"pi.kp_per_s": -1.0}, "'pi.kp_per_s'"),
    ("orni_sim", "plant", {"timing": "sometimes"}, "'timing'"),
    ("orni_sim", "plant", {"command_timeout_s": True}, "'command_timeout_s'"),
    ("orni_sim", "plant", {"failsafe_action": "panic"}, "'failsafe_action'"),
    ("orni_sim", "plant", {"scenario": "no_such_scenario"}, "no_such_scenario"),
    ("orni_control", "pilot", {"amplitude_radps": "high"}, "'amplitude_radps'"),
    ("orni_control", "pilot", {"command": "ramp", "start_s": 2.0, "end_s": 1.0}, "'end_s'"),
])
def test_node_bad_parameters(ros_env, pkg, node, params, needle):
    r = subprocess.run([exe(pkg, node), *ros_args(params)], capture_output=True, text=True, env=ros_env, timeout=60)
    assert r.returncode == 2, r.stdout + r.stderr
    errs = _errors(r.stderr)
    assert len(errs) == 1 and errs[0].startswith(f"{node}: error: ") and needle in errs[0], r.stderr
    assert "Traceback" not in r.stderr + r.stdout


def test_node_bad_scenario_file(tmp_path, ros_env):
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump({**SHORT, "rates": {"physics_dt_s": 0.005, "substepz": 2}}))
    for pkg, node in (("orni_sim", "plant"), ("orni_control", "mrac"), ("orni_control", "pilot")):
        r = subprocess.run([exe(pkg, node), *ros_args({"scenario": str(bad)})], capture_output=True, text=True,
                           env=ros_env, timeout=60)
        errs = _errors(r.stderr)
        assert r.returncode == 2 and len(errs) == 1 and "'rates.substepz'" in errs[0], (node, r.stderr)


def test_orni_run_bad_run_value_is_one_line_before_anything_starts(tmp_path, venv_prefix, ros_env):
    """-p values that belong to the run spec are resolved with it: a bad one is one line, exit 2,
    nothing started (the controller config names the key)."""
    sc = write_scenario(tmp_path)
    r = orni_run(venv_prefix, [sc, "-o", tmp_path / "o", "--no-record", "--no-viewer", "-p", "mrac:mode:=xyz"],
                 ros_env, timeout=120)
    assert r.returncode == 2, r.stderr
    errs = _errors(r.stderr)
    assert len(errs) == 1 and "'mode'" in errs[0] and "pi, pd" in errs[0], r.stderr
    assert "Traceback" not in r.stderr and not (tmp_path / "o").exists()
    r = orni_run(venv_prefix, [sc, "-o", tmp_path / "o", "--no-record", "--no-viewer", "-p", "mrac:pd.kd:=-2"],
                 ros_env, timeout=120)
    assert r.returncode == 2 and "'pd.kd'" in r.stderr, r.stderr


def test_orni_run_bad_node_parameter_names_the_node(tmp_path, venv_prefix, ros_env):
    """A node parameter is checked against the node's table before anything starts (issue 19)."""
    sc = write_scenario(tmp_path)
    r = orni_run(venv_prefix, [sc, "-o", tmp_path / "o", "--no-record", "--no-viewer", "-p",
                               "mrac:pilot_timeout_s:=soon"], ros_env, timeout=120)
    assert r.returncode == 2, r.stderr
    errs = _errors(r.stderr)
    assert len(errs) == 1 and "node 'mrac'" in errs[0] and "'pilot_timeout_s'" in errs[0], r.stderr
    assert "Traceback" not in r.stderr and not (tmp_path / "o").exists()


def test_orni_run_bad_p_syntax(tmp_path, venv_prefix, ros_env):
    r = orni_run(venv_prefix, [write_scenario(tmp_path), "-p", "nonode:x:=1"], ros_env, timeout=60)
    assert r.returncode == 2 and "NODE:NAME:=VALUE" in r.stderr
