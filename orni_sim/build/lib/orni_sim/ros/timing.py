"""Wall-clock bookkeeping of a SIL node: state->command latency, real-time ticks, overruns.

No ROS: the plant node calls it with ``time.perf_counter()`` readings.  Latencies and tick times
spill to disk in 4096-row blocks (:class:`orni_sim.ros.wire.SpillRows`): memory stays flat.
"""
from __future__ import annotations

import time

import numpy as np

from orni_sim.ros.wire import SpillRows


def percentiles(x, ps=(50, 99)) -> dict:
    a = np.asarray(x, dtype=float)
    if a.size == 0:
        return {f"p{p}": None for p in ps}
    return {f"p{p}": float(np.percentile(a, p)) for p in ps}


class RunTiming:
    def __init__(self, spill_dir=None):
        self.pub_wall: dict = {}              # step -> wall time its state was published
        self.latency_s = SpillRows(1, spill_dir)
        self.tick_wall = SpillRows(1, spill_dir)
        self.overruns = 0
        self.overruns_wakeup = 0              # real time: ticks that began a full period late (scheduling)
        self.overruns_step = 0                # real time: steps whose own work ran past the next deadline
        self.t0 = self.t1 = None

    def start(self) -> None:
        self.t0 = time.perf_counter()

    def stop(self) -> None:
        self.t1 = time.perf_counter()

    def wall_s(self) -> float:
        if self.t0 is None:
            return 0.0
        return (self.t1 if self.t1 is not None else time.perf_counter()) - self.t0

    def published(self, step: int) -> None:
        self.pub_wall[step] = time.perf_counter()
        if len(self.pub_wall) > 4096:
            for s in sorted(self.pub_wall)[:2048]:
                del self.pub_wall[s]

    def answered(self, step: int, now: float) -> None:
        """The first answer to ``step`` arrived at ``now``."""
        t = self.pub_wall.get(step)
        if t is not None:
            self.latency_s.add(now - t)

    def tick(self, now: float, deadline: float, period_s: float) -> bool:
        """A real-time tick at ``now`` for ``deadline``; True if it began a full period late."""
        self.tick_wall.add(now)
        if now - deadline >= period_s:
            self.overruns += 1
            self.overruns_wakeup += 1
            return True
        return False

    def step_done(self, now: float, next_deadline: float) -> None:
        if now > next_deadline:
            self.overruns += 1
            self.overruns_step += 1

    def counters(self) -> dict:
        return {"step_overruns": self.overruns, "step_overruns_late_wakeup": self.overruns_wakeup,
                "step_overruns_past_deadline": self.overruns_step}

    def percentiles(self, period_s: float, steps: int) -> dict:
        wall = self.wall_s()
        out = {"latency_ms": {k: (v * 1e3 if v is not None else None)
                              for k, v in percentiles(self.latency_s.column(0)).items()}}
        if wall > 0 and steps:
            out["wall_per_step_ms"] = wall / steps * 1e3
        if len(self.tick_wall) > 2:
            jit = np.abs(np.diff(self.tick_wall.column(0)) - period_s)
            out["period_jitter_ms"] = {k: v * 1e3 for k, v in percentiles(jit).items()}
            out["period_jitter_ms"]["max"] = float(jit.max() * 1e3)
        return out

    def arrays(self) -> dict:
        out = {}
        if len(self.tick_wall):
            out["rt.tick_wall_s"] = self.tick_wall.column(0)
        if len(self.latency_s):
            out["rt.latency_s"] = self.latency_s.column(0)
        return out

    def close(self) -> None:
        self.tick_wall.close()
        self.latency_s.close()
