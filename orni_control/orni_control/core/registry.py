"""The controller registry: a controller is found by name, and the names exist here once.

    from orni_control.core import registry
    cls = registry.controller_class("pd")              # the MRAC (its PD law)
    cls = registry.controller_class("rate_p:RateP")    # a class outside the packages, on PYTHONPATH
    registry.names()                                   # ("pi", "pd", "indi"): every engine's mode list

A shipped controller is registered under its names in :data:`SHIPPED` (module, class); anything else is
named ``package.module:Class`` and imported on first use (a subclass of
``orni_control.core.controller.Controller``).  A name that resolves to nothing is a one-line ConfigError
naming what failed to import.  The scenario schema, the campaign, the sweep and the mrac node's ``mode``
parameter all resolve through :func:`controller_class`; the sweep report takes its modes from the data.
"""
from __future__ import annotations

import importlib

from orni_sim.base.errors import ConfigError

from orni_control.core.controller import Controller

#: the shipped controllers: name -> (module, class).  One line per controller.
SHIPPED = {
    "pi": ("orni_control.core.mrac", "MRAC"),      # MRAC, PI law (thesis Table 15)
    "pd": ("orni_control.core.mrac", "MRAC"),      # MRAC, PD law (thesis Table 16)
    "indi": ("orni_control.core.indi", "INDI"),    # incremental nonlinear dynamic inversion of q
}

_CACHE: dict = {}


def names() -> tuple:
    """The shipped controllers' names, in their order (the campaign's and the sweep's mode list)."""
    return tuple(SHIPPED)


def is_external(name: str) -> bool:
    """A ``package.module:Class`` name (a controller outside the packages)."""
    return ":" in str(name)


def controller_class(name: str, where: str = "controller.mode") -> type:
    """The Controller class of a name (shipped) or of ``package.module:Class``; ConfigError (one line,
    naming ``where``) if it is neither."""
    key = str(name)
    if key in _CACHE:
        return _CACHE[key]
    if key in SHIPPED:
        mod_name, cls_name = SHIPPED[key]
    elif is_external(key):
        mod_name, _, cls_name = key.partition(":")
        if not mod_name or not cls_name.isidentifier():
            raise ConfigError(f"'{where}': {key!r}: a controller outside the packages is named package.module:Class")
    else:
        raise ConfigError(f"'{where}': {key!r} is not a controller: one of {', '.join(SHIPPED)}, or "
                          "package.module:Class for your own")
    try:
        mod = importlib.import_module(mod_name)
    except Exception as exc:  # noqa: BLE001 -- any import failure is the user's to read, in one line
        what = f"{type(exc).__name__}: {exc}".splitlines()[0]
        raise ConfigError(f"'{where}': {key!r}: cannot import module {mod_name!r} ({what}); is its folder on "
                          "PYTHONPATH?") from None
    cls = getattr(mod, cls_name, None)
    if cls is None:
        raise ConfigError(f"'{where}': {key!r}: module {mod_name!r} has no {cls_name!r}")
    if not (isinstance(cls, type) and issubclass(cls, Controller)):
        raise ConfigError(f"'{where}': {key!r}: {cls_name} is not an orni_control.core.controller.Controller")
    if cls.Config is None:
        raise ConfigError(f"'{where}': {key!r}: {cls_name} sets no Config")
    _CACHE[key] = cls
    return cls


def engine_of(cls: type) -> str:
    """How the lanes run a controller class: ``compiled`` (its ``step_kernel``) or ``python``."""
    return "compiled" if getattr(cls, "step_kernel", None) is not None else "python"
