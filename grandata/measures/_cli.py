"""``grandata measures RUN.nc -o MEASURES.nc [--only v_x,f_plr,w2b0,f_bc]``.

Opens the run lazily (:func:`grandata.io.open_run`), computes the measures chunk by chunk
with :func:`grandata.measures.evaluate` (lazy dask graphs of a few chunks at a time on the
threaded scheduler, under a progress bar fed by a dask callback; memory bounded whatever
the length of the run, the results weighing 8 bytes per frame and measure) and writes them
atomically with :func:`grandata.io.write_dataset` (``MEASURES.nc.tmp``, fsync, rename).
The HDF5 chunk cache of the input variables is capped (``--chunk-cache-mb``) so that it
does not grow with the run either.

The selection comes from, in increasing priority: the default measures, the
``[measures] names = [...]`` table of ``--scene``, and ``--only``.
"""
from __future__ import annotations

import argparse
import sys
import time
import tomllib
from pathlib import Path


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Declare the options of ``grandata measures``."""
    from grandata.measures.registry import DEFAULT_MEASURES, REGISTRY

    parser.description = (
        "Compute the per-frame measures of a raw run (paper sec. II.B): "
        + ", ".join(f"{n}{'' if m.default else ' (optional)'}" for n, m in REGISTRY.items())
        + ". Lazy: each time chunk is read once and only the variables the requested "
        "measures need are read; the measures dataset is written chunk by chunk."
    )
    from grandata.cli_common import add_common

    parser.add_argument("input", metavar="RUN.nc", help="raw run (or RUN.nc of an unfinished run)")
    add_common(parser, output="MEASURES.nc")
    parser.add_argument("--only", metavar="NAMES",
                        help="comma-separated measures (default: " + ",".join(DEFAULT_MEASURES) + ")")
    parser.add_argument("--scene", metavar="SCENE.toml",
                        help="take the selection from the scene's [measures] names")
    parser.add_argument("--chunk-frames", type=int, metavar="N",
                        help="frames per time chunk of the computation (default: the file's chunks, "
                        "merged up to ~8 MiB in flight per chunk)")
    parser.add_argument("--workers", type=int, metavar="N",
                        help="dask threads (default: one per core)")
    parser.add_argument("--chunk-cache-mb", type=float, default=8.0, metavar="MB",
                        help="HDF5 chunk cache per netCDF variable read (default 8 MB; "
                        "the library default, 64 MB per variable, makes memory grow with the "
                        "length of the run until it is full)")
    parser.add_argument("--no-progress", action="store_true", dest="quiet",
                        help=argparse.SUPPRESS)  # the old spelling of -q


def _scene_names(path: str) -> list[str] | None:
    with open(path, "rb") as fh:
        scene = tomllib.load(fh)
    table = scene.get("measures")
    if table is None:
        return None
    if not isinstance(table, dict):
        raise ValueError(f"{path}: [measures] must be a table")
    unknown = set(table) - {"names"}
    if unknown:
        raise ValueError(f"{path}: unknown key(s) in [measures]: {', '.join(sorted(unknown))} "
                         f"(known: names)")
    names = table.get("names")
    if names is None:
        return None
    if not isinstance(names, list) or not all(isinstance(n, str) for n in names):
        raise ValueError(f"{path}: [measures] names must be a list of strings")
    return names


def _bound_chunk_cache(mb: float) -> None:
    """Cap the HDF5 chunk cache of the netCDF variables opened from now on.

    netCDF-C gives every variable a 64 MB chunk cache by default: reading a long run it
    fills up, so the peak memory would grow with the number of frames (to ~6 x 64 MB for
    the variables the measures read). The computation reads whole file chunks, so a cache
    of a few file chunks loses nothing.
    """
    import netCDF4

    if not (mb > 0):
        raise ValueError(f"--chunk-cache-mb must be > 0, got {mb}")
    _, nelems, preemption = netCDF4.get_chunk_cache()
    netCDF4.set_chunk_cache(int(mb * 2**20), nelems, preemption)


def _auto_chunks(ds, names) -> int | None:
    """Frames per computation chunk: whole file chunks, merged up to ~8 MiB in flight.

    Files are written in small time chunks (100 frames by default); merging small ones
    keeps the number of tasks down, and keeping them small bounds the memory of a window
    of chunks (each chunk's contacts are decoded, filled, overlapped and converted per
    measure: a few times their size on disk while in flight).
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


def run(args: argparse.Namespace) -> int:
    """Run ``grandata measures``; return the exit code (0 ok, 1 bad input or failure)."""
    import dask

    import warnings

    from grandata.cli_common import done, fail, note
    from grandata.io import open_run, write_dataset
    from grandata.measures import evaluate
    from grandata.measures.core import MeasureLeftOut
    from grandata.measures.registry import resolve_names

    src = Path(args.input)
    dst = Path(args.output)
    t0 = time.perf_counter()
    try:
        names = resolve_names(args.only) if args.only else None
        if names is None and args.scene:
            scene = _scene_names(args.scene)
            names = resolve_names(scene) if scene else None
        if args.chunk_frames is not None and args.chunk_frames < 1:
            raise ValueError(f"--chunk-frames must be >= 1, got {args.chunk_frames}")
        if args.workers is not None and args.workers < 1:
            raise ValueError(f"--workers must be >= 1, got {args.workers}")
        if dst.exists() and src.exists() and dst.resolve() == src.resolve():
            raise ValueError(f"{dst}: the output must not be the input file")
        if args.chunk_cache_mb is not None:
            _bound_chunk_cache(args.chunk_cache_mb)
        # the file's own chunks (the computation may merge them); metadata and a sample of
        # frames validated (open_run reads only the sampled frames)
        ds = open_run(src)
        chunks = args.chunk_frames if args.chunk_frames else _auto_chunks(ds, names)
        if dst.exists() and not args.force:
            raise FileExistsError(f"{dst}: exists (use --force to replace it)")
        dst.parent.mkdir(parents=True, exist_ok=True)
        config: dict[str, object] = {"scheduler": "threads"}
        if args.workers:
            config["num_workers"] = args.workers
        with dask.config.set(config), warnings.catch_warnings():
            warnings.simplefilter("ignore", MeasureLeftOut)  # said below, as a note
            measures = evaluate(ds, names, chunks=chunks, progress=not args.quiet)
        if measures.attrs.get("grandata_left_out"):
            note(args, f"left out: {measures.attrs['grandata_left_out']}")
        write_dataset(measures, dst, overwrite=args.force)
    except (ValueError, TypeError, KeyError, OSError) as exc:
        return fail("measures", exc)
    dt = time.perf_counter() - t0
    nt = measures.sizes["time"]
    return done(args, dst, f"{', '.join(measures.data_vars)} over {nt} frames "
                           f"({nt / max(dt, 1e-9):.0f} frames/s)")
