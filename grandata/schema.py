"""The netCDF schemas of grandata (``data_schema/*.json``) and the validation of datasets.

Every dataset grandata writes names its schema in the global attribute ``grandata_schema``
(``"grandata-raw 1.2"``, ``"grandata-measures 1.2"``; files of versions 1.0 and 1.1 are read too, see :func:`notes`). :func:`validate` checks a dataset or a
file against it and raises :class:`SchemaError` whose message names the file, the variable
and the fault. It never repairs anything: bad input never produces a number silently.

Checks, for the raw schema: required variables and global attributes present; dims and
dtypes as declared; ``units`` and ``long_name`` present; ``time`` finite, strictly increasing;
``particle`` equal to ``0..N-1``; ``radius``/``mass`` positive; ``role`` in {0, 1, 2};
positions and wall variables finite; per frame, ``0 <= n_contacts <= len(contact)``, the
first ``n_contacts`` slots hold real contacts (ids in range, ``i != j``, ``i < j``, sorted by
``(i, j)``, ``fn``/``ft`` finite and ``>= 0``) and the other slots hold the fill values
(``-1`` and NaN). With ``full=False`` the per-frame checks run on a sample of frames (the
first and last chunk) instead of all of them.

The schema also says what a grandata file *is* on disk, so this module holds the one opener
of grandata files (:func:`open_file`: a finished file, or the ``RUN.nc.parts/`` folder of an
unfinished run, :func:`parts_dir`); :mod:`grandata.io` builds on it and never the other way.
"""
from __future__ import annotations

import functools
import json
import os
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from grandata.limits import implausible_size
from grandata.schema_checks import (
    SchemaError,
    check_measures_values,
    check_metadata,
    check_raw_values,
    check_tree,
)

if TYPE_CHECKING:  # xarray is imported where it is used: RunWriter needs only the JSON
    import xarray as xr

__all__ = ["SchemaError", "load_schema", "validate", "SCHEMA_DIR", "schema_kind",
           "max_contacts", "notes", "TOP_WALL_VARS", "SPRING_VARS",
           "parts_dir", "resolve_path", "open_file", "fills_to_encoding", "ENGINE", "UNMASKED",
           "check_netcdf", "damaged", "TREE_KINDS", "is_tree_file", "open_tree"]

#: raw variables that exist only when the run has a top wall (role 2) / a spring
TOP_WALL_VARS = ("wall_x", "wall_y", "wall_vx", "wall_vy")
SPRING_VARS = ("spring_x",)


def max_contacts(n_particles: int) -> int:
    """Default size of the ``contact`` dimension for ``n_particles`` disks: 3 per particle
    (a planar contact graph has fewer than 3 n edges); every raw-run writer pads to this."""
    return 3 * int(n_particles)

SCHEMA_DIR = Path(__file__).resolve().parent / "data_schema"
_KINDS = {"grandata-raw": "raw", "grandata-measures": "measures", "grandata-nme": "nme",
          "grandata-events": "events"}
#: the schemas of files with netCDF groups (schema 2.0: one group per model output)
TREE_KINDS = ("nme", "events")


@functools.cache
def load_schema(kind: str) -> dict[str, Any]:
    """Load ``data_schema/<kind>.json`` (``"raw"``, ``"measures"``, ``"nme"``, ``"events"``)."""
    path = SCHEMA_DIR / f"{kind}.json"
    if not path.exists():
        raise ValueError(f"unknown schema kind {kind!r}; known: "
                         f"{sorted(p.stem for p in SCHEMA_DIR.glob('*.json'))}")
    with open(path) as fh:
        return json.load(fh)


def schema_kind(ds: xr.Dataset, file: str | None = None) -> str:
    """Schema kind (``"raw"``, ``"measures"``, ``"nme"``, ``"events"``) named by the
    ``grandata_schema`` attribute (of the root group of a tree)."""
    tag = ds.attrs.get("grandata_schema")
    if tag is None:
        raise SchemaError("missing global attribute 'grandata_schema' (not a grandata file?)",
                          file=file, variable="attribute grandata_schema")
    name, _, version = str(tag).partition(" ")
    if name not in _KINDS:
        raise SchemaError(f"unknown schema {tag!r}; known: {sorted(_KINDS)}", file=file,
                          variable="attribute grandata_schema")
    kind = _KINDS[name]
    want = load_schema(kind)["version"]
    if version.split(".")[0] != want.split(".")[0]:
        raise SchemaError(f"schema version {version!r} is not compatible with {want!r}",
                          file=file, variable="attribute grandata_schema")
    return kind


# ---------------------------------------------------------------------------- opening
#: the netCDF engine every grandata file is read and written with
ENGINE = "netcdf4"
#: integer contact ids keep their fill value -1 (no CF masking into NaN floats)
UNMASKED = {"contact_i": False, "contact_j": False, "time": False}  # as stored (time: tau_c)


def parts_dir(path: str | os.PathLike) -> Path:
    """Folder holding the part files of an unfinished run written to ``path``.

    An unfinished run is ``RUN.nc.parts/static.nc`` (per-particle variables, attributes)
    plus one ``part-NNNNNN.nc`` per completed chunk of frames (see :mod:`grandata.io.writer`).
    """
    p = Path(path)
    return p.with_name(p.name + ".parts")


def resolve_path(path: str | os.PathLike) -> tuple[Path, bool]:
    """The file to open for ``path`` and whether it is the parts folder of an unfinished run."""
    p = Path(path)
    if p.is_dir() and p.name.endswith(".parts"):
        return p, True
    if p.is_dir():
        raise SchemaError("is a folder, not a netCDF file (give a grandata file, or the "
                          "RUN.nc of an unfinished run)", file=str(p))
    if p.exists() and not p.is_file():  # a FIFO or /dev/zero would hang (issue 21, item 10)
        raise SchemaError("not a regular file (a FIFO, a device, ...); give a file", file=str(p))
    if p.exists():
        return p, False
    if parts_dir(p).exists():
        return parts_dir(p), True
    raise FileNotFoundError(f"{p}: no such file (and no unfinished run {parts_dir(p)})")


def check_netcdf(path: Path) -> None:
    """Raise SchemaError if ``path`` is not a readable netCDF/HDF5 file."""
    import netCDF4

    try:
        with netCDF4.Dataset(path) as nc:  # the header only: what it declares is bounded
            why = implausible_size({k: (v.dtype, v.dimensions, v.shape)
                                    for k, v in nc.variables.items()},
                                   {k: len(d) for k, d in nc.dimensions.items()},
                                   path.stat().st_size)
            # every attribute read once: a damaged one fails here, naming the file, not in
            # whichever reader meets it first (netCDF4 raises AttributeError for some)
            nc.__dict__  # noqa: B018
            for v in nc.variables.values():
                v.__dict__  # noqa: B018
    except (OSError, RuntimeError, AttributeError) as exc:
        size = path.stat().st_size if path.exists() else 0
        what = "empty" if size == 0 else f"{size} bytes: damaged (truncated or corrupted), or another format?"
        raise SchemaError(f"not a readable netCDF file ({what}): "
                          f"{' '.join(str(exc).split())}", file=str(path)) from None
    if why:
        raise SchemaError(why, file=str(path))


def fills_to_encoding(ds: xr.Dataset) -> xr.Dataset:
    """Move the unmasked ids' ``_FillValue`` from attrs to encoding (no data is read)."""
    for name in UNMASKED:
        if name in ds.variables and "_FillValue" in ds[name].attrs:
            ds[name].encoding["_FillValue"] = ds[name].attrs.pop("_FillValue")
    return ds


def _open_one(path: Path, chunks: Any) -> xr.Dataset:
    import xarray as xr
    check_netcdf(path)
    try:
        ds = xr.open_dataset(path, engine=ENGINE, chunks=chunks, mask_and_scale=UNMASKED,
                             decode_times=False)
    except Exception as exc:  # xarray raises many types on broken files
        raise SchemaError(f"cannot be opened by xarray: {exc}", file=str(path)) from None
    return fills_to_encoding(ds)


def _open_parts(folder: Path, chunks: Any) -> xr.Dataset:
    import xarray as xr

    static = folder / "static.nc"
    if not static.exists():
        raise SchemaError("unfinished run without its static.nc (not a grandata parts "
                          "folder?)", file=str(folder))
    parts = sorted(folder.glob("part-*.nc"))
    st = _open_one(static, None).load()
    attrs = {k: v for k, v in st.attrs.items() if not k.startswith("_writer_")}
    if not parts:
        raise SchemaError("unfinished run with no completed chunk yet (0 frames)",
                          file=str(folder))
    pieces = [_open_one(p, chunks) for p in parts]
    ds = xr.concat(pieces, dim="time", data_vars="minimal", coords="minimal",
                   compat="override", join="exact", combine_attrs="override")
    ds = xr.merge([ds, st], compat="override", combine_attrs="override")
    ds.attrs = attrs
    ds.attrs["grandata_partial"] = 1
    ds.encoding["source"] = str(folder)
    return ds


def open_file(target: Path, chunks: Any = None, *, partial: bool = False) -> xr.Dataset:
    """Open one grandata file (or, ``partial=True``, the parts folder of an unfinished run)
    as xarray does, with grandata's conventions (no time decoding, contact ids unmasked).

    This is the one opener of grandata files; :func:`grandata.io.open_run` adds chunking
    and validation on top of it.
    """
    return _open_parts(target, chunks) if partial else _open_one(target, chunks)


def _open_for_validation(path: Path) -> xr.Dataset:
    # a finished file without dask (lazily indexed: each block read when checked, whatever
    # the file's chunking); the parts of an unfinished run with dask (one chunk per part)
    target, partial = resolve_path(path)
    ds = open_file(target, {} if partial else None, partial=partial)
    ds.encoding.setdefault("source", str(target))
    return ds


def validate(ds_or_path: xr.Dataset | xr.DataTree | str | os.PathLike, *,
             full: bool | range = True, kind: str | None = None) -> Any:
    """Check a dataset (or a file, or the parts folder of an unfinished run) against its schema.

    Parameters
    ----------
    ds_or_path
        An :class:`xarray.Dataset` or a path to a netCDF file written by grandata (a missing
        ``RUN.nc`` whose ``RUN.nc.parts/`` exists is opened as the partial run it is).
    full
        Check every frame (default). ``False``: metadata and the first and last chunk (what
        :func:`grandata.open_run` does); a ``range`` of frames: those (what export reads).
    kind
        Force the schema kind instead of reading ``grandata_schema``.

    Returns the dataset checked (opened lazily if a path was given); raises SchemaError
    naming the file, the variable and the fault. What the file declares is bounded first
    (:func:`check_netcdf`) and frames are read in blocks that fit the memory budget
    (:func:`grandata.limits.frames_per_block`).
    """
    import xarray as xr

    file: str | None = None
    if isinstance(ds_or_path, (str, os.PathLike)):
        file = str(ds_or_path)
        ds = (open_tree(Path(ds_or_path)) if is_tree_file(Path(ds_or_path))
              else _open_for_validation(Path(ds_or_path)))
    elif isinstance(ds_or_path, (xr.Dataset, xr.DataTree)):
        ds = ds_or_path
        file = ds.encoding.get("source")
    else:
        raise TypeError(f"validate() takes an xarray.Dataset, a DataTree or a path, not "
                        f"{type(ds_or_path).__name__}")
    kind = kind or schema_kind(ds, file)
    schema = load_schema(kind)
    if kind in TREE_KINDS or isinstance(ds, xr.DataTree):
        if not isinstance(ds, xr.DataTree) or kind not in TREE_KINDS:
            raise SchemaError(f"schema {ds.attrs.get('grandata_schema')!r} is a file "
                              f"{'with' if kind in TREE_KINDS else 'without'} groups", file=file)
        try:
            check_tree(ds, schema, load_schema(schema["root"]), file)
        except (RuntimeError, OSError) as exc:
            raise damaged(exc, file) from None
        return ds
    check_metadata(ds, schema, file)
    try:
        if kind == "raw":
            check_raw_values(ds, schema, file, full)
        else:
            check_measures_values(ds, schema, file)
    except (RuntimeError, OSError) as exc:
        raise damaged(exc, file) from None
    return ds


def is_tree_file(path: Path) -> bool:
    """True for a netCDF file with groups, or whose ``grandata_schema`` is one of
    :data:`TREE_KINDS` (read from its header only)."""
    import netCDF4

    try:
        with netCDF4.Dataset(path) as nc:
            tag = str(getattr(nc, "grandata_schema", "")).partition(" ")[0]
            return bool(nc.groups) or _KINDS.get(tag) in TREE_KINDS
    except OSError:
        return False


def open_tree(path: Path) -> Any:
    """Read a whole file with groups (schema 2.0) into memory, time as stored (tau_c)."""
    import xarray as xr

    with xr.open_datatree(path, engine=ENGINE, decode_times=False,
                          mask_and_scale=UNMASKED) as src:
        tree = src.load()
    tree.encoding["source"] = str(path)
    return tree


def damaged(exc: BaseException, file: str | os.PathLike | None) -> BaseException:
    """The SchemaError of a file whose data netCDF/HDF5 cannot read (``exc`` if it is
    another fault): the file is damaged (truncated or corrupted) after its header."""
    text = " ".join(str(exc).split())
    return exc if "NetCDF" not in text and "HDF" not in text else SchemaError(
        f"its data cannot be read ({text}): the file is damaged (truncated or corrupted); "
        f"write it again", file=file)


def notes(ds: xr.Dataset) -> list[str]:
    """What a valid file leaves out or spells the old way, one sentence each.

    * a file of schema version 1.0 (grandata before the CF units) stores the paper's units
      in ``units`` itself (``"d"``, ``"m d tau_c-2"``), which UDUNITS tools misread (``d``
      is a day, ``m`` a metre); grandata reads such files as before
      (:func:`grandata.units.unit_of`), and :func:`grandata.units.upgrade` rewrites their
      attributes the 1.1 way;
    * a raw run without a top wall, a bottom wall or a spring is valid: what it lacks is
      said, with the measures it therefore cannot give.
    """
    out: list[str] = []
    tag = str(ds.attrs.get("grandata_schema", ""))
    name, _, version = tag.partition(" ")
    if version.startswith("1.0"):
        out.append(f"written with schema {tag} (before CF units): its 'units' attributes use "
                   f"the paper's d, m, tau_c, which UDUNITS tools misread (d = day, m = metre); "
                   f"grandata reads it as before; grandata.units.upgrade(ds) gives the "
                   f"CF-1.11 attributes of schema 1.1")
    if name == "grandata-raw":
        role = np.asarray(ds["role"].values) if "role" in ds.variables else np.array([])
        if not any(v in ds.variables for v in TOP_WALL_VARS) or not np.any(role == 2):
            out.append("no top wall (no role-2 particle, no wall_* variables): v_x and wall_x "
                       "cannot be computed; the force-network measures can")
        if not any(v in ds.variables for v in SPRING_VARS):
            out.append("no spring (no spring_x): the spring force is unknown")
        if role.size and not np.any(role == 1):
            out.append("no bottom-wall particle (role 1)")
    return out
