"""SIL faults: the controller killed mid-run (failsafe, flagged in State, run ends as configured;
a restarted controller takes over), bad tail commands (rejected, counted, last valid held), the
set_failure service (State.failures changes at run time), and a real-time run."""
from __future__ import annotations

import math
import signal

import numpy as np
import pytest

from sil_util import FakeController, StateWatcher, orni_run, start, stop, wait_log, write_scenario


def _load(path):
    from orni_sim.ros.wire import load_series

    return load_series(path)


def test_controller_killed_failsafe_ends_run(tmp_path, ros_env):
    sc = write_scenario(tmp_path, duration_s=30.0)
    common = {"scenario": str(sc)}
    pilot = start("orni_control", "pilot", common, ros_env, tmp_path / "pilot.log")
    mrac = start("orni_control", "mrac", common, ros_env, tmp_path / "mrac.log")
    plant = start("orni_sim", "plant", {**common, "command_timeout_s": 0.3, "failsafe_action": "end",
                                         "failsafe_end_after_s": 0.5, "failsafe_command": "hold",
                                         "result_file": str(tmp_path / "state.npz")}, ros_env, tmp_path / "plant.log")
    try:
        wait_log(tmp_path / "plant.log", "controller matched: running", plant)
        import time
        time.sleep(1.0)
        mrac.send_signal(signal.SIGKILL)
        rc = plant.wait(60)
    finally:
        for p in (plant, mrac, pilot):
            stop(p)
    log = (tmp_path / "plant.log").read_text()
    assert rc == 3, log
    errs = [ln for ln in log.splitlines() if "error" in ln]
    assert len(errs) == 1 and errs[0].startswith("plant: error: failsafe:") and "failsafe_action=end" in errs[0], log
    assert "Traceback" not in log
    meta, st = _load(tmp_path / "state.npz")
    fs = st["failsafe_active"]
    k0 = int(np.argmax(fs))                     # first state published in failsafe
    assert fs[k0] and not fs[:k0].any() and fs[k0:].all()
    assert 20 < k0 < 5000                       # killed mid-run, well before the 30 s end
    assert meta["ended_by"] == "failsafe" and meta["exit_status"] == 3
    # ended after failsafe_end_after_s = 0.5 s of sim time in failsafe (100 steps of 5 ms)
    t_fs = st["sim_time_s"][k0 - 1]             # failsafe entered while waiting on this state's answer
    assert st["sim_time_s"][-1] - t_fs == pytest.approx(0.5, abs=0.0051)
    late = st["commands_late"]
    assert late[k0 - 1] == 0 and late[-1] == len(st["step"]) - k0 and late[-1] >= 100
    # 'hold': the tail keeps the last command the controller sent
    held = st["tail_pitch_applied_rad"][k0 - 1:]
    assert np.all(held[1:] == held[1]) and math.isfinite(held[1])


def test_controller_restarted_takes_over(tmp_path, ros_env):
    # 4 s of sim (800 steps, ~0.5 s of lockstep wall time at ~0.6 ms/step): the controller is killed
    # once 20 states have flown, while the run is flying (a longer run can diverge after the restart:
    # the new controller starts from rest)
    sc = write_scenario(tmp_path, duration_s=4.0)
    common = {"scenario": str(sc)}
    watch = StateWatcher()
    pilot = start("orni_control", "pilot", common, ros_env, tmp_path / "pilot.log")
    mrac = start("orni_control", "mrac", common, ros_env, tmp_path / "mrac.log")
    plant = start("orni_sim", "plant", {**common, "command_timeout_s": 0.3, "failsafe_action": "continue",
                                         "failsafe_step_wait_s": 0.1, "min_state_subscribers": 3,
                                         "result_file": str(tmp_path / "state.npz")}, ros_env, tmp_path / "plant.log")
    mrac2 = None
    try:
        # killed once the run is flying (lockstep: state 0 may wait for the controller's start-up)
        assert watch.spin_until(lambda: len(watch.states) >= 20 or plant.poll() is not None, timeout_s=60)
        mrac.send_signal(signal.SIGKILL)
        wait_log(tmp_path / "plant.log", "failsafe: no valid tail command", plant, timeout_s=10)
        mrac2 = start("orni_control", "mrac", common, ros_env, tmp_path / "mrac2.log")
        rc = plant.wait(120)
    finally:
        for p in (plant, mrac, pilot) + ((mrac2,) if mrac2 else ()):
            stop(p)
        watch.close()
    log = (tmp_path / "plant.log").read_text()
    assert rc == 0, log
    assert "failsafe cleared" in log
    meta, st = _load(tmp_path / "state.npz")
    assert meta["ended_by"] == "end of scenario" and len(st["step"]) == 801
    fs = st["failsafe_active"].astype(int)
    assert np.count_nonzero(np.diff(fs) == 1) == 1 and np.count_nonzero(np.diff(fs) == -1) == 1  # on once, off once
    assert not fs[-1] and st["commands_late"][-1] == meta["failsafe_steps"] > 0


def _plant_alone(tmp_path, ros_env, **kw):
    sc = write_scenario(tmp_path, duration_s=kw.pop("duration_s", 0.2))
    # no pilot: nobody subscribes /clock
    p = {"scenario": str(sc), "min_state_subscribers": 1, "min_clock_subscribers": 0,
         "result_file": str(tmp_path / "state.npz"), **kw}
    return start("orni_sim", "plant", p, ros_env, tmp_path / "plant.log")


def test_bad_tail_commands_rejected_and_counted(tmp_path, ros_env):
    bad = {10: (math.nan, 0.0), 11: (math.inf, 0.0), 12: (5.0, 0.0), 13: (0.1, math.nan),
           14: (-math.inf, 0.0), 15: (0.1, 2.0), 16: (-1.6, 0.0)}

    def policy(k):
        if k in bad:
            return bad[k]
        return (0.02 + 0.001 * k, 0.0)

    fc = FakeController(policy)
    plant = _plant_alone(tmp_path, ros_env)
    try:
        assert fc.spin_until(lambda: plant.poll() is not None, timeout_s=60)
    finally:
        stop(plant)
        fc.close()
    log = (tmp_path / "plant.log").read_text()
    assert plant.returncode == 0, log
    _, st = _load(tmp_path / "state.npz")
    applied, rej = st["tail_pitch_applied_rad"], st["commands_rejected"]
    assert len(applied) == 41
    # State k+1 shows the command applied over step k -> k+1
    assert applied[10] == pytest.approx(0.029) and applied[10] == 0.02 + 0.001 * 9
    for k in bad:
        assert applied[k + 1] == 0.02 + 0.001 * 9, k          # the last valid command is held
    assert applied[18] == 0.02 + 0.001 * 17                    # then valid commands apply again
    assert list(rej[10:19]) == [0, 1, 2, 3, 4, 5, 6, 7, 7]
    assert rej[-1] == len(bad) and st["commands_late"][-1] == 0 and not st["failsafe_active"].any()
    assert np.all(np.isfinite(applied)) and np.all(st["tail_roll_applied_rad"] == 0.0)


def test_set_failure_service_changes_state_failures(tmp_path, ros_env):
    fc = FakeController(lambda k: (0.05, 0.0))
    plant = _plant_alone(tmp_path, ros_env, duration_s=1.0)
    try:
        assert fc.spin_until(lambda: len(fc.states) >= 5, timeout_s=60)
        r1 = fc.set_failure(cm_alpha_scale=0.25)
        n1 = len(fc.states)
        assert fc.spin_until(lambda: len(fc.states) >= n1 + 5)
        r2 = fc.set_failure(tail_effectiveness=0.5)
        n2 = len(fc.states)
        assert fc.spin_until(lambda: len(fc.states) >= n2 + 5)
        r3 = fc.set_failure(cm_alpha_scale=20.0)                 # refused, nothing changes
        r4 = fc.set_failure(clear=True)
        n4 = len(fc.states)
        assert fc.spin_until(lambda: plant.poll() is not None, timeout_s=60)
    finally:
        stop(plant)
        fc.close()
    assert r1.success and r1.active.cm_alpha_scale == 0.25 and r1.active.tail_effectiveness == 1.0
    assert r2.success and r2.active.cm_alpha_scale == 0.25 and r2.active.tail_effectiveness == 0.5
    assert not r3.success and "cm_alpha_scale" in r3.message and r3.active.cm_alpha_scale == 0.25
    assert r4.success and r4.active.cm_alpha_scale == 1.0 and r4.active.tail_effectiveness == 1.0
    cma = np.array([s.failures.cm_alpha_scale for s in fc.states])
    te = np.array([s.failures.tail_effectiveness for s in fc.states])
    # default scenario failure: Cm_alpha x 0.5 from t = 0; then each change shows in the next states
    assert cma[0] == 0.5 and te[0] == 1.0
    assert cma[n1 + 1] == 0.25 and te[n1 + 1] == 1.0
    assert cma[n2 + 1] == 0.25 and te[n2 + 1] == 0.5
    assert cma[n4 + 1] == 1.0 and te[n4 + 1] == 1.0
    # each value sequence changes exactly where the service said (monotone steps, no flicker)
    assert np.count_nonzero(np.diff(cma)) == 2 and np.count_nonzero(np.diff(te)) == 2
    assert len(fc.states) == 201


def test_realtime_run_is_paced_by_the_wall_clock(tmp_path, venv_prefix, ros_env):
    sc = write_scenario(tmp_path, duration_s=2.0)
    r = orni_run(venv_prefix, [sc, "-o", tmp_path / "rt", "--timing", "realtime", "--json", "--no-viewer",
                               "--no-record"], ros_env)
    assert r.returncode == 0, r.stderr
    import json
    j = json.loads(r.stdout)
    pm = j["plant"]
    assert pm["timing"] == "realtime" and pm["steps"] == 400 and pm["ended_by"] == "end of scenario"
    assert 1.95 <= pm["wall_time_s"] <= 3.0           # 2 s of sim time took about 2 s of wall time
    assert pm["period_jitter_ms"]["p50"] is not None and pm["latency_ms"]["p50"] is not None
    _, st = _load(tmp_path / "rt" / "state.npz")
    ticks = st["rt.tick_wall_s"]
    assert len(ticks) == 401 and np.median(np.diff(ticks)) == pytest.approx(0.005, abs=0.0005)
    assert j["metrics"]["diverged"] is False


def test_orni_run_node_crash_named_recording_kept(tmp_path, venv_prefix, ros_env):
    """`orni run`: the mrac node killed mid-run -> one error line naming it, exit 1, and the
    recording finished (readable) with the states up to the crash."""
    import subprocess
    import time

    sc = write_scenario(tmp_path, duration_s=30.0)
    out = tmp_path / "run"
    proc = subprocess.Popen([str(venv_prefix / "bin" / "orni"), "run", str(sc), "-o", str(out), "--no-viewer"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ros_env)
    try:
        wait_log(out / "logs" / "plant.log", "controller matched: running", timeout_s=60)
        time.sleep(1.0)
        pid = int((out / "logs" / "mrac.pid").read_text())
        import os
        os.kill(pid, signal.SIGKILL)
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 1, err
    errs = [ln for ln in err.splitlines() if ": error: " in ln]
    assert len(errs) == 1 and errs[0].startswith("orni run: error: node 'mrac' was killed by SIGKILL"), err
    assert "Traceback" not in err
    from orni.recording.mcap_reader import read_recording

    rec = read_recording(out / "run.mcap")                    # finished: footer and summary present
    n = rec.counts["/orni/state"]
    # what the killed mrac had not yet delivered to the (lagging) recorder is lost with it
    assert 50 < n < 6001 and 0 < rec.counts.get("/orni/controller_status", 0) <= n
    assert list(rec.series("/orni/state")["step"]) == list(range(n))   # every state up to the stop, in order
    import json
    j = json.loads((out / "metrics.json").read_text())
    # the recorder was stopped with SIGINT: it finished its file and exited 128 + 2
    assert j["exit_status"] == 1 and j["nodes"]["recorder"]["exit_status"] == 130 and "mrac" in j["error"]
