"""The one convention of every ``grandata`` verb (flags, what is printed, exit codes).

* ``-o/--output PATH``: where the verb writes (a file, or a folder for ``report`` and
  ``demo``); inputs are never written over.
* ``--force``: replace an existing output; without it an existing output is an error.
* ``-q/--quiet``: no progress bars and no notes (errors are still printed).
* ``--version``: ``grandata X.Y.Z`` (added by :func:`grandata.cli.main` to every verb).
* On success, exactly one line on stdout: ``grandata VERB: wrote PATH[, PATH...]: DETAIL
  (S s)``; progress and notes go to stderr. On bad input: one line
  ``grandata VERB: error: ...`` on stderr and exit code 1 (:mod:`grandata.cli.errors`).
* ``--debug``: a traceback instead of the one-line message.

Verbs call :func:`add_common` in their ``add_arguments``, then :func:`done` or
:func:`fail` at the end of their ``run``.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from collections.abc import Iterable

__all__ = ["add_common", "add_scheduler", "done", "fail", "note", "start_clock",
           "check_outputs_are_not_inputs"]

#: options that name what a verb writes (every other path given is one it reads)
_OUTPUT_OPTIONS = ("output", "log", "tables", "cache_dir")

_T0 = [time.perf_counter()]


def start_clock() -> None:
    """Mark the start of a verb (called by :func:`grandata.cli.main`)."""
    _T0[0] = time.perf_counter()


def add_common(parser: argparse.ArgumentParser, *, output: str = "OUT", required: bool = True,
               output_help: str | None = None, default: str | None = None,
               aliases: Iterable[str] = (), force_help: str | None = None) -> None:
    """Add ``-o/--output``, ``--force`` and ``-q/--quiet`` to a verb's parser.

    ``aliases`` are older spellings of ``--output`` kept working (e.g. ``--out``).
    """
    flags = ["-o", "--output", *aliases]
    kw = {"required": required and default is None, "metavar": output, "dest": "output"}
    if default is not None:
        kw["default"] = default
    parser.add_argument(*flags, help=output_help or f"output {output} (never an input)", **kw)
    parser.add_argument("--force", action="store_true",
                        help=force_help or "replace the output if it exists (default: refuse)")
    parser.add_argument("-q", "--quiet", action="store_true",
                        help="no progress bars and no notes (errors are still printed)")


def add_scheduler(parser: argparse.ArgumentParser, *, default: str | None, what: str,
                  default_help: str | None = None) -> None:
    """``--scheduler`` and ``--workers`` (:func:`grandata.scheduler.use_scheduler`).

    ``what`` says what runs on the workers (e.g. "the time chunks of the measures");
    ``default=None`` leaves the choice to the library (``default_help`` says what it is).
    """
    # the default is the library's (None), so that GRANDATA_SCHEDULER and dask's
    # DASK_SCHEDULER_ADDRESS apply when the flag is not given (grandata.scheduler)
    parser.add_argument(
        "--scheduler", default=None, metavar="SCHEDULER",
        help=f"where {what} run: threads, synchronous, processes, local (a dask.distributed "
             f"LocalCluster started here) or tcp://HOST:PORT (a dask scheduler started "
             f"elsewhere, e.g. by dask-jobqueue); default $GRANDATA_SCHEDULER, else "
             f"$DASK_SCHEDULER_ADDRESS, else {default_help or default}")
    parser.add_argument(
        "--workers", type=int, metavar="N",
        help="threads (threads) or processes (processes, local); default one per core; a "
             "scheduler at an address has its own workers")


def _verb(args: argparse.Namespace | None) -> str:
    return getattr(args, "_verb", None) or "grandata"


def done(args: argparse.Namespace, paths: Path | str | Iterable[Path | str],
         detail: str = "") -> int:
    """Print the success line of a verb (stdout) and return exit code 0."""
    if isinstance(paths, (str, Path)):
        paths = [paths]
    names = ", ".join(str(p) for p in paths)
    dt = time.perf_counter() - _T0[0]
    print(f"grandata {_verb(args)}: wrote {names}{': ' + detail if detail else ''} "
          f"({dt:.1f} s)", flush=True)
    return 0


def fail(verb: str | argparse.Namespace, exc: BaseException | str) -> int:
    """Print ``grandata VERB: error: ...`` on stderr and return exit code 1."""
    name = verb if isinstance(verb, str) else _verb(verb)
    text = " ".join(str(exc).split())  # one line, whatever the message
    print(f"grandata {name}: error: {text}", file=sys.stderr, flush=True)
    return 1


def note(args: argparse.Namespace, text: str) -> None:
    """A note on stderr (what was left out and why, ...), unless ``--quiet``."""
    if not getattr(args, "quiet", False):
        print(f"grandata {_verb(args)}: note: {' '.join(str(text).split())}", file=sys.stderr,
              flush=True)


def check_outputs_are_not_inputs(args: argparse.Namespace) -> None:
    """Refuse, before anything is touched, a verb whose output is one of its inputs.

    The inputs are every other file named on the command line (the positional files,
    ``--scene``, ``--run``, ...); "the same" is after resolving links, or a hard link
    (:func:`grandata.io.atomic.refuse_inputs`): ``grandata models M.nc -o S.toml --scene
    S.toml --force`` is refused in one line, rc 1, and ``S.toml`` is untouched.
    """
    import os

    outputs = [getattr(args, k, None) for k in _OUTPUT_OPTIONS]
    if not any(isinstance(o, (str, Path)) for o in outputs):
        return  # a verb that writes nothing (validate): nothing to refuse, nothing to import
    from grandata.io.atomic import refuse_inputs

    inputs = [v for k, v in vars(args).items()
              if k not in _OUTPUT_OPTIONS and not k.startswith("_")
              and isinstance(v, (str, Path)) and str(v) and os.path.isfile(v)]
    refuse_inputs([o for o in outputs if isinstance(o, (str, Path))], inputs)
