"""The one place where the verbs turn user-facing errors into a message and an exit code.

A verb's ``run(args)`` is wrapped with :func:`user_errors`: an exception of one of
:data:`USER_ERRORS` (a bad scene, a missing file, an invalid dataset, an output that exists)
is printed as ``grandata VERB: error: MESSAGE`` on stderr and the verb exits 1; anything
else is a bug and propagates with its traceback. Extend :data:`USER_ERRORS` (or the
formatting in :func:`report`) here, once, for every verb.
"""
from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any

__all__ = ["USER_ERRORS", "user_errors", "report"]

#: exceptions that mean bad input, not a bug (SceneError, SchemaError, DumpError and
#: SimulationError are ValueErrors; FileExistsError and FileNotFoundError are OSErrors)
USER_ERRORS: tuple[type[BaseException], ...] = (ValueError, TypeError, KeyError, OSError)


def report(verb: str, exc: BaseException) -> int:
    """Print ``exc`` for the user of ``grandata VERB`` (:func:`grandata.cli.common.fail`);
    return the exit code (1)."""
    from grandata.cli.common import fail

    return fail(verb, exc.args[0] if isinstance(exc, KeyError) and exc.args else exc)


def user_errors(verb: str) -> Callable[[Callable[..., int]], Callable[..., int]]:
    """Decorate a verb's ``run``: user-facing errors become a message and exit code 1."""
    def wrap(fn: Callable[..., int]) -> Callable[..., int]:
        @functools.wraps(fn)
        def run(*args: Any, **kwargs: Any) -> int:
            try:
                return fn(*args, **kwargs)
            except USER_ERRORS as exc:
                return report(verb, exc)
        return run
    return wrap
