"""Viewer-node memory soak: RSS (MiB) of ``viewer --save X.rrd --no-connect`` fed by pubtool.

    .venv/bin/python benchmarks/bench_viewer_memory.py --duration-s 150 --rate 200 [--sample-s 10]

Starts ``python -m orni.nodes.viewer_node --save <tmp>/v.rrd --no-connect`` and
``python tests/pubtool.py --rate R --steps R*duration`` (State + ControllerStatus + ...),
samples the viewer's VmRSS from /proc/<pid>/status every ``--sample-s`` wall seconds, and prints
each sample, the least-squares RSS slope (MiB/min) over the samples after the first
``--warmup-s`` seconds, the .rrd size, and whether ``rerun rrd verify`` accepts the file.
Environment: orni's DDS configuration (orni_sim.ros.network), a private ROS_DOMAIN_ID, HOME/XDG in a temp dir.
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
PUBTOOL = ROOT / "tests" / "pubtool.py"     # the stand-in plant (synthetic steps)


def rss_mib(pid: int) -> "float | None":
    try:
        with open(f"/proc/{pid}/status") as f:
            for ln in f:
                if ln.startswith("VmRSS:"):
                    return int(ln.split()[1]) / 1024.0
    except OSError:
        return None
    return None


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="bench_viewer_memory")
    ap.add_argument("--duration-s", type=float, default=150.0, help="publishing time (wall s)")
    ap.add_argument("--rate", type=float, default=200.0, help="steps per wall second")
    ap.add_argument("--sample-s", type=float, default=10.0, help="RSS sampling period (wall s)")
    ap.add_argument("--warmup-s", type=float, default=30.0, help="samples before this are left out of the slope")
    ap.add_argument("--domain-id", type=int, default=77)
    ap.add_argument("--keep", help="copy the .rrd here")
    ap.add_argument("--viewer-args", default="", help="extra viewer arguments (one string)")
    a = ap.parse_args(argv)

    tmp = Path(tempfile.mkdtemp(prefix="orni_vmem_"))
    from orni_sim.ros.env import ensure_ros_env

    env = ensure_ros_env(dict(os.environ))      # DDS: orni_sim.ros.network (loopback unless set)
    env["ROS_DOMAIN_ID"] = str(a.domain_id)
    env["HOME"] = str(tmp)
    env["XDG_CONFIG_HOME"] = str(tmp / ".config")
    env["XDG_CACHE_HOME"] = str(tmp / ".cache")
    env["XDG_DATA_HOME"] = str(tmp / ".local/share")
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), str(ROOT / "orni_sim"), str(ROOT / "orni_control")]
                                        + ([env["PYTHONPATH"]] if env.get("PYTHONPATH") else []))
    py = sys.executable
    rrd = tmp / "v.rrd"
    ready = tmp / "ready"
    viewer = subprocess.Popen([py, "-m", "orni.nodes.viewer_node", "--save", str(rrd), "--no-connect",
                               "--ready-file", str(ready)] + a.viewer_args.split(),
                              env=env, cwd=str(ROOT), stderr=subprocess.PIPE, text=True)
    t0 = time.monotonic()
    while not ready.exists():
        if viewer.poll() is not None or time.monotonic() - t0 > 60:
            print("bench_viewer_memory: error: viewer did not start", file=sys.stderr)
            print(viewer.stderr.read() if viewer.stderr else "", file=sys.stderr)
            return 2
        time.sleep(0.1)
    steps = int(round(a.rate * a.duration_s))
    pub = subprocess.Popen([py, str(PUBTOOL), "--steps", str(steps), "--rate", str(a.rate),
                            "--wait-topics", "/orni/state", "/orni/controller_status", "--linger-s", "2"],
                           env=env, cwd=str(ROOT), stdout=subprocess.PIPE, text=True)
    samples = []
    t_start = time.monotonic()
    next_t = t_start
    while pub.poll() is None:
        now = time.monotonic()
        if now >= next_t:
            r = rss_mib(viewer.pid)
            samples.append((now - t_start, r))
            print(f"t={now - t_start:7.1f} s  viewer RSS={r:8.1f} MiB  rrd={rrd.stat().st_size / 2**20 if rrd.exists() else 0:7.2f} MiB",
                  flush=True)
            next_t += a.sample_s
        time.sleep(0.2)
    pub_out = pub.stdout.read() if pub.stdout else ""
    time.sleep(1.0)
    viewer.send_signal(2)
    try:
        _, err = viewer.communicate(timeout=60)
    except subprocess.TimeoutExpired:
        viewer.kill()
        _, err = viewer.communicate()
    ts = np.array([t for t, r in samples if r is not None and t >= a.warmup_s])
    rs = np.array([r for t, r in samples if r is not None and t >= a.warmup_s])
    slope = float(np.polyfit(ts, rs, 1)[0] * 60.0) if len(ts) >= 2 else float("nan")
    rerun = shutil.which("rerun", path=str(Path(py).parent)) or shutil.which("rerun")
    verify = None
    if rerun and rrd.exists():
        verify = subprocess.run([rerun, "rrd", "verify", str(rrd)], env=env, capture_output=True).returncode
    res = {"rate_hz": a.rate, "duration_s": a.duration_s, "steps": steps,
           "rss_first_mib": round(samples[0][1], 1) if samples else None,
           "rss_last_mib": round(samples[-1][1], 1) if samples else None,
           "rss_slope_after_warmup_mib_per_min": round(slope, 3),
           "rrd_mib": round(rrd.stat().st_size / 2**20, 3) if rrd.exists() else None,
           "rrd_verify_rc": verify, "pubtool": pub_out.strip().splitlines()[-1:] if pub_out else None,
           "viewer_summary": [ln for ln in (err or "").splitlines() if ln.startswith("viewer:")]}
    print(json.dumps(res))
    if a.keep and rrd.exists():
        shutil.copy(rrd, a.keep)
    shutil.rmtree(tmp, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
