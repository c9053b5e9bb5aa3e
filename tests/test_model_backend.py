"""numba backend == numpy reference (wing, tail, derivative, integration, 2-s trajectory, trim),
backend selection (argument, ORNI_BACKEND, bad names), fallback without numba, determinism across
processes, and the kernel cache under concurrent cold starts."""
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
from orni_sim.model.aircraft import load_aircraft
from orni_sim.model.fastdyn import FastDynamics
from orni_sim.model.plant import Plant
from orni_sim.model.tail import tail_loads
from orni_sim.model.trim import periodic_trim

ensure_ros_env()
REPO = Path(__file__).resolve().parents[1]
AC = load_aircraft()
AC_RHO = AC.replace(**{"mass.wing_cg_port_ft": (0.05, -0.6, 0.03), "mass.wing_cg_stbd_ft": (-0.02, 0.5, -0.04)})
AC_Q = AC.replace(**{"wing.pitch_rate_in_aero": True})
AC_CHANGED = AC.replace(**{"tail.cm_form": "changed"})
OM = 2 * math.pi * 3.24
REL = 1e-12


def _close(a, b, rel=REL, floor=1e-9):
    """|a - b| <= rel * max(|b|, floor) elementwise; returns the worst ratio |a-b| / max(|b|, floor)."""
    a = np.asarray(a, dtype=float).ravel()
    b = np.asarray(b, dtype=float).ravel()
    assert a.shape == b.shape
    assert np.all(np.isfinite(a)) and np.all(np.isfinite(b))
    return float(np.max(np.abs(a - b) / np.maximum(np.abs(b), floor)))


def _pair(ac, **kw):
    nb = FastDynamics(ac, backend="numba", **kw)
    assert nb.backend == "numba"          # numba is a project dependency: its absence is a failure here
    return nb, FastDynamics(ac, backend="numpy", **kw)


def _random_state(rng, V=15.0):
    x = np.zeros(14)
    x[0:3] = rng.normal(size=3) * 10
    q = rng.normal(size=4)
    x[3:7] = q / np.linalg.norm(q)
    x[7:10] = (V * (1 + 0.3 * rng.normal()), rng.normal() * 2, rng.normal() * 3)
    x[10:13] = rng.normal(size=3)
    x[13] = rng.uniform(0, 20)
    return x


def test_pairwise_sum_is_numpys_order():
    nb, _ = _pair(AC)
    K = nb._K
    rng = np.random.default_rng(3)
    for n in list(range(1, 40)) + [96, 127, 128, 129, 150, 200]:
        for _ in range(20):
            a = rng.normal(size=n) * 10.0 ** rng.uniform(-6, 6, size=n)
            assert K.pairwise_sum(a, n) == float(a.sum()), n


@pytest.mark.parametrize("ac", [AC, AC_Q], ids=["nominal", "pitch_rate_in_aero"])
def test_wing_loads_equal(ac):
    nb, npy = _pair(ac)
    rng = np.random.default_rng(7)
    worst, n_sep = 0.0, 0
    for _ in range(400):
        U, a, ph, q = rng.uniform(4, 35), rng.uniform(-0.5, 0.5), rng.uniform(0, 13), rng.normal()
        om = OM * rng.uniform(0.5, 1.5)
        att = npy.wing.attached_mask(U, a, ph, om, q)
        n_sep += int((~att).sum())
        worst = max(worst, _close(nb.wing_loads(U, a, ph, om, q), npy.wing.loads(U, a, ph, om, q)))
        m = rng.uniform(size=att.size) < 0.5              # forced mask (the integrator's held mask)
        worst = max(worst, _close(nb.wing_loads(U, a, ph, om, q, m), npy.wing.loads(U, a, ph, om, q, m)))
    assert n_sep > 100                                    # the stall branch was really exercised
    assert worst <= REL, worst


def test_stall_margin_and_tail_equal():
    nb, npy = _pair(AC)
    K, P = nb._K, nb._P
    rng = np.random.default_rng(11)
    out = np.empty(npy.wing.y.size)
    worst = 0.0
    for _ in range(200):
        U, a, ph, q = rng.uniform(4, 35), rng.uniform(-0.5, 0.5), rng.uniform(0, 13), rng.normal()
        K.stall_margin(P, U, a, ph, OM, q, out)
        ref = npy.wing.stall_margin(U, a, ph, OM, q)
        worst = max(worst, _close(out, ref, floor=1e-6))
    assert worst <= REL, worst
    for ac in (AC, AC_CHANGED):
        nb2, _ = _pair(ac)
        for _ in range(100):
            vel = rng.normal(size=3) * 5 + (15, 0, 0)
            al, it, roll, sA, sB = math.atan2(vel[2], vel[0]), rng.normal() * 0.3, rng.normal() * 0.3, \
                rng.uniform(-1, 2), rng.uniform(-1, 2)
            X, Fy, Fz, M, N = nb2._K.tail_loads(nb2._P, *vel, al, 0.0, it, roll, sA, sB)
            F, Mm = tail_loads(tuple(vel), al, 0.0, it, roll, ac.tail, sA, sB)
            assert _close((X, Fy, Fz, 0.0, M, N), (*F, *Mm)) <= REL


@pytest.mark.parametrize("ac", [AC, AC_RHO, AC_Q], ids=["rho0", "rho_offset", "pitch_rate_in_aero"])
def test_derivative_equal(ac):
    nb, npy = _pair(ac)
    rng = np.random.default_rng(5)
    worst = 0.0
    for k in range(60):
        x = _random_state(rng)
        par = (rng.normal() * 0.3, rng.normal() * 0.2, rng.uniform(0, 2), rng.uniform(0, 2), OM)
        mask = None if k % 2 else rng.uniform(size=npy.wing.y.size) < 0.6
        a, La = nb.deriv(x, par, mask=mask)
        b, Lb = npy.deriv([float(c) for c in x], par, mask=mask)
        worst = max(worst, _close(a, b))
        for key in ("F_port", "M_port", "F_stbd", "M_stbd", "F_tail", "M_tail", "vel_dot", "omega_dot", "wing"):
            worst = max(worst, _close(La[key], Lb[key]))
        assert abs(La["V"] - Lb["V"]) <= REL * Lb["V"]
    assert worst <= REL, worst
    # with aero off the kernel must also drop the wing and tail
    nb0, np0 = _pair(ac, aero=False)
    x = _random_state(rng)
    a, La = nb0.deriv(x, (0.1, 0.0, 1.0, 1.0, OM))
    b, Lb = np0.deriv(list(x), (0.1, 0.0, 1.0, 1.0, OM))
    assert La["wing"] is None and Lb["wing"] is None and _close(a, b) <= REL


@pytest.mark.parametrize("locate", [True, False], ids=["stall_location", "plain_rk4"])
def test_integrate_equal_and_stall_location_is_active(locate):
    nb, npy = _pair(AC)
    nb.locate_stall = npy.locate_stall = locate
    rng = np.random.default_rng(9)
    par = (0.17, 0.0, 1.0, 1.0, OM)
    x = np.array([0, 0, 0, 1, 0, 0, 0, 15.6, 0, 0.5, 0, 0, 0, 0.0])
    worst = 0.0
    for _ in range(6):
        x0 = x + np.concatenate([np.zeros(7), rng.normal(size=6) * 0.2, [rng.uniform(0, 6)]])
        a = nb.integrate(x0, 0.005, 20, par)
        b = npy.integrate(x0, 0.005, 20, par)
        worst = max(worst, _close(a, b))
    assert worst <= REL, worst
    # the flag really reaches the kernel: with and without stall location the results differ
    other = FastDynamics(AC, backend="numba")
    other.locate_stall = not locate
    assert np.max(np.abs(other.integrate(x, 0.005, 62, par) - nb.integrate(x, 0.005, 62, par))) > 1e-9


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
    tp = periodic_trim(AC, backend="numpy")
    assert abs(tn.it_rad - tp.it_rad) <= REL * abs(tp.it_rad)
    assert _close((tn.u_fts, tn.w_fts, tn.q_radps, tn.theta_rad), (tp.u_fts, tp.w_fts, tp.q_radps, tp.theta_rad),
                  floor=1e-6) <= REL
    runs = {}
    for be in ("numba", "numpy"):
        p = Plant(AC, backend=be)
        assert p.backend == be
        out0 = p.reset(tp.state)                       # the same initial state for both
        p.set_failures(cm_alpha_scale=0.7)
        outs = [out0] + [p.step(tp.it_rad + 0.02 * math.sin(0.05 * k), 0.01) for k in range(400)]   # 2 s
        runs[be] = _outputs_array(outs)
    a, b = runs["numba"], runs["numpy"]
    assert a.shape == b.shape and a.shape[0] == 401
    # every PlantOutput field, relative to each column's scale (near-zero samples of oscillating signals)
    scale = np.maximum(np.max(np.abs(b), axis=0), 1e-9)
    worst = float(np.max(np.abs(a - b) / scale))
    assert worst <= REL, worst
    # the trajectory really moves (not a trivially equal constant): every column but the constant ones varies
    assert a.shape[1] > 50 and int(np.sum(np.ptp(b, axis=0) > 0)) > 40, int(np.sum(np.ptp(b, axis=0) > 0))


def test_plant_default_backend_and_selection(monkeypatch):
    monkeypatch.delenv("ORNI_BACKEND", raising=False)
    assert Plant(AC).backend == "numba"
    monkeypatch.setenv("ORNI_BACKEND", "numpy")
    assert Plant(AC).backend == "numpy"
    assert Plant(AC, backend="numba").backend == "numba"      # an explicit argument wins
    monkeypatch.setenv("ORNI_BACKEND", "fortran")
    with pytest.raises(OrniError, match="ORNI_BACKEND"):
        Plant(AC)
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


def test_fallback_to_numpy_without_numba(tmp_path):
    fake = tmp_path / "fake" / "numba"
    fake.mkdir(parents=True)
    (fake / "__init__.py").write_text("raise ImportError('No module named numba (test stub)')\n")
    env = _env()
    env["PYTHONPATH"] = str(tmp_path / "fake") + os.pathsep + env["PYTHONPATH"]
    r = subprocess.run([sys.executable, "-c", _RUN], env=env, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    warn = [ln for ln in r.stderr.splitlines() if "numba" in ln]
    assert len(warn) == 1 and warn[0].startswith("orni: warning:") and "numpy" in warn[0], r.stderr
    assert "Traceback" not in r.stderr
    d = json.loads(r.stdout.strip().splitlines()[-1])
    assert d["backend"] == "numpy"
    assert d["sha"] == _in_process_sha("numpy")


def test_deterministic_across_processes_and_backends():
    r = subprocess.run([sys.executable, "-c", _RUN], env=_env(), capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    d = json.loads(r.stdout.strip().splitlines()[-1])
    assert d["backend"] == "numba"
    mine = _in_process_sha("numba")
    assert d["sha"] == mine                   # cached kernels in a fresh process == this process, bit for bit
    assert _in_process_sha("numba") == mine   # and run twice in one process


def test_concurrent_cold_cache():
    """Two processes JIT-compiling into the same EMPTY cache at once, then a third loading it: all succeed,
    all bit-identical, the third much faster (it loads instead of compiling)."""
    with tempfile.TemporaryDirectory(prefix="orni-numba-cache-test-") as cd:
        env = _env(NUMBA_CACHE_DIR=cd)
        code = "import time; t0 = time.perf_counter()\n" + _RUN + \
            "\nprint(json.dumps(dict(wall=time.perf_counter() - t0)))\n"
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
    cold = min(t["wall"] for _, t in res)
    assert t3["wall"] < cold / 3, (t3, cold)
