"""Serialized (CDR) orni messages without message objects: the lockstep hot path.

rclpy converts a message object to C and then to CDR on every ``publish`` (about 50 us for
orni_msgs/State here) and back on every take (about 65 us).  The orni messages are flat records of
numbers plus constant strings (``header.frame_id``, ControllerStatus ``mode``), so a precompiled
``struct`` layout packs them straight into the bytes that ``rclpy.serialization.serialize_message``
would produce -- byte for byte but for the alignment padding, which rclpy leaves uninitialized and
we zero; plain CDR (XCDR1) little endian, which is what the Fast DDS wheels write -- and ``Publisher.publish(bytes)`` sends them as they are.  Taking works the same way with
``create_subscription(..., raw=True)``.

Safety: :meth:`FixedCodec.self_check` packs a probe message with distinct values in every field and
compares the bytes with ``serialize_message`` of the same message (and decodes them back); a node
whose check fails (another RMW, big endian, XCDR2...) keeps the message-object path.  A message
whose strings differ from the ones the layout was built for (another frame_id, say) is decoded by
``deserialize_message`` instead: :meth:`decode` never guesses.  tests/test_cdr_codec.py checks
both directions on random values.
"""
from __future__ import annotations

import struct

import numpy as np

#: primitive ROS type -> (struct code, size in bytes)
_PRIM = {"double": ("d", 8), "float": ("f", 4), "boolean": ("?", 1), "octet": ("B", 1), "uint8": ("B", 1),
         "int8": ("b", 1), "char": ("B", 1), "uint16": ("H", 2), "int16": ("h", 2), "uint32": ("I", 4),
         "int32": ("i", 4), "uint64": ("Q", 8), "int64": ("q", 8)}
CDR_LE_HEADER = b"\x00\x01\x00\x00"     # encapsulation: plain CDR, little endian, no options
#: struct code -> numpy little-endian dtype (the batch reader, FixedCodec.columns)
_NP = {"d": "<f8", "f": "<f4", "?": "u1", "B": "u1", "b": "i1", "H": "<u2", "h": "<i2", "I": "<u4", "i": "<i4",
       "Q": "<u8", "q": "<i8"}


def leaves(msg_type, prefix: str = "") -> "list[tuple[str, str]]":
    """[(flattened field name, primitive type or 'string')] in wire order; TypeError on arrays."""
    import importlib

    out = []
    for name, typ in msg_type.get_fields_and_field_types().items():
        full = f"{prefix}{name}"
        if typ in _PRIM:
            out.append((full, typ))
        elif typ == "string" or typ.startswith("string<="):
            out.append((full, "string"))
        elif "/" in typ and "[" not in typ and "<" not in typ:
            pkg, t = typ.split("/")
            out += leaves(getattr(importlib.import_module(f"{pkg}.msg"), t), full + ".")
        else:
            raise TypeError(f"{full}: {typ} is not a fixed-layout field")
    return out


class FixedCodec:
    """Pack / unpack one message type whose strings have fixed values (``strings``: name -> value;
    unnamed strings are "").  ``names``: the numeric leaves, in wire order -- the order of the
    values :meth:`encode` takes and :meth:`decode` returns."""

    def __init__(self, msg_type, strings: "dict | None" = None):
        self.msg_type = msg_type
        strings = dict(strings or {})
        self.leaves = leaves(msg_type)
        self.names = [n for n, t in self.leaves if t != "string"]
        self.strings = {n: strings.get(n, "") for n, t in self.leaves if t == "string"}
        self.index = {n: i for i, n in enumerate(self.names)}
        # segments: runs of numeric fields, each followed by the constant bytes of one string
        # (its length word and its text); alignment counts from the end of the 4-byte header
        segs = []                     # [(struct format, number of values, constant bytes after)]
        fmt, nvals, pos = "<", 0, 0
        self.string_len_offsets = []  # (offset of the length word in the message, expected length)
        self.padding = []             # byte offsets of alignment padding (any value on the wire)
        self.offsets = {}             # numeric leaf -> byte offset in the message (header included)
        h = len(CDR_LE_HEADER)
        for name, typ in self.leaves:
            if typ == "string":
                raw = self.strings[name].encode("utf-8") + b"\x00"
                pad = (-pos) % 4
                self.padding += range(h + pos, h + pos + pad)
                fmt += f"{pad}x"
                self.string_len_offsets.append((len(CDR_LE_HEADER) + pos + pad, len(raw)))
                segs.append((fmt, nvals, len(raw).to_bytes(4, "little") + raw))
                pos += pad + 4 + len(raw)
                fmt, nvals = "<", 0
            else:
                code, size = _PRIM[typ]
                pad = (-pos) % size
                self.padding += range(h + pos, h + pos + pad)
                self.offsets[name] = h + pos + pad
                fmt += f"{pad}x{code}"
                nvals += 1
                pos += pad + size
        segs.append((fmt, nvals, b""))
        self.size = len(CDR_LE_HEADER) + pos
        self._segs = []
        off, first = len(CDR_LE_HEADER), 0
        for f, n, const in segs:
            st = struct.Struct(f)
            self._segs.append((st, off, first, first + n, const))
            off += st.size + len(const)
            first += n
        assert off == self.size and first == len(self.names)
        self.leaf_type = {n: t for n, t in self.leaves if t != "string"}
        self._single = self._segs[0][0] if len(self._segs) == 1 else None
        self.ok = True

    def encode(self, values) -> bytes:
        """Bytes of the message with these numeric values (in :attr:`names` order)."""
        if self._single is not None:
            return CDR_LE_HEADER + self._single.pack(*values)
        parts = [CDR_LE_HEADER]
        for st, _off, a, b, const in self._segs:
            parts.append(st.pack(*values[a:b]))
            parts.append(const)
        return b"".join(parts)

    def matches(self, data: bytes) -> bool:
        """Whether ``data`` has this layout (size, encapsulation, string lengths)."""
        if len(data) != self.size or data[:4] != CDR_LE_HEADER:
            return False
        for off, n in self.string_len_offsets:
            if int.from_bytes(data[off:off + 4], "little") != n:
                return False
        return True

    def peek(self, data: bytes, name: str):
        """Numeric field ``name`` read straight from ``data`` when the message has this layout up to
        that field (the encapsulation, and the length of every string before it), else None (the
        caller deserializes).  Strings after the field do not matter: ``run_id`` comes before
        ControllerStatus ``mode``, so its offset holds whatever the mode."""
        off = self.offsets[name]
        code, size = _PRIM[self.leaf_type[name]]
        if len(data) < off + size or data[:4] != CDR_LE_HEADER:
            return None
        for o, n in self.string_len_offsets:
            if o < off and int.from_bytes(data[o:o + 4], "little") != n:
                return None
        return struct.unpack_from("<" + code, data, off)[0]

    def decode(self, data: bytes) -> "tuple | None":
        """The numeric values (in :attr:`names` order), or None if ``data`` has another layout
        (the caller then uses ``rclpy.serialization.deserialize_message``)."""
        if not self.matches(data):
            return None
        if self._single is not None:
            return self._single.unpack_from(data, 4)
        out = ()
        for st, off, _a, _b, _const in self._segs:
            out += st.unpack_from(data, off)
        return out

    def columns(self, raw: "list[bytes]", names: "list[str]") -> "tuple[dict, list[int]]":
        """A batch of serialized messages -> ({name: float64 column}, indices of the messages with
        another layout).  The messages with this layout are read as one strided numpy view per
        field (the same values :meth:`decode` gives, as float64); the columns hold NaN at the other
        indices, which the caller decodes with ``deserialize_message``."""
        n = len(raw)
        ok = [self.matches(d) for d in raw]
        good = [i for i in range(n) if ok[i]]
        other = [i for i in range(n) if not ok[i]]
        out = {k: np.full(n, np.nan) for k in names}
        if good:
            joined = b"".join(raw[i] for i in good)
            m = len(good)
            idx = np.asarray(good)
            for k in names:
                code, _size = _PRIM[self.leaf_type[k]]
                view = np.ndarray((m,), dtype=_NP[code], buffer=joined, offset=self.offsets[k], strides=(self.size,))
                if m == n:
                    out[k] = view.astype(np.float64)
                else:
                    out[k][idx] = view
        return out, other

    def values_of(self, msg) -> list:
        """The numeric values of a message object, in :attr:`names` order."""
        out = []
        for n in self.names:
            v = msg
            for p in n.split("."):
                v = getattr(v, p)
            out.append(v)
        return out

    def self_check(self) -> bool:
        """Encode a probe message with distinct values everywhere; compare with rclpy's own bytes
        and decode back.  False -> do not use this codec (``self.ok`` is set)."""
        from rclpy.serialization import serialize_message

        m = self.msg_type()
        for k, (name, typ) in enumerate(self.leaves):
            parts = name.split(".")
            obj = m
            for p in parts[:-1]:
                obj = getattr(obj, p)
            if typ == "string":
                v = self.strings[name]
            elif typ == "boolean":
                v = bool(k % 2)
            elif typ in ("double", "float"):
                v = 0.5 + k * 1.25 if typ == "float" else 0.1 + k * 1.0000001
            elif typ in ("char", "octet"):
                v = bytes([k % 200]) if typ == "octet" else 65 + k % 26
            else:
                v = 7 + k
            try:
                setattr(obj, parts[-1], v)
            except (TypeError, AssertionError, ValueError):
                self.ok = False
                return False
        try:
            ref = bytearray(serialize_message(m))
            mine = self.encode(self.values_of(m))
            back = self.decode(bytes(ref))
        except (struct.error, TypeError, ValueError):
            self.ok = False
            return False
        if len(ref) == self.size:
            for i in self.padding:       # rclpy leaves padding bytes uninitialized; ours are zero
                ref[i] = 0
        self.ok = bool(bytes(ref) == mine and back is not None and list(back) == self.values_of(m))
        return self.ok
