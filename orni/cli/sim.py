"""``orni sim SCENARIO [-o OUT] [--json]``: run one scenario closed loop without ROS."""
from __future__ import annotations

import argparse
import json
import sys

from orni.lanes import run_scenario
from orni.metrics import format_metric
from orni.report import plot_run
from orni_sim.scenario import load_scenario
from orni_sim.base.errors import ConfigError


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("scenario", help="scenario name (config/scenarios/<name>.yaml) or path to a YAML file")
    p.add_argument("-o", "--output", default=None,
                   help="result file (.npz or .csv) with every plotted signal; default <scenario>.npz")
    p.add_argument("--json", action="store_true", help="print the metrics as JSON on stdout")
    p.add_argument("--png", default=None, help="also write the thesis-layout figure to this PNG")


def run(args: argparse.Namespace) -> int:
    from pathlib import Path

    sc = load_scenario(args.scenario)
    out = args.output or f"{sc.name}.npz"
    if Path(out).suffix not in (".npz", ".csv"):
        raise ConfigError(f"-o {out}: result file must end in .npz or .csv")
    res = run_scenario(sc)
    path = res.save(out)
    if args.png:
        plot_run(res.series, args.png, title=sc.description)
    summary = {"scenario": sc.name, "controller": sc.mode, "engine": res.meta.get("engine"),
               "result_file": str(path), "sim_time_s": res.sim_time_s,
               "wall_time_s": round(res.wall_time_s, 3), "real_time_factor": round(res.real_time_factor, 2),
               "divergence_reason": res.divergence_reason or None, "metrics": res.metrics}
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        m = res.metrics
        print(f"{sc.name}: {sc.description} (controller {sc.mode}, {res.meta.get('engine')})")
        for k, v in m.items():
            print(f"  {k:45s} {format_metric(v)}")
        print(f"  wrote {path} ({res.sim_time_s:.1f} s simulated in {res.wall_time_s:.2f} s, "
              f"{res.real_time_factor:.1f}x real time)", file=sys.stderr)
    return 0
