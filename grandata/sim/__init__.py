"""grandata.sim: the paper's sheared granular layer (sec. II.A) on LAMMPS.

* :func:`load_scene` / :class:`Scene` — TOML scene files (``grandata/scenes/*.toml``);
* :func:`simulate` — build the LAMMPS set-up, prepare (or reuse) the pre-sheared state,
  record frames through numpy and stream them into a raw netCDF run; ``resume=True``
  continues an interrupted run;
* :func:`prepare_state` — the compressed, relaxed, pre-sheared state (cached);
* :mod:`grandata.sim.contact` — the contact model and its calibration.
"""
from __future__ import annotations

#: bump when the preparation protocol changes, to invalidate cached prepared states
PREPARATION_VERSION = 1

from grandata.sim.scene import Scene, SceneError, load_scene  # noqa: E402

__all__ = ["Scene", "SceneError", "load_scene", "simulate", "prepare_state",
           "SimulationError", "PREPARATION_VERSION"]


def __getattr__(name: str):  # lazy: importing grandata.sim must not load LAMMPS
    if name in ("simulate", "prepare_state", "SimulationError"):
        from grandata.sim import driver

        return getattr(driver, name)
    raise AttributeError(f"module 'grandata.sim' has no attribute {name!r}")
