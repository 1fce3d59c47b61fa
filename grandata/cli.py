"""The ``grandata`` command line: one verb per stage of the flow.

Each verb lives beside its stage, in a module ``_cli.py`` with ``add_arguments(parser)`` and
``run(args) -> int``; this file only finds the verb and imports its module, so that
``grandata --help`` and ``grandata validate`` start fast and never import the engine.
Every verb follows one convention (``-o``, ``--force``, ``-q``, ``--version``, one success
line on stdout): :mod:`grandata.cli_common`.
"""
from __future__ import annotations

import argparse
import importlib
import sys
from typing import Callable, Sequence

#: verb -> (module implementing it, one-line help)
VERBS: dict[str, tuple[str, str]] = {
    "demo": ("grandata._demo_cli", "simulate the demo scene, compute measures, models and "
                                   "events, and write the report (one command)"),
    "simulate": ("grandata.sim._cli", "run a scene (TOML) on LAMMPS and stream it to a raw "
                                      "netCDF run"),
    "ingest": ("grandata.io._ingest_cli", "convert LAMMPS text dumps (atoms + contacts) "
                                          "into a raw netCDF run"),
    "export": ("grandata.io._export_cli", "write a run as extended XYZ, LAMMPS dump or AMBER "
                                          "NetCDF for OVITO, ASE and MDAnalysis"),
    "validate": ("grandata.cli", "check a grandata netCDF file against its schema "
                                 "(exit 0, or 1 naming the variable and the fault)"),
    "measures": ("grandata.measures._cli", "compute per-frame measures (v_x, f_plr, w2b0, "
                                           "f_bc, ...) of a raw run, lazily"),
    "models": ("grandata.models._cli", "fit the dynamic linear models and statsmodels UC; "
                                       "write the normalized one-step errors (NME)"),
    "events": ("grandata.events._cli", "offline slips, online events, T_e scans, matching, "
                                       "rates and advance notice"),
    "report": ("grandata.report._cli", "figures and tables (HTML) of an analysed run"),
    "bench": ("grandata._bench_cli", "run the benchmarks in benchmarks/ (side-by-side with "
                                     "the peers; prints tables, writes JSON)"),
}


def _validate_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("file", help="netCDF file (or RUN.nc of an unfinished run)")
    parser.add_argument("--quick", action="store_true",
                        help="check metadata and a sample of frames only")
    parser.add_argument("-q", "--quiet", action="store_true",
                        help="print nothing on success (the exit code says it), no notes")


def _validate_run(args: argparse.Namespace) -> int:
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


add_arguments = _validate_arguments
run = _validate_run


def _usage() -> str:
    width = max(map(len, VERBS))
    lines = ["usage: grandata VERB [options]   (grandata VERB --help for a verb's options)",
             "", "Early warning of slip events in sheared granular matter.", "", "verbs:"]
    lines += [f"  {v:<{width}}  {h}" for v, (_, h) in VERBS.items()]
    return "\n".join(lines)


def _load(verb: str) -> tuple[Callable, Callable] | None:
    module_name, _ = VERBS[verb]
    try:
        mod = importlib.import_module(module_name)
    except ModuleNotFoundError as exc:
        if exc.name and (exc.name == module_name or module_name.startswith(exc.name + ".")):
            return None
        raise
    return mod.add_arguments, mod.run


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``grandata`` console script."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] in ("-h", "--help", "help"):
        print(_usage())
        return 0 if argv else 2
    if argv[0] in ("-V", "--version"):
        from grandata import __version__

        print(f"grandata {__version__}")
        return 0
    verb, rest = argv[0], argv[1:]
    if verb not in VERBS:
        print(f"grandata: unknown verb {verb!r}\n\n{_usage()}", file=sys.stderr)
        return 2
    loaded = _load(verb)
    if loaded is None:
        print(f"grandata {verb}: this stage is not built yet in this version of grandata "
              f"({VERBS[verb][0]} is missing); nothing was done.", file=sys.stderr)
        return 3
    add, run_verb = loaded
    from grandata import __version__
    from grandata.cli_common import start_clock

    parser = argparse.ArgumentParser(prog=f"grandata {verb}", description=VERBS[verb][1])
    add(parser)
    parser.add_argument("--version", action="version", version=f"grandata {__version__}")
    args = parser.parse_args(rest)
    args._verb = verb
    start_clock()
    return int(run_verb(args) or 0)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
