"""Save what can be saved of a damaged or unfinished MCAP file (SIGKILL, power loss, full disk, bit rot).

The input's data section is walked record by record (:func:`orni.recording.mcap_file.scan`): every
intact chunk -- its uncompressed bytes match its CRC -- before and after a damaged one is kept, with
its schemas, channels and messages, and every readable metadata record.  After a damaged record the
walk resumes at the next intact chunk (the next one a readable summary lists, else the next chunk
record whose CRC checks).  The output is a new, finished file: same profile, schemas, channel
metadata and message times, one output chunk per kept input chunk, a fresh ``rosbag2`` metadata
record, and an ``orni_recovery`` metadata record listing what was lost (byte offsets, log-time
spans, topics where the input's summary names them).  A channel whose definition was only in a
lost chunk is taken from the input's summary when that is readable; otherwise its messages cannot
be kept and are counted as dropped.  What a crash loses is the chunk still open in the writer's
memory (see docs/recording.md).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from orni.recording.mcap_file import MCAP_MAGIC, McapFile, scan
from orni.recording.mcap_writer import RecordingError

RECOVERY_RECORD = "orni_recovery"


@dataclass
class Lost:
    """A part of the input that could not be kept: bytes ``offset`` .. ``end_offset``.  ``kind``:
    'chunk' (a damaged or incomplete chunk: the messages logged in ``start_ns`` .. ``end_ns`` on
    ``topics``, when the input's summary names them, are missing), 'other' (no chunk there by the
    input's summary: an index or metadata record, no message lost) or 'unknown' (no summary to
    tell: messages may be missing in the span, None = open)."""
    offset: int
    end_offset: int
    reason: str
    start_ns: "int | None" = None
    end_ns: "int | None" = None
    topics: list = field(default_factory=list)
    kind: str = "chunk"

    def as_dict(self) -> dict:
        return {"kind": self.kind, "offset": self.offset, "end_offset": self.end_offset, "reason": self.reason,
                "start_s": None if self.start_ns is None else self.start_ns * 1e-9,
                "end_s": None if self.end_ns is None else self.end_ns * 1e-9, "topics": list(self.topics)}

    def describe(self) -> str:
        if self.kind == "other":
            return f"bytes {self.offset}-{self.end_offset}: no messages (not a chunk) ({self.reason})"
        a = "?" if self.start_ns is None else f"{self.start_ns * 1e-9:.3f}"
        b = "end" if self.end_ns is None else f"{self.end_ns * 1e-9:.3f} s"
        what = f"log time {a}-{b}" if self.end_ns is not None or self.start_ns is not None else "log time unknown"
        if self.end_ns is None and self.start_ns is not None:
            what = f"everything logged after {a} s"
        on = f" on {', '.join(self.topics)}" if self.topics else ""
        return f"bytes {self.offset}-{self.end_offset}: {what}{on} ({self.reason})"


@dataclass
class RecoverResult:
    output: Path
    messages: int = 0
    chunks: int = 0                # chunks written (one per intact input chunk)
    per_topic: dict = field(default_factory=dict)
    metadata_records: int = 0
    stopped_at: str = ""          # why reading stopped early ("" = the data section ended properly)
    complete: bool = False        # the input's data section ended properly (a finished file)
    lost: list = field(default_factory=list)      # [Lost]
    dropped_messages: int = 0     # messages of a channel whose definition was lost

    def as_dict(self) -> dict:
        return {"output": str(self.output), "messages": self.messages, "chunks": self.chunks,
                "per_topic": dict(self.per_topic), "metadata_records": self.metadata_records,
                "stopped_at": self.stopped_at, "input_was_complete": self.complete,
                "lost": [x.as_dict() for x in self.lost], "dropped_messages": self.dropped_messages}


def _input_summary(src: Path):
    """(schemas, channels, chunk index by offset) from the input's summary, when it is readable."""
    try:
        with McapFile(src) as m:
            return dict(m.summary.schemas), dict(m.summary.channels), {c.chunk_start_offset: c for c in m.chunks}
    except RecordingError:
        return {}, {}, {}


def recover(path: "str | Path", output: "str | Path | None" = None, compression: str = "zstd") -> RecoverResult:
    """Write ``output`` (default ``<stem>.recovered.mcap``) from the intact part of ``path``."""
    import yaml
    from mcap.writer import CompressionType, Writer

    src = Path(path)
    if not src.is_file():
        raise RecordingError(f"{src}: file not found")
    with open(src, "rb") as f:
        if f.read(8) != MCAP_MAGIC:
            raise RecordingError(f"{src}: not an MCAP file (bad magic bytes)")
    dst = Path(output) if output else src.with_name(src.stem + ".recovered.mcap")
    if dst.resolve() == src.resolve():
        raise RecordingError(f"{dst}: output must differ from the input")
    comp = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}[compression]
    sum_schemas, sum_channels, sum_chunks = _input_summary(src)

    res = RecoverResult(output=dst)
    schemas: dict = {}            # input schema id -> Schema (as read)
    chans: dict = {}              # input channel id -> Channel (as read)
    out_schema: dict = {}         # input schema id -> output id
    out_chan: dict = {}           # input channel id -> output id
    counts: dict = {}
    earlier_lost: list = []
    t_min = t_max = None
    state = {"started": False}
    kept_spans: list = []         # (offset, start_ns, end_ns) of each kept chunk, for lost spans' bounds

    with open(dst, "wb") as fout:
        w = Writer(fout, chunk_size=1 << 40, compression=comp, enable_data_crcs=True)

        def start(profile="ros2", library="orni-recover"):
            if not state["started"]:
                w.start(profile=profile, library=library or "orni-recover")
                state["started"] = True

        def channel_id(cid):
            """The output channel for input channel ``cid`` (registered on first use), or None."""
            if cid in out_chan:
                return out_chan[cid]
            ch = chans.get(cid) or sum_channels.get(cid)
            if ch is None:
                return None
            sid = ch.schema_id
            if sid and sid not in out_schema:
                sch = schemas.get(sid) or sum_schemas.get(sid)
                if sch is None:
                    return None
                start()
                out_schema[sid] = w.register_schema(sch.name, sch.encoding, sch.data)
            start()
            out_chan[cid] = w.register_channel(ch.topic, ch.message_encoding, out_schema.get(sid, 0), dict(ch.metadata))
            counts.setdefault(cid, 0)
            return out_chan[cid]

        def add(msg) -> None:
            nonlocal t_min, t_max
            oc = channel_id(msg.channel_id)
            if oc is None:
                res.dropped_messages += 1
                return
            w.add_message(oc, msg.log_time, msg.data, msg.publish_time, msg.sequence)
            counts[msg.channel_id] += 1
            res.messages += 1
            t_min = msg.log_time if t_min is None else min(t_min, msg.log_time)
            t_max = msg.log_time if t_max is None else max(t_max, msg.log_time)

        def note(rec) -> None:
            kind = type(rec).__name__
            if kind == "Schema":
                schemas.setdefault(rec.id, rec)
            elif kind == "Channel":
                if rec.id not in chans:
                    chans[rec.id] = rec
                    channel_id(rec.id)
            elif kind == "Message":
                add(rec)

        loose = 0                 # bytes of top-level (unchunked) messages since the last flush
        for it in scan(src):
            if it.kind == "header":
                start(it.record.profile, it.record.library)
            elif it.kind in ("schema", "channel"):
                note(it.record)
            elif it.kind == "message":
                note(it.record)
                loose += len(it.record.data) + 31
                if loose >= 1 << 16:
                    w.flush()
                    res.chunks += 1
                    loose = 0
            elif it.kind == "metadata":
                name, data = it.record.name, dict(it.record.metadata)
                if name == "rosbag2":
                    continue                  # rebuilt below
                if name == RECOVERY_RECORD:   # recovered before: what was lost then is still lost
                    earlier_lost += (recovery_info({name: data}) or {}).get("lost", [])
                    continue
                start()
                w.add_metadata(name, data)
                res.metadata_records += 1
            elif it.kind == "chunk":
                if loose:
                    w.flush()
                    res.chunks += 1
                    loose = 0
                n0 = res.messages
                for _pos, rec in it.records:
                    note(rec)
                if res.messages > n0:
                    w.flush()                 # one output chunk per kept input chunk
                    res.chunks += 1
                kept_spans.append((it.offset, it.record.message_start_time, it.record.message_end_time))
            elif it.kind == "damaged":
                ci = sum_chunks.get(it.offset)
                a, b = (ci.message_start_time, ci.message_end_time) if ci is not None else (it.start_ns, it.end_ns)
                topics = sorted({sum_channels[c].topic for c in ci.message_index_offsets if c in sum_channels}) \
                    if ci is not None else []
                kind = "chunk" if it.chunk or ci is not None else ("other" if sum_chunks else "unknown")
                if kind == "other":
                    a = b = None
                res.lost.append(Lost(it.offset, it.end, it.reason, a, b, topics, kind))
            elif it.kind == "end":
                res.complete = it.complete
                res.stopped_at = "" if it.complete else it.reason
        if loose:
            w.flush()
            res.chunks += 1
        if not state["started"] or res.messages == 0:
            fout.close()
            dst.unlink(missing_ok=True)
            if res.dropped_messages:
                raise RecordingError(f"{src}: the schemas and channels were in a lost chunk and the summary is "
                                     f"damaged too: {res.dropped_messages} intact messages cannot be typed; "
                                     f"nothing to recover")
            why = f" ({res.stopped_at})" if res.stopped_at else ""
            raise RecordingError(f"{src}: no intact chunk holding a message{why}; nothing to recover")
        for cid in sum_channels:          # a topic whose every message was lost still shows, with 0
            channel_id(cid)
        _bound_lost_spans(res.lost, kept_spans)
        chan = {cid: chans.get(cid) or sum_channels[cid] for cid in out_chan}
        topic_of = {cid: ch.topic for cid, ch in chan.items()}
        res.per_topic = {topic_of[c]: counts.get(c, 0) for c in out_chan}
        types = {cid: getattr(schemas.get(ch.schema_id) or sum_schemas.get(ch.schema_id), "name", "")
                 for cid, ch in chan.items()}
        qos = {cid: ch.metadata.get("offered_qos_profiles", "") for cid, ch in chan.items()}
        hashes = {cid: ch.metadata.get("topic_type_hash", "") for cid, ch in chan.items()}
        w.add_metadata(RECOVERY_RECORD, {
            "source_file": src.name, "recovered_by": "orni mcap recover",
            "input_complete": "true" if res.complete else "false", "stopped_at": res.stopped_at,
            "dropped_messages": str(res.dropped_messages),
            "lost_yaml": yaml.safe_dump(earlier_lost + [x.as_dict() for x in res.lost], sort_keys=False)})
        meta = _rosbag2_metadata(dst.name, topic_of, types, qos, hashes, counts, t_min, t_max, res.messages)
        w.add_metadata("rosbag2", {"serialized_metadata": yaml.safe_dump(meta, sort_keys=False)})
        w.finish()
    return res


def _bound_lost_spans(lost: list, kept: list) -> None:
    """Give a lost part whose own header was unreadable the span between its intact neighbours."""
    for x in lost:
        if x.kind == "other" or (x.start_ns is not None and x.end_ns is not None):
            continue
        before = [e for off, _s, e in kept if off < x.offset]
        after = [s for off, s, _e in kept if off > x.offset]
        if x.start_ns is None and before:
            x.start_ns = max(before)
        if x.end_ns is None and after:
            x.end_ns = min(after)


def recovery_info(metadata: dict) -> "dict | None":
    """The ``orni_recovery`` record of a recovered file (``{name: {key: value}}`` metadata), parsed:
    ``{"source_file", "input_complete", "stopped_at", "dropped_messages", "lost": [{offset,
    end_offset, reason, start_s, end_s, topics}]}``; None for a file that was not recovered."""
    import yaml

    rec = metadata.get(RECOVERY_RECORD)
    if rec is None:
        return None
    try:
        lost = yaml.safe_load(rec.get("lost_yaml", "")) or []
    except yaml.YAMLError:
        lost = []
    return {"source_file": rec.get("source_file", ""), "input_complete": rec.get("input_complete") == "true",
            "stopped_at": rec.get("stopped_at", ""), "dropped_messages": int(rec.get("dropped_messages", 0) or 0),
            "lost": [x for x in lost if isinstance(x, dict)]}


def _rosbag2_metadata(fname, topic_of, types, qos, hashes, counts, t_min, t_max, total) -> dict:
    import yaml

    start = t_min or 0
    dur = (t_max - t_min) if t_min is not None else 0
    topics = []
    for cid, topic in topic_of.items():
        try:
            profiles = yaml.safe_load(qos.get(cid, "")) or []
        except yaml.YAMLError:
            profiles = []
        topics.append({"topic_metadata": {"name": topic, "type": types.get(cid, ""), "serialization_format": "cdr",
                                          "offered_qos_profiles": profiles,
                                          "type_description_hash": hashes.get(cid, "")},
                       "message_count": counts.get(cid, 0)})
    return {"version": 9, "storage_identifier": "mcap", "duration": {"nanoseconds": int(dur)},
            "starting_time": {"nanoseconds_since_epoch": int(start)}, "message_count": int(total),
            "topics_with_message_count": topics, "compression_format": "", "compression_mode": "",
            "relative_file_paths": [fname],
            "files": [{"path": fname, "starting_time": {"nanoseconds_since_epoch": int(start)},
                       "duration": {"nanoseconds": int(dur)}, "message_count": int(total)}],
            "custom_data": {}, "ros_distro": "kilted"}
