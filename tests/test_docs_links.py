"""The README's and docs' relative links point at files that exist and at headings that exist.

Anchors follow GitHub's rule: the heading's text lower-cased, punctuation other than ``-`` and
``_`` dropped, spaces turned into ``-``; a repeated heading gets ``-1``, ``-2``, ...
"""

from __future__ import annotations

import re
from collections.abc import Iterator
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]

_LINK = re.compile(r"\[[^\]]*\]\(([^)\s]+)\)")
_HEADING = re.compile(r"^(#{1,6})\s+(.*?)\s*#*\s*$")
_FENCE = re.compile(r"^\s*(```|~~~)")


def slug(heading: str) -> str:
    """GitHub's anchor of a heading's text."""
    text = re.sub(r"`([^`]*)`", r"\1", heading)           # code spans keep their text
    text = re.sub(r"\[([^\]]*)\]\([^)]*\)", r"\1", text)   # links keep their text
    text = text.strip().lower()
    text = "".join(ch for ch in text if ch.isalnum() or ch in " -_")
    return text.replace(" ", "-")


def prose_lines(path: Path) -> Iterator[tuple[int, str]]:
    """(line number, line) of a Markdown file, fenced code blocks left out."""
    in_fence = False
    for i, line in enumerate(path.read_text(encoding="utf-8").splitlines(), start=1):
        if _FENCE.match(line):
            in_fence = not in_fence
        elif not in_fence:
            yield i, line


def anchors(path: Path) -> frozenset[str]:
    seen: dict[str, int] = {}
    out: set[str] = set()
    for _, line in prose_lines(path):
        m = _HEADING.match(line)
        if m is None:
            continue
        base = slug(m.group(2))
        n = seen.get(base, 0)
        seen[base] = n + 1
        out.add(base if n == 0 else f"{base}-{n}")
    return frozenset(out)


def links(path: Path) -> list[tuple[int, str]]:
    out = []
    for i, line in prose_lines(path):
        for m in _LINK.finditer(line):
            target = m.group(1)
            if not re.match(r"^[a-z][a-z0-9+.-]*:", target):   # not http:, https:, mailto:, ...
                out.append((i, target))
    return out


def test_slug_follows_githubs_rule() -> None:
    assert slug("Real buildings: doorway statistics (the model shipped until 2026-12-24)") == \
        "real-buildings-doorway-statistics-the-model-shipped-until-2026-12-24"
    assert slug("The selection for the model re-shipped on 2026-12-24 (`setups2-gen2`)") == \
        "the-selection-for-the-model-re-shipped-on-2026-12-24-setups2-gen2"
    assert slug("Calibration of p_explored and ECE") == "calibration-of-p_explored-and-ece"
    assert slug("Metric side input (`stats: map-v1`)") == "metric-side-input-stats-map-v1"


@pytest.mark.parametrize("doc", DOCS, ids=lambda p: p.relative_to(ROOT).as_posix())
def test_relative_links_resolve(doc: Path) -> None:
    bad = []
    known: dict[Path, frozenset[str]] = {}   # each linked file's anchors, read once
    for line, target in links(doc):
        file_part, _, anchor = target.partition("#")
        dest = doc if not file_part else (doc.parent / file_part).resolve()
        if not dest.exists():
            bad.append(f"{doc.name}:{line}: {target}: no such file")
            continue
        if not anchor or dest.suffix != ".md":
            continue
        if dest not in known:
            known[dest] = anchors(dest)
        if anchor not in known[dest]:
            bad.append(f"{doc.name}:{line}: {target}: no heading with that anchor in {dest.name}")
    assert not bad, "\n".join(bad)


def test_anchors_and_links_are_read(tmp_path: Path) -> None:
    doc = tmp_path / "a.md"
    doc.write_text("# Top\n\n## Known limitations\n\n```\n# not a heading\n[x](nofile.md)\n```\n\n## Top\n\n"
                   "see [b](b.md#part) and [c](#known-limitations) and [web](https://example.org)\n",
                   encoding="utf-8")
    assert anchors(doc) == {"top", "known-limitations", "top-1"}
    assert links(doc) == [(12, "b.md#part"), (12, "#known-limitations")]
