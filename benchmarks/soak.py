#!/usr/bin/env python3
"""Soak: a real-time SIL run of N minutes; is memory flat, does the jitter drift?  (manual benchmark)

    python benchmarks/soak.py [--minutes 10] [--sample-s 5] [--no-record] [--no-viewer] [--rt-priority N] [--json] [-o DIR]

Runs ``orni run`` on the default scenario (PI, Cm_alpha x 0.5, ABC on) lengthened to ``--minutes``
with ``--timing realtime`` -- recorder and viewer on unless switched off, as a user runs it -- and
meanwhile samples every ``--sample-s`` seconds the resident set size (VmRSS, /proc/<pid>/status) of
every node process (plant, mrac, pilot, recorder, viewer: their pids from DIR/logs/<node>.pid).
At the end it reads the plant's per-tick wall times (DIR/state.npz, ``rt.tick_wall_s``) and prints,
per minute of the run:

* step-period jitter |period - 5 ms|: p50, p99, max (ms), and long periods (a tick period >= 2 x 5 ms; the plant's own
  ``step_overruns`` counter, measured against its deadline grid, is printed for the whole run);
* RSS of each node (MiB, the minute's last sample).

Summary figures: per node, RSS growth from the end of minute 1 to the end of the run (MiB) and the
least-squares slope over the same span (MiB/min); jitter drift = p99 of the last minute minus p99
of the first minute (ms), and the slope of the per-minute p99 (ms/min).

Note on memory: the plant keeps every published State (and the mrac every ControllerStatus) for its
result file (``result_file`` / ``status_file``, which ``orni run`` always sets) -- in 4096-row blocks
that spill to an anonymous temporary file (orni_sim.ros.wire.SpillRows), so their memory stays
flat; what holding them in memory would have cost is printed beside the measured growth.

Environment: orni's DDS configuration (orni_sim.ros.network: loopback unless set); a ROS_DOMAIN_ID of its own
(orni.launch.claim_domain_id); HOME/XDG in a temp dir.  Not a CI test: the figures depend on the load.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
for _p in (ROOT, ROOT / "orni_sim", ROOT / "orni_control"):
    if str(_p) not in sys.path:
        sys.path.insert(0, str(_p))

NODES = ("plant", "mrac", "pilot", "recorder", "viewer")


def rss_mib(pid: int) -> "float | None":
    try:
        for ln in Path(f"/proc/{pid}/status").read_text().splitlines():
            if ln.startswith("VmRSS:"):
                return int(ln.split()[1]) / 1024.0
    except (OSError, ValueError):
        return None
    return None


def _slope(x, y) -> "float | None":
    import numpy as np

    if len(x) < 2:
        return None
    return float(np.polyfit(np.asarray(x, float), np.asarray(y, float), 1)[0])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=10.0, help="length of the real-time run (min)")
    ap.add_argument("--sample-s", type=float, default=5.0, help="RSS sampling period (s)")
    ap.add_argument("--no-record", action="store_true")
    ap.add_argument("--no-viewer", action="store_true")
    ap.add_argument("--rt-priority", type=int, default=0, metavar="N",
                    help="orni run --rt-priority N: plant, mrac, pilot under SCHED_FIFO N (needs CAP_SYS_NICE; 0 = normal)")
    ap.add_argument("--json", action="store_true")
    ap.add_argument("-o", "--output-dir", default=None, help="run directory (default: a temp dir, kept)")
    a = ap.parse_args(argv)
    if not a.minutes > 0 or not a.sample_s > 0:
        print("soak: error: --minutes and --sample-s must be > 0", file=sys.stderr)
        return 2

    import numpy as np
    import yaml

    from orni.launch import claim_domain_id
    from orni_sim.scenario import resolve_scenario_path
    from orni_sim.ros.env import ensure_ros_env

    ensure_ros_env()
    env = dict(os.environ)                      # with the DDS configuration ensure_ros_env() applied
    if not env.get("ROS_DOMAIN_ID", "").strip():
        env["ROS_DOMAIN_ID"] = str(claim_domain_id())
    work = Path(a.output_dir) if a.output_dir else Path(tempfile.mkdtemp(prefix="orni-soak-"))
    work.mkdir(parents=True, exist_ok=True)
    home = work / "home"
    for sub in (".config", ".cache", ".local/share"):
        (home / sub).mkdir(parents=True, exist_ok=True)
    env.update(HOME=str(home), XDG_CONFIG_HOME=str(home / ".config"), XDG_CACHE_HOME=str(home / ".cache"),
               XDG_DATA_HOME=str(home / ".local/share"), ROS_LOG_DIR=str(home / ".ros/log"))
    raw = yaml.safe_load(resolve_scenario_path("default").read_text())
    raw["duration_s"] = float(a.minutes * 60.0)
    raw["description"] = f"soak: {raw.get('description', 'default')}, {a.minutes:g} min real time"
    sc = work / "soak.yaml"
    sc.write_text(yaml.safe_dump(raw, sort_keys=False))
    run_dir = work / "run"
    venv_orni = Path(sys.prefix) / "bin" / "orni"
    cmd = [str(venv_orni)] if venv_orni.exists() else [sys.executable, "-m", "orni"]
    cmd += ["run", str(sc), "-o", str(run_dir), "--timing", "realtime", "--json", "--no-report"]
    if a.no_record:
        cmd.append("--no-record")
    if a.no_viewer:
        cmd.append("--no-viewer")
    if a.rt_priority:
        cmd += ["--rt-priority", str(a.rt_priority)]
    print(f"soak: {a.minutes:g} min real time, outputs in {run_dir}; ROS_DOMAIN_ID={env['ROS_DOMAIN_ID']}",
          file=sys.stderr, flush=True)
    load0 = os.getloadavg()[0]
    out_f = open(work / "orni_run.json", "w")
    err_f = open(work / "orni_run.err", "w")
    proc = subprocess.Popen(cmd, stdout=out_f, stderr=err_f, env=env, stdin=subprocess.DEVNULL)
    t0 = time.monotonic()
    samples = []           # (t_s since start, {node: rss MiB})
    pids: dict = {}
    next_s = 0.0
    while proc.poll() is None:
        now = time.monotonic() - t0
        if now >= next_s:
            next_s += a.sample_s
            for n in NODES:
                if n not in pids:
                    pf = run_dir / "logs" / f"{n}.pid"
                    if pf.is_file():
                        try:
                            pids[n] = int(pf.read_text().strip())
                        except ValueError:
                            pass
            row = {n: rss_mib(p) for n, p in pids.items()}
            row = {n: v for n, v in row.items() if v is not None}
            if row:
                samples.append((now, row))
        time.sleep(0.2)
    out_f.close()
    err_f.close()
    rc = proc.returncode
    if rc != 0:
        tail = [ln for ln in (work / "orni_run.err").read_text().splitlines() if ln.strip()][-3:]
        print(f"soak: error: orni run exited with status {rc}: {' | '.join(tail)}", file=sys.stderr)
        return 1
    summary = json.loads((work / "orni_run.json").read_text())
    pm = summary["plant"]
    with np.load(run_dir / "state.npz") as z:
        ticks = np.asarray(z["rt.tick_wall_s"], float)
    dt = float(pm["control_dt_s"])
    per = np.diff(ticks)
    jit = np.abs(per - dt) * 1e3
    t_rel = ticks[1:] - ticks[0]
    minutes = int(np.ceil(t_rel[-1] / 60.0 - 1e-9))
    # sample times count from the start of `orni run`; the run's minute m is taken as
    # [tp + 60 m, tp + 60 (m+1)) with tp the first sample that saw the plant process (its start-up
    # before the first tick is a few seconds: good enough for a per-minute memory figure)
    tp = next((t for t, r in samples if "plant" in r), 0.0)
    per_min = []
    for m in range(minutes):
        sel = (t_rel >= 60.0 * m) & (t_rel < 60.0 * (m + 1))
        if not sel.any():
            continue
        j = jit[sel]
        row = {"minute": m + 1, "ticks": int(sel.sum()), "jitter_p50_ms": float(np.percentile(j, 50)),
               "jitter_p99_ms": float(np.percentile(j, 99)), "jitter_max_ms": float(j.max()),
               "overruns": int(np.count_nonzero(per[sel] - dt >= dt))}
        rss = {}
        for t, r in samples:
            if t < tp + 60.0 * (m + 1):
                rss.update(r)          # per node: its last sample in this minute
        row["rss_mib"] = {n: round(v, 1) for n, v in rss.items()}
        per_min.append(row)
    # memory growth: from the end of minute 1 to the last sample taken while every node ran
    growth = {}
    for n in pids:
        pts = [(t, r[n]) for t, r in samples if n in r]
        if len(pts) < 3:
            continue
        t1 = pts[0][0] + 60.0
        span = [(t, v) for t, v in pts if t >= t1]
        if len(span) < 2:
            span = pts
        growth[n] = {"rss_first_mib": round(pts[0][1], 1), "rss_after_1min_mib": round(span[0][1], 1),
                     "rss_end_mib": round(span[-1][1], 1), "growth_after_1min_mib": round(span[-1][1] - span[0][1], 2),
                     "slope_mib_per_min": round(60.0 * (_slope([t for t, _ in span], [v for _, v in span]) or 0.0), 3)}
    # drift figures over FULL minutes only (the last, partial minute has few ticks)
    full_ticks = 60.0 / dt
    p99 = [r["jitter_p99_ms"] for r in per_min if r["ticks"] >= 0.9 * full_ticks]
    n_fields = 0
    try:
        with np.load(run_dir / "state.npz") as z:
            n_fields = sum(1 for k in z.files if not k.startswith("rt.") and k != "meta_json")
    except OSError:
        pass
    res = {"minutes": a.minutes, "timing": "realtime", "rt_priority": a.rt_priority, "recorder": not a.no_record, "viewer": not a.no_viewer,
           "steps": pm["steps"], "plant_wall_s": pm["wall_time_s"], "step_overruns": pm["step_overruns"],
           "commands_late": pm["commands_late"], "failsafe_steps": pm["failsafe_steps"],
           "latency_ms": pm["latency_ms"], "period_jitter_ms": pm.get("period_jitter_ms"),
           "recording": summary.get("recording"), "per_minute": per_min, "rss": growth,
           "jitter_p99_drift_ms": (p99[-1] - p99[0]) if len(p99) >= 2 else None,
           "jitter_p99_slope_ms_per_min": _slope(list(range(len(p99))), p99) if len(p99) >= 2 else None,
           "plant_result_log_expected_growth_mib_per_min": n_fields * 8 * (60.0 / dt) / 2**20,
           "load_avg_1min_start": load0, "load_avg_1min_end": os.getloadavg()[0], "cpus": os.cpu_count(),
           "output_dir": str(work), "date": time.strftime("%Y-%m-%d %H:%M")}
    (work / "soak.json").write_text(json.dumps(res, indent=2))
    if a.json:
        print(json.dumps(res, indent=2))
        return 0
    print(f"soak {a.minutes:g} min real time ({pm['steps']} steps; recorder {not a.no_record}, viewer "
          f"{not a.no_viewer}, rt priority {a.rt_priority}); load {load0:.2f} -> {res['load_avg_1min_end']:.2f} on {os.cpu_count()} cores")
    nodes = [n for n in NODES if n in growth]
    print(f"{'min':>3s} {'jit p50':>8s} {'jit p99':>8s} {'jit max':>8s} {'overruns':>8s}  "
          + " ".join(f"{n[:8] + ' MiB':>12s}" for n in nodes))
    for r in per_min:
        rss = r.get("rss_mib", {})
        print(f"{r['minute']:3d} {r['jitter_p50_ms']:8.3f} {r['jitter_p99_ms']:8.3f} {r['jitter_max_ms']:8.2f} "
              f"{r['overruns']:8d}  " + " ".join(f"{rss.get(n, float('nan')):12.1f}" for n in nodes))
    for n in nodes:
        g = growth[n]
        print(f"RSS {n:8s}: {g['rss_after_1min_mib']:.1f} MiB after 1 min -> {g['rss_end_mib']:.1f} MiB at the end "
              f"({g['growth_after_1min_mib']:+.2f} MiB, {g['slope_mib_per_min']:+.3f} MiB/min)")
    print(f"plant result log: spilled to disk; held in memory it would grow "
          f"{res['plant_result_log_expected_growth_mib_per_min']:.2f} MiB/min ({n_fields} float64 columns at {1 / dt:.0f} Hz)")
    if res["jitter_p99_drift_ms"] is not None:
        print(f"jitter p99 drift (last full minute - first): {res['jitter_p99_drift_ms']:+.3f} ms; slope "
              f"{res['jitter_p99_slope_ms_per_min']:+.4f} ms/min; overruns total {pm['step_overruns']}, "
              f"late {pm['commands_late']}; latency p99 {pm['latency_ms'].get('p99')} ms")
    return 0


if __name__ == "__main__":
    sys.exit(main())
