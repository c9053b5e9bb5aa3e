"""The flight model's kernels: THE implementation of every equation of the plant, once (docs/model.md).

=================  ==========================================================================================
``layout.py``      the flat arrays, each declared once: the parameter vector P (``I_*``, its section table
                   ``A_*``), the outputs (``O_*``), the wing cache (``WC_*``), the cycle rows (``C_*``);
                   the packers ``pack_wing`` / ``pack_tail`` / ``pack_params`` (plain Python)
``wing.py``        Appendix A: the strips with the stall criterion and margin, the held mask, the strip
                   arm sums, a wing's body force, the cycle, the flap kinematics
``tail.py``        Appendix B: the tail loads, its pitching moment and slope; the actuator rule
``multibody.py``   the three bodies' 6x6 system and its solve, the accelerations, the dynamic inverse's
                   pitch inertia terms, gravity in body axes, the Euler angles
``dynamics.py``    the 14-state derivative, RK4 with stall location, the outputs, the one-call control step
``episode.py``     the per-step rules of an episode (failure onset, divergence envelope, a value's ROS round
                   trip): kernels of the same kind, NOT part of this namespace
=================  ==========================================================================================

This package's namespace is the flight model in one: every public kernel, layout, constant and packer of
``layout``, ``wing``, ``tail``, ``multibody`` and ``dynamics`` (``from orni_sim.model import kernels``;
``kernels.step_eval_cached``, ``kernels.O_WDOT``, ``kernels.pack_params``).  The controller and the lane
loop call it so; the Python API (``FlightDynamics``, ``WingMST``, ``tail``, ``Plant``) wraps it.

One source, run two ways (:mod:`orni_sim.model.backend`; the pattern of :mod:`orni_sim.base.kernelkit`):

* ``numba`` (default): every kernel is ``@njit(cache=True, fastmath=False)`` (IEEE semantics, no
  reassociation, no parallel), cached in ``__pycache__`` next to its file (or in ``$NUMBA_CACHE_DIR``;
  written atomically, so concurrent processes may compile and load at the same time);
* ``python``: :data:`plain` -- this namespace with every kernel its plain-Python twin: the SAME code
  objects (``py_func.__code__``), each module's bound to the plain twins of the kernel modules it calls
  (``_w``, ``_t``, ``_mb``), so a plain kernel calls only plain kernels.  Without numba every kernel is
  plain already and ``plain`` is this package.  Tests: the two agree bit for bit (tests/test_model_backend.py).

Cache stamps: numba keys a cached kernel on its own file only, so each module names the modules it calls
(``KernelSet(depends_on=...)``) and its cache is stamped with their content: editing ``wing.py``
recompiles ``dynamics.py``'s kernels, and a kernel module that calls this package (the controller's, the
lane loop's) depends on this file, which depends on every module above.

The independent oracles these kernels are tested against live in ``tests/oracles/`` (the general 6x6
Newton-Euler form, the statement-by-statement Appendix A transcription), not here.

Units: thesis US customary (ft, slug, lbf, s, rad); body FRD at the body cg, world NED.
"""
from __future__ import annotations

import types

from orni_sim.base.kernelkit import NUMBA_ERROR, KernelSet
from orni_sim.model.kernels import dynamics, layout, multibody, tail, wing

#: the modules of the flight model, each after the ones it calls
PARTS = (layout, wing, tail, multibody, dynamics)
#: those with kernels (``part.kernel``: their KernelSet, ``part.plain``: their plain-Python form)
KERNEL_PARTS = (wing, tail, multibody, dynamics)

#: no kernels of its own: the cache stamp of the kernel modules that call this namespace
kernel = KernelSet(__name__, __file__, depends_on=PARTS)

#: names a part uses but does not define (imports), and each part's own machinery
_NOT_EXPORTED = {"annotations", "math", "np", "KernelSet", "Layout", "F", "Block", "kernel", "plain"}


def _exports(part) -> dict:
    return {k: v for k, v in vars(part).items()
            if not k.startswith("_") and k not in _NOT_EXPORTED and not isinstance(v, types.ModuleType)}


def _collect() -> dict:
    out: dict = {}
    for part in PARTS:
        for k, v in _exports(part).items():
            if k in out and out[k] is not v:
                raise ImportError(f"orni_sim.model.kernels: {k!r} is defined twice ({part.__name__})")
            out[k] = v
    return out


globals().update(_collect())

#: every kernel of the flight model, private ones included: {"module.name": the kernel (compiled with numba)}
KERNELS = {f"{p.__name__.rsplit('.', 1)[1]}.{n}": getattr(p, n) for p in KERNEL_PARTS for n in p.kernel.names}

#: this namespace as plain Python (the ``python`` backend): every kernel its part's plain twin, and
#: ``plain.wing`` etc. the parts' plain forms
plain = kernel.plain_module({
    **{p.__name__.rsplit(".", 1)[1]: p.plain for p in KERNEL_PARTS},
    **{n: getattr(p.plain, n) for p in KERNEL_PARTS for n in p.kernel.names if n in globals()},
})
