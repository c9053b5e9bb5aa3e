"""Process environment defaults shared by every entry point.

Call :func:`ensure_ros_env` first thing in every executable, CLI and test
harness, *before* ``rclpy.init``.  The DDS part is :mod:`orni_sim.ros.network`
(closed to the network unless the user chose otherwise, docs/networking.md).
"""
from __future__ import annotations

import os
import sys
from pathlib import Path

from orni_sim.ros.network import apply_dds_policy


def ensure_ros_env(environ: "os._Environ[str] | dict[str, str] | None" = None) -> "dict[str, str] | os._Environ[str]":
    """Set ROS defaults in ``environ`` (default: ``os.environ``).

    * the DDS configuration: :func:`orni_sim.ros.network.apply_dds_policy` (by default the
      loopback profile; the user's own choice is kept).  Raises ConfigError for a bad value.
    * ``AMENT_PREFIX_PATH`` gains this interpreter's prefix when the prefix holds an
      ament index (the PyPI wheels do not set it).
    """
    env = os.environ if environ is None else environ
    apply_dds_policy(env)
    prefix = Path(sys.prefix)
    if (prefix / "share" / "ament_index" / "resource_index").is_dir():
        parts = [p for p in env.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
        if str(prefix) not in parts:
            parts.append(str(prefix))
            env["AMENT_PREFIX_PATH"] = os.pathsep.join(parts)
    return env
