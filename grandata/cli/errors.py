"""The one place where the verbs turn errors into a message and an exit code.

:func:`grandata.cli.main` runs every verb through :func:`guard`:

* a **user-facing error** (:data:`USER_ERRORS`: a bad scene, an invalid or missing input, an
  output that exists, is busy or cannot be written, a simulation that stopped) is printed as
  one line on stderr, ``grandata VERB: error: FILE: what: why; what to do``, and the verb
  exits **1**;
* anything else is a bug: one line, ``grandata VERB: internal error (a bug in grandata):
  TYPE: ...; rerun with --debug for the traceback``, and exit code **70** (``EX_SOFTWARE``);
* ``Ctrl-C``: one line, exit code **130**; ``SIGTERM`` (a batch system's or ``kill``'s) is
  handled the same way (:class:`Terminated`, a ``KeyboardInterrupt``: every frame done is
  kept readable), exit code **143**;
* with ``--debug`` (or ``GRANDATA_DEBUG=1``) errors propagate with their traceback.

Python warnings raised while a verb runs are printed as one-line notes
(``grandata VERB: note: ...``, not with ``-q``). The messages themselves come from where the
fault is found (the schema, the scene, the writer helper); this module only adds what to do
where the message does not say it, and keeps it on one line.
"""
from __future__ import annotations

import errno
import functools
import os
import sys
import warnings
from collections.abc import Callable
from typing import Any

__all__ = ["is_user_error", "USER_ERRORS", "EXIT_USER", "EXIT_BUG", "EXIT_INTERRUPTED",
           "EXIT_TERMINATED", "Terminated", "guard", "message", "report", "user_errors",
           "debug_requested"]

EXIT_USER = 1
#: ``EX_SOFTWARE`` of sysexits.h: an internal error
EXIT_BUG = 70
EXIT_INTERRUPTED = 130
#: 128 + SIGTERM
EXIT_TERMINATED = 143


class Terminated(KeyboardInterrupt):
    """``SIGTERM`` received while a verb ran: handled as ``Ctrl-C`` (issue 21, item 10)."""


#: set when SIGTERM arrived (a verb that catches the interrupt itself returns 130: made 143)
_TERMINATED = [False]


def _on_sigterm(signum: int, frame: Any) -> None:
    _TERMINATED[0] = True
    raise Terminated("SIGTERM")


def _user_errors() -> tuple[type[BaseException], ...]:
    """Exceptions that mean bad input or a fault of the environment, not a bug.

    SceneError, SchemaError and DumpError are ValueErrors; FileExistsError,
    FileNotFoundError and grandata.io.atomic.OutputError are OSErrors; a stopped simulation
    is a SimulationError; a missing LAMMPS module is LammpsNotAvailable. The simulation's
    classes are looked up lazily (importing them must not import LAMMPS).
    """
    out: list[type[BaseException]] = [ValueError, OSError]
    mods = {"grandata.sim.checks": "SimulationError", "grandata.sim.engine": "LammpsNotAvailable"}
    for mod, name in mods.items():
        m = sys.modules.get(mod)
        if m is not None:
            out.append(getattr(m, name))
    return tuple(out)


def _raised_by_grandata(exc: BaseException) -> bool:
    """True if the innermost Python frame of ``exc``'s traceback is grandata's own code."""
    tb = exc.__traceback__
    while tb is not None and tb.tb_next is not None:
        tb = tb.tb_next
    if tb is None:
        return True  # raised, not propagated: by the caller
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    return os.path.abspath(tb.tb_frame.f_code.co_filename).startswith(root + os.sep)


def is_user_error(exc: BaseException) -> bool:
    """A user-facing error (rc 1), or a bug (rc 70)?

    OSErrors and grandata's own error classes (SchemaError, DumpError, SceneError, ...) are
    user-facing; a plain ValueError only when grandata raised it (a check of an input, whose
    message says what is wrong): one raised inside numpy, matplotlib, xarray, ... is a fault
    grandata did not check for, and its raw message names no file, so it is reported as
    the bug it is (issue 21, item 10).
    """
    if not isinstance(exc, _user_errors()):
        return False
    if isinstance(exc, OSError) or not isinstance(exc, ValueError):
        return True
    mod = type(exc).__module__ or ""
    if type(exc) is not ValueError and (mod == "grandata" or mod.startswith("grandata.")):
        return True
    return _raised_by_grandata(exc)


#: the classes of :func:`_user_errors` known at import (the simulation's are added lazily)
USER_ERRORS: tuple[type[BaseException], ...] = (ValueError, OSError)


def debug_requested(argv: list[str]) -> bool:
    """``--debug`` among the arguments, or ``GRANDATA_DEBUG`` set to a true value."""
    return "--debug" in argv or os.environ.get("GRANDATA_DEBUG", "").lower() in ("1", "yes", "true")


def _one_line(text: str) -> str:
    return " ".join(str(text).split())


def _hint(exc: BaseException, text: str, verb: str | None) -> str:
    """What to do, when the message does not say it already."""
    low = text.lower()
    if isinstance(exc, FileExistsError) and "--force" not in text and "input" not in low:
        return "use --force to replace it"
    if isinstance(exc, FileNotFoundError) and "no such" not in low:
        return "check the path"
    if type(exc).__name__ == "SchemaError" and getattr(exc, "variable", None) \
            and verb != "validate" and getattr(exc, "file", None):
        # a fault in a variable: the file cannot be used as it is
        return f"regenerate it with the verb that wrote it (grandata validate {exc.file} checks it)"
    return ""


def message(exc: BaseException, verb: str | None = None) -> str:
    """The one-line message of a user-facing error (file, what, why, what to do)."""
    from grandata.io.atomic import plain_write_error

    if isinstance(exc, OSError) and exc.errno in (errno.ENOSPC, errno.EACCES, errno.EPERM,
                                                  errno.EROFS, getattr(errno, "EDQUOT", -1)):
        plain = plain_write_error(exc, exc.filename or ".")
        if plain is not None and plain is not exc:
            exc = plain
    if isinstance(exc, KeyError) and exc.args:
        text = str(exc.args[0])
    elif isinstance(exc, OSError) and exc.strerror and exc.filename and \
            type(exc).__str__ is OSError.__str__:
        text = f"{exc.filename}: {exc.strerror}"
    else:
        text = str(exc) or type(exc).__name__
    text = _one_line(text)
    hint = _hint(exc, text, verb)
    return f"{text}; {hint}" if hint else text


def report(verb: str, exc: BaseException) -> int:
    """Print the user-facing error ``exc`` of ``grandata VERB``; return exit code 1."""
    print(f"grandata {verb}: error: {message(exc, verb)}", file=sys.stderr, flush=True)
    return EXIT_USER


def _bug(verb: str, exc: BaseException) -> int:
    where = ""
    tb = exc.__traceback__
    while tb is not None and tb.tb_next is not None:
        tb = tb.tb_next
    if tb is not None:
        code = tb.tb_frame.f_code
        where = f" (in {code.co_name}, {os.path.basename(code.co_filename)}:{tb.tb_lineno})"
    print(f"grandata {verb}: internal error (a bug in grandata): {type(exc).__name__}: "
          f"{_one_line(str(exc))}{where}; rerun with --debug for the traceback",
          file=sys.stderr, flush=True)
    return EXIT_BUG


def _notes(verb: str, quiet: bool) -> Callable[..., None]:
    def show(msg: Any, category: type, filename: str, lineno: int, file: Any = None,
             line: Any = None) -> None:
        if not quiet:
            print(f"grandata {verb}: note: {_one_line(str(msg))}", file=sys.stderr, flush=True)
    return show


def guard(verb: str, run: Callable[[Any], int], args: Any, *, debug: bool = False) -> int:
    """Run a verb's ``run(args)``: the exit code, with every error reported as above."""
    import signal
    import threading

    main = threading.current_thread() is threading.main_thread()
    _TERMINATED[0] = False
    old = signal.signal(signal.SIGTERM, _on_sigterm) if main else None
    try:
        return _guarded(verb, run, args, debug)
    finally:
        if main and old is not None:
            signal.signal(signal.SIGTERM, old)


def _guarded(verb: str, run: Callable[[Any], int], args: Any, debug: bool) -> int:
    with warnings.catch_warnings():
        if not debug:
            warnings.showwarning = _notes(verb, bool(getattr(args, "quiet", False)))
        try:
            rc = int(run(args) or 0)
            return EXIT_TERMINATED if rc == EXIT_INTERRUPTED and _TERMINATED[0] else rc
        except KeyboardInterrupt as exc:
            if debug:
                raise
            term = isinstance(exc, Terminated)
            print(f"grandata {verb}: {'terminated (SIGTERM)' if term else 'interrupted'}",
                  file=sys.stderr, flush=True)
            return EXIT_TERMINATED if term else EXIT_INTERRUPTED
        except SystemExit:
            raise
        except Exception as exc:  # the one place that reports every error
            if debug:
                raise
            if is_user_error(exc):
                return report(verb, exc)
            return _bug(verb, exc)


def user_errors(verb: str) -> Callable[[Callable[..., int]], Callable[..., int]]:
    """Decorate a verb's ``run`` for callers that bypass :func:`grandata.cli.main` (tests
    calling ``grandata.cli.<verb>.run(args)``): the same reporting as :func:`guard`."""
    def wrap(fn: Callable[..., int]) -> Callable[..., int]:
        @functools.wraps(fn)
        def run(args: Any) -> int:
            if getattr(args, "_guarded", False):
                return fn(args)
            return guard(verb, fn, args, debug=bool(getattr(args, "debug", False)))
        return run
    return wrap
