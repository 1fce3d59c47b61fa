"""Compare the four files of two pipeline runs bit for bit (run.nc, measures.nc, nme.nc, events.nc).

Usage: ``python benchmarks/compare_outputs.py DIR_BEFORE DIR_AFTER``. For every variable of
every file (and of every group: NME.nc and EVENTS.nc of schema 2.0 hold one group per
measure and model path; a 1.x file on one side is read through the 1.x reader
:func:`grandata.naming.to_tree`, so the comparison is of the same tree, and the renames of
that reader are the layout change, listed as ``layout:`` lines), the values must be identical bitwise (NaN where NaN; integers, floats and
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

#: attribute changes that come with the schema-2.0 layout itself (a 1.x file on one side):
#: (variable, attribute) -> why, reported as ``layout:`` lines
LAYOUT = {
    ("Te", "long_name"): "names the group (dlm/v_x), not the 1.x variable nme_v_x",
    ("scan_Te_index", "long_name"): "names the group's dim Te, not the 1.x dim Te_v_x",
}


def _same(a, b) -> bool:
    a, b = np.asarray(a), np.asarray(b)
    if a.shape != b.shape or a.dtype != b.dtype:
        return False
    if a.dtype.kind in "OUS":
        return bool(np.all(a == b))
    return a.tobytes() == b.tobytes()


def _tree(path: Path):
    """A file as its schema-2.0 tree, values and attributes as stored (no decoding)."""
    import xarray as xr

    from grandata import naming

    kw = {"decode_cf": False, "mask_and_scale": False, "decode_times": False}
    with netCDF4.Dataset(path) as nc:
        flat = not nc.groups
    if flat:
        with xr.open_dataset(path, **kw) as ds:
            return naming.to_tree(ds.load()), True
    with xr.open_datatree(path, **kw) as t:
        return t.load(), False


def _compare_variable(where: str, v: str, vx, vy, relayout: bool, faults: list[str],
                      layout: set[str]) -> None:
    """One variable of a group: dims, stored values bitwise, attributes."""
    if vx.dims != vy.dims:
        faults.append(f"{where}: dims {vx.dims} != {vy.dims}")
    elif not _same(vx.values, vy.values):
        faults.append(f"{where}: values differ")
    for k in sorted(set(vx.attrs) | set(vy.attrs)):
        if k in vx.attrs and k in vy.attrs and _same(vx.attrs[k], vy.attrs[k]):
            continue
        if relayout and (v, k) in LAYOUT:
            layout.add(f"layout: {where.split(':')[0]}: {v}:{k} {LAYOUT[v, k]}")
        elif (v, k) not in KNOWN:
            faults.append(f"{where}: attribute {k!r} differs")


def compare_trees(name: str, before: Path, after: Path) -> tuple[list[str], list[str]]:
    """The comparison of one file when either side has groups (schema 2.0)."""
    faults, notes, layout = [], [], set()
    (x, x_flat), (y, y_flat) = _tree(before), _tree(after)
    if x_flat != y_flat:
        notes.append(f"layout: {name}: {'before' if x_flat else 'after'} is schema 1.x, read "
                     f"through grandata.naming.to_tree ({len(list(y.subtree)) - 1} groups)")
    gx = {n.path: n for n in x.subtree}
    gy = {n.path: n for n in y.subtree}
    if set(gx) - set(gy):
        faults.append(f"{name}: groups lost: {sorted(set(gx) - set(gy))}")
    if set(gy) - set(gx):
        notes.append(f"{name}: new groups: {sorted(set(gy) - set(gx))}")
    n = 0
    for g in sorted(set(gx) & set(gy)):
        dx, dy = gx[g].to_dataset(inherit=False), gy[g].to_dataset(inherit=False)
        lost, new = sorted(set(dx.variables) - set(dy.variables)), sorted(set(dy.variables) - set(dx.variables))
        if lost:
            faults.append(f"{name}:{g}: variables lost: {lost}")
        if new:
            notes.append(f"{name}:{g}: new variables: {new}")
        for v in sorted(set(dx.variables) & set(dy.variables)):
            _compare_variable(f"{name}:{g}/{v}", v, dx.variables[v], dy.variables[v],
                              x_flat != y_flat, faults, layout)
            n += 1
        ax, ay = dx.attrs, dy.attrs
        for k in sorted(set(ax) | set(ay)):
            if (k not in ax or k not in ay or not _same(ax[k], ay[k])) \
                    and k not in BOOKKEEPING and ("", k) not in KNOWN:
                faults.append(f"{name}:{g}: attribute {k!r} differs")
    notes.append(f"{name}: {len(gx)} groups, {n} common variables compared bitwise")
    return faults, notes + sorted(layout)


def compare(before: Path, after: Path) -> tuple[list[str], list[str]]:
    faults, notes, known = [], [], set()
    for name in FILES:
        with netCDF4.Dataset(before / name) as x, netCDF4.Dataset(after / name) as y:
            grouped = bool(x.groups or y.groups)
        if grouped:
            f, nt = compare_trees(name, before / name, after / name)
            faults += f
            notes += nt
            continue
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
