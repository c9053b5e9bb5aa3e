"""Benchmark of the flight model, ONE implementation (orni_sim/model/kernels/) run two ways: compiled
by numba, and the same code as plain Python (the ``python`` backend = the numba-less fallback).  Prints figures.

    python benchmarks/bench_model.py [--json] [--seconds 30] [--no-startup]

Figures (best of a few repetitions where it is cheap; the machine is shared, so expect noise):
* wing evaluation (one wing, one instant, 12 sections): the plain Appendix A transcription (the test
  oracle tests/oracles/appendix_a_plain.py, the speed baseline), ``WingMST.loads`` on each backend, and
  the raw numba kernel call
* physics step: ``FlightDynamics.integrate`` for one 5-ms step (RK4 + stall-switch location), per backend
* control step: ``Plant.step`` (integration + output evaluation + PlantOutput), per backend
* real-time factor of a 30-s open-loop run from the periodic trim, holding the trim tail angle, per backend
  (and whether the two trajectories are bit-identical)
* start-up: fresh process, import + Plant + trim + first step, on numba with an EMPTY kernel cache
  (cold: JIT compile), again with the now-filled cache (warm), on the python backend, and on the python
  backend with numba made unimportable (the fallback).  The cold/warm runs use a temporary NUMBA_CACHE_DIR
  so the repository's own cache is not touched.
Keys ``*_python_*`` are the python backend; ``wing_eval_numpy_us`` repeats ``wing_eval_python_us`` under the
former numpy backend's name (``numpy`` is an alias of ``python``), the key benchmarks/run_all.py reads.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
for p in (ROOT, os.path.join(ROOT, "orni_sim"), os.path.join(ROOT, "tests")):
    if p not in sys.path:
        sys.path.insert(0, p)

from orni_sim.ros.env import ensure_ros_env  # noqa: E402

ensure_ros_env()

import numpy as np  # noqa: E402

from oracles.appendix_a_plain import lift_wing_mov, slowhawk_args  # noqa: E402
from orni_sim.model.aircraft import load_aircraft  # noqa: E402
from orni_sim.model.dynamics import FlightDynamics  # noqa: E402
from orni_sim.model.plant import Plant  # noqa: E402

_STARTUP_SNIPPET = r"""
import json, sys, time
t0 = time.perf_counter()
sys.path[:0] = {paths!r}
from orni_sim.model.aircraft import load_aircraft
from orni_sim.model.plant import Plant
ac = load_aircraft()
t1 = time.perf_counter()
p = Plant(ac, backend={backend!r})
t2 = time.perf_counter()
p.reset()
t3 = time.perf_counter()
p.step(p.trim.it_rad, 0.0)
t4 = time.perf_counter()
print(json.dumps(dict(import_s=t1 - t0, plant_s=t2 - t1, trim_reset_s=t3 - t2, first_step_s=t4 - t3,
                      total_s=t4 - t0, backend=p.backend)))
"""


def _best(fn, n, reps=3):
    best = float("inf")
    for _ in range(reps):
        t0 = time.perf_counter()
        for i in range(n):
            fn(i)
        best = min(best, (time.perf_counter() - t0) / n)
    return best


def _startup(backend, cache_dir=None, no_numba=None):
    env = dict(os.environ)
    if cache_dir is not None:
        env["NUMBA_CACHE_DIR"] = cache_dir
    env.pop("ORNI_BACKEND", None)
    paths = [ROOT, os.path.join(ROOT, "orni_sim")]
    if no_numba:                                   # a stub package that makes `import numba` fail
        stub = os.path.join(no_numba, "numba")
        os.makedirs(stub, exist_ok=True)
        with open(os.path.join(stub, "__init__.py"), "w") as f:
            f.write("raise ImportError('numba made unimportable by bench_model.py')\n")
        paths = [no_numba] + paths
    code = _STARTUP_SNIPPET.format(paths=paths, backend=backend)
    t0 = time.perf_counter()
    r = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=False)
    wall = time.perf_counter() - t0
    if r.returncode != 0:
        raise SystemExit(f"bench_model: start-up probe failed: {r.stderr.strip().splitlines()[-1:]}")
    d = json.loads(r.stdout.strip().splitlines()[-1])
    d["process_wall_s"] = wall
    return d


def _open_loop(ac, backend, seconds):
    from orni_sim.model import plant as plant_mod
    plant_mod._TRIM_CACHE.clear()                      # time the periodic trim itself (warm kernels)
    p = Plant(ac, backend=backend)
    t0 = time.perf_counter()
    p.reset()
    t_trim = time.perf_counter() - t0
    it = p.trim.it_rad
    n = int(round(seconds / p.control_dt_s))
    rows = np.empty((n, 4))
    t0 = time.perf_counter()
    for k in range(n):
        o = p.step(it, 0.0)
        rows[k] = (o.vel_body_fts[0], o.vel_body_fts[2], o.omega_body_radps[1], o.euler_rad[1])
    wall = time.perf_counter() - t0
    return p, n, wall, t_trim, rows


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true", help="print one JSON object instead of a table")
    ap.add_argument("--seconds", type=float, default=30.0, help="simulated seconds of the open-loop run (default 30)")
    ap.add_argument("--no-startup", action="store_true", help="skip the fresh-process start-up measurements")
    a = ap.parse_args(argv)
    if not (a.seconds > 0 and math.isfinite(a.seconds)):
        print(f"bench_model: error: --seconds: must be > 0, got {a.seconds!r}", file=sys.stderr)
        return 2
    ac = load_aircraft()
    om = 2 * math.pi * 3.24
    res = {}
    # ---- wing evaluation
    fn = FlightDynamics(ac, backend="numba")
    if fn.backend != "numba":
        print("bench_model: error: numba is not importable; install numba==0.68.1 llvmlite==0.50.0", file=sys.stderr)
        return 2
    fp = FlightDynamics(ac, backend="python")
    K, P = fn.K, fn.P
    n_sec = fn.n
    mask = np.zeros(n_sec, dtype=np.bool_)
    dL, dT = np.empty(n_sec), np.empty(n_sec)
    nomarg = dL[0:0]
    K.wing_loads(P, 15.65, 0.02, math.cos(0.1), math.sin(0.1), om, 0.0, mask, 0.0, dL, dT, nomarg, 0.0, 0.0, 0.0)
    t_plain = _best(lambda i: lift_wing_mov(*slowhawk_args(i * 1e-3)), 2000)
    t_py = _best(lambda i: fp.wing_loads(15.65, 0.02, i * 0.02, om), 20000)
    t_nb = _best(lambda i: fn.wing_loads(15.65, 0.02, i * 0.02, om), 50000)
    # the kernel alone (no Python wrapper): one call of the raw dispatcher
    t_nb_raw = _best(lambda i: K.wing_loads(P, 15.65, 0.02, math.cos(i * 0.02), math.sin(i * 0.02), om, 0.0, mask,
                                            0.0, dL, dT, nomarg, 0.0, 0.0, 0.0), 50000)
    res.update(wing_eval_plain_us=t_plain * 1e6, wing_eval_python_us=t_py * 1e6, wing_eval_numpy_us=t_py * 1e6,
               wing_eval_numba_us=t_nb * 1e6, wing_eval_numba_raw_call_us=t_nb_raw * 1e6,
               wing_speedup_python_vs_plain=t_plain / t_py, wing_speedup_numba_vs_python=t_py / t_nb)
    # ---- physics step (one 5-ms RK4 step with stall location) on a trim-like state
    p = Plant(ac, backend="numba")
    p.reset()
    dt = p.dt
    par = p._params()
    x0 = p.state_vector
    xs = [x0]
    for _ in range(62):                                   # one flapping cycle of states (stall switches included)
        xs.append(fn.integrate(xs[-1], dt, 1, par))
    t_ps_py = _best(lambda i: fp.integrate(xs[i % 62], dt, 1, par), 200)
    t_ps_nb = _best(lambda i: fn.integrate(xs[i % 62], dt, 1, par), 5000)
    res.update(physics_dt_s=dt, substeps=p.substeps, control_dt_s=p.control_dt_s,
               physics_step_python_us=t_ps_py * 1e6, physics_step_numba_us=t_ps_nb * 1e6,
               physics_step_speedup=t_ps_py / t_ps_nb)
    # ---- 30-s open loop, each backend
    runs = {}
    for be in ("python", "numba"):
        pl, n, wall, t_trim, rows = _open_loop(ac, be, a.seconds)
        runs[be] = rows
        res[f"control_step_{be}_us"] = wall / n * 1e6
        res[f"open_loop_wall_{be}_s"] = wall
        res[f"real_time_factor_{be}"] = a.seconds / wall
        res[f"trim_{be}_s"] = t_trim
    d = runs["numba"] - runs["python"]
    res["open_loop_sim_s"] = a.seconds
    res["open_loop_max_abs_diff_numba_vs_python"] = float(np.max(np.abs(d)))
    res["open_loop_bit_identical"] = bool(runs["numba"].tobytes() == runs["python"].tobytes())
    res["python_slowdown_control_step"] = res["control_step_python_us"] / res["control_step_numba_us"]
    res["target_real_time_factor"] = 50.0
    res["target_met"] = res["real_time_factor_numba"] >= 50.0
    # ---- start-up in fresh processes
    if not a.no_startup:
        with tempfile.TemporaryDirectory(prefix="orni-numba-cache-") as cd:
            cold = _startup("numba", cd)
            warm = _startup("numba", cd)
        pyb = _startup("python")
        with tempfile.TemporaryDirectory(prefix="orni-no-numba-") as stub:
            nonb = _startup("numba", no_numba=stub)
        if nonb["backend"] != "python":
            raise SystemExit("bench_model: the numba-less probe did not fall back to the python backend")
        res.update(startup_numba_cold_s=cold["total_s"], startup_numba_cold_first_step_s=cold["first_step_s"],
                   startup_numba_cold_trim_s=cold["trim_reset_s"],
                   startup_numba_warm_s=warm["total_s"], startup_numba_warm_trim_s=warm["trim_reset_s"],
                   startup_numba_warm_first_step_s=warm["first_step_s"],
                   startup_python_s=pyb["total_s"], startup_python_trim_s=pyb["trim_reset_s"],
                   startup_no_numba_s=nonb["total_s"], startup_no_numba_import_s=nonb["import_s"],
                   startup_process_wall_numba_cold_s=cold["process_wall_s"],
                   startup_process_wall_numba_warm_s=warm["process_wall_s"],
                   startup_process_wall_python_s=pyb["process_wall_s"],
                   startup_process_wall_no_numba_s=nonb["process_wall_s"])
    try:
        import numba
        res["numba_version"] = numba.__version__
    except ImportError:  # pragma: no cover
        pass
    res["load_average_1min"] = os.getloadavg()[0]
    if a.json:
        print(json.dumps(res, indent=2))
    else:
        for k, v in res.items():
            print(f"{k:42s} {v:.4g}" if isinstance(v, float) else f"{k:42s} {v}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
