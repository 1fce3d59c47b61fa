"""Parameter sweeps: a grid of scenes simulated and analysed on a cluster, one tidy result.

The paper finds its stick-slip regime "by experimenting" with the pressure p and the
spring's speed v_spring; :func:`sweep` does the experiments::

    ds = grandata.sweep.sweep("demo", "sweep_out",
                              {"loading.pressure": [0.01, 0.02, 0.04],
                               "loading.v_spring": [7.5e-4, 1.5e-3, 3e-3]},
                              frames=10_000, scheduler="local", workers=2)
    grandata.sweep.plot_sweep(ds)          # the stick-slip map over (p, v_spring)

(``grandata sweep demo --vary loading.pressure=0.01,0.02,0.04 --vary
v_spring=7.5e-4,1.5e-3,3e-3 -o sweep_out``). One task per grid point runs the scene's
simulation, measures, models and events (:func:`grandata.pipeline.run`) on a worker; a
point done is never redone and a killed sweep resumes point by point
(:mod:`grandata.sweep.run`). The result, ``sweep.nc``, has one dimension per varied key:
slip rate, mean and spread of slip size and duration, the stick regime's share and
frequencies, T_e^c and the median advance notice per measure and model path
(:mod:`grandata.sweep.summary`).
"""
from __future__ import annotations

from .figure import plot_sweep
from .grid import Axis, GridPoint, dump_toml, grid_points, parse_vary
from .run import SWEEP_FILES, PointTask, run_point, sweep
from .summary import REGIMES, summarize_point, sweep_dataset

__all__ = ["sweep", "plot_sweep", "run_point", "PointTask", "summarize_point", "sweep_dataset",
           "parse_vary", "grid_points", "Axis", "GridPoint", "dump_toml", "REGIMES",
           "SWEEP_FILES"]
