"""pytest set-up shared by the whole suite (foundation, issue 2).

Runs before any test module is imported:

* ``ROS_DOMAIN_ID``: every pytest RUN gets its own, in 1..101.  The id is held
  by an exclusive ``flock`` on ``$TMPDIR/orni-ros-domain-<id>.lock`` for the
  whole run, so two runs on this machine (two engineers, CI beside a developer)
  never share a domain and cannot hear each other.  A value set by the user is
  deliberately overridden (``ORNI_TEST_DOMAIN_ID`` forces one).
* the DDS configuration of ``orni_sim.ros.network`` (``ensure_ros_env``): the loopback Fast DDS
  profile unless the caller set their own DDS environment -- no socket off 127.0.0.1.
* ``HOME`` and the XDG dirs point at a fresh temp dir (rerun writes analytics to
  ``~/.config/rerun``; ROS writes ``~/.ros/log``), removed at the end.
* ``AMENT_PREFIX_PATH`` gains the venv prefix (``orni_sim.ros.env.ensure_ros_env``, as the DDS part).

Fixtures: ``repo_root``, ``venv_prefix``, ``venv_python``, ``ros2_exe``,
``ros_env`` (a copy of the environment for subprocesses; fails -- never skips --
with the command that repairs the venv when ROS or orni_msgs is not importable).
"""
from __future__ import annotations

import os
import shutil
import sys
import tempfile
from pathlib import Path

import pytest

REPO_ROOT = Path(__file__).resolve().parents[1]
for _p in (REPO_ROOT, REPO_ROOT / "orni_sim", REPO_ROOT / "orni_control"):
    if str(_p) not in sys.path:
        sys.path.insert(0, str(_p))

def _claim_domain_id() -> int:
    """ORNI_TEST_DOMAIN_ID, or a free ROS_DOMAIN_ID in 1..101 by the lock files `orni run` uses too
    (orni.launch.claim_domain_id: the lock stays held for the whole test run)."""
    forced = os.environ.get("ORNI_TEST_DOMAIN_ID")
    if forced:
        return int(forced)
    from orni.launch import claim_domain_id

    return claim_domain_id(1, 101)


def _setup_env() -> Path:
    os.environ["ROS_DOMAIN_ID"] = str(_claim_domain_id())
    home = Path(tempfile.mkdtemp(prefix="orni-test-home-"))
    os.environ["HOME"] = str(home)
    for var, sub in (("XDG_CONFIG_HOME", ".config"), ("XDG_CACHE_HOME", ".cache"),
                     ("XDG_DATA_HOME", ".local/share"), ("XDG_STATE_HOME", ".local/state")):
        (home / sub).mkdir(parents=True, exist_ok=True)
        os.environ[var] = str(home / sub)
    os.environ["ROS_LOG_DIR"] = str(home / ".ros" / "log")
    os.environ["PYTHONUNBUFFERED"] = "1"
    from orni_sim.ros.env import ensure_ros_env
    from orni_sim.base.errors import OrniError

    global _ENV_ERROR
    try:
        ensure_ros_env()         # the DDS configuration (orni_sim.ros.network) for this run and its children
    except OrniError as err:     # e.g. ORNI_DDS=shut: reported by pytest_configure, one line
        _ENV_ERROR = str(err)
    return home


_ENV_ERROR = None


_TEST_HOME = _setup_env()


def pytest_configure(config):
    if _ENV_ERROR:
        raise pytest.UsageError(f"orni tests: {_ENV_ERROR}")


def pytest_report_header(config):
    from orni_sim.ros.network import applied

    return [f"orni: ROS_DOMAIN_ID={os.environ['ROS_DOMAIN_ID']} HOME={_TEST_HOME} python={sys.executable}",
            f"orni: DDS: {applied().describe()}"]


def pytest_unconfigure(config):
    shutil.rmtree(_TEST_HOME, ignore_errors=True)


# -----------------------------------------------------------------------------
# fixtures
# -----------------------------------------------------------------------------
def _venv_prefix() -> Path:
    """The prefix holding the ament index: the running venv, else <repo>/.venv."""
    if (Path(sys.prefix) / "share" / "ament_index" / "resource_index").is_dir():
        return Path(sys.prefix)
    return Path(os.environ.get("ORNI_VENV", REPO_ROOT / ".venv"))


@pytest.fixture(scope="session")
def repo_root() -> Path:
    return REPO_ROOT


@pytest.fixture(scope="session")
def venv_prefix() -> Path:
    p = _venv_prefix()
    if not (p / "bin" / "python").exists():
        pytest.fail(f"the orni venv {p} is missing; create it with: make venv", pytrace=False)
    return p


@pytest.fixture(scope="session")
def venv_python(venv_prefix) -> Path:
    return venv_prefix / "bin" / "python"


@pytest.fixture(scope="session")
def ros2_exe(venv_prefix) -> Path:
    p = venv_prefix / "bin" / "ros2"
    if not p.is_file():
        pytest.fail(f"{p} is missing; install it with: make venv", pytrace=False)
    return p


@pytest.fixture(scope="session")
def ros_env(venv_prefix) -> dict:
    """Environment for ROS subprocesses: this run's domain, its DDS configuration, temp HOME, venv first on PATH."""
    try:
        import rclpy  # noqa: F401
        import orni_msgs.msg  # noqa: F401
    except ImportError as exc:
        pytest.fail(f"ROS 2 / orni_msgs not importable with {sys.executable} ({exc}); "
                    f"run the tests with: make test  (or repair the venv with: make venv)", pytrace=False)
    env = dict(os.environ)
    env["PATH"] = os.pathsep.join([str(venv_prefix / "bin"), env.get("PATH", "")])
    parts = [p for p in env.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    if str(venv_prefix) not in parts:
        env["AMENT_PREFIX_PATH"] = os.pathsep.join(parts + [str(venv_prefix)])
    return env
