"""Live early warning: the analysis of a run while LAMMPS computes it.

* :class:`LiveAnalysis` (:mod:`.analysis`) -- measures, NME and warnings, one frame at a time;
* :mod:`.writer` -- the recorder's writer of a live run (storage policy, checkpoints,
  outputs) and :func:`open_live` for the streamed values of a run, finished or not;
* :mod:`.api` -- :func:`live_config` (from a scene), :func:`run` (callback),
  :func:`warnings` (iterator), :func:`watch` (follow a run started elsewhere).
"""
from __future__ import annotations

from .analysis import LiveAnalysis, LiveWarning, calibration_length
from .api import live_config, needs_live, run, warnings, watch
from .writer import LiveConfig, live_paths, open_live

__all__ = ["LiveAnalysis", "LiveWarning", "LiveConfig", "calibration_length", "live_config",
           "live_paths", "needs_live", "open_live", "run", "warnings", "watch"]
