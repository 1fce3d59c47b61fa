"""Loading the LAMMPS engine through its Python module.

The ``lammps`` wheel from PyPI (``pip install "lammps[mpi]"``) links against the MPICH that
the ``mpich`` wheel installs into ``<prefix>/lib``, but that folder is not on the dynamic
loader's search path, so ``from lammps import lammps`` fails with
``OSError: libmpi.so.12: cannot open shared object file``. :func:`load_lammps` loads
``libmpi`` first with :data:`ctypes.RTLD_GLOBAL` (the fix measured in DESIGN.md) and then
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
           "INSTALL_HINT"]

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
        import lammps  # noqa: PLC0415 - the import must follow the libmpi load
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
    args = ["-nocite", "-log", log if log else "none"]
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
