"""``orni run [SCENARIO] [-o DIR] [--timing lockstep|realtime] [--json] [--no-record] [--no-viewer]``:
the SIL graph in one command (stands in for a launch file).

The run is resolved ONCE (``orni.runspec.resolve_run``: scenario, aircraft, controller config,
rates, and the ``-p`` values that belong to the run) and written to ``DIR/spec.yaml``; every node
gets its path as the ``run_spec`` parameter and builds its side of the loop from it (no node parses
the scenario again).  Then it starts, as separate processes and through the executables ``ros2 run``
uses (orni.launch): ``orni recorder`` (MCAP) and ``orni viewer`` (.rrd) when they exist and are not
switched off, then ``orni_control pilot``, ``orni_control mrac`` and ``orni_sim plant``, all with one
generated ``--params-file`` (``DIR/params.yaml``).  It waits for the plant to end the scenario, stops
the other nodes (SIGINT, SIGTERM after a grace period, then SIGKILL), and prints the metrics ``orni
sim`` prints (orni.metrics.compute_metrics) -- from the recording when it holds every state, else
from the plant's and controller's own result files.

``-p NODE:NAME:=VALUE``: ``plant:physics_dt_s`` / ``substeps`` / ``duration_s`` /
``cm_alpha_scale`` / ``tail_effectiveness``, ``mrac:mode`` / ``adaptation`` / any controller-config
key (``mrac:pi.kp_per_s:=8``) and ``pilot:amplitude_radps`` / ``start_s`` / ``half_duration_s`` go
into the run spec (the last layer of its override order); every other name is a node parameter.

Environment: the DDS configuration of :mod:`orni_sim.ros.network` (the loopback profile unless you
chose otherwise; ``--dds open`` = ``ORNI_DDS=open``), inherited by every node and named in one log
line; ``ROS_DOMAIN_ID``: kept if set, else a free one in 1..101 (orni.launch).

Outputs (``-o DIR``, default ``./runs/<YYYYmmdd-HHMMSS>-<scenario>/``): ``run.mcap``, ``run.rrd``,
``metrics.json``, ``report.md`` + ``run.png``, ``scenario.yaml``, ``spec.yaml``, ``params.yaml``,
``state.npz`` / ``status.npz`` (the nodes' result files) and ``logs/<node>.log``.

Exit status: 0 when the scenario ran to its end (or diverged: that is a result); 3 when the plant
ended the run in failsafe; 1 when a node crashed or the start-up failed (one line naming the node;
whatever was recorded is kept); 2 for bad input (nothing is started), or when the run ended but its
recording is damaged (one line naming the chunk; the metrics then come from the result files);
130 on Ctrl-C.
"""
from __future__ import annotations

import argparse
import dataclasses
import datetime as _dt
import json
import os
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from orni_sim.base.errors import ConfigError, OrniError
from orni_sim.ros.env import ensure_ros_env
from orni_sim.ros.network import applied
from orni_sim.ros.wire import load_series
from orni_sim.scenario import Failure

from orni_control.core.registry import controller_class

from orni.launch import Launcher, claim_domain_id, find_executable
from orni.metrics import compute_metrics, format_metric
from orni.recording.mcap_reader import (STATE_TOPIC, STATUS_TOPIC, DamagedRecording, Recording, read_recording,
                                        to_series)
from orni.report import plot_run
from orni.runspec import resolve_run
from orni.scenario import load_scenario, make_pilot, resolve_scenario_path

#: -p names that belong to the run spec (the rest are node parameters)
SPEC_PARAMS = {"plant": ("physics_dt_s", "substeps", "duration_s", "cm_alpha_scale", "tail_effectiveness"),
               "mrac": ("mode", "adaptation"), "pilot": ("amplitude_radps", "start_s", "half_duration_s")}


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("scenario", nargs="?", default="default",
                   help="scenario name (config/scenarios/<name>.yaml) or YAML path (default: the embedded 'default')")
    p.add_argument("-o", "--output-dir", default=None, help="run directory (default ./runs/<YYYYmmdd-HHMMSS>-<scenario>/)")
    p.add_argument("--timing", choices=["lockstep", "realtime"], default="lockstep",
                   help="lockstep (default: deterministic, as fast as ROS allows) or realtime (wall-clock rate)")
    p.add_argument("--json", action="store_true", help="print the summary (metrics, paths, counters) as JSON on stdout")
    p.add_argument("--no-record", action="store_true", help="do not start the recorder")
    p.add_argument("--no-viewer", action="store_true", help="do not start the viewer")
    p.add_argument("--viewer-url", default=None,
                   help="also stream live to this rerun viewer (e.g. rerun+http://127.0.0.1:9876/proxy; "
                        "start it with 'rerun --bind 127.0.0.1')")
    p.add_argument("--no-report", action="store_true", help="skip the PNG/markdown report")
    p.add_argument("--dds", choices=["loopback", "open"], default=None,
                   help="DDS for this run: loopback (the default unless you set your own DDS environment: no other "
                        "host can reach the graph) or open (plain ROS 2 defaults, for a multi-host run: every "
                        "interface); the same as ORNI_DDS=loopback|open (README \"Networking\")")
    p.add_argument("-p", "--param", action="append", default=[], metavar="NODE:NAME:=VALUE",
                   help="a run value or node parameter, e.g. mrac:pi.kp_per_s:=8.0, plant:command_timeout_s:=1.0")
    p.add_argument("--startup-timeout-s", type=float, default=60.0, help="wall time for the graph to connect (s)")
    p.add_argument("--rt-priority", type=int, default=0, metavar="N",
                   help="run mrac and pilot (and their DDS threads) under SCHED_FIFO priority N and the plant at N+1 "
                        "(1..98; needs CAP_SYS_NICE; default 0 = normal scheduling). Recorder and viewer stay normal.")


def _log(msg: str) -> None:
    print(f"orni run: {msg}", file=sys.stderr, flush=True)


@dataclass
class Plan:
    """A run, ready to start: the resolved spec, the run directory, what to start."""
    scenario: object
    source: Path
    out: Path
    record: bool
    view: bool
    params_file: Path
    spec_file: Path
    window_s: tuple
    files: dict = field(default_factory=dict)


def _parse_p(items) -> dict:
    out: dict = {}
    for it in items:
        node, sep, rest = it.partition(":")
        name, sep2, val = rest.partition(":=")
        if not sep or not sep2 or node not in ("plant", "mrac", "pilot") or not name:
            raise ConfigError(f"-p {it!r}: expected NODE:NAME:=VALUE with NODE one of plant, mrac, pilot")
        out.setdefault(node, {})[name] = yaml.safe_load(val)
    return out


def _split_p(extra: dict) -> tuple:
    """(run values per node, node parameters per node): controller-config keys (dotted) and the
    SPEC_PARAMS go to the run spec."""
    run, node = {}, {}
    for n, kv in extra.items():
        for k, v in kv.items():
            to_run = k in SPEC_PARAMS[n] or (n == "mrac" and "." in k)
            (run if to_run else node).setdefault(n, {})[k] = v
    return run, node


def _resolve(sc, run_p: dict):
    """The run spec of scenario ``sc`` with the -p run values as its last layer."""
    plant, mrac, pilot = run_p.get("plant", {}), run_p.get("mrac", {}), run_p.get("pilot", {})
    if "mode" in mrac:
        controller_class(str(mrac["mode"]), where="mode")      # one line naming it if it is none
    names = ", ".join(f"{n}:{k}" for n, kv in run_p.items() for k in kv)
    try:
        changes = {}
        if "mode" in mrac and mrac["mode"] != sc.mode:
            # the scenario's ABC switch and overrides were its own controller's
            changes.update(mode=mrac["mode"], controller_config=None, adaptation=None, controller_overrides={})
        if "adaptation" in mrac:
            changes["adaptation"] = bool(mrac["adaptation"])
        if "duration_s" in plant:
            changes["duration_s"] = float(plant["duration_s"])
        if "cm_alpha_scale" in plant or "tail_effectiveness" in plant:
            f0 = Failure(t_s=0.0, cm_alpha_scale=plant.get("cm_alpha_scale"), tail_effectiveness=plant.get("tail_effectiveness"))
            changes["failures"] = tuple([f for f in sc.failures if f.t_s <= 0] + [f0] +
                                        [f for f in sc.failures if f.t_s > 0])
        if pilot:
            changes["pilot"] = {**sc.pilot, **pilot}
        sc = dataclasses.replace(sc, **changes) if changes else sc
        over: dict = {}
        for k, v in mrac.items():
            if "." in k:
                sec, key = k.split(".", 1)
                over.setdefault(sec, {})[key] = v
        if "mode" in mrac:
            over["mode"] = mrac["mode"]
        return resolve_run(sc, controller_overrides=over, physics_dt_s=plant.get("physics_dt_s"),
                           substeps=plant.get("substeps"))
    except (ConfigError, TypeError, ValueError) as exc:
        raise ConfigError(f"-p {names}: {exc}") from None


def prepare(args) -> Plan:
    """Resolve everything and write the run directory's inputs; ConfigError before anything starts."""
    if args.dds:
        os.environ["ORNI_DDS"] = args.dds
    ensure_ros_env()                             # the DDS configuration, inherited by every node
    if not 0 <= args.rt_priority <= 98:
        raise ConfigError(f"--rt-priority: {args.rt_priority} is not in 0..98 (the plant runs at N+1)")
    src = resolve_scenario_path(args.scenario).resolve()
    sc = load_scenario(src)                      # bad scenario -> one line, exit 2, nothing started
    run_p, node_p = _split_p(_parse_p(args.param))
    spec = _resolve(sc, run_p)
    if "ROS_DOMAIN_ID" not in os.environ or not os.environ["ROS_DOMAIN_ID"].strip():
        os.environ["ROS_DOMAIN_ID"] = str(claim_domain_id())
    stamp = _dt.datetime.now().strftime("%Y%m%d-%H%M%S")
    out = Path(args.output_dir) if args.output_dir else Path.cwd() / "runs" / f"{stamp}-{sc.name}"
    if out.exists() and any(out.iterdir()) and not (out / "params.yaml").exists():
        raise ConfigError(f"-o {out}: exists and is not an orni run directory; choose another")
    (out / "logs").mkdir(parents=True, exist_ok=True)
    for stale in ("run.mcap", "run.rrd", "state.npz", "status.npz", "metrics.json"):
        (out / stale).unlink(missing_ok=True)
    (out / "scenario.yaml").write_text(src.read_text(encoding="utf-8"), encoding="utf-8")
    spec_file = spec.save(out / "spec.yaml")
    record = not args.no_record and find_executable("orni", "recorder") is not None
    view = not args.no_viewer and find_executable("orni", "viewer") is not None
    if not args.no_record and not record:
        _log("no 'recorder' executable (ament index): not recording; metrics from the nodes' result files")
    if not args.no_viewer and not view:
        _log("no 'viewer' executable (ament index): no .rrd file")
    rs = str(spec_file)
    params = {
        "plant": {"run_spec": rs, "timing": args.timing, "result_file": str(out / "state.npz"),
                  "min_state_subscribers": 1 + int(record) + int(view),     # mrac (+ recorder, viewer)
                  "min_clock_subscribers": 1 + int(record),                 # pilot (+ recorder)
                  "min_recorders": int(record), "startup_timeout_s": float(args.startup_timeout_s)},
        # lockstep: the mrac subscribes to /orni/state and the pilot to /clock only when the recorder
        # (and viewer) are matched on what they publish, and the plant starts only then
        "mrac": {"run_spec": rs, "timing": args.timing, "status_file": str(out / "status.npz"),
                 "min_cmd_subscribers": 1 + int(record), "min_status_subscribers": int(record) + int(view)},
        "pilot": {"run_spec": rs, "timing": args.timing, "min_cmd_subscribers": 1 + int(record)},
    }
    for n, kv in node_p.items():
        params[n].update(kv)
    pfile = out / "params.yaml"
    pfile.write_text(yaml.safe_dump({n: {"ros__parameters": v} for n, v in params.items()}, sort_keys=False),
                     encoding="utf-8")
    window = make_pilot(spec.pilot.pilot, "run spec").window_s()
    return Plan(sc, src, out, record, view, pfile, spec_file, window,
                {"mcap": out / "run.mcap", "rrd": out / "run.rrd", "state": out / "state.npz",
                 "status": out / "status.npz"})


def launch(plan: Plan, args) -> tuple:
    """Start the graph, wait for the plant, stop everything; (status, failure, node results, wall s)."""
    L = Launcher(plan.out / "logs")
    _log(f"scenario {plan.scenario.name} ({plan.scenario.description or plan.source}); timing {args.timing}; "
         f"ROS_DOMAIN_ID={os.environ['ROS_DOMAIN_ID']}; outputs in {plan.out}")
    _log(f"DDS: {applied().describe()}")
    t0 = time.monotonic()
    status, failure, rcs = 0, "", {}
    mcap, rrd = plan.files["mcap"], plan.files["rrd"]
    try:
        if plan.record:
            _start_and_wait(L, plan, "recorder", ["-o", mcap, "--scenario", plan.source, "--params", plan.params_file])
        if plan.view:
            va = ["--save", rrd] + (["--connect", args.viewer_url] if args.viewer_url else ["--no-connect"])
            _start_and_wait(L, plan, "viewer", va)
        ros = ["--ros-args", "--params-file", plan.params_file]
        if args.rt_priority:
            L.env["ORNI_RT_PRIORITY"] = str(args.rt_priority)
        L.start("pilot", "orni_control", "pilot", ros)
        L.start("mrac", "orni_control", "mrac", ros)
        if args.rt_priority:
            # the plant is the clock: one level above the controller and the pilot, so that a plant
            # waking for its deadline preempts them (20-s real-time runs: 51-66 -> 20 late ticks)
            L.env["ORNI_RT_PRIORITY"] = str(min(99, args.rt_priority + 1))
        plant = L.start("plant", "orni_sim", "plant", ros)
        _log(f"started {', '.join(L.procs)}; logs in {plan.out / 'logs'}")
        status, failure = _watch(L, plant, t0)
    except KeyboardInterrupt:
        failure, status = "interrupted (Ctrl-C)", 130
    except OrniError as err:
        failure = str(err)
    finally:
        # the recorder / viewer may be seconds behind a fast lockstep run: stop the control nodes
        # first, then wait until the output files stop growing (the queues are drained), then stop them
        for n in ("plant", "pilot", "mrac"):
            if n in L.procs:
                rcs.update(L.stop([n], grace_s=3.0))
        if status != 130:
            _wait_quiet([f for f, on in ((mcap, plan.record), (rrd, plan.view)) if on], quiet_s=1.0, max_s=30.0)
        for n in [n for n in ("plant", "pilot", "mrac", "viewer", "recorder") if n in L.procs and n not in rcs]:
            rcs.update(L.stop([n], grace_s=8.0 if n in ("recorder", "viewer") else 3.0))
    return status, failure, rcs, time.monotonic() - t0


def _start_and_wait(L, plan, name, args) -> None:
    ready = plan.out / "logs" / f"{name}.ready"
    ready.unlink(missing_ok=True)
    p = L.start(name, "orni", name, [*args, "--ready-file", ready])
    if not L.wait_file(ready, p, 30.0):
        raise OrniError(f"node '{name}' did not start ({p.last_error_line() or 'no output'}; log {p.log})")


def _watch(L, plant, t0) -> tuple:
    last_note = time.monotonic()
    while plant.poll() is None:
        dead = [p for p in L.exited() if p.name != "plant"]
        if dead:
            p = dead[0]
            return 0, (f"node '{p.name}' {p.how_it_ended()} before the scenario ended"
                       f" ({p.last_error_line() or 'no output'}; log {p.log})")
        if time.monotonic() - last_note > 10.0:
            last_note = time.monotonic()
            _log(f"running ({last_note - t0:.0f} s)")
        time.sleep(0.05)
    rc = plant.poll()
    if rc == 3:
        return 3, f"node 'plant' ended the run in failsafe ({plant.last_error_line()})"
    if rc != 0:
        return 0, f"node 'plant' {plant.how_it_ended()} ({plant.last_error_line() or 'no output'}; log {plant.log})"
    return 0, ""


def metrics_series(plan: Plan, summary: dict) -> tuple:
    """(series, source, plant summary): the recording when it holds every published State and status,
    else the plant's and controller's own result files (state.npz, status.npz)."""
    series, source, plant_meta = None, None, {}
    sf, cf = plan.files["state"], plan.files["status"]
    if sf.is_file() and sf.stat().st_size > 0:
        try:
            plant_meta, cols = load_series(sf)
            if len(cols.get("step", ())):
                rec = Recording(path=sf)
                rec.topics[STATE_TOPIC] = cols
                if cf.is_file():
                    rec.topics[STATUS_TOPIC] = load_series(cf)[1]
                series, source = to_series(rec), "result files (state.npz, status.npz)"
        except Exception as exc:  # noqa: BLE001
            _log(f"cannot read the result files: {type(exc).__name__}: {exc}")
    mcap = plan.files["mcap"]
    if plan.record and mcap.is_file():
        try:
            rec = read_recording(mcap, topics=[STATE_TOPIC, STATUS_TOPIC])
            n_st, n_cs = rec.counts.get(STATE_TOPIC, 0), rec.counts.get(STATUS_TOPIC, 0)
            want = int(plant_meta.get("steps", -1)) + 1 if plant_meta else n_st
            summary["recording"] = {"file": str(mcap), "states": n_st, "controller_status": n_cs,
                                    "expected_states": want}
            if n_st == want and n_cs >= want:
                series, source = to_series(rec), "recording (run.mcap)"
            else:
                _log(f"the recording holds {n_st} states and {n_cs} controller status of {want} published; "
                     f"metrics from the nodes' result files")
        except DamagedRecording as err:   # one line naming the chunk and the way out; exit 2
            summary["recording"] = {"file": str(mcap), "damaged": str(err)}
            print(f"orni run: error: {err}; metrics from the nodes' result files", file=sys.stderr, flush=True)
        except OrniError as err:
            _log(f"recording unreadable: {err}")
    return series, source, plant_meta


def summarize(plan: Plan, args, status, failure, rcs, wall) -> dict:
    summary = {"scenario": plan.scenario.name, "description": plan.scenario.description, "timing": args.timing,
               "rt_priority": args.rt_priority, "dds": applied().describe(),
               "ros_domain_id": int(os.environ["ROS_DOMAIN_ID"]), "output_dir": str(plan.out),
               "spec_file": str(plan.spec_file), "wall_time_s": round(wall, 3), "exit_status": status,
               "error": failure or None,
               "nodes": {n: {"exit_status": rc, "stopped_by": how} for n, (rc, how) in rcs.items()}}
    series, source, plant_meta = metrics_series(plan, summary)
    if status == 0 and summary.get("recording", {}).get("damaged"):
        summary["exit_status"] = 2          # the run ended, but its recording is damaged
    if plan.view and plan.files["rrd"].is_file():
        summary["rerun_file"] = str(plan.files["rrd"])
    if plant_meta:
        summary["plant"] = plant_meta
    if series is not None and len(series.get("t_s", ())) >= 2:
        summary["metrics_source"] = source
        summary["metrics"] = compute_metrics(series, doublet_window_s=plan.window_s,
                                             diverged=bool(plant_meta.get("diverged", False)),
                                             divergence_time_s=plant_meta.get("divergence_time_s"))
        if not args.no_report:
            try:
                summary["report"] = str(_write_report(plan.out, plan.scenario, series, summary))
            except Exception as exc:  # noqa: BLE001 -- a report is a bonus; the metrics stand
                _log(f"report not written: {type(exc).__name__}: {exc}")
    (plan.out / "metrics.json").write_text(json.dumps(summary, indent=2, default=str), encoding="utf-8")
    return summary


def run(args: argparse.Namespace) -> int:
    plan = prepare(args)
    status, failure, rcs, wall = launch(plan, args)
    if failure:
        print(f"orni run: error: {failure}", file=sys.stderr, flush=True)
        status = status or 1
    summary = summarize(plan, args, status, failure, rcs, wall)
    if args.json:
        print(json.dumps(summary, indent=2, default=str))
    else:
        _print_summary(plan, summary)
    return summary["exit_status"]


def _print_summary(plan: Plan, summary: dict) -> None:
    sc = plan.scenario
    print(f"{sc.name}: {sc.description}", file=sys.stderr)
    for k, v in (summary.get("metrics") or {}).items():
        print(f"  {k:45s} {format_metric(v)}", file=sys.stderr)
    pm = summary.get("plant")
    if pm:
        lat = pm.get("latency_ms", {})
        print(f"  SIL: {pm.get('steps')} steps in {pm.get('wall_time_s', 0):.2f} s wall "
              f"({pm.get('wall_per_step_ms', float('nan')):.3f} ms/step); rejected {pm.get('commands_rejected')}, "
              f"late {pm.get('commands_late')}, overruns {pm.get('step_overruns')}; state->command latency p50 "
              f"{format_metric(lat.get('p50'))} ms, p99 {format_metric(lat.get('p99'))} ms", file=sys.stderr)
    f = plan.files
    print(f"  outputs in {plan.out}/ (metrics.json, spec.yaml"
          + (", run.mcap" if (plan.record and f["mcap"].is_file()) else "")
          + (", run.rrd" if (plan.view and f["rrd"].is_file()) else "")
          + (", report.md, run.png" if "report" in summary else "") + ", logs/)", file=sys.stderr)


def _wait_quiet(paths, quiet_s: float = 1.0, max_s: float = 30.0) -> None:
    """Wait until none of ``paths`` has grown for ``quiet_s`` (at most ``max_s``)."""
    def sizes():
        return [p.stat().st_size if p.exists() else -1 for p in paths]

    if not paths:
        return
    t_end = time.monotonic() + max_s
    last, since = sizes(), time.monotonic()
    while time.monotonic() < t_end:
        time.sleep(0.1)
        now = sizes()
        if now != last:
            last, since = now, time.monotonic()
        elif time.monotonic() - since >= quiet_s:
            return


def _write_report(out: Path, sc, series: dict, summary: dict) -> Path:
    png = plot_run(series, out / "run.png", title=f"{sc.name}: {sc.description} (SIL, {summary['timing']})")
    m = summary.get("metrics", {})
    lines = [f"# orni run: {sc.name}", "", sc.description or "", "",
             f"- timing: {summary['timing']}; ROS_DOMAIN_ID {summary['ros_domain_id']}; wall {summary['wall_time_s']} s",
             f"- metrics from: {summary.get('metrics_source')}", "", "| metric | value |", "|---|---|"]
    lines += [f"| {k} | {v} |" for k, v in m.items()]
    pm = summary.get("plant", {})
    if pm:
        lines += ["", "## SIL health", "", "| counter | value |", "|---|---|"]
        for k in ("steps", "ended_by", "commands_rejected", "commands_late", "step_overruns", "failsafe_steps",
                  "wall_per_step_ms", "latency_ms", "period_jitter_ms"):
            if k in pm:
                lines.append(f"| {k} | {pm[k]} |")
    lines += ["", f"![run]({Path(png).name})", ""]
    p = out / "report.md"
    p.write_text("\n".join(lines), encoding="utf-8")
    return p
