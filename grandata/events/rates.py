r"""Counts, rates and advance notice of a threshold scan against the offline slips.

Aftershock-adjusted counts (sec. III.A, fig. 7b), true and false positive rates (sec. III.B,
fig. 9), :math:`T_e^m` (figs. 10-11), advance notice and :math:`r_a` (sec. III.C, fig. 12)
and :math:`|v_x|` at detection (fig. 13). Quantities defined only for
:math:`T_e \ge T_e^c` (aftershock-adjusted counts and false positive rates) are NaN below
:math:`T_e^c`; ratios with an empty denominator and medians over no event are NaN. Those
are the only NaN in the results.
"""
from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd

from grandata.regime.tables import as_series, check_table

from .matching import scan_detections
from .scan import ThresholdScan

__all__ = ["aftershock_adjusted_counts", "detection_rates", "max_detection_threshold",
           "advance_notice", "median_advance_notice", "advance_ratio", "velocity_at_detection",
           "event_peak", "nan_stats"]


def _baseline(scan: ThresholdScan, baseline: pd.DataFrame | None) -> tuple[pd.DataFrame, float]:
    if baseline is None:
        return scan.critical_events(), scan.Te_c
    Te = baseline.attrs.get("T_e")
    if Te is None:
        raise ValueError("baseline: the table has no 'T_e' attr; pass events from online_events or a scan")
    return baseline, float(Te)


def _groups(scan: ThresholdScan, ev_grp: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Aftershock groups: consecutive events of one threshold that share their first
    overlapping baseline event (sorted tables make a group's members contiguous); an
    event overlapping no baseline event is a group of its own. Returns (group id of each
    scan event, threshold index of each group)."""
    ti = scan.te_index
    n = ti.size
    if n == 0:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    new = np.ones(n, bool)
    new[1:] = (ti[1:] != ti[:-1]) | (ev_grp[1:] != ev_grp[:-1]) | (ev_grp[1:] < 0)
    return np.cumsum(new) - 1, ti[new]


def aftershock_adjusted_counts(scan: ThresholdScan, baseline: pd.DataFrame | None = None) -> np.ndarray:
    r"""Aftershock-adjusted event counts (paper, sec. III.A, fig. 7b).

    At each :math:`T_e \ge T_e^c`, events that fall in one event detected at
    :math:`T_e^c` are counted once ("the number of events detected at :math:`T_e^c` that
    are still detectable at :math:`T_e`"). Each event at :math:`T_e` is assigned to the
    first :math:`T_e^c` event it overlaps; the count is the number of distinct assigned
    :math:`T_e^c` events, plus the events at :math:`T_e` that overlap none (for
    completeness: zero unless NaN gaps break the nesting of events across thresholds).

    Parameters
    ----------
    scan
        Threshold scan.
    baseline
        Events at :math:`T_e^c` (default: the scan's own peak); must carry its threshold
        in ``attrs["T_e"]`` (as tables from this package do).

    Returns
    -------
    ndarray of float
        Per threshold; NaN for :math:`T_e < T_e^c`, where the adjustment is undefined.
    """
    base, Te_c = _baseline(scan, baseline)
    ev_grp, _ = scan_detections(scan, base, "baseline")
    _, g_k = _groups(scan, ev_grp)
    out = np.bincount(g_k, minlength=scan.thresholds.size).astype(float)
    out[scan.thresholds < Te_c] = np.nan
    return out


def detection_rates(
    scan: ThresholdScan,
    slips: pd.DataFrame,
    baseline: pd.DataFrame | None = None,
) -> pd.DataFrame:
    r"""True and false positive rates against the offline slips (paper, sec. III.B, fig. 9).

    * :math:`r_{tp}(T_e)` = (slips matched by some event at :math:`T_e`) / (all slips);
    * :math:`r_{fp}(T_e)` = (events at :math:`T_e` matching no slip) / (events at
      :math:`T_e`);
    * adjusted :math:`r_{fp}` (aftershocks removed): the events at :math:`T_e` that fall
      in one :math:`T_e^c` event form one group (as in
      :func:`aftershock_adjusted_counts`); a group is a false positive when none of its
      events matches a slip; the rate is false groups / groups (NaN for
      :math:`T_e < T_e^c`).

    Returns
    -------
    pandas.DataFrame
        Indexed by threshold: ``count``, ``count_adj``, ``r_tp``, ``r_fp``, ``r_fp_adj``.
    """
    base, Te_c = _baseline(scan, baseline)
    K = scan.thresholds.size
    ti = scan.te_index
    ev_slip, slip_det = scan_detections(scan, slips, "slips")
    ev_grp, _ = scan_detections(scan, base, "baseline")
    counts = scan.counts.astype(float)
    n_slips = len(slips)
    with np.errstate(invalid="ignore", divide="ignore"):
        r_tp = (slip_det >= 0).sum(axis=0) / n_slips if n_slips else np.full(K, np.nan)
        fp = np.bincount(ti, weights=(ev_slip < 0).astype(float), minlength=K)
        r_fp = np.where(counts > 0, fp / np.where(counts > 0, counts, 1), np.nan)
    gid, g_k = _groups(scan, ev_grp)
    g_tp = np.zeros(g_k.size, bool)
    np.logical_or.at(g_tp, gid, ev_slip >= 0)
    groups = np.bincount(g_k, minlength=K).astype(float)
    g_fp = np.bincount(g_k, weights=(~g_tp).astype(float), minlength=K)
    with np.errstate(invalid="ignore", divide="ignore"):
        r_fp_adj = np.where(groups > 0, g_fp / np.where(groups > 0, groups, 1), np.nan)
    below = scan.thresholds < Te_c
    r_fp_adj[below] = np.nan
    groups[below] = np.nan
    return pd.DataFrame(
        {"count": scan.counts, "count_adj": groups, "r_tp": r_tp, "r_fp": r_fp, "r_fp_adj": r_fp_adj},
        index=pd.Index(scan.thresholds, name="T_e"),
    )


def max_detection_threshold(events: pd.DataFrame, scan: ThresholdScan) -> np.ndarray:
    r""":math:`T_e^m` of each event: the largest grid threshold at which some event of the
    scan still matches it (paper, sec. III.B, figs. 10-11).

    For an event detected at :math:`T_e^c` this is the largest grid value not above the
    event's peak :math:`\max|e_t|` (see ``nme_peak`` in :func:`analyze`), up to the grid
    resolution. NaN for an event matched at no threshold of the grid.
    """
    _, det = scan_detections(scan, events, "events")
    hit = det >= 0
    idx = np.where(hit.any(axis=1), scan.thresholds.size - 1 - np.argmax(hit[:, ::-1], axis=1), -1)
    return np.where(idx >= 0, scan.thresholds[np.maximum(idx, 0)], np.nan)


def event_peak(abs_e: np.ndarray, events: pd.DataFrame, burn_in: int) -> np.ndarray:
    """Largest :math:`|e_t|` during each event (samples before ``burn_in`` ignored); NaN if none."""
    s, e = check_table(events, "events")
    if s.size == 0:
        return np.empty(0)
    a = abs_e.copy()
    a[:burn_in] = np.nan
    a = np.where(np.isnan(a), -np.inf, a)
    # reduceat over [s, e]: add a sentinel so that e + 1 is a valid index
    idx = np.empty(2 * s.size, np.int64)
    idx[0::2] = s
    idx[1::2] = e + 1
    a = np.append(a, -np.inf)
    peak = np.maximum.reduceat(a, idx)[0::2]
    return np.where(np.isfinite(peak), peak, np.nan)


def _detection_start(scan: ThresholdScan, det: np.ndarray) -> np.ndarray:
    """Start sample of the detecting event (0 where ``det`` is -1)."""
    if scan.start.size == 0:
        return np.zeros(det.shape, np.int64)
    return np.where(det >= 0, scan.start[np.maximum(det, 0)], 0)


def advance_notice(scan: ThresholdScan, slips: pd.DataFrame) -> np.ndarray:
    r"""Advance notice :math:`t_a(T_e) = t_0 - t_0'(T_e)` of every slip (paper, sec. III.C).

    :math:`t_0` is the slip's offline start, :math:`t_0'(T_e)` the start of the earliest
    event at :math:`T_e` that matches it. :math:`t_a > 0` means the online detector
    warned *before* the offline start (early warning); :math:`t_a < 0`, after.

    Returns
    -------
    ndarray of float, shape (n_slips, K)
        In samples (:math:`\delta t`); NaN where the slip is not detected at that threshold.
    """
    s0, _ = check_table(slips, "slips")
    _, det = scan_detections(scan, slips, "slips")
    t0p = _detection_start(scan, det)
    return np.where(det >= 0, (s0[:, None] - t0p).astype(float), np.nan)


def median_advance_notice(t_a: np.ndarray) -> np.ndarray:
    r"""Median advance notice :math:`\langle t_a\rangle(T_e)` over the slips detected at each
    threshold (paper, sec. III.C, fig. 12a); NaN where no slip is detected."""
    t_a = np.asarray(t_a, dtype=float)
    out = np.full(t_a.shape[1], np.nan)
    ok = np.isfinite(t_a).any(axis=0)
    if ok.any():
        out[ok] = np.nanmedian(t_a[:, ok], axis=0)
    return out


def advance_ratio(t_a: np.ndarray) -> np.ndarray:
    r""":math:`r_a(T_e)`: slips detected in advance (:math:`t_a > 0`) over all slips
    (paper, sec. III.C, fig. 12b); NaN when there are no slips."""
    t_a = np.asarray(t_a, dtype=float)
    if t_a.shape[0] == 0:
        return np.full(t_a.shape[1], np.nan)
    with np.errstate(invalid="ignore"):
        return (t_a > 0).sum(axis=0) / t_a.shape[0]


def velocity_at_detection(scan: ThresholdScan, slips: pd.DataFrame, v_x: Any) -> np.ndarray:
    r""":math:`|v_x|` at the online detection time :math:`t_0'(T_e)` of every slip (paper,
    sec. III.C, fig. 13).

    Returns
    -------
    ndarray of float, shape (n_slips, K)
        NaN where the slip is not detected at that threshold.
    """
    v, _, _ = as_series(v_x, "v_x", allow_nan=False)
    if v.size != scan.abs_e.size:
        raise ValueError(f"v_x: length {v.size} differs from the NME's {scan.abs_e.size}")
    _, det = scan_detections(scan, slips, "slips")
    t0p = _detection_start(scan, det)
    return np.where(det >= 0, np.abs(v)[t0p], np.nan)


def nan_stats(x: np.ndarray) -> dict[str, np.ndarray]:
    """Per column of ``x`` (slips x thresholds): median, std, quartiles over finite values."""
    K = x.shape[1]
    out = {k: np.full(K, np.nan) for k in ("median", "std", "q25", "q75")}
    ok = np.isfinite(x).any(axis=0)
    if ok.any():
        y = x[:, ok]
        out["median"][ok] = np.nanmedian(y, axis=0)
        out["std"][ok] = np.nanstd(y, axis=0)
        out["q25"][ok] = np.nanquantile(y, 0.25, axis=0)
        out["q75"][ok] = np.nanquantile(y, 0.75, axis=0)
    return out
