"""The measures stage on files: RUN.nc -> MEASURES.nc, memory bounded whatever the run's length.

:func:`measure_file` is what ``grandata measures`` and :func:`grandata.pipeline.run` both
call: it caps the HDF5 chunk cache of the inputs (:func:`grandata.scheduler.bound_chunk_cache`,
in this process and in every worker), opens the run lazily (:func:`grandata.io.open_run`,
metadata and a sample of frames validated), picks the computation's time chunks
(:func:`auto_chunk_frames`), computes the measures window by window
(:func:`grandata.measures.evaluate`, on the scheduler asked for: dask's threaded one by
default, or processes, a ``dask.distributed`` cluster, ...; :mod:`grandata.scheduler`) and
writes them atomically (:func:`grandata.io.write_dataset`).
"""
from __future__ import annotations

import os
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

import xarray as xr

from grandata.scheduler import DEFAULT_CHUNK_CACHE_MB, WorkerSettings, bound_chunk_cache, use_scheduler

__all__ = ["measure_file", "bound_chunk_cache", "auto_chunk_frames", "DEFAULT_CHUNK_CACHE_MB"]


def auto_chunk_frames(ds: xr.Dataset, names: Iterable[str] | None) -> int | None:
    """Frames per computation chunk: whole file chunks, merged up to ~8 MiB in flight.

    Files are written in small time chunks (100 frames by default); merging small ones
    keeps the number of tasks down, and keeping them small bounds the memory of a window
    of chunks (each chunk's contacts are decoded, filled, overlapped and converted per
    measure: a few times their size on disk while in flight). None when the dataset is
    not chunked.
    """
    from grandata.measures.core import default_chunk_frames

    file_chunk = None
    for v in ("n_contacts", "wall_vx", "contact_i"):
        if v in ds.variables and ds[v].chunks is not None:
            file_chunk = int(ds[v].chunks[0][0])
            break
    if not file_chunk:
        return None
    target = default_chunk_frames(ds, names, target_bytes=8 * 2**20)
    return max(file_chunk, (target // file_chunk) * file_chunk)


def measure_file(src: str | os.PathLike, dst: str | os.PathLike,
                 names: Iterable[str] | None = None, *, chunks: int | None = None,
                 scheduler: Any = None, workers: int | None = None,
                 chunk_cache_mb: float = DEFAULT_CHUNK_CACHE_MB, window_chunks: int | None = None,
                 overwrite: bool = False, progress: bool = False,
                 tag: Callable[[xr.Dataset], xr.Dataset] | None = None) -> xr.Dataset:
    """Compute the measures of the run ``src`` and write them to ``dst``.

    Parameters
    ----------
    src, dst
        The raw run (or an unfinished run's ``RUN.nc``) and the measures file to write.
        A file of another stage is refused saying what it is; a fault in a frame (bad
        contacts, NaN positions) raises :class:`~grandata.schema.SchemaError` naming the
        file and the frame. ``dst`` is locked while the measures are computed.
    names
        Measures (default: :data:`grandata.measures.DEFAULT_MEASURES`).
    chunks
        Frames per computation chunk (default :func:`auto_chunk_frames`).
    scheduler
        Where the measures are computed (:func:`grandata.scheduler.use_scheduler`):
        ``"threads"`` (default), ``"synchronous"``, ``"processes"``, ``"local"``, an
        address ``"tcp://HOST:PORT"`` or a :class:`dask.distributed.Client`. The file must
        be readable at the same path by every worker.
    workers
        Threads or processes (default: one per core; a cluster has its own).
    chunk_cache_mb
        HDF5 chunk cache per variable read (:func:`grandata.scheduler.bound_chunk_cache`),
        applied here and in every worker.
    window_chunks
        Time chunks in flight at once (:func:`grandata.measures.evaluate`; default 3 per
        worker, at least 4).
    overwrite
        Replace ``dst`` if it exists.
    progress
        Progress bar.
    tag
        Applied to the measures dataset just before writing (the pipeline records its
        fingerprint there).

    Returns
    -------
    xarray.Dataset
        The measures, in memory.
    """
    from grandata.io import open_run, write_dataset
    from grandata.measures.windowed import evaluate

    src, dst = Path(src), Path(dst)
    if chunks is not None and chunks < 1:
        raise ValueError(f"chunks: must be >= 1 frames, got {chunks}")
    from grandata.io.atomic import same_file

    if same_file(dst, src):  # the same file after resolving links, or a hard link
        raise ValueError(f"{dst}: the output must not be the input file")
    if dst.exists() and not overwrite:
        raise FileExistsError(f"{dst}: exists (use --force to replace it)")
    settings = WorkerSettings(chunk_cache_mb=chunk_cache_mb)
    settings.apply()  # before the file is opened here
    ds = open_run(src, stage="raw")  # a raw run; metadata and a sample of frames checked
    if chunks is None:
        chunks = auto_chunk_frames(ds, names)
    from grandata.io.atomic import output_lock
    from grandata.schema import SchemaError, damaged

    with output_lock(dst):
        try:
            with use_scheduler(scheduler, workers, settings=settings) as sch:
                # every chunk read is checked by the kernels (contacts, finite positions)
                measures = evaluate(ds, names, chunks=chunks, progress=progress,
                                    scheduler=sch, window_chunks=window_chunks)
        except ValueError as exc:
            if isinstance(exc, SchemaError) or str(src) in str(exc):
                raise
            raise SchemaError(" ".join(str(exc).split()), file=str(src)) from exc
        except (RuntimeError, OSError) as exc:  # netCDF cannot read a chunk: a damaged file
            raise damaged(exc, src) from exc
        write_dataset(tag(measures) if tag is not None else measures, dst, overwrite=overwrite)
    return measures
