"""``grandata sweep SCENE --vary KEY=V1,V2,... [--vary ...] -o DIR``.

A thin front of :func:`grandata.sweep.sweep`: one task per point of the grid, on a
LocalCluster of ``--workers`` processes by default or on the scheduler at
``--scheduler tcp://HOST:PORT``; re-running the same command resumes (points done are not
redone).
"""
from __future__ import annotations

import argparse

from grandata.cli.errors import user_errors


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Declare the options of ``grandata sweep``."""
    from grandata.cli.common import add_common, add_scheduler

    parser.description = (
        "Simulate and analyse a grid of scenes (one task per point, each running the scene's "
        "simulation, measures, models and events), resumable point by point; write DIR/sweep.nc "
        "(one dimension per varied key: slip rate, slip size and duration, stick-regime share "
        "and frequencies, T_e^c and median advance notice per measure) and DIR/sweep.png (the "
        "stick-slip map).")
    parser.add_argument("scene", help="base scene (TOML file, or a shipped scene: demo, paper)")
    parser.add_argument("--vary", action="append", required=True, metavar="KEY=V1,V2,...",
                        help="a scene key and its values, e.g. loading.pressure=0.01,0.02,0.04 "
                             "(TABLE.KEY, or a bare key that one simulation table has); repeat "
                             "for more dimensions")
    add_common(parser, output="DIR", default="grandata_sweep",
               output_help="the sweep's folder (default: ./grandata_sweep)",
               force_help="redo every point (default: reuse the points already done)")
    parser.add_argument("--frames", type=int, default=None,
                        help="frames per point (default: the scene's [protocol] frames)")
    add_scheduler(parser, default="local", what="the points (one task each)")
    parser.add_argument("--chunk-cache-mb", type=float, default=None, metavar="MB",
                        help="HDF5 chunk cache per netCDF variable read by each point's "
                             "measures, in the worker that runs it (default 8 MB)")


@user_errors("sweep")
def run(args: argparse.Namespace) -> int:
    """Run ``grandata sweep``."""
    import json
    from pathlib import Path

    from grandata.cli.common import done, note
    from grandata.sweep import SWEEP_FILES, sweep

    out = Path(args.output)
    ds = sweep(args.scene, out, args.vary, frames=args.frames, scheduler=args.scheduler,
               workers=args.workers, force=args.force, progress=not args.quiet,
               chunk_cache_mb=args.chunk_cache_mb)
    manifest = json.loads((out / SWEEP_FILES["manifest"]).read_text())
    n = len(manifest["points"])
    reused = sum(p["reused"] for p in manifest["points"])
    note(args, f"{n} points on {manifest['scheduler']}: {n - reused} computed, {reused} reused")
    regimes = ds["regime"].attrs["flag_meanings"].split()
    counts = {r: int((ds["regime"].values == i).sum()) for i, r in enumerate(regimes)}
    return done(args, [out / SWEEP_FILES["dataset"], out / SWEEP_FILES["figure"]],
                f"{n} points ({', '.join(f'{v} {k}' for k, v in counts.items() if v)}), "
                f"{n - reused} computed")
