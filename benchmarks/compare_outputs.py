"""Compare the four files of two pipeline runs bit for bit (run.nc, measures.nc, nme.nc, events.nc).

Usage: ``python benchmarks/compare_outputs.py DIR_BEFORE DIR_AFTER``. For every variable of
every file, the values must be identical bitwise (NaN where NaN; integers, floats and
strings compared through their bytes) and so must their dims. Values are compared as stored (no
unpacking by ``scale_factor``). Attributes are compared too; the only ones allowed to differ
are those that record the code's own bookkeeping (:data:`BOOKKEEPING`): the fingerprints of
the stages' parameters, the parameters as the code represents them, the history lines and
the dates; and the changes of a schema version listed in :data:`KNOWN` (each with the
change that made it), reported as ``known:`` lines. Variables present in only one run
are listed (new artifacts must be named in the report). Exit 0 when everything else
matches, 1 otherwise.
"""
from __future__ import annotations

import sys
from pathlib import Path

import netCDF4
import numpy as np

FILES = ("run.nc", "measures.nc", "nme.nc", "events.nc")
#: global attributes that record the code's own structure, not results
BOOKKEEPING = ("grandata_fingerprint", "grandata_params_measures", "grandata_params_models",
               "grandata_params_events", "history", "date_created", "date_modified")

#: attribute changes of a schema version, (variable or "" for global, attribute) -> why; a
#: comparison across that version reports them as known, not as differences
KNOWN = {
    **{("time", k): "schema 1.2: time as CF packed seconds since the run's t = 0 (issue 26, item 4)"
       for k in ("calendar", "comment", "scale_factor", "standard_name", "units",
                 "units_metadata")},
    ("", "grandata_schema"): "the schema version (1.1 -> 1.2, issue 26)",
    ("", "title"): "a CF title, new in schema 1.2 (issue 26)",
}


def _same(a, b) -> bool:
    a, b = np.asarray(a), np.asarray(b)
    if a.shape != b.shape or a.dtype != b.dtype:
        return False
    if a.dtype.kind in "OUS":
        return bool(np.all(a == b))
    return a.tobytes() == b.tobytes()


def compare(before: Path, after: Path) -> tuple[list[str], list[str]]:
    faults, notes, known = [], [], set()
    for name in FILES:
        with netCDF4.Dataset(before / name) as x, netCDF4.Dataset(after / name) as y:
            for v in (x, y):
                v.set_auto_maskandscale(False)
            only_x = sorted(set(x.variables) - set(y.variables))
            only_y = sorted(set(y.variables) - set(x.variables))
            if only_x:
                faults.append(f"{name}: variables lost: {only_x}")
            if only_y:
                notes.append(f"{name}: new variables: {only_y}")
            n = 0
            for v in sorted(set(x.variables) & set(y.variables)):
                vx, vy = x.variables[v], y.variables[v]
                if vx.dimensions != vy.dimensions:
                    faults.append(f"{name}:{v}: dims {vx.dimensions} != {vy.dimensions}")
                elif not _same(vx[...], vy[...]):
                    faults.append(f"{name}:{v}: values differ")
                ax, ay = vx.__dict__, vy.__dict__
                for k in sorted(set(ax) | set(ay)):
                    if k not in ax or k not in ay or not _same(ax[k], ay[k]):
                        if (v, k) in KNOWN:
                            known.add(f"{v}:{k}: {KNOWN[v, k]}")
                        else:
                            faults.append(f"{name}:{v}: attribute {k!r} differs")
                n += 1
            gx, gy = x.__dict__, y.__dict__
            differ = [k for k in sorted(set(gx) | set(gy))
                      if k not in gx or k not in gy or not _same(gx[k], gy[k])]
            allowed = [k for k in differ if k in BOOKKEEPING]
            known |= {f"global {k}: {KNOWN['', k]}" for k in differ if ("", k) in KNOWN}
            faults += [f"{name}: global attribute {k!r} differs" for k in differ
                       if k not in BOOKKEEPING and ("", k) not in KNOWN]
            notes.append(f"{name}: {n} common variables compared bitwise"
                         + (f"; bookkeeping attributes differing: {allowed}" if allowed else ""))
    notes += [f"known: {k}" for k in sorted(known)]
    return faults, notes


def main(argv: list[str]) -> int:
    if len(argv) != 2:
        print(__doc__)
        return 2
    faults, notes = compare(Path(argv[0]), Path(argv[1]))
    for line in notes:
        print(line)
    for line in faults:
        print("DIFFERS:", line)
    print("identical" if not faults else f"{len(faults)} difference(s)")
    return 1 if faults else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
