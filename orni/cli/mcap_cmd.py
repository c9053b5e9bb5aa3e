"""``orni mcap``: inspect and repair recordings.

    orni mcap info FILE [--json]          topics, types, counts, sim-time span, embedded metadata,
                                          after checking every chunk's CRC, message index and
                                          metadata record (a damaged part: one line, exit 2)
    orni mcap recover FILE [-o OUT] [--json]
                                          write every intact chunk of a damaged or unfinished file
                                          (SIGKILL, bit rot) to OUT (default FILE.recovered.mcap)
                                          and list what was lost
"""
from __future__ import annotations

import json
import sys

from orni.recording.mcap_file import McapFile
from orni.recording.recover import recover, recovery_info


def add_arguments(p) -> None:
    sub = p.add_subparsers(dest="mcap_verb", metavar="VERB", parser_class=type(p))
    sub.required = True
    pi = sub.add_parser("info", help="topics, counts and metadata of a recording")
    pi.add_argument("file")
    pi.add_argument("--json", action="store_true", help="machine-readable output on stdout")
    pr = sub.add_parser("recover", help="save the intact chunks of a damaged or unfinished recording")
    pr.add_argument("file")
    pr.add_argument("-o", "--output", help="output path (default FILE.recovered.mcap)")
    pr.add_argument("--json", action="store_true", help="machine-readable output on stdout")


def _info(path: str) -> dict:
    """What the file holds, from its summary, after checking every part of it (chunk CRCs, message
    indexes, metadata records): a damaged part is a one-line DamagedRecording."""
    with McapFile(path) as m:
        s = m.summary
        m.raise_if_damaged(indexes=True)
        topics = {}
        for cid, ch in s.channels.items():
            sch = s.schemas.get(ch.schema_id)
            topics[ch.topic] = {"type": sch.name if sch else "", "encoding": ch.message_encoding,
                                "messages": int(s.statistics.channel_message_counts.get(cid, 0)),
                                "topic_type_hash": ch.metadata.get("topic_type_hash", "")}
        meta = m.metadata()
        st = s.statistics
        out = {"file": str(m.path), "profile": m.header.profile, "library": m.header.library,
               "messages": int(st.message_count), "chunks": int(st.chunk_count),
               "start_s": st.message_start_time * 1e-9, "end_s": st.message_end_time * 1e-9,
               "topics": topics, "metadata": {name: sorted(d) for name, d in meta.items()},
               "compression": sorted({ci.compression or "none" for ci in s.chunk_indexes}),
               "checked": "every chunk's CRC, message index and metadata record"}
        rec = recovery_info(meta)
        if rec:
            out["recovered_from"] = rec
        return out


def run(args) -> int:
    if args.mcap_verb == "info":
        info = _info(args.file)
        if args.json:
            json.dump(info, sys.stdout, indent=2)
            print()
        else:
            print(f"{info['file']}: profile {info['profile']!r}, {info['messages']} messages, {info['chunks']} chunks "
                  f"({','.join(info['compression'])}), log time {info['start_s']:.3f} .. {info['end_s']:.3f} s")
            for t, d in sorted(info["topics"].items()):
                print(f"  {t:32s} {d['type']:34s} {d['messages']:8d}")
            for name, keys in info["metadata"].items():
                print(f"  metadata {name}: {', '.join(keys)}")
            rec = info.get("recovered_from")
            if rec:
                print(f"  recovered from {rec['source_file']} ({'finished' if rec['input_complete'] else 'unfinished'}"
                      f" input): {len(rec['lost'])} parts lost", file=sys.stdout)
                for x in rec["lost"]:
                    a = "?" if x.get("start_s") is None else f"{x['start_s']:.3f}"
                    b = "end" if x.get("end_s") is None else f"{x['end_s']:.3f} s"
                    what = "no messages (not a chunk)" if x.get("kind") == "other" else f"log time {a}-{b}"
                    print(f"    {what} (bytes {x.get('offset')}-{x.get('end_offset')}: {x.get('reason')})")
        return 0

    res = recover(args.file, args.output)
    if args.json:
        json.dump(res.as_dict(), sys.stdout, indent=2)
        print()
    else:
        print(f"recovered {res.messages} messages in {res.chunks} chunks to {res.output}"
              + (f" (input ended: {res.stopped_at})" if res.stopped_at else "")
              + (f"; {len(res.lost)} damaged or incomplete parts lost" if res.lost else "; nothing lost"),
              file=sys.stderr)
        for x in res.lost:
            print(f"  lost {x.describe()}", file=sys.stderr)
        if res.dropped_messages:
            print(f"  dropped {res.dropped_messages} messages whose channel was defined only in a lost part",
                  file=sys.stderr)
        for t, n in sorted(res.per_topic.items()):
            print(f"  {t:32s} {n:8d}", file=sys.stderr)
    return 0
