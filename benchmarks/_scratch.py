"""Where the benchmarks keep their large runs: outside the repository.

``$GRANDATA_SCRATCH`` if set, else ``grandata-scratch`` in the system's temporary folder
(``tempfile.gettempdir()``). Results (tables, JSON, figures) go to ``benchmarks/results/``;
the runs stay here and may be deleted once their numbers are written.
"""
from __future__ import annotations

import os
import tempfile
from pathlib import Path

__all__ = ["scratch", "shown"]


def scratch(*parts: str) -> Path:
    """A folder (or file) under the benchmarks' scratch root."""
    root = os.environ.get("GRANDATA_SCRATCH") or os.path.join(tempfile.gettempdir(), "grandata-scratch")
    return Path(root).joinpath(*parts)


def shown(path: str | os.PathLike) -> str:
    """``path`` as a results file shows it: under the scratch root as ``$GRANDATA_SCRATCH/...``,
    inside the repository relative to it, else its name (no path of this machine)."""
    p = Path(path).resolve()
    root = scratch().resolve()
    repo = Path(__file__).resolve().parents[1]
    for base, label in ((root, "$GRANDATA_SCRATCH"), (repo, None)):
        try:
            rel = p.relative_to(base)
        except ValueError:
            continue
        return f"{label}/{rel}" if label else str(rel)
    return p.name
