#!/usr/bin/env python3
"""The slowdown the rerun viewer node adds to a lockstep SIL run (issue 6 target: <= 10 %).

    python benchmarks/bench_viewer.py [--pairs 3] [--duration-s 10] [--json] [--keep]

Runs ``orni run`` of the default scenario (shortened to ``--duration-s`` of sim time; the doublet is
moved to the middle of the run when the run is shorter than the default 20 s start) ``--pairs``
times in each configuration, interleaved a, b, a, b, ... so that drift in the machine's load hits
both alike:

  (a) recorder only                       (``orni run ... --no-viewer``)
  (b) recorder + viewer saving ``run.rrd`` (``orni run ...``, the default graph)

Per run: wall time per lockstep step as the plant measures it (first state published -> last
answer, ``state.npz`` metadata ``wall_per_step_ms``) and the CPU time (user + system, from
``/proc/<pid>/stat``, sampled every 20 ms while the node lives; the last sample before exit is
kept; start-up imports included) of every node, and the viewer's own count from its first message
to its exit (its last log line, ``cpu_streaming_s`` / ``wall_streaming_s``).  Printed: the per-step wall time of (a) and (b) (mean, median, min over the
runs), the slowdown of (b) over (a) in % (from the medians, and pair by pair), and the viewer's CPU
in s and in % of one core over the plant's wall time.  Also checks that every ``run.rrd`` holds one
``plots/u/u`` sample per State.  ``--json`` prints everything machine-readable.

Every process gets orni's DDS configuration (orni_sim.ros.network: loopback unless set) and a ROS_DOMAIN_ID of its
own; HOME points at a temp dir (rerun analytics).
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
for _p in (ROOT, ROOT / "orni_sim", ROOT / "orni_control", ROOT / "tests"):
    if str(_p) not in sys.path:
        sys.path.insert(0, str(_p))

TICK = os.sysconf("SC_CLK_TCK")
NODES = ("plant", "mrac", "pilot", "recorder", "viewer")


def _cpu_s(pid: int) -> "float | None":
    """User + system CPU seconds of ``pid`` (None once it is gone)."""
    try:
        f = open(f"/proc/{pid}/stat").read().rsplit(")", 1)[1].split()
    except (OSError, IndexError):
        return None
    return (int(f[11]) + int(f[12])) / TICK


def orni_run_sampled(args: list, env: dict, logs: Path, timeout_s: float = 900.0) -> dict:
    """``orni run ARGS --json --no-report`` while sampling the nodes' CPU; returns the summary + ``cpu_s``."""
    venv_orni = Path(sys.prefix) / "bin" / "orni"
    cmd = [str(venv_orni)] if venv_orni.exists() else [sys.executable, "-m", "orni"]
    p = subprocess.Popen([*cmd, "run", *map(str, args), "--json", "--no-report"], stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True, env=env)
    pids: dict = {}
    cpu: dict = {}
    t_end = time.monotonic() + timeout_s
    while p.poll() is None and time.monotonic() < t_end:
        for n in NODES:
            if n not in pids:
                f = logs / f"{n}.pid"
                try:
                    pids[n] = int(f.read_text().strip())
                except (OSError, ValueError):
                    continue
            c = _cpu_s(pids[n])
            if c is not None:
                cpu[n] = c
        time.sleep(0.02)
    out, err = p.communicate(timeout=max(1.0, t_end - time.monotonic()))
    if p.returncode != 0:
        raise SystemExit(f"bench_viewer: orni run {' '.join(map(str, args))} failed ({p.returncode}):\n{err[-2000:]}")
    j = json.loads(out)
    j["cpu_s"] = cpu
    return j


def rrd_rows(rrd: Path) -> int:
    """Samples of ``plots/u/u`` in the .rrd (read back through rerun.chunk.RrdReader)."""
    from orni.recording.rerun_views import read_rrd_scalars

    return int(read_rrd_scalars(rrd, "plots/u/u")[0].size)


def _viewer_summary(log: Path) -> dict:
    """``key=value`` figures of the viewer's exit line (cpu_streaming_s, wall_streaming_s, ...), if any."""
    out: dict = {}
    try:
        lines = [ln for ln in log.read_text(errors="replace").splitlines() if "cpu_streaming_s=" in ln]
    except OSError:
        return out
    for tok in (lines[-1].split() if lines else []):
        k, sep, v = tok.partition("=")
        if sep:
            try:
                out[k] = float(v)
            except ValueError:
                pass
    return out


def _stats(xs):
    return {"mean": statistics.fmean(xs), "median": statistics.median(xs), "min": min(xs), "max": max(xs),
            "runs": list(xs)}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--pairs", type=int, default=3, help="a/b pairs (default 3)")
    ap.add_argument("--duration-s", type=float, default=10.0, help="sim seconds per run (default 10; 30 = the full default)")
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--keep", action="store_true", help="keep the run directories")
    a = ap.parse_args(argv)
    if a.pairs < 1:
        print("bench_viewer: error: --pairs must be >= 1", file=sys.stderr)
        return 2
    if not a.duration_s > 0:
        print("bench_viewer: error: --duration-s must be > 0", file=sys.stderr)
        return 2

    import shutil

    import yaml

    from orni.launch import claim_domain_id
    from proc_util import disable_rerun_analytics
    from orni_sim.scenario import resolve_scenario_path
    from orni_sim.ros.env import ensure_ros_env

    env = dict(os.environ)                      # DDS: orni_sim.ros.network, by ensure_ros_env(env) below
    work = Path(tempfile.mkdtemp(prefix="orni-bench-viewer-"))
    home = work / "home"
    for sub in (".config", ".cache", ".local/share"):
        (home / sub).mkdir(parents=True, exist_ok=True)
    env.update(HOME=str(home), XDG_CONFIG_HOME=str(home / ".config"), XDG_CACHE_HOME=str(home / ".cache"),
               XDG_DATA_HOME=str(home / ".local/share"), ROS_LOG_DIR=str(home / ".ros/log"))
    if not env.get("ROS_DOMAIN_ID"):
        env["ROS_DOMAIN_ID"] = str(claim_domain_id())
    ensure_ros_env(env)
    disable_rerun_analytics(env)

    raw = yaml.safe_load(resolve_scenario_path("default").read_text())
    raw["duration_s"] = float(a.duration_s)
    pilot = raw.get("pilot", {})
    if pilot.get("type") == "doublet":
        end = float(pilot.get("start_s", 20.0)) + 2 * float(pilot.get("half_duration_s", 1.5))
        if end > a.duration_s:
            pilot["start_s"] = round(max(0.0, a.duration_s / 2 - float(pilot.get("half_duration_s", 1.5))), 3)
    sc = work / f"default_{a.duration_s:g}s.yaml"
    sc.write_text(yaml.safe_dump(raw, sort_keys=False))

    res = {"machine": {"cpus": os.cpu_count(), "load_avg_1min_at_start": os.getloadavg()[0]},
           "date": time.strftime("%Y-%m-%d %H:%M"), "duration_s": a.duration_s, "pairs": a.pairs, "runs": []}
    configs = (("a_recorder", ["--no-viewer"]), ("b_recorder_viewer", []))
    for k in range(a.pairs):
        for name, extra in configs:
            out = work / f"{name}_{k}"
            print(f"bench_viewer: pair {k + 1}/{a.pairs}: {name} ...", file=sys.stderr, flush=True)
            j = orni_run_sampled([sc, "-o", out, *extra], env, out / "logs")
            pm = j["plant"]
            run = {"config": name, "pair": k, "steps": pm["steps"], "wall_per_step_ms": pm["wall_per_step_ms"],
                   "plant_wall_s": pm["wall_time_s"], "cpu_s": j["cpu_s"], "load_avg_1min": os.getloadavg()[0],
                   "recording_states": (j.get("recording") or {}).get("states")}
            if name.startswith("b"):
                rrd = out / "run.rrd"
                run["rrd_u_rows"] = rrd_rows(rrd) if rrd.is_file() else 0
                run["rrd_complete"] = run["rrd_u_rows"] == pm["steps"] + 1
                vc = j["cpu_s"].get("viewer")
                run["viewer_cpu_pct_of_one_core"] = None if vc is None else 100.0 * vc / pm["wall_time_s"]
                run["viewer_log"] = _viewer_summary(out / "logs" / "viewer.log")
            res["runs"].append(run)
            if not a.keep:
                shutil.rmtree(out, ignore_errors=True)

    ra = [r for r in res["runs"] if r["config"] == "a_recorder"]
    rb = [r for r in res["runs"] if r["config"] == "b_recorder_viewer"]
    sa = _stats([r["wall_per_step_ms"] for r in ra])
    sb = _stats([r["wall_per_step_ms"] for r in rb])
    pair_pct = [100.0 * (b["wall_per_step_ms"] / x["wall_per_step_ms"] - 1.0) for x, b in zip(ra, rb)]
    vcpu = [r["cpu_s"].get("viewer") for r in rb if r["cpu_s"].get("viewer") is not None]
    vpct = [r["viewer_cpu_pct_of_one_core"] for r in rb if r.get("viewer_cpu_pct_of_one_core") is not None]
    vstream = [100.0 * r["viewer_log"]["cpu_streaming_s"] / r["viewer_log"]["wall_streaming_s"]
               for r in rb if r.get("viewer_log", {}).get("wall_streaming_s")]
    res["summary"] = {
        "a_recorder_ms_per_step": sa, "b_recorder_viewer_ms_per_step": sb,
        "slowdown_pct_of_medians": 100.0 * (sb["median"] / sa["median"] - 1.0),
        "slowdown_pct_of_means": 100.0 * (sb["mean"] / sa["mean"] - 1.0),
        "slowdown_pct_per_pair": pair_pct,
        "viewer_cpu_s": _stats(vcpu) if vcpu else None,
        "viewer_cpu_pct_of_one_core": _stats(vpct) if vpct else None,
        "viewer_streaming_cpu_pct_of_one_core": _stats(vstream) if vstream else None,
        "rrd_complete_all": all(r.get("rrd_complete") for r in rb),
        "target_pct": 10.0,
    }
    res["machine"]["load_avg_1min_at_end"] = os.getloadavg()[0]
    if a.keep:
        res["work_dir"] = str(work)
    else:
        shutil.rmtree(work, ignore_errors=True)

    s = res["summary"]
    if a.json:
        print(json.dumps(res, indent=2))
    else:
        print(f"lockstep default scenario, {a.duration_s:g} s sim ({ra[0]['steps']} steps), {a.pairs} interleaved pairs")
        print(f"(a) recorder only      : {sa['median']:.3f} ms/step median (mean {sa['mean']:.3f}, "
              f"min {sa['min']:.3f}, max {sa['max']:.3f})")
        print(f"(b) recorder + viewer  : {sb['median']:.3f} ms/step median (mean {sb['mean']:.3f}, "
              f"min {sb['min']:.3f}, max {sb['max']:.3f})")
        print(f"slowdown (b) over (a)  : {s['slowdown_pct_of_medians']:+.1f} % (medians), "
              f"{s['slowdown_pct_of_means']:+.1f} % (means); per pair "
              + ", ".join(f"{x:+.1f}" for x in pair_pct) + " %  (target <= 10 %)")
        if vcpu:
            print(f"viewer CPU             : {s['viewer_cpu_s']['median']:.2f} s per run median, "
                  f"{s['viewer_cpu_pct_of_one_core']['median']:.1f} % of one core over the plant's wall time "
                  f"(start-up included)")
        if vstream:
            print(f"viewer CPU streaming   : {s['viewer_streaming_cpu_pct_of_one_core']['median']:.1f} % of one core "
                  f"(its own count, first message -> exit)")
        for node in NODES:
            xa = [r["cpu_s"].get(node) for r in ra if r["cpu_s"].get(node) is not None]
            xb = [r["cpu_s"].get(node) for r in rb if r["cpu_s"].get(node) is not None]
            if xa or xb:
                print(f"  {node:9s} CPU s median: (a) {statistics.median(xa) if xa else float('nan'):.2f}  "
                      f"(b) {statistics.median(xb) if xb else float('nan'):.2f}")
        print(f".rrd complete (one plots/u/u sample per State) in every (b) run: {s['rrd_complete_all']}")
        print(f"load average (1 min) {res['machine']['load_avg_1min_at_start']:.2f} -> "
              f"{res['machine']['load_avg_1min_at_end']:.2f} on {res['machine']['cpus']} cores")
    return 0


if __name__ == "__main__":
    sys.exit(main())
