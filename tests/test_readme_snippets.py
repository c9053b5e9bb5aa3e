"""The README's snippets run as written.

Extracted from README.md itself: the Python example is run and its output checked; `orni --help` and each
verb of the verb table have their --help run; every shell command of the fenced blocks is either run (the
short ones), or, for the long ones (``make run``, ``make test``, ``orni run``, a rerun web server), checked
to exist: the Makefile target, or each option it uses in the program's own --help.  A README command this
test does not know fails it, so a new snippet cannot go unchecked."""
from __future__ import annotations

import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text(encoding="utf-8")
BIN = Path(sys.executable).parent
BLOCK = re.compile(r"^```(\w*)\n(.*?)^```", re.S | re.M)


def blocks(lang: str) -> list:
    return [body for lg, body in BLOCK.findall(README) if lg == lang]


def shell_commands() -> list:
    """Every command line of the README's bash blocks, comments dropped."""
    out = []
    for body in blocks("bash"):
        for ln in body.splitlines():
            cmd = re.split(r"\s+#\s", " " + ln, maxsplit=1)[0].strip()
            if cmd and not cmd.startswith("#"):
                out.append(cmd)
    return out


def run(args, cwd=ROOT, timeout=120) -> subprocess.CompletedProcess:
    return subprocess.run(args, cwd=cwd, capture_output=True, text=True, timeout=timeout,
                          env={**os.environ, "PATH": f"{BIN}{os.pathsep}{os.environ.get('PATH', '')}"})


def prog(word: str) -> str:
    """A README program name as the venv's executable (orni, rerun, ros2 live in the venv's bin)."""
    return str(BIN / word) if (BIN / word).exists() else word


def verbs_of_help(text: str) -> list:
    """The verbs `orni --help` lists: argparse's sub-command lines (4 spaces, the verb, its help)."""
    part = text.split("positional arguments:", 1)[-1].split("options:", 1)[0]
    return re.findall(r"^ {4}([a-z][\w-]*)(?: {2,}|$)", part, re.M)


def readme_verbs() -> list:
    return re.findall(r"^\| `orni (\w+)` \|", README, re.M)


def test_orni_help_and_the_verb_table_agree():
    r = run([prog("orni"), "--help"])
    assert r.returncode == 0, r.stderr
    verbs = verbs_of_help(r.stdout)
    assert len(verbs) >= 10, r.stdout
    assert sorted(readme_verbs()) == sorted(verbs), "README's verb table differs from `orni --help`"


@pytest.mark.parametrize("verb", readme_verbs())
def test_each_verb_has_help(verb, ros_env):
    # ros_env: `orni run` / `orni replay` import the ROS side even for --help (a `ros` test, tests/conftest.py)
    r = run([prog("orni"), verb, "--help"])
    assert r.returncode == 0, r.stderr
    assert r.stdout.startswith(f"usage: orni {verb}"), r.stdout[:200]


def test_the_python_example_runs_and_prints_what_it_says():
    (code,) = blocks("python")
    assert "from orni.lanes import run_scenario" in code
    r = run([sys.executable, "-c", code], timeout=300)
    assert r.returncode == 0, r.stderr
    lines = r.stdout.splitlines()
    assert len(lines) == 2, r.stdout
    rms = {}
    for ln in lines:
        m = re.fullmatch(r"(\w+) (flies|diverged) (\d+\.\d{4}) rad/s", ln)
        assert m, ln
        assert m.group(2) == "flies", ln
        rms[m.group(1)] = float(m.group(3))
    # the example's comment: PI with Cm_alpha x 0.5, the ABC lowers the error (docs/results.md)
    assert set(rms) == {"pi_cma_half", "pi_cma_half_abc"}
    assert 0.0 < rms["pi_cma_half_abc"] < rms["pi_cma_half"] < 0.1


def _makefile_targets() -> set:
    return set(re.findall(r"^([\w-]+):", (ROOT / "Makefile").read_text(encoding="utf-8"), re.M))


def _help_has_options(cmd: list, options: list) -> None:
    r = run(cmd + ["--help"])
    assert r.returncode == 0, (cmd, r.stderr)
    for o in options:
        assert re.search(rf"(^|[\s\[,]){re.escape(o)}\b", r.stdout), f"{' '.join(cmd)} --help has no {o}"


def _opts(words: list) -> list:
    return [w for w in words if w.startswith("-")]


def check_command(cmd: str, tmp: Path) -> str:
    """Run or check one README command; returns how it was checked."""
    words = shlex.split(cmd)
    if cmd.startswith("git clone <this repository>"):
        return "placeholder (the reader's own clone)"
    if words[:2] == ["source", ".venv/bin/activate"]:
        assert (BIN / "activate").is_file() and (BIN / "orni").is_file() and (BIN / "ros2").is_file()
        return "the venv's activate, orni and ros2 exist"
    if words[0] == "make":
        assert len(words) == 2 and words[1] in _makefile_targets(), f"Makefile has no target {words[1:]}"
        return "Makefile target"
    if words[:2] == ["orni", "run"]:                  # a 30-s lockstep graph: tests/test_sil_*.py fly it
        _help_has_options([prog("orni"), "run"], _opts(words))
        return "options in orni run --help"
    if words[0] == "rerun":                            # a web server: runs until stopped
        _help_has_options([prog("rerun")], _opts(words))
        assert "--bind" in words and words[words.index("--bind") + 1] == "127.0.0.1", "rerun must bind loopback"
        return "options in rerun --help"
    if words[:2] == ["orni", "report"]:                # on a recording made from a batch run, as written
        mcap = tmp / words[2]
        mcap.parent.mkdir(parents=True, exist_ok=True)
        r = run([sys.executable, "-m", "orni.recording.from_batch", "default", str(mcap)], timeout=300)
        assert r.returncode == 0, r.stderr
        r = run([prog("orni"), *words[1:]], cwd=tmp, timeout=300)
        assert r.returncode == 0, r.stderr
        outdir = tmp / words[words.index("-o") + 1]
        assert (outdir / "run.png").stat().st_size > 10_000
        assert "rms_tracking_error_cycleavg_radps" in (outdir / "run_metrics.json").read_text()
        return "ran"
    raise AssertionError(f"README command not known to this test: {cmd!r} (add how to check it)")


def test_every_shell_command_runs_or_exists(tmp_path, ros_env):
    cmds = shell_commands()
    assert "make run" in cmds and "make test" in cmds
    how = {c: check_command(c, tmp_path) for c in cmds}
    assert "ran" in how.values(), how


def test_ci_runs_make_test():
    ci = (ROOT / ".ci" / "run").read_text(encoding="utf-8")
    assert re.search(r"^make test$", ci, re.M), "CI must run the README's `make test`"
