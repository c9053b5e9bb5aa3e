#!/usr/bin/env python3
"""SIL benchmark: lockstep speed against the bare rclpy round-trip floor, and real-time quality.

    python benchmarks/bench_sil.py [--json] [--rt-duration-s 60] [--pingpong-n 3000] [--skip-rt]
    python benchmarks/bench_sil.py --compare-dds 4 [--skip-record]   # loopback profile vs LOCALHOST only

Measured in ONE run, on this machine:

1. **Floor**: a bare rclpy ping-pong between two processes -- orni_msgs/TailCommand each way, the
   SIL's QoS (reliable, keep-last 1000, volatile), ``spin_once`` loops -- with the
   SingleThreadedExecutor (the classic floor) and with the EventsExecutor (what the orni nodes
   use, orni_sim.ros.runner.make_executor).  Round-trip p50 / mean / p99 over ``--pingpong-n``.
2. **Lockstep**: ``orni run default`` (30 s of sim time at 200 Hz = 6000 steps) without the recorder
   and viewer, ``--repeats`` times (default 3), each right after its own pair of floors (the floor
   moves with the machine: 0.46-0.76 ms within one evening here), then once with the recorder and
   viewer.  Per-step wall time from the plant (first state published -> last answer), the ratio to
   the floors measured just before it, and the median ratio over the repeats (target <= 1.5).  The pilot is ahead
   of the plant (it wakes twice per sim second), so a lockstep step is one round trip (State ->
   mrac -> TailCommand -> plant) plus the model, the controller, the (serialized) message packing
   and the /clock and status messages on the same cores.
3. **Real time**: ``orni run`` of the default scenario lengthened to ``--rt-duration-s`` (the doublet
   stays at 20 s) with ``--timing realtime``, recorder and viewer on: step-period jitter
   |period - 5 ms| p50 / p99, overruns, late commands, state-to-command latency p50 / p99
   (targets: p99 jitter <= 1 ms, zero overruns) -- once with normal scheduling and once with
   plant, mrac and pilot under SCHED_FIFO (``orni run --rt-priority``, ``--rt-priority`` here; 0 skips;
   the plant runs one level higher).
4. **Real-time floor**: before those runs, the plant's timing loop alone -- no ROS, no work: sleep
   to deadline - 0.5 ms, busy-wait to the deadline, the same jitter and overrun rules -- for
   ``--rt-duration-s`` at normal scheduling and at the plant's SCHED_FIFO priority.  It shows what
   the machine's scheduler (on a VM: the hypervisor) gives any process: if the floor has overruns,
   no stack on this machine can have zero.

5. ``--compare-dds N``: instead of the above, N rounds of (floors + lockstep bare + lockstep with
   recorder and viewer) under each of two DDS configurations -- ``loopback_profile`` (orni's default
   since issue 15: the Fast DDS profile of orni_sim.ros.network) and ``localhost_only`` (what ran before
   it: ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` without a profile, via ``ORNI_DDS=open``) --
   each round a fresh ``bench_sil.py --repeats 1`` process per configuration, the order alternating
   between rounds; per configuration the median ms/step and ratio to its own floor.

Every process gets orni's DDS configuration (orni_sim.ros.network: the loopback profile unless set) and a
ROS_DOMAIN_ID of its own (claimed like the test suite does); HOME points at a temp dir (rerun analytics).
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
for p in (ROOT, ROOT / "orni_sim", ROOT / "orni_control"):
    if str(p) not in sys.path:
        sys.path.insert(0, str(p))


# ------------------------------------------------------------------------------------------
# ping-pong floor
def _executor(kind):
    if kind == "events":
        from rclpy.experimental import EventsExecutor

        return EventsExecutor()
    from rclpy.executors import SingleThreadedExecutor

    return SingleThreadedExecutor()


def _echo_main(kind="single"):
    """Child: echo every TailCommand on /bench/ping back on /bench/pong."""
    import rclpy

    from orni_msgs.msg import TailCommand
    from orni_sim.ros.topics import qos_reliable

    rclpy.init()
    node = rclpy.create_node("bench_echo")
    pub = node.create_publisher(TailCommand, "/bench/pong", qos_reliable())
    node.create_subscription(TailCommand, "/bench/ping", lambda m: pub.publish(m), qos_reliable())
    ex = _executor(kind)
    ex.add_node(node)
    print("ready", flush=True)
    try:
        while rclpy.ok():
            ex.spin_once(timeout_sec=0.05)
    except (KeyboardInterrupt, Exception):  # noqa: BLE001
        pass
    return 0


def pingpong(n: int, env: dict, kind: str = "single") -> dict:
    import numpy as np
    import rclpy

    from orni_msgs.msg import TailCommand
    from orni_sim.ros.topics import qos_reliable

    child = subprocess.Popen([sys.executable, __file__, "--echo", kind], stdout=subprocess.PIPE, text=True, env=env)
    assert child.stdout.readline().strip() == "ready"
    os.environ["ROS_DOMAIN_ID"] = env["ROS_DOMAIN_ID"]   # the DDS configuration: main() applied it here
    rclpy.init()
    node = rclpy.create_node("bench_ping")
    got = []
    pub = node.create_publisher(TailCommand, "/bench/ping", qos_reliable())
    sub = node.create_subscription(TailCommand, "/bench/pong", lambda m: got.append(m.step), qos_reliable())
    ex = _executor(kind)
    ex.add_node(node)
    t_end = time.monotonic() + 30
    while (pub.get_subscription_count() < 1 or sub.get_publisher_count() < 1) and time.monotonic() < t_end:
        ex.spin_once(timeout_sec=0.01)
    time.sleep(0.2)
    m = TailCommand()
    rtt = []
    for k in range(n + 200):           # the first 200 are warm-up
        m.step = k
        t0 = time.perf_counter()
        pub.publish(m)
        while not got or got[-1] != k:
            ex.spin_once(timeout_sec=1.0)
        if k >= 200:
            rtt.append(time.perf_counter() - t0)
    ex.shutdown()
    node.destroy_node()
    rclpy.shutdown()
    child.terminate()
    child.wait(10)
    a = np.asarray(rtt) * 1e3
    return {"n": n, "mean_ms": float(a.mean()), "p50_ms": float(np.percentile(a, 50)),
            "p99_ms": float(np.percentile(a, 99))}


# ------------------------------------------------------------------------------------------
# real-time floor: what this machine's scheduler gives any process, ROS or not
def _timer_floor_main(duration_s: float, dt: float, margin: float, prio: int) -> int:
    """Child: the plant's real-time timing with no ROS and no work -- sleep until deadline - margin,
    busy-wait to the deadline, tick; the same overrun rule (a tick a full period late, or a step
    past the next deadline).  Prints one JSON line."""
    import numpy as np

    if prio:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(prio))
        except OSError:
            prio = 0
    clock = time.perf_counter
    n = int(round(duration_s / dt))
    ticks = np.empty(n)
    overruns = 0
    t0 = clock()
    k = 1
    for i in range(n):
        deadline = t0 + k * dt
        rem = deadline - clock()
        if rem > margin:
            time.sleep(rem - margin)
        while clock() < deadline:
            pass
        now = clock()
        ticks[i] = now
        if now - deadline >= dt:
            overruns += 1
            t0 = now - k * dt
        k += 1
    per = np.diff(ticks)
    jit = np.abs(per - dt) * 1e3
    print(json.dumps({"ticks": n, "rt_priority": prio, "period_jitter_ms": {
        "p50": float(np.percentile(jit, 50)), "p99": float(np.percentile(jit, 99)), "max": float(jit.max())},
        "step_overruns": overruns, "periods_over_1ms_off": int((jit > 1.0).sum())}))
    return 0


def timer_floor(duration_s: float, prio: int, dt: float = 0.005, margin: float = 0.0005) -> dict:
    r = subprocess.run([sys.executable, __file__, "--timer-floor", str(duration_s), str(dt), str(margin), str(prio)],
                       capture_output=True, text=True, timeout=duration_s * 2 + 60)
    if r.returncode != 0:
        raise SystemExit(f"bench_sil: timer floor failed: {r.stderr[-500:]}")
    return json.loads(r.stdout.strip().splitlines()[-1])


# ------------------------------------------------------------------------------------------
def orni_run(args: list, env: dict, timeout=900) -> dict:
    venv_orni = Path(sys.prefix) / "bin" / "orni"
    cmd = [str(venv_orni)] if venv_orni.exists() else [sys.executable, "-m", "orni"]
    t0 = time.perf_counter()
    r = subprocess.run([*cmd, "run", *map(str, args), "--json", "--no-report"], capture_output=True, text=True,
                       env=env, timeout=timeout)
    wall = time.perf_counter() - t0
    if r.returncode != 0:
        raise SystemExit(f"bench_sil: orni run {' '.join(map(str, args))} failed ({r.returncode}):\n{r.stderr[-2000:]}")
    j = json.loads(r.stdout)
    j["orni_run_wall_s"] = wall
    return j


#: --compare-dds: name -> what is set on top of an environment without any DDS variable
DDS_CONFIGS = {
    "loopback_profile": {},                                                   # orni's default (issue 15)
    "localhost_only": {"ORNI_DDS": "open", "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"},   # before it
}


def compare_dds(a) -> int:
    """N rounds, each: one ``bench_sil.py --repeats 1`` process per DDS configuration (order alternating)."""
    import statistics

    from orni.launch import claim_domain_id
    from orni_sim.ros.network import DDS_VARIABLES

    base = {k: v for k, v in os.environ.items() if k not in DDS_VARIABLES}
    if not base.get("ROS_DOMAIN_ID"):
        base["ROS_DOMAIN_ID"] = str(claim_domain_id())
    rows = {name: [] for name in DDS_CONFIGS}
    load0 = os.getloadavg()[0]
    for i in range(a.compare_dds):
        order = list(DDS_CONFIGS) if i % 2 == 0 else list(reversed(DDS_CONFIGS))
        for name in order:
            print(f"bench_sil: compare-dds round {i + 1}/{a.compare_dds}: {name} ...", file=sys.stderr, flush=True)
            cmd = [sys.executable, __file__, "--json", "--skip-rt", "--repeats", "1", "--pingpong-n", str(a.pingpong_n)]
            if a.skip_record:
                cmd.append("--skip-record")
            r = subprocess.run(cmd, env={**base, **DDS_CONFIGS[name]}, capture_output=True, text=True, timeout=1800)
            if r.returncode != 0:
                print(f"bench_sil: error: {name}: {r.stderr.strip()[-1500:]}", file=sys.stderr)
                return 1
            j = json.loads(r.stdout)
            rep = j["lockstep_repeats"][0]
            row = {"round": i + 1, "dds": j["dds"], "floor_single_ms": rep["floor_single_mean_ms"],
                   "floor_events_ms": rep["floor_events_mean_ms"], "lockstep_ms_per_step": rep["wall_per_step_ms"],
                   "ratio_to_floor": rep["ratio_to_floor"], "ratio_to_events_floor": rep["ratio_to_events_floor"]}
            if "lockstep_record_view" in j:
                row["record_view_ms_per_step"] = j["lockstep_record_view"]["wall_per_step_ms"]
                row["record_view_ratio_to_floor"] = j["lockstep_record_view"]["ratio_to_floor_mean"]
            rows[name].append(row)
    med = {name: {k: statistics.median(r[k] for r in rs) for k in rs[0] if k not in ("round", "dds")}
           for name, rs in rows.items()}
    res = {"date": time.strftime("%Y-%m-%d %H:%M"), "cpus": os.cpu_count(), "load_avg_1min": [load0, os.getloadavg()[0]],
           "rounds": a.compare_dds, "configs": {n: rows[n][0]["dds"] for n in rows}, "rows": rows, "median": med}
    if a.json:
        print(json.dumps(res, indent=2))
        return 0
    for name, rs in rows.items():
        print(f"{name}: {rs[0]['dds']}")
        for r in rs:
            rv = (f"; +recorder+viewer {r['record_view_ms_per_step']:.3f} ms/step "
                  f"({r['record_view_ratio_to_floor']:.2f}x)" if "record_view_ms_per_step" in r else "")
            print(f"  round {r['round']}: floor {r['floor_single_ms']:.3f} ms (SingleThreaded), {r['floor_events_ms']:.3f} "
                  f"ms (Events); lockstep {r['lockstep_ms_per_step']:.3f} ms/step -> {r['ratio_to_floor']:.2f}x / "
                  f"{r['ratio_to_events_floor']:.2f}x{rv}")
        m = med[name]
        print(f"  median: lockstep {m['lockstep_ms_per_step']:.3f} ms/step, {m['ratio_to_floor']:.2f}x the SingleThreaded "
              f"floor, {m['ratio_to_events_floor']:.2f}x the Events floor"
              + (f"; +recorder+viewer {m['record_view_ms_per_step']:.3f} ms/step" if "record_view_ms_per_step" in m else ""))
    print(f"load average (1 min) {load0:.2f} -> {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    return 0


def main(argv=None) -> int:
    if argv is None and "--echo" in sys.argv:
        return _echo_main(sys.argv[-1])
    if argv is None and len(sys.argv) == 6 and sys.argv[1] == "--timer-floor":
        return _timer_floor_main(float(sys.argv[2]), float(sys.argv[3]), float(sys.argv[4]), int(sys.argv[5]))
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--pingpong-n", type=int, default=3000)
    ap.add_argument("--rt-duration-s", type=float, default=60.0)
    ap.add_argument("--skip-rt", action="store_true")
    ap.add_argument("--keep", action="store_true", help="keep the run directories (recordings, logs)")
    ap.add_argument("--rt-priority", type=int, default=20,
                    help="also run real time with plant/mrac/pilot under SCHED_FIFO at this priority (0: skip)")
    ap.add_argument("--skip-record", action="store_true", help="lockstep: skip the run with recorder + viewer")
    ap.add_argument("--repeats", type=int, default=3,
                    help="lockstep: floors + bare run this many times, interleaved; the ratio is the median (default 3)")
    ap.add_argument("--compare-dds", type=int, default=0, metavar="N",
                    help="N interleaved rounds: the loopback DDS profile against LOCALHOST only (see above)")
    a = ap.parse_args(argv)

    from orni.launch import claim_domain_id
    from orni_sim.ros.env import ensure_ros_env
    from orni_sim.base.errors import OrniError
    from orni_sim.ros.network import applied

    if a.compare_dds:
        return compare_dds(a)
    try:
        ensure_ros_env()        # this process (the ping side of the floors) and every child
    except OrniError as err:
        print(f"bench_sil: error: {err}", file=sys.stderr)
        return 2
    env = dict(os.environ)
    home = Path(tempfile.mkdtemp(prefix="orni-bench-home-"))
    for sub in (".config", ".cache", ".local/share"):
        (home / sub).mkdir(parents=True, exist_ok=True)
    env.update(HOME=str(home), XDG_CONFIG_HOME=str(home / ".config"), XDG_CACHE_HOME=str(home / ".cache"),
               XDG_DATA_HOME=str(home / ".local/share"), ROS_LOG_DIR=str(home / ".ros/log"))
    if not env.get("ROS_DOMAIN_ID"):
        env["ROS_DOMAIN_ID"] = str(claim_domain_id())
    os.environ["ROS_DOMAIN_ID"] = env["ROS_DOMAIN_ID"]
    work = Path(tempfile.mkdtemp(prefix="orni-bench-sil-"))
    res = {"machine": {"cpus": os.cpu_count(), "load_avg_1min_at_start": os.getloadavg()[0]},
           "date": time.strftime("%Y-%m-%d %H:%M"), "dds": applied().describe()}

    # the floor moves with the machine (0.46-0.76 ms within one evening here): each lockstep run is
    # set against the floors measured right before it, and the run is repeated, interleaved
    import statistics

    reps = []
    for i in range(a.repeats):
        print(f"bench_sil: repeat {i + 1}/{a.repeats}: ping-pong floors, then lockstep_bare ...", file=sys.stderr,
              flush=True)
        fs_i = pingpong(a.pingpong_n, env, "single")
        fe_i = pingpong(a.pingpong_n, env, "events")
        j = orni_run(["default", "-o", work / f"ls_bare_{i}", "--no-record", "--no-viewer"], env)
        per = j["plant"]["wall_per_step_ms"]
        reps.append({"floor_single_mean_ms": fs_i["mean_ms"], "floor_events_mean_ms": fe_i["mean_ms"],
                     "wall_per_step_ms": per, "ratio_to_floor": per / fs_i["mean_ms"],
                     "ratio_to_events_floor": per / fe_i["mean_ms"], "floor_single": fs_i, "floor_events": fe_i,
                     "orni_run": j})
    res["lockstep_repeats"] = reps
    res["lockstep_ratio_to_floor_median"] = statistics.median(r["ratio_to_floor"] for r in reps)
    res["lockstep_ratio_to_events_floor_median"] = statistics.median(r["ratio_to_events_floor"] for r in reps)
    # the floors and the bare run reported below: the repeat with the median ratio
    mid = sorted(reps, key=lambda r: r["ratio_to_floor"])[len(reps) // 2]
    res["floor_roundtrip"], res["floor_roundtrip_events"] = mid["floor_single"], mid["floor_events"]
    fl = res["floor_roundtrip"]["mean_ms"]
    fle = res["floor_roundtrip_events"]["mean_ms"]

    runs = [("lockstep_bare", None)]
    if not a.skip_record:
        runs.append(("lockstep_record_view", ["default", "-o", work / "ls_rec"]))
    for name, args in runs:
        if args is None:
            j = mid["orni_run"]
        else:
            print(f"bench_sil: {name} (orni run default, 30 s sim) ...", file=sys.stderr, flush=True)
            j = orni_run(args, env)
        pm = j["plant"]
        res[name] = {"steps": pm["steps"], "sim_time_s": pm["sim_time_s"], "plant_wall_s": pm["wall_time_s"],
                     "orni_run_wall_s": j["orni_run_wall_s"], "wall_per_step_ms": pm["wall_per_step_ms"],
                     "ratio_to_floor_mean": pm["wall_per_step_ms"] / fl,
                     "ratio_to_events_floor_mean": pm["wall_per_step_ms"] / fle,
                     "real_time_factor": pm["sim_time_s"] / pm["wall_time_s"],
                     "state_to_command_latency_ms": pm["latency_ms"], "metrics_source": j.get("metrics_source"),
                     "recording": j.get("recording")}

    if not a.skip_rt:
        import yaml

        from orni_sim.scenario import resolve_scenario_path

        raw = yaml.safe_load(resolve_scenario_path("default").read_text())
        raw["duration_s"] = float(a.rt_duration_s)
        sc = work / f"default_{int(a.rt_duration_s)}s.yaml"
        sc.write_text(yaml.safe_dump(raw))
        for key, prio in (("timer_floor", 0), ("timer_floor_sched_fifo", a.rt_priority + 1 if a.rt_priority else 0)):
            if key == "timer_floor_sched_fifo" and not prio:
                continue
            print(f"bench_sil: timer floor (no ROS, the plant's timing loop), {a.rt_duration_s:g} s, rt priority "
                  f"{prio} ...", file=sys.stderr, flush=True)
            res[key] = timer_floor(a.rt_duration_s, prio)
        for key, prio in (("realtime", 0), ("realtime_sched_fifo", a.rt_priority)):
            if key == "realtime_sched_fifo" and not prio:
                continue
            print(f"bench_sil: real time, {a.rt_duration_s:g} s with recorder + viewer, rt priority {prio} ...",
                  file=sys.stderr, flush=True)
            j = orni_run([sc, "-o", work / key, "--timing", "realtime", "--rt-priority", prio], env,
                         timeout=a.rt_duration_s * 3 + 120)
            pm = j["plant"]
            res[key] = {"duration_s": pm["sim_time_s"], "steps": pm["steps"], "plant_wall_s": pm["wall_time_s"],
                        "rt_priority": prio, "period_jitter_ms": pm.get("period_jitter_ms"),
                        "step_overruns": pm["step_overruns"], "commands_late": pm["commands_late"],
                        "step_overruns_late_wakeup": pm.get("step_overruns_late_wakeup"),
                        "step_overruns_past_deadline": pm.get("step_overruns_past_deadline"),
                        "state_to_command_latency_ms": pm["latency_ms"], "recording": j.get("recording"),
                        "recorder_and_viewer": True, "plant_cpu_s": pm.get("cpu_s")}
    res["machine"]["load_avg_1min_at_end"] = os.getloadavg()[0]
    if a.keep:
        res["work_dir"] = str(work)
    else:
        import shutil

        shutil.rmtree(work, ignore_errors=True)
    shutil_rm = __import__("shutil").rmtree
    shutil_rm(home, ignore_errors=True)

    for r in res["lockstep_repeats"]:
        r.pop("orni_run", None)
    if a.json:
        print(json.dumps(res, indent=2))
    else:
        for key, label in (("floor_roundtrip", "SingleThreadedExecutor"), ("floor_roundtrip_events", "EventsExecutor")):
            f = res[key]
            print(f"floor ({label}): rclpy ping-pong round trip mean {f['mean_ms']:.3f} ms, p50 {f['p50_ms']:.3f}, "
                  f"p99 {f['p99_ms']:.3f} ({f['n']} round trips)")
        for i, r in enumerate(res["lockstep_repeats"]):
            print(f"repeat {i + 1}: floor {r['floor_single_mean_ms']:.3f} ms (SingleThreaded), "
                  f"{r['floor_events_mean_ms']:.3f} ms (Events); lockstep {r['wall_per_step_ms']:.3f} ms/step -> "
                  f"{r['ratio_to_floor']:.2f}x / {r['ratio_to_events_floor']:.2f}x")
        print(f"lockstep per step / floor, median of {len(res['lockstep_repeats'])} interleaved repeats: "
              f"{res['lockstep_ratio_to_floor_median']:.2f}x SingleThreaded, "
              f"{res['lockstep_ratio_to_events_floor_median']:.2f}x Events (target <= 1.5x)")
        for name, _ in runs:
            r = res[name]
            print(f"{name}: {r['steps']} steps in {r['plant_wall_s']:.2f} s ({r['wall_per_step_ms']:.3f} ms/step, "
                  f"{r['ratio_to_floor_mean']:.2f}x the SingleThreaded floor, {r['ratio_to_events_floor_mean']:.2f}x the "
                  f"Events floor; {r['real_time_factor']:.2f}x real time); "
                  f"orni run total {r['orni_run_wall_s']:.1f} s")
        for key in ("timer_floor", "timer_floor_sched_fifo"):
            if key not in res:
                continue
            r = res[key]
            j = r["period_jitter_ms"]
            print(f"{key} ({r['ticks']} ticks of 5 ms, no ROS, rt priority {r['rt_priority']}): jitter p50 {j['p50']:.3f} "
                  f"ms p99 {j['p99']:.3f} ms max {j['max']:.3f} ms; overruns {r['step_overruns']}; periods > 1 ms off "
                  f"{r['periods_over_1ms_off']}")
        for key in ("realtime", "realtime_sched_fifo"):
            if key not in res:
                continue
            r = res[key]
            j, lat = r["period_jitter_ms"], r["state_to_command_latency_ms"]
            print(f"{key} {r['duration_s']:.0f} s (+recorder+viewer, rt priority {r['rt_priority']}): jitter p50 "
                  f"{j['p50']:.3f} ms p99 {j['p99']:.3f} ms max {j['max']:.3f} ms; overruns {r['step_overruns']} "
                  f"({r.get('step_overruns_late_wakeup')} late wake-ups, {r.get('step_overruns_past_deadline')} past the deadline); "
                  f"late {r['commands_late']}; latency p50 {lat['p50']:.3f} ms p99 {lat['p99']:.3f} ms")
        print(f"load average (1 min) {res['machine']['load_avg_1min_at_start']:.2f} -> "
              f"{res['machine']['load_avg_1min_at_end']:.2f} on {res['machine']['cpus']} cores")
    return 0


if __name__ == "__main__":
    sys.exit(main())
