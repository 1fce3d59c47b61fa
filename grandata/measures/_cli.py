"""``grandata measures RUN.nc -o MEASURES.nc [--only v_x,f_plr,w2b0,f_bc]``.

Opens the run lazily (:func:`grandata.io.open_run`), builds the lazy measures dataset
(:func:`grandata.measures.compute`) and writes it with :func:`grandata.io.write_dataset`:
atomically (``MEASURES.nc.tmp`` then rename) and chunk by chunk under a dask progress bar,
so memory stays bounded by a few time chunks whatever the length of the run.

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
    parser.add_argument("input", metavar="RUN.nc", help="raw run (or RUN.nc of an unfinished run)")
    parser.add_argument("-o", "--output", metavar="MEASURES.nc", required=True,
                        help="measures dataset to write (never the input)")
    parser.add_argument("--only", metavar="NAMES",
                        help="comma-separated measures (default: " + ",".join(DEFAULT_MEASURES) + ")")
    parser.add_argument("--scene", metavar="SCENE.toml",
                        help="take the selection from the scene's [measures] names")
    parser.add_argument("--chunk-frames", type=int, metavar="N",
                        help="frames per time chunk of the computation (default: the file's chunks, "
                        "merged up to ~32 MiB of input per chunk)")
    parser.add_argument("--workers", type=int, metavar="N",
                        help="dask threads (default: one per core)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.add_argument("--force", action="store_true", help="replace OUTPUT if it exists")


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


def _auto_chunks(ds, names) -> int | None:
    """Frames per computation chunk: whole file chunks, merged up to ~32 MiB of input.

    Files are written in small time chunks (100 frames by default); merging them keeps the
    dask graph small on long runs while memory stays bounded by a few such chunks.
    """
    from grandata.measures.core import default_chunk_frames

    file_chunk = None
    for v in ("n_contacts", "wall_vx", "contact_i"):
        if v in ds.variables and ds[v].chunks is not None:
            file_chunk = int(ds[v].chunks[0][0])
            break
    if not file_chunk:
        return None
    target = default_chunk_frames(ds, names)
    return max(file_chunk, (target // file_chunk) * file_chunk)


def run(args: argparse.Namespace) -> int:
    """Run ``grandata measures``; return the exit code (0 ok, 1 bad input or failure)."""
    import dask

    from grandata.io import open_run, write_dataset
    from grandata.measures import compute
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
        ds = open_run(src)  # the file's own chunks; the computation may merge them
        chunks = args.chunk_frames if args.chunk_frames else _auto_chunks(ds, names)
        measures = compute(ds, names, chunks=chunks)
        dst.parent.mkdir(parents=True, exist_ok=True)
        config = {"scheduler": "threads"}
        if args.workers:
            config["num_workers"] = args.workers
        with dask.config.set(config):
            write_dataset(measures, dst, overwrite=args.force, progress=not args.no_progress)
    except (ValueError, TypeError, KeyError, OSError) as exc:
        print(f"grandata measures: error: {exc}", file=sys.stderr)
        return 1
    dt = time.perf_counter() - t0
    nt = measures.sizes["time"]
    print(f"wrote {dst}: {', '.join(measures.data_vars)} over {nt} frames in {dt:.1f} s "
          f"({nt / max(dt, 1e-9):.0f} frames/s)")
    return 0
