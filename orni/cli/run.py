"""``orni run [SCENARIO] [-o DIR] [--timing lockstep|realtime] [--json] [--no-record] [--no-viewer]``:
the SIL graph in one command (stands in for a launch file).

Starts, as separate processes and through the executables ``ros2 run`` uses (orni.launch):
``orni recorder`` (MCAP) and ``orni viewer`` (.rrd) when they exist and are not switched off, then
``orni_control pilot``, ``orni_control mrac`` and ``orni_sim plant``, all with one generated
``--params-file`` (``DIR/params.yaml``).  It waits for the plant to end the scenario, stops the
other nodes (SIGINT, SIGTERM after a grace period, then SIGKILL), and prints the metrics ``orni sim``
prints (orni.metrics.compute_metrics) -- from the recording when it is complete, else from the
plant's and controller's own result files.

Environment: the DDS configuration of :mod:`orni_sim.ros.network` (the loopback profile unless you chose
otherwise; ``--dds open`` = ``ORNI_DDS=open``: plain ROS defaults for a multi-host run), inherited
by every node and named in one log line; ``ROS_DOMAIN_ID``: kept if set, else a free one in 1..101 is
claimed with the test suite's lock files (orni.launch).

Outputs (``-o DIR``, default ``./runs/<YYYYmmdd-HHMMSS>-<scenario>/``): ``run.mcap`` (recording),
``run.rrd`` (rerun), ``metrics.json``, ``report.md`` + ``run.png``, ``scenario.yaml``,
``params.yaml``, ``state.npz`` / ``status.npz`` (the nodes' result files) and ``logs/<node>.log``.
Progress on stderr; ``--json`` prints the summary on stdout.

Exit status: 0 when the scenario ran to its end (or diverged: that is a result); 3 when the
plant ended the run in failsafe; 1 when a node crashed or the start-up failed (one line naming the
node; whatever was recorded is kept); 2 for bad input; 130 on Ctrl-C.
"""
from __future__ import annotations

from orni.metrics import format_metric

import argparse
import datetime as _dt
import json
import os
import sys
import time
from pathlib import Path

HELP = "run the ROS 2 SIL graph (plant, mrac, pilot, recorder, viewer) on a scenario and print its metrics"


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
                   help="extra node parameter, e.g. plant:command_timeout_s:=1.0 (repeatable)")
    p.add_argument("--startup-timeout-s", type=float, default=60.0, help="wall time for the graph to connect (s)")
    p.add_argument("--rt-priority", type=int, default=0, metavar="N",
                   help="run mrac and pilot (and their DDS threads) under SCHED_FIFO priority N and the plant at N+1 "
                        "(1..98; needs CAP_SYS_NICE; default 0 = normal scheduling). Recorder and viewer stay normal.")


def _log(msg: str) -> None:
    print(f"orni run: {msg}", file=sys.stderr, flush=True)


def _parse_extra(items) -> dict:
    from orni_sim.base.errors import ConfigError
    import yaml

    out: dict = {}
    for it in items:
        node, sep, rest = it.partition(":")
        name, sep2, val = rest.partition(":=")
        if not sep or not sep2 or node not in ("plant", "mrac", "pilot") or not name:
            raise ConfigError(f"-p {it!r}: expected NODE:NAME:=VALUE with NODE one of plant, mrac, pilot")
        out.setdefault(node, {})[name] = yaml.safe_load(val)
    return out


def _series_from_results(state_file: Path, status_file: Path):
    from orni.recording.mcap_reader import STATE_TOPIC, STATUS_TOPIC, Recording, to_series
    from orni_sim.ros.wire import load_series

    meta, st = load_series(state_file)
    rec = Recording(path=state_file)
    rec.topics[STATE_TOPIC] = st
    if status_file.is_file():
        rec.topics[STATUS_TOPIC] = load_series(status_file)[1]
    return to_series(rec), meta


def _series_from_recording(mcap: Path, expect_states: int):
    from orni.recording.mcap_reader import STATE_TOPIC, STATUS_TOPIC, read_recording, to_series

    rec = read_recording(mcap, topics=[STATE_TOPIC, STATUS_TOPIC])
    n_state, n_status = rec.counts.get(STATE_TOPIC, 0), rec.counts.get(STATUS_TOPIC, 0)
    return to_series(rec), (n_state, n_status)


def run(args: argparse.Namespace) -> int:
    import yaml

    from orni_sim.ros.env import ensure_ros_env
    from orni_sim.base.errors import ConfigError, OrniError
    from orni_sim.model.aircraft import load_aircraft

    from orni.launch import Launcher, claim_domain_id, find_executable
    from orni.scenario import load_scenario, make_pilot, resolve_scenario_path

    if args.dds:
        os.environ["ORNI_DDS"] = args.dds
    ensure_ros_env()                             # the DDS configuration, inherited by every node
    if not 0 <= args.rt_priority <= 98:
        raise ConfigError(f"--rt-priority: {args.rt_priority} is not in 0..98 (the plant runs at N+1)")
    src = resolve_scenario_path(args.scenario).resolve()
    sc = load_scenario(src)                      # bad scenario -> one line, exit 2, nothing started
    ac = load_aircraft()                         # bad aircraft config -> the same, before anything is written
    extra = _parse_extra(args.param)
    if "ROS_DOMAIN_ID" not in os.environ or not os.environ["ROS_DOMAIN_ID"].strip():
        os.environ["ROS_DOMAIN_ID"] = str(claim_domain_id())
    stamp = _dt.datetime.now().strftime("%Y%m%d-%H%M%S")
    out = Path(args.output_dir) if args.output_dir else Path.cwd() / "runs" / f"{stamp}-{sc.name}"
    if out.exists() and any(out.iterdir()) and not (out / "params.yaml").exists():
        raise ConfigError(f"-o {out}: exists and is not an orni run directory; choose another")
    out.mkdir(parents=True, exist_ok=True)
    logs = out / "logs"
    logs.mkdir(exist_ok=True)
    for stale in ("run.mcap", "run.rrd", "state.npz", "status.npz", "metrics.json"):
        (out / stale).unlink(missing_ok=True)
    (out / "scenario.yaml").write_text(src.read_text(encoding="utf-8"), encoding="utf-8")

    dt = sc.physics_dt_s if sc.physics_dt_s is not None else ac.sim.physics_dt_s
    ns = sc.substeps if sc.substeps is not None else ac.sim.substeps
    record = not args.no_record and find_executable("orni", "recorder") is not None
    view = not args.no_viewer and find_executable("orni", "viewer") is not None
    if not args.no_record and not record:
        _log("no 'recorder' executable (ament index): not recording; metrics from the nodes' result files")
    if not args.no_viewer and not view:
        _log("no 'viewer' executable (ament index): no .rrd file")
    params = {
        "plant": {"scenario": str(src), "timing": args.timing, "result_file": str(out / "state.npz"),
                  # the mrac answers each State; the pilot follows /clock (lockstep: ahead of the plant)
                  "min_state_subscribers": 1 + int(record) + int(view),     # mrac (+ recorder, viewer)
                  "min_clock_subscribers": 1 + int(record),                 # pilot (+ recorder)
                  "min_recorders": int(record),
                  "startup_timeout_s": float(args.startup_timeout_s)},
        # lockstep: the mrac subscribes to /orni/state and the pilot to /clock only when the recorder
        # (and viewer) are matched on what they publish, and the plant starts only then: nothing is
        # missed from step 0
        "mrac": {"scenario": str(src), "timing": args.timing, "status_file": str(out / "status.npz"),
                 "min_cmd_subscribers": 1 + int(record), "min_status_subscribers": int(record) + int(view)},
        "pilot": {"scenario": str(src), "timing": args.timing, "control_dt_s": float(dt) * int(ns),
                  "min_cmd_subscribers": 1 + int(record)},
    }
    for node, kv in extra.items():
        params[node].update(kv)
    pfile = out / "params.yaml"
    pfile.write_text(yaml.safe_dump({n: {"ros__parameters": v} for n, v in params.items()}, sort_keys=False),
                     encoding="utf-8")
    mcap, rrd = out / "run.mcap", out / "run.rrd"

    L = Launcher(logs)
    _log(f"scenario {sc.name} ({sc.description or src}); timing {args.timing}; ROS_DOMAIN_ID="
         f"{os.environ['ROS_DOMAIN_ID']}; outputs in {out}")
    from orni_sim.ros.network import applied

    _log(f"DDS: {applied().describe()}")
    t0 = time.monotonic()
    status, failure = 0, ""
    rcs: dict = {}
    try:
        if record:
            ready = logs / "recorder.ready"
            ready.unlink(missing_ok=True)
            rp = L.start("recorder", "orni", "recorder", ["-o", mcap, "--scenario", src, "--params", pfile,
                                                          "--ready-file", ready])
            if not L.wait_file(ready, rp, 30.0):
                raise OrniError(f"node 'recorder' did not start ({rp.last_error_line() or 'no output'}; log {rp.log})")
        if view:
            ready = logs / "viewer.ready"
            ready.unlink(missing_ok=True)
            va = ["--save", rrd] + (["--connect", args.viewer_url] if args.viewer_url else ["--no-connect"])
            vp = L.start("viewer", "orni", "viewer", [*va, "--ready-file", ready])
            if not L.wait_file(ready, vp, 30.0):
                raise OrniError(f"node 'viewer' did not start ({vp.last_error_line() or 'no output'}; log {vp.log})")
        ros = ["--ros-args", "--params-file", pfile]
        if args.rt_priority:
            L.env["ORNI_RT_PRIORITY"] = str(args.rt_priority)
        L.start("pilot", "orni_control", "pilot", ros)
        L.start("mrac", "orni_control", "mrac", ros)
        if args.rt_priority:
            # the plant is the clock: one level above the controller and the pilot, so that a plant
            # waking for its deadline preempts them (20-s real-time runs: 51-66 -> 20 late ticks)
            L.env["ORNI_RT_PRIORITY"] = str(min(99, args.rt_priority + 1))
        plant = L.start("plant", "orni_sim", "plant", ros)
        _log(f"started {', '.join(L.procs)}; logs in {logs}")
        last_note = time.monotonic()
        while plant.poll() is None:
            dead = [p for p in L.exited() if p.name != "plant"]
            if dead:
                p = dead[0]
                failure = (f"node '{p.name}' {p.how_it_ended()} before the scenario ended"
                           f" ({p.last_error_line() or 'no output'}; log {p.log})")
                break
            if time.monotonic() - last_note > 10.0:
                last_note = time.monotonic()
                _log(f"running ({last_note - t0:.0f} s)")
            time.sleep(0.05)
        else:
            rc = plant.poll()
            if rc == 3:
                failure = f"node 'plant' ended the run in failsafe ({plant.last_error_line()})"
                status = 3
            elif rc != 0:
                failure = (f"node 'plant' {plant.how_it_ended()} ({plant.last_error_line() or 'no output'}; "
                           f"log {plant.log})")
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
            _wait_quiet([f for f, on in ((mcap, record), (rrd, view)) if on], quiet_s=1.0, max_s=30.0)
        order = [n for n in ("plant", "pilot", "mrac", "viewer", "recorder") if n in L.procs and n not in rcs]
        for n in order:
            rcs.update(L.stop([n], grace_s=8.0 if n in ("recorder", "viewer") else 3.0))
    wall = time.monotonic() - t0
    if failure:
        print(f"orni run: error: {failure}", file=sys.stderr, flush=True)
        status = status or 1

    # -- metrics ---------------------------------------------------------------------------------
    from orni.metrics import compute_metrics

    summary = {"scenario": sc.name, "description": sc.description, "timing": args.timing,
               "rt_priority": args.rt_priority, "dds": applied().describe(),
               "ros_domain_id": int(os.environ["ROS_DOMAIN_ID"]), "output_dir": str(out),
               "wall_time_s": round(wall, 3), "exit_status": status, "error": failure or None,
               "nodes": {n: {"exit_status": rc, "stopped_by": how} for n, (rc, how) in rcs.items()}}
    state_file, status_file = out / "state.npz", out / "status.npz"
    series, source, plant_meta = None, None, {}
    if state_file.is_file() and state_file.stat().st_size > 0:
        try:
            from orni_sim.ros.wire import load_series

            plant_meta, cols = load_series(state_file)
            if len(cols.get("step", ())):
                series, source = _series_from_results(state_file, status_file)[0], "result files (state.npz, status.npz)"
        except Exception as exc:  # noqa: BLE001
            _log(f"cannot read the result files: {type(exc).__name__}: {exc}")
    if record and mcap.is_file():
        try:
            s_rec, (n_st, n_cs) = _series_from_recording(mcap, 0)
            want = int(plant_meta.get("steps", -1)) + 1 if plant_meta else n_st
            summary["recording"] = {"file": str(mcap), "states": n_st, "controller_status": n_cs,
                                    "expected_states": want}
            if n_st == want and n_cs >= want:
                series, source = s_rec, "recording (run.mcap)"
            else:
                _log(f"the recording holds {n_st} states and {n_cs} controller status of {want} published; "
                     f"metrics from the nodes' result files")
        except OrniError as err:
            _log(f"recording unreadable: {err}")
    if view and rrd.is_file():
        summary["rerun_file"] = str(rrd)
    if plant_meta:
        summary["plant"] = plant_meta
    if series is not None and len(series.get("t_s", ())) >= 2:
        m = compute_metrics(series, doublet_window_s=make_pilot(sc.pilot, sc.source).window_s(),
                            diverged=bool(plant_meta.get("diverged", False)),
                            divergence_time_s=plant_meta.get("divergence_time_s"))
        summary["metrics_source"] = source
        summary["metrics"] = m
        if not args.no_report:
            try:
                summary["report"] = str(_write_report(out, sc, series, summary))
            except Exception as exc:  # noqa: BLE001 -- a report is a bonus; the metrics stand
                _log(f"report not written: {type(exc).__name__}: {exc}")
    (out / "metrics.json").write_text(json.dumps(summary, indent=2, default=str), encoding="utf-8")
    if args.json:
        print(json.dumps(summary, indent=2, default=str))
    else:
        m = summary.get("metrics")
        print(f"{sc.name}: {sc.description}", file=sys.stderr)
        if m:
            for k, v in m.items():
                print(f"  {k:45s} {format_metric(v)}", file=sys.stderr)
        if plant_meta:
            pm = plant_meta
            lat = pm.get("latency_ms", {})
            print(f"  SIL: {pm.get('steps')} steps in {pm.get('wall_time_s', 0):.2f} s wall "
                  f"({pm.get('wall_per_step_ms', float('nan')):.3f} ms/step); rejected {pm.get('commands_rejected')}, "
                  f"late {pm.get('commands_late')}, overruns {pm.get('step_overruns')}; "
                  f"state->command latency p50 {format_metric(lat.get('p50'))} ms, p99 {format_metric(lat.get('p99'))} ms", file=sys.stderr)
        print(f"  outputs in {out}/ (metrics.json"
              + (", run.mcap" if (record and mcap.is_file()) else "")
              + (", run.rrd" if (view and rrd.is_file()) else "")
              + (", report.md, run.png" if "report" in summary else "") + ", logs/)", file=sys.stderr)
    return status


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
    from orni.report import plot_run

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
