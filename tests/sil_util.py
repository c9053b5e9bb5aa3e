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


def fly(controller, plant: subprocess.Popen, timeout_s: float = 60.0) -> int:
    """Spin an in-process ``controller`` (FakeController, StateWatcher ...) until ``plant`` exits;
    stop and close both whatever happens; the plant's exit status."""
    try:
        assert controller.spin_until(lambda: plant.poll() is not None, timeout_s=timeout_s), "the plant did not end"
    finally:
        stop(plant)
        controller.close()
    return plant.returncode


class StateWatcher:
    """Counts States (a plain subscriber: no TailCommand publisher, so the plant still waits for mrac)."""

    def __init__(self):
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor

        from orni_msgs.msg import State
        from orni_sim.ros import topics as T

        self.ctx = Context()
        rclpy.init(context=self.ctx)
        self.node = rclpy.create_node("watcher", context=self.ctx)
        self.ex = SingleThreadedExecutor(context=self.ctx)
        self.ex.add_node(self.node)
        self.states = []
        self.sub = self.node.create_subscription(State, T.TOPIC_STATE, self.states.append, T.qos_reliable())

    spin_until = FakeController.spin_until
    close = FakeController.close


def load_run(d: Path) -> tuple:
    """(State columns, ControllerStatus columns) of an orni run directory (the nodes' result files)."""
    from orni_sim.ros.wire import load_series

    return load_series(Path(d) / "state.npz")[1], load_series(Path(d) / "status.npz")[1]


def assert_bit_identical_to_batch(S: dict, st: dict, cs: dict) -> None:
    """A lockstep SIL run's State and ControllerStatus columns (``st``, ``cs``) against the batch
    series ``S`` of the same scenario, converted by the same orni_sim.ros.frames functions: equal bit
    for bit, every step once."""
    import numpy as np

    from orni_sim.ros import frames

    n = len(S["t_s"])
    assert len(st["step"]) == n and len(cs["step"]) == n, (len(st["step"]), len(cs["step"]), n)
    assert np.array_equal(st["step"], np.arange(n)) and np.array_equal(cs["step"], np.arange(n))

    def conv(fn, keys):
        return np.array([fn(tuple(S[k][i] for k in keys)) for i in range(n)])

    vec = lambda name: np.stack([st[f"{name}.{a}"] for a in "xyz"], axis=1)  # noqa: E731
    pairs = {
        "velocity": (conv(frames.vel_frd_fts_to_flu_mps, ("u_fts", "v_fts", "w_fts")), vec("velocity_body_flu_mps")),
        "rates": (conv(frames.frd_to_flu, ("p_radps", "q_radps", "r_radps")), vec("angular_velocity_body_flu_radps")),
        "position": (conv(frames.pos_ned_ft_to_enu_m, ("x_ned_ft", "y_ned_ft", "z_ned_ft")), vec("position_enu_m")),
        "euler": (np.stack([S["phi_rad"], S["theta_rad"], S["psi_rad"]], 1), vec("euler_ned_frd_rad")),
        "alpha": (S["alpha_rad"], st["alpha_rad"]), "beta": (S["beta_rad"], st["beta_rad"]),
        "qdot": (-S["qdot_radps2"], st["angular_acceleration_body_flu_radps2.y"]),
        "tail_applied": (S["tail_pitch_rad"], st["tail_pitch_applied_rad"]),
        "roll_applied": (S["tail_roll_rad"], st["tail_roll_applied_rad"]),
        "t": (S["t_s"], st["sim_time_s"]),
        "cm_alpha_scale": (S["cm_alpha_scale"], st["failures.cm_alpha_scale"]),
        "tail_effectiveness": (S["tail_effectiveness"], st["failures.tail_effectiveness"]),
        "q_model": (-S["q_model_radps"], cs["pitch_rate_model_flu_radps"]),
        "q_cmd": (-S["q_cmd_radps"], cs["pitch_rate_cmd_flu_radps"]),
        "u_ad": (-S["adaptive_bias_radps2"], cs["adaptive_bias_flu_radps2"]),
        "v": (-S["pseudo_control_radps2"], cs["pseudo_control_flu_radps2"]),
        "it_cmd": (S["tail_pitch_cmd_rad"], cs["tail_pitch_cmd_rad"]),
    }
    for name, (a, b) in pairs.items():
        assert a.shape == b.shape, name
        assert np.array_equal(a, b), f"{name}: max |diff| {np.max(np.abs(a - b))}"
    assert not st["failsafe_active"].any() and st["commands_rejected"][-1] == 0 and st["commands_late"][-1] == 0


def assert_recording_complete(mcap: Path, n_states: int, run_id: int) -> None:
    """Every State, /clock tick, TailCommand and ControllerStatus of the run once, in step order, the
    PilotCommands of every step once, all of this run (``run_id``)."""
    import numpy as np

    from orni.recording.mcap_reader import read_recording

    rec = read_recording(mcap)
    assert rec.counts["/orni/state"] == n_states and rec.counts["/clock"] == n_states, rec.counts
    for topic in ("/orni/state", "/orni/tail_cmd", "/orni/controller_status"):
        s = rec.series(topic)
        assert list(s["step"]) == list(range(n_states)), (topic, rec.counts)
        assert np.all(s["run_id"] == run_id), topic
    pc = rec.series("/orni/pilot_cmd")
    steps = list(pc["step"])
    assert steps == list(range(len(steps))) and len(steps) >= n_states, rec.counts   # the pilot is ahead
    assert np.all(pc["run_id"] == run_id)
    clk = rec.series("/clock")
    st = rec.series("/orni/state")
    assert np.array_equal(clk["clock.sec"], st["header.stamp.sec"])
    assert np.array_equal(clk["clock.nanosec"], st["header.stamp.nanosec"])


def env_with(ros_env: dict, **kw) -> dict:
    e = dict(ros_env)
    e.update({k: str(v) for k, v in kw.items()})
    return e


def nonblank(text: str) -> list:
    return [ln for ln in text.splitlines() if ln.strip()]


__all__ = ["SHORT", "write_scenario", "exe", "start", "wait_log", "stop", "orni_run", "FakeController",
           "env_with", "nonblank", "os", "fly", "StateWatcher", "load_run", "assert_bit_identical_to_batch", "assert_recording_complete"]
