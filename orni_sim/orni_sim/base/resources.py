"""Where the embedded configuration lives.

* The aircraft (:func:`aircraft_file`) is ``orni_sim``'s own package data,
  ``orni_sim/orni_sim/config/slowhawk.yaml`` (found next to this package in a checkout, a pip venv and a
  colcon install alike; ``config/slowhawk.yaml`` in a checkout is a link to it), unless
  ``$ORNI_CONFIG_DIR`` holds a ``slowhawk.yaml``.
* The run configuration (:func:`config_dir`: ``scenarios/``, ``control_<mode>.yaml``, ``sweeps/``,
  ``params/``), in this order: ``$ORNI_CONFIG_DIR``; the source checkout's ``config/`` (editable
  install); ``<sys.prefix>/share/orni/config`` (regular install); the ament index share of ``orni``.
"""
from __future__ import annotations

import os
import sys
from pathlib import Path

from orni_sim.base.errors import ConfigError

AIRCRAFT_FILE = "slowhawk.yaml"
_PKG_CONFIG = Path(__file__).resolve().parents[1] / "config"   # orni_sim/config (package data)
_SRC_CONFIG = Path(__file__).resolve().parents[3] / "config"   # <checkout>/config (editable install)


def _env_dir() -> "Path | None":
    env = os.environ.get("ORNI_CONFIG_DIR")
    if not env:
        return None
    p = Path(env)
    if not p.is_dir():
        raise ConfigError(f"ORNI_CONFIG_DIR: {p} is not a directory")
    return p


def aircraft_file() -> Path:
    """The embedded aircraft file: ``$ORNI_CONFIG_DIR/slowhawk.yaml`` when there, else orni_sim's own."""
    env = _env_dir()
    if env is not None and (env / AIRCRAFT_FILE).is_file():
        return env / AIRCRAFT_FILE
    return _PKG_CONFIG / AIRCRAFT_FILE


def config_dir() -> Path:
    env = _env_dir()
    if env is not None:
        return env
    candidates = [_SRC_CONFIG, Path(sys.prefix) / "share" / "orni" / "config"]
    for prefix in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        if prefix:
            candidates.append(Path(prefix) / "share" / "orni" / "config")
    for c in candidates:
        if (c / "scenarios").is_dir():
            return c
    raise ConfigError("config: cannot find the embedded config directory (scenarios/); set ORNI_CONFIG_DIR")


def config_file(name: str) -> Path:
    """Path of ``config/<name>`` (``name`` may contain a sub-directory, e.g. ``scenarios/default.yaml``)."""
    return config_dir() / name
