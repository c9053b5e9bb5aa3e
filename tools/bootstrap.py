#!/usr/bin/env python3
"""Create or refresh the project-local venv (``.venv``) -- stdlib only.

What it does, each step skipped when the content hash it depends on is
unchanged (stamps live in ``.venv/.orni/stamps``):

1. ``python3.11 -m venv .venv`` (recreated if its interpreter is broken).
2. ``pip install -r requirements.lock`` -- ROS 2 Kilted from PyPI, pinned.
3. Build ``orni_msgs`` with system CMake into the venv prefix
   (AMENT_PREFIX_PATH = CMAKE_PREFIX_PATH = .venv, -DBUILD_TESTING=OFF).
4. ``pip install -e`` the three Python packages ``orni``, ``orni_sim``,
   ``orni_control`` (editable: source edits need no reinstall).
5. Register them in the ament index (``share/ament_index/resource_index/
   packages/<pkg>``, ``share/<pkg>/package.xml``) and write
   ``.venv/lib/<pkg>/<exe>`` for every console script, so that
   ``ros2 run <pkg> <exe>`` finds them as ros2run does.
6. Install the ``ros2`` shim (tools/ros2) as ``.venv/bin/ros2``.
7. Compile the numba flight-model, controller and lane kernels into their cache.
8. When ``node`` and ``npm`` are on PATH: ``npm ci`` in ``tests/foxglove``
   (Foxglove's MCAP / ROS 2 readers, pinned by its ``package-lock.json``) for
   tests/test_foxglove_readers.py; without them, one line says so.
9. Health probe: import rclpy and orni_msgs, resolve every executable through
   ament_index_python.  A failure with up-to-date stamps means the venv was
   damaged: the stamps are dropped and every step re-run once.

Usage::

    python3 tools/bootstrap.py             # create / refresh (idempotent)
    python3 tools/bootstrap.py --check     # report only; exit 1 if not ready
    python3 tools/bootstrap.py --recreate  # delete .venv and build it anew
    python3 tools/bootstrap.py --relock    # re-resolve tools/requirements.in -> requirements.lock
"""
from __future__ import annotations

import argparse
import fcntl
import hashlib
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
LOCK_FILE = ROOT / "requirements.lock"
REQUIREMENTS_IN = ROOT / "tools" / "requirements.in"
SHIM_SRC = ROOT / "tools" / "ros2"
PY_VERSION = (3, 11)  # the ROS 2 Kilted PyPI wheels are cp311

#: python ROS packages: ament package name -> source dir (holds setup.py, package.xml)
PY_PACKAGES = {
    "orni": ROOT,
    "orni_sim": ROOT / "orni_sim",
    "orni_control": ROOT / "orni_control",
}
MSGS_DIR = ROOT / "orni_msgs"
#: npm project holding Foxglove's readers for the recording tests (node_modules is git-ignored)
NPM_DIR = ROOT / "tests" / "foxglove"
#: console scripts that stay in <venv>/bin (on PATH); every other one is a
#: `ros2 run <pkg> <exe>` executable in <venv>/lib/<pkg>/
CLI_SCRIPTS = {"orni"}

REPAIR_HINT = "repair it with: make venv  (or: python3 tools/bootstrap.py --recreate)"


class BootstrapError(Exception):
    pass


def log(msg: str) -> None:
    print(f"bootstrap: {msg}", file=sys.stderr, flush=True)


def venv_dir() -> Path:
    return Path(os.environ.get("ORNI_VENV", str(ROOT / ".venv"))).absolute()


# ----------------------------------------------------------------------------
# hashing and stamps
# ----------------------------------------------------------------------------
def hash_files(paths, extra: str = "") -> str:
    h = hashlib.sha256(extra.encode())
    for p in sorted(Path(x) for x in paths):
        h.update(str(p.relative_to(ROOT)).encode() + b"\0")
        h.update(p.read_bytes() if p.is_file() else b"<missing>")
        h.update(b"\0")
    return h.hexdigest()


class Stamps:
    def __init__(self, venv: Path):
        self.dir = venv / ".orni" / "stamps"

    def get(self, name: str) -> str:
        p = self.dir / name
        return p.read_text().strip() if p.is_file() else ""

    def ok(self, name: str, key: str) -> bool:
        return self.get(name) == key

    def set(self, name: str, key: str) -> None:
        self.dir.mkdir(parents=True, exist_ok=True)
        tmp = self.dir / f".{name}.tmp"
        tmp.write_text(key + "\n")
        tmp.replace(self.dir / name)

    def clear(self) -> None:
        if self.dir.is_dir():
            shutil.rmtree(self.dir)


def write_if_changed(path: Path, text: str, mode: "int | None" = None) -> bool:
    """Write ``text`` to ``path`` unless identical; returns True if written."""
    if path.is_file() and path.read_text() == text:
        if mode is not None and (path.stat().st_mode & 0o777) != mode:
            path.chmod(mode)
        return False
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(text)
    if mode is not None:
        tmp.chmod(mode)
    tmp.replace(path)
    return True


# ----------------------------------------------------------------------------
# subprocesses
# ----------------------------------------------------------------------------
def clean_env(venv: Path) -> dict:
    env = dict(os.environ)
    for k in ("PYTHONPATH", "PYTHONHOME", "VIRTUAL_ENV", "PIP_REQUIRE_VIRTUALENV"):
        env.pop(k, None)
    env["VIRTUAL_ENV"] = str(venv)
    env["PATH"] = os.pathsep.join([str(venv / "bin"), env.get("PATH", "")])
    # nothing run here starts DDS (cmake, pip, imports); the DDS policy is orni_sim.ros.network's
    env["PIP_DISABLE_PIP_VERSION_CHECK"] = "1"
    return env


def run_logged(cmd, logfile: Path, env: dict, what: str, cwd: "Path | None" = None) -> None:
    logfile.parent.mkdir(parents=True, exist_ok=True)
    with open(logfile, "a") as fh:
        fh.write(f"\n$ {' '.join(map(str, cmd))}\n")
        fh.flush()
        rc = subprocess.call([str(c) for c in cmd], stdout=fh, stderr=subprocess.STDOUT,
                             env=env, cwd=str(cwd) if cwd else None)
    if rc != 0:
        tail = []
        try:
            lines = [ln for ln in logfile.read_text(errors="replace").splitlines()
                     if ln.strip() and "is ignored: it is neither a file nor a directory" not in ln]
            tail = lines[-15:]
        except OSError:
            pass
        for ln in tail:
            print(f"    {ln}", file=sys.stderr)
        raise BootstrapError(f"{what} failed (exit {rc}); full log: {logfile}")


# ----------------------------------------------------------------------------
# steps
# ----------------------------------------------------------------------------
def find_base_python() -> str:
    cand = os.environ.get("ORNI_PYTHON")
    if cand:
        return cand
    if sys.version_info[:2] == PY_VERSION:
        return sys.executable
    name = f"python{PY_VERSION[0]}.{PY_VERSION[1]}"
    found = shutil.which(name)
    if found:
        return found
    raise BootstrapError(
        f"Python {PY_VERSION[0]}.{PY_VERSION[1]} is required (the ROS 2 Kilted wheels are cp311); "
        f"this is {sys.version.split()[0]} and no {name} is on PATH; set ORNI_PYTHON=/path/to/{name}")


def venv_python(venv: Path) -> Path:
    return venv / "bin" / "python"


def venv_works(venv: Path) -> bool:
    py = venv_python(venv)
    if not py.exists():
        return False
    try:
        out = subprocess.run([str(py), "-c", "import sys; print('%d.%d' % sys.version_info[:2])"],
                             capture_output=True, text=True, timeout=60, env=clean_env(venv))
    except (OSError, subprocess.TimeoutExpired):
        return False
    return out.returncode == 0 and out.stdout.strip() == "%d.%d" % PY_VERSION


def step_venv(venv: Path, stamps: Stamps, recreate: bool) -> None:
    if venv.exists() and (recreate or not venv_works(venv)):
        log(f"{'recreating' if recreate else 'venv interpreter is broken; recreating'} {venv}")
        shutil.rmtree(venv)
    if not venv_python(venv).exists():
        base = find_base_python()
        log(f"creating {venv} with {base}")
        t0 = time.monotonic()
        subprocess.check_call([base, "-m", "venv", str(venv)])
        (venv / ".gitignore").write_text("# created by tools/bootstrap.py\n*\n")
        stamps.clear()
        log(f"  venv created in {time.monotonic() - t0:.1f} s")


def lock_key(venv: Path) -> str:
    return hash_files([LOCK_FILE], extra="py%d.%d" % PY_VERSION)


def step_pip(venv: Path, stamps: Stamps, repair: bool = False) -> bool:
    if not LOCK_FILE.is_file():
        raise BootstrapError(f"{LOCK_FILE} is missing; restore it from git or run: python3 tools/bootstrap.py --relock")
    key = lock_key(venv)
    if stamps.ok("pip", key):
        return False
    n = sum(1 for ln in LOCK_FILE.read_text().splitlines() if ln.strip() and not ln.startswith("#"))
    log(f"installing {n} pinned packages from {LOCK_FILE.name} (first run: about a minute)")
    t0 = time.monotonic()
    # a repair reinstalls every pinned package: pip trusts dist-info that outlived its files
    extra = ["--force-reinstall", "--no-deps"] if repair else []
    run_logged([venv_python(venv), "-m", "pip", "install", "--require-virtualenv",
                "--no-input", *extra, "-r", LOCK_FILE],
               venv / ".orni" / "pip.log", clean_env(venv), "pip install -r requirements.lock")
    stamps.set("pip", key)
    log(f"  packages installed in {time.monotonic() - t0:.1f} s")
    return True


#: lock entries the orni_msgs build depends on (a new pure-Python dependency must not rebuild it)
_MSGS_BUILD_DEPS = ("ros-", "catkin-pkg==", "empy==", "lark==", "ninja==", "numpy==")


def msgs_key(venv: Path) -> str:
    files = [MSGS_DIR / "CMakeLists.txt", MSGS_DIR / "package.xml"]
    files += sorted(MSGS_DIR.glob("msg/*.msg")) + sorted(MSGS_DIR.glob("srv/*.srv"))
    deps = [ln.strip() for ln in LOCK_FILE.read_text().splitlines() if ln.startswith(_MSGS_BUILD_DEPS)]
    return hash_files(files, extra="py%d.%d\n" % PY_VERSION + "\n".join(deps))


def step_msgs(venv: Path, stamps: Stamps) -> bool:
    key = msgs_key(venv)
    if stamps.ok("orni_msgs", key):
        return False
    cmake = shutil.which("cmake")
    if not cmake:
        raise BootstrapError("cmake not found on PATH; install it (apt-get install cmake) and re-run make venv")
    build = venv / ".orni" / "build" / "orni_msgs"
    manifest = build / "install_manifest.txt"
    if manifest.is_file():  # drop what the previous build installed (removed messages)
        for line in manifest.read_text().splitlines():
            p = Path(line.strip())
            if line.strip() and p.is_file() and venv in p.parents:
                p.unlink()
    if build.exists():
        shutil.rmtree(build)
    build.mkdir(parents=True)
    env = clean_env(venv)
    env["AMENT_PREFIX_PATH"] = str(venv)
    env["CMAKE_PREFIX_PATH"] = str(venv)
    logfile = venv / ".orni" / "orni_msgs-build.log"
    if logfile.exists():
        logfile.unlink()
    log("building orni_msgs (rosidl, CMake) into the venv")
    t0 = time.monotonic()
    gen = ["-G", "Ninja"] if (venv / "bin" / "ninja").exists() or shutil.which("ninja") else []
    run_logged([cmake, "-S", MSGS_DIR, "-B", build, *gen,
                f"-DCMAKE_INSTALL_PREFIX={venv}", f"-DPython3_EXECUTABLE={venv_python(venv)}",
                "-DBUILD_TESTING=OFF", "-DCMAKE_BUILD_TYPE=Release"],
               logfile, env, "cmake configure of orni_msgs")
    run_logged([cmake, "--build", build, "--parallel", str(os.cpu_count() or 2)],
               logfile, env, "cmake build of orni_msgs")
    run_logged([cmake, "--install", build], logfile, env, "cmake install of orni_msgs")
    stamps.set("orni_msgs", key)
    log(f"  orni_msgs built in {time.monotonic() - t0:.1f} s")
    return True


def py_key(venv: Path) -> str:
    files = []
    for d in PY_PACKAGES.values():
        files += [d / "setup.py", d / "setup.cfg", d / "package.xml"]
    return hash_files(files, extra=lock_key(venv))


def step_py(venv: Path, stamps: Stamps) -> bool:
    key = py_key(venv)
    if stamps.ok("python", key):
        return False
    log("installing orni, orni_sim, orni_control (editable)")
    t0 = time.monotonic()
    cmd = [venv_python(venv), "-m", "pip", "install", "--require-virtualenv", "--no-input",
           "--no-deps", "--no-build-isolation"]
    for d in PY_PACKAGES.values():
        cmd += ["-e", d]
    run_logged(cmd, venv / ".orni" / "pip.log", clean_env(venv), "pip install -e (orni packages)", cwd=ROOT)
    stamps.set("python", key)
    log(f"  installed in {time.monotonic() - t0:.1f} s")
    return True


_ENTRY_POINTS_PROBE = r"""
import json, sys
from importlib.metadata import distribution, PackageNotFoundError
out = {}
for name in sys.argv[1:]:
    try:
        dist = distribution(name)
    except PackageNotFoundError:
        out[name] = None
        continue
    out[name] = {ep.name: ep.value for ep in dist.entry_points if ep.group == 'console_scripts'}
print(json.dumps(out))
"""


def console_scripts(venv: Path) -> dict:
    out = subprocess.run([str(venv_python(venv)), "-c", _ENTRY_POINTS_PROBE, *PY_PACKAGES],
                         capture_output=True, text=True, env=clean_env(venv), cwd="/")
    if out.returncode != 0:
        raise BootstrapError(f"cannot read the console scripts of the orni packages: {out.stderr.strip()[-300:]}")
    data = json.loads(out.stdout.strip().splitlines()[-1])
    missing = [k for k, v in data.items() if v is None]
    if missing:
        raise BootstrapError(f"package(s) {', '.join(missing)} not installed in the venv")
    return data


EXE_TEMPLATE = """#!{python}
# Generated by tools/bootstrap.py -- `ros2 run {pkg} {exe}` finds this file
# through the ament index ({prefix}/share/ament_index/resource_index/packages/{pkg}).
import signal
import sys


def _quiet_exit(signum, frame):
    raise SystemExit(128 + signum)


# Ctrl-C / SIGTERM / SIGHUP while the interpreter is still importing: a quiet exit 128+N
for _sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
    signal.signal(_sig, _quiet_exit)
from {module} import {func}  # noqa: E402

signal.signal(signal.SIGINT, signal.default_int_handler)
signal.signal(signal.SIGTERM, signal.SIG_DFL)
signal.signal(signal.SIGHUP, signal.SIG_DFL)
if __name__ == "__main__":
    sys.exit({func}())
"""


def index_key(venv: Path) -> str:
    return py_key(venv) + "-" + hashlib.sha256(EXE_TEMPLATE.encode()).hexdigest()[:12]


def step_index(venv: Path, stamps: Stamps, force: bool) -> bool:
    """ament index entries + lib/<pkg>/<exe>; cheap file checks when unchanged."""
    key = index_key(venv)
    recorded = stamps.get("index")
    if not force and recorded.startswith(key + " "):
        expected = json.loads(recorded[len(key) + 1:])
        if all((venv / p).is_file() for p in expected):
            return False
    scripts = console_scripts(venv)
    written = []
    index = venv / "share" / "ament_index" / "resource_index" / "packages"
    for pkg, src in PY_PACKAGES.items():
        write_if_changed(index / pkg, "")
        written.append(f"share/ament_index/resource_index/packages/{pkg}")
        write_if_changed(venv / "share" / pkg / "package.xml", (src / "package.xml").read_text())
        written.append(f"share/{pkg}/package.xml")
        libdir = venv / "lib" / pkg
        wanted = {k: v for k, v in scripts[pkg].items() if k not in CLI_SCRIPTS}
        if libdir.is_dir():
            for old in libdir.iterdir():
                if old.is_file() and old.name not in wanted and "Generated by tools/bootstrap.py" in old.read_text(errors="replace")[:300]:
                    old.unlink()
        for exe, target in sorted(wanted.items()):
            module, _, func = target.partition(":")
            text = EXE_TEMPLATE.format(python=venv_python(venv), pkg=pkg, exe=exe, prefix=venv,
                                       module=module.strip(), func=func.strip().split()[0])
            write_if_changed(libdir / exe, text, mode=0o755)
            written.append(f"lib/{pkg}/{exe}")
            # pip also put a wrapper into bin/; ROS executables live in lib/<pkg>/ only
            stray = venv / "bin" / exe
            if stray.is_file() and f"from {module.strip()} import" in stray.read_text(errors="replace"):
                stray.unlink()
    stamps.set("index", key + " " + json.dumps(written))
    return True


def step_shim(venv: Path) -> bool:
    text = SHIM_SRC.read_text()
    lines = text.splitlines(keepends=True)
    if lines and lines[0].startswith("#!"):
        lines[0] = f"#!{venv_python(venv)}\n"
    return write_if_changed(venv / "bin" / "ros2", "".join(lines), mode=0o755)


_HEALTH_PROBE = r"""
import sys
import rclpy, numpy, yaml
import orni_msgs.msg as m, orni_msgs.srv as s
for t in ("State", "FailureState", "TailCommand", "PilotCommand", "ControllerStatus"):
    getattr(m, t)()
s.SetFailure.Request(); s.SetFailure.Response()
import orni, orni_sim, orni_control
from ament_index_python.packages import get_package_prefix
import os
for spec in sys.argv[1:]:
    pkg, exe = spec.split("/")
    p = os.path.join(get_package_prefix(pkg), "lib", pkg, exe)
    if not os.access(p, os.X_OK):
        raise SystemExit(f"executable {p} missing")
print("ok")
"""


def health(venv: Path) -> "str | None":
    """None if healthy, else a one-line reason."""
    if not venv_python(venv).exists():
        return f"{venv} does not exist"
    stamps = Stamps(venv)
    specs = []
    recorded = stamps.get("index")
    if recorded:
        try:
            for p in json.loads(recorded.split(" ", 1)[1]):
                if p.startswith("lib/"):
                    specs.append("/".join(p.split("/")[1:3]))
        except (ValueError, IndexError):
            return "stamp 'index' is corrupt"
    env = clean_env(venv)
    env["AMENT_PREFIX_PATH"] = str(venv)
    try:
        out = subprocess.run([str(venv_python(venv)), "-c", _HEALTH_PROBE, *specs],
                             capture_output=True, text=True, env=env, cwd="/", timeout=120)
    except (OSError, subprocess.TimeoutExpired) as exc:
        return f"venv python cannot run: {exc}"
    if out.returncode != 0 or "ok" not in out.stdout:
        last = (out.stderr.strip().splitlines() or ["no output"])[-1]
        return f"health probe failed: {last}"
    if not (venv / "bin" / "ros2").is_file():
        return "the ros2 shim .venv/bin/ros2 is missing"
    return None


def check(venv: Path) -> int:
    """Report only.  Exit 0 when the venv is complete and up to date."""
    if os.path.lexists(venv_python(venv)) and not venv_works(venv):
        print(f"bootstrap: error: the project venv {venv} is broken (its python does not run); "
              f"{REPAIR_HINT}", file=sys.stderr)
        return 1
    if not venv_python(venv).exists():
        print(f"bootstrap: error: the project venv {venv} is missing; create it with: make venv "
              f"(or: python3 tools/bootstrap.py)", file=sys.stderr)
        return 1
    stamps = Stamps(venv)
    stale = [name for name, key in (("pip", lock_key(venv)), ("orni_msgs", msgs_key(venv)),
                                     ("python", py_key(venv))) if not stamps.ok(name, key)]
    if not stamps.get("index").startswith(index_key(venv) + " "):
        stale.append("index")
    tools = node_tools()
    if tools is not None and not (stamps.ok("npm", npm_key(tools[2])) and npm_installed()):
        stale.append("npm")
    if stale:
        print(f"bootstrap: error: the project venv {venv} is out of date ({', '.join(stale)}); "
              f"update it with: make venv", file=sys.stderr)
        return 1
    reason = health(venv)
    if reason:
        print(f"bootstrap: error: the project venv {venv} is broken ({reason}); {REPAIR_HINT}", file=sys.stderr)
        return 1
    print(f"bootstrap: {venv} is up to date", file=sys.stderr)
    return 0


def kernels_key(venv: Path) -> str:
    model = ROOT / "orni_sim" / "orni_sim" / "model"
    base = ROOT / "orni_sim" / "orni_sim" / "base"
    files = sorted(model.rglob("*.py")) + [base / "kernelkit.py", base / "layout.py",
                                           ROOT / "orni" / "lane_kernels.py"]
    files += sorted((ROOT / "orni_control" / "orni_control" / "core").glob("*.py"))
    return hash_files([f for f in files if f.is_file()], extra=lock_key(venv))


def step_kernels(venv: Path, stamps: Stamps) -> bool:
    """Compile the numba kernels once into their on-disk cache, so the first node or
    test process does not spend 10-20 s compiling (and trip a start-up timeout)."""
    key = kernels_key(venv)
    if stamps.ok("kernels", key):
        return False
    log("compiling the flight-model, controller and lane kernels (numba cache, once)")
    t0 = time.monotonic()
    run_logged([venv_python(venv), "-m", "orni_sim.model.backend"], venv / ".orni" / "kernels.log",
               clean_env(venv), "numba kernel warm-up", cwd=ROOT)
    run_logged([venv_python(venv), "-m", "orni.lanes"], venv / ".orni" / "kernels-lanes.log",
               clean_env(venv), "numba controller / lane kernel warm-up", cwd=ROOT)
    stamps.set("kernels", key)
    log(f"  compiled in {time.monotonic() - t0:.1f} s")
    return True


def node_tools() -> "tuple[str, str, str] | None":
    """(node, npm, node version) when both are on PATH, else None."""
    node, npm = shutil.which("node"), shutil.which("npm")
    if not node or not npm:
        return None
    try:
        out = subprocess.run([node, "--version"], capture_output=True, text=True, timeout=30)
    except (OSError, subprocess.TimeoutExpired):
        return None
    if out.returncode != 0:
        return None
    return node, npm, out.stdout.strip()


def npm_key(version: str) -> str:
    return hash_files([NPM_DIR / "package.json", NPM_DIR / "package-lock.json"], extra=f"node {version}")


def npm_installed() -> bool:
    # npm ci writes node_modules/.package-lock.json last; a deleted node_modules re-installs
    return (NPM_DIR / "node_modules" / ".package-lock.json").is_file()


def step_npm(venv: Path, stamps: Stamps) -> bool:
    """``npm ci`` of Foxglove's readers (tests/foxglove), keyed on its lockfile and the node version."""
    tools = node_tools()
    if tools is None:
        log("node/npm not on PATH: Foxglove's readers (tests/foxglove) not installed; their test will skip")
        return False
    _node, npm, version = tools
    key = npm_key(version)
    if stamps.ok("npm", key) and npm_installed():
        return False
    log(f"installing Foxglove's MCAP readers (npm ci in tests/foxglove, node {version})")
    t0 = time.monotonic()
    env = clean_env(venv)
    env["NPM_CONFIG_UPDATE_NOTIFIER"] = "false"
    run_logged([npm, "ci", "--no-audit", "--no-fund", "--ignore-scripts"], venv / ".orni" / "npm.log", env,
               "npm ci in tests/foxglove", cwd=NPM_DIR)
    stamps.set("npm", key)
    log(f"  installed in {time.monotonic() - t0:.1f} s")
    return True


def ensure(venv: Path, recreate: bool = False) -> int:
    t0 = time.monotonic()
    stamps = Stamps(venv)
    step_venv(venv, stamps, recreate)
    for attempt in (1, 2):
        changed = step_pip(venv, stamps, repair=attempt == 2)
        changed |= step_msgs(venv, stamps)
        changed |= step_py(venv, stamps)
        changed |= step_index(venv, stamps, force=changed)
        changed |= step_shim(venv)
        step_kernels(venv, stamps)
        changed |= step_npm(venv, stamps)
        reason = health(venv)
        if reason is None:
            break
        if attempt == 1:
            log(f"venv is damaged ({reason}); re-running every step")
            stamps.clear()
            if not venv_works(venv):
                step_venv(venv, stamps, recreate=True)
            continue
        raise BootstrapError(f"the venv {venv} is still broken after a repair ({reason}); "
                             f"recreate it with: python3 tools/bootstrap.py --recreate")
    dt = time.monotonic() - t0
    log(f"{venv} ready ({'updated' if changed else 'up to date, nothing rebuilt'}, {dt:.1f} s)")
    return 0


def relock(venv_unused: Path) -> int:
    """Resolve tools/requirements.in in a throw-away venv and write requirements.lock."""
    base = find_base_python()
    with tempfile.TemporaryDirectory(prefix="orni-relock-") as tmp:
        subprocess.check_call([base, "-m", "venv", f"{tmp}/v"])
        report = Path(tmp) / "report.json"
        out = subprocess.run([f"{tmp}/v/bin/python", "-m", "pip", "install", "-q", "--dry-run",
                              "--ignore-installed", "--report", str(report), "-r", str(REQUIREMENTS_IN)],
                             capture_output=True, text=True)
        if out.returncode != 0:
            raise BootstrapError("resolving tools/requirements.in failed: "
                                 + (out.stderr.strip().splitlines() or ["?"])[-1])
        items = sorted((i["metadata"]["name"].lower(), i["metadata"]["version"])
                       for i in json.loads(report.read_text())["install"])
    header = ("# Fully resolved, pinned set installed into .venv by tools/bootstrap.py.\n"
              "# Generated from tools/requirements.in by `python3 tools/bootstrap.py --relock`\n"
              f"# with Python {PY_VERSION[0]}.{PY_VERSION[1]} on linux x86_64. Do not edit by hand.\n")
    LOCK_FILE.write_text(header + "".join(f"{n}=={v}\n" for n, v in items))
    log(f"wrote {LOCK_FILE} ({len(items)} packages)")
    return 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="bootstrap", description=__doc__.splitlines()[0])
    g = ap.add_mutually_exclusive_group()
    g.add_argument("--check", action="store_true", help="report whether the venv is ready; change nothing")
    g.add_argument("--recreate", action="store_true", help="delete the venv and build it anew")
    g.add_argument("--relock", action="store_true", help="regenerate requirements.lock from tools/requirements.in")
    args = ap.parse_args(argv)
    venv = venv_dir()
    try:
        if args.check:
            return check(venv)
        if args.relock:
            return relock(venv)
        venv.parent.mkdir(parents=True, exist_ok=True)
        lockpath = venv.with_name(venv.name + ".lock")
        with open(lockpath, "w") as lk:
            try:
                fcntl.flock(lk, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                log(f"another bootstrap holds {lockpath}; waiting")
                fcntl.flock(lk, fcntl.LOCK_EX)
            return ensure(venv, recreate=args.recreate)
    except BootstrapError as exc:
        print(f"bootstrap: error: {exc}", file=sys.stderr)
        return 1
    except subprocess.CalledProcessError as exc:
        print(f"bootstrap: error: command failed (exit {exc.returncode}): {' '.join(map(str, exc.cmd))}",
              file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("bootstrap: interrupted; re-run make venv to finish", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
