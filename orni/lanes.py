"""Batch lanes: many closed-loop runs per call, for sweeps (``orni sweep``).

    from orni.lanes import run_lanes
    out = run_lanes([resolve_run("default"), ...], lanes_per_call=64)
    out[0].metrics["rms_tracking_error_radps"], out[0].diverged, out[0].sim_time_s

**This is the interim implementation** (issue 14, branch ``sweep``): it runs
``orni.episode.Episode(spec).run()`` for each spec, one after the other, so ``lanes_per_call`` only
groups the specs and changes nothing in the cost.  The compiled batch-lane engine (branch ``lanes``)
replaces this file at merge, with the same signature and the same result attributes; the sweep
(``orni.sweep``) and ``benchmarks/bench_sweep.py`` use nothing else.

Results, one per spec and in the order of ``specs``, each with ``metrics`` (the dict of
:func:`orni.metrics.compute_metrics`, as ``orni sim`` prints), ``diverged``, ``divergence_time_s``,
``sim_time_s`` (simulated time actually run, up to a divergence) and ``wall_time_s``.
``metrics_only=False`` also keeps each run's recorded ``series``.
"""
from __future__ import annotations

from dataclasses import dataclass, field

from orni.episode import Episode
from orni.runspec import RunSpec

#: which engine this module is (the compiled one says "compiled")
ENGINE = "interim: orni.episode.Episode per spec"


@dataclass
class LaneResult:
    metrics: dict
    diverged: bool
    divergence_time_s: "float | None"
    sim_time_s: float
    wall_time_s: float
    series: "dict | None" = field(default=None, repr=False)


def run_lanes(specs: "list[RunSpec]", *, lanes_per_call: int, metrics_only: bool = True) -> list:
    """Run every spec closed loop; one :class:`LaneResult` per spec, in order."""
    if isinstance(lanes_per_call, bool) or not isinstance(lanes_per_call, int) or lanes_per_call < 1:
        raise ValueError(f"lanes_per_call: must be an integer >= 1, got {lanes_per_call!r}")
    out = []
    for i in range(0, len(specs), lanes_per_call):
        for spec in specs[i:i + lanes_per_call]:
            r = Episode(spec).run()
            out.append(LaneResult(metrics=r.metrics, diverged=r.diverged, divergence_time_s=r.divergence_time_s,
                                  sim_time_s=r.sim_time_s, wall_time_s=r.wall_time_s,
                                  series=None if metrics_only else r.series))
    return out
