"""Load and validate YAML configuration: one-line errors that name the key.

Usage::

    raw = load_yaml(path)                       # ConfigError on missing file / bad YAML
    v = Validator(raw, source=str(path))
    rho = v.number("air.density_slug_ft3", min=0.0, exclusive_min=True)
    mode = v.choice("controller.mode", ["pi", "pd"])
    v.no_unknown_keys()                         # ConfigError naming any key never read

Keys are dotted paths into nested mappings.  Every accessor records the key it
read, so :meth:`Validator.no_unknown_keys` can reject typos.
"""
from __future__ import annotations

import copy
import math
from pathlib import Path
from typing import Any, Iterable, Sequence

import yaml

from orni_sim.base.errors import ConfigError

_MISSING = object()


#: libyaml's parser when PyYAML has it (the same constructors, so the same values; 10x faster)
_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)
#: parsed files by (path, mtime, size): a sweep resolves thousands of runs from the same few files
_CACHE: dict = {}


def load_yaml(path: "str | Path") -> dict:
    """Read a YAML mapping (a fresh copy each call).  ConfigError (one line) if absent, unreadable or
    not a mapping."""
    p = Path(path)
    try:
        st = p.stat()
    except OSError:
        st = None
    if st is None or not p.is_file():
        raise ConfigError(f"{p}: file not found")
    key = (str(p.resolve()), st.st_mtime_ns, st.st_size)
    if key in _CACHE:
        return copy.deepcopy(_CACHE[key])
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{p}: cannot read: {exc}") from None
    try:
        data = yaml.load(text, Loader=_LOADER)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" line {mark.line + 1} column {mark.column + 1}" if mark else ""
        problem = getattr(exc, "problem", None) or type(exc).__name__
        raise ConfigError(f"{p}:{where}: invalid YAML: {problem}") from None
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ConfigError(f"{p}: top level must be a mapping, got {type(data).__name__}")
    if len(_CACHE) > 256:
        _CACHE.clear()
    _CACHE[key] = data
    return copy.deepcopy(data)


class Validator:
    """Typed, range-checked access to a nested mapping by dotted key."""

    def __init__(self, data: dict, source: str = "config", key_prefix: str = ""):
        self.data = data
        self.source = source
        self.key_prefix = key_prefix          # prepended to keys in messages (a mapping inside a list)
        self.read: set[str] = set()

    # -- plumbing ------------------------------------------------------------
    def _err(self, key: str, msg: str) -> ConfigError:
        return ConfigError(f"{self.source}: '{self.key_prefix}{key}': {msg}")

    def has(self, key: str) -> bool:
        return self._get(key, _MISSING) is not _MISSING

    def _get(self, key: str, default: Any) -> Any:
        node: Any = self.data
        for part in key.split("."):
            if not isinstance(node, dict) or part not in node:
                return default
            node = node[part]
        return node

    def raw(self, key: str, default: Any = _MISSING) -> Any:
        val = self._get(key, _MISSING)
        self._mark(key)
        if val is _MISSING:
            if default is _MISSING:
                raise self._err(key, "missing required key")
            return default
        return val

    def _mark(self, key: str) -> None:
        parts = key.split(".")
        for i in range(1, len(parts) + 1):
            self.read.add(".".join(parts[:i]))

    # -- typed accessors -----------------------------------------------------
    def number(self, key: str, default: Any = _MISSING, *, min: "float | None" = None,
               max: "float | None" = None, exclusive_min: bool = False,
               exclusive_max: bool = False) -> float:
        val = self.raw(key, default)
        return self.check_number(key, val, min=min, max=max,
                                 exclusive_min=exclusive_min, exclusive_max=exclusive_max)

    def check_number(self, key: str, val: Any, *, min=None, max=None,
                     exclusive_min=False, exclusive_max=False) -> float:
        if isinstance(val, bool) or not isinstance(val, (int, float)):
            raise self._err(key, f"must be a number, got {type(val).__name__} {val!r}")
        x = float(val)
        if math.isnan(x) or math.isinf(x):
            raise self._err(key, f"must be finite, got {val!r}")
        if min is not None and (x < min or (exclusive_min and x == min)):
            raise self._err(key, f"{x!r} out of range: must be {'>' if exclusive_min else '>='} {min}")
        if max is not None and (x > max or (exclusive_max and x == max)):
            raise self._err(key, f"{x!r} out of range: must be {'<' if exclusive_max else '<='} {max}")
        return x

    def integer(self, key: str, default: Any = _MISSING, *, min: "int | None" = None,
                max: "int | None" = None) -> int:
        val = self.raw(key, default)
        if isinstance(val, bool) or not isinstance(val, int):
            raise self._err(key, f"must be an integer, got {type(val).__name__} {val!r}")
        if min is not None and val < min:
            raise self._err(key, f"{val} out of range: must be >= {min}")
        if max is not None and val > max:
            raise self._err(key, f"{val} out of range: must be <= {max}")
        return int(val)

    def boolean(self, key: str, default: Any = _MISSING) -> bool:
        val = self.raw(key, default)
        if not isinstance(val, bool):
            raise self._err(key, f"must be true or false, got {val!r}")
        return val

    def string(self, key: str, default: Any = _MISSING) -> str:
        val = self.raw(key, default)
        if not isinstance(val, str):
            raise self._err(key, f"must be a string, got {type(val).__name__} {val!r}")
        return val

    def choice(self, key: str, allowed: Sequence[str], default: Any = _MISSING) -> str:
        val = self.raw(key, default)
        if val not in allowed:
            raise self._err(key, f"{val!r} is not one of {', '.join(map(str, allowed))}")
        return val

    def vector(self, key: str, length: int, default: Any = _MISSING, **rng) -> list[float]:
        val = self.raw(key, default)
        if not isinstance(val, (list, tuple)) or len(val) != length:
            raise self._err(key, f"must be a list of {length} numbers, got {val!r}")
        return [self.check_number(f"{key}[{i}]", x, **rng) for i, x in enumerate(val)]

    def mapping(self, key: str, default: Any = _MISSING) -> dict:
        val = self.raw(key, default)
        if not isinstance(val, dict):
            raise self._err(key, f"must be a mapping, got {type(val).__name__}")
        return val

    def optional(self, key: str, read, *args, **kw):
        """``read(key, *args, **kw)`` (one of the accessors above) when ``key`` is set and not None,
        else None: the node parameters whose unset value means "from the scenario"."""
        return read(key, *args, **kw) if self.raw(key, None) is not None else None

    # -- completeness ----------------------------------------------------------
    def no_unknown_keys(self, under: str = "", allow: Iterable[str] = ()) -> None:
        """Raise ConfigError naming the first key (depth-first) that was never read."""
        allowed = set(allow)

        def walk(node: Any, prefix: str) -> None:
            if not isinstance(node, dict):
                return
            for k, v in node.items():
                key = f"{prefix}.{k}" if prefix else str(k)
                if key in allowed:
                    continue
                if key not in self.read:
                    raise self._err(key, "unknown key")
                walk(v, key)

        start = self._get(under, {}) if under else self.data
        walk(start, under)


def deep_merge(base: dict, over: dict) -> dict:
    """A deep copy of ``base`` with the nested mapping ``over`` merged in (``over`` wins)."""
    out = copy.deepcopy(base)
    for k, val in over.items():
        if isinstance(val, dict) and isinstance(out.get(k), dict):
            out[k] = deep_merge(out[k], val)
        else:
            out[k] = copy.deepcopy(val)
    return out
