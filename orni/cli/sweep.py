"""``orni sweep SPEC.yaml -o DIR [--jobs N] [--dask local|ADDRESS] [--resume] [--json]``: robustness maps.

After Ctrl-C the hint names the command that completes the sweep, rebuilt from the parsed arguments
(:func:`orni.cli.command_line`): every option given, plus ``--resume``."""
from __future__ import annotations

import argparse
import json
import sys

from orni.cli import command_line
from orni.sweep.dask_exec import DEFAULT_CONNECT_TIMEOUT_S
from orni.sweep.run import DEFAULT_LANES_PER_CALL, MAX_AUTO_CHUNK, run_sweep
from orni.sweep.spec import load_sweep


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("spec", help="sweep spec: a name (config/sweeps/<name>.yaml) or a path to a YAML file")
    p.add_argument("-o", "--output", default=None, help="output directory (default ./sweeps/<sweep name>)")
    p.add_argument("--jobs", type=int, default=None,
                   help="local worker processes, or LocalCluster workers with --dask local (default: the CPUs)")
    p.add_argument("--dask", default=None, metavar="local|ADDRESS",
                   help="run the chunks on Dask: 'local' starts a LocalCluster on 127.0.0.1 (no dashboard); "
                        "tcp://HOST:8786 uses an existing scheduler")
    p.add_argument("--dask-timeout", type=float, default=DEFAULT_CONNECT_TIMEOUT_S, metavar="S",
                   help="with --dask ADDRESS: seconds for the scheduler to answer before giving up in one line "
                        f"(default {DEFAULT_CONNECT_TIMEOUT_S:g})")
    p.add_argument("--resume", action="store_true",
                   help="complete an interrupted sweep in -o: run only the missing samples (a damaged chunk file "
                        "is set aside and run again)")
    p.add_argument("--chunk-size", type=int, default=None,
                   help=f"samples per task (default: about 8 chunks per worker, at most {MAX_AUTO_CHUNK})")
    p.add_argument("--lanes-per-call", type=int, default=None,
                   help=f"lanes per orni.lanes.run_lanes call (default {DEFAULT_LANES_PER_CALL})")
    p.add_argument("--csv", action="store_true", help="also write results.csv")
    p.add_argument("--no-report", action="store_true", help="skip the figures and report.md")
    p.add_argument("--json", action="store_true", help="print the summary as one JSON object on stdout")


def resume_command(args: argparse.Namespace, out: str) -> str:
    """The command that completes this sweep: every option given, ``-o`` spelled out, ``--resume``."""
    return command_line(args._parser, args, output=str(out), resume=True)


def run(args: argparse.Namespace) -> int:
    # the sweep machinery (pyarrow, numpy, the model) is imported here, not when `orni --help` builds the parser

    sw = load_sweep(args.spec)                       # validates every path: one line naming the key, exit 2
    out = args.output or f"sweeps/{sw.name}"
    try:
        s = run_sweep(sw, out, jobs=args.jobs, dask=args.dask, resume=args.resume,
                      lanes_per_call=args.lanes_per_call or DEFAULT_LANES_PER_CALL, chunk_size=args.chunk_size,
                      csv=args.csv, report=not args.no_report, progress=not args.json,
                      dask_timeout_s=args.dask_timeout)
    except KeyboardInterrupt:
        print(f"orni sweep: interrupted; the finished chunks are in {out}/chunks: "
              f"{resume_command(args, out)} completes it", file=sys.stderr)
        return 130
    if args.json:
        print(json.dumps(s, indent=1, default=str))
    else:
        rate = s["scenario_s_per_wall_s"]
        print(f"sweep {s['sweep']}: {s['samples']} samples ({s['samples_run']} run now, {s['samples_resumed']} "
              f"from earlier chunks), {s['diverged']} diverged; {s['sim_time_s_total']:.0f} scenario-s in "
              f"{s['wall_time_s']:.1f} s" + (f" ({rate:.0f} scenario-s per wall-s on {s['executor']}, "
                                              f"{s['jobs']} jobs)" if rate else ""))
        print(f"  table  {s['paths']['table']}" + (f"\n  csv    {s['paths']['csv']}" if "csv" in s["paths"] else ""))
        if "report" in s["paths"]:
            print(f"  report {s['paths']['report']}")
            for f in s["paths"]["figures"]:
                print(f"  figure {f}")
    return 0
