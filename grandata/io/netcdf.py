"""Opening grandata netCDF files lazily, and writing datasets atomically.

* :func:`open_run` opens a raw run (or any grandata file) with dask chunks along ``time``
  that match the file's own chunks, and validates it cheaply: metadata plus a sample of
  frames, read through the netCDF backend directly so that no dask computation runs.
  A missing ``RUN.nc`` whose ``RUN.nc.parts/`` folder exists is opened as the partial run it
  is (every frame of every completed chunk), with ``attrs["grandata_partial"] = 1``.
* :func:`write_dataset` writes any Dataset to ``PATH.tmp``, computing dask variables chunk by
  chunk, then renames it: the file appears under its name only when complete, and an
  existing file is never overwritten unless asked.
"""
from __future__ import annotations

import os
from pathlib import Path
from typing import Any, Mapping

import netCDF4
import numpy as np
import xarray as xr

from grandata.schema import SchemaError, validate as _validate
from grandata.io.writer import parts_dir, _fsync_dir, _fsync_file

__all__ = ["open_run", "write_dataset", "default_encoding"]

_ENGINE = "netcdf4"


def _check_netcdf(path: Path) -> None:
    """Raise SchemaError if ``path`` is not a readable netCDF/HDF5 file."""
    try:
        with netCDF4.Dataset(path):
            pass
    except (OSError, RuntimeError) as exc:
        size = path.stat().st_size if path.exists() else 0
        raise SchemaError(f"not a readable netCDF file ({size} bytes; truncated or another "
                          f"format?): {exc}", file=str(path)) from None


#: integer contact ids keep their fill value -1 (no CF masking into NaN floats)
_UNMASKED = {"contact_i": False, "contact_j": False}


def _open_one(path: Path, chunks: Any) -> xr.Dataset:
    _check_netcdf(path)
    try:
        ds = xr.open_dataset(path, engine=_ENGINE, chunks=chunks, mask_and_scale=_UNMASKED,
                             decode_times=False)
    except Exception as exc:  # xarray raises many types on broken files
        raise SchemaError(f"cannot be opened by xarray: {exc}", file=str(path)) from None
    return _fills_to_encoding(ds)


def _fills_to_encoding(ds: xr.Dataset) -> xr.Dataset:
    """Move the unmasked ids' ``_FillValue`` from attrs to encoding (no data is read)."""
    for name in _UNMASKED:
        if name in ds.variables and "_FillValue" in ds[name].attrs:
            ds[name].encoding["_FillValue"] = ds[name].attrs.pop("_FillValue")
    return ds


def _open_parts(folder: Path, chunks: Any) -> xr.Dataset:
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


def _resolve(path: str | os.PathLike) -> tuple[Path, bool]:
    p = Path(path)
    if p.is_dir() and p.name.endswith(".parts"):
        return p, True
    if p.exists():
        return p, False
    if parts_dir(p).exists():
        return parts_dir(p), True
    raise FileNotFoundError(f"{p}: no such file (and no unfinished run {parts_dir(p)})")


def open_run(path: str | os.PathLike, chunks: int | Mapping[str, int] | None = None, *,
             validate: bool | str = "sample") -> xr.Dataset:
    """Open a grandata netCDF file lazily.

    Parameters
    ----------
    path
        ``RUN.nc``, or a run still being written / killed (its ``RUN.nc.parts`` folder).
    chunks
        ``None`` (default): the file's own chunks along ``time``, whole along the other dims.
        An int: that many frames per chunk. A mapping is passed to xarray as is.
    validate
        ``"sample"`` (default): metadata and a sample of frames; ``"full"``: every frame;
        ``False``: nothing. Sample validation reads frames through the netCDF backend, not
        through dask, so the returned dataset has not been computed.

    Returns
    -------
    xarray.Dataset
        Dask-backed. ``ds.encoding["source"]`` names the file.
    """
    target, partial = _resolve(path)
    if isinstance(chunks, int):
        xchunks: Any = {"time": chunks}
    elif chunks is None:
        xchunks = {}  # the engine's preferred (on-disk) chunks
    else:
        xchunks = dict(chunks)
    ds = _open_parts(target, xchunks) if partial else _open_one(target, xchunks)
    ds.encoding.setdefault("source", str(target))
    if validate == "full":
        _validate(ds, full=True)
    elif validate:
        _validate_sample(target, ds, partial)
    return ds


def _validate_sample(target: Path, lazy: xr.Dataset, partial: bool) -> None:
    """Cheap validation: metadata, the 1-D variables, the first and the last chunk.

    A finished file is re-opened without dask: the backend reads only the indexed frames, so
    the lazy dataset handed to the user has never been computed. A partial run (parts folder)
    is sampled through its dask graph on the synchronous scheduler.
    """
    if partial:
        import dask

        with dask.config.set(scheduler="synchronous"):
            _validate(lazy, full=False)
        return
    with xr.open_dataset(target, engine=_ENGINE, decode_times=False,
                         mask_and_scale=_UNMASKED) as eager:
        eager = _fills_to_encoding(eager)
        eager.encoding["source"] = str(target)
        _validate(eager, full=False)


def default_encoding(ds: xr.Dataset, time_chunk: int | None = None) -> dict[str, dict]:
    """Encoding for :func:`write_dataset`: zlib level 4 + shuffle, chunked along ``time``."""
    enc: dict[str, dict] = {}
    for name, var in ds.variables.items():
        e: dict[str, Any] = {}
        if var.dtype.kind in "fiub" and var.ndim > 0:
            e.update(zlib=True, complevel=4, shuffle=True)
            if "time" in var.dims and time_chunk:
                e["chunksizes"] = tuple(min(time_chunk, ds.sizes[d]) if d == "time"
                                        else ds.sizes[d] for d in var.dims)
        if name in ds.dims or name in ds.coords:
            e["_FillValue"] = None  # CF: coordinates carry no fill value
        elif var.dtype.kind == "f":
            e["_FillValue"] = np.nan
        elif var.dtype.kind in "iu" and name not in ds.dims:
            e["_FillValue"] = var.encoding.get("_FillValue", None)
            if e["_FillValue"] is None:
                e.pop("_FillValue")
        enc[name] = e
    return enc


def write_dataset(ds: xr.Dataset, path: str | os.PathLike, *, overwrite: bool = False,
                  encoding: Mapping[str, Mapping[str, Any]] | None = None,
                  time_chunk: int | None = None, progress: bool = False) -> Path:
    """Write ``ds`` to ``path`` atomically (``path.tmp``, fsync, rename).

    Dask-backed variables are computed chunk by chunk while writing, so a lazy measures
    graph never sits whole in memory. ``progress=True`` shows a dask progress bar.
    """
    path = Path(path)
    src = ds.encoding.get("source")
    if src and Path(src).resolve() == path.resolve():
        raise FileExistsError(f"{path}: is the input of this dataset; grandata never "
                              f"overwrites an input")
    if path.exists() and not overwrite:
        raise FileExistsError(f"{path}: exists; pass overwrite=True (--overwrite) to replace it")
    enc = default_encoding(ds, time_chunk)
    if encoding:
        for k, v in encoding.items():
            enc.setdefault(k, {}).update(v)
    tmp = path.with_name(path.name + ".tmp")
    if tmp.exists():
        tmp.unlink()
    # compute=True: dask writes chunk by chunk as results come (a delayed write followed by
    # .compute() lets the scheduler read inputs far ahead, and memory grow with the run)
    try:
        if progress:
            from dask.diagnostics import ProgressBar

            with ProgressBar():
                ds.to_netcdf(tmp, engine=_ENGINE, encoding=enc)
        else:
            ds.to_netcdf(tmp, engine=_ENGINE, encoding=enc)
    except BaseException:
        if tmp.exists():
            tmp.unlink()
        raise
    _fsync_file(tmp)
    os.replace(tmp, path)
    _fsync_dir(path.parent)
    return path
