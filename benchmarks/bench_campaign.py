"""Benchmark: the whole thesis campaign (orni campaign) on this machine.

    python benchmarks/bench_campaign.py [--jobs N] [--json] [--no-png] [-o DIR]

Prints the campaign wall time (target <= 30 s on 2 cores) and, per run, the run's wall time
and real-time factor (30 s simulated / wall), plus the split of one run's step cost between
plant, ROS-field conversion (frames) and controller.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
for p in (ROOT, ROOT / "orni_sim", ROOT / "orni_control"):
    if str(p) not in sys.path:
        sys.path.insert(0, str(p))


def step_split(n=600):
    """Mean cost per control step (us) of plant.step, the controller view of the state and MRAC.update."""
    from orni_sim.ros import frames

    from orni.episode import Episode
    from orni.runspec import resolve_run
    from orni_control.core.controller import controller_input_from_model

    ep = Episode(resolve_run("pi_cma_half_abc"))
    plant, ctrl, pilot = ep.plant, ep.controller, ep.pilot
    out = plant.reset()
    tp = tf = tc = 0.0
    for _ in range(n):
        t0 = time.perf_counter()
        inp = controller_input_from_model(frames.controller_view(out))
        t1 = time.perf_counter()
        cmd = ctrl.update(inp, pilot.command(out.t_s))
        t2 = time.perf_counter()
        out = plant.step(cmd.tail_pitch_rad, cmd.tail_roll_rad)
        t3 = time.perf_counter()
        tf += t1 - t0
        tc += t2 - t1
        tp += t3 - t2
    return {"plant_step_us": 1e6 * tp / n, "controller_view_us": 1e6 * tf / n, "controller_update_us": 1e6 * tc / n}


def main(argv=None) -> int:
    from orni_sim.ros.env import ensure_ros_env

    ensure_ros_env()
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--no-png", action="store_true")
    ap.add_argument("-o", "--output", default=None)
    a = ap.parse_args(argv)
    from orni.campaign import run_campaign

    split = step_split()
    out = a.output or tempfile.mkdtemp(prefix="orni_bench_campaign_")
    t0 = time.perf_counter()
    s = run_campaign(out, jobs=a.jobs, png=not a.no_png, progress=not a.json)
    wall = time.perf_counter() - t0
    res = {"campaign_wall_time_s": wall, "target_s": 30.0, "jobs": a.jobs, "cpus": os.cpu_count(),
           "runs": len(s["runs"]), "pngs": not a.no_png, "step_split_us": split,
           "per_run": {n: {"wall_time_s": r["run_wall_time_s"], "real_time_factor": r["real_time_factor"],
                           "sim_time_s": r["sim_time_s"], "diverged": r["diverged"]} for n, r in s["runs"].items()},
           "output": out}
    if a.json:
        print(json.dumps(res, indent=1))
    else:
        print(f"campaign: {res['runs']} runs, {a.jobs} jobs, wall {wall:.1f} s (target <= 30 s)"
              f"{'' if not a.no_png else ' (no PNGs)'}")
        print("per step: plant {plant_step_us:.0f} us, controller view {controller_view_us:.0f} us, "
              "controller {controller_update_us:.0f} us".format(**split))
        print(f"{'run':34s} {'sim (s)':>8s} {'wall (s)':>9s} {'RTF':>7s}  diverged")
        for n, r in res["per_run"].items():
            print(f"{n:34s} {r['sim_time_s']:8.2f} {r['wall_time_s']:9.2f} {r['real_time_factor']:7.1f}  {r['diverged']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
