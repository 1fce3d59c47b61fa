"""Slip events: offline slips, online detection and the paper's analysis (secs. II.C.1, III).

* :func:`offline_slips` — the offline rule on the wall velocity (reference slips);
* :func:`online_events`, :class:`StreamingDetector` — the threshold rule on an NME;
* :func:`scan_thresholds` — the detector over a grid of thresholds, with :math:`T_e^c`;
* :func:`analyze` — the whole analysis of an NME dataset, as an :class:`EventAnalysis`
  (tidy tables, :meth:`EventAnalysis.sel` by measure and path, and
  :meth:`EventAnalysis.to_dataset` for EVENTS.nc), with the parameters of one
  :class:`EventParams` (a scene's ``[events]`` table).

One module per job: ``scan`` (threshold scans), ``matching`` (overlaps), ``rates`` (counts,
rates, advance notice), ``classes``, ``results`` (EventAnalysis, EVENTS.nc), ``analysis``
(:func:`analyze`), ``params``; the offline rule itself is :mod:`grandata.regime`.
"""
from __future__ import annotations

from grandata.regime import offline_slips, slip_displacement

from .analysis import analyze
from .classes import CLASSES, classify_events, local_changes, micro_slips
from .matching import cross_detection, first_overlap, match_events, overlaps
from .online import DEFAULT_BURN_IN, DEFAULT_M, StreamingDetector, online_events
from .params import PAPER_TE_C, EventParams
from .rates import (
    advance_notice,
    advance_ratio,
    aftershock_adjusted_counts,
    detection_rates,
    max_detection_threshold,
    median_advance_notice,
    velocity_at_detection,
)
from .results import EventAnalysis, KeyResults, strip_events
from .scan import ThresholdScan, critical_threshold, scan_thresholds, threshold_grid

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
