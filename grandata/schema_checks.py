"""The checks of :func:`grandata.schema.validate`: metadata, then values, raising
:class:`SchemaError` (the file, the variable, the fault). What they check is listed in
:mod:`grandata.schema`'s docstring."""
from __future__ import annotations

import os
from typing import TYPE_CHECKING, Any
from collections.abc import Mapping

import numpy as np

from grandata.limits import frames_per_block

if TYPE_CHECKING:
    import xarray as xr

__all__ = ["SchemaError", "check_metadata", "check_raw_values", "check_measures_values"]


class SchemaError(ValueError):
    """A dataset does not follow its grandata schema.

    Attributes
    ----------
    file : str or None
        The file the dataset came from, if any.
    variable : str or None
        The variable (or ``"attribute <name>"``) at fault.
    fault : str
        What is wrong.
    """

    def __init__(self, fault: str, *, file: str | os.PathLike | None = None,
                 variable: str | None = None) -> None:
        self.file, self.variable, self.fault = None if file is None else str(file), variable, fault
        where = []
        if self.file:
            where.append(self.file)
        if variable:
            where.append(variable if variable.startswith(("attribute", "group "))
                         else f"variable '{variable}'")
        super().__init__(": ".join(where + [fault]))


# ---------------------------------------------------------------------------- metadata
def check_metadata(ds: xr.Dataset, schema: Mapping[str, Any], file: str | None) -> None:
    """Global attributes, then variables (dims, dtypes, CF attributes) as the schema says."""
    _check_global_attrs(ds, schema, file)
    _check_variables(ds, schema, file)


def _check_global_attrs(ds: xr.Dataset, schema: Mapping[str, Any], file: str | None) -> None:
    """The schema's global attributes: present when required, numbers finite, fixed values."""
    for name, spec in schema["global_attributes"].items():
        if name not in ds.attrs and not spec.get("required", True):
            continue
        if name not in ds.attrs:
            raise SchemaError(f"missing required global attribute '{name}'", file=file,
                              variable=f"attribute {name}")
        val = ds.attrs[name]
        typ = spec.get("type")
        if typ in ("number", "int"):
            try:
                num = float(np.asarray(val).item())
            except (TypeError, ValueError):
                raise SchemaError(f"global attribute '{name}' must be a number, got {val!r}",
                                  file=file, variable=f"attribute {name}") from None
            if not np.isfinite(num):
                raise SchemaError(f"global attribute '{name}' is not finite ({val!r})",
                                  file=file, variable=f"attribute {name}")
        if "value" in spec and val != spec["value"]:
            raise SchemaError(f"global attribute '{name}' must be {spec['value']!r}, got "
                              f"{val!r}", file=file, variable=f"attribute {name}")


def _check_variables(ds: xr.Dataset, schema: Mapping[str, Any], file: str | None) -> None:
    """The schema's variables (dims, dtype) and CF ``units`` / ``long_name`` on every one."""
    for name, spec in schema["variables"].items():
        if name not in ds.variables:
            if spec.get("required", True):
                raise SchemaError("missing required variable", file=file, variable=name)
            continue
        var = ds.variables[name]
        if tuple(var.dims) != tuple(spec["dims"]):
            raise SchemaError(f"dims are {tuple(var.dims)}, expected {tuple(spec['dims'])}",
                              file=file, variable=name)
        if var.dtype != np.dtype(spec["dtype"]):
            raise SchemaError(f"dtype is {var.dtype}, expected {spec['dtype']}", file=file,
                              variable=name)
        for attr in ("units", "long_name"):
            if attr not in var.attrs:
                raise SchemaError(f"missing attribute '{attr}'", file=file, variable=name)
    # any other variable of a measures file (model/event outputs) still needs CF attrs
    for name, var in ds.variables.items():
        if name in schema["variables"] or name in ds.dims:
            continue
        for attr in ("units", "long_name"):
            if attr not in var.attrs:
                raise SchemaError(f"missing attribute '{attr}'", file=file, variable=name)


# ---------------------------------------------------------------------------- values
def _values(da: xr.DataArray) -> np.ndarray:
    return np.asarray(da.values)


def _check_time(ds: xr.Dataset, file: str | None) -> None:
    t = _values(ds["time"])
    if not np.all(np.isfinite(t)):
        k = int(np.flatnonzero(~np.isfinite(t))[0])
        raise SchemaError(f"time is not finite at index {k}", file=file, variable="time")
    dt = np.diff(t)
    if np.any(dt <= 0):
        k = int(np.flatnonzero(dt <= 0)[0])
        what = "duplicated" if dt[k] == 0 else "decreasing"
        raise SchemaError(f"time is {what} at index {k + 1} ({t[k]} then {t[k + 1]}); it must "
                          f"be strictly increasing", file=file, variable="time")


def check_raw_values(ds: xr.Dataset, schema: Mapping[str, Any], file: str | None,
                      full: bool | range) -> None:
    """The values of a raw run: time, particles, walls, then the frames (all of them, a
    ``range`` of them, or the first and last blocks: ``full``)."""
    _check_time(ds, file)
    n = ds.sizes["particle"]
    if not np.array_equal(_values(ds["particle"]), np.arange(n)):
        raise SchemaError(f"particle must be 0..{n - 1}", file=file, variable="particle")
    for name in ("radius", "mass"):
        v = _values(ds[name])
        if not np.all(np.isfinite(v) & (v > 0)):
            k = int(np.flatnonzero(~(np.isfinite(v) & (v > 0)))[0])
            raise SchemaError(f"must be finite and > 0, got {v[k]} at particle {k}", file=file,
                              variable=name)
    role = _values(ds["role"])
    bad = ~np.isin(role, (0, 1, 2))
    if bad.any():
        k = int(np.flatnonzero(bad)[0])
        raise SchemaError(f"must be 0, 1 or 2, got {role[k]} at particle {k}", file=file,
                          variable="role")
    for name in ("wall_x", "wall_y", "wall_vx", "wall_vy", "spring_x"):
        if name not in ds.variables:
            continue  # optional: runs without a top wall or a spring (see notes())
        v = _values(ds[name])
        if not np.all(np.isfinite(v)):
            k = int(np.flatnonzero(~np.isfinite(v))[0])
            raise SchemaError(f"not finite at time index {k}", file=file, variable=name)
    nt = ds.sizes["time"]
    per_frame = sum(v.dtype.itemsize * v.size for v in ds.variables.values() if "time" in v.dims)
    step = frames_per_block(per_frame / max(nt, 1), _time_chunk(ds))
    if isinstance(full, range):  # only these frames (what an export reads)
        blocks = [(s, min(s + step, full.stop)) for s in range(full.start, full.stop, step)]
    elif full:
        blocks = [(s, min(s + step, nt)) for s in range(0, nt, step)]
    else:
        blocks = [(0, min(step, nt))]
        if nt > step:
            blocks.append((max(nt - step, step), nt))
    for a, b in blocks:
        _check_raw_block(ds.isel(time=slice(a, b)), a, n, file)


def _time_chunk(ds: xr.Dataset) -> int:
    """Frames per chunk: the dask chunks of ``x``, else its on-disk chunks, else all frames.

    Per variable: a file whose variables are chunked differently along time (re-saved by
    another tool) is valid, and ``Dataset.chunks`` would refuse it.
    """
    chunks = ds["x"].chunks if "x" in ds.variables else None
    if chunks:
        return max(int(chunks[0][0]), 1)
    disk = ds["x"].encoding.get("chunksizes") if "x" in ds.variables else None
    if disk:
        return max(int(disk[0]), 1)
    return max(ds.sizes["time"], 1)


def _check_raw_block(blk: xr.Dataset, offset: int, n: int, file: str | None) -> None:
    """The per-frame checks of the frames of ``blk`` (``offset``: its first frame's index)."""
    names = ["x", "y", "n_contacts", "contact_i", "contact_j", "fn"]
    names += [v for v in ("vx", "vy", "omega", "ft") if v in blk.variables]
    vals = {k: _values(blk[k]) for k in names}
    for name in ("x", "y", "vx", "vy", "omega"):
        if name in vals and not np.all(np.isfinite(vals[name])):
            k, p = np.argwhere(~np.isfinite(vals[name]))[0]
            raise SchemaError(f"not finite at time index {offset + k}, particle {p}", file=file,
                              variable=name)
    nc = vals["n_contacts"].astype(np.int64)
    ncap = vals["contact_i"].shape[1]
    bad = (nc < 0) | (nc > ncap)
    if bad.any():
        k = int(np.flatnonzero(bad)[0])
        raise SchemaError(f"{nc[k]} at time index {offset + k} is outside 0..{ncap}", file=file,
                          variable="n_contacts")
    real = np.arange(ncap)[None, :] < nc[:, None]
    ci, cj = vals["contact_i"].astype(np.int64), vals["contact_j"].astype(np.int64)

    def fail(var: str, mask: np.ndarray, fault: str) -> None:
        k, s = np.argwhere(mask)[0]
        raise SchemaError(f"{fault} at time index {offset + k}, contact slot {s} "
                          f"(n_contacts = {nc[k]})", file=file, variable=var)

    _check_contact_ids(ci, cj, real, n, offset, file, fail)
    _check_forces(vals, real, fail)


def _check_contact_ids(ci: np.ndarray, cj: np.ndarray, real: np.ndarray, n: int, offset: int,
                       file: str | None, fail: Any) -> None:
    """Contact ids in range, -1 beyond ``n_contacts``, ``i < j``, sorted by ``(i, j)``."""
    for name, arr in (("contact_i", ci), ("contact_j", cj)):
        m = real & ((arr < 0) | (arr >= n))
        if m.any():
            k, s = np.argwhere(m)[0]
            fail(name, m, f"particle id {arr[k, s]} out of range 0..{n - 1}")
        m = ~real & (arr != -1)
        if m.any():
            fail(name, m, "fill value -1 expected beyond n_contacts, found a contact id")
    m = real & (ci == cj)
    if m.any():
        fail("contact_j", m, "contact of a particle with itself (i == j)")
    m = real & (ci > cj)
    if m.any():
        fail("contact_i", m, "contact ids must satisfy i < j")
    key = ci * (n + 1) + cj
    m = real[:, 1:] & (np.diff(key, axis=1) <= 0)
    if m.any():
        k, s = np.argwhere(m)[0]
        fault = "duplicated contact" if key[k, s + 1] == key[k, s] else \
            "contacts not sorted by (i, j)"
        raise SchemaError(f"{fault} at time index {offset + k}, contact slot {s + 1}",
                          file=file, variable="contact_i")


def _check_forces(vals: Mapping[str, np.ndarray], real: np.ndarray, fail: Any) -> None:
    """Forces finite and >= 0 on the real contacts, NaN beyond ``n_contacts``."""
    for name in ("fn", "ft"):
        if name not in vals:
            continue
        f = vals[name]
        m = real & ~np.isfinite(f)
        if m.any():
            fail(name, m, "NaN or infinite force on a real contact")
        m = real & (f < 0)
        if m.any():
            k, s = np.argwhere(m)[0]
            fail(name, m, f"negative force {f[k, s]} on a real contact")
        m = ~real & ~np.isnan(f)
        if m.any():
            fail(name, m, "fill value NaN expected beyond n_contacts, found a force")


def check_measures_values(ds: xr.Dataset, schema: Mapping[str, Any], file: str | None) -> None:
    """The values of a measures file: listed measures present, time, no infinity, the
    schema's constraints."""
    listed = [n for n in str(ds.attrs.get("grandata_measures", "")).split(",") if n]
    for name in listed:
        if name not in ds.variables:
            raise SchemaError("listed in the global attribute 'grandata_measures' but missing",
                              file=file, variable=name)
    _check_time(ds, file)
    for name, var in ds.variables.items():  # NaN may mark an unknown value; inf never does
        if var.dtype.kind == "f" and var.size:
            inf = np.isinf(_values(var))
            if inf.any():
                k = np.unravel_index(int(np.flatnonzero(inf)[0]), inf.shape)
                raise SchemaError(f"infinite at index {tuple(int(i) for i in k)} (NaN marks an "
                                  f"unknown value; infinity is never one)", file=file,
                                  variable=str(name))
    for name, spec in schema["variables"].items():
        if name not in ds.variables or name == "time":
            continue
        v = _values(ds[name])
        cons = spec.get("constraints", {})
        if cons.get("finite") and not np.all(np.isfinite(v)):
            k = int(np.flatnonzero(~np.isfinite(v))[0])
            raise SchemaError(f"not finite at time index {k}", file=file, variable=name)
        if cons.get("nan_only_last") and v.size:
            bad = ~np.isfinite(v[:-1])
            if bad.any():
                k = int(np.flatnonzero(bad)[0])
                raise SchemaError(f"not finite at time index {k} (only the last frame of a "
                                  f"pair measure may be NaN)", file=file, variable=name)


# ---------------------------------------------------------------------------- trees (2.0)
def check_tree(tree: Any, schema: Mapping[str, Any], root_schema: Mapping[str, Any],
               file: str | None) -> None:
    """An NME or events tree (schema 2.0): its root as a measures file plus the schema's
    root variables and attributes, then every group ``<path>/<measure>``: its place, its
    ``measure`` / ``path`` attributes, its variables (``nme`` always; the analysis' when the
    group was analysed), each with ``units`` and ``long_name``. Faults name the group and
    the variable (``uc/w2b0/nme``)."""
    root = tree.to_dataset(inherit=False)
    merged = {**root_schema, "variables": {**root_schema["variables"], **schema["variables"]},
              "global_attributes": {**root_schema["global_attributes"],
                                    **schema["global_attributes"]}}
    check_metadata(root, merged, file)
    check_measures_values(root, merged, file)
    (spec,) = schema["groups"].values()
    for pnode in tree.children.values():
        if pnode.has_data:
            raise SchemaError("holds variables: below the root only groups <path>/<measure> "
                              "hold data", file=file, variable=f"group {pnode.name}")
        if not pnode.children:
            raise SchemaError("an empty path group (no <path>/<measure> below it)", file=file,
                              variable=f"group {pnode.name}")
        for mnode in pnode.children.values():
            _check_group(mnode, f"{pnode.name}/{mnode.name}", spec, root.sizes.get("time", 0), file)


def _check_group(node: Any, where: str, spec: Mapping[str, Any], n: int, file: str | None) -> None:
    """One group of :func:`check_tree`."""
    if node.children:
        raise SchemaError("has groups below it: a model output's group is a leaf", file=file,
                          variable=f"group {where}")
    g = node.to_dataset(inherit=False)
    path, measure = where.split("/")
    for attr, want in (("measure", measure), ("path", path)):
        if str(g.attrs.get(attr)) != want:
            raise SchemaError(f"attribute '{attr}' is {g.attrs.get(attr)!r}, expected {want!r} "
                              f"(the group's place {where})", file=file, variable=f"group {where}")
    analysed = spec.get("analysed_when") in g.variables
    for name, vs in spec["variables"].items():
        if name not in g.variables:
            if vs.get("required") and (name == "nme" or analysed):
                raise SchemaError("missing required variable" + ("" if name == "nme" else
                                  " of an analysed group"), file=file, variable=f"{where}/{name}")
            continue
        var = g.variables[name]
        if tuple(var.dims) != tuple(vs["dims"]):
            raise SchemaError(f"dims are {tuple(var.dims)}, expected {tuple(vs['dims'])}",
                              file=file, variable=f"{where}/{name}")
        if var.dtype != np.dtype(vs["dtype"]):
            raise SchemaError(f"dtype is {var.dtype}, expected {vs['dtype']}", file=file,
                              variable=f"{where}/{name}")
    for name, var in g.variables.items():
        for attr in ("units", "long_name"):
            if attr not in var.attrs:
                raise SchemaError(f"missing attribute '{attr}'", file=file,
                                  variable=f"{where}/{name}")
        if var.dtype.kind == "f" and var.size and np.isinf(np.asarray(var.values)).any():
            raise SchemaError("infinite (NaN marks an unknown value; infinity is never one)",
                              file=file, variable=f"{where}/{name}")
        if "time" in var.dims and var.sizes["time"] != n:
            raise SchemaError(f"{var.sizes['time']} samples along time, the root has {n}",
                              file=file, variable=f"{where}/{name}")
