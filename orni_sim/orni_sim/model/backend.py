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

from orni_sim.errors import OrniError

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
