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

Markers (registered and assigned here, in ``pytest_collection_modifyitems``): every test is exactly one
of ``unit`` (no ROS graph) and ``ros``, and maybe ``slow``; ``make test-fast`` runs ``-m "unit and not
slow"``, ``make test`` everything.  A ``unit`` test that starts ROS fails, naming ROS_TESTS below.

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


# -----------------------------------------------------------------------------
# markers: every test is exactly one of `unit` / `ros`, and maybe `slow` (assigned here, centrally)
# -----------------------------------------------------------------------------
MARKERS = {
    "unit": "no ROS graph (no rclpy node, no orni node process, no ros2 command): `make test-fast` runs these",
    "ros": "starts a ROS graph: rclpy nodes in the test, orni nodes, orni run / replay, the ros2 shim",
    "slow": "a colcon build, npm / Foxglove readers, a soak, a campaign-length run, or a unit test of 3+ s here",
}
#: fixtures whose users start ROS (they give a ROS environment to subprocesses)
ROS_FIXTURES = ("ros_env", "ros2_exe")
#: tests that start ROS without those fixtures (module, or module::test-name prefix).  A unit test that
#: starts ROS fails with a line naming this table (the guard below), so the table cannot go stale silently.
ROS_TESTS = (
    "test_record_kill.py",                                  # the recorder node, killed
    "test_record_readers.py::test_mcap_reader_decodes", "test_record_readers.py::test_rosbags_reader_decodes",
    "test_record_readers.py::test_orni_reader_series", "test_record_readers.py::test_rosbag2_profile",
    "test_replay_report.py::test_replay_into_recorder",      # replay -> recorder node
    "test_rerun_views.py::test_live_viewer",                 # the viewer node
)
#: slow tests (module, or module::test-name prefix), ROS or unit alike: colcon, npm / Foxglove, soaks, the
#: campaign, and the unit tests that take 3 s or more on this 2-core machine (CLI subprocesses, sweeps,
#: recordings damaged and recovered, the plain-Python backend, a cold numba cache)
SLOW_TESTS = (
    "test_foundation_colcon.py", "test_foxglove_readers.py", "test_sil_soak.py", "test_series_spill.py::test_soak",
    "test_campaign_claims.py", "test_campaign_determinism.py", "test_markers.py",
    "test_sweep_run.py", "test_sweep_damage.py", "test_sweep_spec.py::test_cli", "test_record_damage.py",
    "test_record_badinput.py", "test_replay_report.py", "test_controllers.py::test_rate_p_runs",
    "test_model_config.py::test_cli", "test_model_backend.py::test_concurrent_cold_cache",
    "test_model_backend.py::test_trim_and_2s_trajectory", "test_model_backend.py::test_fallback_to_python",
    "test_model_layouts.py::test_params_are_packed_by_name", "test_net_closed.py::test_loopback_helpers",
    "test_lanes.py::test_every_lane_is_bit_identical", "test_lanes.py::test_without_numba",
    "test_lanes.py::test_python_fallback", "test_model_trim.py::test_floquet",
    "test_cli_streams.py::test_orni_sim", "test_cli_streams.py::test_orni_campaign",
    "test_cli_help.py::test_model_cli_airspeed", "test_rerun_views.py::test_offline_rrd",
    "test_architecture_doc.py::test_names_it_gives", "test_control_pilot_scenario.py::test_orni_sim_bad_input",
    "test_model_backend.py::test_deterministic_across", "test_controllers.py::test_indi_lane_is_bit_identical",
)


def _matches(item, table) -> bool:
    name = f"{item.path.name}::{item.name}"
    return any(name == t or name.startswith(t) if "::" in t else item.path.name == t for t in table)


def pytest_configure(config):
    for name, text in MARKERS.items():
        config.addinivalue_line("markers", f"{name}: {text}")
    if _ENV_ERROR:
        raise pytest.UsageError(f"orni tests: {_ENV_ERROR}")


@pytest.hookimpl(tryfirst=True)          # before `-m` deselects: every collected test is marked
def pytest_collection_modifyitems(config, items):
    """`ros` for the users of ROS_FIXTURES and the ROS_TESTS, `unit` for every other test (exactly one of the
    two, whatever a test file marks itself), `slow` for SLOW_TESTS.  ``ORNI_MARKER_REPORT=FILE``: write
    {nodeid: [markers]} of every collected test there (tests/test_markers.py checks the partition)."""
    for item in items:
        own = {m.name for m in item.iter_markers()}
        ros = "ros" in own or any(f in item.fixturenames for f in ROS_FIXTURES) or _matches(item, ROS_TESTS)
        if "unit" in own and ros:
            raise pytest.UsageError(f"{item.nodeid}: marked unit but starts ROS (tests/conftest.py)")
        item.add_marker("ros" if ros else "unit")
        if _matches(item, SLOW_TESTS):
            item.add_marker("slow")
        kinds = [k for k in ("unit", "ros") if item.get_closest_marker(k)]
        assert len(kinds) == 1, (item.nodeid, kinds)
    if os.environ.get("ORNI_MARKER_REPORT"):
        import json

        Path(os.environ["ORNI_MARKER_REPORT"]).write_text(json.dumps(
            {it.nodeid: sorted({m.name for m in it.iter_markers()} & set(MARKERS)) for it in items}))


def _no_ros(what: str):
    def refuse(*a, **k):
        raise AssertionError(f"a `unit` test {what}: it starts ROS, so it belongs in `ros` "
                             f"(add it to ROS_TESTS in tests/conftest.py, or use the ros_env fixture)")
    return refuse


#: executables and modules whose start means a ROS graph (the orni nodes, the ros2 shim)
_ROS_PROGRAMS = ("plant", "mrac", "pilot", "recorder", "viewer", "ros2")


def _starts_ros(argv) -> bool:
    args = [str(a) for a in (argv if isinstance(argv, (list, tuple)) else [argv])]
    if any(Path(a).name in _ROS_PROGRAMS or a.startswith("orni.nodes.") for a in args):
        return True
    words = [Path(a).name for a in args]
    if "orni" in words or ("-m" in args and "orni" in args):     # the CLI: `orni run`, `orni replay` (not --to-rerun)
        i = max(i for i, w in enumerate(args) if Path(w).name == "orni") + 1
        verb = args[i] if i < len(args) else ""
        return verb == "run" or (verb == "replay" and "--to-rerun" not in args)
    return False


class _RosGuard:
    """While a `unit` test is set up and run (its fixtures of every scope included), starting ROS -- rclpy.init
    in the test process, an orni node, the ros2 shim or `orni run` / `orni replay` as a subprocess -- fails at
    once, so the markers cannot silently lie and `make test-fast` stays ROS-free."""

    def __init__(self):
        self.saved = []

    def __enter__(self):
        import subprocess

        real = subprocess.Popen

        class Popen(real):
            def __init__(self, args, *a, **k):
                if _starts_ros(args):
                    shown = " ".join(map(str, args if isinstance(args, (list, tuple)) else [args]))
                    _no_ros(f"ran {shown[:160]}")()
                super().__init__(args, *a, **k)

        self.saved.append((subprocess, "Popen", real))
        subprocess.Popen = Popen
        try:
            import rclpy
        except ImportError:
            return self
        self.saved.append((rclpy, "init", rclpy.init))
        rclpy.init = _no_ros("called rclpy.init")
        return self

    def __exit__(self, *exc):
        while self.saved:
            mod, name, val = self.saved.pop()
            setattr(mod, name, val)
        return False


def _guard(item):
    import contextlib

    return _RosGuard() if item.get_closest_marker("unit") is not None else contextlib.nullcontext()


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_setup(item):     # the fixtures of every scope are set up here: guarded as well
    with _guard(item):
        yield


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_call(item):
    with _guard(item):
        yield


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
