"""The markers (tests/conftest.py): every test exactly one of unit / ros, slow optional; a `unit` test that
starts ROS fails with a line saying where it belongs; `make test-fast` selects `unit and not slow`."""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent


def _pytest(*args, env=None, timeout=600):
    env = {**(os.environ if env is None else env), "COLUMNS": "400"}       # summary lines not cut short
    return subprocess.run([sys.executable, "-m", "pytest", "-p", "no:cacheprovider", *args], capture_output=True,
                          text=True, cwd=HERE.parent, env=env, timeout=timeout)


def test_the_guard_fails_a_unit_test_that_starts_ros():
    r = _pytest("-q", "-rA", str(HERE / "markers_selfcheck" / "check_guard.py"))
    out = r.stdout
    assert r.returncode == 1, out
    for name in ("test_unit_that_calls_rclpy_init", "test_unit_that_starts_orni_run",
                 "test_unit_that_starts_a_node_executable"):
        line = next(ln for ln in out.splitlines() if ln.startswith("FAILED") and name in ln)
        assert "belongs in `ros` (add it to ROS_TESTS in tests/conftest.py" in line, line
    assert any(ln.startswith("PASSED") and "test_unit_that_runs_orni_sim_help" in ln for ln in out.splitlines()), out
    assert any(ln.startswith("PASSED") and "test_ros_by_its_fixture" in ln for ln in out.splitlines()), out
    r = _pytest("-q", "-m", "ros", str(HERE / "markers_selfcheck" / "check_guard.py"))
    assert r.returncode == 0 and "1 passed, 4 deselected" in r.stdout, r.stdout


def test_every_test_is_exactly_one_of_unit_and_ros(tmp_path):
    """The whole suite collected: unit and ros partition it (no test drops out of both), slow is a subset."""
    report = tmp_path / "markers.json"
    env = {**os.environ, "ORNI_MARKER_REPORT": str(report)}
    r = _pytest("--collect-only", "-q", "tests", env=env)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    marks = json.loads(report.read_text())
    assert len(marks) > 500
    for nodeid, m in marks.items():
        assert ("unit" in m) != ("ros" in m), (nodeid, m)
    unit = {n for n, m in marks.items() if "unit" in m}
    fast = {n for n in unit if "slow" not in marks[n]}
    print(f"markers: {len(marks)} tests: {len(unit)} unit ({len(fast)} fast), {len(marks) - len(unit)} ros, "
          f"{sum('slow' in m for m in marks.values())} slow")
    assert fast and len(marks) - len(unit) > 100
