"""The regime of a run: its offline slips and the stick windows between them.

The offline rule of the paper (sec. II.C.1) finds the slips of a run from the top-wall
velocity alone; the stick windows are the stretches between them. Both are the reference
that the other stages share: the statsmodels path fits its variances on the stick windows,
the events analysis judges the online detectors against the slips, the report computes the
model diagnostics over the stick windows, and the simulation's figure marks the slips. They
take plain arrays, so they apply to runs that grandata did not simulate.

* :func:`offline_slips`, :func:`slip_displacement` -- the offline rule (reference slips);
* :func:`stick_windows` -- the half-open intervals between offline slips;
* :class:`StickWindows` -- those windows with the rule that found them, stored in NME.nc
  and read back by every later stage;
* :func:`stick_spectrum`, :func:`stick_frequency`, :func:`stick_quantile` -- what the layer
  does in its stick regime (used to calibrate the paper scene);
* :func:`layer_observables`, :func:`stick_line`, :func:`observable_noise`
  (:mod:`grandata.regime.layer`) -- the layer's interval-free observables (its stick line,
  its slip cycle in stick periods) and their sampling noise;
* :mod:`grandata.regime.tables` -- event tables and the input checks of every detector.
"""
from __future__ import annotations

from grandata.lazy import attach

#: public name -> the module that defines it (loaded on first use, PEP 562 / SPEC 1:
#: importing the package, or one light module of it, loads none of the others)
_WHERE: dict[str, str] = {
    "DEFAULT_V_L": ".offline",
    "DEFAULT_V_S": ".offline",
    "DEFAULT_WINDOW": ".offline",
    "offline_slips": ".offline",
    "slip_displacement": ".offline",
    "INTERVAL_FREE": ".layer",
    "StickLine": ".layer",
    "layer_observables": ".layer",
    "observable_noise": ".layer",
    "slip_cycle": ".layer",
    "stick_line": ".layer",
    "stick_lines": ".layer",
    "STICK_DIM": ".stick",
    "STICK_VARIABLES": ".stick",
    "StickWindows": ".stick",
    "DEFAULT_BANDS": ".windows",
    "StickFrequency": ".windows",
    "segment_periodograms": ".windows",
    "spectral_line": ".windows",
    "stick_frequency": ".windows",
    "stick_mask": ".windows",
    "stick_quantile": ".windows",
    "stick_spectrum": ".windows",
    "stick_windows": ".windows",
}

__all__ = ["StickWindows", "STICK_DIM", "STICK_VARIABLES", "offline_slips", "slip_displacement", "stick_windows", "stick_mask",
           "stick_spectrum", "stick_frequency", "stick_quantile", "StickFrequency",
           "DEFAULT_BANDS", "segment_periodograms", "spectral_line", "StickLine", "stick_line",
           "stick_lines", "slip_cycle", "layer_observables", "observable_noise", "INTERVAL_FREE", "DEFAULT_V_L", "DEFAULT_V_S", "DEFAULT_WINDOW"]


__getattr__, __dir__ = attach(__name__, _WHERE)
