"""The one reader of MCAP bytes: every orni path that reads a recording goes through here.

``read_recording`` (``orni report``, ``orni replay --to-rerun``, ``orni run``'s metrics, the Python
API), ``orni replay`` to ROS and ``orni mcap info`` open a file with :class:`McapFile`; ``orni mcap
recover`` walks it with :func:`scan`.  What is checked, wherever the file allows it:

* the magic bytes at both ends (``check_mcap_file``: not an MCAP file / truncated or unfinished);
* the footer, and the summary section against the footer's CRC (``summary_crc``);
* every chunk read: its record sits where the chunk index says, its header matches the index, it
  decompresses to the stated size, its uncompressed bytes match its CRC (``uncompressed_crc``;
  mcap 1.6.0's writer and rosbag2's both write it), and its records parse;
* ``verify()`` (``orni mcap info``) also checks every chunk's message index and every metadata
  record, which the readers here do not need but other readers (Foxglove's) use, and the whole data
  section against the CRC in its DataEnd record (orni's writer stores it since issue 21): the only
  check that sees a flipped byte in a metadata record's text.

A damaged part is a :class:`DamagedRecording` (a :class:`RecordingError`: one line, exit 2) naming
the chunk, its byte offset and log-time span, and the way out (``orni mcap recover FILE``).
"""
from __future__ import annotations

import heapq
import io
import mmap
import struct
import zlib
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator

from orni.recording.mcap_writer import RecordingError

MCAP_MAGIC = b"\x89MCAP0\r\n"
# record opcodes (MCAP spec)
OP_HEADER, OP_FOOTER, OP_SCHEMA, OP_CHANNEL, OP_MESSAGE, OP_CHUNK, OP_MESSAGE_INDEX, OP_CHUNK_INDEX = range(1, 9)
OP_ATTACHMENT, OP_ATTACHMENT_INDEX, OP_STATISTICS, OP_METADATA, OP_METADATA_INDEX, OP_SUMMARY_OFFSET, \
    OP_DATA_END = range(9, 16)
KNOWN_OPCODES = frozenset(range(1, 16))
FOOTER_RECORD_SIZE = 1 + 8 + 20                  # opcode, length, summary_start, summary_offset_start, crc
#: no chunk of a sane recording decompresses to more (a damaged size field must not allocate EiB)
MAX_CHUNK_UNCOMPRESSED = 1 << 30
_CHUNK_FIXED = struct.Struct("<QQQII")           # start, end, uncompressed size, crc, compression length


class DamagedRecording(RecordingError):
    """Part of a recording is damaged: one line naming the part, its byte offset, and the way out."""


def recover_hint(path) -> str:
    return f"'orni mcap recover {path}' writes a new file with every intact chunk"


def check_mcap_file(path: "str | Path") -> Path:
    """Raise a one-line RecordingError unless ``path`` exists and starts and ends with the MCAP magic."""
    p = Path(path)
    if not p.exists():
        raise RecordingError(f"{p}: file not found")
    if p.is_dir():
        mcaps = sorted(p.glob("*.mcap"))
        if len(mcaps) == 1:  # a rosbag2 bag directory with one file
            return check_mcap_file(mcaps[0])
        raise RecordingError(f"{p}: is a directory (give the .mcap file)")
    size = p.stat().st_size
    with open(p, "rb") as f:
        head = f.read(8)
        if head != MCAP_MAGIC:
            raise RecordingError(f"{p}: not an MCAP file (bad magic bytes)")
        if size < 16:
            raise RecordingError(f"{p}: truncated MCAP file ({size} bytes); try 'orni mcap recover {p}'")
        f.seek(size - 8)
        tail = f.read(8)
    if tail != MCAP_MAGIC:
        raise RecordingError(
            f"{p}: truncated or unfinished MCAP file (no footer: the writer did not finish); "
            f"try 'orni mcap recover {p}'")
    return p


# ---------------------------------------------------------------------------------------------
# chunks: parse, decompress, check, split into records
# ---------------------------------------------------------------------------------------------
def _reason(exc: BaseException) -> str:
    """A damaged part's cause in a few words (never a dump of the exception's internals)."""
    name = type(exc).__name__
    msg = " ".join(str(exc).split())
    if name == "ZstdError":
        return "zstd: " + msg.replace("decompression error: ", "")
    if isinstance(exc, MemoryError):
        return "a size field is corrupt"
    if name in ("EndOfFile", "error") or isinstance(exc, (EOFError, IndexError)):   # struct.error is "error"
        return "a length field runs past the end of the record"
    if isinstance(exc, (ValueError, RecordingError)) and msg:
        return msg
    return f"{name}: {msg}" if msg else name


def parse_chunk(body) -> "object":
    """The Chunk record from its content (the bytes after opcode and length); ValueError if malformed."""
    from mcap.records import Chunk

    if len(body) < _CHUNK_FIXED.size + 8:
        raise ValueError("chunk record too short")
    start, end, usize, crc, clen = _CHUNK_FIXED.unpack_from(body, 0)
    if clen > 16 or _CHUNK_FIXED.size + clen + 8 > len(body):
        raise ValueError("chunk header: bad compression field")
    comp = bytes(body[_CHUNK_FIXED.size:_CHUNK_FIXED.size + clen])
    if comp not in (b"", b"zstd", b"lz4"):
        raise ValueError(f"chunk header: unknown compression {comp[:16]!r}")
    (dlen,) = struct.unpack_from("<Q", body, _CHUNK_FIXED.size + clen)
    off = _CHUNK_FIXED.size + clen + 8
    if off + dlen > len(body):
        raise ValueError("chunk header: data longer than the record")
    if start > end:
        raise ValueError("chunk header: start time after end time")
    if usize > MAX_CHUNK_UNCOMPRESSED:
        raise ValueError(f"chunk header: uncompressed size {usize} is not plausible")
    return Chunk(compression=comp.decode(), data=bytes(body[off:off + dlen]), message_end_time=end,
                 message_start_time=start, uncompressed_crc=crc, uncompressed_size=usize)


def chunk_data(chunk) -> bytes:
    """The chunk's uncompressed records, checked against its size and CRC; ValueError if damaged."""
    if chunk.compression == "zstd":
        import zstandard

        data = zstandard.decompress(chunk.data, max_output_size=chunk.uncompressed_size)
    elif chunk.compression == "lz4":
        try:
            import lz4.frame
        except ImportError:
            raise RecordingError("an lz4-compressed chunk: the lz4 package is not installed") from None
        data = lz4.frame.decompress(chunk.data)
    else:
        data = chunk.data
    if len(data) != chunk.uncompressed_size:
        raise ValueError(f"decompressed to {len(data)} bytes, the header says {chunk.uncompressed_size}")
    if chunk.uncompressed_crc:
        crc = zlib.crc32(data)
        if crc != chunk.uncompressed_crc:
            raise ValueError(f"CRC mismatch: stored {chunk.uncompressed_crc:08x}, computed {crc:08x}")
    return data


def records_of(data: bytes) -> list:
    """``[(offset in data, record)]`` for the Schema, Channel and Message records of a chunk's
    uncompressed bytes (other records skipped); ValueError if the framing is broken."""
    from mcap.data_stream import ReadDataStream
    from mcap.records import Channel, Message, Schema

    n = len(data)
    stream = ReadDataStream(io.BytesIO(data))
    out = []
    while stream.count < n:
        pos = stream.count
        if n - pos < 9:
            raise ValueError(f"record header cut at byte {pos} of the chunk's data")
        op = stream.read1()
        ln = stream.read8()
        if pos + 9 + ln > n:
            raise ValueError(f"record at byte {pos} of the chunk's data runs past its end")
        start = stream.count
        if op == OP_MESSAGE:
            rec = Message.read(stream, ln)
        elif op == OP_SCHEMA:
            rec = Schema.read(stream)
        elif op == OP_CHANNEL:
            rec = Channel.read(stream)
        else:
            stream.read(ln)
            continue
        used = stream.count - start
        if used > ln:
            raise ValueError(f"record at byte {pos} of the chunk's data is longer than its length field")
        if used < ln:
            stream.read(ln - used)
        out.append((pos, rec))
    return out


def decode_chunk(body) -> tuple:
    """(Chunk, [(offset, record)]) from a chunk record's content; any damage raises an exception."""
    chunk = parse_chunk(body)
    return chunk, records_of(chunk_data(chunk))


def _parse_record(cls, body):
    from mcap.data_stream import ReadDataStream

    stream = ReadDataStream(io.BytesIO(bytes(body)))
    rec = cls.read(stream)
    if stream.count > len(body):
        raise ValueError(f"{cls.__name__} record longer than its length field")
    return rec


# ---------------------------------------------------------------------------------------------
# a finished file: summary, chunk by chunk reads, verification
# ---------------------------------------------------------------------------------------------
@dataclass
class Damage:
    """A damaged part: ``what`` ('chunk', 'message index', 'metadata'), its byte offset, why."""
    what: str
    offset: int
    reason: str
    index: int = -1                 # chunk number, 0-based
    start_ns: "int | None" = None
    end_ns: "int | None" = None


def _span(a, b) -> str:
    return f"log time {a * 1e-9:.3f}-{b * 1e-9:.3f} s"


class McapFile:
    """A finished MCAP file, opened for checked reads (``with McapFile(path) as m: ...``)."""

    def __init__(self, path: "str | Path"):
        self.path = check_mcap_file(path)
        self._f = open(self.path, "rb")
        try:
            self.size = self._f.seek(0, io.SEEK_END)
            self.header = self._read_header()
            self.summary = self._read_summary()
        except BaseException:
            self._f.close()
            raise
        self.chunks = sorted(self.summary.chunk_indexes, key=lambda c: c.chunk_start_offset)
        self._index_of = {c.chunk_start_offset: i for i, c in enumerate(self.chunks)}

    def close(self) -> None:
        self._f.close()

    def __enter__(self) -> "McapFile":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # -- the fixed parts ----------------------------------------------------------------------
    def _read(self, offset: int, n: int) -> bytes:
        self._f.seek(offset)
        return self._f.read(n)

    def _read_header(self):
        from mcap.records import Header

        raw = self._read(8, 9)
        try:
            op, ln = struct.unpack("<BQ", raw)
            if op != OP_HEADER or ln > 1 << 20:
                raise ValueError("no header record after the magic")
            return _parse_record(Header, self._read(17, ln))
        except (ValueError, struct.error, UnicodeDecodeError) as exc:
            raise DamagedRecording(f"{self.path}: the header record (byte offset 8) is damaged ({_reason(exc)}); "
                                   f"{recover_hint(self.path)}") from None

    def _read_summary(self):
        from mcap.records import Footer
        from mcap.stream_reader import StreamReader
        from mcap.summary import Summary

        p = self.path
        foot_at = self.size - 8 - FOOTER_RECORD_SIZE
        raw = self._read(foot_at, FOOTER_RECORD_SIZE)
        op, ln, s_start, s_off, s_crc = struct.unpack("<BQQQI", raw) if len(raw) == FOOTER_RECORD_SIZE \
            else (0, 0, 0, 0, 0)
        if op != OP_FOOTER or ln != 20 or not (s_start == 0 or 8 < s_start <= foot_at):
            raise DamagedRecording(f"{p}: the footer (byte offset {foot_at}) is damaged; {recover_hint(p)}")
        if s_start == 0:
            raise RecordingError(f"{p}: MCAP file has no summary (unfinished?); try 'orni mcap recover {p}'")
        self._summary_start = s_start
        section = self._read(s_start, foot_at - s_start)
        if s_crc:
            crc = zlib.crc32(raw[:25], zlib.crc32(section))
            if crc != s_crc:
                raise DamagedRecording(
                    f"{p}: the summary section (byte offset {s_start}) is damaged (CRC mismatch: stored {s_crc:08x}, "
                    f"computed {crc:08x}); the messages may be intact: {recover_hint(p)} and a new summary")
        summary = Summary()
        try:
            for rec in StreamReader(io.BytesIO(section + raw + MCAP_MAGIC), skip_magic=True,
                                    record_size_limit=len(section) + FOOTER_RECORD_SIZE).records:
                kind = type(rec).__name__
                if kind == "Statistics":
                    summary.statistics = rec
                elif kind == "Schema":
                    summary.schemas[rec.id] = rec
                elif kind == "Channel":
                    summary.channels[rec.id] = rec
                elif kind == "ChunkIndex":
                    summary.chunk_indexes.append(rec)
                elif kind == "MetadataIndex":
                    summary.metadata_indexes.append(rec)
                elif kind == "AttachmentIndex":
                    summary.attachment_indexes.append(rec)
                elif isinstance(rec, Footer):
                    break
            for ci in summary.chunk_indexes:
                if ci.chunk_start_offset < 8 or ci.chunk_start_offset + ci.chunk_length > s_start:
                    raise ValueError(f"a chunk index points outside the data section ({ci.chunk_start_offset})")
        except Exception as exc:  # noqa: BLE001 -- whatever a damaged summary makes the parser do
            raise DamagedRecording(f"{p}: the summary section (byte offset {s_start}) is damaged ({_reason(exc)}); "
                                   f"{recover_hint(p)} and a new summary") from None
        return summary

    # -- chunks -------------------------------------------------------------------------------
    def damage_line(self, d: Damage, extra: str = "") -> str:
        if d.what == "chunk":
            where = f"chunk {d.index + 1} of {len(self.chunks)} (byte offset {d.offset}, {_span(d.start_ns, d.end_ns)})"
        elif d.what == "message index":
            where = (f"the message index of chunk {d.index + 1} of {len(self.chunks)} (byte offset {d.offset}, "
                     f"{_span(d.start_ns, d.end_ns)})")
        elif d.what == "data section":
            where = "the data section"
        else:
            where = f"the {d.what} at byte offset {d.offset}"
        if d.what == "chunk" or extra:
            hint = recover_hint(self.path)
        elif d.what.startswith("metadata"):
            hint = recover_hint(self.path) + " (this record left out)"
        else:
            hint = f"the messages are intact: 'orni mcap recover {self.path}' rewrites them with new indexes"
        return f"{self.path}: {where} is damaged ({d.reason}){extra}; {hint}"

    def _chunk_damage(self, ci, reason: str) -> Damage:
        return Damage("chunk", ci.chunk_start_offset, reason, self._index_of.get(ci.chunk_start_offset, -1),
                      ci.message_start_time, ci.message_end_time)

    def read_chunk(self, ci) -> list:
        """``[(offset, record)]`` of one chunk (by its ChunkIndex); DamagedRecording if it is damaged."""
        try:
            return self._chunk_records(ci)
        except RecordingError:
            raise
        except Exception as exc:  # noqa: BLE001 -- any failure to read a chunk is damage to that chunk
            raise DamagedRecording(self.damage_line(self._chunk_damage(ci, _reason(exc)))) from None

    def _chunk_records(self, ci) -> list:
        raw = self._read(ci.chunk_start_offset, ci.chunk_length)
        if len(raw) != ci.chunk_length or raw[0] != OP_CHUNK:
            raise ValueError("no chunk record where the chunk index points")
        (ln,) = struct.unpack_from("<Q", raw, 1)
        if ln != ci.chunk_length - 9:
            raise ValueError("the chunk record's length does not match the chunk index")
        chunk = parse_chunk(memoryview(raw)[9:])
        if (chunk.message_start_time, chunk.message_end_time, chunk.uncompressed_size, chunk.compression,
                len(chunk.data)) != (ci.message_start_time, ci.message_end_time, ci.uncompressed_size,
                                     ci.compression, ci.compressed_size):
            raise ValueError("the chunk's header does not match the chunk index")
        return records_of(chunk_data(chunk))

    def _chunks_for(self, channel_ids: "set | None") -> list:
        if channel_ids is None:
            return list(self.chunks)
        return [c for c in self.chunks if not c.message_index_offsets or channel_ids & set(c.message_index_offsets)]

    def messages(self, topics=None, log_time_order: bool = True) -> Iterator[tuple]:
        """Yield ``(schema, channel, message)``; in log-time order (ties in file order) unless
        ``log_time_order`` is False (file order).  ``topics``: only these.  A damaged chunk raises
        DamagedRecording when the reading reaches it."""
        s = self.summary
        want = None if topics is None else {cid for cid, ch in s.channels.items() if ch.topic in set(topics)}
        chunks = self._chunks_for(want)

        def msgs(ci):
            out = []
            for pos, rec in self.read_chunk(ci):
                if type(rec).__name__ == "Message" and (want is None or rec.channel_id in want):
                    ch = s.channels.get(rec.channel_id)
                    if ch is None:
                        raise DamagedRecording(self.damage_line(self._chunk_damage(
                            ci, f"a message on channel {rec.channel_id}, which the summary does not list")))
                    out.append((s.schemas.get(ch.schema_id), ch, rec))
            if log_time_order:
                out.sort(key=lambda m: m[2].log_time)
            return out

        ordered = all(a.message_end_time <= b.message_start_time for a, b in zip(chunks, chunks[1:]))
        if ordered or not log_time_order:
            for ci in chunks:
                yield from msgs(ci)
            return
        # chunks overlap in time: merge them lazily (a chunk is read when its start time comes up)
        heap = [(ci.message_start_time, ci.chunk_start_offset, -1, i) for i, ci in enumerate(chunks)]
        heapq.heapify(heap)
        held: dict = {}
        while heap:
            t, off, k, i = heapq.heappop(heap)
            if k < 0:
                held[i] = msgs(chunks[i])
                for j, m in enumerate(held[i]):
                    heapq.heappush(heap, (m[2].log_time, off, j, i))
            else:
                yield held[i][k]
                if k == len(held[i]) - 1:
                    del held[i]

    def decoded_messages(self, topics=None) -> Iterator[tuple]:
        """Yield ``(schema, channel, message, decoded)`` (mcap_ros2 decoding from the embedded schemas)."""
        from mcap_ros2.decoder import DecoderFactory

        factory = DecoderFactory()
        decoders: dict = {}
        for schema, channel, message in self.messages(topics):
            dec = decoders.get(channel.id)
            if dec is None:
                try:
                    dec = factory.decoder_for(channel.message_encoding, schema)
                except Exception as exc:  # noqa: BLE001 -- a schema the decoder cannot parse
                    raise RecordingError(f"{self.path}: topic {channel.topic}: schema "
                                         f"{getattr(schema, 'name', '?')} does not parse ({_reason(exc)})") from None
                if dec is None:
                    raise RecordingError(f"{self.path}: topic {channel.topic}: no decoder for encoding "
                                         f"{channel.message_encoding!r}")
                decoders[channel.id] = dec
            try:
                decoded = dec(message.data)
            except Exception as exc:  # noqa: BLE001 -- bytes that pass the CRC but not the schema
                raise RecordingError(f"{self.path}: a message on {channel.topic} at log time "
                                     f"{message.log_time * 1e-9:.3f} s does not decode with its schema "
                                     f"({_reason(exc)})") from None
            yield schema, channel, message, decoded

    # -- metadata -----------------------------------------------------------------------------
    def _metadata_record(self, mi):
        from mcap.records import Metadata

        raw = self._read(mi.offset, mi.length)
        if len(raw) != mi.length or raw[0] != OP_METADATA or struct.unpack_from("<Q", raw, 1)[0] != mi.length - 9:
            raise ValueError("no metadata record where the metadata index points")
        rec = _parse_record(Metadata, raw[9:])
        if rec.name != mi.name:
            raise ValueError(f"the record is named {rec.name[:40]!r}, the index says {mi.name!r}")
        return rec

    def metadata(self) -> dict:
        """``{name: {key: value}}`` of every metadata record; DamagedRecording if one is damaged."""
        out = {}
        for mi in self.summary.metadata_indexes:
            try:
                rec = self._metadata_record(mi)
            except Exception as exc:  # noqa: BLE001
                raise DamagedRecording(self.damage_line(Damage(f"metadata record {mi.name!r}", mi.offset,
                                                               _reason(exc)))) from None
            out[rec.name] = dict(rec.metadata)
        return out

    # -- everything ---------------------------------------------------------------------------
    def verify(self, indexes: bool = True) -> list:
        """Every damaged part (empty: the file is intact): each chunk (CRC), and with ``indexes``
        each chunk's message index and each metadata record."""
        from mcap.records import MessageIndex

        bad = []
        for ci in self.chunks:
            try:
                recs = self._chunk_records(ci)
            except RecordingError:
                raise
            except Exception as exc:  # noqa: BLE001
                bad.append(self._chunk_damage(ci, _reason(exc)))
                continue
            if not indexes:
                continue
            have: dict = {}
            for pos, rec in recs:
                if type(rec).__name__ == "Message":
                    have.setdefault(rec.channel_id, []).append((rec.log_time, pos))
            try:
                for cid, off in ci.message_index_offsets.items():
                    raw = self._read(off, 9)
                    op, ln = struct.unpack("<BQ", raw)
                    if op != OP_MESSAGE_INDEX or off + 9 + ln > self.size:
                        raise ValueError("no message index record where the chunk index points")
                    mi = _parse_record(MessageIndex, self._read(off + 9, ln))
                    if mi.channel_id != cid or sorted(mi.records) != sorted(have.get(cid, [])):
                        raise ValueError(f"its entries for channel {cid} do not match the chunk's messages")
                if set(have) - set(ci.message_index_offsets) and ci.message_index_offsets:
                    raise ValueError("channels in the chunk have no message index")
            except Exception as exc:  # noqa: BLE001
                d = self._chunk_damage(ci, _reason(exc))
                d.what = "message index"
                bad.append(d)
        if indexes:
            for mi in self.summary.metadata_indexes:
                try:
                    self._metadata_record(mi)
                except Exception as exc:  # noqa: BLE001
                    bad.append(Damage(f"metadata record {mi.name!r}", mi.offset, _reason(exc)))
            if not bad:
                bad += self._data_section_damage()
        return bad

    def _data_section_damage(self) -> list:
        """The data section against the CRC in its DataEnd record (when the writer stored one): the
        only check that covers metadata text and every byte between the chunks."""
        at = self._summary_start - 13
        raw = self._read(at, 13) if at > 8 else b""
        if len(raw) != 13 or raw[0] != OP_DATA_END or struct.unpack_from("<Q", raw, 1)[0] != 4:
            return []
        (stored,) = struct.unpack_from("<I", raw, 9)
        if not stored:
            return []
        crc, pos = 0, 0
        self._f.seek(0)
        while pos < at:
            block = self._f.read(min(1 << 20, at - pos))
            crc = zlib.crc32(block, crc)
            pos += len(block)
        if crc == stored:
            return []
        return [Damage("data section", 0, f"CRC mismatch: stored {stored:08x}, computed {crc:08x}, with every "
                                          f"chunk intact: a metadata or index record is damaged")]

    def raise_if_damaged(self, indexes: bool = False) -> None:
        """DamagedRecording naming the first damaged part and how many there are, if any."""
        bad = self.verify(indexes=indexes)
        if bad:
            n_chunks = sum(d.what == "chunk" for d in bad)
            extra = (f"; {len(bad)} damaged parts in all ({n_chunks} of {len(self.chunks)} chunks)"
                     if len(bad) > 1 else "")
            raise DamagedRecording(self.damage_line(bad[0], extra))


# ---------------------------------------------------------------------------------------------
# any file, finished or not: walk the data section record by record, resynchronizing after damage
# ---------------------------------------------------------------------------------------------
@dataclass
class ScanItem:
    """One thing :func:`scan` found, in file order.

    kind: 'header' | 'schema' | 'channel' | 'metadata' | 'message' (record) | 'chunk' (records: the
    chunk's [(offset, record)]) | 'damaged' (offset .. end: bytes that could not be read; start_ns /
    end_ns: the damaged chunk's own span when its header could be read; chunk: the bytes are (or
    start) a chunk record, else they held no messages as far as can be told) | 'end' (reason: why
    the walk stopped; complete: the data section ended properly)."""
    kind: str
    offset: int
    record: object = None
    records: list = None
    end: int = 0
    reason: str = ""
    start_ns: "int | None" = None
    end_ns: "int | None" = None
    complete: bool = False
    chunk: bool = False


def _chunk_times(buf, pos: int, size: int):
    """The (start, end) log times in the header of the chunk record at ``pos``, if it looks sane."""
    if pos + 9 + 16 <= size and buf[pos] == OP_CHUNK:
        a, b = struct.unpack_from("<QQ", buf, pos + 9)
        if a <= b:
            return a, b
    return None, None


def _record_fits(buf, pos: int, size: int) -> bool:
    if pos + 9 > size:
        return pos == size
    op = buf[pos]
    (ln,) = struct.unpack_from("<Q", buf, pos + 1)
    return op in KNOWN_OPCODES and pos + 9 + ln <= size


def _chunk_at(buf, pos: int, size: int, need_crc: bool):
    """(Chunk, records) of the intact chunk record at ``pos``; an exception saying why there is none."""
    if pos + 9 > size or buf[pos] != OP_CHUNK:
        raise ValueError("no chunk record there")
    (ln,) = struct.unpack_from("<Q", buf, pos + 1)
    if ln < _CHUNK_FIXED.size + 8 or pos + 9 + ln > size:
        raise ValueError("the chunk record's length is not plausible")
    chunk = parse_chunk(buf[pos + 9:pos + 9 + ln])
    if need_crc and not chunk.uncompressed_crc:
        raise ValueError("no CRC")
    return chunk, records_of(chunk_data(chunk))


def _resync(buf, start: int, size: int, known: list) -> tuple:
    """(offset of the next intact chunk at or after ``start`` or None, [(offset, why)] of the damaged
    chunks passed on the way): the chunk offsets a readable summary lists (``known``), else a search
    for a chunk record whose CRC checks (only a CRC makes a chunk found by searching trustworthy)."""
    if known:
        passed = []
        for off in known:
            if off < start:
                continue
            try:
                _chunk_at(buf, off, size, need_crc=False)
                return off, passed
            except Exception as exc:  # noqa: BLE001 -- a damaged chunk
                passed.append((off, _reason(exc)))
        return None, passed
    pos = start
    while True:
        pos = buf.find(bytes([OP_CHUNK]), pos, size)
        if pos < 0:
            return None, []
        try:
            _chunk_at(buf, pos, size, need_crc=True)
            return pos, []
        except Exception:  # noqa: BLE001 -- not a chunk, or a damaged one
            pos += 1


def _known_chunk_offsets(path: Path) -> list:
    try:
        with McapFile(path) as m:
            return [c.chunk_start_offset for c in m.chunks]
    except RecordingError:
        return []


def summary_records(path: Path) -> "tuple[dict, dict]":
    """(schemas, channels) by id from the summary section, if it is readable (else empty)."""
    try:
        with McapFile(path) as m:
            return dict(m.summary.schemas), dict(m.summary.channels)
    except RecordingError:
        return {}, {}


def scan(path: "str | Path") -> Iterator[ScanItem]:
    """Walk the data section of ``path`` (finished or not), yielding what it holds in file order.

    A damaged chunk whose header still reads is skipped by its length when a record starts where
    that length points; after any other damage the walk resumes at the next intact chunk (the next
    offset a readable summary lists, or the next chunk record whose CRC checks).  A length that was
    taken on trust (a record skipped unread, such as a message index, or such a damaged chunk) and
    led to damage is itself suspected: the search for the next intact chunk then starts just after
    that record, so a flipped length cannot jump over intact chunks.  Magic bytes are the caller's.
    """
    from mcap.records import Channel, Header, Message, Metadata, Schema

    p = Path(path)
    with open(p, "rb") as f:
        size = f.seek(0, io.SEEK_END)
        if size <= 8:
            yield ScanItem("end", size, reason=f"the file ends at byte {size}, after the magic", end=size)
            return
        buf = mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ)
        try:
            yield from _walk(p, buf, size, {OP_HEADER: ("header", Header), OP_SCHEMA: ("schema", Schema),
                                            OP_CHANNEL: ("channel", Channel), OP_METADATA: ("metadata", Metadata)},
                             Message)
        finally:
            buf.close()


def _walk(p: Path, buf, size: int, parsers: dict, message_cls) -> Iterator[ScanItem]:
    known = None
    pos = 8
    trusted_from = None           # the record whose unchecked length brought the walk to ``pos``
    while True:
        if pos == size:
            yield ScanItem("end", pos, reason=f"the file ends at byte {size} without a data end record", end=size)
            return
        reason = ""
        if pos + 9 > size:
            reason = f"an incomplete record (the file ends at byte {size})"
        else:
            op = buf[pos]
            (ln,) = struct.unpack_from("<Q", buf, pos + 1)
            nxt = pos + 9 + ln
            if op in (OP_DATA_END, OP_FOOTER) and nxt <= size:
                yield ScanItem("end", pos, reason="", complete=True, end=nxt)
                return
            if op not in KNOWN_OPCODES:
                reason = f"an unknown record (opcode {op})"
            elif nxt > size:
                reason = f"an incomplete record (it needs {ln} bytes; the file ends at byte {size})"
            else:
                body = buf[pos + 9:nxt]
                try:
                    if op == OP_CHUNK:
                        chunk, recs = decode_chunk(body)
                        yield ScanItem("chunk", pos, record=chunk, records=recs, end=nxt)
                    elif op == OP_MESSAGE:
                        yield ScanItem("message", pos, record=_message(message_cls, body, ln), end=nxt)
                    elif op in parsers:
                        kind, cls = parsers[op]
                        yield ScanItem(kind, pos, record=_parse_record(cls, body), end=nxt)
                    trusted_from = None if (op == OP_CHUNK or op in parsers or op == OP_MESSAGE) else pos
                    pos = nxt
                    continue
                except RecordingError:
                    raise
                except Exception as exc:  # noqa: BLE001 -- a damaged record
                    reason = _reason(exc)
                    a, b = _chunk_times(buf, pos, size)
                    if op == OP_CHUNK and a is not None and _record_fits(buf, nxt, size):
                        # a chunk whose framing holds (its header reads, the next record starts
                        # where its length says): skip it by that length
                        yield ScanItem("damaged", pos, end=nxt, reason=reason, start_ns=a, end_ns=b, chunk=True)
                        trusted_from = pos
                        pos = nxt
                        continue
        if known is None:
            known = _known_chunk_offsets(p)
        if trusted_from is not None:
            # did the length that brought us here jump over an intact chunk?
            back, passed = _resync(buf, trusted_from + 1, size, known)
            if back is not None and back < pos:
                yield ScanItem("damaged", trusted_from, end=passed[0][0] if passed else back,
                               reason="its length field is damaged (it points at no record)")
                for (off, why), end in zip(passed, [o for o, _ in passed[1:]] + [back]):
                    a, b = _chunk_times(buf, off, size)
                    yield ScanItem("damaged", off, end=end, reason=why, start_ns=a, end_ns=b, chunk=True)
                trusted_from = None
                pos = back
                continue
        at = pos
        if trusted_from is not None and pos + 9 <= size and buf[pos] not in KNOWN_OPCODES:
            # no record where a trusted length pointed: that length is the damage
            at, reason = trusted_from, "its length field is damaged (it points at no record)"
        a, b = _chunk_times(buf, at, size)
        nxt, passed = _resync(buf, pos + 1, size, known)
        ends = [off for off, _ in passed] + [size if nxt is None else nxt]
        yield ScanItem("damaged", at, end=ends[0], reason=reason, start_ns=a, end_ns=b,
                       chunk=at in known if known else a is not None)
        for (off, why), end in zip(passed, ends[1:]):
            a, b = _chunk_times(buf, off, size)
            yield ScanItem("damaged", off, end=end, reason=why, start_ns=a, end_ns=b, chunk=True)
        if nxt is None:
            yield ScanItem("end", size, reason=f"{reason} at byte offset {pos}", end=size)
            return
        trusted_from = None
        pos = nxt


def _message(cls, body, ln):
    from mcap.data_stream import ReadDataStream

    return cls.read(ReadDataStream(io.BytesIO(bytes(body))), ln)
