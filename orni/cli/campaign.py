"""``orni campaign [-o DIR] [--jobs N] [--trim-mode MODE] [--sensitivity] [--json]``: the thesis matrix."""
from __future__ import annotations

import argparse
import json

from orni.campaign import (campaign_run_count, other_trim_modes, run_campaign, run_sensitivity, sensitivity_plan,
                           variant_for_trim_mode)
from orni_sim.scenario import load_scenario
from orni_sim.base.errors import ConfigError
from orni_sim.model.trim import TRIM_MODES


def add_arguments(p: argparse.ArgumentParser) -> None:
    # the counts in the help texts are computed from the matrix (orni.campaign), as the run's progress bar is
    n = campaign_run_count()
    modes = len(other_trim_modes())
    sens = sensitivity_plan()
    p.description = (f"{p.description}: {n['campaign']} runs, and {n['trim_sensitivity']} more for the "
                     f"claims-by-trim-mode table ({n['total']} in all; --no-trim-sensitivity or --only skip those)")
    p.add_argument("-o", "--output", default="campaign", help="output directory (default ./campaign)")
    p.add_argument("--jobs", type=int, default=None, help="worker processes (default: number of CPUs)")
    p.add_argument("--trim-mode", choices=TRIM_MODES, default=None,
                   help="operating point: the periodic trim mode (default: the aircraft config's)")
    p.add_argument("--no-trim-sensitivity", action="store_true",
                   help=f"skip the claims-by-trim-mode table (it runs the {n['trim_sensitivity'] // max(1, modes)}-run "
                        f"matrix under each of the other {modes} trim modes: {n['trim_sensitivity']} runs)")
    p.add_argument("--sensitivity", action="store_true",
                   help="also run every alternative of docs/model.md (trim modes, tail limits, PD derivative, "
                        f"ABC error signal, anti-windup, wing loads): {len(sens)} variants, "
                        f"{sum(len(s) for _, s in sens)} more runs; writes sensitivity.md / .json")
    p.add_argument("--json", action="store_true", help="print the verdicts and per-run metrics as JSON")
    p.add_argument("--no-png", action="store_true", help="skip the figures")
    p.add_argument("--only", nargs="+", default=None, metavar="SCENARIO", help="run only these scenarios")


def run(args: argparse.Namespace) -> int:
    if args.jobs is not None and args.jobs < 1:
        raise ConfigError(f"--jobs: must be >= 1, got {args.jobs}")
    names = None
    if args.only:
        names = [load_scenario(n).name for n in args.only]  # validate first: one-line error
    variant = variant_for_trim_mode(args.trim_mode)
    s = run_campaign(args.output, jobs=args.jobs, names=names, png=not args.no_png, variant=variant,
                     trim_sensitivity=not args.no_trim_sensitivity and names is None, progress=not args.json)
    sens = None
    if args.sensitivity:
        sens = run_sensitivity(f"{args.output}/sensitivity_study", jobs=args.jobs, progress=not args.json)
    if args.json:
        out = {"wall_time_s": s["wall_time_s"], "jobs": s["jobs"], "run_count": s["run_count"], "report": s.get("report"),
               "operating_point": s["operating_point"], "claims": s["claims"], "rows": s["rows"],
               "sensitivity": [{"variant": c["variant"]["key"], "claims": {k["id"]: k["reproduced"] for k in c["claims"]}}
                               for c in s.get("sensitivity", {}).get("columns", [])],
               "runs": {n: {"metrics": r["metrics"], "real_time_factor": r["real_time_factor"],
                            "run_wall_time_s": r["run_wall_time_s"], "result_file": r["result_file"], "png": r["png"]}
                        for n, r in s["runs"].items()}}
        if sens is not None:
            out["sensitivity_study"] = {"wall_time_s": sens["wall_time_s"], "columns": [
                {"variant": c["variant"]["key"], "claims": {k["id"]: k["reproduced"] for k in c["claims"]}}
                for c in sens["columns"]]}
        print(json.dumps(out, indent=1, default=str))
    else:
        n = sum(1 for c in s["claims"] if c["reproduced"])
        rc = s["run_count"]
        extra = f" ({rc['campaign']} + {rc['trim_sensitivity']} under the other trim modes)" if rc["trim_sensitivity"] else ""
        print(f"campaign: {rc['total']} runs{extra} in {s['wall_time_s']:.1f} s; {n} of {len(s['claims'])} thesis "
              f"claims reproduced; report {s.get('report')}")
        if sens is not None:
            print(f"sensitivity: {len(sens['columns'])} variants, {sens['runs']} runs in {sens['wall_time_s']:.0f} s; "
                  f"{args.output}/sensitivity_study/sensitivity.md")
    return 0
