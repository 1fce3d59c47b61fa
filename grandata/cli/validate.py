"""``grandata validate FILE``: check a grandata netCDF file against its schema."""
from __future__ import annotations

import argparse
import sys


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``grandata validate``."""
    parser.add_argument("file", help="netCDF file (or RUN.nc of an unfinished run)")
    parser.add_argument("--quick", action="store_true",
                        help="check metadata and a sample of frames only")
    parser.add_argument("-q", "--quiet", action="store_true",
                        help="print nothing on success (the exit code says it), no notes")


def run(args: argparse.Namespace) -> int:
    """Exit 0 for a valid file, 1 naming the variable and the fault."""
    from grandata.schema import SchemaError, notes, validate

    try:
        ds = validate(args.file, full=not args.quick)
    except (SchemaError, FileNotFoundError) as exc:
        print(f"invalid: {exc}", file=sys.stderr)
        return 1
    partial = " (unfinished run: completed chunks only)" if ds.attrs.get("grandata_partial") else ""
    if args.quiet:
        return 0
    print(f"valid: {args.file}: {ds.attrs.get('grandata_schema')}, "
          f"{ds.sizes.get('time', 0)} frames{partial}")
    for note in notes(ds):
        print(f"note: {note}")
    return 0
