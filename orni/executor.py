"""The one local executor of batch work (the campaign's runs, the sweep's chunks) and its progress line.

    from orni.executor import Progress, run_tasks
    bar = Progress(len(tasks), "runs")
    for task, result in run_tasks(work, tasks, jobs=2):    # forked processes (in process for jobs 1)
        bar.step(1, result["sim_time_s"])

``run_tasks`` yields results as they finish.  On an error, Ctrl-C or a closed generator it drops the
queued tasks and stops the running ones at once (no orphan worker keeps the machine busy).  Workers are
forked, so what the parent computed before (a trim, compiled kernels) is theirs without a second cost.
"""
from __future__ import annotations

import concurrent.futures as cf
import math
import multiprocessing as mp
import sys
import time


def run_tasks(fn, tasks: list, jobs: int):
    """Yield ``(task, fn(task))`` as each finishes, on ``jobs`` forked processes (in process for 1)."""
    if jobs <= 1:
        for t in tasks:
            yield t, fn(t)
        return
    ex = cf.ProcessPoolExecutor(max_workers=jobs, mp_context=mp.get_context("fork"))
    futs = {ex.submit(fn, t): t for t in tasks}
    finished = False
    try:
        for f in cf.as_completed(futs):
            yield futs[f], f.result()
        finished = True
    finally:
        if finished:
            ex.shutdown(wait=True)
        else:   # an error, Ctrl-C or a closed generator: drop the queued tasks, stop the running ones now
            procs = list(getattr(ex, "_processes", {}).values())
            ex.shutdown(wait=False, cancel_futures=True)
            for p in procs:
                if p.is_alive():
                    p.terminate()
            for p in procs:
                p.join(timeout=5)


class Progress:
    """One terminal line on stderr: done / total, items per second, scenario-seconds per wall-second, time left."""

    def __init__(self, total: int, label: str = "", enabled: bool = True, *, done: int = 0, unit: str = "runs",
                 stream=None):
        self.total, self.done0, self.done, self.label, self.unit = total, done, done, label, unit
        self.sim = 0.0
        self.enabled = enabled
        self.stream = stream or sys.stderr
        self.t0 = time.perf_counter()
        self.last = ""
        self._draw()

    def step(self, n: int = 1, sim_s: float = 0.0, name: str = "") -> None:
        self.done += n
        self.sim += sim_s
        self.last = name
        self._draw()

    def _draw(self) -> None:
        if not self.enabled:
            return
        width = 28
        fill = int(width * self.done / max(1, self.total))
        el = time.perf_counter() - self.t0
        new = self.done - self.done0
        rate = new / el if el > 0 and new else 0.0
        left = (self.total - self.done) / rate if rate > 0 else float("nan")
        left_s = f"{left:5.0f} s left" if math.isfinite(left) else "    ? s left"
        self.stream.write(f"\r{self.label}[{'#' * fill}{'.' * (width - fill)}] {self.done}/{self.total} "
                          f"{el:6.1f} s  {rate:6.2f} {self.unit}/s  {self.sim / el if el > 0 else 0.0:7.1f} sim-s/s  "
                          f"{left_s}  {self.last[:28]:28s}")
        if self.done >= self.total:
            self.stream.write("\n")
        self.stream.flush()

    def close(self) -> None:
        if self.enabled and self.done < self.total:
            self.stream.write("\n")
            self.stream.flush()
