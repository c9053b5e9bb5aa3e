"""The Makefile's README commands: `make run` runs `orni run` (no stale "not implemented" branch), `make test`
runs the whole suite, `make test-fast` the unit tests that are not slow."""
from __future__ import annotations

import os
import shutil
import subprocess

import pytest


def _dry(repo_root, *args) -> list:
    if shutil.which("make") is None:
        pytest.fail("make is not installed (the README's two commands need it)", pytrace=False)
    # not the variables of a `make test` this runs under (MAKEFLAGS carries its command-line overrides)
    env = {k: v for k, v in os.environ.items() if k not in ("MAKEFLAGS", "MFLAGS", "MAKELEVEL", "ARGS", "PYTEST_ARGS")}
    r = subprocess.run(["make", "-n", *args], cwd=repo_root, capture_output=True, text=True, timeout=60, env=env)
    assert r.returncode == 0, r.stderr
    return [ln for ln in r.stdout.splitlines() if ln.strip()]


def test_make_run_is_orni_run(repo_root):
    lines = _dry(repo_root, "run", "ARGS=config/scenarios/pi_nominal.yaml -o out")
    assert lines[0] == "python3 tools/bootstrap.py", lines          # the venv first (idempotent)
    assert lines[1:] == [".venv/bin/orni run config/scenarios/pi_nominal.yaml -o out"], lines
    assert "not implemented" not in (repo_root / "Makefile").read_text()


def test_make_test_is_the_whole_suite_and_test_fast_the_unit_loop(repo_root):
    full = _dry(repo_root, "test")[-1]
    fast = _dry(repo_root, "test-fast")[-1]
    assert full.endswith("-m pytest -q -ra  tests") and " -m \"" not in full, full
    assert fast.endswith("-m pytest -q -ra -m \"unit and not slow\" tests"), fast
