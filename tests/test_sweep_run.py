"""Running sweeps (issue 14): local processes and Dask give the same table; a worker killed mid-sweep
loses and duplicates nothing; --resume completes an interrupted sweep without re-running finished
chunks; nothing binds an address other than loopback while a sweep runs; the CLI's --json, the
progress bar, the report.  Small sweeps of short runs (2-8 s of flight each)."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
import yaml

HERE = Path(__file__).resolve().parent
if str(HERE) not in sys.path:
    sys.path.insert(0, str(HERE))

from net_util import children, sockets_of  # noqa: E402

from orni.lanes import run_lane  # noqa: E402
from orni.sweep import store  # noqa: E402
from orni.sweep.report import analyse, wilson  # noqa: E402
from orni.sweep.run import GUIDED_MIN_CHUNK, auto_chunk_size, plan_chunks, run_chunk, run_sweep  # noqa: E402
from orni.sweep.spec import Sweep, parse_sweep  # noqa: E402

FAIL0 = [{"t_s": 0.0, "cm_alpha_scale": 1.0, "tail_effectiveness": 1.0}]


def short(duration_s: float) -> dict:
    """A doublet early enough for a short run (start 0.6 duration, 0.4 s halves)."""
    return {"scenario.duration_s": duration_s, "scenario.pilot.start_s": round(0.5 * duration_s, 3),
            "scenario.pilot.half_duration_s": 0.4}


def map_raw(duration_s=2.0, n=(3, 2)):
    return {"name": "tiny_map", "base": "default", "set": {"scenario.failures": FAIL0, **short(duration_s)},
            "parameters": {
                "cm_alpha_scale": {"path": "scenario.failures[0].cm_alpha_scale", "grid": {"min": -1.5, "max": 1.5, "n": n[0]}},
                "tail_effectiveness": {"path": "scenario.failures[0].tail_effectiveness", "grid": {"min": 0.2, "max": 1.0, "n": n[1]}},
                "mode": {"path": "scenario.controller.mode", "values": ["pi", "pd"]},
                "adaptation": {"path": "scenario.controller.adaptation", "values": [False, True]}}}


def mixed_raw(duration_s=2.0, draws=3):
    return {"name": "tiny_mc", "base": "default", "seed": 11, "samples": draws, "set": short(duration_s),
            "parameters": {
                "mode": {"path": "scenario.controller.mode", "values": ["pi", "pd"]},
                "mass_scale": {"path": ["aircraft.mass.body_lbm", "aircraft.mass.wing_lbm"], "op": "scale",
                               "uniform": {"min": 0.9, "max": 1.1}},
                "learning_rate": {"path": "controller.adaptive_bias.learning_rate", "lhs": {"min": 0.01, "max": 0.04}}}}


def write_spec(tmp_path: Path, raw: dict, name: str = "spec.yaml") -> Path:
    p = tmp_path / name
    p.write_text(yaml.safe_dump(raw, sort_keys=False))
    return p


# ---------------------------------------------------------------------------------------------
def test_local_processes_and_dask_localcluster_give_identical_tables(tmp_path):
    sw = parse_sweep(mixed_raw(), "mixed.yaml")
    a = run_sweep(sw, tmp_path / "one", jobs=1, report=False, progress=False)
    b = run_sweep(sw, tmp_path / "two", jobs=2, chunk_size=2, report=False, progress=False)
    c = run_sweep(sw, tmp_path / "dask", jobs=2, dask="local", chunk_size=1, report=False, progress=False)
    ta, tb, tc = (pq.read_table(s["paths"]["table"]) for s in (a, b, c))
    assert ta.num_rows == sw.n_samples == 6
    assert ta.equals(tb) and ta.equals(tc)
    assert c["executor"] == "dask LocalCluster" and c["chunks_run"] == 6 and len(c["workers"]) >= 2
    assert b["chunks_run"] == 3 and len(b["workers"]) == 2      # both processes worked
    # the same rows as running each sample's RunSpec alone: every metric of `orni sim`
    t = sw.samples()
    rows = ta.to_pylist()
    for i in (0, 5):
        r = run_lane(sw.resolve(Sweep.sample_values(t, i)))
        row = rows[i]
        assert row["sample"] == i and row["seed"] == int(t["seed"][i]) and row["mode"] == t["mode"][i]
        assert row["mass_scale"] == t["mass_scale"][i] and row["learning_rate"] == t["learning_rate"][i]
        for k, v in r.metrics.items():
            assert row[k] == v, k
        assert row["sim_time_s"] == r.sim_time_s and row["controller_mode"] == t["mode"][i] and row["abc"] is True
    assert set(r.metrics) <= set(ta.column_names)


def test_worker_killed_mid_sweep_loses_and_duplicates_nothing(tmp_path):
    from distributed import Client

    from orni.sweep.dask_exec import local_cluster

    sw = parse_sweep(map_raw(duration_s=12.0, n=(3, 1)), "map.yaml")     # 12 samples, ~0.2 s each
    ref = run_sweep(sw, tmp_path / "ref", jobs=1, report=False, progress=False)
    cluster = local_cluster(2)
    killed: dict = {}
    stop = threading.Event()
    try:
        addr = cluster.scheduler_address
        assert addr.startswith("tcp://127.0.0.1:")
        with Client(addr) as watch:
            watch.wait_for_workers(2)
            pids = watch.run(os.getpid)

            def kill_first_busy_worker():
                # as soon as a worker holds a task of the sweep: SIGKILL it (its nanny restarts it)
                while not stop.is_set() and not killed:
                    busy = {w: list(ks) for w, ks in watch.processing().items() if ks}
                    if busy:
                        w, keys = sorted(busy.items())[0]
                        os.kill(pids[w], signal.SIGKILL)
                        killed.update(worker=w, pid=pids[w], keys=keys)
                        return
                    time.sleep(0.005)

            th = threading.Thread(target=kill_first_busy_worker, daemon=True)
            th.start()
            try:
                s = run_sweep(sw, tmp_path / "dask", dask=addr, chunk_size=2, report=False, progress=False)
            finally:
                stop.set()
                th.join(timeout=10)
    finally:
        cluster.close()
    assert killed, "no task was in flight to kill"
    t = pq.read_table(s["paths"]["table"])
    samples = t.column("sample").to_pylist()
    assert samples == list(range(12))                               # nothing lost, nothing twice
    assert t.equals(pq.read_table(ref["paths"]["table"]))           # and equal to the local run
    assert len(store.chunk_files(tmp_path / "dask")) == 6
    lines = [json.loads(x) for x in (tmp_path / "dask" / "timing.jsonl").read_text().splitlines()]
    assert len(lines) == 6 and len({x["chunk"] for x in lines}) == 6  # each chunk taken once
    # the chunks that were on the killed worker came back from another process: Dask re-ran them
    rerun = [x for x in lines if any(x["chunk"] in k for k in killed["keys"])]
    assert rerun and all(x["pid"] != killed["pid"] for x in rerun)
    assert killed["pid"] not in {x["pid"] for x in lines}


def test_resume_completes_an_interrupted_sweep_without_rerunning_finished_chunks(tmp_path, venv_python):
    spec = write_spec(tmp_path, map_raw(duration_s=6.0, n=(3, 2)))       # 24 samples
    out = tmp_path / "out"
    cmd = [venv_python, "-m", "orni", "sweep", str(spec), "-o", str(out), "--jobs", "1", "--chunk-size", "1",
           "--no-report"]
    p = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        t_end = time.monotonic() + 120
        while time.monotonic() < t_end and len(store.chunk_files(out)) < 4 and p.poll() is None:
            time.sleep(0.02)
    finally:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
        p.wait(timeout=30)
    assert p.returncode == -signal.SIGKILL, "the sweep ended before it could be interrupted"
    before = {f.name: (f.stat().st_ino, f.stat().st_mtime_ns) for f in store.chunk_files(out)}
    n_before = len(before)
    assert 4 <= n_before < 24 and not (out / store.TABLE).exists()
    # without --resume: refused, one line
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "--resume" in r.stderr and r.stderr.count("\n") == 1, r.stderr
    r = subprocess.run(cmd + ["--resume", "--json"], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    s = json.loads(r.stdout)
    assert s["samples"] == 24 and s["samples_resumed"] == n_before and s["samples_run"] == 24 - n_before
    after = {f.name: (f.stat().st_ino, f.stat().st_mtime_ns) for f in store.chunk_files(out)}
    assert len(after) == 24 and all(after[k] == v for k, v in before.items())   # finished chunks untouched
    t = pq.read_table(out / store.TABLE)
    assert t.column("sample").to_pylist() == list(range(24))
    ref = run_sweep(parse_sweep(map_raw(duration_s=6.0, n=(3, 2)), str(spec)), tmp_path / "ref", jobs=1,
                    report=False, progress=False)
    assert t.equals(pq.read_table(ref["paths"]["table"]))
    # a changed spec does not mix into the directory
    raw = map_raw(duration_s=6.0, n=(3, 2))
    raw["set"]["scenario.duration_s"] = 5.0
    r = subprocess.run([venv_python, "-m", "orni", "sweep", str(write_spec(tmp_path, raw, "other.yaml")), "-o", str(out),
                        "--resume"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "other inputs" in r.stderr and r.stderr.count("\n") == 1, r.stderr


def _watch_sockets(pid: int, stop: threading.Event, seen: list) -> None:
    while not stop.is_set():
        for p in children(pid):
            seen.extend(sockets_of(p))
        time.sleep(0.05)


@pytest.mark.parametrize("executor", ["dask", "processes"])
def test_nothing_binds_off_loopback_while_a_sweep_runs(tmp_path, venv_python, executor):
    spec = write_spec(tmp_path, map_raw(duration_s=4.0, n=(3, 1)))
    extra = ["--dask", "local"] if executor == "dask" else []
    p = subprocess.Popen([venv_python, "-m", "orni", "sweep", str(spec), "-o", str(tmp_path / "out"), "--jobs", "2",
                          "--chunk-size", "1", "--no-report", "--json", *extra],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    stop, seen = threading.Event(), []
    th = threading.Thread(target=_watch_sockets, args=(p.pid, stop, seen), daemon=True)
    th.start()
    try:
        out, err = p.communicate(timeout=300)
    finally:
        stop.set()
        th.join(timeout=10)
        if p.poll() is None:
            p.kill()
    assert p.returncode == 0, err
    s = json.loads(out)
    assert s["samples"] == 12
    bad = sorted({str(x) for x in seen if not x.loopback or (x.state == "ESTAB" and not _is_loopback(x.remote))})
    assert bad == [], "sockets off loopback:\n" + "\n".join(bad)
    listen = {(x.local, x.port) for x in seen if x.state == "LISTEN"}
    if executor == "dask":
        # the scheduler, the nannies and the workers all listened -- on 127.0.0.1, and no dashboard
        assert len(listen) >= 5 and all(a == "127.0.0.1" for a, _ in listen), listen
        assert 8787 not in {port for _, port in listen}
        assert len({x.pid for x in seen if x.state == "LISTEN"}) >= 3       # driver (scheduler) + 2 workers
    else:
        assert listen == set()


def _is_loopback(addr: str) -> bool:
    import ipaddress

    return ipaddress.ip_address(addr).is_loopback


# ---------------------------------------------------------------------------------------------
def test_cli_progress_json_report_and_resume_of_a_finished_sweep(tmp_path, venv_python):
    spec = write_spec(tmp_path, map_raw(duration_s=2.0, n=(3, 2)))
    out = tmp_path / "out"
    r = subprocess.run([venv_python, "-m", "orni", "sweep", str(spec), "-o", str(out), "--jobs", "2", "--chunk-size", "4",
                        "--csv"], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    bar = r.stderr.split("\r")
    assert any("samples/s" in x and "s left" in x and "sim-s/s" in x for x in bar), r.stderr
    assert "24/24" in r.stderr and "samples" not in r.stdout.replace("24 samples", "")   # progress: stderr only
    out_lines = r.stdout.splitlines()                     # the results: stdout (issue 20)
    assert out_lines[0].startswith("sweep ") and "24 samples (24 run now, 0 from earlier chunks)" in out_lines[0], r.stdout
    assert f"  table  {out / 'results.parquet'}" in out_lines and f"  report {out / 'report.md'}" in out_lines, r.stdout
    for name in ("results.parquet", "results.csv", "samples.parquet", "report.md", "map_stability.png",
                 "map_abc_benefit.png", "sweep.json", "summary.json"):
        assert (out / name).is_file(), name
    csv_lines = (out / "results.csv").read_text().splitlines()
    assert len(csv_lines) == 25 and csv_lines[0].split(",")[:4] == ['"sample"', '"draw"', '"seed"', '"cm_alpha_scale"']
    # --resume of a finished sweep runs nothing and prints one JSON object
    r = subprocess.run([venv_python, "-m", "orni", "sweep", str(spec), "-o", str(out), "--resume", "--json"],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    s = json.loads(r.stdout)
    for k in ("samples", "sim_time_s_total", "wall_time_s", "paths"):
        assert k in s
    assert s["samples"] == 24 and s["samples_run"] == 0 and s["samples_resumed"] == 24
    t = pq.read_table(s["paths"]["table"])
    assert s["sim_time_s_total"] == pytest.approx(sum(t.column("sim_time_s").to_pylist()))
    assert Path(s["paths"]["report"]).is_file() and len(s["paths"]["figures"]) == 2


def test_report_numbers_come_from_the_table(tmp_path):
    sw = parse_sweep(map_raw(duration_s=2.0, n=(3, 2)), "map.yaml")
    s = run_sweep(sw, tmp_path, jobs=1, progress=False)
    t = pq.read_table(s["paths"]["table"])
    rows = t.to_pylist()
    a = analyse(sw, t)
    text = (tmp_path / "report.md").read_text()
    for g in a["groups"]:
        mine = [r for r in rows if r["controller_mode"] == g["mode"] and r["abc"] == g["abc"]]
        assert g["n"] == len(mine) == 6 and g["diverged"] == sum(r["diverged"] for r in mine)
        assert f"{g['label']} {6 - g['diverged']} of 6 points" in text
    m = a["map"]["abc"]["PI"]
    assert m["helps"] + m["hurts"] + m["neutral"] == m["both_fly"]
    assert "![map_stability](map_stability.png)" in text and "## Where the ABC helps" in text


def test_wilson_interval():
    lo, hi = wilson(0, 1000)
    assert lo == 0.0 and hi == pytest.approx(0.00383, abs=2e-5)
    lo, hi = wilson(50, 100)
    assert (lo, hi) == pytest.approx((0.4038, 0.5962), abs=1e-4)


def test_a_worker_with_other_config_files_refuses_the_chunk():
    from orni_sim.base.errors import ConfigError

    sw = parse_sweep(map_raw(), "map.yaml")
    sw.fingerprint = "0" * 16
    with pytest.raises(ConfigError, match="controller config files differ"):
        run_chunk(sw, np.array([0]), 1)


def test_guided_chunks_cover_every_pending_sample_once_and_shrink():
    """The default chunking (guided): every pending sample in exactly one chunk, in order, each chunk
    consecutive samples, the sizes non-increasing within a run of pending samples, at most the auto
    size and at least GUIDED_MIN_CHUNK but for a run's last chunk; explicit --chunk-size stays fixed."""
    full = np.arange(1600)
    size = auto_chunk_size(len(full), 2, 64)
    assert size == 100
    chunks = plan_chunks(full, size, guided_workers=2)
    sizes = [len(c.samples) for c in chunks]
    assert np.array_equal(np.concatenate([c.samples for c in chunks]), full)
    assert all(c.first == c.samples[0] and c.last == c.samples[-1] and np.all(np.diff(c.samples) == 1)
               for c in chunks)
    assert sizes[0] == 100 and max(sizes) == 100 and sizes == sorted(sizes, reverse=True)
    assert min(sizes[:-1]) == GUIDED_MIN_CHUNK and sizes[-1] <= GUIDED_MIN_CHUNK
    assert 20 < len(chunks) < 40                 # 16 fixed chunks of 100 before; the tail is small
    # a resumed sweep: gaps split the runs, nothing is lost or repeated
    pending = np.setdiff1d(full, np.arange(300, 700))
    got = np.concatenate([c.samples for c in plan_chunks(pending, size, guided_workers=2)])
    assert np.array_equal(got, pending)
    # an explicit chunk size: fixed chunks
    assert [len(c.samples) for c in plan_chunks(full, 100)] == [100] * 16
