"""Restore an MCAP file whose writer never finished (SIGKILL, power loss, full disk).

The file is re-read sequentially with ``mcap.stream_reader.StreamReader``; every record up to the
first incomplete one -- that is, every complete chunk, with its schemas, channels and messages,
and every metadata record -- is rewritten into a new, finished file (same profile, schemas,
channel metadata and message times) with a fresh ``rosbag2`` metadata record.  What a crash
loses is the chunk that was still open in the writer's memory (see docs/recording.md).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from orni.recording.mcap_writer import DEFAULT_CHUNK_SIZE_BYTES, RecordingError

MCAP_MAGIC = b"\x89MCAP0\r\n"


@dataclass
class RecoverResult:
    output: Path
    messages: int = 0
    chunks: int = 0
    per_topic: dict = field(default_factory=dict)
    metadata_records: int = 0
    stopped_at: str = ""          # why reading stopped ("" = clean end of file)
    complete: bool = False        # the input already had a footer

    def as_dict(self) -> dict:
        return {"output": str(self.output), "messages": self.messages, "chunks": self.chunks,
                "per_topic": dict(self.per_topic), "metadata_records": self.metadata_records,
                "stopped_at": self.stopped_at, "input_was_complete": self.complete}


def recover(path: "str | Path", output: "str | Path | None" = None, compression: str = "zstd") -> RecoverResult:
    """Write ``output`` (default ``<stem>.recovered.mcap``) from the readable part of ``path``."""
    import yaml
    from mcap.records import Channel, Chunk, DataEnd, Footer, Header, Message, Metadata, Schema
    from mcap.stream_reader import StreamReader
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

    res = RecoverResult(output=dst)
    schemas: dict[int, int] = {}
    schema_names: dict[int, str] = {}
    channels: dict[int, int] = {}
    topic_of: dict[int, str] = {}
    types: dict[int, str] = {}
    qos: dict[int, str] = {}
    hashes: dict[int, str] = {}
    counts: dict[int, int] = {}
    t_min = t_max = None
    pending_bytes = 0
    with open(src, "rb") as fin, open(dst, "wb") as fout:
        w = Writer(fout, chunk_size=1 << 40, compression=comp)
        started = False
        reader = StreamReader(fin, skip_magic=False)
        it = iter(reader.records)
        while True:
            try:
                rec = next(it)
            except StopIteration:
                break
            except Exception as exc:  # the incomplete tail: stop here
                res.stopped_at = f"{type(exc).__name__}: {' '.join(str(exc).split())}"[:200]
                break
            if isinstance(rec, Header):
                w.start(profile=rec.profile, library=rec.library or "orni-recover")
                started = True
            elif isinstance(rec, Schema):
                if rec.id not in schemas:
                    schemas[rec.id] = w.register_schema(rec.name, rec.encoding, rec.data)
                    schema_names[rec.id] = rec.name
            elif isinstance(rec, Channel):
                if rec.id not in channels and (rec.schema_id in schemas or rec.schema_id == 0):
                    channels[rec.id] = w.register_channel(rec.topic, rec.message_encoding,
                                                          schemas.get(rec.schema_id, 0), dict(rec.metadata))
                    topic_of[rec.id] = rec.topic
                    qos[rec.id] = rec.metadata.get("offered_qos_profiles", "")
                    hashes[rec.id] = rec.metadata.get("topic_type_hash", "")
                    types[rec.id] = schema_names.get(rec.schema_id, "")
            elif isinstance(rec, Message):
                if rec.channel_id not in channels:
                    continue
                w.add_message(channels[rec.channel_id], rec.log_time, rec.data, rec.publish_time, rec.sequence)
                counts[rec.channel_id] = counts.get(rec.channel_id, 0) + 1
                res.messages += 1
                t_min = rec.log_time if t_min is None else min(t_min, rec.log_time)
                t_max = rec.log_time if t_max is None else max(t_max, rec.log_time)
                pending_bytes += len(rec.data) + 31
                if pending_bytes >= DEFAULT_CHUNK_SIZE_BYTES:
                    w.flush()
                    res.chunks += 1
                    pending_bytes = 0
            elif isinstance(rec, Metadata):
                if rec.name == "rosbag2":
                    continue  # rebuilt below
                w.add_metadata(rec.name, dict(rec.metadata))
                res.metadata_records += 1
            elif isinstance(rec, (DataEnd, Footer)):
                res.complete = True
                break
            elif isinstance(rec, Chunk):
                pass
        if not started:
            fout.close()
            dst.unlink(missing_ok=True)
            raise RecordingError(f"{src}: no readable MCAP header; nothing to recover")
        if pending_bytes:
            w.flush()
            res.chunks += 1
        res.per_topic = {topic_of[c]: n for c, n in counts.items()}
        for c in channels:
            res.per_topic.setdefault(topic_of[c], 0)
        meta = _rosbag2_metadata(dst.name, topic_of, types, qos, hashes, counts,
                                 t_min, t_max, res.messages)
        w.add_metadata("rosbag2", {"serialized_metadata": yaml.safe_dump(meta, sort_keys=False)})
        w.finish()
    return res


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
