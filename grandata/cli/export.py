"""``grandata export RUN.nc --to extxyz|lammps-dump|amber-nc|vtp -o OUT [--slice START:STOP]``.

``--frames N`` is a count, as in ``simulate``, ``demo`` and ``sweep``: the first N frames;
``--slice START:STOP[:STEP]`` selects frames by Python's slice rules (``--frames A:B``, its
old spelling, still works, with a note).
"""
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
        "lammps-dump (OUT.contacts.dump), which grandata ingest reads back; vtp: a PVD "
        "time series of VTK PolyData for ParaView (points with radius and role, the "
        "contacts as lines).")
    parser.add_argument("input", metavar="RUN.nc", help="raw run")
    parser.add_argument("--to", required=True, choices=list(FORMATS), help="output format")
    parser.add_argument("--slice", metavar="START:STOP[:STEP]", default=None,
                        help="frames to export, by Python's slice rules (default: all)")
    parser.add_argument("--frames", metavar="N", default=None,
                        help="export the first N frames (a count, as in simulate and demo)")
    add_common(parser, output="OUT")


@user_errors("export")
def run(args: argparse.Namespace) -> int:
    """Run ``grandata export``; 0 on success, 1 on bad input."""
    from grandata.cli.common import done
    from grandata.io.export import export_run

    from grandata.cli.common import note

    sel = args.slice
    if args.frames is not None:
        if sel is not None:
            raise ValueError("--frames and --slice: give one of them")
        if ":" in str(args.frames):  # the old spelling of --slice
            note(args, f"--frames {args.frames}: a slice is now --slice {args.frames} "
                       f"(--frames N is a count, as in the other verbs)")
            sel = args.frames
        else:
            try:
                n = int(args.frames)
            except ValueError:
                raise ValueError(f"--frames {args.frames!r}: expected a count N (or "
                                 f"--slice START:STOP)") from None
            if n < 1:
                raise ValueError(f"--frames {n}: must be >= 1")
            sel = f"0:{n}"
    paths = export_run(args.input, args.output, args.to, frames=sel,
                       overwrite=args.force, progress=not args.quiet)
    return done(args, paths)
