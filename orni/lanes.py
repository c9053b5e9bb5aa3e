"""The lane engine: N closed-loop runs ("lanes") per call of ONE compiled loop (issue 14 part 4).

    from orni.lanes import run_lanes
    from orni.runspec import resolve_run
    from orni_sim.scenario import load_scenario
    specs = [resolve_run(load_scenario(n)) for n in ("pi_nominal", "pd_nominal")]   # list[RunSpec]
    results = run_lanes(specs, lanes_per_call=64)                     # list[RunResult]: metrics, no series
    results = run_lanes(specs, lanes_per_call=8, metrics_only=False)  # ... and every series (orni sim's)
    results[0].metrics, .diverged, .divergence_time_s, .sim_time_s, .wall_time_s

Each lane is a :class:`orni.runspec.RunSpec`: lanes may differ in any value of it (aircraft mass,
inertia, cg, tail limits, trim mode ...; controller mode, gains, adaptation, every option; failures;
pilot; duration; initial condition; physics step and substeps).  The per-step loop is
``orni.lane_kernels.run_lane`` (plant, controller, pilot, failure schedule, command gate and
divergence check, all compiled, every equation the one implementation in its kernel module); this
module packs the lanes, calls it, and computes ``orni.metrics.compute_metrics`` per lane in Python.
``orni sim`` / :func:`run_scenario` and every campaign run are one lane of it, so there is one loop; a lane is bit-identical to the SIL graph in lockstep (the controller
sees every value through its ROS field and back, as the mrac node does; tests/test_lanes.py).

Grouping: every per-lane value is a row of the call's arrays (the flight-model vectors zero-padded
to the widest lane, CSV pilot tables and failure lists padded, the series of all lanes in one
NaN-filled buffer at per-lane offsets), so lanes of any step size, substeps, duration or wing
sections share a call; ``specs`` are only cut into calls of ``lanes_per_call`` lanes (which bounds the
memory: a 30-s lane keeps 6001 x 41 float64 = 1.9 MiB of series, 0.56 MiB with ``metrics_only``).

``metrics_only`` (default, for sweeps: ``orni sweep`` runs through this): the kernel records only the
series ``compute_metrics`` reads (:data:`orni.metrics.METRIC_SERIES`), the metrics are the same values,
``series`` is ``{}``; ``metrics_only=False`` keeps every series (:func:`run_lane`, ``orni sim``).
``backend``: ``numba`` (compiled) or ``python`` (the same kernel code as plain Python, about 30x
slower); default ``$ORNI_BACKEND`` or numba (``orni_sim.model.backend``).

Per-lane ``wall_time_s``: its own packing and metrics time plus its share (by steps flown) of the
call's compiled time.
"""
from __future__ import annotations

import dataclasses
import math
import time

import numpy as np

from orni_sim.base.errors import ConfigError, OrniError
from orni_sim.base.schema import as_mapping
from orni_sim.model.aircraft import resolve_aircraft
from orni_sim.model.backend import resolve_backend, warm_up as physics_warm_up
from orni_sim.ros import frames
from orni_sim.scenario import DIVERGENCE_LIMITS, divergence_limit_values, divergence_message, initial_state_of

from orni_control.core.adaptive_bias import AdaptiveBiasCorrector
from orni_control.core.lateral import LateralPI
from orni_control.core.controller import controller_input_from_model, input_from_array, status_array
from orni_control.core.registry import engine_of
from orni_control.core.pid import PDController, PIController
from orni_control.core.pilot import TimeSeries
from orni_control.core.reference_model import ReferenceModel

from orni import lane_kernels as LK
from orni.metrics import METRIC_SERIES, compute_metrics
from orni.results import SERIES_UNITS, RunResult
from orni.runspec import resolve_run

SERIES_KEYS = tuple(SERIES_UNITS)
#: which engine this module is (``orni sweep`` and benchmarks/bench_sweep.py record it)
ENGINE = "compiled: orni.lane_kernels.run_lanes (numba; the same code as plain Python without it)"
#: how a lane ran (``RunResult.meta["engine"]``): its controller's compiled step in the compiled loop, or
#: a controller without one as a Python lane (the same loop as plain Python, the flight model compiled)
ENGINES = {"compiled": "compiled lane", "python": "python lane"}
assert len(SERIES_KEYS) == LK.N_SERIES, "orni.lane_kernels._record must follow SERIES_UNITS"

DEFAULT_LANES_PER_CALL = 64


class _Lane:
    """One lane packed for the kernel, and what its RunResult needs."""

    __slots__ = ("spec", "lf", "P", "Pc", "cp", "cs", "x0", "pp", "tab", "fail", "n_rows", "window", "meta",
                 "aircraft", "control_dt_s", "prep_s", "ctrl", "engine")


def _aircraft_of(spec, cache: dict, aircraft=None):
    if spec.plant.aircraft_overrides != spec.controller.aircraft_overrides or \
            spec.plant.aircraft_source != spec.controller.aircraft_source:
        raise ValueError("run spec: the plant and the controller name different aircraft")
    if aircraft is not None:
        return aircraft
    key = (spec.plant.aircraft_source, spec.plant.aircraft_overrides)
    ac = cache.get(key)
    if ac is None:
        ac = cache[key] = resolve_aircraft(spec.plant.aircraft_source, dict(spec.plant.aircraft_overrides))
    return ac


def pack_lane(spec, aircraft=None, cache: "dict | None" = None, divergence_limits: "dict | None" = None) -> _Lane:
    """A RunSpec as the lane kernel takes it: the plant at its initial state (trim or explicit, as the
    plant node starts it), the controller as the mrac node builds it, the pilot as the pilot node does."""
    t0 = time.perf_counter()
    cache = {} if cache is None else cache
    ac = _aircraft_of(spec, cache, aircraft)
    n = spec.plant.n_steps
    if n is None:
        raise ConfigError(f"{spec.name}: 'duration_s': a batch run needs a duration > 0")
    plant = spec.plant.build_plant(ac)
    out0 = plant.reset(initial_state_of(plant, spec.plant.initial_condition))
    ctrl = spec.controller.build(ac)
    engine = engine_of(type(ctrl))
    if engine == "compiled":
        cp, cs, Pc = ctrl.kernel_arrays()
    else:                          # a Python lane: the controller object steps itself (no arrays of its own)
        cp, cs, Pc = np.zeros(1), np.zeros(1), np.zeros(1)
    pilot = spec.pilot.build()
    pp, tab = pilot.kernel_args()
    tp = ac.tail
    lim = divergence_limit_values(DIVERGENCE_LIMITS if divergence_limits is None else divergence_limits)
    lf = np.zeros(LK.N_LF)
    lf[LK.LF_DT], lf[LK.LF_SUBSTEPS], lf[LK.LF_CDT] = plant.dt, plant.substeps, plant.control_dt_s
    lf[LK.LF_OMEGA] = LK.TWO_PI * plant.flap_freq_hz            # exactly Plant._params
    lf[LK.LF_FLAP_HZ] = plant.flap_freq_hz
    lf[LK.LF_NSTEPS] = n
    lf[LK.LF_T0], lf[LK.LF_IT0], lf[LK.LF_ROLL0] = out0.t_s, out0.tail_pitch_rad, out0.tail_roll_rad
    lf[LK.LF_PITCH_MIN], lf[LK.LF_PITCH_MAX], lf[LK.LF_ROLL_LIMIT] = tp.pitch_min_rad, tp.pitch_max_rad, tp.roll_limit_rad
    fails = sorted(spec.plant.failures, key=lambda f: f.t_s)      # FailureSchedule's order
    lf[LK.LF_NFAIL] = len(fails)
    lf[LK.LF_STOP_ON_DIVERGENCE] = 1.0
    lf[LK.LF_LOCATE_STALL] = 1.0 if plant.dyn.locate_stall else 0.0
    lf[LK.LF_DIV_ALPHA:LK.LF_DIV_VMAX + 1] = lim
    lane = _Lane()
    lane.spec = spec
    lane.lf = lf
    lane.P = plant.dyn.P
    lane.Pc = Pc
    lane.cp, lane.cs = cp, cs
    lane.x0 = plant.state_vector
    lane.pp, lane.tab = pp, tab
    nan = math.nan
    lane.fail = np.array([[f.t_s, nan if f.cm_alpha_scale is None else f.cm_alpha_scale,
                           nan if f.tail_effectiveness is None else f.tail_effectiveness] for f in fails],
                         dtype=np.float64).reshape(len(fails), 3)
    lane.n_rows = n + 1
    lane.window = pilot.window_s()
    lane.ctrl = ctrl
    lane.engine = engine
    lane.meta = {"controller": as_mapping(ctrl.config), "pilot_window_s": list(lane.window),
                 "engine": ENGINES[engine]}
    lane.aircraft = ac
    lane.control_dt_s = plant.control_dt_s
    lane.prep_s = time.perf_counter() - t0
    return lane


def _stack(arrs, width=None) -> np.ndarray:
    """Rows of equal length (1-D arrays zero-padded to the widest)."""
    w = max(len(a) for a in arrs) if width is None else width
    out = np.zeros((len(arrs), w))
    for i, a in enumerate(arrs):
        out[i, :len(a)] = a
    return out


def _column_map(keys) -> np.ndarray:
    col = np.full(LK.N_SERIES, -1, dtype=np.int64)
    for c, k in enumerate(keys):
        col[SERIES_KEYS.index(k)] = c
    return col


def _python_step(ctrl):
    """A Python controller as the loop's ``step``: the INPUT array in, the STATUS array out (by name)."""
    def step(cp, cs, Pc, inp, q_cmd_radps, st):
        status_array(ctrl.update(input_from_array(inp), q_cmd_radps).status, st)
    return step


def _call(lanes: list, keys: tuple, backend: str, buffer: "np.ndarray | None" = None) -> tuple:
    """One call of the loop over ``lanes`` (one controller step function): (rows, row0, res, kernel wall
    time).  ``buffer``: a (rows x len(keys)) array to record into when it is large enough (reused across
    calls: no fresh pages)."""
    n = len(lanes)
    ntab = max(ln.tab.shape[1] for ln in lanes)
    tab = np.zeros((n, 2, ntab))
    for i, ln in enumerate(lanes):
        tab[i, :, :ln.tab.shape[1]] = ln.tab
    nf = max(1, max(len(ln.fail) for ln in lanes))
    fail = np.full((n, nf, 3), math.nan)
    for i, ln in enumerate(lanes):
        fail[i, :len(ln.fail)] = ln.fail
    row0 = np.zeros(n, dtype=np.int64)
    total = 0
    for i, ln in enumerate(lanes):
        row0[i] = total
        total += ln.n_rows
    if buffer is not None and buffer.shape[0] >= total and buffer.shape[1] == len(keys):
        rows = buffer[:total]
    else:
        rows = np.empty((total, len(keys)))
    res = np.zeros((n, LK.N_LR))
    cs = _stack([ln.cs for ln in lanes])
    args = (_stack([ln.lf for ln in lanes]), _stack([ln.P for ln in lanes]), _stack([ln.Pc for ln in lanes]),
            _stack([ln.cp for ln in lanes]), cs, _stack([ln.x0 for ln in lanes]), _stack([ln.pp for ln in lanes]),
            tab, fail, _column_map(keys), rows, row0, res)
    if lanes[0].engine == "compiled":
        K = LK.kernels(backend)
        step = type(lanes[0].ctrl).step_function(backend)
    else:
        K = LK.python_lanes() if backend == "numba" else LK.kernels(backend)
        step = _python_step(lanes[0].ctrl)
    t0 = time.perf_counter()
    K.run_lanes(step, *args)
    return rows, row0, res, time.perf_counter() - t0


def _groups(lanes: list, lanes_per_call: int) -> list:
    """The lanes cut into calls: compiled lanes of one controller step together (``lanes_per_call`` at
    most), a Python lane alone (its controller object is the step)."""
    calls, open_ = [], {}
    for ln in lanes:
        if ln.engine != "compiled":
            calls.append([ln])
            continue
        key = type(ln.ctrl).step_function_key()
        cur = open_.get(key)
        if cur is None or len(cur) >= lanes_per_call:
            cur = open_[key] = []
            calls.append(cur)
        cur.append(ln)
    return calls


def _reason(lane: _Lane, res: np.ndarray, backend: str) -> str:
    end = int(res[LK.LR_END])
    if end == LK.END_DIVERGENCE:
        return divergence_message(int(res[LK.LR_DIV_CODE]))
    if end == LK.END_BAD_COMMAND:
        # the plant's own refusal of that command (Plant.step), word for word
        plant = lane.spec.plant.build_plant(lane.aircraft)
        try:
            plant.step(float(res[LK.LR_BAD_IT]), float(res[LK.LR_BAD_ROLL]))
        except OrniError as exc:
            return f"plant: {exc}"
        return "plant: tail command refused"
    if end == LK.END_PLANT_ERROR:
        return f"plant: error in the flight-model step ({backend} kernels)"
    return ""


def run_lanes(specs, *, lanes_per_call: int = DEFAULT_LANES_PER_CALL, metrics_only: bool = True,
              backend: "str | None" = None, aircraft=None) -> list:
    """Run every RunSpec of ``specs`` as a lane; returns their RunResults in the same order.

    ``lanes_per_call``: lanes per compiled call (>= 1); ``metrics_only``: keep no series (the default; see
    the module docstring); ``backend``: numba | python; ``aircraft``: one already built Aircraft for every lane
    (a campaign variant's), else each spec's own (built once per distinct aircraft).
    """
    specs = list(specs)
    if isinstance(lanes_per_call, bool) or not isinstance(lanes_per_call, int) or lanes_per_call < 1:
        raise ConfigError(f"lanes_per_call: must be an integer >= 1, got {lanes_per_call!r}")
    b = resolve_backend(backend)
    keys = tuple(METRIC_SERIES) if metrics_only else SERIES_KEYS
    cache: dict = {}
    done: dict = {}
    buffer = None
    for c0 in range(0, len(specs), lanes_per_call):
        packed = [pack_lane(s, aircraft, cache) for s in specs[c0:c0 + lanes_per_call]]
        index = {id(ln): c0 + i for i, ln in enumerate(packed)}
        for lanes in _groups(packed, lanes_per_call):
            rows, row0, res, kwall = _call(lanes, keys, b, buffer)
            if buffer is None or rows.shape[0] > buffer.shape[0]:
                buffer = rows.base if rows.base is not None else rows
            flown = max(1.0, float(res[:, LK.LR_ROWS].sum()))
            for i, ln in enumerate(lanes):
                done[index[id(ln)]] = _result(ln, rows[row0[i]:row0[i] + ln.n_rows], res[i], keys, b,
                                              kwall * float(res[i, LK.LR_ROWS]) / flown, metrics_only)
    return [done[i] for i in range(len(specs))]


def _result(ln: _Lane, block: np.ndarray, r: np.ndarray, keys: tuple, backend: str, kernel_share_s: float,
            metrics_only: bool) -> RunResult:
    t0 = time.perf_counter()
    series = {k: block[:, j].copy() for j, k in enumerate(keys)}
    end = int(r[LK.LR_END])
    diverged = end != LK.END_SCENARIO
    div_t = float(r[LK.LR_DIV_T]) if diverged else None
    metrics = compute_metrics(series, doublet_window_s=ln.window, diverged=diverged, divergence_time_s=div_t)
    meta = dict(ln.meta)
    meta["commands_rejected"] = int(r[LK.LR_REJECTED])
    # the parts of wall_time_s: set-up (packing, trim), the compiled loop's stepping (this lane's share;
    # a first call in a process also loads the kernels from the numba cache: see load_kernels), metrics
    meta["wall_s"] = {"setup_s": ln.prep_s, "stepping_s": kernel_share_s, "metrics_s": time.perf_counter() - t0}
    wall = ln.prep_s + kernel_share_s + (time.perf_counter() - t0)
    return RunResult(scenario=dict(ln.spec.scenario), series={} if metrics_only else series,
                     metrics=metrics, diverged=diverged, divergence_time_s=div_t,
                     divergence_reason=_reason(ln, r, backend), wall_time_s=wall,
                     sim_time_s=float(r[LK.LR_T_LAST] - ln.lf[LK.LF_T0]), control_dt_s=ln.control_dt_s,
                     meta=meta)


def run_lane(spec, *, backend: "str | None" = None, aircraft=None, metrics_only: bool = False) -> RunResult:
    """One RunSpec as one lane, every series kept (``orni sim``, each campaign run)."""
    return run_lanes([spec], lanes_per_call=1, metrics_only=metrics_only, backend=backend, aircraft=aircraft)[0]


def run_scenario(scenario, **overrides) -> RunResult:
    """Resolve a scenario (name, path or Scenario; ``overrides``: see ``orni.runspec.resolve_run``) and run
    it as one lane: the closed loop in one process, bit-identical to the lockstep SIL graph."""
    return run_lane(resolve_run(scenario, **overrides))


def load_kernels(spec, aircraft=None) -> float:
    """Load (warm numba cache) or compile (cold) the lane loop for ``spec``'s controller by running a 0.01-s
    copy of it; returns the wall time (s).  After it, a run of ``spec`` times its stepping alone (``orni sim``
    reports the two apart: the load is paid once per process, not per simulated second)."""
    t = time.perf_counter()
    short = dataclasses.replace(spec, plant=dataclasses.replace(spec.plant, duration_s=0.01),
                                pilot=dataclasses.replace(spec.pilot, duration_s=0.01))
    run_lanes([short], aircraft=aircraft)
    return time.perf_counter() - t


def warm_up() -> dict:
    """Compile (cold cache) or load (warm cache) the controller, pilot and lane kernels, with the argument
    types every caller passes (the classes of orni_control.core, the mrac / pilot nodes, the lane loop);
    returns timings in s.  ``python -m orni.lanes`` (the bootstrap runs it once after the flight model's
    ``python -m orni_sim.model.backend``)."""
    times = {}
    t0 = time.perf_counter()
    if resolve_backend("numba") != "numba":
        return {"backend": "python", "total_s": 0.0}
    times["physics_s"] = physics_warm_up()["total_s"]
    t = time.perf_counter()
    ReferenceModel(8.0, 0.005).update(0.1)
    PIController(1.0, 1.0, 0.005).update(0.1)
    PDController(1.0, 1.0, 0.005, "difference", 5.0).update(0.1, 0.0, 0.0)
    AdaptiveBiasCorrector(0.02, 0.005).adapt(0.1, 1)
    LateralPI(1.0, 1.0, 0.005, 0.5).update(0.01, 0.0)
    TimeSeries([0.0, 1.0], [0.0, 1.0]).command(0.5)
    spec = resolve_run("default")
    ac = spec.plant.aircraft()
    ctrl = spec.controller.build(ac)
    out = spec.plant.build_plant(ac).reset()
    inp = controller_input_from_model(frames.controller_view(out))
    ctrl.update(inp, spec.pilot.build().command(0.0))
    ctrl.inverse.pitch_inertia_terms(0.1, 0.0, 0.0, 0.0, 0.0)
    ctrl.inverse.solve(inp, 0.0, 0.1)
    times["controller_s"] = time.perf_counter() - t
    times["lanes_s"] = load_kernels(spec, aircraft=ac)
    times["total_s"] = time.perf_counter() - t0
    return {"backend": "numba", **times}


def main(argv=None) -> int:
    """``python -m orni.lanes``: compile / load the controller, pilot and lane kernels; print the timings."""
    d = warm_up()
    print(" ".join(f"{k}={v:.3f}" if isinstance(v, float) else f"{k}={v}" for k, v in d.items()))
    return 0 if d["backend"] == "numba" else 1


if __name__ == "__main__":
    raise SystemExit(main())
