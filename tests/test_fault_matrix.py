"""The fault matrix (issue 7): each fault is injected and the outcome docs/faults.md "The matrix"
table documents is asserted -- what the stack does, and whether data is lost.

Complements tests/test_sil_faults.py and tests/test_sil_config.py (which already cover: the mrac
node killed -> failsafe ends the run; a restarted controller takes over; NaN / inf / out-of-range
tail commands rejected and counted; bad node parameters; a node crash under `orni run`).  Here:

* controller killed and restarted mid-run **with the recorder running**: no state lost anywhere;
* pilot node killed: under `orni run` (run stopped, node named, recording kept) and with the nodes
  alone (mrac holds the last pilot command, counts fallbacks, the run ends normally);
* recorder killed: SIGTERM -> a finished file with every state; SIGKILL -> an unfinished file that
  `orni replay` / `orni report` refuse in one line and `orni mcap recover` restores but for at most
  one chunk (1 s of sim time);
* a burst of dropped commands (failsafe, then recovery), delayed commands (transparent), a command
  for a step that does not exist, and tail commands just outside the accepted range;
* NaN / inf in a PilotCommand (rejected by the mrac node, the last pilot command held) and in
  SetFailure requests (NaN = unchanged; inf refused);
* scenario files with every kind of wrong value, corrupted config files (ORNI_CONFIG_DIR), a non-MCAP
  and a truncated MCAP given to `orni replay` and `orni report`: one line naming the key, non-zero exit;
* two `orni run` at once on two ROS_DOMAIN_IDs: each recording holds only its own run.

Short scenarios (1-2.5 s of sim time); the ROS_DOMAIN_ID of this test run (tests/conftest.py), and
for the two-domain test a second one claimed with the same lock files (orni.launch.claim_domain_id).
"""
from __future__ import annotations

import copy
import json
import math
import os
import signal
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from sil_util import SHORT, FakeController, StateWatcher, exe, nonblank, start, stop, wait_log, write_scenario


def _errors(text: str) -> list:
    return [ln for ln in nonblank(text) if ": error: " in ln]


def _load_npz(path):
    from orni_sim.ros.wire import load_series

    return load_series(path)


def _start_recorder(out: Path, env: dict, log: Path, ready: Path) -> subprocess.Popen:
    fh = open(log, "w")
    p = subprocess.Popen([exe("orni", "recorder"), "-o", str(out), "--ready-file", str(ready)], stdout=fh,
                         stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, env=env, start_new_session=True)
    t_end = time.monotonic() + 30
    while not ready.exists() and p.poll() is None and time.monotonic() < t_end:
        time.sleep(0.05)
    assert ready.exists(), f"recorder did not start: {log.read_text(errors='replace')}"
    return p


class ScriptedController(FakeController):
    """A stand-in controller answering State k with ``script(k) -> list of (step, it_rad, roll_rad,
    delay_s)`` (an empty list: no answer), publishing each after its wall delay.  ``pause_at``: State
    ``pause_at`` is kept unanswered until :meth:`resume` (the plant then waits, in lockstep)."""

    def __init__(self, script, pause_at=None):
        super().__init__(lambda k: None)
        self.script = script
        self.pause_at = pause_at
        self.paused = None
        self.due = []

    def _on_state(self, msg):
        self.states.append(msg)
        k = int(msg.step)
        if k == self.pause_at and self.paused is None:
            self.paused = msg
            return
        self._answer(msg)

    def _answer(self, msg):
        now = time.monotonic()
        for step, it, roll, delay in self.script(int(msg.step)):
            self.due.append((now + delay, step, msg.header.stamp, it, roll))
        self._flush()

    def _flush(self):
        now = time.monotonic()
        keep = []
        for item in self.due:
            if item[0] <= now:
                c = self._TC()
                c.header.stamp, c.step = item[2], item[1]
                c.tail_pitch_rad, c.tail_roll_rad = float(item[3]), float(item[4])
                self.pub.publish(c)
            else:
                keep.append(item)
        self.due = keep

    def resume(self):
        msg, self.paused, self.pause_at = self.paused, False, None
        self._answer(msg)

    def spin_until(self, cond, timeout_s=60.0):
        t_end = time.monotonic() + timeout_s
        while not cond() and time.monotonic() < t_end:
            self.ex.spin_once(timeout_sec=0.002)
            self._flush()
        return cond()


class FakePilot:
    """A stand-in pilot node: answers State k with PilotCommand k = ``policy(k)`` (FLU rad/s, any
    float, NaN included); also a client of /orni/plant/set_failure (via an inner FakeController's
    client, which never publishes tail commands)."""

    def __init__(self, policy):
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor

        from orni_msgs.msg import PilotCommand, State
        from orni_msgs.srv import SetFailure
        from orni_sim.ros import runner as C
        from orni_sim.ros import topics as T

        self.ctx = Context()
        rclpy.init(context=self.ctx)
        self.node = rclpy.create_node("fake_pilot", context=self.ctx)
        self.ex = SingleThreadedExecutor(context=self.ctx)
        self.ex.add_node(self.node)
        self.policy, self.states, self._PC, self._Srv = policy, [], PilotCommand, SetFailure
        self.pub = self.node.create_publisher(PilotCommand, T.TOPIC_PILOT_CMD, T.qos_reliable())
        self.sub = self.node.create_subscription(State, T.TOPIC_STATE, self._on_state, T.qos_reliable())
        self.cli = self.node.create_client(SetFailure, T.SRV_SET_FAILURE)

    def _on_state(self, msg):
        self.states.append(msg)
        c = self._PC()
        c.header.stamp, c.step = msg.header.stamp, msg.step
        c.pitch_rate_cmd_flu_radps = float(self.policy(int(msg.step)))
        self.pub.publish(c)

    set_failure = FakeController.set_failure
    spin_until = FakeController.spin_until
    close = FakeController.close


# =============================================================================================
# 1. controller killed, then restarted, mid-run -- with the recorder running
# =============================================================================================
def test_controller_killed_and_restarted_no_state_lost(tmp_path, ros_env):
    # 10 s of sim (2000 steps, ~1.5 s of lockstep wall time): still flying when the mrac is killed
    sc = write_scenario(tmp_path, duration_s=10.0)
    common = {"scenario": str(sc)}
    rec = _start_recorder(tmp_path / "run.mcap", ros_env, tmp_path / "recorder.log", tmp_path / "ready")
    # the start-up gating orni run uses: mrac and pilot subscribe to /orni/state only once the
    # recorder (and the plant / mrac) are matched on what they publish
    gate = {"min_cmd_subscribers": 2, "min_status_subscribers": 1}
    pilot = start("orni_control", "pilot", {**common, "min_cmd_subscribers": 2}, ros_env, tmp_path / "pilot.log")
    mrac = start("orni_control", "mrac", {**common, **gate}, ros_env, tmp_path / "mrac.log")
    # command_timeout_s 1.0: the restarted controller then has 8 s of flight in which a sub-second
    # stall of a freshly started process on a loaded CI machine must not count as a second failsafe
    plant = start("orni_sim", "plant", {**common, "command_timeout_s": 1.0, "failsafe_action": "continue",
                                         "failsafe_step_wait_s": 0.06, "min_state_subscribers": 3,
                                         "min_clock_subscribers": 1, "startup_settle_s": 1.0, "result_file": str(tmp_path / "state.npz")},
                  ros_env, tmp_path / "plant.log")
    mrac2 = None
    try:
        wait_log(tmp_path / "plant.log", "controller matched: running", plant)
        time.sleep(0.15)
        mrac.send_signal(signal.SIGKILL)
        wait_log(tmp_path / "plant.log", "failsafe: no valid tail command", plant, timeout_s=10)
        mrac2 = start("orni_control", "mrac", {**common, **gate}, ros_env, tmp_path / "mrac2.log")
        rc = plant.wait(120)
    finally:
        for p in (plant, pilot, mrac) + ((mrac2,) if mrac2 else ()):
            stop(p)
        rc_rec = stop(rec)
    log = (tmp_path / "plant.log").read_text()
    assert rc == 0 and "failsafe cleared" in log, log
    meta, st = _load_npz(tmp_path / "state.npz")
    assert meta["ended_by"] == "end of scenario" and len(st["step"]) == 2001
    fs = st["failsafe_active"].astype(int)
    k_on, k_off = int(np.argmax(np.diff(fs) == 1)) + 1, int(np.argmax(np.diff(fs) == -1)) + 1
    assert np.count_nonzero(np.diff(fs) == 1) == 1 and np.count_nonzero(np.diff(fs) == -1) == 1
    assert 0 < k_on < k_off < 2000 and st["commands_late"][-1] == meta["failsafe_steps"] >= k_off - k_on
    # the tail held the last command during the gap ('hold')
    held = st["tail_pitch_applied_rad"][k_on:k_off]
    assert np.all(held == held[0]) and math.isfinite(held[0])
    # data: the recording holds every state the plant published, in order, bit for bit
    from orni.recording.mcap_reader import read_recording

    assert rc_rec == 130                       # stopped by SIGINT: the file finished, exit 128 + 2
    recd = read_recording(tmp_path / "run.mcap")
    s = recd.series("/orni/state")
    assert recd.counts["/orni/state"] == 2001 and list(s["step"]) == list(range(2001))
    assert np.array_equal(s["tail_pitch_applied_rad"], st["tail_pitch_applied_rad"])
    assert np.array_equal(s["failsafe_active"].astype(bool), st["failsafe_active"].astype(bool))
    # ControllerStatus: every answer of the killed controller but possibly its last is recorded (the failsafe began while
    # the plant waited on state k_on - 1; startup_settle_s gives DDS 1 s to match the recorder with
    # the controller before state 0); each status belongs to a published state, none twice.
    # The RESTARTED controller's status reaches the recorder only once the recorder has matched its
    # new publisher (volatile QoS; the plant does not wait for that), so some of it may be missing;
    # and it may answer states still flown in failsafe (its status is out before its TailCommand
    # publisher has matched the plant) -- both documented in docs/faults.md.
    ss = recd.series("/orni/controller_status")
    t_status = np.round(ss["header.stamp.sec"] + 1e-9 * ss["header.stamp.nanosec"], 6)
    t_state = np.round(st["sim_time_s"], 6)
    # (the killed controller publishes its status after its TailCommand: a SIGKILL between the two
    # loses that one status -- at most one)
    assert k_on - 2 <= int(np.count_nonzero(t_status < t_state[k_on - 1])) <= k_on - 1
    assert len(np.unique(t_status)) == len(t_status) and set(t_status) <= set(t_state)


# =============================================================================================
# 2. pilot node killed
# =============================================================================================
def test_pilot_killed_under_orni_run_stops_the_run_and_keeps_the_recording(tmp_path, venv_prefix, ros_env):
    sc = write_scenario(tmp_path, duration_s=30.0)
    out = tmp_path / "run"
    proc = subprocess.Popen([str(venv_prefix / "bin" / "orni"), "run", str(sc), "-o", str(out), "--no-viewer",
                             "--no-report"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ros_env)
    try:
        wait_log(out / "logs" / "plant.log", "controller matched: running", timeout_s=60)
        time.sleep(0.8)
        os.kill(int((out / "logs" / "pilot.pid").read_text()), signal.SIGKILL)
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 1, err
    errs = _errors(err)
    assert len(errs) == 1 and errs[0].startswith("orni run: error: node 'pilot' was killed by SIGKILL"), err
    assert "Traceback" not in err
    from orni.recording.mcap_reader import read_recording

    rec = read_recording(out / "run.mcap")                    # finished, readable
    s = rec.series("/orni/state")
    n = rec.counts["/orni/state"]
    assert 50 < n < 6001 and list(s["step"]) == list(range(n))
    meta, st = _load_npz(out / "state.npz")
    assert len(st["step"]) >= n and np.array_equal(st["sim_time_s"][:n], s["sim_time_s"])
    j = json.loads((out / "metrics.json").read_text())
    # the recorder, stopped by SIGINT, finished its file and exited 128 + 2
    assert j["exit_status"] == 1 and "pilot" in j["error"] and j["nodes"]["recorder"]["exit_status"] == 130


_Watcher = StateWatcher


def test_pilot_killed_nodes_alone_mrac_holds_last_pilot_command(tmp_path, ros_env):
    # 3 s: the pilot publishes up to 200 steps ahead of the plant, so the mrac runs out of commands
    # up to 1 s of sim time after the kill
    sc = write_scenario(tmp_path, duration_s=3.0,
                        pilot={"type": "step", "amplitude_radps": 0.05, "start_s": 0.1})
    common = {"scenario": str(sc)}
    w = _Watcher()
    pilot = start("orni_control", "pilot", common, ros_env, tmp_path / "pilot.log")
    mrac = start("orni_control", "mrac", {**common, "pilot_timeout_s": 0.02, "status_file": str(tmp_path / "status.npz")},
                 ros_env, tmp_path / "mrac.log")
    plant = start("orni_sim", "plant", {**common, "min_state_subscribers": 3, "result_file": str(tmp_path / "state.npz")},
                  ros_env, tmp_path / "plant.log")
    try:
        assert w.spin_until(lambda: len(w.states) >= 60 or plant.poll() is not None, timeout_s=60)
        pilot.send_signal(signal.SIGKILL)
        k_kill = len(w.states)
        assert w.spin_until(lambda: plant.poll() is not None, timeout_s=120)
    finally:
        for p in (plant, mrac, pilot):
            stop(p)
        w.close()
    assert plant.returncode == 0, (tmp_path / "plant.log").read_text()
    meta, st = _load_npz(tmp_path / "state.npz")
    assert meta["ended_by"] == "end of scenario" and len(st["step"]) == 601
    assert meta["failsafe_steps"] == 0 and meta["commands_late"] == 0 and meta["commands_rejected"] == 0
    mlog = (tmp_path / "mrac.log").read_text()
    assert "pilot command for step" in mlog and "holding the last one" in mlog
    smeta, ss = _load_npz(tmp_path / "status.npz")
    assert smeta["answers"] == 601
    # the first state without a pilot command (named in the mrac's log) comes after the kill; the
    # watcher's count k_kill lags the plant by a variable number of steps (lockstep ~1 ms/step), so
    # it only bounds it from below.  From that state on EVERY state is a counted fallback.
    import re

    k_first = int(re.search(r"pilot command for step (\d+) missing", mlog).group(1))
    assert k_kill <= k_first < 601
    assert smeta["pilot_fallbacks"] == 601 - k_first
    q = ss["pitch_rate_cmd_flu_radps"]
    assert q[-1] == -0.05 and np.all(q[k_first:] == -0.05)    # the step command, held


# =============================================================================================
# 3. recorder killed: SIGTERM (finished file) and SIGKILL (recover)
# =============================================================================================
def test_recorder_sigterm_and_sigkill(tmp_path, venv_prefix, ros_env):
    """Two recorders on one run; the plant is held at state K (a paused controller) while one gets
    SIGTERM and the other SIGKILL, so exactly K+1 states had been published when they died."""
    K = 300
    sc = write_scenario(tmp_path, duration_s=2.0)
    # the controller holds the tail at the trim angle (the tail angle of state 0)
    fc = ScriptedController(lambda k: [(k, fc.states[0].tail_pitch_applied_rad, 0.0, 0.0)], pause_at=K)
    ra = _start_recorder(tmp_path / "term.mcap", ros_env, tmp_path / "rec_term.log", tmp_path / "ready_a")
    rb = _start_recorder(tmp_path / "kill.mcap", ros_env, tmp_path / "rec_kill.log", tmp_path / "ready_b")
    plant = start("orni_sim", "plant", {"scenario": str(sc), "min_state_subscribers": 3, "min_clock_subscribers": 2,
                                        "command_timeout_s": 60.0, "result_file": str(tmp_path / "state.npz")},
                  ros_env, tmp_path / "plant.log")
    try:
        assert fc.spin_until(lambda: fc.paused is not None or plant.poll() is not None, timeout_s=60)
        assert fc.paused is not None, (tmp_path / "plant.log").read_text()
        time.sleep(0.5)                              # the recorders take the messages in flight
        ra.send_signal(signal.SIGTERM)
        rb.send_signal(signal.SIGKILL)
        rc_a, rc_b = ra.wait(30), rb.wait(30)
        fc.resume()
        assert fc.spin_until(lambda: plant.poll() is not None, timeout_s=60)
    finally:
        stop(plant)
        stop(ra)
        stop(rb)
        fc.close()
    assert rc_a == 128 + signal.SIGTERM and rc_b == -signal.SIGKILL
    from orni.recording.mcap_reader import read_recording

    meta, st = _load_npz(tmp_path / "state.npz")
    assert len(st["step"]) == 401                 # the plant ran on to its end without the recorders
    # SIGTERM: a finished file, every state published before the signal, nothing lost
    a = read_recording(tmp_path / "term.mcap")
    sa = a.series("/orni/state")
    assert a.counts["/orni/state"] == K + 1 and a.counts["/clock"] == K + 1
    assert list(sa["step"]) == list(range(K + 1))
    assert np.array_equal(sa["sim_time_s"], st["sim_time_s"][:K + 1])
    # SIGKILL: unfinished; the CLIs refuse it in one line ...
    data = (tmp_path / "kill.mcap").read_bytes()
    assert data[-8:] != b"\x89MCAP0\r\n"
    for cmd in (["report", str(tmp_path / "kill.mcap"), "--no-plot"], ["replay", str(tmp_path / "kill.mcap"), "--rate", "0"]):
        r = subprocess.run([str(venv_prefix / "bin" / "orni"), *cmd], capture_output=True, text=True, env=ros_env,
                           timeout=60)
        lines = nonblank(r.stderr)
        assert r.returncode == 2 and len(lines) == 1 and "truncated or unfinished" in lines[0], (cmd, r.stderr)
        assert lines[0].startswith(f"orni {cmd[0]}: error: ") and "Traceback" not in r.stderr
    # ... and `orni mcap recover` restores every complete chunk: a prefix, at most 1 s (one chunk) lost
    r = subprocess.run([str(venv_prefix / "bin" / "orni"), "mcap", "recover", str(tmp_path / "kill.mcap"), "-o",
                        str(tmp_path / "fixed.mcap")], capture_output=True, text=True, env=ros_env, timeout=60)
    assert r.returncode == 0, r.stderr
    b = read_recording(tmp_path / "fixed.mcap")
    sb = b.series("/orni/state")
    m = b.counts["/orni/state"]
    assert list(sb["step"]) == list(range(m))
    assert K + 1 - 200 <= m <= K + 1              # chunk_period_s = 1.0 s of sim time = 200 steps
    assert np.array_equal(sb["tail_pitch_applied_rad"], st["tail_pitch_applied_rad"][:m])


# =============================================================================================
# 4. dropped / delayed / misaddressed / out-of-range commands (lockstep)
# =============================================================================================
DROP = range(40, 60)          # no answer at all for these states
DELAY = range(100, 105)       # answered 0.1 s (wall) late: less than command_timeout_s
WRONG_STEP = 120              # first a command for a step that does not exist, then the right one
OVER = {130: (0.6 + 1e-9, 0.0), 131: (-0.6 - 1e-9, 0.0), 132: (0.05, 0.3 + 1e-9)}   # just outside the limits
EDGE = {133: (0.6, 0.0), 134: (0.05, -0.3)}                                       # exactly on them: accepted


def _it(k):
    return 0.05 + 1e-4 * k


def _script(k):
    if k in DROP:
        return []
    if k in DELAY:
        return [(k, _it(k), 0.0, 0.1)]
    if k == WRONG_STEP:
        return [(2**64 - 1, _it(k), 0.0, 0.0), (k, _it(k), 0.0, 0.0)]
    if k in OVER:
        return [(k, *OVER[k], 0.0)]
    if k in EDGE:
        return [(k, *EDGE[k], 0.0)]
    return [(k, _it(k), 0.0, 0.0)]


def test_dropped_delayed_misaddressed_out_of_range_commands(tmp_path, ros_env):
    sc = write_scenario(tmp_path, duration_s=1.0)
    fc = ScriptedController(_script)
    plant = start("orni_sim", "plant", {"scenario": str(sc), "min_state_subscribers": 1, "min_clock_subscribers": 0,
                                        "command_timeout_s": 0.25,
                                        "failsafe_action": "continue", "tail_pitch_min_rad": -0.6,
                                        "tail_pitch_max_rad": 0.6, "tail_roll_limit_rad": 0.3,
                                        "result_file": str(tmp_path / "state.npz")}, ros_env, tmp_path / "plant.log")
    try:
        assert fc.spin_until(lambda: plant.poll() is not None, timeout_s=90)
    finally:
        stop(plant)
        fc.close()
    log = (tmp_path / "plant.log").read_text()
    assert plant.returncode == 0, log
    meta, st = _load_npz(tmp_path / "state.npz")
    assert len(st["step"]) == 201 and meta["ended_by"] == "end of scenario"
    applied, fs = st["tail_pitch_applied_rad"], st["failsafe_active"].astype(bool)
    roll, late, rej = st["tail_roll_applied_rad"], st["commands_late"], st["commands_rejected"]
    # dropped burst: failsafe from the first unanswered state's successor, one late count per state,
    # the last valid command (for state 39) held; cleared by the first answer after the burst
    assert not fs[:41].any() and fs[41:61].all() and not fs[61:].any()
    assert late[40] == 0 and late[60] == 20 and late[-1] == 20
    assert np.all(applied[41:61] == _it(39))
    assert applied[62] == _it(61)
    # delayed (0.1 s < timeout): transparent -- the delayed answers are the ones applied, nothing late
    for k in DELAY:
        assert applied[k + 1] == _it(k)
    # misaddressed (a step that does not exist): rejected and counted, the right answer applied
    assert rej[WRONG_STEP] == 0 and rej[WRONG_STEP + 1] == 1 and applied[WRONG_STEP + 1] == _it(WRONG_STEP)
    # just outside the limits: rejected, the last valid command held; exactly on them: applied
    assert list(rej[130:136]) == [1, 2, 3, 4, 4, 4]
    assert applied[131] == applied[132] == applied[133] == _it(129) and roll[133] == 0.0
    assert applied[134] == 0.6 and applied[135] == 0.05 and roll[135] == -0.3
    assert rej[-1] == 4 and late[-1] == 20 and meta["failsafe_steps"] == 20


# =============================================================================================
# 5. NaN / inf in PilotCommand and in SetFailure requests
# =============================================================================================
PILOT_BAD = {50: math.nan, 51: math.inf, 52: -math.inf, 53: math.nan}


def _pilot(k):
    return PILOT_BAD.get(k, -0.05 if k >= 20 else 0.0)


def test_nan_inf_pilot_command_and_set_failure(tmp_path, ros_env):
    sc = write_scenario(tmp_path, duration_s=1.0, failures=[])
    fp = FakePilot(_pilot)
    mrac = start("orni_control", "mrac", {"scenario": str(sc), "status_file": str(tmp_path / "status.npz")}, ros_env,
                 tmp_path / "mrac.log")
    # the fake pilot answers each State (no /clock subscriber)
    plant = start("orni_sim", "plant", {"scenario": str(sc), "min_state_subscribers": 2, "min_clock_subscribers": 0,
                                        "result_file": str(tmp_path / "state.npz")}, ros_env, tmp_path / "plant.log")
    try:
        assert fp.spin_until(lambda: len(fp.states) >= 80 or plant.poll() is not None, timeout_s=60)
        r_nan = fp.set_failure(cm_alpha_scale=math.nan, tail_effectiveness=math.nan)   # NaN = leave unchanged
        r_inf = fp.set_failure(cm_alpha_scale=math.inf)
        r_ninf = fp.set_failure(tail_effectiveness=-math.inf)
        r_big = fp.set_failure(cm_alpha_scale=1e308)
        r_ok = fp.set_failure(cm_alpha_scale=0.5, tail_effectiveness=math.nan)
        n_ok = len(fp.states)
        assert fp.spin_until(lambda: plant.poll() is not None, timeout_s=60)
    finally:
        stop(plant)
        stop(mrac)
        fp.close()
    assert plant.returncode == 0, (tmp_path / "plant.log").read_text()
    # SetFailure: NaN leaves a value unchanged; inf / -inf / 1e308 are refused, naming the field
    assert r_nan.success and r_nan.active.cm_alpha_scale == 1.0 and r_nan.active.tail_effectiveness == 1.0
    for r, field in ((r_inf, "cm_alpha_scale"), (r_ninf, "tail_effectiveness"), (r_big, "cm_alpha_scale")):
        assert not r.success and r.message.startswith(field) and "nothing changed" in r.message
        assert r.active.cm_alpha_scale == 1.0 and r.active.tail_effectiveness == 1.0
    assert r_ok.success and r_ok.active.cm_alpha_scale == 0.5 and r_ok.active.tail_effectiveness == 1.0
    meta, st = _load_npz(tmp_path / "state.npz")
    cma = st["failures.cm_alpha_scale"]
    assert np.count_nonzero(np.diff(cma)) == 1 and cma[0] == 1.0 and cma[-1] == 0.5 and cma[n_ok + 1] == 0.5
    # PilotCommand NaN / inf: rejected by the mrac node, counted, the last pilot command held --
    # nothing non-finite reaches the controller, the tail or the plant
    mlog = (tmp_path / "mrac.log").read_text()
    assert "pilot commands rejected 4" in mlog and "is not finite" in mlog, mlog
    smeta, ss = _load_npz(tmp_path / "status.npz")
    assert smeta["answers"] == 201
    for k, v in ss.items():
        a = np.asarray(v)
        if a.dtype.kind == "f":
            assert np.all(np.isfinite(a)), k
    q = ss["pitch_rate_cmd_flu_radps"]
    assert np.all(q[50:54] == q[49]) and q[49] == -0.05 and q[54] == -0.05
    assert meta["commands_rejected"] == 0 and meta["failsafe_steps"] == 0
    assert np.all(np.isfinite(st["tail_pitch_applied_rad"]))


# =============================================================================================
# 6. scenario files with every kind of wrong value; corrupted config files
# =============================================================================================
def _set(d: dict, key: str, val):
    parts = key.split(".")
    for p in parts[:-1]:
        d = d[int(p)] if isinstance(d, list) else d[p]
    if val is _DEL:
        del d[parts[-1]]
    else:
        d[int(parts[-1]) if isinstance(d, list) else parts[-1]] = val


_DEL = object()
BAD_SCENARIOS = [
    ("wrong_type", "duration_s", "three", "'duration_s': must be a number"),
    ("nan", "duration_s", math.nan, "'duration_s': must be finite"),
    ("inf", "pilot.amplitude_radps", math.inf, "'pilot.amplitude_radps': must be finite"),
    ("out_of_range", "failures.0.cm_alpha_scale", 11.0, "'failures[0].cm_alpha_scale': 11.0 out of range"),
    ("negative_time", "rates.physics_dt_s", -0.005, "'rates.physics_dt_s'"),
    ("unknown_key", "controller.gain", 1.0, "'controller.gain': unknown key"),
    ("missing_required", "controller.mode", _DEL, "'controller.mode': missing required key"),
    ("bad_enum", "pilot.type", "sine", "'pilot.type': 'sine' is not one of"),
    ("bad_bool", "controller.adaptation", "yes", "'controller.adaptation': must be true or false"),
    ("not_integer", "rates.substeps", 1.5, "'rates.substeps': must be an integer"),
]


def _run_all(cmds, env, timeout=120):
    """Run CLI commands concurrently (2 at a time); [(returncode, stdout, stderr)]."""
    out = [None] * len(cmds)
    running = []
    todo = list(enumerate(cmds))
    while todo or running:
        while todo and len(running) < 2:
            i, c = todo.pop(0)
            running.append((i, subprocess.Popen(c, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)))
        i, p = running.pop(0)
        so, se = p.communicate(timeout=timeout)
        out[i] = (p.returncode, so, se)
    return out


def test_bad_scenarios_one_line_naming_the_key(tmp_path, venv_prefix, ros_env):
    orni = str(venv_prefix / "bin" / "orni")
    cmds, names = [], []
    for name, key, val, _ in BAD_SCENARIOS:
        d = copy.deepcopy(SHORT)
        _set(d, key, val)
        p = tmp_path / f"{name}.yaml"
        p.write_text(yaml.safe_dump(d, sort_keys=False), encoding="utf-8")
        cmds.append([orni, "run", str(p), "-o", str(tmp_path / f"out_{name}")])
        cmds.append([orni, "sim", str(p), "-o", str(tmp_path / f"sim_{name}.npz")])
        names += [(name, "run"), (name, "sim")]
    (tmp_path / "not_yaml.yaml").write_text("controller: {mode: pi\nduration_s: 3\n")
    (tmp_path / "a_list.yaml").write_text("- 1\n- 2\n")
    for extra, needle in (("not_yaml", "invalid YAML"), ("a_list", "top level must be a mapping")):
        cmds.append([orni, "run", str(tmp_path / f"{extra}.yaml"), "-o", str(tmp_path / f"out_{extra}")])
        names.append((extra, "run"))
    res = _run_all(cmds, ros_env)
    needles = {n: nd for n, _, _, nd in BAD_SCENARIOS} | {"not_yaml": "invalid YAML",
                                                          "a_list": "top level must be a mapping"}
    for (name, cmd), (rc, so, se) in zip(names, res):
        errs = _errors(se)
        assert rc == 2, (name, cmd, se)
        assert len(nonblank(se)) == 1 and len(errs) == 1, (name, cmd, se)
        assert errs[0].startswith(f"orni {cmd}: error: ") and needles[name] in errs[0], (name, cmd, errs)
        assert f"{name}.yaml" in errs[0] and "Traceback" not in se + so
        assert not (tmp_path / f"out_{name}").exists() and not (tmp_path / f"sim_{name}.npz").exists()


@pytest.fixture()
def config_copy(tmp_path, repo_root):
    import shutil

    d = tmp_path / "config"
    shutil.copytree(repo_root / "config", d)
    return d


CORRUPT = [
    ("slowhawk.yaml", "truncated", "run"),
    ("slowhawk.yaml", "invalid", "run"),
    ("slowhawk.yaml", "wrong_value", "run"),
    ("control_pi.yaml", "truncated", "sim"),
    ("control_pi.yaml", "invalid", "sim"),
    ("control_pi.yaml", "invalid", "run"),
]


def _corrupt(path: Path, how: str):
    text = path.read_text()
    if how == "truncated":            # cut in the middle of a line: half the file is gone
        path.write_text(text[: len(text) // 2])
    elif how == "invalid":
        path.write_text(text + "\nbroken: [1, 2\n")
    else:                             # a value of the wrong type
        lines = text.splitlines()
        i = next(j for j, ln in enumerate(lines) if ":" in ln and ln.split(":", 1)[1].strip()[:1].isdigit())
        key = lines[i].split(":", 1)[0]
        lines[i] = f"{key}: not-a-number"
        path.write_text("\n".join(lines) + "\n")
        return key.strip()
    return None


@pytest.mark.parametrize("fname,how,cmd", CORRUPT)
def test_corrupted_config_file_one_line(tmp_path, venv_prefix, ros_env, config_copy, fname, how, cmd):
    key = _corrupt(config_copy / fname, how)
    env = {**ros_env, "ORNI_CONFIG_DIR": str(config_copy)}
    sc = write_scenario(tmp_path, duration_s=1.0)
    out = tmp_path / "out"
    args = [str(venv_prefix / "bin" / "orni"), cmd, str(sc), "-o", str(out if cmd == "run" else tmp_path / "x.npz")]
    if cmd == "run":
        args += ["--no-record", "--no-viewer", "--no-report"]
    r = subprocess.run(args, capture_output=True, text=True, env=env, timeout=120)
    errs = _errors(r.stderr)
    assert "Traceback" not in r.stderr + r.stdout
    assert len(errs) == 1 and str(config_copy / fname) in errs[0], r.stderr
    if key:
        assert f"'{key}'" in errs[0] or key in errs[0], errs[0]
    # every config is read once, by the CLI, when it resolves the run (orni.runspec): nothing is
    # started and nothing is written
    assert r.returncode == 2 and errs[0].startswith(f"orni {cmd}: error: ") and len(nonblank(r.stderr)) == 1
    assert not out.exists() and not (tmp_path / "x.npz").exists()


# =============================================================================================
# 7. a non-MCAP file and a truncated MCAP given to replay and report
# =============================================================================================
def test_bad_recordings_replay_and_report(tmp_path, venv_prefix, ros_env):
    from synthetic_msgs import write_synthetic_recording

    good = tmp_path / "good.mcap"
    write_synthetic_recording(good, 400)
    data = good.read_bytes()
    (tmp_path / "cut.mcap").write_bytes(data[: len(data) // 2])
    (tmp_path / "text.mcap").write_text("this is not a recording\n" * 10)
    (tmp_path / "state.npz").write_bytes(b"PK\x03\x04" + bytes(200))       # another binary format
    orni = str(venv_prefix / "bin" / "orni")
    cases = [("cut.mcap", "truncated or unfinished"), ("text.mcap", "not an MCAP file"),
             ("state.npz", "not an MCAP file")]
    cmds, meta = [], []
    for name, needle in cases:
        for cmd in (["replay", str(tmp_path / name), "--rate", "0"], ["replay", str(tmp_path / name), "--to-rerun",
                    str(tmp_path / "x.rrd")], ["report", str(tmp_path / name), "-o", str(tmp_path / "rep")]):
            cmds.append([orni, *cmd])
            meta.append((name, cmd[0], needle))
    for (name, cmd, needle), (rc, so, se) in zip(meta, _run_all(cmds, ros_env)):
        lines = nonblank(se)
        assert rc == 2 and len(lines) == 1, (name, cmd, se)
        assert lines[0].startswith(f"orni {cmd}: error: ") and needle in lines[0] and name in lines[0], lines
        assert "Traceback" not in se + so
    assert not (tmp_path / "x.rrd").exists() and not list((tmp_path).glob("rep/*.png"))


# =============================================================================================
# 8. two scenarios at once on two ROS_DOMAIN_IDs
# =============================================================================================
def test_two_domains_do_not_hear_each_other(tmp_path, venv_prefix, ros_env):
    from orni.launch import claim_domain_id
    from orni.recording.mcap_reader import read_recording

    dom_a = int(ros_env["ROS_DOMAIN_ID"])
    dom_b = claim_domain_id()                 # the conftest's lock files: free, and held by this process
    assert dom_b != dom_a
    runs = {
        "a": (dom_a, write_scenario(tmp_path, "sc_a", duration_s=2.0,
                                    failures=[{"t_s": 0.0, "cm_alpha_scale": 0.5}])),
        "b": (dom_b, write_scenario(tmp_path, "sc_b", duration_s=2.5, controller={"mode": "pd", "adaptation": False},
                                    failures=[{"t_s": 0.0, "cm_alpha_scale": 0.25},
                                              {"t_s": 1.0, "tail_effectiveness": 0.7}])),
    }
    procs = {}
    for n, (dom, sc) in runs.items():
        env = {**ros_env, "ROS_DOMAIN_ID": str(dom)}
        procs[n] = subprocess.Popen([str(venv_prefix / "bin" / "orni"), "run", str(sc), "-o", str(tmp_path / n),
                                     "--no-viewer", "--no-report", "--json"], stdout=subprocess.PIPE,
                                    stderr=subprocess.PIPE, text=True, env=env)
    res = {}
    try:
        for n, p in procs.items():
            so, se = p.communicate(timeout=180)
            res[n] = (p.returncode, so, se)
    finally:
        for p in procs.values():
            if p.poll() is None:
                p.kill()
    for n, (rc, so, se) in res.items():
        assert rc == 0, (n, se)
    steps = {"a": 400, "b": 500}
    for n, (rc, so, se) in res.items():
        j = json.loads(so)
        assert j["ros_domain_id"] == runs[n][0]
        pm = j["plant"]
        assert pm["steps"] == steps[n] and pm["commands_rejected"] == 0 and pm["commands_late"] == 0
        rec = read_recording(tmp_path / n / "run.mcap")
        N = steps[n] + 1
        # State and /clock: complete (the plant waits for the recorder's subscriptions)
        assert rec.counts["/orni/state"] == N and rec.counts["/clock"] == N
        s = rec.series("/orni/state")
        assert list(s["step"]) == list(range(N))
        # TailCommand / ControllerStatus: only this run's -- each step at most once, none beyond
        # this run's last step (the other run's would duplicate steps).  Under load the recorder
        # can miss the first of them (its match with the mrac's publishers is not part of the
        # plant's start-up handshake; docs/faults.md), so the counts are bounded, not equal.
        if rec.counts.get("/orni/tail_cmd"):
            tc = rec.series("/orni/tail_cmd")["step"]
            assert len(tc) <= N and len(np.unique(tc)) == len(tc) and tc.max() == N - 1
            assert list(tc) == list(range(N - len(tc), N))           # a gap-free tail of the run
        assert rec.counts.get("/orni/controller_status", 0) <= N
        # the plant's own record: every command it applied came from its own controller, in order
        _, own = _load_npz(tmp_path / n / "state.npz")
        assert len(own["step"]) == N and own["commands_rejected"][-1] == 0 and own["commands_late"][-1] == 0
        assert np.array_equal(own["tail_pitch_applied_rad"], s["tail_pitch_applied_rad"])
        cma, te = s["failures.cm_alpha_scale"], s["failures.tail_effectiveness"]
        if n == "a":
            assert np.all(cma == 0.5) and np.all(te == 1.0)
        else:
            assert np.all(cma == 0.25) and np.all(te[s["sim_time_s"] < 1.0 - 1e-9] == 1.0)
            assert np.all(te[s["sim_time_s"] >= 1.0 + 1e-9] == 0.7)
        st_status = _load_npz(tmp_path / n / "status.npz")
        assert st_status[0]["answers"] == N and st_status[0]["mode"] == ("pi" if n == "a" else "pd")
        if rec.counts.get("/orni/controller_status"):
            st = rec.series("/orni/controller_status")
            assert set(st["mode"]) == ({"pi"} if n == "a" else {"pd"})
            assert set(st["adaptation_enabled"].astype(bool)) == ({True} if n == "a" else {False})
