"""The ``grandata`` command line: one verb per stage of the flow.

Each verb is a module of this package (``grandata.cli.<verb>``) with
``add_arguments(parser)`` and ``run(args) -> int``: a thin front of one library function
(``grandata.measures.stage.measure_file``, ``grandata.models.model_file``, ...), reading the
scene only through :func:`grandata.config.load_config`. :func:`main` runs every verb through
the one error handler (:func:`grandata.cli.errors.guard`: a user-facing error is one line
and exit code 1, a bug one line and exit code 70, a traceback only with ``--debug``), on the
one convention of
every verb (``-o``, ``--force``, ``-q``, ``--version``, one success line on stdout:
:mod:`grandata.cli.common`). The CLI is the top layer
of the architecture (``pyproject.toml``, ``[tool.importlinter]``): nothing in the library
imports it. This file only finds the verb and imports its module, so that ``grandata
--help`` and ``grandata validate`` start fast and never import the engine.
"""
from __future__ import annotations

import argparse
import importlib
import sys
from typing import Callable, Sequence

#: verb -> (module implementing it, one-line help)
VERBS: dict[str, tuple[str, str]] = {
    "demo": ("grandata.cli.demo", "simulate the demo scene, compute measures, models and "
                                   "events, and write the report (one command)"),
    "simulate": ("grandata.cli.simulate", "run a scene (TOML) on LAMMPS and stream it to a raw "
                                      "netCDF run"),
    "ingest": ("grandata.cli.ingest", "convert LAMMPS text dumps (atoms + contacts) "
                                          "into a raw netCDF run"),
    "export": ("grandata.cli.export", "write a run as extended XYZ, LAMMPS dump or AMBER "
                                      "NetCDF for OVITO, ASE and MDAnalysis"),
    "validate": ("grandata.cli.validate", "check a grandata netCDF file against its schema "
                                 "(exit 0, or 1 naming the variable and the fault)"),
    "measures": ("grandata.cli.measures", "compute per-frame measures (v_x, f_plr, w2b0, "
                                           "f_bc, ...) of a raw run, lazily"),
    "models": ("grandata.cli.models", "fit the dynamic linear models and statsmodels UC; "
                                       "write the normalized one-step errors (NME)"),
    "events": ("grandata.cli.events", "offline slips, online events, T_e scans, matching, "
                                       "rates and advance notice"),
    "skill": ("grandata.cli.skill", "forecast skill of the warnings: Molchan diagrams, area "
                                     "skill vs null models, operating curves, matched points"),
    "predict": ("grandata.cli.predict", "the fused warning: train it on run folders (JSON model), "
                                         "score a run with it"),
    "report": ("grandata.cli.report", "figures and tables (HTML) of an analysed run"),
    "sweep": ("grandata.cli.sweep", "simulate and analyse a grid of scenes on a cluster "
                                     "(resumable); one dataset and the stick-slip map"),
    "bench": ("grandata.cli.bench", "run the benchmarks in benchmarks/ (side-by-side with "
                                     "the peers; prints tables, writes JSON)"),
}


def _usage() -> str:
    width = max(map(len, VERBS))
    lines = ["usage: grandata VERB [options]   (grandata VERB --help for a verb's options)",
             "", "Early warning of slip events in sheared granular matter.", "", "verbs:"]
    lines += [f"  {v:<{width}}  {h}" for v, (_, h) in VERBS.items()]
    return "\n".join(lines)


def _load(verb: str) -> tuple[Callable, Callable]:
    mod = importlib.import_module(VERBS[verb][0])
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
    from grandata.cli.errors import debug_requested, guard

    debug = debug_requested(rest)
    try:
        add, run_verb = _load(verb)
    except ImportError as exc:  # a broken installation: say so in one line
        if debug:
            raise
        print(f"grandata {verb}: error: cannot import what this verb needs ({exc}); "
              f"reinstall grandata (pip install -e .)", file=sys.stderr)
        return 1
    from grandata import __version__
    from grandata.cli.common import start_clock

    parser = argparse.ArgumentParser(prog=f"grandata {verb}", description=VERBS[verb][1])
    add(parser)
    parser.add_argument("--version", action="version", version=f"grandata {__version__}")
    parser.add_argument("--debug", action="store_true",
                        help="on an error, show the Python traceback (also GRANDATA_DEBUG=1)")
    args = parser.parse_args(rest)
    args._verb = verb
    args._guarded = True
    args.debug = debug or args.debug
    start_clock()
    return guard(verb, run_verb, args, debug=args.debug)

