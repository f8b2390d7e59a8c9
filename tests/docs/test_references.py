"""The repository speaks for itself: no file cites a document outside it, and every
`docs/physics.md §N` it cites exists."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
TEXT = (".py", ".md", ".toml", ".c", ".h", ".txt", ".cfg")
OUTSIDE = re.compile(r"/work/|physics.reference|\.\./shared|shared/(seed|physics|fmi-notes|"
                     r"coupling)", re.IGNORECASE)
CITATION = re.compile(r"docs/physics\.md §(\d+(?:\.\d+)?)((?:\s*(?:-|,|and)\s*\d+)*)")


def _files() -> list[Path]:
    skip = {".git", "build", "results", "report", "__pycache__", ".ruff_cache",
            ".pytest_cache"}
    return [p for p in ROOT.rglob("*") if p.is_file() and p.suffix in TEXT
            and not (set(p.relative_to(ROOT).parts) & skip)
            and not p.name.endswith(".egg-info")]


def test_nothing_cites_a_file_outside_the_repository() -> None:
    me = Path(__file__).resolve()
    hits = [f"{p.relative_to(ROOT)}:{i}: {line.strip()}"
            for p in _files() if p.resolve() != me
            for i, line in enumerate(p.read_text(encoding="utf-8", errors="replace")
                                     .splitlines(), 1)
            if OUTSIDE.search(line)]
    assert not hits, "\n".join(hits)


def test_every_cited_physics_section_exists() -> None:
    physics = (ROOT / "docs" / "physics.md").read_text(encoding="utf-8")
    headings = set(re.findall(r"^#+ §(\d+(?:\.\d+)?) ", physics, flags=re.M))
    missing = []
    for p in _files():
        for m in CITATION.finditer(p.read_text(encoding="utf-8", errors="replace")):
            numbers = [m.group(1), *re.findall(r"\d+", m.group(2))]
            missing += [f"{p.relative_to(ROOT)}: §{n}" for n in numbers if n not in headings]
    assert not missing, missing
