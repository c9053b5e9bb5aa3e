"""`orni run` past the happy path (issue 19): stopped by SIGTERM / SIGHUP / SIGKILL, two runs at
once, a slow start, a shared ROS_DOMAIN_ID, bad -p values, and `orni replay --wait-subscribers`.
The soak (20 runs, 2 at a time, under load) is tests/test_sil_soak.py."""
from __future__ import annotations

import datetime as _dt
import json
import re
import signal
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest

from sil_util import (FakeController, StateWatcher, assert_bit_identical_to_batch, fly, load_run, nonblank,
                      orni_run, start, stop, wait_log, write_scenario)

NODES = ("plant", "mrac", "pilot", "recorder")


def _errors(text):
    return [ln for ln in nonblank(text) if ": error: " in ln]


def _own_domain(ros_env: dict) -> dict:
    """The environment without ROS_DOMAIN_ID: `orni run` claims a free domain of its own."""
    return {k: v for k, v in ros_env.items() if k != "ROS_DOMAIN_ID"}


def _orni(venv_prefix, args, env, **kw) -> subprocess.Popen:
    return subprocess.Popen([str(venv_prefix / "bin" / "orni"), *[str(a) for a in args]], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env, **kw)


def _alive(pid: int) -> bool:
    """Running (a zombie that has exited and waits for its reaper is not)."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return stat.rsplit(")", 1)[1].split()[0] != "Z"


def _pids(out: Path) -> dict:
    return {n: int((out / "logs" / f"{n}.pid").read_text()) for n in NODES if (out / "logs" / f"{n}.pid").exists()}


def _wait_dead(pids, timeout_s: float) -> list:
    t_end = time.monotonic() + timeout_s
    while time.monotonic() < t_end and any(_alive(p) for p in pids):
        time.sleep(0.1)
    return [p for p in pids if _alive(p)]


# ---------------------------------------------------------------------------------------------
# case 1: SIGTERM / SIGHUP stop the run like Ctrl-C; the run keeps its domain and its directory
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGHUP], ids=["SIGTERM", "SIGHUP"])
def test_sigterm_sighup_stop_orni_run_like_ctrl_c(tmp_path, venv_prefix, ros_env, sig):
    sc = write_scenario(tmp_path, duration_s=120.0)
    out = tmp_path / "run"
    env = _own_domain(ros_env)
    proc = _orni(venv_prefix, ["run", sc, "-o", out, "--no-viewer", "--no-report", "--json"], env)
    try:
        wait_log(out / "logs" / "plant.log", "controller matched: running", timeout_s=120)
        # while it runs, its domain and its directory are its own: one line each, exit 2
        r = orni_run(venv_prefix, [sc, "-o", tmp_path / "other"], {**ros_env, "ROS_DOMAIN_ID": _domain_of(out)},
                     timeout=60)
        assert r.returncode == 2 and len(_errors(r.stderr)) == 1, r.stderr
        assert "another orni run (pid " in r.stderr and not (tmp_path / "other").exists(), r.stderr
        r = orni_run(venv_prefix, [sc, "-o", out], env, timeout=60)
        assert r.returncode == 2 and len(_errors(r.stderr)) == 1, r.stderr
        assert f"-o {out}: another orni run (pid {proc.pid}) is writing this directory" in r.stderr, r.stderr
        pids = _pids(out)
        assert set(pids) == set(NODES)
        time.sleep(0.5)
        t0 = time.monotonic()
        proc.send_signal(sig)
        so, se = proc.communicate(timeout=90)
        took = time.monotonic() - t0
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 128 + sig, se
    assert _errors(se) == [f"orni run: error: stopped by {sig.name}"], se
    assert "Traceback" not in se and took < 60
    assert _wait_dead(pids.values(), 5.0) == [], "orphans left"     # every node stopped, none orphaned
    j = json.loads(so)                            # the summary and the metrics are written
    assert j["exit_status"] == 128 + sig and j["error"] == f"stopped by {sig.name}"
    assert json.loads((out / "metrics.json").read_text())["exit_status"] == 128 + sig
    assert j["metrics"]["rms_tracking_error_radps"] is not None and j["metrics_source"]
    for n in ("plant", "pilot", "mrac", "recorder"):       # stopped in order, each with SIGINT
        assert j["nodes"][n]["stopped_by"] == "SIGINT" and j["nodes"][n]["exit_status"] == 130, j["nodes"]
    from orni.recording.mcap_reader import read_recording

    rec = read_recording(out / "run.mcap")        # finished (footer, summary): readable as it is
    n = rec.counts["/orni/state"]
    st, _ = load_run(out)
    assert 20 < n <= len(st["step"]) and list(rec.series("/orni/state")["step"]) == list(range(n))


def _domain_of(out: Path) -> str:
    """The ROS_DOMAIN_ID a running run claimed (its plant's environment)."""
    env = Path(f"/proc/{_pids(out)['plant']}/environ").read_bytes().split(b"\0")
    return next(e.split(b"=", 1)[1].decode() for e in env if e.startswith(b"ROS_DOMAIN_ID="))


def test_sigkill_of_orni_run_leaves_no_orphan(tmp_path, venv_prefix, ros_env):
    """SIGKILL cannot be handled: the nodes die with their parent (a parent-death SIGTERM) and the
    recorder still finishes the file."""
    sc = write_scenario(tmp_path, duration_s=120.0)
    out = tmp_path / "run"
    proc = _orni(venv_prefix, ["run", sc, "-o", out, "--no-viewer", "--no-report"], _own_domain(ros_env))
    try:
        wait_log(out / "logs" / "plant.log", "controller matched: running", timeout_s=120)
        time.sleep(0.5)
        pids = _pids(out)
        assert set(pids) == set(NODES)
        proc.send_signal(signal.SIGKILL)
        proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == -signal.SIGKILL
    left = _wait_dead(pids.values(), 20.0)
    assert left == [], f"orphans: {[n for n, p in pids.items() if p in left]}"
    for n in NODES:                               # each stopped as on SIGTERM: its exit line is there
        log = (out / "logs" / f"{n}.log").read_text()
        assert "Traceback" not in log, log
    from orni.recording.mcap_reader import read_recording

    rec = read_recording(out / "run.mcap")        # finished by the recorder's own SIGTERM handling
    n = rec.counts["/orni/state"]
    assert n > 20 and list(rec.series("/orni/state")["step"]) == list(range(n))


# ---------------------------------------------------------------------------------------------
# case 2: run directories never collide
# ---------------------------------------------------------------------------------------------
def test_two_runs_in_the_same_second_never_share_a_directory(tmp_path, venv_prefix, ros_env):
    sc = write_scenario(tmp_path, duration_s=0.5)
    runs = tmp_path / "runs"
    now = _dt.datetime.now()
    earlier = []
    for s in range(120):          # an earlier run in every second of the next two minutes
        d = runs / f"{(now + _dt.timedelta(seconds=s)).strftime('%Y%m%d-%H%M%S')}-short"
        d.mkdir(parents=True)
        (d / "params.yaml").write_text("an earlier run\n")
        earlier.append(d)
    env = _own_domain(ros_env)
    procs = [_orni(venv_prefix, ["run", sc, "--no-record", "--no-viewer", "--no-report", "--json"], env, cwd=tmp_path)
             for _ in range(2)]
    res = [p.communicate(timeout=180) for p in procs]
    outs = []
    for p, (so, se) in zip(procs, res):
        assert p.returncode == 0, se
        outs.append(Path(json.loads(so)["output_dir"]))
    assert outs[0] != outs[1] and all(o.parent == runs for o in outs)
    assert all(re.search(r"-short-[23]$", o.name) for o in outs), outs
    for o in outs:
        assert json.loads((o / "metrics.json").read_text())["exit_status"] == 0 and (o / "state.npz").is_file()
    assert all((d / "params.yaml").read_text() == "an earlier run\n" for d in earlier)   # untouched
    assert sorted(p.name for p in earlier[0].iterdir()) == ["params.yaml"]


# ---------------------------------------------------------------------------------------------
# case 3: lockstep start-up; a lockstep run that may differ from batch is never a clean success
# ---------------------------------------------------------------------------------------------
def test_lockstep_plant_waits_for_the_first_answer(tmp_path, ros_env):
    """State 0 waits for its answer up to startup_timeout_s, not command_timeout_s (no failsafe at
    t = 0), and is published again every second meanwhile."""
    first = []            # wall time state 0 first came: the "controller" answers it 1.6 s later

    def policy(k):
        if k == 0:
            first.append(first[0] if first else time.monotonic())
            if time.monotonic() - first[0] < 1.6:
                return None
        return (0.02, 0.0)

    fc = FakeController(policy)
    sc = write_scenario(tmp_path, duration_s=0.1)
    plant = start("orni_sim", "plant", {"scenario": str(sc), "min_state_subscribers": 1, "command_timeout_s": 0.2,
                                        "result_file": str(tmp_path / "state.npz")}, ros_env, tmp_path / "plant.log")
    rc = fly(fc, plant)
    log = (tmp_path / "plant.log").read_text()
    assert rc == 0 and "failsafe: no valid tail command" not in log, log
    from orni_sim.ros.wire import load_series

    meta, st = load_series(tmp_path / "state.npz")
    assert meta["commands_late"] == 0 and meta["failsafe_steps"] == 0 and len(st["step"]) == 21
    assert meta["first_answer_wait_s"] >= 1.0
    steps = [int(m.step) for m in fc.states]
    assert steps.count(0) >= 2 and sorted(set(steps)) == list(range(21))   # state 0 published again


def test_lockstep_run_that_is_not_clean_exits_4(tmp_path, venv_prefix, ros_env):
    """A late tail command in lockstep: one line naming it, exit 4, the metrics still written."""
    sc = write_scenario(tmp_path, duration_s=1.0)
    r = orni_run(venv_prefix, [sc, "-o", tmp_path / "o", "--no-record", "--no-viewer", "--no-report", "--json",
                               "-p", "plant:command_timeout_s:=0.000001", "-p", "plant:failsafe_action:=continue"],
                 _own_domain(ros_env), timeout=180)
    assert r.returncode == 4, r.stderr
    errs = _errors(r.stderr)
    assert len(errs) == 1 and errs[0].startswith("orni run: error: lockstep run not clean (late tail commands "), r.stderr
    j = json.loads(r.stdout)
    assert j["exit_status"] == 4 and j["lockstep_faults"]["late tail commands"] == j["plant"]["commands_late"] > 0
    assert j["metrics"]["diverged"] is False and (tmp_path / "o" / "metrics.json").is_file()


# ---------------------------------------------------------------------------------------------
# case 4: a shared ROS_DOMAIN_ID
# ---------------------------------------------------------------------------------------------
def test_orni_nodes_on_the_domain_refuse_a_run(tmp_path, venv_prefix, ros_env):
    sc = write_scenario(tmp_path, duration_s=1.0)
    idle = start("orni_sim", "plant", {"scenario": str(sc), "startup_timeout_s": 300.0}, ros_env,
                 tmp_path / "idle.log")                         # started by hand, waiting for a controller
    try:
        wait_log(tmp_path / "idle.log", "waiting for the controller", idle, timeout_s=60)
        r = orni_run(venv_prefix, [sc, "-o", tmp_path / "o"], ros_env, timeout=60)
    finally:
        stop(idle)
    assert r.returncode == 2, r.stderr
    errs = _errors(r.stderr)
    assert len(errs) == 1 and f"ROS_DOMAIN_ID={ros_env['ROS_DOMAIN_ID']}: orni nodes already on this domain: " \
                               "/plant;" in errs[0] and "--allow-shared-domain" in errs[0], r.stderr
    assert not (tmp_path / "o").exists()


def test_two_runs_forced_onto_one_domain_stay_apart(tmp_path, venv_prefix, ros_env):
    """--allow-shared-domain: both runs on one domain at once; each node takes only its run's
    messages (run_id) and counts the other's, so each result is the batch run's, bit for bit."""
    from orni.lanes import run_scenario
    from orni.launch import claim_domain_id

    sc = write_scenario(tmp_path, duration_s=2.0)
    env = {**ros_env, "ROS_DOMAIN_ID": str(claim_domain_id())}
    procs = {}
    for n in ("a", "b"):
        procs[n] = _orni(venv_prefix, ["run", sc, "-o", tmp_path / n, "--no-viewer", "--no-report", "--json",
                                       "--allow-shared-domain"], env)
        time.sleep(1.0)
    res = {n: p.communicate(timeout=240) for n, p in procs.items()}
    S = run_scenario(sc).series
    foreign = 0
    js = {}
    for n, (so, se) in res.items():
        assert procs[n].returncode == 0, se
        js[n] = j = json.loads(so)
        st, cs = load_run(tmp_path / n)
        assert np.all(st["run_id"] == j["run_id"]) and np.all(cs["run_id"] == j["run_id"])
        assert_bit_identical_to_batch(S, st, cs)
        foreign += sum(j["foreign_messages"].values())
    assert js["a"]["run_id"] != js["b"]["run_id"]
    assert foreign > 0                      # they did hear each other, and ignored it
    for n in ("a", "b"):                    # each recording holds its own run only
        from orni.recording.mcap_reader import read_recording

        rec = read_recording(tmp_path / n / "run.mcap")
        for t in ("/orni/state", "/orni/tail_cmd", "/orni/controller_status", "/orni/pilot_cmd"):
            assert np.all(rec.series(t)["run_id"] == js[n]["run_id"]), (n, t)
        assert list(rec.series("/orni/state")["step"]) == list(range(401))


# ---------------------------------------------------------------------------------------------
# cases 5 and 6: -p checked before anything starts
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("p,needle", [
    ("pilot:amplitude_radps:=abc", "-p pilot:amplitude_radps: 'pilot.amplitude_radps': must be a number, got str 'abc'"),
    ("pilot:amplitude_radps:=-1e9", "'pilot.amplitude_radps': -1000000000.0 out of range: must be >= -5.0"),
    ("plant:bogus:=1", "-p plant:bogus: unknown parameter of node 'plant' (known: run_spec, "),
    ("mrac:pilot_timeout_s:=soon", "node 'mrac' parameters: 'pilot_timeout_s': must be a number"),
    ("plant:command_timeout_s:=-1", "'command_timeout_s': -1.0 out of range"),
    ("pilot:lookahead_steps:=1.5", "'lookahead_steps': must be an integer"),
    ("pilot:command:=step", "'command': comes from the scenario under orni run"),
    ("plant:run_id:=7", "-p plant:run_id: set by orni run"),
    ("plant:duration_s:=0", "'duration_s': 0.0 out of range"),
])
def test_bad_p_refused_before_anything_starts(tmp_path, venv_prefix, ros_env, p, needle):
    sc = write_scenario(tmp_path)
    r = subprocess.run([str(venv_prefix / "bin" / "orni"), "run", str(sc), "-p", p], capture_output=True, text=True,
                       env=_own_domain(ros_env), cwd=tmp_path, timeout=120)
    assert r.returncode == 2, r.stderr
    lines = nonblank(r.stderr)
    assert len(lines) == 1 and lines[0].startswith("orni run: error: -p ") and needle in lines[0], r.stderr
    assert not (tmp_path / "runs").exists()           # nothing started, no run directory


# ---------------------------------------------------------------------------------------------
# case 7: orni replay --wait-subscribers says what it waits for, and takes a topic list
# ---------------------------------------------------------------------------------------------
def test_replay_waits_for_the_topics_it_is_given(tmp_path, venv_prefix, ros_env):
    from synthetic_msgs import write_synthetic_recording

    mcap = tmp_path / "syn.mcap"
    write_synthetic_recording(mcap, 200)
    w = StateWatcher()                                  # a subscriber on /orni/state only
    try:
        p = _orni(venv_prefix, ["replay", mcap, "--rate", "0", "--wait-subscribers", "1",
                                "--wait-topics", "/orni/state"], ros_env)
        assert w.spin_until(lambda: p.poll() is not None, timeout_s=60)
        so, se = p.communicate(timeout=10)
        assert p.returncode == 0, se
        assert "orni replay: waiting up to 30 s for 1 subscriber(s) on /orni/state" in se, se
        assert w.spin_until(lambda: len(w.states) >= 200, timeout_s=10)
        assert [int(m.step) for m in w.states] == list(range(200))
        # without --wait-topics it waits for every /orni topic, and says which ones lack a subscriber
        p = _orni(venv_prefix, ["replay", mcap, "--rate", "0", "--wait-subscribers", "1", "--wait-timeout-s", "2"],
                  ros_env)
        assert w.spin_until(lambda: p.poll() is not None, timeout_s=60)
        so, se = p.communicate(timeout=10)
    finally:
        w.close()
    assert p.returncode == 2, se
    errs = _errors(se)
    assert len(errs) == 1 and "fewer than 1 subscriber(s): " in errs[0], se
    named = errs[0].split("subscriber(s): ")[1]
    assert "/orni/tail_cmd (0)" in named and "/orni/pilot_cmd (0)" in named and "/orni/state" not in named, se
