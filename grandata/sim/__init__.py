"""grandata.sim: the paper's sheared granular layer (sec. II.A) on LAMMPS.

* :func:`load_scene` / :class:`Scene` — TOML scene files (``grandata/scenes/*.toml``);
* :func:`simulate` — build the LAMMPS set-up, prepare (or reuse) the pre-sheared state,
  record frames through numpy and stream them into a raw netCDF run; ``resume=True``
  continues an interrupted run;
* :func:`prepare_state` — the compressed, relaxed, pre-sheared state (cached);
* :func:`plot_wall_x` — the top wall's x against time with the slips marked;
* :mod:`grandata.sim.contact` — the contact model and its calibration;
* :func:`grandata.io.lammps_dump.ingest_lammps` reads runs made with LAMMPS directly;
* :func:`lammps` / :mod:`grandata.sim.lmp` — LAMMPS' own Python module for your scripts
  (``from lammps import lammps`` alone fails in a venv: libmpi is not found).

Where things are kept: prepared states in the user cache (``$GRANDATA_CACHE``, else
``$XDG_CACHE_HOME/grandata``, else ``~/.cache/grandata``; ``states/<scene>-<key>.restart``),
checkpoints of an unfinished run beside it (``RUN.nc.lammps/``), frames of an unfinished
run in the writer's ``RUN.nc.parts/``.
"""
from __future__ import annotations


__all__ = ["Scene", "SceneError", "load_scene", "simulate", "prepare_state",
           "SimulationError", "plot_wall_x", "PREPARATION_VERSION", "lammps"]


def lammps(*args, **kwargs):
    """A LAMMPS instance for your own script (``lammps.lammps(*args, **kwargs)``), with
    ``libmpi`` loaded first so that the ``lammps[mpi]`` wheel imports
    (:mod:`grandata.sim.lmp`)."""
    from grandata.sim.engine import load_lammps

    return load_lammps().lammps(*args, **kwargs)


def __getattr__(name: str):  # lazy: importing grandata.sim must not load LAMMPS (nor scipy)
    if name in ("Scene", "SceneError", "load_scene", "PREPARATION_VERSION"):
        from grandata.sim import scene

        return getattr(scene, name)
    if name in ("simulate", "prepare_state", "SimulationError"):
        from grandata.sim import driver

        return getattr(driver, name)
    if name == "plot_wall_x":
        from grandata.sim.figures import plot_wall_x

        return plot_wall_x
    raise AttributeError(f"module 'grandata.sim' has no attribute {name!r}")
