"""``orni campaign [-o DIR] [--jobs N] [--json]``: the whole thesis matrix, in parallel, with a report."""
from __future__ import annotations

import argparse
import json

HELP = "run the thesis's experiment matrix in parallel processes and write a Markdown report with figures"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("-o", "--output", default="campaign", help="output directory (default ./campaign)")
    p.add_argument("--jobs", type=int, default=None, help="worker processes (default: number of CPUs)")
    p.add_argument("--json", action="store_true", help="print the judged table and per-run metrics as JSON")
    p.add_argument("--no-png", action="store_true", help="skip the figures")
    p.add_argument("--only", nargs="+", default=None, metavar="SCENARIO", help="run only these scenarios")


def run(args: argparse.Namespace) -> int:
    from orni_sim.errors import ConfigError

    from orni.campaign import run_campaign
    from orni.scenario import load_scenario

    if args.jobs is not None and args.jobs < 1:
        raise ConfigError(f"--jobs: must be >= 1, got {args.jobs}")
    names = None
    if args.only:
        names = [load_scenario(n).name for n in args.only]  # validate first: one-line error
    s = run_campaign(args.output, jobs=args.jobs, names=names, png=not args.no_png)
    if args.json:
        out = {"wall_time_s": s["wall_time_s"], "jobs": s["jobs"], "report": s.get("report"),
               "rows": s["rows"],
               "runs": {n: {"metrics": r["metrics"], "real_time_factor": r["real_time_factor"],
                            "run_wall_time_s": r["run_wall_time_s"], "result_file": r["result_file"], "png": r["png"]}
                        for n, r in s["runs"].items()}}
        print(json.dumps(out, indent=1, default=str))
    else:
        import sys
        print(f"campaign: {len(s['runs'])} runs in {s['wall_time_s']:.1f} s; report {s.get('report')}", file=sys.stderr)
    return 0
