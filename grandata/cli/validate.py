"""``grandata validate FILE``: check a grandata netCDF file against its schema.

Beyond the schema (:func:`grandata.schema.validate`) it checks what the next stage reads:
the NME keys of an NME file, and that the event tables of an events file hold together
(:meth:`grandata.events.EventAnalysis.from_dataset`), so that a file ``validate`` accepts
is one the next verb can read.
"""
from __future__ import annotations

import argparse

from grandata.cli.errors import user_errors


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``grandata validate``."""
    parser.add_argument("file", help="netCDF file (or RUN.nc of an unfinished run)")
    parser.add_argument("--quick", action="store_true",
                        help="check metadata and a sample of frames only")
    parser.add_argument("-q", "--quiet", action="store_true",
                        help="print nothing on success (the exit code says it), no notes")


@user_errors("validate")
def run(args: argparse.Namespace) -> int:
    """Exit 0 for a valid file; an invalid one is reported by the CLI's error handler
    (``grandata validate: error: FILE: variable 'x': fault``, exit code 1)."""
    from grandata.io.inputs import check_stage, stage_of
    from grandata.schema import notes, validate

    ds = validate(args.file, full=not args.quick)
    stage = stage_of(ds, args.file)
    check_stage(ds, stage, args.file)  # what the next stage relies on (NME keys, events keys)
    if stage != "raw":  # stick windows inside the series (what the report and models read)
        from grandata.regime.stick import StickWindows

        StickWindows.from_dataset(ds)
    if stage == "events":  # the event tables hold together (what the report reads)
        from grandata.events import EventAnalysis

        EventAnalysis.from_dataset(ds.load())
    partial = " (unfinished run: completed chunks only)" if ds.attrs.get("grandata_partial") else ""
    if args.quiet:
        return 0
    print(f"valid: {args.file}: {ds.attrs.get('grandata_schema')}, "
          f"{ds.sizes.get('time', 0)} frames{partial}")
    for note in notes(ds):
        print(f"note: {note}")
    return 0
