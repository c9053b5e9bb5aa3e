"""The thesis's Chapter 6 figure ranges (``config/thesis_figures.yaml``), validated on load.

    from orni.thesis_figures import thesis_figures
    figs = thesis_figures()          # {run name: {"figures": "Figs 44-46", "ranges": {"u": (15.0, 15.4), ...}}}

Signals (units): ``u`` ft/s, ``alpha`` / ``theta`` / ``it`` rad, ``q`` rad/s, ``abc`` rad/s^2.
"""
from __future__ import annotations

from functools import lru_cache

from orni_sim.base.configio import Validator, load_yaml
from orni_sim.base.resources import config_file

SIGNALS = {"u": "ft/s", "alpha": "rad", "theta": "rad", "q": "rad/s", "it": "rad", "abc": "rad/s^2"}


@lru_cache(maxsize=1)
def thesis_figures() -> dict:
    path = config_file("thesis_figures.yaml")
    raw = load_yaml(path)
    v = Validator(raw, source=str(path))
    out = {}
    for name in raw:
        fig = v.string(f"{name}.figures")
        rng = {}
        for sig in SIGNALS:
            if v.has(f"{name}.{sig}"):
                lo, hi = v.vector(f"{name}.{sig}", 2, min=-100.0, max=100.0)
                if not hi > lo:
                    raise v._err(f"{name}.{sig}", f"must be [low, high] with high > low, got {[lo, hi]}")
                rng[sig] = (lo, hi)
        out[name] = {"figures": fig, "ranges": rng}
    v.no_unknown_keys()
    return out
