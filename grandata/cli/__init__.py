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
--help`` and ``grandata validate`` start fast and never import the engine. The global
options (``-q``, ``-v``, ``--log-level``, ``--debug``) may come before the verb
(``grandata -q demo``); :func:`build_parser` is a verb's whole parser (also used by
``grandata completion``).
"""
from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Callable, Sequence

#: verb -> (module implementing it, one-line help)
VERBS: dict[str, tuple[str, str]] = {
    "demo": ("grandata.cli.demo", "simulate the demo scene, compute measures, models and "
                                   "events, and write the report (one command)"),
    "simulate": ("grandata.cli.simulate", "run a scene (TOML) on LAMMPS and stream it to a raw "
                                      "netCDF run"),
    "ingest": ("grandata.cli.ingest", "convert LAMMPS text dumps (atoms + contacts) "
                                          "into a raw netCDF run"),
    "export": ("grandata.cli.export", "write a run as extended XYZ, LAMMPS dump, AMBER "
                                      "NetCDF or VTK (PVD) for OVITO, ASE, MDAnalysis and "
                                      "ParaView"),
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
    "completion": ("grandata.cli.completion", "print a shell completion script (bash, zsh, "
                                               "tcsh) for grandata and its verbs"),
}

#: options every verb takes, also before the verb (``grandata -q demo``)
GLOBAL_HELP = ("global options (before or after the verb): -q/--quiet, -v/--verbose (-vv: "
               "debug), --log-level LEVEL, --debug, -V/--version")


def _usage() -> str:
    width = max(map(len, VERBS))
    lines = ["usage: grandata [-q] [-v] [--log-level LEVEL] [--debug] VERB [options]",
             "       (grandata VERB --help for a verb's options)",
             "", "Early warning of slip events in sheared granular matter.", "", "verbs:"]
    lines += [f"  {v:<{width}}  {h}" for v, (_, h) in VERBS.items()]
    lines += ["", GLOBAL_HELP]
    return "\n".join(lines)


def _split_globals(argv: list[str]) -> tuple[list[str], list[str]]:
    """Global options before the verb, and the rest (verb first). Raises ValueError on an
    option that is not a global one."""
    glob: list[str] = []
    k = 0
    while k < len(argv) and argv[k].startswith("-") and argv[k] not in ("-h", "--help",
                                                                        "-V", "--version"):
        a = argv[k]
        if a in ("-q", "--quiet", "--debug", "--verbose") or (a[1:] and set(a[1:]) == {"v"}):
            glob.append(a)
        elif a == "--log-level" and k + 1 < len(argv):
            glob += [a, argv[k + 1]]
            k += 1
        elif a.startswith("--log-level="):
            glob.append(a)
        else:
            raise ValueError(f"grandata: {a!r} is not an option before the verb ({GLOBAL_HELP})")
        k += 1
    return glob, argv[k:]


def _logging(args: argparse.Namespace) -> None:
    """``-v`` (INFO), ``-vv`` (DEBUG) or ``--log-level``: Python logging to stderr (grandata,
    dask, distributed, numba log there); notes and errors are not affected."""
    import logging

    level = args.log_level or {0: None, 1: "INFO"}.get(args.verbose or 0, "DEBUG")
    if level is None:
        return
    logging.basicConfig(level=level.upper(), stream=sys.stderr,
                        format="grandata: %(name)s: %(levelname)s: %(message)s")


def build_parser(verb: str) -> argparse.ArgumentParser:
    """The full parser of a verb: its own options, then the global ones."""
    from grandata import __version__

    add, _ = _load(verb)
    parser = argparse.ArgumentParser(prog=f"grandata {verb}", description=VERBS[verb][1])
    add(parser)
    parser.add_argument("--version", action="version", version=f"grandata {__version__}")
    parser.add_argument("--debug", action="store_true",
                        help="on an error, show the Python traceback (also GRANDATA_DEBUG=1)")
    if "-q" not in parser._option_string_actions:  # argparse has no public API for it
        parser.add_argument("-q", "--quiet", action="store_true",
                            help="no progress bars and no notes (errors are still printed)")
    parser.add_argument("-v", "--verbose", action="count", default=0,
                        help="log what the libraries do (-v info, -vv debug) on stderr")
    parser.add_argument("--log-level", default=None, type=str.upper,
                        choices=["DEBUG", "INFO", "WARNING", "ERROR", "CRITICAL"],
                        help="level of the Python logging on stderr (default: off)")
    return parser


def _load(verb: str) -> tuple[Callable, Callable]:
    mod = importlib.import_module(VERBS[verb][0])
    return mod.add_arguments, mod.run


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``grandata`` console script."""
    argv = list(sys.argv[1:] if argv is None else argv)
    try:
        glob, argv = _split_globals(argv)
    except ValueError as exc:
        print(f"{exc}\n\n{_usage()}", file=sys.stderr)
        return 2
    if not argv:  # bare ``grandata``: usage on stderr, exit 2 (as argparse does)
        print(_usage(), file=sys.stderr)
        return 2
    if argv[0] in ("-h", "--help", "help"):
        print(_usage())
        return 0
    if argv[0] in ("-V", "--version"):
        from grandata import __version__

        print(f"grandata {__version__}")
        return 0
    verb, rest = argv[0], argv[1:] + glob
    if verb not in VERBS:
        print(f"grandata: unknown verb {verb!r}\n\n{_usage()}", file=sys.stderr)
        return 2
    from grandata.cli.errors import debug_requested, guard

    debug = debug_requested(rest)
    try:
        parser = build_parser(verb)
        _, run_verb = _load(verb)
    except ImportError as exc:  # a broken installation: say so in one line
        if debug:
            raise
        print(f"grandata {verb}: error: cannot import what this verb needs ({exc}); "
              f"reinstall grandata (pip install -e .)", file=sys.stderr)
        return 1
    from grandata.cli.common import start_clock

    args = parser.parse_args(rest)
    args._verb = verb
    args._guarded = True
    args.debug = debug or args.debug
    _logging(args)
    start_clock()

    def checked(a: argparse.Namespace) -> int:
        from grandata.cli.common import check_outputs_are_not_inputs

        check_outputs_are_not_inputs(a)  # before anything is touched
        return run_verb(a)

    return guard(verb, checked, args, debug=args.debug)

