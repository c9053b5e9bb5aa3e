"""The one-source pattern of every kernel module (docs/model.md sec 7).

A kernel module (the flight model's ``orni_sim.model.kernels.{wing, tail, multibody, dynamics}``, the
episode rules ``orni_sim.model.kernels.episode``, the controller ``orni_control.core.kernels``, the lane
loop ``orni.lane_kernels``) writes every equation once as a numba-compilable function and decorates it
with its :class:`KernelSet`::

    kernel = KernelSet(__name__, __file__, depends_on=(physics_module,))
    @kernel
    def pi_step(kp, ki, dt, integral, freeze, e): ...

* with numba: ``njit(cache=True, fastmath=False)`` (IEEE semantics, no reassociation, no parallel), as
  the physics kernels;
* the plain form (``KernelSet.plain_module``): a module whose kernels are
  ``types.FunctionType(k.py_func.__code__, <its own globals>)`` -- the very code objects -- with every
  kernel name, and every kernel module it calls through a module alias (``_sk.step_eval(...)``), bound
  to the plain twins, so a plain kernel calls only plain kernels;
* without numba the decorator returns the function itself and the module already is the plain form.

**Cache dependencies.**  numba keys a cached kernel on its own source file only; a kernel that calls
kernels of another file would keep its cached machine code after that file changed.  Each kernel
module therefore names the kernel modules it calls (``depends_on``), and :class:`_DependentLocator`
(inserted first in numba's cache-locator list) stamps its cache with the content of every file it
depends on, transitively: editing the physics recompiles the controller and the lane loop.
"""
from __future__ import annotations

import functools
import hashlib
import os
import sys
import types

try:                                   # numba is optional: without it the kernels run as plain Python
    from numba import njit as _njit
    NUMBA_ERROR: "str | None" = None
except ImportError as _e:              # numba (or llvmlite) missing or broken
    _njit = None
    NUMBA_ERROR = str(_e).splitlines()[0] if str(_e) else type(_e).__name__

#: source file (absolute) -> the source files its kernels depend on (itself excluded)
_DEPENDS: dict = {}


@functools.lru_cache(maxsize=None)
def _digest(path: str, mtime_ns: int, size: int) -> str:
    with open(path, "rb") as fh:
        return hashlib.sha256(fh.read()).hexdigest()


def _file_digest(path: str) -> str:
    """sha256 of a file's content (re-read only when its mtime or size changed)."""
    st = os.stat(path)
    return _digest(path, st.st_mtime_ns, st.st_size)


def dependency_files(path: str) -> tuple:
    """Every source file the kernels of ``path`` depend on, transitively (sorted, ``path`` excluded)."""
    seen, todo = set(), [os.path.abspath(path)]
    while todo:
        for d in _DEPENDS.get(todo.pop(), ()):
            if d not in seen:
                seen.add(d)
                todo.append(d)
    seen.discard(os.path.abspath(path))
    return tuple(sorted(seen))


if _njit is not None:
    from numba.core import caching as _caching

    #: numba's cache implementation (``CacheImpl`` in numba 0.68, ``_CacheImpl`` before)
    _CACHE_IMPL = getattr(_caching, "CacheImpl", None) or getattr(_caching, "_CacheImpl")

    class _DependentLocator(_caching._CacheLocator):
        """numba's own locator for the file, with the stamp extended by the dependencies' contents."""

        def __init__(self, inner, deps):
            self._inner = inner
            self._deps = deps

        def ensure_cache_path(self):
            self._inner.ensure_cache_path()

        def get_cache_path(self):
            return self._inner.get_cache_path()

        def get_source_stamp(self):
            return (self._inner.get_source_stamp(), tuple((d, _file_digest(d)) for d in self._deps))

        def get_disambiguator(self):
            return self._inner.get_disambiguator()

        @classmethod
        def from_function(cls, py_func, py_file):
            key = os.path.abspath(py_file)
            if key not in _DEPENDS:
                return None
            for other in _CACHE_IMPL._locator_classes:
                if other is cls:
                    continue
                inner = other.from_function(py_func, py_file)
                if inner is not None:
                    return cls(inner, dependency_files(key))
            return None

    if _DependentLocator not in _CACHE_IMPL._locator_classes:
        _CACHE_IMPL._locator_classes.insert(0, _DependentLocator)


def _module_file(mod) -> str:
    return os.path.abspath(mod.__file__)


class KernelSet:
    """The decorator of one kernel module, and the module's plain-Python twin (see the module docstring).

    ``module_name``: the kernel module's ``__name__``; ``depends_on``: the kernel modules its kernels
    call (each imported under an alias in the kernel module; the plain twin binds that alias to the
    dependency's plain twin, given to :meth:`plain_module`).
    """

    def __init__(self, module_name: str, module_file: str, depends_on=()):
        self.module_name = module_name
        self.names: list = []
        _DEPENDS[os.path.abspath(module_file)] = tuple(_module_file(m) for m in depends_on)
        self._plain = None

    def __call__(self, fn):
        self.names.append(fn.__name__)
        if _njit is None:
            return fn
        return _njit(cache=True, fastmath=False)(fn)

    def typed(self, signature):
        """The decorator for a kernel compiled eagerly for one explicit ``signature`` (a numba type, or
        None without numba): what a first-class function argument needs -- the controller step the lane
        loop takes (``orni_control.core.controller.STEP_SIGNATURE``)."""
        def deco(fn):
            self.names.append(fn.__name__)
            if _njit is None or signature is None:
                return fn
            return _njit(signature, cache=True, fastmath=False)(fn)
        return deco

    def plain_module(self, aliases: "dict | None" = None, variant: str = "python") -> types.ModuleType:
        """The kernel module with every kernel as plain Python (built once per ``variant``).

        ``aliases``: {global name in the kernel module: the module that name calls} -- the plain twin of
        that dependency (``variant`` "python"), or another module (e.g. the lane loop as plain Python
        calling the COMPILED physics: the Python lanes of a controller without a compiled step).
        Without numba every kernel already is plain and the module itself is returned.
        """
        if self._plain is None:
            self._plain = {}
        if variant not in self._plain:
            src = sys.modules[self.module_name]
            if _njit is None:
                self._plain[variant] = src
            else:
                mod = types.ModuleType(f"{self.module_name}[{variant}]", src.__doc__)
                g = mod.__dict__
                g.update({k: v for k, v in vars(src).items() if k not in ("__name__", "__doc__", "__spec__")})
                g.update(aliases or {})
                for name in self.names:
                    f = getattr(src, name).py_func
                    g[name] = types.FunctionType(f.__code__, g, f.__name__, f.__defaults__, f.__closure__)
                self._plain[variant] = mod
        return self._plain[variant]
