"""Benchmark: the lane engine (orni.lanes) -- closed-loop step cost and batch throughput.

    python benchmarks/bench_lanes.py [--json] [--quick] [--lanes-per-call 1,8,64,512] [--jobs 1,2]

Prints, with the machine's load average at the start and end of each figure:

1. **closed-loop lane step** (us per control step of the 30-s default scenario in the compiled lane loop:
   plant + controller + pilot + failures + gate + divergence + recording) against the **open-loop model
   step** on the SAME trajectory (the applied commands replayed through the flight model alone): the
   compiled ``step_eval`` in a compiled loop (the physics floor of the plant) and ``Plant.step`` (the
   Python API of the open-loop run, benchmarks/bench_model.py).  Target: closed <= 1.3 x open.
2. **throughput** in scenario-seconds per wall-second (simulated time actually flown / wall time,
   packing and metrics included) against lanes per call (1, 8, 64, 512), metrics-only, on the thesis
   matrix (the 24 PI/PD x case x ABC runs + the open loop, 30 s each, cycled), in 1 and 2 processes.
   Target on this 2-core machine: >= 1000 scenario-s per wall-s with 2 processes.
3. **where the time goes**: the compiled pieces timed alone (wing evaluation, stall margins, derivative,
   RK4 step, output evaluation, MRAC step, controller view + recording), how many of each a control step
   needs (counted on the kernels' plain-Python form over the same trajectory), and the floating-point
   work per step (arithmetic operations and libm calls executed, counted by tracing the plain form):
   the physical floor.

``throughput(specs, lanes_per_call=, jobs=)`` is importable (the sweep benchmark calls it):
scenario-s per wall-s of ``orni.lanes.run_lanes`` over ``specs`` split across ``jobs`` forked processes.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import math
import multiprocessing as mp
import os
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
for _p in (ROOT, ROOT / "orni_sim", ROOT / "orni_control"):
    if str(_p) not in sys.path:
        sys.path.insert(0, str(_p))

import numpy as np  # noqa: E402

from orni_sim.ros.env import ensure_ros_env  # noqa: E402

ensure_ros_env()

from numba import njit  # noqa: E402

from orni_sim.model import kernels as SK  # noqa: E402
from orni_sim.model.backend import kernels as physics_kernels  # noqa: E402
from orni_sim.model.plant import Plant  # noqa: E402

from orni_control.core import kernels as CK  # noqa: E402

from orni import lane_kernels as LK  # noqa: E402
from orni import lanes as L  # noqa: E402
from orni.campaign import matrix_scenarios  # noqa: E402
from orni.runspec import resolve_run  # noqa: E402


def load() -> float:
    return os.getloadavg()[0]


# ------------------------------------------------------------------ compiled timing loops
@njit(cache=True)
def _replay(P, x0, dt, nsub, cmds, om, lo, wc):
    """The flight model alone over a recorded command sequence (open loop): n control steps, as the lane
    and ``Plant.step`` run it (``step_eval_cached``; ``wc`` zeroed by the caller)."""
    x = x0.copy()
    for k in range(cmds.shape[0]):
        x = SK.step_eval_cached(P, x, dt, nsub, (cmds[k, 0], cmds[k, 1], cmds[k, 2], cmds[k, 3], om), True, lo, wc)
    return x


@njit(cache=True)
def _wing_loop(P, U, alpha, om, q, n, dL, dT, mask):
    acc = 0.0
    for i in range(n):
        ph = 0.37 * i
        r = SK.wing_loads(P, U, alpha, math.cos(ph), math.sin(ph), om, q, mask, 0.0, dL, dT, dL[0:0], 0.0, 0.0,
                          0.0)
        acc += r[0]
    return acc


@njit(cache=True)
def _margin_loop(P, U, alpha, om, q, n, out):
    for i in range(n):
        SK.stall_margin(P, U, alpha, 0.37 * i, om, q, out)
    return out[0]


@njit(cache=True)
def _deriv_loop(P, x, par, n, dL, dT, xd, lo, mask):
    for i in range(n):
        SK.deriv(P, x, par, mask, 0.0, dL, dT, xd, lo)
    return xd[0]


@njit(cache=True)
def _evaluate_loop(P, x, par, n, lo):
    for i in range(n):
        SK.evaluate(P, x, par, lo)
    return lo[0]


@njit(cache=True)
def _mrac_loop(cp, cs, Pc, inp, n, st):
    for i in range(n):
        CK.mrac_step(cp, cs, Pc, inp, 0.1 if i % 400 < 200 else -0.1, st)
    return st[0]


@njit(cache=True)
def _view_record_loop(x, lo, n, inp, rows, col, st):
    euler = np.empty(3)
    for i in range(n):
        euler[0], euler[1], euler[2] = SK.quat_to_euler(x[3], x[4], x[5], x[6])
        LK._view(x, lo, euler, i, 0.005 * i, 3.24, 0.1, 0.0, inp)
        LK._record(rows, i % rows.shape[0], col, 0.005 * i, x, lo, euler, 0.1, 0.0, st, 1.0, 1.0)
    return rows[0, 0]


def _best(fn, repeats=5):
    """Minimum wall time of fn() over repeats (the least disturbed by the other jobs on the machine)."""
    best = math.inf
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t)
    return best


# ------------------------------------------------------------------ 1. step cost
def step_cost(scenario: str = "default", repeats: int = 5) -> dict:
    l0 = load()
    spec = resolve_run(scenario)
    ac = spec.plant.aircraft()
    res = L.run_lanes([spec], aircraft=ac, metrics_only=False)[0]   # warm (and the series to replay)
    lane = L.pack_lane(spec, aircraft=ac)
    n = lane.n_rows - 1
    s = res.series
    cmds = np.ascontiguousarray(np.stack([s["tail_pitch_rad"][1:], s["tail_roll_rad"][1:],
                                          s["cm_alpha_scale"][:-1], s["tail_effectiveness"][:-1]], axis=1))
    lf = lane.lf
    lo = np.empty(SK.N_OUT)
    # (the wing cache is checked bit for bit against each state, so one array serves every replay)
    wc = np.zeros(SK.wing_cache_size(int(lane.P[SK.I_N])))
    args = (lane.P, lane.x0, lf[LK.LF_DT], int(lf[LK.LF_SUBSTEPS]), cmds, lf[LK.LF_OMEGA], lo, wc)
    xe = _replay(*args)
    same = bool(xe[11] == s["q_radps"][-1] and xe[7] == s["u_fts"][-1] and xe[2] == s["z_ned_ft"][-1])
    # interleaved (lane, replay, lane, replay, ...): the machine's load moves both alike; best of each
    tl, to = [], []
    for _ in range(repeats):
        tl.append(L._call([lane], L.SERIES_KEYS, "numba")[3])      # the compiled call alone
        to.append(_best(lambda: _replay(*args), 1))
    t_lane, t_open = min(tl), min(to)
    # Plant.step (the Python API) over the same commands
    plant = spec.plant.build_plant(ac)

    def py_open():
        plant.reset()
        for k in range(n):
            plant.set_failures(cmds[k, 2], cmds[k, 3])
            plant.step(cmds[k, 0], cmds[k, 1])
    t_plant = _best(py_open, max(2, repeats // 2))
    # the Python loop the lanes replaced, for scale: Plant.step + frames view + MRAC.update (compiled)
    from orni_sim.ros import frames
    from orni_control.core.controller import controller_input_from_model

    def py_closed():
        ps = spec.plant.episode(spec.plant.build_plant(ac))
        ctrl = spec.controller.build(ac)
        pilot = spec.pilot.build()
        for k in range(n):
            out = ps.begin_step()
            cmd = ctrl.update(controller_input_from_model(frames.controller_view(out)), pilot.command(out.t_s))
            ps.advance(cmd.tail_pitch_rad, cmd.tail_roll_rad)
    t_pyloop = _best(py_closed, 2)
    us = lambda t: 1e6 * t / n  # noqa: E731
    return {"scenario": scenario, "steps": n, "same_trajectory": same,
            "closed_loop_lane_us_per_step": us(t_lane), "open_loop_step_eval_us_per_step": us(t_open),
            "open_loop_plant_step_us_per_step": us(t_plant), "python_loop_us_per_step": us(t_pyloop),
            "ratio_closed_to_open_step_eval": t_lane / t_open, "ratio_closed_to_open_plant_step": t_lane / t_plant,
            "closed_loop_lane_us_per_step_median": us(float(np.median(tl))),
            "open_loop_step_eval_us_per_step_median": us(float(np.median(to))),
            "ratio_closed_to_open_step_eval_median": float(np.median(tl)) / float(np.median(to)),
            "target_ratio": 1.3, "load_start": l0, "load_end": load()}


# ------------------------------------------------------------------ 2. throughput
def _grid(n: int, duration_s: float = 30.0) -> list:
    base = [resolve_run(name) for name in matrix_scenarios()]
    out = []
    for i in range(n):
        sp = base[i % len(base)]
        if duration_s != sp.plant.duration_s:
            sp = dataclasses.replace(sp, plant=dataclasses.replace(sp.plant, duration_s=duration_s),
                                     pilot=dataclasses.replace(sp.pilot, duration_s=duration_s))
        out.append(sp)
    return out


def _throughput_worker(args):
    specs, lpc, metrics_only = args
    t = time.perf_counter()
    rs = L.run_lanes(specs, lanes_per_call=lpc, metrics_only=metrics_only)
    return (time.perf_counter() - t, sum(r.sim_time_s for r in rs), sum(1 for r in rs if r.diverged),
            sum(s.plant.duration_s for s in specs))


def throughput(specs, *, lanes_per_call: int = 64, jobs: int = 1, metrics_only: bool = True) -> dict:
    """Scenario-seconds per wall-second of ``orni.lanes.run_lanes`` over ``specs``, split evenly across
    ``jobs`` forked processes (each runs its share with ``lanes_per_call``); the wall time is the whole,
    fork to the last result.  Returns the figures and the load average before / after."""
    specs = list(specs)
    l0 = load()
    parts = [specs[i::jobs] for i in range(jobs)]
    t = time.perf_counter()
    if jobs == 1:
        got = [_throughput_worker((parts[0], lanes_per_call, metrics_only))]
    else:
        with mp.get_context("fork").Pool(jobs) as pool:
            got = pool.map(_throughput_worker, [(p, lanes_per_call, metrics_only) for p in parts])
    wall = time.perf_counter() - t
    flown = sum(g[1] for g in got)
    return {"lanes": len(specs), "jobs": jobs, "lanes_per_call": lanes_per_call, "wall_s": wall,
            "scenario_s_flown": flown, "scenario_s_nominal": sum(g[3] for g in got),
            "diverged_lanes": sum(g[2] for g in got), "scenario_s_per_wall_s": flown / wall,
            "load_start": l0, "load_end": load()}


# ------------------------------------------------------------------ 3. where the time goes
def pieces(repeats: int = 5, n: int = 20000) -> dict:
    """Each compiled piece timed alone (us per call)."""
    ac = resolve_run("default").plant.aircraft()
    plant = Plant(ac)
    out = plant.reset()
    P = plant.dyn.P
    x = plant.state_vector
    om = 2 * math.pi * plant.flap_freq_hz
    par = (float(plant.trim.it_rad), 0.0, 0.5, 1.0, om)
    nsec = ac.wing.n_sections
    dL, dT, mask = np.empty(nsec), np.empty(nsec), np.zeros(nsec, dtype=np.bool_)
    xd, lo = np.empty(14), np.empty(SK.N_OUT)
    U, alpha = out.airspeed_fts, out.alpha_rad
    spec = resolve_run("default")
    ctrl = spec.controller.build(ac)
    cp, cs, Pc = ctrl.kernel_arrays()
    from orni_sim.ros import frames
    from orni_control.core.controller import controller_input_from_model, pack_input

    inp = pack_input(controller_input_from_model(frames.controller_view(out)))
    st = np.zeros(CK.N_ST)
    rows = np.zeros((64, LK.N_SERIES))
    col = np.arange(LK.N_SERIES, dtype=np.int64)
    xs = x.copy()
    SK.evaluate(P, xs, par, lo)
    fns = {
        "wing_loads (one wing, one instant)": lambda: _wing_loop(P, U, alpha, om, 0.0, n, dL, dT, mask),
        "stall_margin (12 sections)": lambda: _margin_loop(P, U, alpha, om, 0.0, n, dL),
        "deriv (loads + accelerations)": lambda: _deriv_loop(P, x, par, n, dL, dT, xd, lo, mask),
        "evaluate (outputs)": lambda: _evaluate_loop(P, x, par, n, lo),
        "mrac_step (controller)": lambda: _mrac_loop(cp, cs, Pc, inp, n, st),
        "view + record (lane bookkeeping)": lambda: _view_record_loop(xs, lo, n, inp, rows, col, st),
    }
    out_us = {}
    for name, fn in fns.items():
        fn()
        out_us[name] = 1e6 * _best(fn, repeats) / n
    return out_us


@njit(cache=True)
def _libm_mix(n, nsin, nsqrt, npow, nasin, natan2, nlog):
    """The libm calls of n control steps (the per-step counts of ``counts``), on varying arguments."""
    acc = 0.0
    x = 0.1
    for _ in range(n):
        for i in range(nsin):
            x = x + 1e-3
            acc += math.sin(x) + math.cos(x)
        for i in range(nsqrt):
            acc += math.sqrt(x + i)
        for i in range(npow):
            acc += (x + 5.0 + i) ** 2.58
        for i in range(nasin):
            acc += math.asin(0.3 * math.sin(x + i))
        for i in range(natan2):
            acc += math.atan2(x, 1.0 + i)
        for i in range(nlog):
            acc += math.log10(x + 2.0 + i)
        x = x - 0.9 * nsin * 1e-3
    return acc


def libm_floor(c: dict, n: int = 2000, repeats: int = 5) -> float:
    """us per control step of the libm calls alone (``c``: the flops dict of ``counts``)."""
    args = (int(round(c.get("sin_calls", 0))), int(round(c.get("sqrt_calls", 0))), int(round(c.get("pow_calls", 0))),
            int(round(c.get("asin_calls", 0))), int(round(c.get("atan2_calls", 0))), int(round(c.get("log10_calls", 0))))
    _libm_mix(2, *args)
    return 1e6 * _best(lambda: _libm_mix(n, *args), repeats) / n


def counts(scenario: str = "default", steps: int = 600) -> dict:
    """Per control step: derivative / wing / stall-margin evaluations and RK4 splits, and the
    floating-point work (arithmetic operations, libm calls) -- counted on the kernels' plain-Python
    form replaying the first ``steps`` steps of the scenario's closed-loop trajectory."""
    spec = resolve_run(scenario)
    res = L.run_lanes([spec], metrics_only=False)[0]
    s = res.series
    lane = L.pack_lane(spec)
    cmds = np.stack([s["tail_pitch_rad"][1:], s["tail_roll_rad"][1:], s["cm_alpha_scale"][:-1],
                     s["tail_effectiveness"][:-1]], axis=1)
    PK = physics_kernels("python")
    # as the lane and Plant.step run the model (step_eval_cached): every derivative goes through
    # deriv_c and every wing evaluation through wing_loads (reported as "deriv" / "wing_loads"); each
    # counted in the plain module that defines it (the others call it there, through their aliases)
    names = ("deriv_c", "wing_loads", "stall_margin", "_margin_at_one", "_rk4", "evaluate_c", "tail_loads")
    owner = {k: vars(p.plain) for p in SK.KERNEL_PARTS for k in p.kernel.names if k in names}
    tally = dict.fromkeys(names, 0)
    orig = {k: owner[k][k] for k in names}

    def wrap(k):
        f = orig[k]

        def w(*a):
            tally[k] += 1
            return f(*a)
        return w
    for k in names:
        owner[k][k] = wrap(k)
    lf = lane.lf
    lo = np.empty(SK.N_OUT)
    wc = np.zeros(SK.wing_cache_size(int(lane.P[SK.I_N])))
    P = lane.P.tolist()
    try:
        x = lane.x0.copy()
        for k in range(steps):
            x = PK.step_eval_cached(P, x, lf[LK.LF_DT], int(lf[LK.LF_SUBSTEPS]),
                                    (cmds[k, 0], cmds[k, 1], cmds[k, 2], cmds[k, 3], lf[LK.LF_OMEGA]), True, lo, wc)
    finally:
        for k in names:
            owner[k][k] = orig[k]
    label = {"deriv_c": "deriv", "evaluate_c": "evaluate"}
    per = {label.get(k, k): tally[k] / steps for k in names}
    per["rk4_splits"] = per["_rk4"] - float(lf[LK.LF_SUBSTEPS])
    per["flops"] = _flops(PK, P, lane, cmds, steps=min(steps, 40))
    return per


_ARITH = {"+", "-", "*", "/", "**", "%", "+=", "-=", "*=", "/="}


def _flops(PK, P, lane, cmds, steps: int) -> dict:
    """Arithmetic operations (BINARY_OP executed, integer index arithmetic included: an upper bound on the
    floating-point operations) and libm calls per control step, by tracing the plain-Python kernels."""
    import dis

    plain = [getattr(p.plain, k) for p in SK.KERNEL_PARTS for k in p.kernel.names]
    code_ids = {id(f.__code__) for f in plain}
    ops = {}
    for f in plain:
        co = f.__code__
        for ins in dis.get_instructions(co):
            if ins.opname in ("BINARY_OP", "UNARY_NEGATIVE"):
                ops[(id(co), ins.offset)] = ins.argrepr or "neg"
    n_ops = {"arith": 0, "pow": 0}
    libm = {}

    def tracer(frame, event, arg):
        if id(frame.f_code) not in code_ids:
            return None
        frame.f_trace_opcodes = True
        if event == "opcode":
            key = (id(frame.f_code), frame.f_lasti)
            op = ops.get(key)
            if op is not None:
                if op == "**":
                    n_ops["pow"] += 1
                else:
                    n_ops["arith"] += 1
        return tracer

    def prof(frame, event, arg):
        if event == "c_call" and getattr(arg, "__module__", None) == "math":
            libm[arg.__name__] = libm.get(arg.__name__, 0) + 1

    lf = lane.lf
    lo = np.empty(SK.N_OUT)
    wc = np.zeros(SK.wing_cache_size(int(lane.P[SK.I_N])))
    x = lane.x0.copy()
    sys.settrace(tracer)
    sys.setprofile(prof)
    try:
        for k in range(steps):
            x = PK.step_eval_cached(P, x, lf[LK.LF_DT], int(lf[LK.LF_SUBSTEPS]),
                                    (cmds[k, 0], cmds[k, 1], cmds[k, 2], cmds[k, 3], lf[LK.LF_OMEGA]), True, lo, wc)
    finally:
        sys.settrace(None)
        sys.setprofile(None)
    out = {"arith_ops": n_ops["arith"] / steps, "pow_calls": n_ops["pow"] / steps}
    out.update({f"{k}_calls": v / steps for k, v in sorted(libm.items())})
    out["libm_calls"] = out["pow_calls"] + sum(v / steps for v in libm.values())
    return out


# ------------------------------------------------------------------ main
def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--quick", action="store_true", help="shorter throughput runs (not for docs/benchmarks.md)")
    ap.add_argument("--lanes-per-call", default="1,8,64,512")
    ap.add_argument("--jobs", default="1,2")
    ap.add_argument("--no-profile", action="store_true", help="skip the pieces / counts / flops")
    a = ap.parse_args(argv)
    try:
        lpcs = [int(x) for x in a.lanes_per_call.split(",")]
        jobs = [int(x) for x in a.jobs.split(",")]
        if not lpcs or min(lpcs) < 1 or not jobs or min(jobs) < 1:
            raise ValueError
    except ValueError:
        print("bench_lanes: error: '--lanes-per-call' / '--jobs': comma-separated integers >= 1", file=sys.stderr)
        return 2
    L.warm_up()
    log = (lambda *m: None) if a.json else (lambda *m: print(*m, flush=True))
    out = {"machine": {"nproc": os.cpu_count()}, "step": step_cost(repeats=3 if a.quick else 5)}
    sc = out["step"]
    log(f"[load {sc['load_start']:.2f} -> {sc['load_end']:.2f}] closed-loop lane step "
        f"{sc['closed_loop_lane_us_per_step']:.2f} us; open-loop model step on the same trajectory: compiled "
        f"step_eval_cached {sc['open_loop_step_eval_us_per_step']:.2f} us ({sc['ratio_closed_to_open_step_eval']:.2f}x), "
        f"Plant.step {sc['open_loop_plant_step_us_per_step']:.2f} us ({sc['ratio_closed_to_open_plant_step']:.2f}x); "
        f"target <= 1.3x; same trajectory: {sc['same_trajectory']}; the Python loop (Plant.step + view + MRAC.update) "
        f"{sc['python_loop_us_per_step']:.1f} us")
    dur = 10.0 if a.quick else 30.0
    rows = []
    for j in jobs:
        for lpc in lpcs:
            n = j * (max(lpc, 16) if a.quick else max(lpc, 32))
            r = throughput(_grid(n, dur), lanes_per_call=lpc, jobs=j)
            rows.append(r)
            log(f"[load {r['load_start']:.2f} -> {r['load_end']:.2f}] {j} process(es), {lpc:4d} lanes/call, "
                f"{r['lanes']} lanes x {dur:g} s: {r['scenario_s_per_wall_s']:7.0f} scenario-s per wall-s "
                f"({r['scenario_s_flown']:.0f} s flown of {r['scenario_s_nominal']:.0f}, {r['diverged_lanes']} diverged, "
                f"wall {r['wall_s']:.1f} s)")
    out["throughput"] = rows
    out["target_scenario_s_per_wall_s"] = 1000.0
    if not a.no_profile:
        l0 = load()
        out["pieces_us"] = pieces(repeats=3 if a.quick else 5)
        out["counts_per_step"] = counts(steps=200 if a.quick else 600)
        c = out["counts_per_step"]
        pu = out["pieces_us"]
        out["floor"] = {
            "libm_us_per_step": libm_floor(c["flops"]),
            "wing_loads_us_per_step": c["wing_loads"] * pu["wing_loads (one wing, one instant)"],
            "derivs_and_margins_us_per_step": (c["deriv"] * pu["deriv (loads + accelerations)"]
                                               + c["stall_margin"] * pu["stall_margin (12 sections)"]),
            "arith_ops_per_step": c["flops"]["arith_ops"], "libm_calls_per_step": c["flops"]["libm_calls"]}
        out["profile_load"] = [l0, load()]
        log(f"[load {l0:.2f} -> {load():.2f}] pieces (us per call): " +
            "; ".join(f"{k} {v:.2f}" for k, v in out["pieces_us"].items()))
        log("per control step: " + ", ".join(f"{k} {v:.2f}" for k, v in c.items() if k != "flops"))
        log("floating-point work per control step: " + ", ".join(f"{k} {v:.0f}" for k, v in c["flops"].items()))
        f = out["floor"]
        log(f"floor per control step: the libm calls alone {f['libm_us_per_step']:.2f} us; the wing evaluations "
            f"{f['wing_loads_us_per_step']:.2f} us; derivatives + stall margins {f['derivs_and_margins_us_per_step']:.2f} us "
            f"({f['arith_ops_per_step']:.0f} arithmetic operations, upper bound, {f['libm_calls_per_step']:.0f} libm calls)")
    if a.json:
        print(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
