"""Slip events: offline slips, online detection and the paper's analysis (secs. II.C.1, III).

* :func:`offline_slips` — the offline rule on the wall velocity (reference slips);
* :func:`online_events`, :class:`StreamingDetector` — the threshold rule on an NME;
* :func:`scan_thresholds` — the detector over a grid of thresholds, with :math:`T_e^c`;
* :func:`analyze` — the whole analysis of an NME dataset, as an :class:`EventAnalysis`
  (tidy tables, :meth:`EventAnalysis.sel` by measure and path, and
  :meth:`EventAnalysis.to_datatree` for EVENTS.nc), with the parameters of one
  :class:`EventParams` (a scene's ``[events]`` table).

One module per job: ``scan`` (threshold scans), ``matching`` (overlaps), ``rates`` (counts,
rates, advance notice), ``classes``, ``results`` (EventAnalysis, EVENTS.nc), ``analysis``
(:func:`analyze`), ``params``; the offline rule itself is :mod:`grandata.regime`.
"""
from __future__ import annotations

from grandata.lazy import attach

#: public name -> the module that defines it (loaded on first use, PEP 562 / SPEC 1:
#: importing the package, or one light module of it, loads none of the others)
_WHERE: dict[str, str] = {
    "offline_slips": "grandata.regime",
    "slip_displacement": "grandata.regime",
    "analyze": ".analysis",
    "CLASSES": ".classes",
    "classify_events": ".classes",
    "local_changes": ".classes",
    "micro_slips": ".classes",
    "cross_detection": ".matching",
    "first_overlap": ".matching",
    "match_events": ".matching",
    "overlaps": ".matching",
    "DEFAULT_BURN_IN": ".online",
    "DEFAULT_M": ".online",
    "StreamingDetector": ".online",
    "online_events": ".online",
    "PAPER_TE_C": ".params",
    "EventParams": ".params",
    "advance_notice": ".rates",
    "advance_ratio": ".rates",
    "aftershock_adjusted_counts": ".rates",
    "detection_rates": ".rates",
    "max_detection_threshold": ".rates",
    "median_advance_notice": ".rates",
    "velocity_at_detection": ".rates",
    "EventAnalysis": ".results",
    "KeyResults": ".results",
    "strip_events": ".results",
    "ThresholdScan": ".scan",
    "critical_threshold": ".scan",
    "scan_thresholds": ".scan",
    "threshold_grid": ".scan",
}

__all__ = [
    "CLASSES",
    "DEFAULT_BURN_IN",
    "DEFAULT_M",
    "PAPER_TE_C",
    "EventAnalysis",
    "EventParams",
    "KeyResults",
    "StreamingDetector",
    "ThresholdScan",
    "advance_notice",
    "advance_ratio",
    "aftershock_adjusted_counts",
    "analyze",
    "classify_events",
    "critical_threshold",
    "cross_detection",
    "detection_rates",
    "first_overlap",
    "local_changes",
    "match_events",
    "max_detection_threshold",
    "median_advance_notice",
    "micro_slips",
    "offline_slips",
    "online_events",
    "overlaps",
    "scan_thresholds",
    "slip_displacement",
    "strip_events",
    "threshold_grid",
    "velocity_at_detection",
]


__getattr__, __dir__ = attach(__name__, _WHERE)
