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
into the run spec (the last layer of its override order), checked by the scenario schema; every
other name is a node parameter, checked against the node's parameter table (name, type, range:
``plant_params`` / ``mrac_params`` / ``pilot_params``).  Either way a bad one is one line and exit 2
before anything starts, with no run directory left.

Environment: the DDS configuration of :mod:`orni_sim.ros.network` (the loopback profile unless you
chose otherwise; ``--dds open`` = ``ORNI_DDS=open``), inherited by every node and named in one log
line; ``ROS_DOMAIN_ID``: kept if set, else a free one in 1..101 (orni.launch).

A shared domain is refused (exit 2, one line) unless ``--allow-shared-domain``: another ``orni run``
on this machine and domain (its run lock, ``orni.launch.claim_run_domain``), or orni nodes already
on the domain (``orni.launch.DomainProbe``: one second of listening).  Every run has its own
``run_id`` (``orni_sim.ros.topics.RUN_ID``): the nodes take only their run's messages and count any
other's ("foreign"), so even a forced shared domain cannot steer a run.

Outputs (``-o DIR``, default ``./runs/<YYYYmmdd-HHMMSS>-<scenario>/``, created exclusively: the next
free ``-2``, ``-3`` ... when two runs start in the same second; a run holds ``DIR/.orni-run.lock``, so
a second run on the same ``-o`` is refused): ``run.mcap``, ``run.rrd``,
``metrics.json``, ``report.md`` + ``run.png``, ``scenario.yaml``, ``spec.yaml``, ``params.yaml``,
``state.npz`` / ``status.npz`` (the nodes' result files) and ``logs/<node>.log``.

Exit status (:data:`EXIT_STATUS`): 0 when the scenario ran to its end (or diverged: that is a
result); 1 when a node crashed or the start-up failed (one line naming the node; whatever was
recorded is kept); 2 for bad input or a shared domain (nothing is started), or when the run ended
but its recording is damaged (one line naming the chunk; the metrics then come from the result
files); 3 when the plant ended the run in failsafe; 4 when a lockstep run was not clean -- a late or rejected tail command, a
failsafe step, a pilot fallback, a rejected or mis-stamped pilot command: its result may differ
from ``orni sim`` (one line says which; the metrics are still written); 128+N when stopped by
signal N (SIGINT 130, SIGTERM 143, SIGHUP 129): the nodes are stopped in order, the recording is
finished and the metrics are written from what was recorded.  A SIGKILLed ``orni run`` takes its
nodes with it (``ORNI_PARENT_PID``: each gets a SIGTERM and finishes its files).
"""
from __future__ import annotations

import argparse
import copy
import datetime as _dt
import fcntl
import json
import os
import shutil
import signal
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from orni_sim.base.configio import Validator
from orni_sim.base.errors import ConfigError, OrniError
from orni_sim.nodes import plant_params
from orni_sim.ros.env import ensure_ros_env
from orni_sim.ros.network import applied
from orni_sim.ros.runner import BUILTIN_PARAMS, BUILTIN_PREFIXES
from orni_sim.ros.topics import new_run_id
from orni_sim.ros.wire import load_series

from orni_control.core.registry import controller_class
from orni_control.nodes import mrac_params, pilot_params

from orni.launch import (DomainProbe, Launcher, claim_domain_id, claim_run_domain, find_executable,
                         foreign_orni_nodes)
from orni.metrics import compute_metrics, format_metric
from orni.recording.mcap_reader import (STATE_TOPIC, STATUS_TOPIC, DamagedRecording, Recording, read_recording,
                                        to_series)
from orni.report import plot_run
from orni.runspec import resolve_run
from orni_control.core.pilot import make_pilot
from orni_sim.scenario import load_scenario, parse_scenario, resolve_scenario_path

#: exit status of ``orni run``, by cause (module docstring)
EXIT_STATUS = {"ok": 0, "node failed": 1, "bad input": 2, "recording damaged": 2, "failsafe": 3,
               "lockstep not clean": 4}
EXIT_NOT_CLEAN = EXIT_STATUS["lockstep not clean"]
#: -p names that belong to the run spec (the rest are node parameters)
SPEC_PARAMS = {"plant": ("physics_dt_s", "substeps", "duration_s", "cm_alpha_scale", "tail_effectiveness"),
               "mrac": ("mode", "adaptation"), "pilot": ("amplitude_radps", "start_s", "half_duration_s")}
#: -p run values -> the scenario key they set (the scenario schema checks them, as in a scenario file)
_SCENARIO_KEY = {("plant", "physics_dt_s"): "rates.physics_dt_s", ("plant", "substeps"): "rates.substeps",
                 ("plant", "duration_s"): "duration_s", ("mrac", "mode"): "controller.mode",
                 ("mrac", "adaptation"): "controller.adaptation",
                 **{("pilot", k): f"pilot.{k}" for k in SPEC_PARAMS["pilot"]}}
#: the nodes' parameter tables (name, default, description) and their checks
NODE_PARAMS = {"plant": plant_params, "mrac": mrac_params, "pilot": pilot_params}
#: node parameters orni run sets itself (a -p of one is refused: use the option named)
RUN_OWNED = {"run_spec": "from the scenario and the -p run values", "timing": "use --timing",
             "result_file": "in the run directory, -o", "status_file": "in the run directory, -o",
             "run_id": "a new one for every run"}
#: the counters that make a lockstep run not clean: (where, key, what), where = plant | controller
LOCKSTEP_FAULTS = (("plant", "commands_late", "late tail commands"),
                   ("plant", "commands_rejected", "rejected tail commands"),
                   ("plant", "failsafe_steps", "failsafe steps"),
                   ("controller", "pilot_fallbacks", "pilot fallbacks"),
                   ("controller", "pilot_rejected", "rejected pilot commands"),
                   ("controller", "pilot_time_mismatches", "mis-stamped pilot commands"))


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("scenario", nargs="?", default="default",
                   help="scenario name (config/scenarios/<name>.yaml) or YAML path (default: the embedded 'default')")
    p.add_argument("-o", "--output-dir", default=None,
                   help="run directory (default ./runs/<YYYYmmdd-HHMMSS>-<scenario>/, or the next free -2, -3 ...)")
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
                        "interface); the same as ORNI_DDS=loopback|open (docs/networking.md)")
    p.add_argument("-p", "--param", action="append", default=[], metavar="NODE:NAME:=VALUE",
                   help="a run value or node parameter, e.g. mrac:pi.kp_per_s:=8.0, plant:command_timeout_s:=1.0")
    p.add_argument("--startup-timeout-s", type=float, default=60.0,
                   help="wall time for the graph to connect, and for the first answer of a lockstep run (s)")
    p.add_argument("--allow-shared-domain", action="store_true",
                   help="run even if another orni run or orni nodes are on this ROS_DOMAIN_ID (refused by default, "
                        "exit 2); the nodes still ignore, and count, the other run's messages (run_id)")
    p.add_argument("--rt-priority", type=int, default=0, metavar="N",
                   help="run mrac and pilot (and their DDS threads) under SCHED_FIFO priority N and the plant at N+1 "
                        "(1..98; needs CAP_SYS_NICE; default 0 = normal scheduling). Recorder and viewer stay normal.")


def _log(msg: str) -> None:
    print(f"orni run: {msg}", file=sys.stderr, flush=True)


class Stopped(KeyboardInterrupt):
    """SIGINT, SIGTERM or SIGHUP reached ``orni run``: stop the graph as after a Ctrl-C."""

    def __init__(self, signum: int):
        super().__init__(signum)
        self.signum = int(signum)

    @property
    def name(self) -> str:
        return signal.Signals(self.signum).name


#: the signals orni run stops on, each like Ctrl-C; exit status 128 + N
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
_SIGNALS_SEEN: list = []


def _raise_stop(signum, frame):  # noqa: ARG001
    _SIGNALS_SEEN.append(signum)
    raise Stopped(signum)


def _note_signal(signum, frame):  # noqa: ARG001
    _SIGNALS_SEEN.append(signum)


def _signals(raise_: bool) -> None:
    """The first stop signal raises :class:`Stopped`; once the stop has begun, later ones are only noted."""
    for sig in STOP_SIGNALS:
        signal.signal(sig, _raise_stop if raise_ else _note_signal)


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
    run_id: int = 0
    files: dict = field(default_factory=dict)
    locks: list = field(default_factory=list)     # the run's domain and directory locks: held while it lives


def _parse_p(items) -> dict:
    out: dict = {}
    for it in items:
        node, sep, rest = it.partition(":")
        name, sep2, val = rest.partition(":=")
        if not sep or not sep2 or node not in NODE_PARAMS or not name:
            raise ConfigError(f"-p {it!r}: expected NODE:NAME:=VALUE with NODE one of plant, mrac, pilot")
        try:
            v = yaml.safe_load(val)
        except yaml.YAMLError:
            raise ConfigError(f"-p {it!r}: the value is not a YAML scalar") from None
        if isinstance(v, str):      # as ROS reads `-p name:=value`: "-1e9", "1e-3" are numbers, not strings
            for conv in (int, float):
                try:
                    v = conv(v.strip())
                    break
                except ValueError:
                    continue
        if v is None:
            raise ConfigError(f"-p {it!r}: no value")
        out.setdefault(node, {})[name] = v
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


def _set_key(d: dict, dotted: str, value) -> None:
    """``d["a"]["b"] = value`` for ``dotted`` "a.b" (the sections made as needed)."""
    *path, last = dotted.split(".")
    for k in path:
        d = d.setdefault(k, {})
    d[last] = value


def _resolve(sc, run_p: dict):
    """The run spec of scenario ``sc`` with the -p run values as its last layer: they go into the
    scenario's own mapping and through its loader (the schema's names, types and ranges), the
    controller-config keys into the controller overrides (the controller schema)."""
    plant, mrac = run_p.get("plant", {}), run_p.get("mrac", {})
    names = ", ".join(f"{n}:{k}" for n, kv in run_p.items() for k in kv)
    if "mode" in mrac:
        try:
            controller_class(str(mrac["mode"]), where="mode")      # one line naming it if it is none
        except ConfigError as exc:
            raise ConfigError(f"-p mrac:mode: {exc}") from None
    raw = copy.deepcopy(sc.raw) if isinstance(sc.raw, dict) else {}
    if "mode" in mrac and mrac["mode"] != sc.mode and isinstance(raw.get("controller"), dict):
        # another controller: its own config file; the scenario's ABC switch and overrides were its own's
        for k in ("config", "adaptation", "overrides"):
            raw["controller"].pop(k, None)
    for (n, k), key in _SCENARIO_KEY.items():
        if k in run_p.get(n, {}):
            _set_key(raw, key, run_p[n][k])
    f0 = {k: plant[k] for k in ("cm_alpha_scale", "tail_effectiveness") if k in plant}
    if f0:      # from t = 0, after the scenario's own t = 0 failures (the loader sorts stably by t_s)
        raw["failures"] = list(raw.get("failures") or []) + [{"t_s": 0.0, **f0}]
    over: dict = {}
    for k, v in mrac.items():
        if "." in k:
            sec, key = k.split(".", 1)
            over.setdefault(sec, {})[key] = v
    if "mode" in mrac:
        over["mode"] = mrac["mode"]
    try:
        sc = parse_scenario(raw, source=sc.source, name=sc.name) if run_p else sc
        return resolve_run(sc, controller_overrides=over)
    except ConfigError as exc:
        if not run_p:                  # the scenario's own error (no -p is involved): as the loader said it
            raise
        msg = str(exc)
        msg = msg[len(sc.source) + 2:] if msg.startswith(f"{sc.source}: ") else msg
        named = [f"{n}:{k}" for (n, k), key in _SCENARIO_KEY.items() if k in run_p.get(n, {}) and f"'{key}'" in msg]
        raise ConfigError(f"-p {', '.join(named) or names}: {msg}") from None
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"-p {names}: {exc}" if run_p else f"{sc.source}: {exc}") from None


def check_node_params(params: dict, given: dict, spec) -> None:
    """Every node's parameters (``params``: what the params file will hold; ``given``: the -p ones)
    through the node's own table and checks -- as the node will run them, against the run spec --
    before anything starts; ConfigError naming the node and the parameter."""
    for node, kv in given.items():
        names = [s[0] for s in NODE_PARAMS[node].PARAMETERS]
        for k in kv:
            if k in RUN_OWNED:
                raise ConfigError(f"-p {node}:{k}: set by orni run ({RUN_OWNED[k]})")
            if k not in names and k not in BUILTIN_PARAMS and not k.startswith(BUILTIN_PREFIXES):
                raise ConfigError(f"-p {node}:{k}: unknown parameter of node '{node}' (known: {', '.join(names)})")
    with tempfile.TemporaryDirectory(prefix="orni-run-check-") as tmp:
        rs = str(spec.save(Path(tmp) / "spec.yaml"))
        for node, mod in NODE_PARAMS.items():
            vals = {name: default for name, default, _ in mod.PARAMETERS}
            vals.update({k: v for k, v in params[node].items() if k in vals}, run_spec=rs)
            try:
                p = mod.resolve(Validator(vals, source="parameters"))
                if node == "plant":
                    plant_params.plant_run(p)
                elif node == "mrac":
                    mrac_params.controller_spec(p)
            except ConfigError as exc:
                bad = ", ".join(f"{node}:{k}" for k in given.get(node, {})) or node
                why = str(exc).replace(f"comes from run_spec ({rs})", "comes from the scenario under orni run")
                raise ConfigError(f"-p {bad}: node '{node}' {why}") from None


def _domain(args) -> tuple:
    """This run's ROS_DOMAIN_ID (kept if set, else a free one), its run lock, and what is already on
    it (module docstring): (the id, the lock file or None), ConfigError unless --allow-shared-domain."""
    if not os.environ.get("ROS_DOMAIN_ID", "").strip():
        os.environ["ROS_DOMAIN_ID"] = str(claim_domain_id())
    dom = int(os.environ["ROS_DOMAIN_ID"])
    hint = ("set another ROS_DOMAIN_ID (or none: orni run then picks a free one), or pass --allow-shared-domain")
    lock, holder = claim_run_domain(dom)
    if holder is not None and not args.allow_shared_domain:
        raise ConfigError(f"ROS_DOMAIN_ID={dom}: another orni run (pid {holder or '?'}) uses this domain on this "
                          f"machine; {hint}")
    names = DomainProbe().finish()
    orni = foreign_orni_nodes(names)
    if orni and not args.allow_shared_domain:
        raise ConfigError(f"ROS_DOMAIN_ID={dom}: orni nodes already on this domain: {', '.join(orni)}; {hint}")
    if names:
        _log(f"ROS_DOMAIN_ID={dom} already has {len(names)} node(s): {', '.join(names)}"
             + ("; going ahead (--allow-shared-domain): their run's messages are counted and ignored" if orni else ""))
    return dom, lock


def _run_dir(args, sc_name: str) -> tuple:
    """The run directory, created exclusively (the next free name when two runs start in the same
    second), and its lock (``.orni-run.lock``, held while the returned file is open)."""
    if args.output_dir:
        out = Path(args.output_dir)
        if out.exists() and any(out.iterdir()) and not (out / "params.yaml").exists():
            raise ConfigError(f"-o {out}: exists and is not an orni run directory; choose another")
        out.mkdir(parents=True, exist_ok=True)
    else:
        base = Path.cwd() / "runs"
        base.mkdir(parents=True, exist_ok=True)
        stamp = _dt.datetime.now().strftime("%Y%m%d-%H%M%S")
        for i in range(1, 10000):
            out = base / (f"{stamp}-{sc_name}" + (f"-{i}" if i > 1 else ""))
            try:
                out.mkdir()
                break
            except FileExistsError:
                continue
    fh = open(out / ".orni-run.lock", "a+")
    try:
        fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        fh.seek(0)
        pid = fh.read().strip() or "?"
        fh.close()
        raise ConfigError(f"-o {out}: another orni run (pid {pid}) is writing this directory; choose another") from None
    fh.seek(0)
    fh.truncate()
    fh.write(f"{os.getpid()}\n")
    fh.flush()
    return out, fh


def prepare(args) -> Plan:
    """Resolve and check everything, look at the domain, then create the run directory and write its
    inputs; ConfigError (nothing started, no directory) on any bad input."""
    if args.dds:
        os.environ["ORNI_DDS"] = args.dds
    ensure_ros_env()                             # the DDS configuration, inherited by every node
    if not 0 <= args.rt_priority <= 98:
        raise ConfigError(f"--rt-priority: {args.rt_priority} is not in 0..98 (the plant runs at N+1)")
    if not args.startup_timeout_s > 0:
        raise ConfigError(f"--startup-timeout-s: {args.startup_timeout_s} must be > 0")
    src = resolve_scenario_path(args.scenario).resolve()
    sc = load_scenario(src)                      # bad scenario -> one line, exit 2, nothing started
    run_p, node_p = _split_p(_parse_p(args.param))
    spec = _resolve(sc, run_p)
    record = not args.no_record and find_executable("orni", "recorder") is not None
    view = not args.no_viewer and find_executable("orni", "viewer") is not None
    run_id = new_run_id()
    params = {
        "plant": {"timing": args.timing, "run_id": run_id,
                  "min_state_subscribers": 2 + int(record) + int(view),   # mrac, pilot (+ recorder, viewer)
                  "min_clock_subscribers": 0,        # no orni node subscribes /clock (the recorder writes its own)
                  "min_recorders": int(record), "startup_timeout_s": float(args.startup_timeout_s)},
        # lockstep: the mrac and the pilot subscribe to /orni/state only when the recorder (and viewer)
        # are matched on what they publish, and the plant starts only then
        "mrac": {"timing": args.timing, "run_id": run_id,
                 "min_cmd_subscribers": 1 + int(record), "min_status_subscribers": int(record) + int(view)},
        "pilot": {"timing": args.timing, "run_id": run_id, "min_cmd_subscribers": 1 + int(record)},
    }
    for n, kv in node_p.items():
        params[n].update(kv)
    check_node_params(params, node_p, spec)
    _dom, dom_lock = _domain(args)
    out, dir_lock = _run_dir(args, sc.name)
    (out / "logs").mkdir(exist_ok=True)
    for stale in ("run.mcap", "run.rrd", "state.npz", "status.npz", "metrics.json"):
        (out / stale).unlink(missing_ok=True)
    (out / "scenario.yaml").write_text(src.read_text(encoding="utf-8"), encoding="utf-8")
    spec_file = spec.save(out / "spec.yaml")
    if not args.no_record and not record:
        _log("no 'recorder' executable (ament index): not recording; metrics from the nodes' result files")
    if not args.no_viewer and not view:
        _log("no 'viewer' executable (ament index): no .rrd file")
    params["plant"].update(run_spec=str(spec_file), result_file=str(out / "state.npz"))
    params["mrac"].update(run_spec=str(spec_file), status_file=str(out / "status.npz"))
    params["pilot"].update(run_spec=str(spec_file))
    pfile = out / "params.yaml"
    pfile.write_text(yaml.safe_dump({n: {"ros__parameters": v} for n, v in params.items()}, sort_keys=False),
                     encoding="utf-8")
    window = make_pilot(spec.pilot.pilot, "run spec").window_s()
    return Plan(sc, src, out, record, view, pfile, spec_file, window, run_id,
                {"mcap": out / "run.mcap", "rrd": out / "run.rrd", "state": out / "state.npz",
                 "status": out / "status.npz"}, [lk for lk in (dom_lock, dir_lock) if lk is not None])


def launch(plan: Plan, args) -> tuple:
    """Start the graph, wait for the plant, stop everything; (status, failure, node results, wall s)."""
    L = Launcher(plan.out / "logs")
    _log(f"scenario {plan.scenario.name} ({plan.scenario.description or plan.source}); timing {args.timing}; "
         f"ROS_DOMAIN_ID={os.environ['ROS_DOMAIN_ID']}; run_id {plan.run_id}; outputs in {plan.out}")
    _log(f"DDS: {applied().describe()}")
    t0 = time.monotonic()
    status, failure, rcs = 0, "", {}
    mcap, rrd = plan.files["mcap"], plan.files["rrd"]
    stopped = None
    try:
        starting = []                # the recorder and the viewer start side by side, then both are waited for
        if plan.record:
            starting.append(_start_ready(L, plan, "recorder", ["-o", mcap, "--scenario", plan.source, "--params",
                                                               plan.params_file, "--run-id", plan.run_id]))
        if plan.view:
            va = ["--save", rrd, "--run-id", plan.run_id] + (["--connect", args.viewer_url] if args.viewer_url
                                                              else ["--no-connect"])
            starting.append(_start_ready(L, plan, "viewer", va))
        for proc, ready in starting:
            if not L.wait_file(ready, proc, 30.0):
                raise OrniError(f"node '{proc.name}' did not start ({proc.last_error_line() or 'no output'}; "
                                f"log {proc.log})")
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
        _log(watch_line(os.environ["ROS_DOMAIN_ID"]))
        status, failure = _watch(L, plant, t0)
    except Stopped as sig:
        stopped = sig
        failure, status = f"stopped by {sig.name}", 128 + sig.signum
    except OrniError as err:
        failure = str(err)
    finally:
        _signals(raise_=False)      # from here a second signal must not cut the stop short
        # the recorder / viewer may be seconds behind a fast lockstep run: stop the control nodes
        # first, then wait until the output files stop growing (the queues are drained), then stop them
        for n in ("plant", "pilot", "mrac"):
            if n in L.procs:
                rcs.update(L.stop([n], grace_s=3.0))
        if stopped is None:
            _wait_quiet([f for f, on in ((mcap, plan.record), (rrd, plan.view)) if on], quiet_s=1.0, max_s=30.0)
        for n in [n for n in ("plant", "pilot", "mrac", "viewer", "recorder") if n in L.procs and n not in rcs]:
            rcs.update(L.stop([n], grace_s=8.0 if n in ("recorder", "viewer") else 3.0))
    return status, failure, rcs, time.monotonic() - t0


def watch_line(domain_id) -> str:
    """The line a user types, in another terminal, to watch this run's State stream: ``ros2`` when one is
    on PATH (a full ROS 2 install, or the activated venv's shim), else the venv's shim by its path."""
    ros2 = "ros2" if shutil.which("ros2") else str(Path(sys.prefix) / "bin" / "ros2")
    return f"watch: ROS_DOMAIN_ID={domain_id} {ros2} topic echo {STATE_TOPIC}"


def _start_ready(L, plan, name, args) -> tuple:
    """Start node ``name`` of package orni with a ready file; (its Proc, the ready file)."""
    ready = plan.out / "logs" / f"{name}.ready"
    ready.unlink(missing_ok=True)
    return L.start(name, "orni", name, [*args, "--ready-file", ready]), ready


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
    summary["run_id"] = plan.run_id
    series, source, plant_meta = metrics_series(plan, summary)
    if status == 0 and summary.get("recording", {}).get("damaged"):
        summary["exit_status"] = 2          # the run ended, but its recording is damaged
    if plan.view and plan.files["rrd"].is_file():
        summary["rerun_file"] = str(plan.files["rrd"])
    if plant_meta:
        summary["plant"] = plant_meta
    ctrl_meta = _result_meta(plan.files["status"])
    if ctrl_meta:
        summary["controller"] = ctrl_meta
    _check_lockstep(summary, args, plant_meta, ctrl_meta)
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


def _result_meta(path: Path) -> dict:
    try:
        return load_series(path)[0] if path.is_file() and path.stat().st_size > 0 else {}
    except Exception:  # noqa: BLE001 -- a missing or cut result file: no counters (a node failed; said already)
        return {}


def _check_lockstep(summary: dict, args, plant_meta: dict, ctrl_meta: dict) -> None:
    """A lockstep run with a fallback, a late or a rejected message is not the batch run: one line,
    exit 4 (``lockstep_faults`` in the summary); messages of another run are counted apart (a warning)."""
    metas = {"plant": plant_meta, "controller": ctrl_meta}
    faults = {what: int(metas[where].get(key) or 0) for where, key, what in LOCKSTEP_FAULTS}
    faults = {k: v for k, v in faults.items() if v}
    foreign = {"plant": int(plant_meta.get("commands_foreign") or 0),
               "mrac": int(ctrl_meta.get("foreign_states") or 0) + int(ctrl_meta.get("foreign_pilot_commands") or 0)}
    summary["foreign_messages"] = foreign
    if sum(foreign.values()):
        _log(f"warning: messages of another run on ROS_DOMAIN_ID={summary['ros_domain_id']} were ignored "
             f"(plant {foreign['plant']}, mrac {foreign['mrac']}): this run's are told apart by run_id")
    if args.timing != "lockstep" or not faults:
        return
    summary["lockstep_faults"] = faults
    if summary["exit_status"] == 0:
        msg = (f"lockstep run not clean ({', '.join(f'{k} {v}' for k, v in faults.items())}): its result may "
               f"differ from `orni sim`; metrics in {summary['output_dir']}/metrics.json")
        print(f"orni run: error: {msg}", file=sys.stderr, flush=True)
        summary["exit_status"], summary["error"] = EXIT_NOT_CLEAN, msg


def run(args: argparse.Namespace) -> int:
    _signals(raise_=True)
    try:
        plan = prepare(args)
    except Stopped as sig:
        print(f"orni run: stopped by {sig.name} before anything started", file=sys.stderr, flush=True)
        return 128 + sig.signum
    status, failure, rcs, wall = launch(plan, args)
    if failure:
        print(f"orni run: error: {failure}", file=sys.stderr, flush=True)
        status = status or 1
    summary = summarize(plan, args, status, failure, rcs, wall)
    if args.json:
        print(json.dumps(summary, indent=2, default=str))
    else:
        _print_summary(plan, summary)
    return int(summary["exit_status"])


def _print_summary(plan: Plan, summary: dict) -> None:
    """The results on stdout (``orni run ... > file`` keeps them); progress and errors went to stderr."""
    sc = plan.scenario
    print(f"{sc.name}: {sc.description}")
    for k, v in (summary.get("metrics") or {}).items():
        print(f"  {k:45s} {format_metric(v)}")
    pm = summary.get("plant")
    if pm:
        lat = pm.get("latency_ms", {})
        print(f"  SIL: {pm.get('steps')} steps in {pm.get('wall_time_s', 0):.2f} s wall "
              f"({pm.get('wall_per_step_ms', float('nan')):.3f} ms/step); rejected {pm.get('commands_rejected')}, "
              f"late {pm.get('commands_late')}, overruns {pm.get('step_overruns')}; state->command latency p50 "
              f"{format_metric(lat.get('p50'))} ms, p99 {format_metric(lat.get('p99'))} ms")
    f = plan.files
    print(f"  outputs in {plan.out}/ (metrics.json, spec.yaml"
          + (", run.mcap" if (plan.record and f["mcap"].is_file()) else "")
          + (", run.rrd" if (plan.view and f["rrd"].is_file()) else "")
          + (", report.md, run.png" if "report" in summary else "") + ", logs/)")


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
