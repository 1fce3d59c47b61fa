"""The documents the docs tests read: the README and the hand-written pages of docs/."""
from __future__ import annotations

from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def doc_pages() -> list[Path]:
    """README.md and docs/**/*.md but the design notes (a copy of the project's notes,
    whose package layout is a suggestion, not a list of files)."""
    pages = [p for p in sorted((REPO / "docs").rglob("*.md")) if p.name != "design.md"]
    return [REPO / "README.md", *pages]
