"""Opening grandata netCDF files lazily, and writing datasets atomically.

* :func:`open_run` opens a raw run (or any grandata file) with dask chunks along ``time``
  that match the file's own chunks, and validates it cheaply: metadata plus a sample of
  frames, read through the netCDF backend directly so that no dask computation runs.
  A missing ``RUN.nc`` whose ``RUN.nc.parts/`` folder exists is opened as the partial run it
  is (every frame of every completed chunk), with ``attrs["grandata_partial"] = 1``.
* :func:`load_dataset` reads a whole measures, NME or events file into memory (the one way
  the later stages open their inputs); :func:`open_nme` and :func:`open_events` give the
  NME and events files as trees (schema 2.0: one group per model output; 1.x read too).
* :func:`write_dataset` writes any Dataset through :func:`grandata.io.atomic.atomic_output`
  (a lock on the output, a unique temporary name, fsync and rename), computing dask
  variables chunk by chunk: the file appears under its name only when complete, and an
  existing file is never overwritten unless asked.
"""
from __future__ import annotations

import os
from pathlib import Path
from typing import Any
from collections.abc import Mapping

import numpy as np
import xarray as xr

from grandata.io.atomic import atomic_output, same_file
from grandata.io.verify import validate_written
from grandata.schema import ENGINE, UNMASKED, fills_to_encoding, open_file, resolve_path
from grandata.schema import validate as _validate

__all__ = ["open_run", "open_nme", "open_events", "load_dataset", "write_dataset",
           "default_encoding"]

def open_run(path: str | os.PathLike, chunks: int | Mapping[str, int] | None = None, *,
             validate: bool | str = "sample", stage: str | None = None) -> xr.Dataset:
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
    stage
        ``"raw"``: refuse a file of another stage, saying what it is
        (:func:`grandata.io.inputs.check_stage`); what the measures and export read.

    Returns
    -------
    xarray.Dataset
        Dask-backed. ``ds.encoding["source"]`` names the file.
    """
    target, partial = resolve_path(path)
    if isinstance(chunks, int):
        xchunks: Any = {"time": chunks}
    elif chunks is None:
        xchunks = {}  # the engine's preferred (on-disk) chunks
    else:
        xchunks = dict(chunks)
    ds = open_file(target, xchunks, partial=partial)
    ds.encoding.setdefault("source", str(target))
    if stage is not None:
        from grandata.io.inputs import check_stage

        check_stage(ds, stage, target)
    if validate == "full":
        _validate(ds, full=True)
    elif validate:
        _validate_sample(target, ds, partial)
    return ds


def load_dataset(path: str | os.PathLike, stage: str | None = None) -> xr.Dataset:
    """Read a whole (small) grandata file into memory and close it: measures, NME, events.

    The one way the later stages open their inputs; raw runs, which do not fit in memory,
    are opened lazily with :func:`open_run`. ``ds.encoding["source"]`` names the file, so
    :func:`write_dataset` refuses to write over it. A folder, an empty, truncated or
    non-netCDF file raises :class:`~grandata.schema.SchemaError` saying so.

    ``stage`` (``"measures"``, ``"nme"``, ``"events"``): also validate the file in full and
    check that it is the input of that stage (:func:`grandata.io.inputs.read_input`); the
    NME and events stages get the schema-2.0 tree (a 1.x file through
    :func:`grandata.naming.to_tree`). Without a stage, a file with groups is a DataTree.
    """
    from grandata.io.inputs import read_file, read_input

    return read_input(path, stage) if stage is not None else read_file(path)


def open_nme(path: str | os.PathLike) -> xr.DataTree:
    """An NME file (``grandata models``) as its tree, in memory and validated in full:
    the measures at the root, one group ``<path>/<measure>`` per model output
    (``tree["uc/w2b0"]["nme"]``). A file of schema 1.x is read through
    :func:`grandata.naming.to_tree`; an events file is one too (it holds the NME)."""
    return load_dataset(path, stage="nme")


def open_events(path: str | os.PathLike) -> xr.DataTree:
    """An events file (``grandata events``) as its tree, in memory and validated in full
    (1.x read through :func:`grandata.naming.to_tree`);
    :meth:`grandata.events.EventAnalysis.from_datatree` makes the analysis of it."""
    return load_dataset(path, stage="events")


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
    with xr.open_dataset(target, engine=ENGINE, decode_times=False,
                         mask_and_scale=UNMASKED) as eager:
        eager = fills_to_encoding(eager)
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


#: a global attribute longer than this (characters or elements) is not carried into an output
MAX_ATTR_SIZE = 256 * 1024


def _drop_huge_attrs(ds: xr.Dataset) -> xr.Dataset:
    """``ds`` without global attributes over :data:`MAX_ATTR_SIZE` (with a warning naming them).

    An input's attributes are carried from stage to stage; a huge one (a whole log pasted
    into a run, a crafted file) would be copied into every output and held in memory by
    every stage. grandata's own attributes are a few kB.
    """
    big = {k: v for k, v in ds.attrs.items()
           if (len(v) if isinstance(v, (str, bytes)) else np.size(v)) > MAX_ATTR_SIZE}
    if not big:
        return ds
    import warnings

    warnings.warn("left out global attribute(s) of the input larger than "
                  f"{MAX_ATTR_SIZE // 1024} k: " + ", ".join(
                      f"{k!r} ({len(v) if isinstance(v, (str, bytes)) else np.size(v)})"
                      for k, v in big.items()), UserWarning, stacklevel=3)
    out = ds.copy(deep=False)
    out.attrs = {k: v for k, v in ds.attrs.items() if k not in big}
    return out


def write_dataset(ds: xr.Dataset | xr.DataTree, path: str | os.PathLike, *, overwrite: bool = False,
                  encoding: Mapping[str, Mapping[str, Any]] | None = None,
                  time_chunk: int | None = None, progress: bool = False) -> Path:
    """Write ``ds`` to ``path`` atomically (:func:`grandata.io.atomic.atomic_output`).

    The output's lock is held while writing (a second writer of ``path`` is refused), the
    data goes to a unique temporary name that is fsync'ed and renamed, and a full disk or a
    folder that cannot be written becomes a plain :class:`~grandata.io.atomic.OutputError`.
    Dask-backed variables are computed chunk by chunk while writing, so a lazy measures
    graph never sits whole in memory. ``progress=True`` shows a dask progress bar. Global
    attributes over :data:`MAX_ATTR_SIZE` are left out, with a warning. A
    :class:`xarray.DataTree` (NME and events files of schema 2.0) is written the same way,
    one netCDF group per node, each node encoded as :func:`default_encoding` says, and
    validated against its schema before it is put in place.
    """
    path = Path(path)
    src = ds.encoding.get("source")
    if src and same_file(src, path):  # after resolving links, or a hard link
        raise FileExistsError(f"{path}: is the input of this dataset; grandata never "
                              f"overwrites an input")
    if isinstance(ds, xr.DataTree):
        return _write_tree(ds, path, overwrite=overwrite, encoding=encoding)
    ds = _drop_huge_attrs(ds)
    enc = default_encoding(ds, time_chunk)
    if encoding:
        for k, v in encoding.items():
            enc.setdefault(k, {}).update(v)
    # compute=True: dask writes chunk by chunk as results come (a delayed write followed by
    # .compute() lets the scheduler read inputs far ahead, and memory grow with the run)
    with atomic_output(path, overwrite=overwrite) as tmp:
        if progress:
            from dask.diagnostics import ProgressBar

            with ProgressBar():
                ds.to_netcdf(tmp, engine=ENGINE, encoding=enc)
        else:
            ds.to_netcdf(tmp, engine=ENGINE, encoding=enc)
        # the verbs' outputs (measures, NME, events, sweep files) are validated before they
        # are put in place (issue 21); raw runs are validated by their writer, RunWriter
        if str(ds.attrs.get("grandata_schema", "")).startswith("grandata-measures"):
            validate_written(tmp, path)
    return path


def _write_tree(tree: xr.DataTree, path: Path, *, overwrite: bool,
                encoding: Mapping[str, Mapping[str, Any]] | None) -> Path:
    """:func:`write_dataset` of a tree: ``encoding`` is keyed by group (``"/"``, ``"/uc/w2b0"``)."""
    rootds = _drop_huge_attrs(tree.to_dataset(inherit=False))
    tree = tree.copy()
    tree.attrs = rootds.attrs
    enc: dict[str, dict] = {}
    for node in tree.subtree:
        where = "/" if node is tree else "/" + node.relative_to(tree)
        own = node.to_dataset(inherit=False)
        e = default_encoding(own)
        for k, v in (encoding or {}).get(where, {}).items():
            e.setdefault(k, {}).update(v)
        if e:
            enc[where] = e
    with atomic_output(path, overwrite=overwrite) as tmp:
        tree.to_netcdf(tmp, engine=ENGINE, encoding=enc)
        validate_written(tmp, path)
    return path
