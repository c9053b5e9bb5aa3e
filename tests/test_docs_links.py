"""Every relative link in README.md and docs/**/*.md resolves: the file exists and, for a ``#anchor``, the
target page has a heading with that GitHub slug.  Links inside fenced code blocks and inline code are not
links; ``http(s)://`` and ``mailto:`` links are not checked (no network in the suite)."""
from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]

FENCE = re.compile(r"^(```|~~~).*?^\1[^\n]*$", re.S | re.M)
INLINE_CODE = re.compile(r"`[^`\n]*`")
LINK = re.compile(r"!?\[(?:[^\]\[]|\[[^\]]*\])*\]\(\s*<?([^)\s>]+)>?(?:\s+\"[^\"]*\")?\s*\)")
HEADING = re.compile(r"^#{1,6}\s+(.*?)\s*#*\s*$", re.M)


def prose(text: str) -> str:
    """The page without code (fenced blocks, inline code spans)."""
    return INLINE_CODE.sub("", FENCE.sub("", text))


def slug(heading: str) -> str:
    """GitHub's anchor of a heading: lower case, markup and punctuation dropped, spaces to hyphens."""
    h = re.sub(r"\[([^\]]*)\]\([^)]*\)", r"\1", heading)          # a link in a heading keeps its text
    h = h.replace("`", "").strip().lower()
    h = re.sub(r"[^\w\- ]", "", h)
    return h.replace(" ", "-")


def anchors(path: Path) -> set:
    seen: dict = {}
    out = set()
    for h in HEADING.findall(FENCE.sub("", path.read_text(encoding="utf-8"))):
        s = slug(h)
        n = seen.get(s, 0)
        out.add(s if n == 0 else f"{s}-{n}")
        seen[s] = n + 1
    return out


def links(path: Path) -> list:
    return [m.group(1) for m in LINK.finditer(prose(path.read_text(encoding="utf-8")))]


def test_the_pages_are_there_and_link():
    names = {p.relative_to(ROOT).as_posix() for p in PAGES}
    for page in ("README.md", "docs/setup.md", "docs/nodes.md", "docs/sweeps.md", "docs/networking.md",
                 "docs/recording.md", "docs/results.md", "docs/benchmarks.md", "docs/faults.md", "docs/run.md"):
        assert page in names, page
    assert sum(len(links(p)) for p in PAGES) > 60


def test_slug_is_githubs():
    assert slug("The set-up (`make venv`)") == "the-set-up-make-venv"
    assert slug("Stopping, sharing, starting (issue 19)") == "stopping-sharing-starting-issue-19"
    assert slug("Networking: closed to other hosts") == "networking-closed-to-other-hosts"
    assert slug("Units and frames") == "units-and-frames"


@pytest.mark.parametrize("page", PAGES, ids=lambda p: p.relative_to(ROOT).as_posix())
def test_every_relative_link_resolves(page):
    bad = []
    for target in links(page):
        if re.match(r"^[a-z][a-z0-9+.-]*:", target):        # http:, https:, mailto: ...
            continue
        path, _, frag = target.partition("#")
        dest = page if not path else (page.parent / path).resolve()
        if not dest.exists():
            bad.append(f"{target}: no such file")
            continue
        if frag and dest.suffix == ".md" and frag not in anchors(dest):
            bad.append(f"{target}: no heading #{frag} in {dest.relative_to(ROOT)}")
    assert bad == [], bad


def test_a_broken_link_is_found(tmp_path):
    """The checker itself fails on a missing file and on a missing anchor."""
    page = tmp_path / "p.md"
    page.write_text("# Title\n\n[a](missing.md) [b](#title) [c](#nope) `[d](in-code.md)`\n```\n[e](fenced.md)\n```\n")
    assert links(page) == ["missing.md", "#title", "#nope"]
    assert "title" in anchors(page) and "nope" not in anchors(page)
