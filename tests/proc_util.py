"""Helpers for the recording tests and benchmarks (isolated ROS/rerun environments, message flattening)."""
from __future__ import annotations

import os
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def isolated_env(tmp: "str | Path", domain_id: "int | None" = None) -> dict:
    """Environment for a child process: own ROS_DOMAIN_ID, orni's DDS configuration, HOME/XDG in ``tmp``."""
    from orni_sim.ros.env import ensure_ros_env

    tmp = Path(tmp)
    env = dict(os.environ)
    ensure_ros_env(env)                          # the DDS policy (orni_sim.ros.network) + AMENT_PREFIX_PATH
    if domain_id is None:
        # the test run's own domain (tests/conftest.py claims a free one per run)
        domain_id = int(env.get("ROS_DOMAIN_ID") or 10 + (os.getpid() * 7 + int(time.time() * 1000)) % 90)
    env["ROS_DOMAIN_ID"] = str(domain_id)
    home = tmp / "home"
    for sub in ("", ".config", ".cache", ".local/share"):
        (home / sub).mkdir(parents=True, exist_ok=True)
    env["HOME"] = str(home)
    env["XDG_CONFIG_HOME"] = str(home / ".config")
    env["XDG_CACHE_HOME"] = str(home / ".cache")
    env["XDG_DATA_HOME"] = str(home / ".local/share")
    paths = [str(REPO), str(REPO / "orni_sim"), str(REPO / "orni_control")]
    old = [p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p and p not in paths]
    env["PYTHONPATH"] = os.pathsep.join(paths + old)
    env["PYTHONUNBUFFERED"] = "1"
    disable_rerun_analytics(env)
    return env


def rerun_exe() -> str:
    """The rerun CLI of this interpreter's environment."""
    import shutil

    cand = Path(sys.executable).parent / "rerun"
    return str(cand) if cand.exists() else (shutil.which("rerun") or "rerun")


def disable_rerun_analytics(env: dict) -> None:
    """``rerun analytics disable`` in ``env``'s HOME: no usage data may leave the machine."""
    import subprocess

    cfg = Path(env.get("XDG_CONFIG_HOME", Path(env["HOME"]) / ".config")) / "rerun" / "analytics.json"
    if cfg.exists():
        return
    try:
        subprocess.run([rerun_exe(), "analytics", "disable"], env=env, capture_output=True, timeout=30)
    except (OSError, subprocess.SubprocessError):
        pass


def apply_env(env: dict) -> None:
    """Make this process use ``env``'s ROS domain, DDS configuration and HOME (before rclpy.init)."""
    from orni_sim.ros.network import DDS_VARIABLES

    for k in ("ROS_DOMAIN_ID", *DDS_VARIABLES, "HOME", "XDG_CONFIG_HOME",
              "XDG_CACHE_HOME", "XDG_DATA_HOME", "AMENT_PREFIX_PATH"):
        if k in env:
            os.environ[k] = env[k]


def flatten_ros_msg(msg, prefix: str = "") -> dict:
    """rclpy message -> {dotted field: leaf value} (same keys as mcap_reader's series)."""
    out = {}
    for name in msg.get_fields_and_field_types():
        v = getattr(msg, name)
        if hasattr(v, "get_fields_and_field_types"):
            out.update(flatten_ros_msg(v, f"{prefix}{name}."))
        else:
            out[f"{prefix}{name}"] = v
    return out


def wait_for(pred, timeout_s: float, period_s: float = 0.05) -> bool:
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if pred():
            return True
        time.sleep(period_s)
    return bool(pred())


def python() -> str:
    return sys.executable


#: the stand-in plant that publishes synthetic steps (tests/pubtool.py), run as a script
PUBTOOL = Path(__file__).resolve().parent / "pubtool.py"
