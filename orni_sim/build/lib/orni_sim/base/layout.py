"""Flat-array layouts declared once: a field table gives every slot its offset, unit and meaning.

The kernels work on flat float64 arrays (the flight-model parameter vector, the controller's parameters
and state, a step's status, the lane loop's per-lane floats ...).  Each array's layout is ONE
:class:`Layout`; the integer offsets the kernels index with are generated from it and exported as
module constants (numba folds module-level ints), so no slot is numbered by hand::

    PI = Layout("pi", [F("kp", unit="1/s"), F("ki", unit="1/s^2"), F("anti_windup", kind="flag")])
    CP = Layout("cp", [F("dt", unit="s"), Block("pi", PI), F("inv", 17)])
    CP.export(globals(), "CP_")       # CP_DT = 0, CP_PI = 1 (block start), CP_PI_KP = 1, ..., N_CP

A field is a scalar (size 1) or a run of ``size`` slots; a :class:`Block` embeds another layout (a
controller part owns its parameter and state blocks).  :meth:`Layout.pack` / :meth:`Layout.unpack`
convert between mappings and arrays by name, so packing and unpacking follow the table.

Orientation: the offsets index the *field* axis.  One lane is a 1-D array ``a[I]``; a batch of lanes
is stored lane-major today (``a[lane, I]``); a structure-of-arrays batch (``a[I, lane]``, one field
contiguous over the lanes, for SIMD across lanes) uses the same offsets on the other axis, so the
layouts need no second design for it.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Iterable, Mapping

import numpy as np

KINDS = ("float", "flag", "int", "code")


@dataclass(frozen=True)
class F:
    """One field: ``size`` float64 slots; ``kind`` tells how to read them (flag: 0.0 / 1.0; int / code:
    an integral value stored as float); ``unit`` and ``doc`` for people and generated documentation."""
    name: str
    size: int = 1
    unit: str = ""
    doc: str = ""
    kind: str = "float"

    def __post_init__(self):
        if not self.name.isidentifier():
            raise ValueError(f"layout field {self.name!r}: not an identifier")
        if self.size < 1:
            raise ValueError(f"layout field {self.name!r}: size must be >= 1")
        if self.kind not in KINDS:
            raise ValueError(f"layout field {self.name!r}: kind must be one of {KINDS}")


@dataclass(frozen=True)
class Block:
    """Another layout embedded as a contiguous block (its fields get the block's prefix)."""
    name: str
    layout: "Layout"
    doc: str = ""

    @property
    def size(self) -> int:
        return self.layout.size


@dataclass(frozen=True)
class Slot:
    """A resolved field: its dotted path, offset and size in the outer array."""
    path: str
    offset: int
    size: int
    unit: str
    doc: str
    kind: str


@dataclass
class Layout:
    """An ordered table of fields of one flat float64 array (see the module docstring)."""
    name: str
    fields: list = field(default_factory=list)

    def __post_init__(self):
        self.fields = list(self.fields)
        names = [f.name for f in self.fields]
        dup = {n for n in names if names.count(n) > 1}
        if dup:
            raise ValueError(f"layout {self.name}: duplicate fields {sorted(dup)}")
        self._offsets: dict = {}
        off = 0
        for f in self.fields:
            self._offsets[f.name] = off
            off += f.size
        self.size = off
        self._leaves = None           # slots(), resolved once (pack and unpack run per controller / lane)

    # -- lookup -------------------------------------------------------------------------------
    def offset(self, path: str) -> int:
        """Offset of a field or of a block's field (``"pi.kp"``)."""
        head, _, rest = path.partition(".")
        if head not in self._offsets:
            raise KeyError(f"layout {self.name}: no field {head!r}")
        base = self._offsets[head]
        if not rest:
            return base
        f = self.field(head)
        if not isinstance(f, Block):
            raise KeyError(f"layout {self.name}: {head!r} is not a block")
        return base + f.layout.offset(rest)

    def field(self, name: str):
        for f in self.fields:
            if f.name == name:
                return f
        raise KeyError(f"layout {self.name}: no field {name!r}")

    @property
    def names(self) -> tuple:
        return tuple(f.name for f in self.fields)

    def slots(self, prefix: str = "", base: int = 0) -> list:
        """Every leaf field, blocks flattened, in array order (dotted paths)."""
        out = []
        for f in self.fields:
            off = base + self._offsets[f.name]
            if isinstance(f, Block):
                out += f.layout.slots(prefix + f.name + ".", off)
            else:
                out.append(Slot(prefix + f.name, off, f.size, f.unit, f.doc, f.kind))
        return out

    # -- constants for the kernels --------------------------------------------------------------
    def constants(self, prefix: str) -> dict:
        """{PREFIX_FIELD: offset} for every field and block (blocks: the block start, ``N_PREFIX_BLOCK`` its
        size, and its fields as PREFIX_BLOCK_FIELD), plus ``N_<PREFIX without '_'>`` = the size."""
        out = {}

        def walk(lay: "Layout", pre: str, base: int):
            for f in lay.fields:
                off = base + lay._offsets[f.name]
                key = pre + f.name.upper()
                out[key] = off
                if isinstance(f, Block):
                    out["N_" + key] = f.size
                    walk(f.layout, key + "_", off)
        walk(self, prefix, 0)
        out["N_" + prefix.rstrip("_")] = self.size
        return out

    def export(self, namespace: dict, prefix: str) -> dict:
        """Write :meth:`constants` into ``namespace`` (a module's ``globals()``); returns them."""
        c = self.constants(prefix)
        clash = [k for k in c if k in namespace and namespace[k] != c[k]]
        if clash:
            raise ValueError(f"layout {self.name}: constants already bound to other values: {clash}")
        namespace.update(c)
        return c

    # -- packing ------------------------------------------------------------------------------
    @property
    def leaves(self) -> list:
        """:meth:`slots` resolved once."""
        if self._leaves is None:
            self._leaves = self.slots()
        return self._leaves

    def zeros(self) -> np.ndarray:
        return np.zeros(self.size)

    def pack(self, values: Mapping, out: "np.ndarray | None" = None, *, complete: bool = True) -> np.ndarray:
        """An array from {dotted path: value} (a sequence for a field of size > 1; a flag from a bool).

        ``complete``: every leaf field must be given (a missing one is a KeyError naming it)."""
        a = self.zeros() if out is None else out
        given = dict(values)
        for s in self.leaves:
            if s.path not in given:
                if complete:
                    raise KeyError(f"layout {self.name}: no value for {s.path!r}")
                continue
            v = given.pop(s.path)
            if s.size == 1:
                a[s.offset] = float(v)
            else:
                a[s.offset:s.offset + s.size] = np.asarray(v, dtype=float).reshape(s.size)
        if given:
            raise KeyError(f"layout {self.name}: unknown fields {sorted(given)}")
        return a

    def unpack(self, a: "np.ndarray | Iterable") -> dict:
        """{dotted path: value} of an array (float / bool for a flag / int for int and code fields /
        a tuple for a field of size > 1)."""
        arr = np.asarray(a, dtype=float)
        if arr.shape[-1] < self.size:
            raise ValueError(f"layout {self.name}: array of {arr.shape[-1]} values, layout needs {self.size}")
        out = {}
        for s in self.leaves:
            if s.size > 1:
                out[s.path] = tuple(float(x) for x in arr[s.offset:s.offset + s.size])
                continue
            x = float(arr[s.offset])
            out[s.path] = x != 0.0 if s.kind == "flag" else (int(x) if s.kind in ("int", "code") else x)
        return out

    def describe(self) -> list:
        """Rows (offset, path, size, unit, doc) for documentation."""
        return [(s.offset, s.path, s.size, s.unit, s.doc) for s in self.slots()]
