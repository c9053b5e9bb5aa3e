"""Benchmark: sweep throughput (scenario-seconds per wall-second), every ratio measured in one run.

    python benchmarks/bench_sweep.py [--json] [--quick] [--lanes 1,8,64,512] [--grid-n 4] [--duration-s 30]

Rows (the samples are the shipped grid ``config/sweeps/cma_tail_grid.yaml``: Cm_alpha scale -1.5 .. 1.5
x tail effectiveness 0.2 .. 1.0, PI and PD, ABC off and on, coarsened to ``--grid-n`` x ``--grid-n``
points so that the mix of flying and diverging runs is the shipped grid's):

* **lanes per call** 1, 8, 64, 512: ``orni.lanes.run_lanes`` on one process, max(L, 8) samples per row
  (after the merge of the compiled engine these rows measure it; the interim engine runs one
  ``Episode`` per spec, so every row costs the same);
* **jobs** 1 and 2: ``orni.sweep.run.run_sweep`` on local processes (resolving, running, writing the
  chunk files and the merged table: the whole sweep but the figures);
* **local processes against a Dask LocalCluster** with the same number of workers (127.0.0.1, no
  dashboard; the cluster's start-up is inside the Dask wall time and also measured alone);
* the **per-sample cost split** of the jobs-1 sweep (resolving the RunSpec, the lane run, the rest),
  the physical floor of the interim engine (the lane run alone), and the **1,000,000-sample
  estimate** (core-hours; wall time on N nodes of C cores) from the measured per-lane cost.

Targets (2 cores, 30-s scenario): >= 1,000 scenario-s per wall-s for the shipped grid.  The
closed-loop lane step against the open-loop model step is benchmarks/bench_lanes.py (the lanes
engine's).  The load average before and after is printed: the machine is shared.
"""
from __future__ import annotations

import argparse
import copy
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

import numpy as np  # noqa: E402
import pyarrow.parquet as pq  # noqa: E402
from distributed import Client  # noqa: E402

from orni_sim.base.configio import load_yaml  # noqa: E402
from orni_sim.ros.env import ensure_ros_env  # noqa: E402

from orni import lanes as lanes_mod  # noqa: E402
from orni.sweep.dask_exec import local_cluster  # noqa: E402
from orni.sweep.run import run_sweep  # noqa: E402
from orni.sweep.spec import Sweep, parse_sweep  # noqa: E402

TARGET_SCENARIO_S_PER_WALL_S = 1000.0


def bench_sweep_spec(grid_n: int, duration_s: float):
    path = ROOT / "config" / "sweeps" / "cma_tail_grid.yaml"
    raw = copy.deepcopy(load_yaml(path))
    raw["name"] = f"cma_tail_grid_{grid_n}x{grid_n}"
    for k in ("cm_alpha_scale", "tail_effectiveness"):
        raw["parameters"][k]["grid"]["n"] = grid_n
    raw.setdefault("set", {})["scenario.duration_s"] = float(duration_s)
    return parse_sweep(raw, source=str(path), name=raw["name"])


def lanes_rows(sw, lanes: list, log) -> list:
    def specs_for(n: int) -> list:
        """n samples spread evenly over the whole grid (every row sees the grid's mix of flying and
        diverging runs; past the grid's size the grid repeats)."""
        idx = np.floor(np.arange(n) * (sw.n_samples / n)).astype(np.int64) % sw.n_samples
        table = sw.samples(idx)
        return [sw.resolve(Sweep.sample_values(table, i)) for i in range(n)]

    lanes_mod.run_lanes(specs_for(1), lanes_per_call=1)          # warm: kernels loaded, trim cached
    rows = []
    for L in lanes:
        n = max(L, 8)
        specs = specs_for(n)
        log(f"bench_sweep: run_lanes, {L} lanes per call, {n} samples ...")
        t0 = time.perf_counter()
        res = lanes_mod.run_lanes(specs, lanes_per_call=L)
        wall = time.perf_counter() - t0
        sim = float(sum(r.sim_time_s for r in res))
        rows.append({"lanes_per_call": L, "samples": n, "wall_s": wall, "sim_s": sim,
                     "scenario_s_per_wall_s": sim / wall, "wall_per_lane_s": wall / n,
                     "diverged": int(sum(bool(r.diverged) for r in res))})
    return rows


def sweep_row(sw, out: Path, label: str, **kw) -> dict:
    t0 = time.perf_counter()
    s = run_sweep(sw, out, report=False, progress=False, **kw)
    wall = time.perf_counter() - t0
    split = {"resolve_s": 0.0, "lanes_s": 0.0, "chunk_wall_s": 0.0}
    for ln in (out / "timing.jsonl").read_text().splitlines():
        d = json.loads(ln)
        split["resolve_s"] += d["resolve_s"]
        split["lanes_s"] += d["lanes_s"]
        split["chunk_wall_s"] += d["wall_time_s"]
    return {"label": label, "samples": s["samples"], "jobs": s["jobs"], "executor": s["executor"],
            "chunks": s["chunks_run"], "chunk_size": s["chunk_size"], "wall_s": wall, "sim_s": s["sim_time_s_total"],
            "scenario_s_per_wall_s": s["sim_time_s_total"] / wall, "diverged": s["diverged"], **split}


def cluster_startup(workers: int) -> float:
    t0 = time.perf_counter()
    c = local_cluster(workers)
    with Client(c) as cl:
        cl.wait_for_workers(workers)
    c.close()
    return time.perf_counter() - t0


def main(argv=None) -> int:
    ensure_ros_env()
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--quick", action="store_true", help="10-s scenarios, lanes 1/8/64, a 3x3 grid (smoke test)")
    ap.add_argument("--lanes", default=None, help="lanes per call to measure (default 1,8,64,512)")
    ap.add_argument("--grid-n", type=int, default=None, help="grid points per axis (default 4: 64 samples)")
    ap.add_argument("--duration-s", type=float, default=None, help="scenario length (default 30 s)")
    ap.add_argument("--jobs", type=int, default=2, help="the parallel rows' workers (default 2)")
    a = ap.parse_args(argv)
    lanes = [int(x) for x in (a.lanes or ("1,8,64" if a.quick else "1,8,64,512")).split(",")]
    grid_n = a.grid_n or (3 if a.quick else 4)
    duration = a.duration_s or (10.0 if a.quick else 30.0)

    def log(msg):
        print(msg, file=sys.stderr, flush=True)

    load0 = os.getloadavg()
    sw = bench_sweep_spec(grid_n, duration)
    res = {"lane_engine": getattr(lanes_mod, "ENGINE", "orni.lanes"), "duration_s": duration,
           "grid": f"{grid_n}x{grid_n}x2x2", "samples": sw.n_samples, "load_avg_start": load0[0],
           "nproc": os.cpu_count(), "target_scenario_s_per_wall_s": TARGET_SCENARIO_S_PER_WALL_S}
    t_all = time.perf_counter()
    res["lanes"] = lanes_rows(sw, lanes, log)
    with tempfile.TemporaryDirectory(prefix="orni-bench-sweep-") as tmp:
        tmp = Path(tmp)
        log(f"bench_sweep: sweep of {sw.n_samples} samples, 1 process ...")
        res["jobs_1"] = sweep_row(sw, tmp / "j1", "processes, 1 job", jobs=1)
        log(f"bench_sweep: the same on {a.jobs} processes ...")
        res["jobs_n"] = sweep_row(sw, tmp / "jn", f"processes, {a.jobs} jobs", jobs=a.jobs)
        log(f"bench_sweep: the same on a Dask LocalCluster of {a.jobs} workers ...")
        res["dask_local"] = sweep_row(sw, tmp / "dask", f"Dask LocalCluster, {a.jobs} workers", jobs=a.jobs, dask="local")
        log("bench_sweep: LocalCluster start-up alone ...")
        res["dask_startup_s"] = cluster_startup(a.jobs)
        same = pq.read_table(tmp / "j1" / "results.parquet").equals(pq.read_table(tmp / "dask" / "results.parquet")) \
            and pq.read_table(tmp / "j1" / "results.parquet").equals(pq.read_table(tmp / "jn" / "results.parquet"))
        res["tables_identical"] = bool(same)
    j1, jn, dk = res["jobs_1"], res["jobs_n"], res["dask_local"]
    res["speedup_jobs"] = jn["scenario_s_per_wall_s"] / j1["scenario_s_per_wall_s"]
    res["dask_vs_processes"] = dk["scenario_s_per_wall_s"] / jn["scenario_s_per_wall_s"]
    per_sample = j1["wall_s"] / j1["samples"]
    res["per_sample"] = {"wall_s": per_sample, "resolve_s": j1["resolve_s"] / j1["samples"],
                         "lane_s": j1["lanes_s"] / j1["samples"],
                         "rest_s": (j1["wall_s"] - j1["resolve_s"] - j1["lanes_s"]) / j1["samples"],
                         "sim_s": j1["sim_s"] / j1["samples"]}
    # the physical floor of this engine: the lane run alone (no resolve, no store), per core
    res["floor_scenario_s_per_wall_s_per_core"] = j1["sim_s"] / j1["lanes_s"]
    res["best_scenario_s_per_wall_s"] = max(jn["scenario_s_per_wall_s"], dk["scenario_s_per_wall_s"])
    # 1,000,000 samples of this mix: core-hours at the measured per-sample cost (jobs 1), and the wall
    # time on N nodes of C cores with every core busy (the chunks are independent; the parallel
    # efficiency measured here, on a 2-core machine shared with other jobs, is reported beside it)
    eff = res["speedup_jobs"] / a.jobs
    core_h = 1e6 * per_sample / 3600.0
    res["estimate_1M"] = {"core_hours": core_h, "per_sample_core_s": per_sample, "parallel_efficiency_here": eff,
                          "wall_h": {f"{n} nodes x {c} cores": core_h / (n * c) for n, c in ((1, 2), (10, 32), (100, 32))}}
    res["wall_s"] = time.perf_counter() - t_all
    res["load_avg_end"] = os.getloadavg()[0]
    if a.json:
        print(json.dumps(res, indent=2))
        return 0
    print(f"bench_sweep: {res['lane_engine']}; {duration:g}-s scenarios, shipped grid coarsened to {res['grid']}; "
          f"load {load0[0]:.2f} -> {res['load_avg_end']:.2f}; {os.cpu_count()} cores")
    for r in res["lanes"]:
        print(f"  run_lanes {r['lanes_per_call']:4d} lanes/call: {r['samples']:4d} samples in {r['wall_s']:7.2f} s "
              f"= {r['scenario_s_per_wall_s']:7.1f} scenario-s/wall-s ({1e3 * r['wall_per_lane_s']:.0f} ms per lane)")
    for r in (j1, jn, dk):
        print(f"  sweep, {r['label']:28s}: {r['samples']} samples in {r['wall_s']:6.2f} s = "
              f"{r['scenario_s_per_wall_s']:7.1f} scenario-s/wall-s")
    print(f"  jobs {a.jobs} / jobs 1: {res['speedup_jobs']:.2f}x; Dask / processes: {res['dask_vs_processes']:.2f}x "
          f"(LocalCluster start-up {res['dask_startup_s']:.1f} s); tables identical: {res['tables_identical']}")
    ps = res["per_sample"]
    print(f"  per sample (1 job): {1e3 * ps['wall_s']:.0f} ms = resolve {1e3 * ps['resolve_s']:.1f} + lane "
          f"{1e3 * ps['lane_s']:.0f} + rest {1e3 * ps['rest_s']:.1f} ms; floor of this engine "
          f"{res['floor_scenario_s_per_wall_s_per_core']:.0f} scenario-s/wall-s per core; target "
          f"{TARGET_SCENARIO_S_PER_WALL_S:g} on 2 cores: best {res['best_scenario_s_per_wall_s']:.0f}")
    e = res["estimate_1M"]
    print(f"  1,000,000 samples: {e['core_hours']:.0f} core-hours ({e['per_sample_core_s']:.3f} core-s each); " +
          "; ".join(f"{k}: " + (f"{v:.1f} h" if v >= 1 else f"{60 * v:.1f} min") for k, v in e["wall_h"].items()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
