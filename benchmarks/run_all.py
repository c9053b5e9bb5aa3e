#!/usr/bin/env python3
"""Every benchmark of the project, in ONE run, as ONE table (``make bench``).

    python benchmarks/run_all.py [--quick] [--json] [--markdown [FILE]] [--only NAME ...] [--from-json FILE]
    python benchmarks/run_all.py --from-json run.json --markdown docs/benchmarks.md   # re-render a saved run

Runs, one after the other (never in parallel: the machine has 2 cores and every figure is a
timing), each existing benchmark script with ``--json`` in a subprocess, and aggregates:

==========  ==========================  ===================================================
script      row(s)                      ratio
==========  ==========================  ===================================================
bench_model wing evaluation             plain Appendix A transcription / project (numba) time
            open-loop model             sim time / wall time of an open-loop run (RTF)
bench_campaign  campaign                total simulated time / campaign wall time
bench_lanes closed-loop lane step       lane step / open-loop model step (same trajectory)
            lane throughput             scenario-s per wall-s against lanes per call, 1 and 2 processes
bench_sil   lockstep SIL                per-step wall time / bare rclpy ping-pong round trip,
                                        the floor measured in the SAME run (both executors)
            real time                   jitter p99 / control period; overruns / steps;
                                        state-to-command latency p99 / control period --
                                        normal scheduling and (when bench_sil runs it) SCHED_FIFO
bench_record recorder                   messages recorded / published; msg/s per core of CPU
            replay                      replay speed (x real time) unthrottled
bench_viewer viewer slowdown            lockstep ms/step with recorder + viewer / recorder only
bench_sweep sweep throughput            scenario-s per wall-s against lanes per call (run_lanes),
                                        against jobs, local processes against Dask LocalCluster
==========  ==========================  ===================================================

``--quick``: shorter runs (open loop 10 s, ping-pong 1000, real time 10 s, recorder 3 s, no
campaign PNGs, lockstep without the recorder+viewer run, sweeps of 10-s runs on a 3x3 grid) -- for a
smoke test, not for docs/benchmarks.md.
``--markdown``: the table in Markdown, headed by the date, the machine (core count, CPU model from
/proc/cpuinfo, Python), the commit and the load average at start and end, on stdout; ``--markdown FILE``
writes it into FILE's generated block ``benchmarks.latest`` instead (docs/benchmarks.md; the rest of the page,
the dated history, is kept; tools/gen_docs.py's markers).  ``--json``: everything (the raw JSON of each
script too) on stdout.

Environment: orni's DDS configuration (orni_sim.ros.network: loopback unless set); one ROS_DOMAIN_ID claimed for the
whole run (orni.launch.claim_domain_id, the test suite's lock files) and passed to every script;
HOME/XDG dirs in a temp dir (rerun and ROS write there).  Exit status: 0 when every script ran,
1 when one failed (its row says FAILED with the script's last error lines; the others still run).
"""
from __future__ import annotations

import argparse
import datetime as _dt
import json
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
for _p in (ROOT, ROOT / "orni_sim", ROOT / "orni_control"):
    if str(_p) not in sys.path:
        sys.path.insert(0, str(_p))

#: script -> (args for a full run, args for --quick)
SCRIPTS = {
    "model": ("bench_model.py", ["--seconds", "30", "--no-startup"], ["--seconds", "10", "--no-startup"]),
    "campaign": ("bench_campaign.py", ["--no-png"], ["--no-png"]),
    "lanes": ("bench_lanes.py", [], ["--quick", "--lanes-per-call", "1,64", "--no-profile"]),
    "sil": ("bench_sil.py", ["--pingpong-n", "3000", "--rt-duration-s", "60"],
            ["--pingpong-n", "1000", "--rt-duration-s", "10", "--skip-record"]),
    "record": ("bench_record.py", ["--seconds", "10"], ["--seconds", "3"]),
    "viewer": ("bench_viewer.py", ["--pairs", "8", "--duration-s", "15"], ["--pairs", "1", "--duration-s", "5"]),
    "sweep": ("bench_sweep.py", [], ["--quick"]),
}


def machine() -> dict:
    cpu = ""
    try:
        for ln in Path("/proc/cpuinfo").read_text().splitlines():
            if ln.lower().startswith("model name"):
                cpu = ln.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {"nproc": os.cpu_count(), "cpu_model": cpu or platform.processor() or "unknown",
            "python": platform.python_version(), "kernel": platform.release()}


def bench_env(tmp: Path) -> dict:
    from orni.launch import claim_domain_id
    from orni_sim.ros.env import ensure_ros_env

    env = dict(os.environ)
    ensure_ros_env(env)                         # the DDS configuration (orni_sim.ros.network) + AMENT_PREFIX_PATH
    if not env.get("ROS_DOMAIN_ID", "").strip():
        env["ROS_DOMAIN_ID"] = str(claim_domain_id())   # held (flock) until this process exits
    home = tmp / "home"
    for sub in (".config", ".cache", ".local/share", ".local/state"):
        (home / sub).mkdir(parents=True, exist_ok=True)
    env.update(HOME=str(home), XDG_CONFIG_HOME=str(home / ".config"), XDG_CACHE_HOME=str(home / ".cache"),
               XDG_DATA_HOME=str(home / ".local/share"), XDG_STATE_HOME=str(home / ".local/state"),
               ROS_LOG_DIR=str(home / ".ros" / "log"), PYTHONUNBUFFERED="1")
    paths = [str(ROOT), str(ROOT / "orni_sim"), str(ROOT / "orni_control")]
    old = [p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p and p not in paths]
    env["PYTHONPATH"] = os.pathsep.join(paths + old)
    # the venv's bin first: bench scripts start `orni` and the node executables from there
    env["PATH"] = os.pathsep.join([str(Path(sys.executable).parent), env.get("PATH", "")])
    return env


def run_script(name: str, quick: bool, env: dict, log) -> dict:
    script, full, short = SCRIPTS[name]
    args = [sys.executable, str(HERE / script), *(short if quick else full), "--json"]
    log(f"run_all: {script} {' '.join(args[2:])} ...")
    t0 = time.perf_counter()
    r = subprocess.run(args, capture_output=True, text=True, env=env, cwd=str(ROOT), timeout=1800)
    wall = time.perf_counter() - t0
    out = {"script": script, "args": args[2:], "wall_s": wall, "exit_status": r.returncode}
    if r.returncode != 0:
        tail = [ln for ln in r.stderr.splitlines() if ln.strip()][-3:]
        out["error"] = " | ".join(tail) or f"exit status {r.returncode}"
        return out
    try:
        i = r.stdout.index("{")
        out["result"] = json.loads(r.stdout[i:])
    except (ValueError, json.JSONDecodeError) as exc:
        out["error"] = f"no JSON on stdout ({exc})"
    log(f"run_all: {script} done in {wall:.1f} s")
    return out


# ------------------------------------------------------------------------------------------
# rows: (benchmark, measured, reference, ratio, target)
def _f(x, fmt="{:.3g}"):
    return "n/a" if x is None else fmt.format(x)


def rows_model(j: dict) -> list:
    plain, numba, npy = j.get("wing_eval_plain_us"), j.get("wing_eval_numba_us"), j.get("wing_eval_numpy_us")
    rows = [("Wing evaluation (Appendix A, 12 sections)",
             f"project (numba) {_f(numba, '{:.2f}')} us/eval; numpy {_f(npy, '{:.1f}')} us",
             f"plain transcription {_f(plain, '{:.1f}')} us/eval",
             f"{plain / numba:.1f}x faster" if plain and numba else "n/a", "-")]
    rtf = j.get("real_time_factor_numba")
    rows.append((f"Open-loop model, {j.get('open_loop_sim_s', 0):g} s at {1e3 * j.get('control_dt_s', 0):g} ms",
                 f"wall {_f(j.get('open_loop_wall_numba_s'), '{:.3f}')} s ({_f(j.get('control_step_numba_us'), '{:.1f}')} us/step)",
                 f"sim {j.get('open_loop_sim_s', 0):g} s",
                 f"RTF {rtf:.0f}x" if rtf else "n/a", f">= {j.get('target_real_time_factor', 50):g}x"))
    return rows


def rows_campaign(j: dict) -> list:
    wall = j.get("campaign_wall_time_s")
    sim = sum(r.get("sim_time_s", 0.0) for r in j.get("per_run", {}).values())
    return [(f"Thesis campaign ({j.get('runs')} runs, {j.get('jobs')} jobs)",
             f"wall {_f(wall, '{:.1f}')} s", f"sim {sim:.0f} s in total",
             f"RTF {sim / wall:.0f}x" if wall else "n/a", f"<= {j.get('target_s', 30):g} s wall")]


def rows_lanes(j: dict) -> list:
    sc = j["step"]
    rows = [(f"Closed-loop lane step, 30 s {sc['scenario']} (load {sc['load_start']:.2f})",
             f"{sc['closed_loop_lane_us_per_step']:.2f} us/step",
             f"open-loop step_eval_cached {sc['open_loop_step_eval_us_per_step']:.2f} us, Plant.step "
             f"{sc['open_loop_plant_step_us_per_step']:.2f} us (same trajectory)",
             f"{sc['ratio_closed_to_open_step_eval']:.2f}x / {sc['ratio_closed_to_open_plant_step']:.2f}x",
             f"<= {sc['target_ratio']:g}x")]
    for r in j.get("throughput", []):
        rows.append((f"Lane throughput, {r['jobs']} process(es), {r['lanes_per_call']} lanes/call "
                     f"(load {r['load_start']:.2f})",
                     f"{r['scenario_s_per_wall_s']:.0f} scenario-s per wall-s",
                     f"{r['lanes']} lanes, {r['scenario_s_flown']:.0f} s flown in {r['wall_s']:.1f} s",
                     "-", f">= {j.get('target_scenario_s_per_wall_s', 1000):g} (2 processes)"))
    return rows


def rows_sil(j: dict) -> list:
    rows = []
    fs, fe = j.get("floor_roundtrip", {}), j.get("floor_roundtrip_events", {})
    for key, label in (("lockstep_bare", "nodes only"), ("lockstep_record_view", "+ recorder + viewer")):
        r = j.get(key)
        if not r:
            continue
        per = r.get("wall_per_step_ms")
        rows.append((f"Lockstep SIL, 30 s default ({label})",
                     f"{_f(per, '{:.3f}')} ms/step ({_f(r.get('real_time_factor'), '{:.2f}')}x real time)",
                     f"rclpy round trip mean {_f(fs.get('mean_ms'), '{:.3f}')} ms (SingleThreaded), "
                     f"{_f(fe.get('mean_ms'), '{:.3f}')} ms (Events)",
                     f"{_f(r.get('ratio_to_floor_mean'), '{:.2f}')}x SingleThreaded / {_f(r.get('ratio_to_events_floor_mean'), '{:.2f}')}x Events floor",
                     "<= 1.5x floor"))
    reps = j.get("lockstep_repeats") or []
    if reps:
        rows.append((f"Lockstep SIL, nodes only: {len(reps)} interleaved repeats (floor, run, floor, run, ...)",
                     "per step " + ", ".join(f"{r['wall_per_step_ms']:.3f}" for r in reps) + " ms",
                     "floor (SingleThreaded) " + ", ".join(f"{r['floor_single_mean_ms']:.3f}" for r in reps) + " ms",
                     f"median {j['lockstep_ratio_to_floor_median']:.2f}x SingleThreaded / "
                     f"{j['lockstep_ratio_to_events_floor_median']:.2f}x Events floor", "<= 1.5x floor"))
    for key, sched in (("timer_floor", "normal scheduling"), ("timer_floor_sched_fifo", "SCHED_FIFO")):
        tf = j.get(key)
        if not tf:
            continue
        if tf.get("rt_priority"):
            sched = f"SCHED_FIFO {tf['rt_priority']}"
        jit = tf.get("period_jitter_ms") or {}
        rows.append((f"Real-time floor: the plant's timing loop alone (no ROS), {sched}",
                     f"jitter p99 {_f(jit.get('p99'), '{:.3f}')} ms (max {_f(jit.get('max'), '{:.2f}')}); "
                     f"{tf.get('step_overruns')} overruns",
                     f"{tf.get('ticks')} ticks of 5 ms", f"{(tf.get('step_overruns') or 0) / max(tf.get('ticks') or 1, 1):.2%} overrun",
                     "what the machine allows"))
    for key, sched in (("realtime", "normal scheduling"), ("realtime_sched_fifo", "SCHED_FIFO")):
        rt = j.get(key)
        if not rt:
            continue
        if rt.get("rt_priority"):
            sched = f"SCHED_FIFO {rt['rt_priority']}"
        steps = rt.get("steps") or 0
        dt_ms = 5.0   # the control period of the default scenario (200 Hz) that bench_sil runs
        jit, lat = rt.get("period_jitter_ms") or {}, rt.get("state_to_command_latency_ms") or {}
        rows.append((f"Real time, {rt.get('duration_s', 0):.0f} s + recorder + viewer, {sched}: jitter",
                     f"p99 {_f(jit.get('p99'), '{:.3f}')} ms (p50 {_f(jit.get('p50'), '{:.3f}')}, max {_f(jit.get('max'), '{:.2f}')})",
                     f"period {dt_ms:g} ms", f"{jit['p99'] / dt_ms:.1%} of period" if jit.get("p99") is not None else "n/a",
                     "p99 <= 1 ms"))
        rows.append((f"Real time, {sched}: overruns / late commands",
                     f"{rt.get('step_overruns')} overruns, {rt.get('commands_late')} late",
                     f"{steps} steps", f"{(rt.get('step_overruns') or 0) / max(steps, 1):.2%} overrun", "0 overruns"))
        rows.append((f"Real time, {sched}: state-to-command latency",
                     f"p99 {_f(lat.get('p99'), '{:.3f}')} ms (p50 {_f(lat.get('p50'), '{:.3f}')})",
                     f"period {dt_ms:g} ms", f"{lat['p99'] / dt_ms:.1%} of period" if lat.get("p99") is not None else "n/a",
                     "< 1 period"))
    return rows


def rows_record(j: dict) -> list:
    rows = []
    r = j.get("recorder")
    if r:
        secs = r["steps"] / r["rate_hz"]
        rate = r["messages_recorded"] / secs
        cpu = r.get("recorder_cpu_pct_of_one_core")
        rows.append((f"Recorder, {r['rate_hz']} Hz x 5 topics, {secs:g} s",
                     f"{rate:.0f} msg/s recorded, lost {r['messages_lost']}, CPU {_f(cpu, '{:.1f}')} % of a core",
                     f"{r['messages_published']} published",
                     (f"{r['messages_recorded'] / r['messages_published']:.2%} kept; "
                      f"~{rate / (cpu / 100.0):.0f} msg/s per core" if cpu else "n/a"), "0 lost"))
    p = j.get("replay")
    if p:
        rows.append((f"Replay, {p.get('recording_s', 30):g} s recording unthrottled",
                     f"{_f(p.get('unthrottled_no_subscriber_x_real_time'), '{:.1f}')}x real time "
                     f"({_f(p.get('unthrottled_into_recorder_x_real_time'), '{:.1f}')}x into a recorder, "
                     f"lost {p.get('unthrottled_into_recorder_lost')})",
                     f"{p.get('recording_s', 30):g} s of sim time",
                     f"{_f(p.get('unthrottled_no_subscriber_x_real_time'), '{:.1f}')}x", ">= 20x"))
    return rows


def rows_viewer(j: dict) -> list:
    s = j["summary"]
    a, b = s["a_recorder_ms_per_step"], s["b_recorder_viewer_ms_per_step"]
    import statistics

    per_pair = s.get("slowdown_pct_per_pair") or []
    med_pair = f", {statistics.median(per_pair):+.1f} % median of pairs" if per_pair else ""
    return [(f"Viewer slowdown, lockstep {j.get('duration_s', 0):g} s, {j.get('pairs')} interleaved pairs",
             f"recorder + viewer {b['median']:.3f} ms/step (median)",
             f"recorder only {a['median']:.3f} ms/step (median)",
             f"{s['slowdown_pct_of_medians']:+.1f} % of medians, {s['slowdown_pct_of_means']:+.1f} % of means{med_pair}",
             f"<= {s.get('target_pct', 10):g} %")]


def rows_sweep(j: dict) -> list:
    rows = []
    base = (j.get("lanes") or [{}])[0].get("scenario_s_per_wall_s")
    tgt = j.get("target_scenario_s_per_wall_s", 1000)
    for r in j.get("lanes", []):
        rows.append((f"Sweep: run_lanes, {r['lanes_per_call']} lanes per call, 1 process ({j.get('lane_engine', '')})",
                     f"{r['scenario_s_per_wall_s']:.1f} scenario-s/wall-s ({1e3 * r['wall_per_lane_s']:.0f} ms per "
                     f"{j.get('duration_s', 30):g}-s lane)",
                     f"{r['samples']} samples of the shipped grid ({r['diverged']} diverge)",
                     f"{r['scenario_s_per_wall_s'] / base:.2f}x 1 lane/call" if base else "n/a", "-"))
    j1, jn, dk = j.get("jobs_1"), j.get("jobs_n"), j.get("dask_local")
    if j1 and jn:
        rows.append((f"Sweep: {jn['samples']} samples of the shipped grid ({j.get('grid')}), {jn['label']}",
                     f"{jn['scenario_s_per_wall_s']:.1f} scenario-s/wall-s (wall {jn['wall_s']:.1f} s)",
                     f"1 job {j1['scenario_s_per_wall_s']:.1f} scenario-s/wall-s", f"{j['speedup_jobs']:.2f}x", "-"))
    if dk and jn:
        rows.append((f"Sweep: the same on a {dk['label']}",
                     f"{dk['scenario_s_per_wall_s']:.1f} scenario-s/wall-s (wall {dk['wall_s']:.1f} s, start-up "
                     f"{j.get('dask_startup_s', 0):.1f} s)",
                     f"local processes {jn['scenario_s_per_wall_s']:.1f}", f"{j['dask_vs_processes']:.2f}x",
                     "tables identical" if j.get("tables_identical") else "TABLES DIFFER"))
    if j.get("best_scenario_s_per_wall_s") is not None:
        ps = j.get("per_sample", {})
        rows.append(("Sweep throughput against the target (2 cores, 30-s scenario)",
                     f"best {j['best_scenario_s_per_wall_s']:.0f} scenario-s/wall-s",
                     f"per sample {1e3 * ps.get('wall_s', 0):.0f} ms = lane {1e3 * ps.get('lane_s', 0):.0f} + resolve "
                     f"{1e3 * ps.get('resolve_s', 0):.1f} + rest {1e3 * ps.get('rest_s', 0):.1f} ms",
                     f"{j['best_scenario_s_per_wall_s'] / tgt:.2f}x target", f">= {tgt:g} scenario-s/wall-s"))
    return rows


ROWS = {"model": rows_model, "campaign": rows_campaign, "lanes": rows_lanes, "sil": rows_sil, "record": rows_record,
        "viewer": rows_viewer, "sweep": rows_sweep}
HEADER = ("benchmark", "measured", "reference (same run)", "ratio", "target")


def build_rows(results: dict) -> list:
    rows = []
    for name in SCRIPTS:
        res = results.get(name)
        if res is None:
            continue
        if "error" in res:
            rows.append((f"{res['script']}", f"FAILED: {res['error']}", "-", "-", "-"))
            continue
        try:
            rows.extend(ROWS[name](res["result"]))
        except (KeyError, TypeError, ZeroDivisionError) as exc:
            rows.append((f"{res['script']}", f"unexpected JSON ({type(exc).__name__}: {exc})", "-", "-", "-"))
    return rows


def text_table(rows: list) -> str:
    w = [max(len(str(r[i])) for r in [HEADER, *rows]) for i in range(len(HEADER))]
    line = "  ".join("-" * x for x in w)
    out = ["  ".join(str(h).ljust(w[i]) for i, h in enumerate(HEADER)), line]
    out += ["  ".join(str(c).ljust(w[i]) for i, c in enumerate(r)) for r in rows]
    return "\n".join(out)


def git_commit() -> str:
    """The short commit of the tree the benchmarks ran on ('+' when it has uncommitted changes), or ''."""
    try:
        c = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True, timeout=10)
        d = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=ROOT, capture_output=True,
                           text=True, timeout=10)
    except (OSError, subprocess.SubprocessError):
        return ""
    return (c.stdout.strip() + ("+" if d.stdout.strip() else "")) if c.returncode == 0 else ""


def markdown_table(rows: list, info: dict) -> str:
    m = info["machine"]
    commit = f", commit {info['commit']}" if info.get("commit") else ""
    head = (f"Measured {info['date']} on {m['nproc']} cores, {m['cpu_model']}, Python {m['python']}{commit} "
            f"(`python benchmarks/run_all.py{' --quick' if info['quick'] else ''}`, {info['wall_s']:.0f} s; "
            f"load average {info['load_avg_start']:.2f} -> {info['load_avg_end']:.2f}).")
    out = [head, "", "| " + " | ".join(HEADER) + " |", "|" + "---|" * len(HEADER)]
    out += ["| " + " | ".join(str(c).replace("|", "/") for c in r) + " |" for r in rows]
    return "\n".join(out)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="shorter runs (smoke test; not for docs/benchmarks.md)")
    ap.add_argument("--json", action="store_true", help="print everything as JSON on stdout")
    ap.add_argument("--markdown", nargs="?", const="-", metavar="FILE",
                    help="the table in Markdown with date, machine, commit and load: on stdout, or into FILE's "
                         "generated block (docs/benchmarks.md)")
    ap.add_argument("--only", nargs="+", choices=list(SCRIPTS), help="run only these benchmarks")
    ap.add_argument("--from-json", metavar="FILE", help="do not run anything: re-print a saved --json result")
    a = ap.parse_args(argv)

    def log(msg):
        print(msg, file=sys.stderr, flush=True)

    if a.from_json:
        try:
            info = json.loads(Path(a.from_json).read_text())
        except (OSError, ValueError) as exc:
            print(f"run_all: error: --from-json {a.from_json}: {exc}", file=sys.stderr)
            return 2
    else:
        from orni_sim.ros.env import ensure_ros_env

        ensure_ros_env()
        tmp = Path(tempfile.mkdtemp(prefix="orni-bench-all-"))
        try:
            env = bench_env(tmp)
            info = {"date": _dt.datetime.now().strftime("%Y-%m-%d %H:%M"), "machine": machine(), "quick": a.quick,
                    "commit": git_commit(),
                    "ros_domain_id": int(env["ROS_DOMAIN_ID"]), "load_avg_start": os.getloadavg()[0], "results": {}}
            t0 = time.perf_counter()
            for name in (a.only or list(SCRIPTS)):
                if not (HERE / SCRIPTS[name][0]).is_file():
                    log(f"run_all: {SCRIPTS[name][0]} not present; skipped")
                    continue
                info["results"][name] = run_script(name, a.quick, env, log)
            info["wall_s"] = time.perf_counter() - t0
            info["load_avg_end"] = os.getloadavg()[0]
        finally:
            shutil.rmtree(tmp, ignore_errors=True)
    rows = build_rows(info["results"])
    info["table"] = [dict(zip(HEADER, r)) for r in rows]
    if a.json:
        print(json.dumps(info, indent=2, default=str))
    elif a.markdown and a.markdown != "-":
        sys.path.insert(0, str(ROOT / "tools"))
        from gen_docs import replace_block

        page = Path(a.markdown)
        old = page.read_text(encoding="utf-8") if page.exists() else "# Benchmarks\n"
        page.write_text(replace_block(old, "benchmarks.latest", markdown_table(rows, info),
                                      "benchmarks/run_all.py --markdown docs/benchmarks.md"), encoding="utf-8")
        log(f"run_all: wrote {page}")
    elif a.markdown:
        print(markdown_table(rows, info))
    else:
        m = info["machine"]
        print(f"orni benchmarks {info['date']}: {m['nproc']} cores, {m['cpu_model']}, Python {m['python']}"
              f"{' (--quick)' if info['quick'] else ''}; {info['wall_s']:.0f} s")
        print(text_table(rows))
    failed = [r["script"] for r in info["results"].values() if "error" in r]
    if failed:
        log(f"run_all: error: failed: {', '.join(failed)}")
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
