"""``orni mcap``: inspect and repair recordings.

    orni mcap info FILE [--json]          topics, types, counts, sim-time span, embedded metadata
    orni mcap recover FILE [-o OUT] [--json]
                                          restore every complete chunk of a file whose writer was
                                          killed (SIGKILL); OUT defaults to FILE.recovered.mcap
"""
from __future__ import annotations

import json
import sys

from orni.recording.mcap_reader import check_mcap_file
from orni.recording.mcap_writer import RecordingError
from orni.recording.recover import recover


def add_arguments(p) -> None:
    sub = p.add_subparsers(dest="mcap_verb", metavar="VERB", parser_class=type(p))
    sub.required = True
    pi = sub.add_parser("info", help="topics, counts and metadata of a recording")
    pi.add_argument("file")
    pi.add_argument("--json", action="store_true", help="machine-readable output on stdout")
    pr = sub.add_parser("recover", help="restore the complete chunks of an unfinished recording")
    pr.add_argument("file")
    pr.add_argument("-o", "--output", help="output path (default FILE.recovered.mcap)")
    pr.add_argument("--json", action="store_true", help="machine-readable output on stdout")


def _info(path: str) -> dict:
    from mcap.reader import make_reader

    p = check_mcap_file(path)
    try:
        with open(p, "rb") as f:
            r = make_reader(f)
            header = r.get_header()
            s = r.get_summary()
            if s is None:
                raise RecordingError(f"{p}: no summary section; try 'orni mcap recover {p}'")
            topics = {}
            for cid, ch in s.channels.items():
                sch = s.schemas.get(ch.schema_id)
                topics[ch.topic] = {"type": sch.name if sch else "", "encoding": ch.message_encoding,
                                    "messages": int(s.statistics.channel_message_counts.get(cid, 0)),
                                    "topic_type_hash": ch.metadata.get("topic_type_hash", "")}
            meta = {m.name: sorted(m.metadata) for m in r.iter_metadata()}
            st = s.statistics
            return {"file": str(p), "profile": header.profile, "library": header.library,
                    "messages": int(st.message_count), "chunks": int(st.chunk_count),
                    "start_s": st.message_start_time * 1e-9, "end_s": st.message_end_time * 1e-9,
                    "topics": topics, "metadata": meta,
                    "compression": sorted({ci.compression or "none" for ci in s.chunk_indexes})}
    except RecordingError:
        raise
    except Exception as exc:  # noqa: BLE001 -- any decoder failure is a bad file
        raise RecordingError(f"{p}: cannot read MCAP ({type(exc).__name__}: {' '.join(str(exc).split())}); "
                             f"try 'orni mcap recover {p}'") from None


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
        return 0

    res = recover(args.file, args.output)
    if args.json:
        json.dump(res.as_dict(), sys.stdout, indent=2)
        print()
    else:
        print(f"recovered {res.messages} messages in {res.chunks} chunks to {res.output}"
              + (f" (input ended: {res.stopped_at})" if res.stopped_at else ""), file=sys.stderr)
        for t, n in sorted(res.per_topic.items()):
            print(f"  {t:32s} {n:8d}", file=sys.stderr)
    return 0
