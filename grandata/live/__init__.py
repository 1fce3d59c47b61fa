"""Live early warning: the analysis of a run while LAMMPS computes it.

* :class:`LiveAnalysis` (:mod:`.analysis`) -- measures, NME and warnings, one frame at a time;
* :mod:`.writer` -- the recorder's writer of a live run (storage policy, checkpoints,
  outputs) and :func:`open_live` for the streamed values of a run, finished or not;
* :mod:`.api` -- :func:`live_config` (from a scene's :class:`grandata.config.Config`, which
  types the ``[live]`` table), :func:`run` (callback), :func:`warnings` (iterator),
  :func:`watch` (follow a run started elsewhere);
* :mod:`.fused` -- the fused warning of ``[live] fused_model`` (its score per output, its
  warnings, the model file's checks).

The names are loaded on first use, so that ``import grandata.live`` (or building a
:class:`LiveConfig`) imports neither dask nor the measures.
"""
from __future__ import annotations

import importlib
from typing import Any

_WHERE = {
    "LiveAnalysis": "analysis", "LiveWarning": "analysis", "calibration_length": "analysis",
    "live_config": "api", "needs_live": "api", "run": "api", "warnings": "api", "watch": "api",
    "LiveConfig": "writer", "live_paths": "writer", "open_live": "writer",
}

__all__ = sorted(_WHERE)


def __getattr__(name: str) -> Any:
    if name in _WHERE:
        return getattr(importlib.import_module(f".{_WHERE[name]}", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
