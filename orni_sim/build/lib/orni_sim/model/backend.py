"""How the flight-model kernels run: ``"numba"`` (compiled, default) or ``"python"`` (the same code, plain).

    resolve_backend(None)       -> $ORNI_BACKEND if set, else "numba"
    resolve_backend("python")   -> "python" (an explicit argument wins over $ORNI_BACKEND)
    resolve_backend("numpy")    -> "python" ("numpy", the name of the former reference backend, is an alias)
    kernels("numba" | "python") -> the kernel namespace: orni_sim.model.kernels, or its plain-Python twin

Both run the ONE implementation, :mod:`orni_sim.model.kernels`: ``python`` runs its functions' ``py_func``
code (``kernels.plain``; tests: bit-identical to ``numba``).  If numba is requested but cannot be imported,
``python`` is used and ONE warning line is written to stderr (once per process).  A bad name raises
OrniError naming ``backend`` or ``ORNI_BACKEND``.

``python -m orni_sim.model.backend [--json]`` compiles (cold cache) or loads (warm cache) every kernel and
prints the timings; the bootstrap runs it once so that no simulation pays the JIT compile.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time

import numpy as np

from orni_sim.base.errors import OrniError
from orni_sim.model import kernels as _kernels
from orni_sim.model.aircraft import load_aircraft

BACKENDS = ("numba", "python")
ALIASES = {"numpy": "python"}
ENV_VAR = "ORNI_BACKEND"

_WARNED = False
_DEFAULT = None


def numba_available() -> bool:
    """True if numba could be imported (the kernels are compiled)."""
    return _kernels.NUMBA_ERROR is None


def kernels(backend: str):
    """The kernel namespace of a resolved backend name (see :func:`resolve_backend`)."""
    if backend == "numba" and numba_available():
        return _kernels
    return _kernels.plain


def resolve_backend(backend: "str | None" = None) -> str:
    """Validated backend name actually used (see module doc)."""
    global _WARNED
    src = "backend"
    if backend is None:
        env = os.environ.get(ENV_VAR, "").strip()
        if env:
            backend, src = env.lower(), ENV_VAR
        else:
            backend = "numba"
    if isinstance(backend, str):
        backend = ALIASES.get(backend, backend)
    if not isinstance(backend, str) or backend not in BACKENDS:
        raise OrniError(f"{src}: must be one of {', '.join(BACKENDS)} (numpy = python), got {backend!r}")
    if backend == "numba" and not numba_available():
        if not _WARNED:
            _WARNED = True
            print(f"orni: warning: numba unavailable ({_kernels.NUMBA_ERROR}); running the flight-model kernels "
                  "as plain Python (backend python, about 30x slower)", file=sys.stderr, flush=True)
        return "python"
    return backend


def default_kernels():
    """The kernel namespace of the default backend (``resolve_backend(None)``), chosen at the first call.

    Used by the module-level helpers that take no ``backend`` argument (``tail.tail_loads``,
    ``tail.tail_pitch_moment``, ...); every backend gives the same bits, so this only sets their speed.
    """
    global _DEFAULT
    if _DEFAULT is None:
        _DEFAULT = kernels(resolve_backend(None))
    return _DEFAULT


def as_params(backend: str, P: np.ndarray):
    """P as the kernels of ``backend`` take it: the array (numba), a list of floats (python: faster
    element access for the same values)."""
    return P if backend == "numba" else P.tolist()


def warm_up(aircraft=None) -> dict:
    """Compile (cold cache) or load (warm cache) every kernel entry point; returns timings in s.

    The arguments have the types the wrappers (``FlightDynamics``, ``WingMST``, ``tail``) pass, so every
    kernel is compiled once, here.  Run once after installing or editing the kernels
    (``python -m orni_sim.model.backend``) so that the first simulation does not pay the JIT compile.
    """
    t0 = time.perf_counter()
    if resolve_backend("numba") != "numba":
        return {"backend": "python", "total_s": 0.0}
    K = _kernels
    ac = aircraft or load_aircraft()
    P = K.pack_params(ac)
    c, s = math.cos(0.2), math.sin(0.2)
    n = ac.wing.n_sections
    om = 2.0 * math.pi * ac.wing.flap_frequency_hz
    x = np.array([0, 0, 0, 1, 0, 0, 0, 15.6, 0, 0.5, 0, 0, 0, 0.0])
    par = (0.17, 0.0, 1.0, 1.0, om)
    mask = np.zeros(n, dtype=np.bool_)
    dL, dT = np.empty(n), np.empty(n)
    t_setup = time.perf_counter() - t0
    times = {}
    for name, fn in (
            ("wing_loads", lambda: K.wing_loads(P, 15.6, 0.1, c, s, om, 0.0, mask, 0.0, dL, dT, dL[0:0], 0.0, 0.0,
                                                0.0)),
            ("strip_first_moments", lambda: K.strip_first_moments(P, dL, dT)),
            ("strip_arm_moment", lambda: K.strip_arm_moment(0.1, 0.2, c, s, c, s, 1.0)),
            ("wing_body_force", lambda: K.wing_body_force(0.5, 0.1, 0.2, c, s, 1.0)),
            ("flap_kinematics", lambda: K.flap_kinematics(0.6, c, s, om)),
            ("stall_margin", lambda: K.stall_margin(P, 15.6, 0.1, 0.2, om, 0.0, np.empty(n))),
            ("wing_cycle", lambda: K.wing_cycle(P, 15.6, 0.0, om, 8, np.empty((K.N_CYCLE, 8)))),
            ("tail_loads", lambda: K.tail_loads(P, 15.6, 0.0, 0.5, 0.03, 0.0, 0.1, 0.0, 1.0, 1.0)),
            ("tail_pitch_moment", lambda: K.tail_pitch_moment(P, 15.6, 0.03, 0.0, 0.1, 1.0, 1.0)),
            ("tail_cm_slope", lambda: K.tail_cm_slope(P, 15.6)),
            ("pairwise_sum", lambda: K.pairwise_sum(np.ones(12), 12)),
            ("accelerations", lambda: K.accelerations(P, 15.6, 0.0, 0.5, 0.0, 0.1, 0.0, c, s, 1.0, 2.0,
                                                      0.1, 0.0, 0.2, 0.0, 0.01, 0.0)),
            ("pitch_inertia_terms", lambda: K.pitch_inertia_terms(P, 0.0, 0.1, 0.0, 15.6, 0.0, 0.5, 0.3, 1.0, 2.0,
                                                                  0.0, 0.0, 32.0)),
            ("deriv", lambda: K.deriv(P, x, par, mask, 0.0, dL, dT, np.empty(14), np.empty(K.N_OUT))),
            ("integrate", lambda: K.integrate(P, x, 0.005, 1, par, True)),
            ("evaluate", lambda: K.evaluate(P, x, par, np.empty(K.N_OUT))),
            ("step_eval", lambda: K.step_eval(P, x, 0.005, 1, par, True, np.empty(K.N_OUT))),
            ("step_eval_cached", lambda: K.step_eval_cached(P, x, 0.005, 1, par, True, np.empty(K.N_OUT),
                                                            np.zeros(K.wing_cache_size(n))))):
        t = time.perf_counter()
        fn()
        times[name + "_s"] = time.perf_counter() - t
    cache_dir = os.environ.get("NUMBA_CACHE_DIR") or os.path.join(os.path.dirname(K.__file__), "__pycache__")
    return dict(backend="numba", setup_s=t_setup, **times, total_s=time.perf_counter() - t0, cache_dir=cache_dir)


def main(argv=None) -> int:
    """``python -m orni_sim.model.backend [--json]``: compile/load the numba kernels, print the timings."""
    ap = argparse.ArgumentParser(prog="python -m orni_sim.model.backend",
                                 description="Compile (or load from the cache) the flight-model numba kernels.")
    ap.add_argument("--json", action="store_true", help="print the timings as JSON")
    a = ap.parse_args(argv)
    try:
        d = warm_up()
    except OrniError as e:
        print(f"orni_sim.model.backend: error: {e}", file=sys.stderr)
        return 2
    if a.json:
        print(json.dumps(d))
    else:
        print(" ".join(f"{k}={v:.3f}" if isinstance(v, float) else f"{k}={v}" for k, v in d.items()))
    return 0 if d["backend"] == "numba" else 1


if __name__ == "__main__":
    sys.exit(main())
