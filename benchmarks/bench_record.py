"""Recording / replay / rerun figures (prints them; --json for machine-readable output).

    python benchmarks/bench_record.py [--seconds 10] [--json]

1. recorder at the default rates (200 Hz State + TailCommand + ControllerStatus + PilotCommand
   + /clock = 1000 msg/s): messages lost, recorder CPU (% of one core), file size;
2. replay of a 30-s recording unthrottled: speed vs real time, with no subscriber and into a
   recorder (and what that recorder lost);
3. rerun: offline conversion time of the 30-s recording; the viewer node's CPU at 200 Hz
   (the lockstep slowdown it adds needs the SIL graph: measure it with `orni run` when it exists).
"""
from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
for p in (REPO, REPO / "orni_sim", REPO / "orni_control", REPO / "tests"):
    sys.path.insert(0, str(p))

from proc_util import PUBTOOL, isolated_env, wait_for  # noqa: E402

TICK = os.sysconf("SC_CLK_TCK")


def cpu_s(pid: int) -> float:
    f = open(f"/proc/{pid}/stat").read().rsplit(")", 1)[1].split()
    return (int(f[11]) + int(f[12])) / TICK


def start(cmd, env, ready):
    p = subprocess.Popen(cmd, env=env, stderr=subprocess.DEVNULL)
    if not wait_for(ready.exists, 30):
        p.kill()
        raise SystemExit(f"bench: {cmd[2]} did not start")
    return p


def stop(p):
    p.send_signal(signal.SIGINT)
    p.wait(timeout=60)


def bench_recorder(tmp: Path, env, seconds: float) -> dict:
    from orni.recording.mcap_reader import read_recording

    out, ready = tmp / "rec.mcap", tmp / "ready_rec"
    rec = start([sys.executable, "-m", "orni.nodes.recorder_node", "-o", str(out), "--ready-file", str(ready)],
                env, ready)
    steps = int(round(seconds * 200))
    c0, w0 = cpu_s(rec.pid), time.monotonic()
    pub = subprocess.run([sys.executable, str(PUBTOOL), "--steps", str(steps), "--rate", "200",
                          "--linger-s", "0.5"], env=env, capture_output=True, text=True)
    c1, w1 = cpu_s(rec.pid), time.monotonic()
    stop(rec)
    got = read_recording(out).counts
    sent = json.loads(pub.stdout.strip().splitlines()[-1])["per_topic"]
    return {"steps": steps, "rate_hz": 200, "messages_published": sum(sent.values()),
            "messages_recorded": sum(got.values()),
            "messages_lost": sum(sent.values()) - sum(got.values()),
            "recorder_cpu_pct_of_one_core": 100.0 * (c1 - c0) / (w1 - w0),
            "file_bytes": out.stat().st_size, "bytes_per_sim_s": out.stat().st_size / seconds}


def _replay_json(p) -> dict:
    if p.returncode != 0 or not p.stdout.strip():
        tail = " | ".join(p.stderr.strip().splitlines()[-3:])
        raise SystemExit(f"bench_record: orni replay exited {p.returncode}: {tail or 'no output'}")
    return json.loads(p.stdout)


def bench_replay(tmp: Path, env) -> dict:
    from orni.recording.mcap_reader import read_recording
    from synthetic_msgs import write_synthetic_recording

    src = tmp / "syn30.mcap"
    t = time.perf_counter()
    write_synthetic_recording(src, 6001)
    write_s = time.perf_counter() - t
    res = {"recording_s": 30.0, "messages": 30005, "synthetic_write_s": write_s}
    p = subprocess.run([sys.executable, "-m", "orni", "replay", str(src), "--rate", "0", "--json"], env=env,
                       capture_output=True, text=True)
    d = _replay_json(p)
    res["unthrottled_no_subscriber_x_real_time"] = d["speed_x_real_time"]
    out, ready = tmp / "rerec.mcap", tmp / "ready_rerec"
    rec = start([sys.executable, "-m", "orni.nodes.recorder_node", "-o", str(out), "--ready-file", str(ready)],
                env, ready)
    p = subprocess.run([sys.executable, "-m", "orni", "replay", str(src), "--rate", "0", "--wait-subscribers", "1",
                        "--json"], env=env, capture_output=True, text=True)
    time.sleep(1.0)
    stop(rec)
    d = _replay_json(p)
    res["unthrottled_into_recorder_x_real_time"] = d["speed_x_real_time"]
    res["unthrottled_into_recorder_lost"] = 30005 - sum(read_recording(out).counts.values())
    t = time.perf_counter()
    read_recording(src)
    res["read_decode_30s_s"] = time.perf_counter() - t
    return res, src


def bench_rerun(tmp: Path, env, src: Path, seconds: float) -> dict:
    from orni.recording.rerun_views import recording_to_rrd

    t = time.perf_counter()
    recording_to_rrd(src, tmp / "x.rrd")
    res = {"offline_rrd_30s_s": time.perf_counter() - t}
    ready = tmp / "ready_view"
    v = start([sys.executable, "-m", "orni.nodes.viewer_node", "--no-connect", "--save", str(tmp / "live.rrd"),
               "--ready-file", str(ready)], env, ready)
    steps = int(round(seconds * 200))
    c0, w0 = cpu_s(v.pid), time.monotonic()
    subprocess.run([sys.executable, str(PUBTOOL), "--steps", str(steps), "--rate", "200",
                    "--wait-topics", "/orni/state", "/orni/controller_status", "--linger-s", "0.5"],
                   env=env, capture_output=True, text=True)
    c1, w1 = cpu_s(v.pid), time.monotonic()
    stop(v)
    res["viewer_node_cpu_pct_of_one_core_at_200hz"] = 100.0 * (c1 - c0) / (w1 - w0)
    return res


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=10.0, help="sim seconds for the live measurements")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix="orni-bench-rec-") as d:
        tmp = Path(d)
        env = isolated_env(tmp)
        from proc_util import apply_env
        apply_env(env)
        out = {"recorder": bench_recorder(tmp, env, a.seconds)}
        out["replay"], src = bench_replay(tmp, env)
        out["rerun"] = bench_rerun(tmp, env, src, a.seconds)
    if a.json:
        print(json.dumps(out, indent=2))
    else:
        r, p, v = out["recorder"], out["replay"], out["rerun"]
        print(f"recorder @200 Hz x 5 topics, {a.seconds:.0f} s: lost {r['messages_lost']}/{r['messages_published']}, "
              f"CPU {r['recorder_cpu_pct_of_one_core']:.1f} % of one core, {r['bytes_per_sim_s'] / 1024:.1f} KiB per sim s")
        print(f"replay 30 s unthrottled: {p['unthrottled_no_subscriber_x_real_time']:.1f}x real time (no subscriber), "
              f"{p['unthrottled_into_recorder_x_real_time']:.1f}x into a recorder (lost {p['unthrottled_into_recorder_lost']})")
        print(f"read+decode 30 s recording: {p['read_decode_30s_s']:.2f} s; offline .rrd: {v['offline_rrd_30s_s']:.2f} s; "
              f"viewer node CPU @200 Hz: {v['viewer_node_cpu_pct_of_one_core_at_200hz']:.1f} % of one core")
    return 0


if __name__ == "__main__":
    sys.exit(main())
