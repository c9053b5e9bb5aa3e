"""The generated parts of docs/ are what the code gives (tools/gen_docs.py; benchmarks/run_all.py --markdown).

- docs/nodes.md: topics, QoS and every node's parameters, regenerated here and compared block by block;
- docs/results.md: each claim row's verdict is the one tests/test_campaign_claims.py pins (the exact table is
  compared with a campaign run in tests/test_campaign_claims.py, on its session campaign);
- docs/benchmarks.md: its latest-run block is the table run_all.py writes from benchmarks/latest.json (the saved
  raw result of that run), headed by date, machine, commit and load.
"""
from __future__ import annotations

import json
import re
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tools"))
sys.path.insert(0, str(ROOT / "benchmarks"))

import gen_docs  # noqa: E402


def page(name: str) -> str:
    return (ROOT / "docs" / name).read_text(encoding="utf-8")


@pytest.mark.parametrize("name", sorted(gen_docs.nodes_blocks()))
def test_nodes_md_block_is_generated_from_the_code(name):
    assert gen_docs.block(page("nodes.md"), name).strip() == gen_docs.nodes_blocks()[name].strip(), \
        "docs/nodes.md differs from the code: run .venv/bin/python tools/gen_docs.py nodes"


def test_nodes_md_names_every_parameter_of_every_node():
    from orni_control.nodes import mrac_params, pilot_params
    from orni_sim.nodes import plant_params

    text = page("nodes.md")
    for table, block in ((plant_params.PARAMETERS, "nodes.plant"), (mrac_params.PARAMETERS, "nodes.mrac"),
                         (pilot_params.PARAMETERS, "nodes.pilot")):
        body = gen_docs.block(text, block)
        assert len(table) > 10
        for name, _default, _meaning in table:
            assert f"| `{name}` |" in body, (block, name)


def test_render_replaces_a_block_and_check_sees_a_change(tmp_path):
    """The generator writes only between the markers, and a stale page differs from the rendered one."""
    text = ("intro\n\n<!-- BEGIN GENERATED nodes.plant: x; do not edit -->\nstale\n<!-- END GENERATED nodes.plant -->\n"
            "outro\n")
    new = gen_docs.replace_block(text, "nodes.plant", "fresh", "tools/gen_docs.py nodes")
    assert new.startswith("intro\n") and new.endswith("outro\n") and "stale" not in new
    assert gen_docs.block(new, "nodes.plant") == "fresh\n"
    assert gen_docs.replace_block(new, "nodes.plant", "fresh", "tools/gen_docs.py nodes") == new


def _claim_rows(text: str) -> dict:
    rows = re.findall(r"^\| `(\w+)` \|.*\| \*\*(yes|NO|n/a)\*\* \|$", gen_docs.block(text, "results.claims"), re.M)
    return {cid: {"yes": True, "NO": False, "n/a": None}[v] for cid, v in rows}


def test_results_md_rows_are_the_pinned_verdicts():
    import test_campaign_claims as T

    got = _claim_rows(page("results.md"))
    assert got == T.EXPECTED
    n = sum(1 for v in T.EXPECTED.values() if v)
    assert f"**{n} of {len(T.EXPECTED)} claims reproduced**" in page("results.md")


def test_benchmarks_md_latest_block_is_run_alls_table():
    import run_all

    body = gen_docs.block(page("benchmarks.md"), "benchmarks.latest")
    head = body.splitlines()[0]
    m = re.match(r"Measured (\d{4}-\d\d-\d\d \d\d:\d\d) on (\d+) cores, (.+), Python [\d.]+(, commit \w+\+?)? "
                 r"\(`python benchmarks/run_all.py`, \d+ s; load average [\d.]+ -> [\d.]+\)\.$", head)
    assert m, head
    assert m.group(3) != "unknown"
    rows = [ln for ln in body.splitlines() if ln.startswith("| ")]
    assert rows[0] == "| " + " | ".join(run_all.HEADER) + " |"
    assert len(rows) > 15 and not any("FAILED" in r for r in rows), rows
    # and it is the table of the saved raw result, to the letter
    info = json.loads((ROOT / "benchmarks" / "latest.json").read_text(encoding="utf-8"))
    assert body.strip() == run_all.markdown_table(run_all.build_rows(info["results"]), info).strip(), \
        "docs/benchmarks.md: run benchmarks/run_all.py --from-json benchmarks/latest.json --markdown docs/benchmarks.md"
