"""``grandata measures RUN.nc -o MEASURES.nc [--only v_x,f_plr,w2b0,f_bc]``.

A thin front of :func:`grandata.measures.stage.measure_file` (lazy, chunk by chunk, memory
bounded, atomic write). The selection comes from, in increasing priority: the default
measures, the ``[measures] names = [...]`` table of ``--scene``, and ``--only``.
"""
from __future__ import annotations

import argparse
import time

from grandata.cli.errors import user_errors


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Declare the options of ``grandata measures``."""
    from grandata.measures.registry import DEFAULT_MEASURES, REGISTRY
    from grandata.measures.stage import DEFAULT_CHUNK_CACHE_MB

    parser.description = (
        "Compute the per-frame measures of a raw run (paper sec. II.B): "
        + ", ".join(f"{n}{'' if m.default else ' (optional)'}" for n, m in REGISTRY.items())
        + ". Lazy: each time chunk is read once and only the variables the requested "
        "measures need are read; the measures dataset is written chunk by chunk."
    )
    from grandata.cli.common import add_common, add_scheduler

    parser.add_argument("input", metavar="RUN.nc",
                        help="raw run (or, with --partial, RUN.nc of an unfinished run)")
    parser.add_argument("--partial", action="store_true",
                        help="accept an unfinished run (RUN.nc.parts/ only): measure its "
                             "completed chunks (default: refused)")
    add_common(parser, output="MEASURES.nc")
    parser.add_argument("--only", metavar="NAMES",
                        help="comma-separated measures (default: " + ",".join(DEFAULT_MEASURES) + ")")
    parser.add_argument("--scene", metavar="SCENE.toml",
                        help="take the selection from the scene's [measures] names")
    parser.add_argument("--chunk-frames", type=int, metavar="N",
                        help="frames per time chunk of the computation (default: the file's chunks, "
                        "merged up to ~8 MiB in flight per chunk)")
    add_scheduler(parser, default="threads", what="the time chunks of the measures")
    parser.add_argument("--chunk-cache-mb", type=float, default=DEFAULT_CHUNK_CACHE_MB, metavar="MB",
                        help=f"HDF5 chunk cache per netCDF variable read, in this process and "
                        f"in every worker (default "
                        f"{DEFAULT_CHUNK_CACHE_MB:g} MB; the library default, 64 MB per variable, "
                        "makes memory grow with the length of the run until it is full)")
    parser.add_argument("--no-progress", action="store_true", dest="quiet",
                        help=argparse.SUPPRESS)  # the old spelling of -q


@user_errors("measures")
def run(args: argparse.Namespace) -> int:
    """Run ``grandata measures``; return the exit code (0 ok, 1 bad input or failure)."""
    import warnings

    from grandata.cli.common import done, note
    from grandata.config import load_config
    from grandata.measures.core import MeasureLeftOut
    from grandata.measures.registry import resolve_names
    from grandata.measures.stage import measure_file

    from grandata.io.inputs import check_finished

    check_finished(args.input, partial=args.partial)
    t0 = time.perf_counter()
    names = resolve_names(args.only) if args.only else None
    if names is None and args.scene:
        table = load_config(args.scene).measures
        names = list(table.names) if table is not None else None
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", MeasureLeftOut)  # said below, as a note
        measures = measure_file(args.input, args.output, names, chunks=args.chunk_frames,
                                scheduler=args.scheduler, workers=args.workers,
                                chunk_cache_mb=args.chunk_cache_mb,
                                overwrite=args.force, progress=not args.quiet)
    if measures.attrs.get("grandata_left_out"):
        note(args, f"left out: {measures.attrs['grandata_left_out']}")
    dt = time.perf_counter() - t0
    nt = measures.sizes["time"]
    return done(args, args.output, f"{', '.join(measures.data_vars)} over {nt} frames "
                                   f"({nt / max(dt, 1e-9):.0f} frames/s)")
