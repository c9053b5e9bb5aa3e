"""Run a sweep: chunks of samples on local processes or on Dask workers, each chunk written as it arrives.

    from orni.sweep.run import run_sweep
    summary = run_sweep("config/sweeps/cma_tail_grid.yaml", "out", jobs=2)             # local processes
    summary = run_sweep(sw, "out", dask="local", jobs=2)                               # a LocalCluster on 127.0.0.1
    summary = run_sweep(sw, "out", dask="tcp://10.0.0.5:8786", resume=True)           # an existing cluster

A chunk is a run of consecutive pending samples; a worker resolves each sample to its RunSpec
(:meth:`orni.sweep.spec.Sweep.resolve`) and runs them all with :func:`orni.lanes.run_lanes`
(``lanes_per_call`` lanes per call).  The driver writes each chunk's rows to
``DIR/chunks/part-<first>-<last>.parquet`` as soon as it arrives, so a crash loses at most the
chunks in flight; ``resume=True`` runs only the samples no chunk file holds.  When every sample is
in, the chunk files are merged into ``DIR/results.parquet`` (one row per sample: the sample, its
draw and seed, its parameters, the resolved controller mode and ABC switch, the simulated time and
every metric of ``orni sim``), and the figures and ``report.md`` are written (:mod:`orni.sweep.report`).
The table is a function of the spec and its seed alone: the same on 1 or N processes, locally or
on Dask, in one go or resumed (wall times are kept apart, in ``DIR/timing.jsonl``).
"""
from __future__ import annotations

import datetime as _dt
import functools
import json
import math
import os
import socket
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from orni import lanes
from orni.executor import Progress, run_tasks
from orni.sweep import store
from orni.sweep.dask_exec import DEFAULT_CONNECT_TIMEOUT_S, check_scheduler, run_on_dask  # distributed: on --dask
from orni.sweep.report import write_report  # matplotlib: only when figures are asked for
from orni.sweep.spec import Sweep, fingerprint, load_sweep
from orni_sim.base.errors import ConfigError, OrniError

DEFAULT_LANES_PER_CALL = 64
#: the scheduler address schemes --dask accepts (besides "local")
DASK_SCHEMES = ("tcp://", "tls://", "ucx://")
MAX_AUTO_CHUNK = 512
GUIDED_MIN_CHUNK = 16      # the smallest chunk of the default (guided) chunking


class SweepError(OrniError):
    """A chunk failed on a worker (not bad input): exit status 1."""
    exit_code = 1


@dataclass(frozen=True)
class Chunk:
    first: int
    last: int                   # inclusive
    samples: np.ndarray         # the sample indices (consecutive pending samples)

    @property
    def size(self) -> int:
        return len(self.samples)

    @property
    def key(self) -> str:
        return f"{self.first:09d}-{self.last:09d}"


# ---------------------------------------------------------------------------------------------
# the worker side
def run_chunk(sweep: Sweep, samples: np.ndarray, lanes_per_call: int) -> dict:
    """Resolve and run one chunk; the rows as columns (plain lists), with timing and who ran it."""
    t0 = time.perf_counter()
    own = fingerprint(sweep)
    if own != sweep.fingerprint:
        raise ConfigError(f"worker {socket.gethostname()}: its controller config files differ from the client's "
                          f"(fingerprint {own} != {sweep.fingerprint}): install the same orni on every worker")
    table = sweep.samples(samples)
    specs = [sweep.resolve(Sweep.sample_values(table, i)) for i in range(len(samples))]
    t1 = time.perf_counter()
    results = lanes.run_lanes(specs, lanes_per_call=lanes_per_call, metrics_only=True)
    t2 = time.perf_counter()
    cols: dict = {k: (v.tolist() if isinstance(v, np.ndarray) else list(v)) for k, v in table.items()}
    cols["controller_mode"] = [s.scenario["mode"] for s in specs]
    cols["abc"] = [bool(s.controller.config().adaptive_bias.enabled) if hasattr(s.controller.config(), "adaptive_bias")
                   else False for s in specs]
    cols["engine"] = [r.meta.get("engine", "") for r in results]
    cols["sim_time_s"] = [float(r.sim_time_s) for r in results]
    keys: list = []
    for r in results:
        for k in r.metrics:
            if k not in keys:
                keys.append(k)
    for k in keys:
        cols[k] = [_plain(r.metrics.get(k)) for r in results]
    cols["diverged"] = [bool(r.diverged) for r in results]
    cols["divergence_time_s"] = [None if r.divergence_time_s is None else float(r.divergence_time_s) for r in results]
    return {"columns": cols, "n": len(samples), "sim_time_s": float(sum(cols["sim_time_s"])),
            "resolve_s": t1 - t0, "lanes_s": t2 - t1, "wall_time_s": time.perf_counter() - t0,
            "lane_wall_time_s": float(sum(r.wall_time_s for r in results)),
            "host": socket.gethostname(), "pid": os.getpid()}


def _engines(table) -> dict:
    """{controller: how its lanes ran (compiled lane | python lane)} of a result table."""
    if "engine" not in table.column_names:
        return {}
    modes = table.column("controller_mode").to_pylist()
    return dict(sorted({m: e for m, e in zip(modes, table.column("engine").to_pylist())}.items()))


def _plain(v):
    if isinstance(v, np.generic):
        return v.item()
    return v


# ---------------------------------------------------------------------------------------------
def plan_chunks(pending: np.ndarray, chunk_size: int, guided_workers: int = 0) -> list:
    """Split the pending samples into chunks of at most ``chunk_size`` consecutive samples.

    ``guided_workers`` > 0 (the default chunking): the chunks shrink as the work left does (OpenMP's
    "guided" schedule): each holds about 1 / (4 workers) of the samples left, at most ``chunk_size``
    and at least ``GUIDED_MIN_CHUNK``, so the last chunks are small and no worker idles long at the
    end while another finishes a big one (the shipped grid's later samples cost more: PD, ABC on).
    """
    out = []
    if not len(pending):
        return out
    breaks = np.flatnonzero(np.diff(pending) != 1) + 1
    left = len(pending)
    for run in np.split(pending, breaks):
        i = 0
        while i < len(run):
            size = chunk_size
            if guided_workers > 0:
                size = max(min(chunk_size, GUIDED_MIN_CHUNK), min(chunk_size, math.ceil(left / (4 * guided_workers))))
            s = run[i:i + size]
            out.append(Chunk(int(s[0]), int(s[-1]), s))
            i += len(s)
            left -= len(s)
    return out


def auto_chunk_size(n_pending: int, workers: int, lanes_per_call: int) -> int:
    """About 8 chunks per worker (a killed worker or a crash loses little), at most 512 samples, and
    at least one lanes-per-call batch when there is enough work."""
    if n_pending <= 0:
        return 1
    per = math.ceil(n_pending / (8 * max(1, workers)))
    return int(max(1, min(MAX_AUTO_CHUNK, max(per, min(lanes_per_call, math.ceil(n_pending / max(1, workers)))))))


# ---------------------------------------------------------------------------------------------
def _executor_local(sweep: Sweep, chunks: list, jobs: int, lanes_per_call: int):
    """Yield (chunk, result) as chunks finish, on ``jobs`` forked processes (``orni.executor.run_tasks``,
    the campaign's executor too)."""
    yield from run_tasks(functools.partial(_run_chunk_task, sweep, lanes_per_call), chunks, jobs)


def _run_chunk_task(sweep: Sweep, lanes_per_call: int, chunk: Chunk) -> dict:
    return run_chunk(sweep, chunk.samples, lanes_per_call)


def run_sweep(spec, out_dir, *, jobs: "int | None" = None, dask: "str | None" = None, resume: bool = False,
              lanes_per_call: int = DEFAULT_LANES_PER_CALL, chunk_size: "int | None" = None, csv: bool = False,
              report: bool = True, progress: bool = True, on_chunk=None,
              dask_timeout_s: float = DEFAULT_CONNECT_TIMEOUT_S) -> dict:
    """Run (or complete, ``resume``) a sweep into ``out_dir``; the summary dict (also ``DIR/summary.json``).

    ``jobs``: local processes or LocalCluster workers (default: the CPUs); ``dask``: None (local
    processes), ``"local"`` (a ``distributed.LocalCluster`` on 127.0.0.1, no dashboard) or a
    scheduler address, which must answer as a Dask scheduler within ``dask_timeout_s``;
    ``on_chunk(chunk, result)``: called after each chunk file is written (tests).  On ``resume``, a
    damaged or partial chunk file is named on stderr, set aside and its samples run again."""
    sw = spec if isinstance(spec, Sweep) else load_sweep(spec)
    if jobs is not None and jobs < 1:
        raise ConfigError(f"--jobs: must be >= 1, got {jobs}")
    if isinstance(lanes_per_call, bool) or lanes_per_call < 1:
        raise ConfigError(f"--lanes-per-call: must be >= 1, got {lanes_per_call}")
    if chunk_size is not None and chunk_size < 1:
        raise ConfigError(f"--chunk-size: must be >= 1, got {chunk_size}")
    if dask is not None and dask != "local" and not str(dask).startswith(DASK_SCHEMES):
        raise ConfigError(f"--dask: {dask!r}: must be 'local' or a scheduler address such as tcp://HOST:8786")
    if not (dask_timeout_s > 0 and math.isfinite(dask_timeout_s)):
        raise ConfigError(f"--dask-timeout: must be a finite number of seconds > 0, got {dask_timeout_s}")
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise ConfigError(f"-o {out}: exists and is not a directory")
    jobs = jobs or os.cpu_count() or 1
    t_start = time.perf_counter()
    load0 = os.getloadavg()[0]

    man = store.read_manifest(out)
    n = sw.n_samples
    if man is not None:
        if man.get("fingerprint") != sw.fingerprint or man.get("samples") != n:
            raise ConfigError(f"-o {out}: holds sweep {man.get('name')!r} with other inputs (fingerprint "
                              f"{man.get('fingerprint')} != {sw.fingerprint}): choose another directory or delete it")
    if dask is not None and dask != "local":
        check_scheduler(dask, dask_timeout_s)      # a bounded connect: one line, before anything is written
    (out / store.CHUNKS).mkdir(parents=True, exist_ok=True)
    store.drop_partial(out)
    done, damaged = store.scan_chunks(out)
    if (len(done) or damaged) and not resume:
        bad = f" (and {len(damaged)} damaged chunk file{'s' if len(damaged) > 1 else ''})" if damaged else ""
        raise ConfigError(f"-o {out}: already holds {len(done)} of {n} samples of this sweep{bad}: add --resume to "
                          f"complete it, or choose another directory")
    for f, why in damaged:                          # run again, counted once: the file leaves the merge
        held = store.set_aside(out, f)
        print(f"orni sweep: {f}: damaged chunk file ({why}); moved to {held.parent}/, its samples run again",
              file=sys.stderr, flush=True)
    if resume and (out / store.TABLE).is_file():
        try:
            store.read_parquet(out / store.TABLE)
        except ValueError as exc:
            print(f"orni sweep: {out / store.TABLE}: damaged ({exc}); rebuilt from the chunk files", file=sys.stderr,
                  flush=True)
    if man is None:
        store.write_json(out / store.MANIFEST, {
            "name": sw.name, "description": sw.description, "spec_file": sw.source, "fingerprint": sw.fingerprint,
            "samples": n, "created": _dt.datetime.now().isoformat(timespec="seconds"), "spec": sw.raw,
            "summary": sw.summary()})
    if not (out / store.SAMPLES).is_file():
        store.write_atomic(store.columns_to_table(sw.samples()), out / store.SAMPLES)

    pending = np.setdiff1d(np.arange(n, dtype=np.int64), done)
    workers = jobs
    csize = chunk_size or auto_chunk_size(len(pending), workers, lanes_per_call)
    chunks = plan_chunks(pending, csize, guided_workers=0 if chunk_size else workers)
    executor = "processes" if dask is None else ("dask LocalCluster" if dask == "local" else f"dask {dask}")
    bar = Progress(n, f"sweep {sw.name} ", enabled=progress and len(chunks) > 0, done=len(done), unit="samples")
    timing = (out / "timing.jsonl").open("a", encoding="utf-8")
    run_sim = 0.0
    run_n = 0
    lane_wall = 0.0
    hosts: set = set()
    t_run = time.perf_counter()
    try:
        if chunks:
            gen = (_executor_local(sw, chunks, jobs, lanes_per_call) if dask is None
                   else _executor_dask(sw, chunks, dask, jobs, lanes_per_call, dask_timeout_s))
            for chunk, res in gen:
                table = store.columns_to_table(res["columns"])
                store.write_atomic(table, store.chunk_path(out, chunk.first, chunk.last))
                timing.write(json.dumps({"chunk": chunk.key, "samples": res["n"], "sim_time_s": res["sim_time_s"],
                                         "wall_time_s": res["wall_time_s"], "resolve_s": res["resolve_s"],
                                         "lanes_s": res["lanes_s"], "host": res["host"], "pid": res["pid"],
                                         "executor": executor}) + "\n")
                timing.flush()
                run_sim += res["sim_time_s"]
                run_n += res["n"]
                lane_wall += res["lane_wall_time_s"]
                hosts.add(f"{res['host']}:{res['pid']}")
                bar.step(res["n"], res["sim_time_s"])
                if on_chunk is not None:
                    on_chunk(chunk, res)
    finally:
        bar.close()
        timing.close()
    run_wall = time.perf_counter() - t_run

    table = store.merge(out, n)
    paths = {"table": str(store.write_atomic(table, out / store.TABLE)), "samples": str(out / store.SAMPLES),
             "manifest": str(out / store.MANIFEST), "chunks": str(out / store.CHUNKS), "timing": str(out / "timing.jsonl")}
    if csv:
        paths["csv"] = str(store.write_csv(table, out / store.CSV))
    if report:
        rep = write_report(sw, table, out)
        paths["report"] = rep["report"]
        paths["figures"] = rep["figures"]
    sim_total = float(np.nansum(table.column("sim_time_s").to_numpy(zero_copy_only=False)))
    wall = time.perf_counter() - t_start
    summary = {
        "sweep": sw.name, "spec_file": sw.source, "fingerprint": sw.fingerprint, "seed": sw.seed,
        "samples": n, "samples_run": run_n, "samples_resumed": int(len(done)), "chunks_run": len(chunks),
        "damaged_chunk_files": [f.name for f, _ in damaged],
        "chunk_size": csize, "lanes_per_call": lanes_per_call, "executor": executor, "jobs": jobs,
        "lane_engine": getattr(lanes, "ENGINE", "orni.lanes"),
        "engines": _engines(table),
        "sim_time_s_total": sim_total, "sim_time_s_run": run_sim, "wall_time_s": wall, "run_wall_time_s": run_wall,
        "scenario_s_per_wall_s": (run_sim / run_wall) if run_wall > 0 and run_n else None,
        "lane_cost_s": (lane_wall / run_n) if run_n else None,
        "workers": sorted(hosts), "load_avg_start": load0, "load_avg_end": os.getloadavg()[0],
        "diverged": int(np.sum(table.column("diverged").to_numpy(zero_copy_only=False))),
        "paths": paths,
    }
    summary["paths"]["summary"] = str(store.write_json(out / "summary.json", summary))
    return summary


def _executor_dask(sweep, chunks, address, jobs, lanes_per_call, timeout_s):
    yield from run_on_dask(sweep, chunks, address, jobs, lanes_per_call, run_chunk, timeout_s=timeout_s)
