"""``grandata export RUN.nc --to extxyz|lammps-dump|amber-nc -o OUT [--frames START:STOP]``."""
from __future__ import annotations

import argparse

from grandata.cli.errors import user_errors


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``grandata export``."""
    from grandata.cli.common import add_common
    from grandata.io.export import FORMATS

    parser.description = (
        "Write a raw run for the tools people look at particles with: OVITO (all three "
        "formats), ASE (extxyz, amber-nc), MDAnalysis (lammps-dump, amber-nc). Radius, "
        "type, role, velocity (when stored) and, per frame, the force network: per-particle "
        "fn_sum and coordination, and the contacts as a LAMMPS 'dump local' beside a "
        "lammps-dump (OUT.contacts.dump), which grandata ingest reads back.")
    parser.add_argument("input", metavar="RUN.nc", help="raw run")
    parser.add_argument("--to", required=True, choices=list(FORMATS), help="output format")
    parser.add_argument("--frames", metavar="START:STOP[:STEP]", default=None,
                        help="frames to export (Python slice rules; default: all)")
    add_common(parser, output="OUT")


@user_errors("export")
def run(args: argparse.Namespace) -> int:
    """Run ``grandata export``; 0 on success, 1 on bad input."""
    from grandata.cli.common import done
    from grandata.io.export import export_run

    paths = export_run(args.input, args.output, args.to, frames=args.frames,
                       overwrite=args.force, progress=not args.quiet)
    return done(args, paths)
