"""Loading the LAMMPS engine through its Python module.

The ``lammps`` wheel from PyPI (``pip install "lammps[mpi]"``) links against the MPICH that
the ``mpich`` wheel installs into ``<prefix>/lib``, but that folder is not on the dynamic
loader's search path, so ``from lammps import lammps`` fails with
``OSError: libmpi.so.12: cannot open shared object file``. :func:`load_lammps` loads
``libmpi`` first with :data:`ctypes.RTLD_GLOBAL` (the fix of docs/design.md, "Simulation"; tests/cli/test_cli_conventions.py checks it in a fresh interpreter) and then
imports the module; :func:`new_instance` returns a quiet LAMMPS instance (no log file, no
screen output) whose errors surface as Python exceptions.
"""
from __future__ import annotations

import ctypes
import glob
import os
import sys
from functools import lru_cache
from typing import Any

__all__ = ["LammpsNotAvailable", "load_lammps", "new_instance", "lammps_version",
           "INSTALL_HINT", "lammps_path"]

INSTALL_HINT = (
    'install the LAMMPS Python module with MPI support into this environment: '
    'pip install "lammps[mpi]"  (the plain "lammps" wheel lacks libmpi and cannot be '
    "imported); grandata needs its GRANULAR package (pair_style granular)"
)


class LammpsNotAvailable(ImportError):
    """The LAMMPS Python module cannot be imported or lacks what grandata needs."""


def _libmpi_candidates() -> list[str]:
    """Paths where the ``mpich`` wheel (or the system) may keep ``libmpi.so.12``."""
    prefixes = [sys.prefix, sys.base_prefix, os.path.dirname(os.path.dirname(sys.executable))]
    out: list[str] = []
    for pre in dict.fromkeys(prefixes):
        out += sorted(glob.glob(os.path.join(pre, "lib", "libmpi.so*")))
    return out


@lru_cache(maxsize=1)
def load_lammps() -> Any:
    """Import and return the ``lammps`` Python module, loading ``libmpi`` first.

    Returns
    -------
    module
        The imported :mod:`lammps` module.

    Raises
    ------
    LammpsNotAvailable
        If the module cannot be imported or was built without the GRANULAR package; the
        message says how to install it.
    """
    for lib in _libmpi_candidates():
        try:
            ctypes.CDLL(lib, mode=ctypes.RTLD_GLOBAL)
            break
        except OSError:
            continue
    try:
        import lammps
    except (ImportError, OSError) as exc:
        raise LammpsNotAvailable(f"the LAMMPS Python module cannot be imported ({exc}); "
                                 f"{INSTALL_HINT}") from exc
    return lammps


def new_instance(*, log: str | None = None, screen: bool = False) -> Any:
    """Create a LAMMPS instance for grandata (serial, quiet, exceptions on errors).

    Parameters
    ----------
    log
        Path of the LAMMPS log file, or None for no log.
    screen
        Echo LAMMPS output to the terminal.

    Returns
    -------
    lammps.lammps
        The instance. Close it with ``lmp.close()`` when done.

    Raises
    ------
    LammpsNotAvailable
        If LAMMPS is not importable, or has no ``pair_style granular``.
    """
    mod = load_lammps()
    args = ["-nocite", "-log", lammps_path(log, quote=False) if log else "none"]
    if not screen:
        args += ["-screen", "none"]
    lmp = mod.lammps(cmdargs=args)
    if not lmp.has_style("pair", "granular"):
        lmp.close()
        raise LammpsNotAvailable("this LAMMPS build has no 'pair_style granular' (GRANULAR "
                                 f"package); {INSTALL_HINT}")
    return lmp


@lru_cache(maxsize=1)
def lammps_version() -> str:
    """The LAMMPS version string, e.g. ``"LAMMPS 20250722"`` (used in ``source`` attrs)."""
    lmp = new_instance()
    try:
        return f"LAMMPS {lmp.version()}"
    finally:
        lmp.close()


# ---------------------------------------------------------------------- paths
_ALIASES: dict[str, str] = {}  # real path -> its ASCII alias (a symlink)


def _alias_dir() -> str:
    """A private folder with an ASCII name for the aliases of this process's paths."""
    import atexit
    import shutil
    import tempfile

    if "" in _ALIASES:
        return _ALIASES[""]
    for base in (tempfile.gettempdir(), "/tmp", "/dev/shm", "/var/tmp"):
        if base.isascii() and os.path.isdir(base) and not set(base) & set("'\"$#\n"):
            try:
                folder = tempfile.mkdtemp(prefix="grandata-lammps-", dir=base)
            except OSError:
                continue
            atexit.register(shutil.rmtree, folder, ignore_errors=True)
            _ALIASES[""] = folder
            return folder
    raise OSError("LAMMPS can only open files whose paths are plain ASCII, and no "
                  "ASCII-named temporary folder is writable here for an alias (set TMPDIR to "
                  "one, e.g. TMPDIR=/tmp)")


def lammps_path(path: str | os.PathLike, *, quote: bool = True) -> str:
    """A path as one argument of a LAMMPS command: the one way grandata passes paths to it.

    LAMMPS splits its input lines at spaces, treats ``#`` as a comment and ``$`` as a
    variable unless they are quoted, and mangles non-ASCII bytes (``é`` reaches ``fopen``
    as a lone byte, "Cannot open restart file"). So:

    * a path that is not plain ASCII is replaced by an alias, a symbolic link with an ASCII
      name (in a private temporary folder of this process, removed at exit) pointing to it;
      a link to a file that does not exist yet works for writing too (the file is created
      where the link points);
    * the result is quoted (``quote=True``, for input commands): in double quotes, or
      single ones if it holds a double quote, or triple quotes if it holds both; a line
      break cannot be quoted and raises ``ValueError``. ``quote=False`` gives the bare
      path, for the command-line arguments of :func:`new_instance` (``-log``), which LAMMPS
      does not parse.

    Parameters
    ----------
    path
        Any path; it is made absolute.
    quote
        Quote it for an input command.

    Returns
    -------
    str
    """
    import hashlib

    s = os.path.abspath(os.fspath(path))
    if any(c in s for c in "\n\r\0"):
        raise ValueError(f"{s!r}: a path with a line break cannot be given to LAMMPS; "
                         f"rename the folder or write elsewhere")
    if not s.isascii():
        alias = _ALIASES.get(s)
        if alias is None:
            name = hashlib.sha256(s.encode("utf-8", "surrogateescape")).hexdigest()[:16]
            suffix = "".join(c for c in os.path.splitext(s)[1] if c.isascii() and c.isalnum())
            alias = os.path.join(_alias_dir(), name + (f".{suffix}" if suffix else ""))
            if not os.path.lexists(alias):
                os.symlink(s, alias)
            _ALIASES[s] = alias
        s = alias
    if not quote:
        return s
    if '"' not in s:
        return f'"{s}"'
    if "'" not in s:
        return f"'{s}'"
    if '"""' not in s and not s.endswith('"'):
        return f'"""{s}"""'
    raise ValueError(f"{s!r}: a path holding both kinds of quotes cannot be given to LAMMPS; "
                     f"rename it")
