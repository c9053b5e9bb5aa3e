"""Choice of the flight-model backend: ``"numba"`` (compiled kernels, default) or ``"numpy"`` (reference).

    resolve_backend(None)      -> $ORNI_BACKEND if set, else "numba"
    resolve_backend("numpy")   -> "numpy" (an explicit argument wins over $ORNI_BACKEND)
    kernels()                  -> the orni_sim.model._kernels module, or None if numba cannot be imported

If numba is requested but cannot be imported, the numpy backend is used and ONE warning line is
written to stderr (once per process).  A bad name raises OrniError naming ``backend`` or ``ORNI_BACKEND``.
Both backends compute the same equations (tests: equal to <= 1e-12 relative); the numba one is ~20x faster.
"""
from __future__ import annotations

import os
import sys

from orni_sim.base.errors import OrniError

BACKENDS = ("numba", "numpy")
ENV_VAR = "ORNI_BACKEND"

_KERNELS = None
_KERNELS_ERR: "str | None" = None
_WARNED = False


def kernels():
    """The compiled-kernel module, or None (with the import error kept for the warning)."""
    global _KERNELS, _KERNELS_ERR
    if _KERNELS is None and _KERNELS_ERR is None:
        try:
            from orni_sim.model import _kernels
            _KERNELS = _kernels
        except ImportError as e:     # numba (or llvmlite) missing or broken
            _KERNELS_ERR = str(e).splitlines()[0] if str(e) else type(e).__name__
    return _KERNELS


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
    if not isinstance(backend, str) or backend not in BACKENDS:
        raise OrniError(f"{src}: must be one of {', '.join(BACKENDS)}, got {backend!r}")
    if backend == "numba" and kernels() is None:
        if not _WARNED:
            _WARNED = True
            print(f"orni: warning: numba unavailable ({_KERNELS_ERR}); using the slower numpy flight-model backend",
                  file=sys.stderr, flush=True)
        return "numpy"
    return backend


def warm_up(aircraft=None) -> dict:
    """Compile (cold cache) or load (warm cache) every kernel entry point; returns timings in s.

    Run once after installing or editing the kernels (``python -m orni_sim.model.backend``) so that the
    first simulation does not pay the JIT compile (~10 s on this 2-core machine).
    """
    import math
    import time

    import numpy as np

    t0 = time.perf_counter()
    if resolve_backend("numba") != "numba":
        return {"backend": "numpy", "total_s": 0.0}
    from orni_sim.model.aircraft import load_aircraft
    from orni_sim.model.fastdyn import FastDynamics

    ac = aircraft or load_aircraft()
    fd = FastDynamics(ac, backend="numba")
    K, P = fd._K, fd._P
    om = 2.0 * math.pi * ac.wing.flap_frequency_hz
    x = np.array([0, 0, 0, 1, 0, 0, 0, 15.6, 0, 0.5, 0, 0, 0, 0.0])
    par = (0.17, 0.0, 1.0, 1.0, om)
    t_imp = time.perf_counter() - t0
    times = {}
    for name, fn in (("wing_loads", lambda: fd.wing_loads(15.6, 0.1, 0.2, om)),
                     ("stall_margin", lambda: K.stall_margin(P, 15.6, 0.1, 0.2, om, 0.0, np.empty(fd.wing.y.size))),
                     ("tail_loads", lambda: K.tail_loads(P, 15.6, 0.0, 0.5, 0.03, 0.0, 0.1, 0.0, 1.0, 1.0)),
                     ("pairwise_sum", lambda: K.pairwise_sum(np.ones(12), 12)),
                     ("deriv", lambda: fd.deriv(x, par)),
                     ("integrate", lambda: fd.integrate(x, 0.005, 1, par)),
                     ("evaluate", lambda: fd.evaluate(x, par)),
                     ("step_eval", lambda: fd.step_eval(x, 0.005, 1, par))):
        t = time.perf_counter()
        fn()
        times[name + "_s"] = time.perf_counter() - t
    cache_dir = os.environ.get("NUMBA_CACHE_DIR") or os.path.join(os.path.dirname(K.__file__), "__pycache__")
    return dict(backend="numba", import_s=t_imp, **times, total_s=time.perf_counter() - t0, cache_dir=cache_dir)


def main(argv=None) -> int:
    """``python -m orni_sim.model.backend [--json]``: compile/load the numba kernels, print the timings."""
    import argparse
    import json

    from orni_sim.ros.env import ensure_ros_env

    ensure_ros_env()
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
