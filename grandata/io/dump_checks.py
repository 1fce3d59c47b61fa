"""What :func:`grandata.io.lammps_dump.ingest_lammps` checks in each snapshot before writing it.

``ingest`` is as strict as ``validate`` (issue 21, item 5): a value the raw schema refuses
(:func:`grandata.schema.validate`) is refused while reading the dumps, in one line naming
the dump file, the step, the variable and the atom ids, and nothing is written. The final
file is validated again by the writer (:meth:`grandata.io.RunWriter.close`) before it is put
in place; these checks only say the fault in the dump's own terms (atom ids, steps) instead
of the output's (particle indices, time indices).

The sizes a dump declares are bounded too (item 6): a snapshot's atom or entry count is at
most :data:`MAX_ROWS` and atom ids are integers of at most 2**53 (a float64 holds them
exactly), looked up by sorting, never through a table as large as the largest id.
"""
from __future__ import annotations

import gzip
import io
import os
from pathlib import Path
from typing import IO
from typing import Any
from collections.abc import Mapping

import numpy as np

__all__ = ["DumpError", "open_dump", "regular_dump", "MAX_ROWS", "MAX_ID", "count", "contact_ids", "index_of", "contact_map", "check_static", "check_positions", "atom_index",
           "check_contacts"]

#: the largest atom or entry count of one snapshot that is read (2e8 rows: 1.6 GB per column)
MAX_ROWS = 200_000_000
#: the largest atom id (LAMMPS' tagint is 64-bit; a float64 holds integers exactly to 2**53)
MAX_ID = 2**53


class DumpError(ValueError):
    """A dump file is malformed or inconsistent; the message names file, step and fault."""


def _err() -> type[ValueError]:
    return DumpError


def count(line: str, path: str | os.PathLike, step: Any, what: str) -> int:
    """The row count of a snapshot header (``ITEM: NUMBER OF ATOMS``), bounded."""
    text = line.strip()
    try:
        n = int(text)
    except ValueError:
        raise _err()(f"{path}: step {step}: {what} is {text[:40]!r}, not a whole number "
                     f"(truncated or not a LAMMPS text dump?)") from None
    if n < 0 or n > MAX_ROWS:
        raise _err()(f"{path}: step {step}: {what} {n} is outside 0..{MAX_ROWS:.0e} (a damaged "
                     f"or crafted header; grandata does not allocate for it)")
    return n


def _bad(path: Any, step: Any, var: str, ids: np.ndarray, mask: np.ndarray, fault: str,
         values: np.ndarray) -> None:
    k = int(np.flatnonzero(mask)[0])
    raise _err()(f"{path}: step {step}: variable '{var}': {fault}, got {values[k]} for atom id "
                 f"{int(ids[k])} ({int(mask.sum())} atom(s))")


def _not_ids(v: np.ndarray) -> np.ndarray:
    """Mask of the values that are not whole numbers in 0..2**53 (atom ids)."""
    return ~np.isfinite(v) | (v != np.round(v)) | (v < 0) | (v > MAX_ID)


def atom_index(ids_col: np.ndarray, path: Any, step: Any) -> np.ndarray:
    """The atom ids of a snapshot as int64, checked: integers in 0..2**53, no repeat."""
    ids = np.asarray(ids_col, dtype=np.float64)
    bad = _not_ids(ids)
    if bad.any():
        k = int(np.flatnonzero(bad)[0])
        raise _err()(f"{path}: step {step}: variable 'id': atom id {ids[k]!r} is not an "
                     f"integer in 0..2**53")
    out = ids.astype(np.int64)
    rep = out[1:] == out[:-1]  # the snapshot is sorted by id
    if rep.any():
        raise _err()(f"{path}: step {step}: variable 'id': atom id {int(out[1:][rep][0])} "
                     f"appears twice in one snapshot")
    return out


# duplicates: kept: atom ids and contact ids are checked by the one rule (_not_ids); the
# two callers differ in their messages (the variable named) and in the repeat check.
def contact_ids(ci: np.ndarray, cj: np.ndarray, path: Any, step: Any) -> tuple[np.ndarray, np.ndarray]:
    """The atom ids of a contacts snapshot as int64, checked: integers in 0..2**53."""
    out = []
    for var, col in (("i", ci), ("j", cj)):
        v = np.asarray(col, dtype=np.float64)
        bad = _not_ids(v)
        if bad.any():
            k = int(np.flatnonzero(bad)[0])
            raise _err()(f"{path}: step {step}: contact atom id ({var}) {v[k]!r} is not an "
                         f"integer in 0..2**53")
        out.append(v.astype(np.int64))
    return out[0], out[1]


def index_of(ids0: np.ndarray, raw: np.ndarray, path: Any, step: Any, atoms: Any) -> np.ndarray:
    """Particle index (rank in the sorted ``ids0``) of each atom id of ``raw``."""
    pos = np.searchsorted(ids0, raw)
    ok = pos < ids0.size
    ok[ok] = ids0[pos[ok]] == raw[ok]
    if not ok.all():
        k = int(np.flatnonzero(~ok)[0])
        raise _err()(f"{path}: step {step}: contact with atom id {int(raw[k])}, which is not "
                     f"in {atoms}")
    return pos


def check_static(path: Any, step: Any, ids: np.ndarray, radius: np.ndarray,
                 mass: np.ndarray) -> None:
    """Radii and masses finite and > 0 (what the raw schema requires)."""
    for var, v in (("radius", radius), ("mass", mass)):
        bad = ~(np.isfinite(v) & (v > 0))
        if bad.any():
            _bad(path, step, var, ids, bad, "must be finite and > 0", v)


def check_positions(path: Any, step: Any, ids: np.ndarray,
                    columns: Mapping[str, np.ndarray]) -> None:
    """Positions, velocities and the angular velocity of a snapshot finite."""
    for var in ("x", "y", "vx", "vy", "omegaz", "xu", "ix"):
        v = columns.get(var)
        if v is None:
            continue
        bad = ~np.isfinite(v)
        if bad.any():
            _bad(path, step, var, ids, bad, "not finite", v)


def check_contacts(path: Any, step: Any, ci_raw: np.ndarray, cj_raw: np.ndarray,
                   forces: Mapping[str, np.ndarray]) -> None:
    """No contact of an atom with itself, no contact twice, forces finite.

    ``ci_raw``, ``cj_raw`` are LAMMPS atom ids; a pair is the same contact whichever atom
    comes first (LAMMPS lists each pair once).
    """
    same = ci_raw == cj_raw
    if same.any():
        k = int(np.flatnonzero(same)[0])
        raise _err()(f"{path}: step {step}: contact of atom id {int(ci_raw[k])} with itself "
                     f"(i == j, {int(same.sum())} such row(s))")
    for var, f in forces.items():
        bad = ~np.isfinite(f)
        if bad.any():
            k = int(np.flatnonzero(bad)[0])
            raise _err()(f"{path}: step {step}: variable '{var}': not finite ({f[k]}) on the "
                         f"contact of atom ids {int(ci_raw[k])} and {int(cj_raw[k])}")
    if ci_raw.size > 1:
        lo, hi = np.minimum(ci_raw, cj_raw), np.maximum(ci_raw, cj_raw)
        order = np.lexsort((hi, lo))
        lo, hi = lo[order], hi[order]
        rep = (lo[1:] == lo[:-1]) & (hi[1:] == hi[:-1])
        if rep.any():
            k = int(np.flatnonzero(rep)[0])
            raise _err()(f"{path}: step {step}: duplicated contact of atom ids {int(lo[k])} "
                         f"and {int(hi[k])} (listed {int(((lo == lo[k]) & (hi == hi[k])).sum())}"
                         f" times)")


def contact_map(names: list[str], contact_columns: Mapping[str, str] | None,
                 path: Any) -> dict[str, str]:
    """Which dump-local column holds ``i``, ``j``, ``fn`` (and ``ft``)."""
    if contact_columns:
        cmap = dict(contact_columns)
        for key in cmap:
            if key not in ("i", "j", "fn", "ft"):
                raise _err()(f"contact_columns: unknown key {key!r} (use i, j, fn, ft)")
        for key in ("i", "j", "fn"):
            if key not in cmap:
                raise _err()(f"contact_columns: {key!r} is required")
        for key, col in cmap.items():
            if col not in names:
                raise _err()(f"{path}: contact column {col!r} (for {key}) not in the dump's "
                                f"columns {names}")
        return cmap
    if len(names) < 3:
        raise _err()(f"{path}: a contacts dump needs at least 3 columns (i, j, fn), got "
                        f"{names}")
    keys = ["i", "j", "fn", "ft"][: min(4, len(names))]
    return dict(zip(keys, names))


def open_dump(path: str | os.PathLike) -> IO[str]:
    """A dump file opened as text (``.gz`` read through gzip), after :func:`regular_dump`."""
    p = regular_dump(path)
    if p.suffix == ".gz":
        return io.TextIOWrapper(gzip.open(p, "rb"))
    return open(p)


def regular_dump(path: str | os.PathLike) -> Path:
    """``path`` as a Path if it is a regular file; a missing one, a folder, a FIFO or a
    device is refused in one line."""
    p = Path(path)
    if not p.exists():
        raise FileNotFoundError(f"{p}: no such dump file")
    if not p.is_file():  # a FIFO or /dev/zero would hang or never end (issue 21, item 10)
        raise DumpError(f"{p}: not a regular file (a folder, a FIFO, a device, ...); give a "
                        f"dump file")
    return p
