"""Helpers for the SIL tests (tests/test_sil_*.py): short scenarios, node processes, an
in-process stand-in controller.  Every process gets the environment of the test run
(tests/conftest.py: its own ROS_DOMAIN_ID, loopback discovery, temp HOME)."""
from __future__ import annotations

import os
import subprocess
import time
from pathlib import Path

import yaml

SHORT = {
    "description": "SIL test: PI, Cm_alpha x 0.5 from 0 s, tail effectiveness 0.8 from 1.5 s, ABC on",
    "controller": {"mode": "pi", "adaptation": True},
    "failures": [{"t_s": 0.0, "cm_alpha_scale": 0.5}, {"t_s": 1.5, "tail_effectiveness": 0.8}],
    "duration_s": 3.0,
    "initial_condition": {"type": "trim"},
    "rates": {"physics_dt_s": 0.005, "substeps": 1},
    "pilot": {"type": "doublet", "amplitude_radps": 0.1, "start_s": 1.0, "half_duration_s": 0.5},
}


def write_scenario(tmp: Path, name: str = "short", **over) -> Path:
    d = {**SHORT, **over}
    p = Path(tmp) / f"{name}.yaml"
    p.write_text(yaml.safe_dump(d, sort_keys=False), encoding="utf-8")
    return p


def exe(pkg: str, name: str) -> str:
    from orni.launch import find_executable

    p = find_executable(pkg, name)
    assert p is not None, f"{pkg}/{name} not in the ament index (make venv)"
    return str(p)


def ros_args(params: dict) -> list:
    out = ["--ros-args"]
    for k, v in params.items():
        if isinstance(v, bool):
            v = "true" if v else "false"
        out += ["-p", f"{k}:={v}"]
    return out


def start(pkg: str, name: str, params: dict, env: dict, log: Path) -> subprocess.Popen:
    fh = open(log, "w")
    return subprocess.Popen([exe(pkg, name), *ros_args(params)], stdout=fh, stderr=subprocess.STDOUT,
                            stdin=subprocess.DEVNULL, env=env, start_new_session=True)


def wait_log(log: Path, needle: str, proc: "subprocess.Popen | None" = None, timeout_s: float = 30.0) -> str:
    t_end = time.monotonic() + timeout_s
    while time.monotonic() < t_end:
        text = log.read_text(errors="replace") if log.exists() else ""
        if needle in text:
            return text
        if proc is not None and proc.poll() is not None:
            break
        time.sleep(0.05)
    raise AssertionError(f"{needle!r} not in {log} within {timeout_s} s:\n"
                         f"{log.read_text(errors='replace') if log.exists() else ''}")


def stop(proc: subprocess.Popen, sig=2, timeout_s: float = 10.0) -> int:
    if proc.poll() is None:
        proc.send_signal(sig)
        try:
            proc.wait(timeout_s)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
    return proc.returncode


def orni_run(venv_prefix: Path, args: list, env: dict, timeout: float = 300.0) -> subprocess.CompletedProcess:
    return subprocess.run([str(venv_prefix / "bin" / "orni"), "run", *[str(a) for a in args]],
                          capture_output=True, text=True, env=env, timeout=timeout)


class FakeController:
    """An rclpy node in the test process that answers /orni/state with TailCommands chosen by
    ``policy(step) -> (tail_pitch_rad, tail_roll_rad) | None`` (None: no answer), keeping every
    State it received.  Also a client of /orni/plant/set_failure."""

    def __init__(self, policy):
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor

        from orni_msgs.msg import State, TailCommand
        from orni_msgs.srv import SetFailure

        from orni_sim.ros import runner as C
        from orni_sim.ros import topics as T

        self.ctx = Context()
        rclpy.init(context=self.ctx)
        self.node = rclpy.create_node("fake_controller", context=self.ctx)
        self.ex = SingleThreadedExecutor(context=self.ctx)
        self.ex.add_node(self.node)
        self.policy = policy
        self.states = []
        self._TC = TailCommand
        self.pub = self.node.create_publisher(TailCommand, T.TOPIC_TAIL_CMD, T.qos_reliable())
        self.sub = self.node.create_subscription(State, T.TOPIC_STATE, self._on_state, T.qos_reliable())
        self.cli = self.node.create_client(SetFailure, T.SRV_SET_FAILURE)
        self._Srv = SetFailure

    def _on_state(self, msg):
        self.states.append(msg)
        k = int(msg.step)
        ans = self.policy(k)
        if ans is not None:
            c = self._TC()
            c.header.stamp = msg.header.stamp
            c.step = k
            c.tail_pitch_rad, c.tail_roll_rad = float(ans[0]), float(ans[1])
            self.pub.publish(c)

    def set_failure(self, clear=False, cm_alpha_scale=float("nan"), tail_effectiveness=float("nan"), timeout_s=10.0):
        req = self._Srv.Request()
        req.clear = clear
        req.cm_alpha_scale = float(cm_alpha_scale)
        req.tail_effectiveness = float(tail_effectiveness)
        assert self.cli.wait_for_service(timeout_sec=timeout_s), "set_failure service not available"
        fut = self.cli.call_async(req)
        t_end = time.monotonic() + timeout_s
        while not fut.done() and time.monotonic() < t_end:
            self.ex.spin_once(timeout_sec=0.01)
        assert fut.done(), "set_failure: no response"
        return fut.result()

    def spin_until(self, cond, timeout_s=60.0):
        t_end = time.monotonic() + timeout_s
        while not cond() and time.monotonic() < t_end:
            self.ex.spin_once(timeout_sec=0.01)
        return cond()

    def close(self):
        self.ex.shutdown()
        self.node.destroy_node()
        self.ctx.try_shutdown()


def env_with(ros_env: dict, **kw) -> dict:
    e = dict(ros_env)
    e.update({k: str(v) for k, v in kw.items()})
    return e


def nonblank(text: str) -> list:
    return [ln for ln in text.splitlines() if ln.strip()]


__all__ = ["SHORT", "write_scenario", "exe", "start", "wait_log", "stop", "orni_run", "FakeController",
           "env_with", "nonblank", "os"]
