"""``orni sim SCENARIO [-o OUT] [--json]``: run one scenario closed loop without ROS."""
from __future__ import annotations

import argparse
import json

from orni.lanes import load_kernels, run_lane
from orni.runspec import resolve_run
from orni.metrics import format_metric
from orni.report import plot_run
from orni_sim.scenario import load_scenario
from orni_sim.base.errors import ConfigError


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("scenario", help="scenario name (config/scenarios/<name>.yaml) or path to a YAML file")
    p.add_argument("-o", "--output", default=None,
                   help="result file (.npz or .csv) with every plotted signal; default <scenario>.npz")
    p.add_argument("--json", action="store_true",
                   help="print the metrics and timings as JSON on stdout (real_time_factor: simulated s per s of "
                        "stepping, the compiled loop alone; kernel_load_wall_s, setup_wall_s, metrics_wall_s apart)")
    p.add_argument("--png", default=None, help="also write the thesis-layout figure to this PNG")


def run(args: argparse.Namespace) -> int:
    from pathlib import Path

    sc = load_scenario(args.scenario)
    out = args.output or f"{sc.name}.npz"
    if Path(out).suffix not in (".npz", ".csv"):
        raise ConfigError(f"-o {out}: result file must end in .npz or .csv")
    spec = resolve_run(sc)
    load_s = load_kernels(spec)          # the numba cache load (or compile), once per process: timed apart
    res = run_lane(spec)
    path = res.save(out)
    parts = res.meta["wall_s"]
    stepping_s = parts["stepping_s"]
    rtf = res.sim_time_s / stepping_s if stepping_s > 0 else float("inf")
    if args.png:
        plot_run(res.series, args.png, title=sc.description)
    summary = {"scenario": sc.name, "controller": sc.mode, "engine": res.meta.get("engine"),
               "result_file": str(path), "sim_time_s": res.sim_time_s,
               "stepping_wall_s": round(stepping_s, 6), "real_time_factor": round(rtf, 1),
               "setup_wall_s": round(parts["setup_s"], 6), "metrics_wall_s": round(parts["metrics_s"], 6),
               "kernel_load_wall_s": round(load_s, 3), "wall_time_s": round(res.wall_time_s + load_s, 3),
               "divergence_reason": res.divergence_reason or None, "metrics": res.metrics}
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        m = res.metrics
        print(f"{sc.name}: {sc.description} (controller {sc.mode}, {res.meta.get('engine')})")
        for k, v in m.items():
            print(f"  {k:45s} {format_metric(v)}")
        print(f"  wrote {path}: {res.sim_time_s:.1f} s simulated in {stepping_s:.3f} s of stepping = "
              f"{rtf:.0f}x real time (the compiled loop alone; besides: kernel load from the numba cache "
              f"{load_s:.2f} s once per process, set-up {parts['setup_s']:.3f} s, metrics {parts['metrics_s']:.3f} s)")
    return 0
