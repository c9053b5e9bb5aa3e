"""Process environment defaults shared by every entry point.

Call :func:`ensure_ros_env` first thing in every executable, CLI and test
harness, *before* ``rclpy.init``.  It never overrides a value the user set.
"""
from __future__ import annotations

import os
import sys
from pathlib import Path

#: DDS discovery stays on loopback (Fast DDS's defaults multicast on the
#: external interface, which is forbidden here).
DISCOVERY_RANGE_DEFAULT = "LOCALHOST"


def ensure_ros_env(environ: "os._Environ[str] | dict[str, str] | None" = None) -> "dict[str, str] | os._Environ[str]":
    """Set ROS defaults in ``environ`` (default: ``os.environ``) unless already set.

    * ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``
    * ``AMENT_PREFIX_PATH`` gains this interpreter's prefix when the prefix holds an
      ament index (the PyPI wheels do not set it).
    """
    env = os.environ if environ is None else environ
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", DISCOVERY_RANGE_DEFAULT)
    prefix = Path(sys.prefix)
    if (prefix / "share" / "ament_index" / "resource_index").is_dir():
        parts = [p for p in env.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
        if str(prefix) not in parts:
            parts.append(str(prefix))
            env["AMENT_PREFIX_PATH"] = os.pathsep.join(parts)
    return env
