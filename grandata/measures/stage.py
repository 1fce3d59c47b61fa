"""The measures stage on files: RUN.nc -> MEASURES.nc, memory bounded whatever the run's length.

:func:`measure_file` is what ``grandata measures`` and :func:`grandata.pipeline.run` both
call: it caps the HDF5 chunk cache of the inputs (:func:`bound_chunk_cache`), opens the run
lazily (:func:`grandata.io.open_run`, metadata and a sample of frames validated), picks the
computation's time chunks (:func:`auto_chunk_frames`), computes the measures window by
window (:func:`grandata.measures.evaluate`, dask's threaded scheduler) and writes them
atomically (:func:`grandata.io.write_dataset`).
"""
from __future__ import annotations

import os
from collections.abc import Callable, Iterable
from pathlib import Path

import xarray as xr

__all__ = ["measure_file", "bound_chunk_cache", "auto_chunk_frames", "DEFAULT_CHUNK_CACHE_MB"]

#: HDF5 chunk cache per netCDF variable read (MB); the library default is 64 MB
DEFAULT_CHUNK_CACHE_MB = 8.0


def bound_chunk_cache(mb: float = DEFAULT_CHUNK_CACHE_MB) -> None:
    """Cap the HDF5 chunk cache of the netCDF variables opened from now on.

    netCDF-C gives every variable a 64 MB chunk cache by default: reading a long run it
    fills up, so the peak memory would grow with the number of frames (to ~6 x 64 MB for
    the variables the measures read). The computation reads whole file chunks, so a cache
    of a few file chunks loses nothing.
    """
    import netCDF4

    if not (mb > 0):
        raise ValueError(f"chunk cache: must be > 0 MB, got {mb}")
    _, nelems, preemption = netCDF4.get_chunk_cache()
    netCDF4.set_chunk_cache(int(mb * 2**20), nelems, preemption)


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
                 workers: int | None = None, chunk_cache_mb: float = DEFAULT_CHUNK_CACHE_MB,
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
    workers
        dask threads (default: one per core).
    chunk_cache_mb
        See :func:`bound_chunk_cache`.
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
    import dask

    from grandata.io import open_run, write_dataset
    from grandata.measures.core import evaluate

    src, dst = Path(src), Path(dst)
    if chunks is not None and chunks < 1:
        raise ValueError(f"chunks: must be >= 1 frames, got {chunks}")
    if workers is not None and workers < 1:
        raise ValueError(f"workers: must be >= 1, got {workers}")
    if dst.exists() and src.exists() and dst.resolve() == src.resolve():
        raise ValueError(f"{dst}: the output must not be the input file")
    if dst.exists() and not overwrite:
        raise FileExistsError(f"{dst}: exists (use --force to replace it)")
    bound_chunk_cache(chunk_cache_mb)
    ds = open_run(src, stage="raw")  # a raw run; metadata and a sample of frames checked
    if chunks is None:
        chunks = auto_chunk_frames(ds, names)
    config: dict[str, object] = {"scheduler": "threads"}
    if workers:
        config["num_workers"] = workers
    from grandata.io.atomic import output_lock
    from grandata.schema import SchemaError, damaged

    with output_lock(dst), dask.config.set(config):
        try:
            # every chunk read is checked by the kernels (contacts, finite positions)
            measures = evaluate(ds, names, chunks=chunks, progress=progress)
        except ValueError as exc:
            if isinstance(exc, SchemaError) or str(src) in str(exc):
                raise
            raise SchemaError(" ".join(str(exc).split()), file=str(src)) from exc
        except (RuntimeError, OSError) as exc:  # netCDF cannot read a chunk: a damaged file
            raise damaged(exc, src) from exc
        write_dataset(tag(measures) if tag is not None else measures, dst, overwrite=overwrite)
    return measures
