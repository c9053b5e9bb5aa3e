"""Where the embedded configuration lives.

Order: ``$ORNI_CONFIG_DIR``; the source checkout's ``config/`` (editable install);
``<sys.prefix>/share/orni/config`` (regular install); the ament index share of ``orni``.
"""
from __future__ import annotations

import os
import sys
from pathlib import Path

from orni_sim.base.errors import ConfigError

_SRC_CONFIG = Path(__file__).resolve().parents[3] / "config"     # <checkout>/config (editable install)


def config_dir() -> Path:
    env = os.environ.get("ORNI_CONFIG_DIR")
    if env:
        p = Path(env)
        if not p.is_dir():
            raise ConfigError(f"ORNI_CONFIG_DIR: {p} is not a directory")
        return p
    candidates = [_SRC_CONFIG, Path(sys.prefix) / "share" / "orni" / "config"]
    for prefix in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        if prefix:
            candidates.append(Path(prefix) / "share" / "orni" / "config")
    for c in candidates:
        if (c / "slowhawk.yaml").is_file():
            return c
    raise ConfigError("config: cannot find the embedded config directory (slowhawk.yaml); set ORNI_CONFIG_DIR")


def config_file(name: str) -> Path:
    """Path of ``config/<name>`` (``name`` may contain a sub-directory, e.g. ``scenarios/default.yaml``)."""
    return config_dir() / name
