"""Benchmark of the flight model: wing evaluation, physics step, real-time factor.  Prints figures.

    python benchmarks/bench_model.py [--json] [--seconds 30]
"""
from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
for p in (ROOT, os.path.join(ROOT, "orni_sim"), HERE):
    if p not in sys.path:
        sys.path.insert(0, p)

from orni_sim.env import ensure_ros_env  # noqa: E402

ensure_ros_env()

from appendix_a_plain import lift_wing_mov, slowhawk_args  # noqa: E402
from orni_sim.model.aircraft import load_aircraft  # noqa: E402
from orni_sim.model.plant import Plant  # noqa: E402
from orni_sim.model.wing_mst import WingMST  # noqa: E402


def _best(fn, n, reps=3):
    best = float("inf")
    for _ in range(reps):
        t0 = time.perf_counter()
        for i in range(n):
            fn(i)
        best = min(best, (time.perf_counter() - t0) / n)
    return best


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--seconds", type=float, default=30.0)
    a = ap.parse_args(argv)
    ac = load_aircraft()
    wing = WingMST(ac.wing, ac.air)
    om = 2 * math.pi * 3.24
    t_plain = _best(lambda i: lift_wing_mov(*slowhawk_args(i * 1e-3)), 2000)
    t_fast = _best(lambda i: wing.loads(15.65, 0.02, i * 0.02, om), 20000)
    p = Plant(ac)
    t0 = time.perf_counter()
    p.reset()
    t_trim = time.perf_counter() - t0
    it = p.trim.it_rad
    n = int(round(a.seconds / p.control_dt_s))
    t0 = time.perf_counter()
    for _ in range(n):
        p.step(it, 0.0)
    wall = time.perf_counter() - t0
    res = {
        "wing_eval_plain_us": t_plain * 1e6,
        "wing_eval_fast_us": t_fast * 1e6,
        "wing_speedup": t_plain / t_fast,
        "physics_dt_s": p.dt, "substeps": p.substeps, "control_dt_s": p.control_dt_s,
        "control_step_us": wall / n * 1e6,
        "physics_step_us": wall / (n * p.substeps) * 1e6,
        "open_loop_sim_s": a.seconds, "open_loop_wall_s": wall,
        "real_time_factor": a.seconds / wall,
        "trim_wall_s": t_trim,
        "target_real_time_factor": 50.0,
        "backend": "pure numpy + python floats",
    }
    if a.json:
        print(json.dumps(res, indent=2))
    else:
        for k, v in res.items():
            print(f"{k:28s} {v:.4g}" if isinstance(v, float) else f"{k:28s} {v}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
