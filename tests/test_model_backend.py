"""The two ways of running the ONE implementation (orni_sim/model/kernels/): compiled by numba and the
same code as plain Python (the ``python`` backend, the numba-less fallback).  Bit-identical results
(wing, stall margins, tail, derivative, integration, trim, 2-s trajectory), the python backend really is
the kernels' own code, backend selection (argument, ORNI_BACKEND, the ``numpy`` alias, bad names), the
fallback without numba, determinism across processes, every kernel compiled once, and the kernel cache
under concurrent cold starts.  (Against the independent oracles: tests/test_model_wing.py,
tests/test_model_dynamics.py.)"""
import hashlib
import json
import math
import os
import subprocess
import sys
import tempfile
import textwrap
from pathlib import Path

import numpy as np
import pytest

from orni_sim.ros.env import ensure_ros_env
from orni_sim.base.errors import OrniError
from orni_sim.model import kernels as _kernels
from orni_sim.model.aircraft import load_aircraft
from orni_sim.model.backend import kernels
from orni_sim.model.dynamics import FlightDynamics
from orni_sim.model.plant import Plant
from orni_sim.model.tail import tail_loads, tail_pitch_moment
from orni_sim.model.trim import periodic_trim

ensure_ros_env()
REPO = Path(__file__).resolve().parents[1]
AC = load_aircraft()
AC_RHO = AC.replace(**{"mass.wing_cg_port_ft": (0.05, -0.6, 0.03), "mass.wing_cg_stbd_ft": (-0.02, 0.5, -0.04)})
AC_Q = AC.replace(**{"wing.pitch_rate_in_aero": True})
AC_CHANGED = AC.replace(**{"tail.cm_form": "changed"})
OM = 2 * math.pi * 3.24


def _same(a, b):
    """numba and python results are bit-identical: same shape, same bytes (nan-free)."""
    a = np.asarray(a, dtype=float).ravel()
    b = np.asarray(b, dtype=float).ravel()
    assert a.shape == b.shape and np.all(np.isfinite(a)) and np.all(np.isfinite(b))
    return a.tobytes() == b.tobytes()


def _pair(ac, **kw):
    nb = FlightDynamics(ac, backend="numba", **kw)
    assert nb.backend == "numba"          # numba is a project dependency: its absence is a failure here
    py = FlightDynamics(ac, backend="python", **kw)
    assert py.backend == "python" and py.K is not nb.K
    return nb, py


def _random_state(rng, V=15.0):
    x = np.zeros(14)
    x[0:3] = rng.normal(size=3) * 10
    q = rng.normal(size=4)
    x[3:7] = q / np.linalg.norm(q)
    x[7:10] = (V * (1 + 0.3 * rng.normal()), rng.normal() * 2, rng.normal() * 3)
    x[10:13] = rng.normal(size=3)
    x[13] = rng.uniform(0, 20)
    return x


def test_python_backend_runs_the_kernels_own_code():
    """The python backend is not a transcription: every plain kernel (of every module of the package) has
    the compiled kernel's own code object (its py_func), calls the plain twins of its own module's kernels
    and, through the module aliases (``_w``, ``_t``, ``_mb``), the plain twins of the other modules; the
    package's namespace holds the plain twins too."""
    py = kernels("python")
    nb = kernels("numba")
    assert nb is _kernels and py is _kernels.plain and py is not nb and len(_kernels.KERNELS) >= 30
    plain_of = {p.__name__: p.plain for p in _kernels.KERNEL_PARTS}
    aliases = set()
    for part in _kernels.KERNEL_PARTS:
        names = part.kernel.names
        for name in names:
            f, d = getattr(part.plain, name), getattr(part, name)
            assert f.__code__ is d.py_func.__code__, name
            if not name.startswith("_"):
                assert getattr(py, name) is f and getattr(nb, name) is d, name    # the package's namespace
            for callee in f.__code__.co_names:
                if callee in names:
                    assert f.__globals__[callee] is getattr(part.plain, callee), (name, callee)   # plain
                g = part.__dict__.get(callee)
                if isinstance(g, type(_kernels)) and g.__name__ in plain_of:
                    assert f.__globals__[callee] is plain_of[g.__name__], (name, callee)
                    aliases.add(callee)
    assert aliases == {"_w", "_t", "_mb"}                    # dynamics calls the wing, tail and multibody
    assert py.dynamics is _kernels.dynamics.plain and py.wing is _kernels.wing.plain
    assert not hasattr(py.deriv, "signatures") and hasattr(nb.deriv, "signatures")


def test_pairwise_sum_is_numpys_order():
    rng = np.random.default_rng(3)
    for K in (kernels("numba"), kernels("python")):
        for n in list(range(1, 40)) + [96, 127, 128, 129, 150, 200]:
            for _ in range(20 if K is _kernels else 3):
                a = rng.normal(size=n) * 10.0 ** rng.uniform(-6, 6, size=n)
                assert K.pairwise_sum(a, n) == float(a.sum()), n


@pytest.mark.parametrize("ac", [AC, AC_Q], ids=["nominal", "pitch_rate_in_aero"])
def test_wing_loads_equal(ac):
    """Attached, stalled and held-mask branches, with and without pitch_rate_in_aero: bit-identical,
    and the criterion flags the kernel writes back are the stall margins' flags."""
    nb, py = _pair(ac)
    rng = np.random.default_rng(7)
    n_sep, n_diff = 0, 0
    for _ in range(300):
        U, a, ph, q = rng.uniform(4, 35), rng.uniform(-0.5, 0.5), rng.uniform(0, 13), rng.normal()
        om = OM * rng.uniform(0.5, 1.5)
        att = nb.wing.attached_mask(U, a, ph, om, q)
        assert np.array_equal(att, py.wing.attached_mask(U, a, ph, om, q))
        n_sep += int((~att).sum())
        dLn, dTn, mn = nb.wing.strips(U, a, ph, om, q)
        dLp, dTp, mp = py.wing.strips(U, a, ph, om, q)
        assert np.array_equal(mn, att) and np.array_equal(mp, att)
        n_diff += not (_same(dLn, dLp) and _same(dTn, dTp))
        n_diff += not _same(nb.wing_loads(U, a, ph, om, q), py.wing_loads(U, a, ph, om, q))
        n_diff += not _same(nb.wing.loads(U, a, ph, om, q, with_arms=True), py.wing.loads(U, a, ph, om, q, with_arms=True))
        m = rng.uniform(size=att.size) < 0.5              # forced mask (the integrator's held mask)
        n_diff += not _same(nb.wing_loads(U, a, ph, om, q, m), py.wing_loads(U, a, ph, om, q, m))
    assert n_sep > 100                                    # the stall branch was really exercised
    assert n_diff == 0, n_diff
    cn, cp = nb.wing.cycle(15.65, 0.02, 3.24, n=90), py.wing.cycle(15.65, 0.02, 3.24, n=90)
    assert all(_same(cn[k], cp[k]) for k in cn) and 0.5 < cn["attached_fraction"].mean() < 0.9


def test_stall_margin_and_tail_equal():
    nb, py = _pair(AC)
    rng = np.random.default_rng(11)
    for _ in range(200):
        U, a, ph, q = rng.uniform(4, 35), rng.uniform(-0.5, 0.5), rng.uniform(0, 13), rng.normal()
        assert _same(nb.wing.stall_margin(U, a, ph, OM, q), py.wing.stall_margin(U, a, ph, OM, q))
    for ac in (AC, AC_CHANGED):
        nb2, py2 = _pair(ac)
        for _ in range(100):
            vel = rng.normal(size=3) * 5 + (15, 0, 0)
            al, it, roll, sA, sB = math.atan2(vel[2], vel[0]), rng.normal() * 0.3, rng.normal() * 0.3, \
                rng.uniform(-1, 2), rng.uniform(-1, 2)
            F, Mm = nb2.tail_loads(tuple(vel), al, 0.0, it, roll, sA, sB)
            Fp, Mp = py2.tail_loads(tuple(vel), al, 0.0, it, roll, sA, sB)
            assert _same((*F, *Mm), (*Fp, *Mp))
            # the module-level helpers (the controller's nominal model, orni tail) are the same kernels
            assert (F, Mm) == tail_loads(tuple(vel), al, 0.0, it, roll, ac.tail, sA, sB)
            V = math.sqrt(vel[0] * vel[0] + vel[1] * vel[1] + vel[2] * vel[2])
            beta = math.asin(vel[1] / V)
            M, dM = tail_pitch_moment(V, al, beta, it, ac.tail, sA, sB)
            assert M == Mm[1]                              # the moment of tail_loads IS tail_pitch_moment
            assert _same((M, dM), py2.K.tail_pitch_moment(py2._Pk, V, al, beta, it, sA, sB))


@pytest.mark.parametrize("ac", [AC, AC_RHO, AC_Q, AC.replace(**{"wing.load_application": "hinge"})],
                         ids=["rho0", "rho_offset", "pitch_rate_in_aero", "hinge"])
def test_derivative_equal(ac):
    nb, py = _pair(ac)
    rng = np.random.default_rng(5)
    for k in range(60):
        x = _random_state(rng)
        par = (rng.normal() * 0.3, rng.normal() * 0.2, rng.uniform(0, 2), rng.uniform(0, 2), OM)
        mask = None if k % 2 else rng.uniform(size=nb.n) < 0.6
        a, La = nb.deriv(x, par, mask=mask)
        b, Lb = py.deriv(x, par, mask=mask)
        assert a == b and La == Lb, k                     # every value of xdot and of the loads dict
        assert nb.evaluate(x, par) == py.evaluate(x, par)
        v, w = tuple(x[7:10]), tuple(x[10:13])
        F, Mo = tuple(rng.normal(size=3)), tuple(rng.normal(size=3))
        assert nb.accelerations(v, w, 0.3, 5.0, -40.0, F, Mo) == py.accelerations(v, w, 0.3, 5.0, -40.0, F, Mo)
        assert nb.pitch_inertia_terms(w, v, 0.3, 5.0, -40.0, (1.0, 2.0, 31.0)) == \
            py.pitch_inertia_terms(w, v, 0.3, 5.0, -40.0, (1.0, 2.0, 31.0))
    # with aero off the kernel must also drop the wing and tail
    nb0, py0 = _pair(ac, aero=False)
    x = _random_state(rng)
    a, La = nb0.deriv(x, (0.1, 0.0, 1.0, 1.0, OM))
    b, Lb = py0.deriv(x, (0.1, 0.0, 1.0, 1.0, OM))
    assert La["wing"] is None and Lb["wing"] is None and a == b and La == Lb


@pytest.mark.parametrize("locate", [True, False], ids=["stall_location", "plain_rk4"])
def test_integrate_equal_and_stall_location_is_active(locate):
    nb, py = _pair(AC)
    nb.locate_stall = py.locate_stall = locate
    rng = np.random.default_rng(9)
    par = (0.17, 0.0, 1.0, 1.0, OM)
    x = np.array([0, 0, 0, 1, 0, 0, 0, 15.6, 0, 0.5, 0, 0, 0, 0.0])
    for _ in range(6):
        x0 = x + np.concatenate([np.zeros(7), rng.normal(size=6) * 0.2, [rng.uniform(0, 6)]])
        assert _same(nb.integrate(x0, 0.005, 20, par), py.integrate(x0, 0.005, 20, par))
    # the flag really reaches the kernel: with and without stall location the results differ
    other = FlightDynamics(AC, backend="numba")
    other.locate_stall = not locate
    assert np.max(np.abs(other.integrate(x, 0.005, 62, par) - nb.integrate(x, 0.005, 62, par))) > 1e-9


@pytest.mark.parametrize("ac,locate,nsub", [(AC, True, 1), (AC, False, 1), (AC, True, 2),
                                             (AC.replace(**{"wing.load_application": "hinge"}), True, 1)],
                         ids=["strips_located", "plain_rk4", "substeps_2", "hinge"])
def test_wing_cache_keeps_every_bit(ac, locate, nsub):
    """step_eval_cached (the lane loop's and Plant.step's: the output evaluation's wing results reused by
    the next step's first stage) gives step_eval's bytes -- state and every output, both backends --
    over 1.5 s of changing tail command and a Cm_alpha / tail-effectiveness failure, stall switches
    included; and it really reads the cache (a doctored cache changes the result)."""
    K = _kernels
    plant = Plant(AC)
    plant.reset()
    x0, it0, om = plant.state_vector, plant.trim.it_rad, 2 * math.pi * plant.flap_freq_hz
    n = ac.wing.n_sections
    for be in ("numba", "python"):
        KB = kernels(be)
        P = np.asarray(K.pack_params(ac))
        P = P if be == "numba" else [float(v) for v in P]
        wc = np.zeros(K.wing_cache_size(n))
        xa = x0.copy()
        xb = x0.copy()
        oa, ob = np.empty(K.N_OUT), np.empty(K.N_OUT)
        par = (it0, 0.0, 1.0, 1.0, om)
        KB.evaluate_c(P, xb, par, ob, wc, 1.0)
        steps = 300 if be == "numba" else 40
        for k in range(steps):
            par = (it0 + 0.3 * math.sin(0.09 * k), 0.01 * math.cos(0.05 * k),
                   1.0 if k < 100 else -0.5, 1.0 if k < 150 else 0.5, om)
            xa = KB.step_eval(P, xa, 0.005 / nsub, nsub, par, locate, oa)
            xb = KB.step_eval_cached(P, xb, 0.005 / nsub, nsub, par, locate, ob, wc)
            assert xa.tobytes() == xb.tobytes() and oa.tobytes() == ob.tobytes(), (be, k)
        assert wc[K.WC_VALID] == 1.0 and wc[K.WC_X:K.WC_X + 14].tobytes() == xb.tobytes()
    # the cache is read: the same state with a doctored wing lift in it gives another step
    wc[K.WC_WING_LIFT] += 0.1
    xc = _kernels.step_eval_cached(np.asarray(K.pack_params(ac)), xb, 0.005, 1, par, locate, ob, wc)
    xd = _kernels.step_eval(np.asarray(K.pack_params(ac)), xb, 0.005, 1, par, locate, oa)
    assert np.max(np.abs(xc - xd)) > 1e-6


def _outputs_array(outs):
    rows = []
    for o in outs:
        d = o.as_dict()
        row = []
        for k in sorted(d):
            v = d[k]
            row.extend(v if isinstance(v, tuple) else [v])
        rows.append(row)
    return np.array(rows, dtype=float)


def test_trim_and_2s_trajectory_equal():
    tn = periodic_trim(AC, backend="numba")
    tp = periodic_trim(AC, backend="python")
    assert tn.it_rad == tp.it_rad and tn.state == tp.state and tn.cycle_means == tp.cycle_means
    assert tn.quasi_steady.it_rad == tp.quasi_steady.it_rad
    runs = {}
    for be in ("numba", "python"):
        p = Plant(AC, backend=be)
        assert p.backend == be
        out0 = p.reset(tp.state)                       # the same initial state for both
        p.set_failures(cm_alpha_scale=0.7)
        outs = [out0] + [p.step(tp.it_rad + 0.02 * math.sin(0.05 * k), 0.01) for k in range(400)]   # 2 s
        runs[be] = _outputs_array(outs)
    a, b = runs["numba"], runs["python"]
    assert a.shape == b.shape and a.shape[0] == 401
    assert a.tobytes() == b.tobytes()                  # every PlantOutput field, bit for bit
    # the trajectory really moves (not a trivially equal constant): every column but the constant ones varies
    assert a.shape[1] > 50 and int(np.sum(np.ptp(b, axis=0) > 0)) > 40, int(np.sum(np.ptp(b, axis=0) > 0))


def test_plant_default_backend_and_selection(monkeypatch):
    monkeypatch.delenv("ORNI_BACKEND", raising=False)
    assert Plant(AC).backend == "numba"
    monkeypatch.setenv("ORNI_BACKEND", "python")
    assert Plant(AC).backend == "python"
    monkeypatch.setenv("ORNI_BACKEND", "numpy")              # the former reference backend's name: an alias
    assert Plant(AC).backend == "python"
    assert Plant(AC, backend="numba").backend == "numba"      # an explicit argument wins
    monkeypatch.setenv("ORNI_BACKEND", "fortran")
    with pytest.raises(OrniError, match="ORNI_BACKEND") as e:
        Plant(AC)
    assert "python" in str(e.value) and "fortran" in str(e.value)
    monkeypatch.delenv("ORNI_BACKEND")
    with pytest.raises(OrniError, match="backend") as e:
        Plant(AC, backend="cuda")
    assert "\n" not in str(e.value) and "cuda" in str(e.value)


_RUN = textwrap.dedent("""
    import hashlib, json, sys
    import numpy as np
    from orni_sim.model.aircraft import load_aircraft
    from orni_sim.model.plant import Plant
    p = Plant(load_aircraft())
    p.reset()
    rows = []
    for k in range(300):
        o = p.step(p.trim.it_rad + 0.01, 0.0)
        rows.append((*o.vel_body_fts, *o.omega_body_radps, *o.quat_ned_frd, *o.pos_ned_ft, *o.omega_dot_body_radps2))
    print(json.dumps(dict(backend=p.backend, sha=hashlib.sha256(np.array(rows).tobytes()).hexdigest())))
""")


def _env(**extra):
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(REPO), str(REPO / "orni_sim"), str(REPO / "orni_control")]
                                        + ([env["PYTHONPATH"]] if env.get("PYTHONPATH") else []))
    env.pop("ORNI_BACKEND", None)
    env.update(extra)
    return env


def _in_process_sha(backend=None):
    p = Plant(AC, backend=backend)
    p.reset()
    rows = []
    for k in range(300):
        o = p.step(p.trim.it_rad + 0.01, 0.0)
        rows.append((*o.vel_body_fts, *o.omega_body_radps, *o.quat_ned_frd, *o.pos_ned_ft, *o.omega_dot_body_radps2))
    return hashlib.sha256(np.array(rows).tobytes()).hexdigest()


def test_fallback_to_python_without_numba(tmp_path):
    """numba missing: the same kernel source runs as plain Python, with ONE warning line, and gives the
    bits the python backend (and so numba) gives in this process."""
    fake = tmp_path / "fake" / "numba"
    fake.mkdir(parents=True)
    (fake / "__init__.py").write_text("raise ImportError('No module named numba (test stub)')\n")
    env = _env()
    env["PYTHONPATH"] = str(tmp_path / "fake") + os.pathsep + env["PYTHONPATH"]
    code = _RUN + textwrap.dedent("""
        from orni_sim.model import kernels as _kernels
        from orni_sim.model.backend import kernels
        assert _kernels.NUMBA_ERROR and kernels("numba") is _kernels and kernels("python") is _kernels
        assert _kernels.dynamics.plain is _kernels.dynamics and _kernels.plain is _kernels
        assert not hasattr(_kernels.deriv, "py_func")           # plain functions: the decorator returned them
        print(json.dumps(dict(numba_error=_kernels.NUMBA_ERROR)))
    """)
    r = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    warn = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(warn) == 1, r.stderr                            # one line, nothing else on stderr
    assert warn[0].startswith("orni: warning: numba unavailable") and "plain Python" in warn[0], warn
    assert "test stub" in warn[0]
    lines = r.stdout.strip().splitlines()
    d = json.loads(lines[-2])
    assert "test stub" in json.loads(lines[-1])["numba_error"]
    assert d["backend"] == "python"
    assert d["sha"] == _in_process_sha("python") == _in_process_sha("numba")


def test_deterministic_across_processes_and_backends():
    r = subprocess.run([sys.executable, "-c", _RUN], env=_env(), capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    d = json.loads(r.stdout.strip().splitlines()[-1])
    assert d["backend"] == "numba"
    mine = _in_process_sha("numba")
    assert d["sha"] == mine                   # cached kernels in a fresh process == this process, bit for bit
    assert _in_process_sha("numba") == mine   # and run twice in one process


_STATS = textwrap.dedent("""
    from orni_sim.model import kernels as K
    st = {n: k.stats for n, k in K.KERNELS.items()}
    print(json.dumps(dict(wall=time.perf_counter() - t0,
                          hits=sum(sum(s.cache_hits.values()) for s in st.values()),
                          misses=sum(sum(s.cache_misses.values()) for s in st.values()),
                          max_signatures=max(len(k.signatures) for k in K.KERNELS.values()))))
""")


def test_concurrent_cold_cache():
    """Two processes JIT-compiling into the same EMPTY cache at once, then a third loading it: all succeed,
    all bit-identical; the cold ones compile (cache misses), every kernel once (one signature), and the
    third loads everything it runs from the cache (no miss)."""
    with tempfile.TemporaryDirectory(prefix="orni-numba-cache-test-") as cd:
        env = _env(NUMBA_CACHE_DIR=cd)
        code = "import time; t0 = time.perf_counter()\n" + _RUN + _STATS
        procs = [subprocess.Popen([sys.executable, "-c", code], env=env, stdout=subprocess.PIPE,
                                  stderr=subprocess.PIPE, text=True) for _ in range(2)]
        res = []
        for pr in procs:
            out, err = pr.communicate(timeout=570)
            assert pr.returncode == 0, err[-2000:]
            lines = out.strip().splitlines()
            res.append((json.loads(lines[-2]), json.loads(lines[-1])))
        assert any(Path(cd).rglob("*.nbi")) and any(Path(cd).rglob("*.nbc"))
        r3 = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=300)
        assert r3.returncode == 0, r3.stderr[-2000:]
        lines = r3.stdout.strip().splitlines()
        d3, t3 = json.loads(lines[-2]), json.loads(lines[-1])
    shas = {d["sha"] for d, _ in res} | {d3["sha"]}
    assert len(shas) == 1 and d3["backend"] == "numba"
    assert shas == {_in_process_sha("numba")}
    for _, t in res:
        assert t["misses"] > 0 and t["max_signatures"] == 1, t      # compiled, each kernel once
    assert t3["misses"] == 0 and t3["hits"] > 0, t3                  # loaded, nothing compiled
    print(f"cold {[round(t['wall'], 2) for _, t in res]} s, warm {t3['wall']:.2f} s")
