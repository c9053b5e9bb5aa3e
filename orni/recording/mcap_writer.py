"""A rosbag2-profile MCAP writer.

What it writes (the same as ``ros2 bag record -s mcap``, so ``ros2 bag play`` and
``ros2 bag info`` accept the file):

* header profile ``ros2``;
* one schema per message type, name ``pkg/msg/Type``, encoding ``ros2msg``; the text is exactly
  rosbag2's (:func:`schema_definition`): the installed ``share/<pkg>/msg/<Type>.msg`` followed by
  each dependency once, depth-first in sorted order, each as
  ``"\\n" + "=" * 80 + "\\nMSG: pkg/Dep\\n" + text``, named as the field that uses it writes it;
* one channel per topic, message encoding ``cdr``, channel metadata ``offered_qos_profiles``
  (rosbag2 YAML, version 9 string form) and ``topic_type_hash`` (``RIHS01_...`` from
  ``share/<pkg>/msg/<Type>.json``);
* messages with ``log_time`` = ``publish_time`` = **sim time** in integer ns (``ros2 bag play
  --clock`` takes its clock from ``log_time``);
* an ``orni`` metadata record (scenario, resolved parameters, anything the caller embeds), written
  at open time so that it survives a crash;
* on :meth:`RecordingWriter.close`, a ``rosbag2`` metadata record holding ``serialized_metadata``.

Chunking (crash safety): a chunk is closed and flushed to the OS when its uncompressed message
data exceeds ``chunk_size_bytes`` (default :data:`DEFAULT_CHUNK_SIZE_BYTES` = 64 KiB) or when
``chunk_period_s`` (default 1.0 s) of **sim time** has passed since the chunk's first message --
both sim-data driven, so the same input gives a bit-identical file.  A SIGKILL loses at most the
open chunk.  SIGINT/SIGTERM handling belongs to the caller (the recorder node calls :meth:`close`).

This module does not import rclpy: messages arrive already serialized (CDR bytes).
"""
from __future__ import annotations

import json
import os
import re
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterable, Mapping

from orni_sim.base.errors import OrniError

#: Uncompressed message bytes per chunk.  At the default rates (200 Hz State + TailCommand +
#: ControllerStatus + PilotCommand + /clock, about 1.0 kB per step) this closes a chunk about
#: every 0.3 s of sim time.  See docs/recording.md.
DEFAULT_CHUNK_SIZE_BYTES = 64 * 1024
#: A chunk is also closed once it spans this much sim time (s).
DEFAULT_CHUNK_PERIOD_S = 1.0
#: rosbag2 metadata version whose QoS YAML uses the string policy names.
ROSBAG2_METADATA_VERSION = 9

# rosbag2's rule for the schema text, mirrored from rosbag2_cpp's LocalMessageDefinitionSource
# (ros2/rosbag2, rosbag2_cpp/src/rosbag2_cpp/message_definitions/local_message_definition_source.cpp,
# read at commit 004dd3d1ce7aa7b9761269fa08e542df0c4b0d62; b8b429aca71d1ca8548cbeb1ed32714d01974ac9
# has the same rule).  See schema_definition() for the rule itself.
#: rosbag2's PRIMITIVE_TYPES (``wstring`` is not in it: a ``wstring`` field sends rosbag2 to the
#: ``.idl`` fallback, and so it does here)
_PRIMITIVES = frozenset({
    b"bool", b"byte", b"char", b"float32", b"float64", b"int8", b"uint8", b"int16", b"uint16",
    b"int32", b"uint32", b"int64", b"uint64", b"string",
})
# rosbag2's MSG_FIELD_TYPE_REGEX ("foo_msgs/Bar" in "foo_msgs/Bar[] bar"), on bytes: like
# std::regex on a std::string, \s is ASCII whitespace only
_MSG_FIELD_TYPE_RE = re.compile(rb"(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+")
# rosbag2's IDL_FIELD_TYPE_REGEX ("foo_msgs/msg/Bar" in #include <foo_msgs/msg/Bar.idl>)
_IDL_FIELD_TYPE_RE = re.compile(rb'(?:^|\n)#include\s+(?:"|<)([a-zA-Z0-9_/]+)\.idl(?:"|>)')
# rosbag2's ros_name and its two type-name forms
_ROS_NAME = rb"[a-zA-Z][a-zA-Z0-9_]*"
_TYPE_NO_NS_RE = re.compile(rb"^(" + _ROS_NAME + rb")/(" + _ROS_NAME + rb")$")
_TYPE_NS_RE = re.compile(rb"^(" + _ROS_NAME + rb")/(" + _ROS_NAME + rb")/(" + _ROS_NAME + rb")$")
#: ROSBAG2_CPP_LOCAL_MESSAGE_DEFINITION_SOURCE_MAX_RECURSION_DEPTH
_MAX_RECURSION_DEPTH = 50
#: the delimiter line before each dependency
DELIMITER = "=" * 80


class RecordingError(OrniError):
    """A recording cannot be written or read (one line, names the file or field)."""


# --------------------------------------------------------------------------------------------
# Message definitions from the installed share/ directories
# --------------------------------------------------------------------------------------------
def _prefixes() -> list[Path]:
    out: list[Path] = []
    for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        if p:
            out.append(Path(p))
    out.append(Path(sys.prefix))
    seen, uniq = set(), []
    for p in out:
        if p not in seen:
            seen.add(p)
            uniq.append(p)
    return uniq


def normalize_type(type_name: str) -> str:
    """``pkg/Type`` or ``pkg/msg/Type`` -> ``pkg/msg/Type``."""
    parts = type_name.strip().split("/")
    if len(parts) == 2:
        return f"{parts[0]}/msg/{parts[1]}"
    if len(parts) == 3:
        return type_name.strip()
    raise RecordingError(f"message type '{type_name}': expected pkg/msg/Type")


def find_interface_file(type_name: str, ext: str) -> Path:
    """Installed ``share/<pkg>/msg/<Type>.<ext>`` for ``pkg/msg/Type`` (searches AMENT_PREFIX_PATH)."""
    pkg, ns, name = normalize_type(type_name).split("/")
    for prefix in _prefixes():
        f = prefix / "share" / pkg / ns / f"{name}.{ext}"
        if f.is_file():
            return f
    raise RecordingError(
        f"message type '{type_name}': no share/{pkg}/{ns}/{name}.{ext} under AMENT_PREFIX_PATH "
        "(is the package built and AMENT_PREFIX_PATH set?)")


class _DefinitionNotFound(Exception):
    """No ``.msg`` (or ``.idl``) file for a type: rosbag2's DefinitionNotFoundError (internal;
    :func:`schema_definition` turns it into a one-line RecordingError).  Args: (type, file)."""


def _dependencies(fmt: str, text: bytes, package: bytes) -> list:
    """rosbag2's parse_msg_dependencies / parse_idl_dependencies: the field types **as written**
    (``std_msgs/Header``, not normalized to ``std_msgs/msg/Header``; a bare ``Vector3`` becomes
    ``<package>/Vector3``), primitives dropped, in std::set order (sorted bytes, each once)."""
    deps = set()
    if fmt == "msg":
        for m in _MSG_FIELD_TYPE_RE.finditer(text):
            t = m.group(1)
            if t in _PRIMITIVES:
                continue
            deps.add(t if b"/" in t else package + b"/" + t)
    else:
        deps.update(m.group(1) for m in _IDL_FIELD_TYPE_RE.finditer(text))
    return sorted(deps)


def _load_definition(type_name: bytes, fmt: str) -> "tuple[bytes, bytes]":
    """(file bytes, package) for ``pkg/Type`` or ``pkg/ns/Type``, as load_message_spec finds it
    (``share/<pkg>/<ns or msg>/<Type>.<fmt>``, read as bytes: no newline translation)."""
    m = _TYPE_NO_NS_RE.match(type_name)
    if m:
        pkg, ns, name = m.group(1), b"msg", m.group(2)
    else:
        m = _TYPE_NS_RE.match(type_name)
        if not m:
            raise RecordingError(f"message type '{type_name.decode(errors='replace')}': "
                                 "not a valid pkg/Type or pkg/msg/Type name")
        pkg, ns, name = m.group(1), m.group(2), m.group(3)
    rel = Path("share") / pkg.decode() / ns.decode() / f"{name.decode()}.{fmt}"
    for prefix in _prefixes():
        f = prefix / rel
        if f.is_file():
            return f.read_bytes(), pkg
    raise _DefinitionNotFound(type_name.decode(), str(rel))


def _delimiter(type_name: bytes, fmt: str) -> bytes:
    return (DELIMITER + "\n" + ("MSG: " if fmt == "msg" else "IDL: ")).encode() + type_name + b"\n"


def schema_definition(type_name: str) -> "tuple[str, str]":
    """(encoding, full text) of ``type_name``'s schema, exactly as rosbag2's recorder writes it.

    rosbag2's ``LocalMessageDefinitionSource::get_full_text`` (source quoted above):

    * the text starts with the root type's own ``.msg`` file, byte for byte;
    * then, depth-first, for each dependency of a definition, in sorted order of the names as
      written in the ``.msg`` (``std_msgs/Header``; a bare ``Vector3`` in a geometry_msgs file is
      ``geometry_msgs/Vector3``), and only the first time that exact name is met anywhere in the
      tree: ``"\\n" + "=" * 80 + "\\n" + "MSG: " + name + "\\n"`` followed by that dependency's own
      full text (recursively);
    * the root type is not in the seen set, and the names are not normalized (``pkg/Type`` and
      ``pkg/msg/Type`` count as two names), as in rosbag2;
    * if any ``.msg`` in the tree is missing (a ``wstring`` field, which rosbag2 does not count
      as a primitive, is such a case), the whole text is rebuilt from the ``.idl`` files instead:
      ``"=" * 80 + "\\nIDL: " + root + "\\n" + ...`` with ``#include`` dependencies, encoding ``ros2idl``.

    Foxglove's parser (``@foxglove/rosmsg``) resolves a field's type by exact name against the
    ``MSG:`` lines, which is why the names must be the ones written in the fields.
    """
    root = type_name.strip().encode()
    cache: dict = {}

    def build(fmt: str) -> bytes:
        seen: set = set()

        def rec(t: bytes, depth: int) -> bytes:
            if depth <= 0:
                raise RecordingError(f"message type '{type_name}': reached max recursion depth resolving "
                                     "its definition")
            if (t, fmt) not in cache:
                text, pkg = _load_definition(t, fmt)
                cache[(t, fmt)] = (text, _dependencies(fmt, text, pkg))
            text, deps = cache[(t, fmt)]
            out = [text]
            for dep in deps:
                if dep not in seen:
                    seen.add(dep)
                    out.append(b"\n" + _delimiter(dep, fmt) + rec(dep, depth - 1))
            return b"".join(out)

        return rec(root, _MAX_RECURSION_DEPTH)

    try:
        return "ros2msg", build("msg").decode("utf-8")
    except _DefinitionNotFound as err:
        try:
            return "ros2idl", (_delimiter(root, "idl") + build("idl")).decode("utf-8")
        except _DefinitionNotFound:
            pass   # neither .msg nor .idl: report the .msg that is missing
        missing, rel = err.args
        which = "" if missing.encode() == root else f"its dependency '{missing}' has "
        raise RecordingError(f"message type '{type_name}': {which}no {rel} under AMENT_PREFIX_PATH "
                             "(is the package built and AMENT_PREFIX_PATH set?)") from None


def schema_text(type_name: str) -> str:
    """Full schema text for ``type_name`` as rosbag2 writes it (see :func:`schema_definition`)."""
    return schema_definition(type_name)[1]


def type_hash(type_name: str) -> str:
    """``RIHS01_<sha256>`` of ``type_name`` from the installed ``.json`` type description ('' if absent)."""
    t = normalize_type(type_name)
    try:
        f = find_interface_file(t, "json")
    except RecordingError:
        return ""
    try:
        data = json.loads(f.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return ""
    for h in data.get("type_hashes", []):
        if h.get("type_name") == t:
            return str(h.get("hash_string", ""))
    return ""


# --------------------------------------------------------------------------------------------
# QoS as rosbag2 serializes it
# --------------------------------------------------------------------------------------------
#: rmw's "infinite" duration as rosbag2 writes it (s, ns)
INFINITE_DURATION = (9223372036, 854775807)


@dataclass
class QosProfile:
    """A QoS profile in rosbag2's vocabulary (strings as in rmw_qos_*_policy_to_str)."""
    history: str = "keep_last"          # keep_last | keep_all | system_default
    depth: int = 10
    reliability: str = "reliable"       # reliable | best_effort | system_default
    durability: str = "volatile"        # volatile | transient_local | system_default
    deadline: tuple = (0, 0)            # (sec, nsec); (0, 0) = unspecified
    lifespan: tuple = (0, 0)
    liveliness: str = "automatic"       # automatic | manual_by_topic | system_default
    liveliness_lease_duration: tuple = (0, 0)
    avoid_ros_namespace_conventions: bool = False

    def as_dict(self) -> dict:
        return {
            "history": self.history, "depth": int(self.depth), "reliability": self.reliability,
            "durability": self.durability,
            "deadline": {"sec": int(self.deadline[0]), "nsec": int(self.deadline[1])},
            "lifespan": {"sec": int(self.lifespan[0]), "nsec": int(self.lifespan[1])},
            "liveliness": self.liveliness,
            "liveliness_lease_duration": {"sec": int(self.liveliness_lease_duration[0]),
                                          "nsec": int(self.liveliness_lease_duration[1])},
            "avoid_ros_namespace_conventions": bool(self.avoid_ros_namespace_conventions),
        }


def qos_yaml(profiles: Iterable[QosProfile]) -> str:
    """rosbag2's ``offered_qos_profiles`` string: a YAML sequence of profiles ('' for none)."""
    import yaml

    items = [p.as_dict() for p in profiles]
    if not items:
        return ""
    return yaml.safe_dump(items, sort_keys=False, default_flow_style=False)


def qos_from_rclpy(profile) -> QosProfile:
    """Convert an ``rclpy.qos.QoSProfile`` (e.g. from ``get_publishers_info_by_topic``)."""
    def name(policy, default):
        try:
            return policy.name.lower()
        except AttributeError:
            return default

    def dur(d):
        ns = int(getattr(d, "nanoseconds", 0))
        if ns >= 0x7FFFFFFFFFFFFFFF or ns < 0:
            return INFINITE_DURATION
        return (ns // 1_000_000_000, ns % 1_000_000_000)

    return QosProfile(
        history=name(profile.history, "keep_last"), depth=int(profile.depth),
        reliability=name(profile.reliability, "reliable"), durability=name(profile.durability, "volatile"),
        deadline=dur(profile.deadline), lifespan=dur(profile.lifespan),
        liveliness=name(profile.liveliness, "automatic"),
        liveliness_lease_duration=dur(profile.liveliness_lease_duration),
        avoid_ros_namespace_conventions=bool(profile.avoid_ros_namespace_conventions),
    )


# --------------------------------------------------------------------------------------------
# The writer
# --------------------------------------------------------------------------------------------
@dataclass
class _Topic:
    name: str
    type: str
    channel_id: int
    qos: list
    type_hash: str
    count: int = 0
    sequence: int = 0


@dataclass
class WriterStats:
    messages: int = 0
    chunks: int = 0
    bytes_in_chunk: int = 0
    per_topic: dict = field(default_factory=dict)


class _CompactChunkIndices(list):
    """The mcap Writer's list of ChunkIndex records (one per chunk, held for the summary written at
    close), kept as packed bytes: about 150 bytes a chunk instead of ~2 kB of Python objects (a
    dataclass and its dict), so a long recording's memory stays nearly flat (10-min soak: the
    recorder grew 0.17 MiB/min with the objects).  Iterating gives ChunkIndex records again."""

    _FMT = "<QQQQQQQ"   # start, end, chunk offset, chunk length, index length, compressed, uncompressed

    def append(self, ci) -> None:  # noqa: D401 -- list API
        import struct

        offs = b"".join(struct.pack("<HQ", k, v) for k, v in ci.message_index_offsets.items())
        head = struct.pack(self._FMT, ci.message_start_time, ci.message_end_time, ci.chunk_start_offset,
                           ci.chunk_length, ci.message_index_length, ci.compressed_size, ci.uncompressed_size)
        comp = ci.compression.encode("utf-8")
        super().append(head + bytes([len(comp)]) + comp + offs)     # one bytes object per chunk

    def __iter__(self):
        import struct

        from mcap.records import ChunkIndex

        n = struct.calcsize(self._FMT)
        for rec in list.__iter__(self):
            st, en, off, ln, mil, cs, us = struct.unpack_from(self._FMT, rec)
            lc = rec[n]
            comp = rec[n + 1:n + 1 + lc].decode("utf-8")
            mio = dict(struct.iter_unpack("<HQ", rec[n + 1 + lc:]))
            yield ChunkIndex(message_start_time=st, message_end_time=en, chunk_start_offset=off, chunk_length=ln,
                             message_index_offsets=mio, message_index_length=mil, compression=comp,
                             compressed_size=cs, uncompressed_size=us)


#: the mcap version whose private Writer attribute :func:`_compact_chunk_indices` replaces (pinned in
#: tools/requirements.in; tests/test_record_readers.py fails when the installed mcap differs or the
#: attribute is gone).  No public API exists: mcap's Writer keeps its ChunkIndex records in the
#: name-mangled list ``__chunk_indices`` and takes no container, hook or overridable method for them.
MCAP_CHUNK_INDICES_VERSION = "1.6.0"
MCAP_CHUNK_INDICES_ATTR = "_Writer__chunk_indices"


def _compact_chunk_indices(w) -> bool:
    """Give an mcap Writer the compact chunk-index list; False (the library's own list kept) when this
    mcap version has no such attribute."""
    name = MCAP_CHUNK_INDICES_ATTR
    if isinstance(getattr(w, name, None), list) and not getattr(w, name):
        setattr(w, name, _CompactChunkIndices())
        return True
    return False


class RecordingWriter:
    """Write one rosbag2-profile MCAP file from serialized (CDR) messages.

    >>> w = RecordingWriter("run.mcap", metadata={"scenario_yaml": "..."})
    >>> w.add_topic("/orni/state", "orni_msgs/msg/State")
    >>> w.write("/orni/state", cdr_bytes, sim_time_ns)
    >>> w.close()
    """

    def __init__(self, path: "str | Path", *, chunk_size_bytes: int = DEFAULT_CHUNK_SIZE_BYTES,
                 chunk_period_s: "float | None" = DEFAULT_CHUNK_PERIOD_S, compression: str = "zstd",
                 metadata: "Mapping[str, str] | None" = None, ros_distro: str = "kilted"):
        from mcap.writer import CompressionType, Writer

        comp = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}
        if compression not in comp:
            raise RecordingError(f"compression '{compression}': expected one of {sorted(comp)}")
        if chunk_size_bytes < 1024:
            raise RecordingError(f"chunk_size_bytes {chunk_size_bytes}: must be >= 1024")
        self.path = Path(path)
        try:
            self._file = open(self.path, "wb")
        except OSError as exc:
            raise RecordingError(f"{self.path}: cannot create: {exc.strerror}") from None
        # the library's own size trigger is disabled: this class decides chunk boundaries
        # enable_data_crcs: the DataEnd record carries the CRC of the whole data section, so that
        # `orni mcap info` detects damage outside the chunks too (metadata, message indexes)
        self._w = Writer(self._file, chunk_size=1 << 40, compression=comp[compression], enable_data_crcs=True)
        _compact_chunk_indices(self._w)
        self._w.start(profile="ros2", library="orni-recorder (mcap-python)")
        self.compression = compression
        self.chunk_size_bytes = int(chunk_size_bytes)
        self.chunk_period_ns = None if chunk_period_s is None else int(round(chunk_period_s * 1e9))
        self.ros_distro = ros_distro
        self._schemas: dict[str, int] = {}
        self._topics: dict[str, _Topic] = {}
        self._chunk_bytes = 0
        self._chunk_start_ns: "int | None" = None
        self._t_min: "int | None" = None
        self._t_max: "int | None" = None
        self.stats = WriterStats()
        self.closed = False
        if metadata:
            self.add_metadata_record(metadata)

    # -- setup ------------------------------------------------------------------------------
    def add_metadata_record(self, data: Mapping[str, str], name: str = "orni") -> None:
        """Embed a metadata record (str -> str).  Flushed to disk at once so a crash keeps it."""
        self._w.add_metadata(name, {str(k): str(v) for k, v in data.items()})
        self._file.flush()

    def has_topic(self, topic: str) -> bool:
        return topic in self._topics

    def add_topic(self, topic: str, type_name: str, qos: "Iterable[QosProfile] | None" = None) -> None:
        """Register a topic (schema + channel).  ``qos``: the publishers' offered profiles."""
        t = normalize_type(type_name)
        if topic in self._topics:
            if self._topics[topic].type != t:
                raise RecordingError(f"topic '{topic}': type {t} conflicts with recorded {self._topics[topic].type}")
            return
        if t not in self._schemas:
            encoding, text = schema_definition(t)
            self._schemas[t] = self._w.register_schema(t, encoding, text.encode("utf-8"))
        profiles = list(qos) if qos is not None else [QosProfile()]
        h = type_hash(t)
        cid = self._w.register_channel(topic, "cdr", self._schemas[t],
                                       {"offered_qos_profiles": qos_yaml(profiles), "topic_type_hash": h})
        self._topics[topic] = _Topic(topic, t, cid, profiles, h)
        self.stats.per_topic[topic] = 0

    # -- data ---------------------------------------------------------------------------------
    def write(self, topic: str, data: bytes, log_time_ns: int, publish_time_ns: "int | None" = None) -> None:
        """Append one serialized message; ``log_time_ns`` is the sim time (ns)."""
        tp = self._topics.get(topic)
        if tp is None:
            raise RecordingError(f"topic '{topic}': not registered (call add_topic first)")
        t = int(log_time_ns)
        if self._chunk_start_ns is None:
            self._chunk_start_ns = t
        elif self.chunk_period_ns is not None and t - self._chunk_start_ns >= self.chunk_period_ns:
            self.flush_chunk()
            self._chunk_start_ns = t
        self._w.add_message(tp.channel_id, t, bytes(data), t if publish_time_ns is None else int(publish_time_ns),
                            sequence=tp.sequence)
        tp.sequence += 1
        tp.count += 1
        self.stats.messages += 1
        self.stats.per_topic[topic] += 1
        self._t_min = t if self._t_min is None else min(self._t_min, t)
        self._t_max = t if self._t_max is None else max(self._t_max, t)
        self._chunk_bytes += len(data) + 31  # message record overhead
        if self._chunk_bytes >= self.chunk_size_bytes:
            self.flush_chunk()

    def flush_chunk(self) -> None:
        """Close the open chunk and push it to the OS (a later SIGKILL cannot lose it)."""
        if self._chunk_bytes:
            self._w.flush()
            self.stats.chunks += 1
        self._chunk_bytes = 0
        self._chunk_start_ns = None

    # -- close --------------------------------------------------------------------------------
    def rosbag2_metadata(self) -> dict:
        """The ``rosbag2_bagfile_information`` mapping (BagMetadata) for this file."""
        start = self._t_min or 0
        dur = (self._t_max - self._t_min) if self._t_min is not None else 0
        topics = []
        for tp in self._topics.values():
            topics.append({
                "topic_metadata": {
                    "name": tp.name, "type": tp.type, "serialization_format": "cdr",
                    "offered_qos_profiles": [p.as_dict() for p in tp.qos],
                    "type_description_hash": tp.type_hash,
                },
                "message_count": tp.count,
            })
        return {
            "version": ROSBAG2_METADATA_VERSION,
            "storage_identifier": "mcap",
            "duration": {"nanoseconds": int(dur)},
            "starting_time": {"nanoseconds_since_epoch": int(start)},
            "message_count": int(self.stats.messages),
            "topics_with_message_count": topics,
            "compression_format": "",
            "compression_mode": "",
            "relative_file_paths": [self.path.name],
            "files": [{"path": self.path.name, "starting_time": {"nanoseconds_since_epoch": int(start)},
                       "duration": {"nanoseconds": int(dur)}, "message_count": int(self.stats.messages)}],
            "custom_data": {},
            "ros_distro": self.ros_distro,
        }

    def close(self) -> None:
        """Finish the file: last chunk, ``rosbag2`` metadata record, summary, footer.  Idempotent."""
        if self.closed:
            return
        import yaml

        self.closed = True
        self.flush_chunk()
        self._w.add_metadata("rosbag2", {"serialized_metadata": yaml.safe_dump(self.rosbag2_metadata(), sort_keys=False)})
        self._w.finish()
        self._file.flush()
        try:
            os.fsync(self._file.fileno())
        except OSError:
            pass
        self._file.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False


# --------------------------------------------------------------------------------------------
# Sim time straight from the CDR bytes (no deserialization in the recorder's hot path)
# --------------------------------------------------------------------------------------------
_STAMP_FIRST = {"std_msgs/msg/Header", "builtin_interfaces/msg/Time"}


def first_field_is_stamp(type_name: str) -> bool:
    """True when the type's first field is a ``std_msgs/Header`` or ``builtin_interfaces/Time``,
    so its CDR bytes 4..12 hold (int32 sec, uint32 nanosec) -- true for every orni type and /clock."""
    text = find_interface_file(type_name, "msg").read_text(encoding="utf-8")
    for line in text.splitlines():
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        words = line.split()
        if len(words) > 1 and "=" in words[1]:
            continue  # a constant, not a field
        first = words[0]
        try:
            return normalize_type(first) in _STAMP_FIRST
        except RecordingError:
            return False
    return False


def cdr_stamp_ns(data: bytes) -> int:
    """Time (ns) in bytes 4..12 of a CDR message whose first field is a Time/Header stamp."""
    little = len(data) > 1 and data[1] & 1
    order = "little" if little else "big"
    sec = int.from_bytes(data[4:8], order, signed=True)
    nsec = int.from_bytes(data[8:12], order, signed=False)
    return sec * 1_000_000_000 + nsec
