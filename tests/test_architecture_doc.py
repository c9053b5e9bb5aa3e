"""docs/architecture.md is checked against the tree: every path it names exists, every module it lists
in a layer's folder is in that folder, every class / function it names is defined in the code, and its
layer table is the one tests/test_layering.py enforces."""
from __future__ import annotations

import re
from pathlib import Path

import test_layering

ROOT = Path(__file__).resolve().parents[1]
DOC = (ROOT / "docs" / "architecture.md").read_text(encoding="utf-8")
TICKS = re.findall(r"`([^`]+)`", DOC)


def test_every_path_named_exists():
    paths = [t for t in TICKS if "/" in t and " " not in t and not t.startswith(("rerun+", "-"))
             and re.match(r"^[\w./<>-]+$", t) and "<" not in t]
    assert len(paths) > 30
    missing = [p for p in paths if not (ROOT / p.rstrip("/")).exists()]
    assert missing == [], missing


def test_each_layer_row_lists_files_of_its_folder():
    rows = [ln for ln in DOC.splitlines() if re.match(r"^\| \d \|", ln)]
    assert len(rows) == 9
    checked = 0
    for row in rows:
        cells = [c.strip() for c in row.strip("|").split("|")]
        folder = ROOT / re.findall(r"`([^`]+)`", cells[1])[0]
        for name in re.findall(r"`(\w+\.py)`", cells[2]):
            base = folder if folder.is_dir() else folder.parent
            assert (base / name).is_file(), f"{row[:40]}...: {name} not in {base}"
            checked += 1
        if folder.is_dir():                 # and the folder holds no module the row leaves out
            listed = set(re.findall(r"`(\w+\.py)`", cells[2]))
            there = {f.name for f in folder.glob("*.py") if f.name != "__init__.py"}
            assert there <= listed, f"{folder}: not on the page: {sorted(there - listed)}"
    assert checked > 40


def test_layer_numbers_match_the_layering_test():
    rows = [ln for ln in DOC.splitlines() if re.match(r"^\| \d \|", ln)]
    for row in rows:
        cells = [c.strip() for c in row.strip("|").split("|")]
        path = re.findall(r"`([^`]+)`", cells[1])[0].rstrip("/")
        parts = path.replace(".py", "").split("/")
        unit = "orni" if parts[0] == "orni" else f"{parts[1]}.{parts[2]}"
        assert test_layering.LAYERS[unit] == int(cells[0]), (unit, cells[0])


def test_names_it_gives_are_defined():
    code = "\n".join(f.read_text(encoding="utf-8") for d in ("orni", "orni_sim", "orni_control")
                     for f in (ROOT / d).rglob("*.py"))
    names = {t.split("(")[0].split(".")[-1] for t in TICKS
             if re.match(r"^[A-Za-z_][\w.]*(\(\))?$", t) and not t.endswith((".py", ".yaml", ".md"))}
    names = {n for n in names if (n[:1].isupper() and any(c.islower() for c in n)) or "_" in n}
    assert len(names) > 20
    undefined = [n for n in sorted(names) if not re.search(rf"(def|class) {re.escape(n)}\b|^{re.escape(n)} =|"
                                                            rf"\b{re.escape(n)}: ", code, re.M)]
    assert undefined == [], undefined
