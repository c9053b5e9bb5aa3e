#!/usr/bin/env python3
"""The generated parts of docs/: written from the code, checked by tests/test_docs_generated.py.

    .venv/bin/python tools/gen_docs.py nodes      # docs/nodes.md: topics, QoS, every node's parameters
    .venv/bin/python tools/gen_docs.py results    # docs/results.md: the thesis claims, from a campaign run (~10 s)
    .venv/bin/python tools/gen_docs.py all [--check]

A page holds hand-written prose and generated blocks between two marker lines::

    <!-- BEGIN GENERATED nodes.topics: tools/gen_docs.py nodes; do not edit -->
    ...
    <!-- END GENERATED nodes.topics -->

The generator replaces only what is between the markers.  ``--check`` writes nothing and exits 1 (with a
unified diff on stderr) when a page differs from what the code gives.  ``docs/benchmarks.md`` has its own
generator, ``benchmarks/run_all.py --markdown docs/benchmarks.md``, on the same markers (:func:`replace_block`).
"""
from __future__ import annotations

import argparse
import difflib
import re
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
for _p in (ROOT, ROOT / "orni_sim", ROOT / "orni_control"):
    if str(_p) not in sys.path:
        sys.path.insert(0, str(_p))


# -- the markers ---------------------------------------------------------------------------------------

def _markers(name: str) -> "tuple[re.Pattern, str]":
    pat = re.compile(rf"^<!-- BEGIN GENERATED {re.escape(name)}:[^\n]*-->\n(.*?)^<!-- END GENERATED {re.escape(name)} -->$",
                     re.S | re.M)
    return pat, name


def block(text: str, name: str) -> str:
    """The body of generated block ``name`` in ``text`` (ValueError when the page has no such block)."""
    m = _markers(name)[0].search(text)
    if m is None:
        raise ValueError(f"no generated block {name!r}")
    return m.group(1)


def replace_block(text: str, name: str, body: str, how: str) -> str:
    """``text`` with block ``name``'s body replaced by ``body`` (one trailing newline); the block is appended
    at the end of the page when it has none.  ``how``: the command that writes it (in the BEGIN line)."""
    body = body.rstrip("\n") + "\n"
    begin = f"<!-- BEGIN GENERATED {name}: {how}; do not edit -->\n"
    end = f"<!-- END GENERATED {name} -->"
    pat = _markers(name)[0]
    if pat.search(text):
        return pat.sub(lambda _m: begin + body + end, text, count=1)
    return text.rstrip("\n") + "\n\n" + begin + body + end + "\n"


# -- docs/nodes.md ------------------------------------------------------------------------------------------

def _cell(x) -> str:
    return str(x).replace("|", "\\|").replace("\n", " ")


#: the default column of a flag (an option without a value)
FLAG = object()


def _default(v) -> str:
    if v is FLAG:
        return "(flag)"
    if v is None:
        return "(unset)"
    if v == "":
        return '`""`'
    if isinstance(v, bool):
        return f"`{str(v).lower()}`"
    if isinstance(v, list):
        return "`[]`" if not v else "`" + " ".join(map(str, v)) + "`"
    return f"`{v}`"


def param_table(rows) -> list:
    """A node's (name, default, meaning) table as Markdown lines."""
    out = ["| parameter | default | meaning (unit) |", "|---|---|---|"]
    out += [f"| `{n}` | {_default(d)} | {_cell(m)} |" for n, d, m in rows]
    return out


#: recorder: command-line option dest -> its ROS parameter (recorder_node.RecorderNode declares them)
_RECORDER_ROS = {"output": "output", "topics": "topics", "discover": "discover", "chunk_size_bytes": "chunk_size_bytes",
                 "chunk_period_s": "chunk_period_s", "compression": "compression", "scenario": "scenario_file",
                 "params": "params_files", "queue_depth": "queue_depth", "run_id": "run_id"}


def option_rows(parser, ros: "dict | None" = None) -> list:
    """The options of an argparse parser: (option, ROS parameter or None, default, help)."""
    rows = []
    for a in parser._actions:                     # argparse keeps no public list of its actions
        if not a.option_strings or a.dest == "help":
            continue
        opt = max(a.option_strings, key=len)
        default = a.default
        if a.dest == "output" and isinstance(default, str) and default.startswith("orni_"):
            default = "orni_<UTC date-time>.mcap"
        if a.nargs == 0:                          # a flag: store_true / store_false / store_const
            default = FLAG
        choices = " (" + " | ".join(a.choices) + ")" if a.choices else ""
        rows.append((opt, (ros or {}).get(a.dest), default, (a.help or "") + choices))
    return rows


def option_table(rows, with_ros: bool) -> list:
    if with_ros:
        out = ["| option | ROS parameter | default | meaning (unit) |", "|---|---|---|---|"]
        out += [f"| `{o}` | {'`' + r + '`' if r else '(option only)'} | {_default(d)} | {_cell(h)} |" for o, r, d, h in rows]
    else:
        out = ["| option | default | meaning (unit) |", "|---|---|---|"]
        out += [f"| `{o}` | {_default(d)} | {_cell(h)} |" for o, _r, d, h in rows]
    return out


def _qos_text(q) -> str:
    rel = q.reliability.name.lower().replace("_", "-")
    dur = q.durability.name.lower()
    hist = f"keep-last {q.depth}" if q.history.name == "KEEP_LAST" else q.history.name.lower()
    return f"{rel}, {hist}, {dur}"


def topics_block() -> str:
    from orni.recording import ORNI_TOPICS
    from orni_sim.ros import topics as T

    qos = _qos_text(T.qos_reliable())
    consts = {v: k for k, v in vars(T).items() if k.startswith(("TOPIC_", "SRV_")) and isinstance(v, str)}
    lines = ["| topic / service | `orni_sim.ros.topics` | type | QoS |", "|---|---|---|---|"]
    for name, typ in sorted(ORNI_TOPICS.items(), key=lambda kv: (kv[0] == "/clock", kv[0])):
        lines.append(f"| `{name}` | `{consts.get(name, '-')}` | `{typ}` | {qos} |")
    lines.append(f"| `{T.SRV_SET_FAILURE}` (service) | `SRV_SET_FAILURE` | `orni_msgs/srv/SetFailure` | "
                 "the ROS service default (reliable, keep-last 10) |")
    lines += ["", f"History depth `QOS_DEPTH` = {T.QOS_DEPTH} messages ({T.QOS_DEPTH * 0.005:g} s of sim time at the "
              "default 200 Hz control rate); plant, mrac, pilot and viewer use `qos_reliable()`; the recorder subscribes "
              "reliable (best-effort when a publisher offers only that), keep-last `--queue-depth`, volatile."]
    return "\n".join(lines)


def nodes_blocks() -> dict:
    from orni_control.nodes import mrac_params, pilot_params
    from orni_sim.nodes import plant_params

    from orni.nodes import recorder_node, viewer_node

    return {
        "nodes.topics": topics_block(),
        "nodes.plant": "\n".join(param_table(plant_params.PARAMETERS)),
        "nodes.mrac": "\n".join(param_table(mrac_params.PARAMETERS)),
        "nodes.pilot": "\n".join(param_table(pilot_params.PARAMETERS)),
        "nodes.recorder": "\n".join(option_table(option_rows(recorder_node.build_parser(), _RECORDER_ROS), True)),
        "nodes.viewer": "\n".join(option_table(option_rows(viewer_node.build_parser()), False)),
    }


# -- docs/results.md ----------------------------------------------------------------------------------------

def campaign_summary() -> dict:
    """The campaign's claim evaluation on the thesis matrix (no figures, no report): ``orni.campaign``."""
    from orni import campaign as C

    with tempfile.TemporaryDirectory(prefix="orni-gen-docs-") as tmp:
        return C.run_campaign(tmp, jobs=2, names=C.matrix_scenarios(), png=False, report=False, progress=False)


def results_blocks(summary: "dict | None" = None) -> dict:
    from orni.report import claims_table, op_point_text

    s = campaign_summary() if summary is None else summary
    rows = s["claims"]                     # claims_table escapes a '|' in a cell ("max |u_ad|")
    table = claims_table(rows)              # header, rule, one row per claim in order, then the count
    table = (["| claim id " + table[0], "|---" + table[1]]
             + [f"| `{c['id']}` " + ln for c, ln in zip(rows, table[2:2 + len(rows)])] + table[2 + len(rows):])
    return {"results.operating_point": op_point_text(s["operating_point"]), "results.claims": "\n".join(table)}


# -- main ---------------------------------------------------------------------------------------------------

PAGES = {"nodes": (DOCS / "nodes.md", nodes_blocks), "results": (DOCS / "results.md", results_blocks)}


def render(page: str, text: str, blocks: "dict | None" = None) -> str:
    """``text`` (the page) with every generated block of ``page`` written from the code."""
    blocks = PAGES[page][1]() if blocks is None else blocks
    for name, body in blocks.items():
        text = replace_block(text, name, body, f"tools/gen_docs.py {page}")
    return text


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("page", choices=[*PAGES, "all"])
    ap.add_argument("--check", action="store_true", help="write nothing; exit 1 when a page differs from the code")
    a = ap.parse_args(argv)
    bad = 0
    for page in (list(PAGES) if a.page == "all" else [a.page]):
        path = PAGES[page][0]
        old = path.read_text(encoding="utf-8") if path.exists() else f"# {page}\n"
        new = render(page, old)
        if a.check:
            if new != old:
                bad = 1
                sys.stderr.writelines(difflib.unified_diff(old.splitlines(True), new.splitlines(True),
                                                           str(path), "generated"))
            continue
        if new != old:
            path.write_text(new, encoding="utf-8")
            print(f"gen_docs: wrote {path.relative_to(ROOT)}", file=sys.stderr)
        else:
            print(f"gen_docs: {path.relative_to(ROOT)} up to date", file=sys.stderr)
    if bad:
        print("gen_docs: error: docs differ from the code; run: .venv/bin/python tools/gen_docs.py all", file=sys.stderr)
    return bad


if __name__ == "__main__":
    sys.exit(main())
