"""Results on stdout, progress on stderr (issue 20): ``orni run ... > file`` keeps the metrics, ``--json``
is pure JSON on stdout, and ``orni run`` names its ROS_DOMAIN_ID with the exact line that watches it --
a line that works as printed with the venv's ``ros2`` shim."""
from __future__ import annotations

import json
import os
import re
import subprocess
import time

from sil_util import nonblank, orni_run, wait_log, write_scenario

WATCH = re.compile(r"^orni run: watch: ROS_DOMAIN_ID=(\d+) (\S+) topic echo /orni/state$", re.M)


def test_orni_run_metrics_on_stdout_progress_on_stderr(tmp_path, venv_prefix, ros_env):
    sc = write_scenario(tmp_path)
    r = orni_run(venv_prefix, [sc, "-o", tmp_path / "run", "--no-viewer", "--no-record", "--no-report"], ros_env)
    assert r.returncode == 0, r.stderr
    out = nonblank(r.stdout)
    assert out[0].startswith("short: SIL test"), r.stdout
    metrics = json.loads((tmp_path / "run" / "metrics.json").read_text())["metrics"]
    names = [ln.split()[0] for ln in out[1:] if ln.split()[0] in metrics]
    assert names == list(metrics), r.stdout              # every metric, in order, on stdout
    assert not any(ln.startswith("orni run:") for ln in out), r.stdout   # no progress on stdout
    assert "rms_tracking_error_radps" not in r.stderr, r.stderr
    m = WATCH.search(r.stderr)
    assert m and m.group(1) == ros_env["ROS_DOMAIN_ID"] and m.group(2) == "ros2", r.stderr


def test_orni_run_json_is_pure_json_on_stdout(tmp_path, venv_prefix, ros_env):
    sc = write_scenario(tmp_path)
    r = orni_run(venv_prefix, [sc, "-o", tmp_path / "run", "--no-viewer", "--no-record", "--no-report", "--json"],
                 ros_env)
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)                              # the whole of stdout is one JSON document
    assert d["ros_domain_id"] == int(ros_env["ROS_DOMAIN_ID"]) and "rms_tracking_error_radps" in d["metrics"]
    assert WATCH.search(r.stderr), r.stderr


def test_the_watch_line_works_as_printed(tmp_path, venv_prefix, ros_env):
    """Start a long run, copy its watch line into a shell (the venv on PATH, as an activated venv has it):
    it prints the run's State messages."""
    sc = write_scenario(tmp_path, duration_s=600.0)
    env = dict(ros_env)
    env.pop("ROS_DOMAIN_ID")                              # the line names the domain itself
    p = subprocess.Popen([str(venv_prefix / "bin" / "orni"), "run", str(sc), "-o", str(tmp_path / "run"),
                          "--no-viewer", "--no-record", "--no-report", "--timing", "realtime"],
                         stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=ros_env,
                         start_new_session=True)
    try:
        line, t_end = None, time.monotonic() + 120
        while line is None and time.monotonic() < t_end:
            err = p.stderr.readline()
            assert err or p.poll() is None, "orni run ended before printing its watch line"
            m = WATCH.match(err.rstrip("\n"))
            line = m.group(0).split("watch: ", 1)[1] if m else None
        assert line, "no watch line"
        wait_log(tmp_path / "run" / "logs" / "plant.log", "controller matched: running", timeout_s=120)
        w = subprocess.run(["bash", "-c", line + " -n 2"], capture_output=True, text=True, env=env, timeout=120)
        assert w.returncode == 0, w.stderr
        assert w.stdout.count("---") == 2 and re.search(r"^step: \d+$", w.stdout, re.M), w.stdout
    finally:
        p.send_signal(2)
        try:
            p.wait(60)
        except subprocess.TimeoutExpired:
            os.killpg(p.pid, 9)
            p.wait()


def test_orni_campaign_summary_on_stdout(tmp_path, venv_python):
    r = subprocess.run([str(venv_python), "-m", "orni", "campaign", "-o", str(tmp_path / "c"), "--only", "default",
                        "--no-png", "--jobs", "1"], capture_output=True, text=True, timeout=600, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    out = nonblank(r.stdout)
    assert len(out) == 1 and out[0].startswith("campaign: 1 runs in ") and "thesis claims reproduced" in out[0], r.stdout
    assert "campaign:" not in r.stderr.split("\r")[-1], r.stderr


def test_orni_sim_real_time_factor_is_the_stepping_s(tmp_path, venv_python):
    """The factor orni sim reports is simulated s per s of stepping (the compiled loop); the kernel load from
    the numba cache, the set-up and the metrics are timed apart and do not dilute it."""
    sc = write_scenario(tmp_path)
    r = subprocess.run([str(venv_python), "-m", "orni", "sim", str(sc), "-o", str(tmp_path / "s.npz"), "--json"],
                       capture_output=True, text=True, timeout=600, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)
    assert d["sim_time_s"] == 3.0 or abs(d["sim_time_s"] - 3.0) < 1e-9
    assert abs(d["real_time_factor"] - d["sim_time_s"] / d["stepping_wall_s"]) <= 0.06 + 1e-4 * d["real_time_factor"]
    assert d["kernel_load_wall_s"] > 0 and d["setup_wall_s"] >= 0 and d["metrics_wall_s"] > 0
    parts = d["stepping_wall_s"] + d["kernel_load_wall_s"] + d["setup_wall_s"] + d["metrics_wall_s"]
    assert abs(d["wall_time_s"] - parts) < 0.01, d
    r = subprocess.run([str(venv_python), "-m", "orni", "sim", str(sc), "-o", str(tmp_path / "s.npz")],
                       capture_output=True, text=True, timeout=600, cwd=tmp_path)
    last = nonblank(r.stdout)[-1]
    assert re.search(r"3\.0 s simulated in \d+\.\d{3} s of stepping = \d+x real time \(the compiled loop alone; "
                     r"besides: kernel load from the numba cache \d+\.\d\d s once per process", last), r.stdout
    assert r.stderr == "", r.stderr


def test_lane_wall_time_parts_add_up():
    from orni.lanes import run_scenario

    res = run_scenario("default")
    p = res.meta["wall_s"]
    assert set(p) == {"setup_s", "stepping_s", "metrics_s"} and min(p.values()) >= 0
    assert abs(sum(p.values()) - res.wall_time_s) < 1e-3


def test_node_logs_show_the_values_in_force(tmp_path, venv_prefix, ros_env):
    """The resolved-parameter lines show the value in force (a -p gain, the run spec's scenario), never None
    for an unset parameter; each node's DDS line gives the reason orni run chose loopback ('default' when the
    user set nothing), not an inherited profile."""
    from orni_sim.ros.network import DDS_VARIABLES

    sc = write_scenario(tmp_path)
    env = {k: v for k, v in ros_env.items() if k not in DDS_VARIABLES}      # the user set nothing
    r = orni_run(venv_prefix, [sc, "-o", tmp_path / "run", "--no-viewer", "--no-record", "--no-report",
                               "-p", "mrac:pi.kp_per_s:=9.5"], env)
    assert r.returncode == 0, r.stderr
    assert "orni run: DDS: loopback only (default): " in r.stderr, r.stderr
    logs = {n: (tmp_path / "run" / "logs" / f"{n}.log").read_text() for n in ("plant", "mrac", "pilot")}
    for n, text in logs.items():
        line = next(ln for ln in text.splitlines() if "resolved parameters: " in ln)
        assert "=None" not in line and " scenario=default" not in line, line
        assert f"{n}: DDS: loopback only (default; applied by the orni process that started this one): " in text, text
        assert "parent process" not in text
    mrac = next(ln for ln in logs["mrac"].splitlines() if "resolved parameters: " in ln)
    force = mrac.split("; in force (from ", 1)[1]
    assert "(+ run overrides)): mode=pi adaptation=true " in force and " pi.kp_per_s=9.5 " in force, mrac
    assert "pd.kp_per_s" not in mrac, mrac                   # another controller's gain is not in force
    plant = next(ln for ln in logs["plant"].splitlines() if "resolved parameters: " in ln)
    assert "; in force (from run_spec " in plant and " scenario=short duration_s=3.0 " in plant, plant
