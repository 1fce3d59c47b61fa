"""Slip events: offline slips, online detection and the paper's analysis (secs. II.C.1, III).

* :func:`offline_slips` — the offline rule on the wall velocity (reference slips);
* :func:`online_events`, :class:`StreamingDetector` — the threshold rule on an NME;
* :func:`scan_thresholds` — the detector over a grid of thresholds, with :math:`T_e^c`;
* :func:`analyze` — the whole analysis of an NME dataset, as an :class:`EventAnalysis`
  (tidy tables, and :meth:`EventAnalysis.to_dataset` for EVENTS.nc).
"""
from __future__ import annotations

from .analysis import (
    CLASSES,
    PAPER_TE_C,
    EventAnalysis,
    ThresholdScan,
    advance_notice,
    advance_ratio,
    aftershock_adjusted_counts,
    analyze,
    classify_events,
    critical_threshold,
    cross_detection,
    detection_rates,
    first_overlap,
    local_changes,
    match_events,
    max_detection_threshold,
    median_advance_notice,
    micro_slips,
    overlaps,
    scan_thresholds,
    strip_events,
    threshold_grid,
    velocity_at_detection,
)
from .offline import offline_slips, slip_displacement
from .online import DEFAULT_BURN_IN, DEFAULT_M, StreamingDetector, online_events

__all__ = [
    "CLASSES",
    "DEFAULT_BURN_IN",
    "DEFAULT_M",
    "PAPER_TE_C",
    "EventAnalysis",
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
