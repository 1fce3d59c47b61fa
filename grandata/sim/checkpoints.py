"""The LAMMPS checkpoints of an unfinished run (``RUN.nc.lammps/``) and the check that a
resumed run is the same simulation (see :mod:`grandata.sim.driver`)."""
from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

__all__ = ["checkpoint_dir", "checkpoint_name", "checkpoint_frames", "prune_checkpoints",
           "same_simulation"]


def checkpoint_dir(out: str | os.PathLike) -> Path:
    """Folder beside ``RUN.nc`` holding the LAMMPS checkpoints of an unfinished run."""
    p = Path(out)
    return p.with_name(p.name + ".lammps")


def checkpoint_name(frame: int) -> str:
    """File name of the checkpoint at ``frame``."""
    return f"checkpoint-{frame:09d}.restart"


def checkpoint_frames(ck: Path) -> list[int]:
    """Frames of the checkpoints in ``ck``, sorted."""
    out = []
    for p in ck.glob("checkpoint-*.restart"):
        try:
            out.append(int(p.stem.split("-")[1]))
        except ValueError:
            continue
    return sorted(out)


def prune_checkpoints(ck: Path, frames_done: int) -> None:
    """Delete checkpoints older than the newest one at or before ``frames_done``."""
    cks = checkpoint_frames(ck)
    safe = [c for c in cks if c <= frames_done]
    if not safe:
        return
    for c in cks:
        if c < safe[-1]:
            (ck / checkpoint_name(c)).unlink(missing_ok=True)


def same_simulation(a: dict[str, Any], b: dict[str, Any]) -> list[str]:
    """Keys (table.key) whose values differ between two scene dicts, ignoring frames."""
    diff = []
    for table in ("geometry", "material", "loading", "protocol", "store"):
        ta, tb = a.get(table, {}), b.get(table, {})
        for key in sorted(set(ta) | set(tb)):
            if table == "protocol" and key == "frames":
                continue
            if json.dumps(ta.get(key), default=str) != json.dumps(tb.get(key), default=str):
                diff.append(f"[{table}] {key}: {ta.get(key)!r} != {tb.get(key)!r}")
    return diff
