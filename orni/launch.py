"""A small process launcher: what ``orni run`` uses in place of a launch file (launch_ros is
not installable from PyPI).

* Executables are resolved exactly as ``ros2 run`` resolves them: the package's prefix from the
  ament index (``ament_index_python.get_package_prefix``), then ``<prefix>/lib/<pkg>/<exe>``.
* Each node is its own process in its own session (so a Ctrl-C at the terminal reaches only the
  launcher, which then stops the nodes in order), with stdout+stderr to ``<log_dir>/<name>.log``.
  Each gets ``ORNI_PARENT_PID`` (this process): the node asks the kernel for a SIGTERM when its
  parent dies (``orni_sim.ros.runner.die_with_parent``), so a SIGKILLed launcher leaves no orphan.
* :meth:`Launcher.shutdown` stops nodes cleanly: SIGINT, then SIGTERM after ``grace_s``, then
  SIGKILL after ``kill_after_s`` more.
* :func:`claim_domain_id` picks a free ``ROS_DOMAIN_ID`` (1..101) with the same lock files as the
  test suite (``$TMPDIR/orni-ros-domain-<id>.lock``, an exclusive ``flock`` held for the life of the
  process), so concurrent runs and test runs on this machine never share a domain.
* :func:`claim_run_domain`: every ``orni run`` holds ``$TMPDIR/orni-run-domain-<id>.lock`` for the
  domain it runs on, claimed or exported: a second ``orni run`` on this machine and domain knows at
  once (no race).  :class:`DomainProbe` looks for the nodes already on the domain (other hosts,
  nodes started by hand).
"""
from __future__ import annotations

import fcntl
import os
import signal
import subprocess
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

from orni_sim.base.errors import OrniError
from orni_sim.ros.runner import PARENT_PID_ENV

_DOMAIN_LOCKS: list = []
#: node names of the orni graph (plant, mrac, pilot, recorder, viewer, replay)
ORNI_NODE_NAMES = ("plant", "mrac", "pilot", "orni_recorder", "orni_viewer", "orni_replay")
#: wall s the domain probe listens before it reports: participant discovery on loopback took
#: 0.05-0.17 s in 12 of 20 probes here and up to 2.5 s in the others with Fast DDS's 3-s
#: announcement period; the orni profile announces every 0.5 s, bounding it (docs/faults.md)
DOMAIN_PROBE_S = 1.0


def claim_domain_id(lo: int = 1, hi: int = 101) -> int:
    """A ROS_DOMAIN_ID in [lo, hi] no other orni run or test run on this machine holds."""
    lockdir = Path(tempfile.gettempdir())
    n = hi - lo + 1
    start = (os.getpid() * 7) % n
    for k in range(n):
        dom = lo + (start + k) % n
        fh = open(lockdir / f"orni-ros-domain-{dom}.lock", "w")
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            fh.close()
            continue
        fh.write(f"{os.getpid()}\n")
        fh.flush()
        _DOMAIN_LOCKS.append(fh)
        return dom
    raise OrniError(f"no free ROS_DOMAIN_ID in {lo}..{hi}; set ROS_DOMAIN_ID yourself")


def claim_run_domain(dom: int) -> tuple:
    """This machine's run lock of ROS_DOMAIN_ID ``dom``: (the open lock file, None) -- the lock lasts
    while the file is open, so the caller keeps it for the life of its run -- or (None, the pid of the
    ``orni run`` that holds it; 0 if unknown)."""
    path = Path(tempfile.gettempdir()) / f"orni-run-domain-{int(dom)}.lock"
    fh = open(path, "a+")
    try:
        fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        fh.seek(0)
        txt = fh.read().strip()
        fh.close()
        return None, (int(txt) if txt.isdigit() else 0)
    fh.seek(0)
    fh.truncate()
    fh.write(f"{os.getpid()}\n")
    fh.flush()
    return fh, None


class DomainProbe:
    """The nodes already on this process's ROS_DOMAIN_ID: a participant of its own (its own rclpy
    context, the DDS configuration of the environment) that listens from construction until
    :meth:`finish` -- so the caller can do other work meanwhile."""

    NAME = "orni_run_probe"

    def __init__(self):
        import rclpy
        from rclpy.context import Context

        self.t0 = time.monotonic()
        self.ctx = Context()
        rclpy.init(context=self.ctx)
        self.node = rclpy.create_node(self.NAME, context=self.ctx, start_parameter_services=False)

    def finish(self, listen_s: float = DOMAIN_PROBE_S) -> "list[str]":
        """Wait until the probe has listened ``listen_s`` (stops early once an orni node is seen);
        returns the other nodes' full names, sorted; the probe's participant is gone afterwards."""
        try:
            t_end = self.t0 + listen_s
            while True:
                names = sorted({(ns.rstrip("/") + "/" + n) for n, ns in self.node.get_node_names_and_namespaces()
                                if n != self.NAME})
                if time.monotonic() >= t_end:
                    return names
                if foreign_orni_nodes(names):        # refused anyway: a moment more to name the others too
                    t_end = min(t_end, time.monotonic() + 0.3)
                time.sleep(0.02)
        finally:
            self.node.destroy_node()
            self.ctx.try_shutdown()


def foreign_orni_nodes(names) -> "list[str]":
    """The orni nodes among full node names (``/plant``, ``/ns/mrac`` ...)."""
    return [n for n in names if n.rsplit("/", 1)[-1] in ORNI_NODE_NAMES]


def find_executable(package: str, executable: str) -> "Path | None":
    """``<prefix>/lib/<package>/<executable>`` as ``ros2 run`` finds it, or None if absent."""
    from ament_index_python.packages import PackageNotFoundError, get_package_prefix

    try:
        prefix = get_package_prefix(package)
    except (PackageNotFoundError, ValueError, LookupError):
        return None
    p = Path(prefix) / "lib" / package / executable
    return p if p.is_file() and os.access(p, os.X_OK) else None


@dataclass
class Proc:
    name: str
    cmd: list
    log: Path
    popen: subprocess.Popen
    started_wall: float = field(default_factory=time.monotonic)

    @property
    def pid(self) -> int:
        return self.popen.pid

    def poll(self) -> "int | None":
        return self.popen.poll()

    def how_it_ended(self) -> str:
        rc = self.popen.poll()
        if rc is None:
            return "is running"
        if rc < 0:
            try:
                return f"was killed by {signal.Signals(-rc).name}"
            except ValueError:
                return f"was killed by signal {-rc}"
        return f"exited with status {rc}"

    def log_tail(self, n: int = 5) -> str:
        try:
            lines = [ln for ln in self.log.read_text(errors="replace").splitlines() if ln.strip()]
        except OSError:
            return ""
        return " | ".join(lines[-n:])

    def last_error_line(self) -> str:
        """The node's own one-line error (``<prog>: error: ...``), if it printed one."""
        try:
            lines = self.log.read_text(errors="replace").splitlines()
        except OSError:
            return ""
        errs = [ln.strip() for ln in lines if ": error: " in ln]
        if errs:
            return errs[-1]
        if any(ln.startswith("Traceback") for ln in lines):   # a crash: its last line names the exception
            tb = [ln.strip() for ln in lines if ln.strip()]
            return tb[-1] if tb else ""
        return ""


class Launcher:
    def __init__(self, log_dir: "str | Path", env: "dict | None" = None):
        self.log_dir = Path(log_dir)
        self.log_dir.mkdir(parents=True, exist_ok=True)
        self.env = dict(os.environ if env is None else env)
        self.env[PARENT_PID_ENV] = str(os.getpid())           # the nodes die with this process
        self.procs: "dict[str, Proc]" = {}

    def start(self, name: str, package: str, executable: str, args: "list[str]" = ()) -> Proc:
        exe = find_executable(package, executable)
        if exe is None:
            raise OrniError(f"{name}: executable '{executable}' of package '{package}' not found "
                            f"(ament index: AMENT_PREFIX_PATH={self.env.get('AMENT_PREFIX_PATH', '')}); run: make venv")
        log = self.log_dir / f"{name}.log"
        fh = open(log, "w", buffering=1)
        cmd = [str(exe), *[str(a) for a in args]]
        fh.write(f"# {' '.join(cmd)}\n")
        fh.flush()
        pop = subprocess.Popen(cmd, stdout=fh, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                               env=self.env, start_new_session=True)
        fh.close()
        p = Proc(name, cmd, log, pop)
        self.procs[name] = p
        (self.log_dir / f"{name}.pid").write_text(f"{pop.pid}\n")
        return p

    def alive(self) -> "list[Proc]":
        return [p for p in self.procs.values() if p.poll() is None]

    def exited(self) -> "list[Proc]":
        return [p for p in self.procs.values() if p.poll() is not None]

    def stop(self, names: "list[str] | None" = None, grace_s: float = 5.0, kill_after_s: float = 3.0) -> dict:
        """Stop ``names`` (default all) -- SIGINT, SIGTERM after ``grace_s``, SIGKILL after
        ``kill_after_s`` more.  Returns {name: (exit status, how it was stopped)}."""
        todo = [self.procs[n] for n in (names or list(self.procs)) if n in self.procs]
        how = {}
        for sig, wait_s, label in ((signal.SIGINT, grace_s, "SIGINT"), (signal.SIGTERM, kill_after_s, "SIGTERM"),
                                   (signal.SIGKILL, 5.0, "SIGKILL")):
            live = [p for p in todo if p.poll() is None]
            if not live:
                break
            for p in live:
                try:
                    p.popen.send_signal(sig)
                    how[p.name] = label
                except ProcessLookupError:
                    pass
            t_end = time.monotonic() + wait_s
            while time.monotonic() < t_end and any(p.poll() is None for p in live):
                time.sleep(0.02)
        return {p.name: (p.poll(), how.get(p.name, "exited")) for p in todo}

    def wait_file(self, path: Path, proc: Proc, timeout_s: float) -> bool:
        """Wait until ``path`` exists (a node's ready file); False if the node died or time ran out."""
        t_end = time.monotonic() + timeout_s
        while time.monotonic() < t_end:
            if path.exists():
                return True
            if proc.poll() is not None:
                return False
            time.sleep(0.02)
        return path.exists()
