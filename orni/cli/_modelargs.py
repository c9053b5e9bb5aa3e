"""Shared argument helpers for the model CLIs (finite-number parsing with one-line errors)."""
from __future__ import annotations

import argparse
import json
import math

from orni_sim.model.aircraft import load_aircraft


def finite(name, min_value=None, exclusive_min=False):
    def parse(text):
        try:
            x = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
        if not math.isfinite(x):
            raise argparse.ArgumentTypeError(f"must be finite, got {text!r}")
        if min_value is not None and (x < min_value or (exclusive_min and x == min_value)):
            raise argparse.ArgumentTypeError(f"must be {'>' if exclusive_min else '>='} {min_value}, got {text}")
        return x
    return parse


def default_aircraft():
    """The embedded aircraft config (slowhawk.yaml): the help texts read their defaults from it, so that
    a help text cannot state a default the config no longer has."""
    return load_aircraft(None)


def add_airspeed(p, symbol: str) -> None:
    """``--airspeed-fts`` (default None: the config's simulation.trim_airspeed_fts, see :func:`airspeed_of`)."""
    p.add_argument("--airspeed-fts", type=finite("--airspeed-fts", 0.0, exclusive_min=True), default=None,
                   help=f"airspeed {symbol} (ft/s); default: the config's simulation.trim_airspeed_fts "
                        f"({default_aircraft().sim.trim_airspeed_fts:g} in the embedded slowhawk.yaml)")


def airspeed_of(args, ac) -> float:
    return ac.sim.trim_airspeed_fts if args.airspeed_fts is None else args.airspeed_fts


def _plain(v):
    if isinstance(v, dict):
        return {k: _plain(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_plain(x) for x in v]
    try:
        return float(v) if not isinstance(v, (bool, int, str)) else v
    except (TypeError, ValueError):
        return str(v)


def dump_json(d) -> str:
    return json.dumps(_plain(d), indent=2, sort_keys=False)


def print_table(d, indent=""):
    for k, v in d.items():
        if isinstance(v, dict):
            print(f"{indent}{k}:")
            print_table(v, indent + "  ")
        elif isinstance(v, (list, tuple)):
            print(f"{indent}{k:32s} " + ", ".join(f"{x:.6g}" if isinstance(x, float) else str(x) for x in v))
        elif isinstance(v, float):
            print(f"{indent}{k:32s} {v:.6g}")
        else:
            print(f"{indent}{k:32s} {v}")
