"""LAMMPS' own Python module for your scripts, importable in grandata's environment.

``from lammps import lammps`` fails in a fresh venv (``libmpi.so.12: cannot open shared
object file``: the ``mpich`` wheel's library folder is not on the loader's path). Import it
through grandata instead, which loads ``libmpi`` first (:func:`grandata.sim.engine.load_lammps`)::

    from grandata.sim.lmp import lammps          # LAMMPS' own class, unchanged
    lmp = lammps(cmdargs=["-log", "none"])
    lmp.file("in.chute")

or ``grandata.sim.lammps(cmdargs=[...])`` for an instance in one call. After either, a plain
``import lammps`` works too in the same process. The module is LAMMPS', as installed by
``pip install "lammps[mpi]"``; grandata adds nothing to it.
"""
from __future__ import annotations

from grandata.sim.engine import load_lammps

module = load_lammps()
#: LAMMPS' ``lammps`` class (``lammps.lammps``)
lammps = module.lammps

__all__ = ["lammps", "module"]
