"""Declarative configuration: frozen dataclasses whose fields carry their unit, range and meaning,
read by ONE generic loader that gives the project's one-line errors.

    @dataclass(frozen=True, kw_only=True)
    class PIConfig:
        kp_per_s: float = param(10.386, unit="1/s", min=0.0, max=1e4, doc="proportional gain")
        anti_windup: bool = param(False, doc="freeze the integrator on a tail limit")

    @dataclass(frozen=True, kw_only=True)
    class ControllerConfig:
        mode: str = param(choices=("pi", "pd"), doc="...")           # no default: required
        pi: PIConfig = section(PIConfig, doc="sec 5.3")

    cfg = load(ControllerConfig, mapping, source="config/control_pi.yaml")
    cfg.pi.kp_per_s                     # typed, range-checked
    describe(ControllerConfig)          # [(key, type, unit, range, default, doc), ...] for docs/tests
    as_mapping(cfg)                     # back to the nested YAML mapping (round-trips through load)

A field's type decides the check (``float``: a finite number within [min, max]; ``int``; ``bool``:
true/false; ``str``: a string, one of ``choices`` when given; a dataclass: a nested section).  A
field without ``param``/``section`` metadata is not read from the file (derived or set by code).
Unknown keys are rejected (naming the key) unless listed in ``allow``.  Messages are those of
:class:`orni_sim.base.configio.Validator`: ``<source>: '<dotted.key>': <what is wrong>``.
"""
from __future__ import annotations

import functools
import types
import typing
from dataclasses import MISSING, field, fields, is_dataclass
from typing import Any, Iterable

from orni_sim.base.configio import Validator
from orni_sim.base.errors import ConfigError

_META = "orni"


def param(default: Any = MISSING, *, unit: str = "", min: "float | None" = None, max: "float | None" = None,
          exclusive_min: bool = False, exclusive_max: bool = False, choices: "Iterable[str] | None" = None,
          doc: str = "", key: "str | None" = None) -> Any:
    """A scalar field read from the file.  No ``default``: the key is required.  ``key``: the file's
    name for the field when it differs from the attribute name."""
    md = {"kind": "param", "unit": unit, "min": min, "max": max, "exclusive_min": exclusive_min,
          "exclusive_max": exclusive_max, "choices": tuple(choices) if choices else None, "doc": doc,
          "key": key}
    return field(default=default, metadata={_META: md})


def section(cls: type, *, required: bool = True, doc: str = "", key: "str | None" = None) -> Any:
    """A nested mapping loaded into the dataclass ``cls``.  ``required``: the file must name the
    section (a truncated file would otherwise run on defaults); otherwise its fields' defaults apply."""
    md = {"kind": "section", "required": required, "doc": doc, "key": key}
    if required:
        return field(metadata={_META: md})
    return field(default_factory=cls, metadata={_META: md})


def _meta(f) -> "dict | None":
    return f.metadata.get(_META)


def _key(f) -> str:
    md = _meta(f)
    return (md or {}).get("key") or f.name


@functools.lru_cache(maxsize=None)
def _hints(cls) -> dict:
    """The field types of a config class (resolved once per class: ~1 ms a call otherwise)."""
    return typing.get_type_hints(cls)


def load(cls: type, data: dict, source: str = "config", *, allow: Iterable[str] = ("notes",),
         prefix: str = "") -> Any:
    """Build ``cls`` from the nested mapping ``data`` (ConfigError: one line naming the key)."""
    if not isinstance(data, dict):
        raise ConfigError(f"{source}: {(prefix or 'top level')!r}: must be a mapping, got {type(data).__name__}")
    v = Validator(data, source=source)
    obj = _build(cls, v, prefix)
    v.no_unknown_keys(under=prefix.rstrip("."), allow=allow)
    return obj


def load_from(v: Validator, cls: type, prefix: str) -> Any:
    """Build ``cls`` from the section ``prefix`` of a Validator another loader is using (the keys are
    marked read there; the caller checks unknown keys)."""
    return _build(cls, v, prefix + "." if prefix and not prefix.endswith(".") else prefix)


def _entries(cls: type, prefix: str):
    """(field, its metadata, its dotted file key, its type) of every field read from a file."""
    hints = _hints(cls)
    for f in fields(cls):
        md = _meta(f)
        if md is not None and f.init:
            yield f, md, prefix + _key(f), hints[f.name]


def _build(cls: type, v: Validator, prefix: str) -> Any:
    kw = {}
    for f, md, key, tp in _entries(cls, prefix):
        if md["kind"] == "section":
            if v.has(key):
                v.mapping(key)
            elif md["required"]:
                raise ConfigError(f"{v.source}: '{v.key_prefix}{key}': missing required section (truncated file?)")
            kw[f.name] = _build(tp, v, key + ".")
            continue
        kw[f.name] = _read(v, key, tp, md, f.default)
    return cls(**kw)


def _read(v: Validator, key: str, tp: Any, md: dict, default: Any) -> Any:
    args = () if default is MISSING else (default,)
    optional = False
    origin = typing.get_origin(tp)
    if origin is typing.Union or origin is types.UnionType:
        members = [a for a in typing.get_args(tp) if a is not type(None)]
        optional = len(members) < len(typing.get_args(tp))
        tp = members[0]
    if optional and v.raw(key, None) is None:        # absent or null: the default (None)
        return default if default is not MISSING else None
    if tp is bool:
        return v.boolean(key, *args)
    if tp is int:
        return v.integer(key, *args, min=md["min"], max=md["max"])
    if tp is float:
        return v.number(key, *args, min=md["min"], max=md["max"], exclusive_min=md["exclusive_min"],
                        exclusive_max=md["exclusive_max"])
    if tp is str:
        if md["choices"]:
            return v.choice(key, list(md["choices"]), *args)
        return v.string(key, *args)
    raise TypeError(f"schema: field {key!r} has an unsupported type {tp!r}")


def as_mapping(obj: Any) -> dict:
    """The nested mapping (file keys) of a loaded config: ``load(type(obj), as_mapping(obj))`` == obj."""
    out = {}
    for f in fields(obj):
        md = _meta(f)
        if md is None or not f.init:
            continue
        val = getattr(obj, f.name)
        out[_key(f)] = as_mapping(val) if md["kind"] == "section" else val
    return out


def describe(cls: type, prefix: str = "") -> list[dict]:
    """One row per file key: ``key``, ``type``, ``unit``, ``range``, ``default``, ``doc`` (for docs and
    the parameter tables)."""
    rows = []
    for f, md, key, tp in _entries(cls, prefix):
        if md["kind"] == "section":
            rows.extend(describe(tp, key + "."))
            continue
        rng = ""
        if md["choices"]:
            rng = " | ".join(md["choices"])
        elif md["min"] is not None or md["max"] is not None:
            lo = "-inf" if md["min"] is None else f"{md['min']:g}"
            hi = "inf" if md["max"] is None else f"{md['max']:g}"
            rng = ("(" if md["exclusive_min"] else "[") + f"{lo}, {hi}" + (")" if md["exclusive_max"] else "]")
        name = getattr(tp, "__name__", str(tp).replace("typing.", ""))
        rows.append({"key": key, "type": name, "unit": md["unit"], "range": rng,
                     "default": None if f.default is MISSING else f.default, "doc": md["doc"]})
    return rows


def bounds(cls: type, name: str) -> dict:
    """The range of field ``name`` of ``cls`` as Validator keywords (``min``, ``max``, ...): a node
    parameter that sets the same value checks it with the same range."""
    md = _meta(next(f for f in fields(cls) if f.name == name))
    out = {k: md[k] for k in ("min", "max") if md[k] is not None}
    out.update({k: True for k in ("exclusive_min", "exclusive_max") if md[k]})
    return out


def is_config(obj: Any) -> bool:
    return is_dataclass(obj) and any(_meta(f) for f in fields(obj))
