r"""The paper's event analysis (sec. III): threshold scans, matching, rates, advance notice.

Conventions used throughout (sample indices are in units of the output interval
:math:`\delta t`, as in the paper's figures):

* Event intervals ``[start, end]`` are inclusive. Two events *match* when their intervals
  share at least one sample: ``a.start <= b.end and b.start <= a.end`` (paper, sec. III.B:
  "matched if the time intervals over which they take place overlap"). Touching intervals
  (``a.end == b.start``) therefore match; adjacent ones (``a.end + 1 == b.start``) do not.
* A threshold scan runs the detector of :mod:`grandata.events.online` at every threshold
  of an increasing grid; :math:`T_e^c` is the grid value with the most events (the
  smallest such value if several tie). It is found per measure *and* per model path:
  the paper's values (0.1 for :math:`v_x` and :math:`f_{plr}`, 0.4 for W2B0,
  :data:`PAPER_TE_C`) belong to its discount filter with the IG(2, 1e-3) prior and are
  never carried over to the statsmodels path.
* Quantities defined only for :math:`T_e \ge T_e^c` (aftershock-adjusted counts and false
  positive rates) are NaN below :math:`T_e^c`; ratios with an empty denominator and
  medians over no event are NaN. Those are the only NaN in the results.
"""
from __future__ import annotations

import warnings
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

import numba
import numpy as np
import pandas as pd
import xarray as xr

from grandata import units as _units
from ._common import as_series, check_nonneg_int, check_positive, check_table, make_table
from .offline import offline_slips
from .online import DEFAULT_BURN_IN, DEFAULT_M, _events_from_exceedances, _exceedances, _nan_cumsum

__all__ = [
    "PAPER_TE_C",
    "CLASSES",
    "ThresholdScan",
    "EventAnalysis",
    "threshold_grid",
    "scan_thresholds",
    "critical_threshold",
    "first_overlap",
    "overlaps",
    "match_events",
    "aftershock_adjusted_counts",
    "detection_rates",
    "max_detection_threshold",
    "advance_notice",
    "median_advance_notice",
    "advance_ratio",
    "velocity_at_detection",
    "micro_slips",
    "local_changes",
    "classify_events",
    "cross_detection",
    "analyze",
    "strip_events",
]

#: The paper's peak thresholds (sec. III.A), valid for its discount-filter path only.
PAPER_TE_C: dict[str, float] = {"v_x": 0.1, "f_plr": 0.1, "w2b0": 0.4}

#: Event classes (sec. III.A): offline slip, micro-slip (v_x event matching no slip),
#: local change (w2b0 event matching no f_plr event), other (none of these).
CLASSES: tuple[str, ...] = ("slip", "micro-slip", "local change", "other")

Path = Literal["dlm", "uc"]


# --------------------------------------------------------------------------------------
# threshold grid and scan
# --------------------------------------------------------------------------------------


def threshold_grid(nme: Any, num: int = 200, burn_in: int = DEFAULT_BURN_IN) -> np.ndarray:
    r"""Default :math:`T_e` grid for a scan: ``num`` values geometrically spaced from the
    25th percentile to the maximum of the finite :math:`|e_t|` after burn-in.

    The lower end lies safely below the count peak: with independent exceedances of
    probability :math:`p`, the expected number of events is about
    :math:`n\,p(1-p)^{m+1}`, maximal at :math:`p = 1/(m+2)`, i.e. at the
    :math:`1 - 1/(m+2)` quantile of :math:`|e|` (>= the median for every ``m``). The
    upper end is the largest error, at which one event is still detected. The grid
    adapts to each NME's scale, so the statsmodels path (unit-variance errors) and the
    discount path (errors far below 1 in the stick regime) are both scanned properly.

    Parameters
    ----------
    nme
        Normalized model error.
    num
        Number of thresholds (>= 2).
    burn_in
        Samples ignored at the start.

    Returns
    -------
    ndarray
        Strictly increasing thresholds, all > 0.
    """
    e, _, _ = as_series(nme, "nme", allow_nan=True)
    num = check_nonneg_int(num, "num")
    if num < 2:
        raise ValueError(f"num: need at least 2 thresholds, got {num}")
    a = np.abs(e[burn_in:])
    a = a[np.isfinite(a) & (a > 0)]
    if a.size == 0:
        raise ValueError("nme: no finite, non-zero value after the burn-in; cannot build a T_e grid")
    lo, hi = float(np.quantile(a, 0.25)), float(a.max())
    if not hi > lo:
        lo = hi / 10.0
    return np.geomspace(lo, hi, num)


def _check_grid(T_e: Any) -> np.ndarray:
    th = np.atleast_1d(np.asarray(T_e, dtype=np.float64))
    if th.ndim != 1 or th.size == 0:
        raise ValueError("T_e: expected a non-empty 1-D grid of thresholds")
    if not np.isfinite(th).all() or (th <= 0).any():
        raise ValueError("T_e: thresholds must be finite and > 0")
    if th.size > 1 and not (np.diff(th) > 0).all():
        raise ValueError("T_e: thresholds must be strictly increasing")
    return np.ascontiguousarray(th)


@numba.njit(cache=True)
def _scan_kernel(abs_e: np.ndarray, thresholds: np.ndarray, m: int, burn_in: int):
    """Events at every threshold of an increasing grid, as CSR arrays: the events of
    threshold k are rows ptr[k]:ptr[k+1].

    The exceedances of T_k+1 are a subset of those of T_k, so the list of exceedance
    samples is computed once and filtered in place from one threshold to the next: the
    cost is the total number of exceedances over the grid, not K times the series length.
    """
    K = thresholds.shape[0]
    n = abs_e.shape[0]
    nan_cum = _nan_cumsum(abs_e)
    idx = np.empty(max(n - burn_in, 0), np.int64)
    c = _exceedances(abs_e, thresholds[0], burn_in, idx)
    buf_s = np.empty(c + 1, np.int64)
    buf_e = np.empty(c + 1, np.int64)
    buf_c = np.empty(c + 1, np.bool_)
    cap = 1024
    starts = np.empty(cap, np.int64)
    ends = np.empty(cap, np.int64)
    complete = np.empty(cap, np.bool_)
    ptr = np.zeros(K + 1, np.int64)
    total = 0
    for k in range(K):
        T = thresholds[k]
        if k > 0:  # keep the exceedances of the previous threshold that still exceed
            cc = 0
            for i in range(c):
                j = idx[i]
                idx[cc] = j
                cc += abs_e[j] >= T
            c = cc
        nk = _events_from_exceedances(abs_e, nan_cum, idx, c, T, m, burn_in, buf_s, buf_e, buf_c)
        if total + nk > cap:
            while total + nk > cap:
                cap *= 2
            s2 = np.empty(cap, np.int64)
            e2 = np.empty(cap, np.int64)
            c2 = np.empty(cap, np.bool_)
            s2[:total] = starts[:total]
            e2[:total] = ends[:total]
            c2[:total] = complete[:total]
            starts, ends, complete = s2, e2, c2
        starts[total : total + nk] = buf_s[:nk]
        ends[total : total + nk] = buf_e[:nk]
        complete[total : total + nk] = buf_c[:nk]
        total += nk
        ptr[k + 1] = total
    return ptr, starts[:total].copy(), ends[:total].copy(), complete[:total].copy()


@dataclass(eq=False, repr=False)
class ThresholdScan:
    """Result of :func:`scan_thresholds`: the events at every threshold of a grid.

    Attributes
    ----------
    thresholds
        The increasing grid, shape (K,).
    ptr
        CSR offsets, shape (K + 1,): events at ``thresholds[k]`` are rows
        ``ptr[k]:ptr[k+1]`` of ``start``/``end``/``complete``.
    start, end, complete
        Events of all thresholds, concatenated.
    counts
        Number of events per threshold (``np.diff(ptr)``).
    Te_c
        :math:`T_e^c`, the grid value with the most events (smallest if tied).
    k_c
        Its index in the grid.
    abs_e
        :math:`|e_t|` (NaN unknown), kept for per-event peaks.
    time
        Time coordinate of the NME, if it had one.
    m, burn_in
        Detector parameters.
    """

    thresholds: np.ndarray
    ptr: np.ndarray
    start: np.ndarray
    end: np.ndarray
    complete: np.ndarray
    abs_e: np.ndarray
    time: np.ndarray | None
    m: int
    burn_in: int
    counts: np.ndarray = field(init=False)
    Te_c: float = field(init=False)
    k_c: int = field(init=False)

    def __post_init__(self) -> None:
        self.counts = np.diff(self.ptr)
        self.k_c, self.Te_c = critical_threshold(self.thresholds, self.counts)

    def __repr__(self) -> str:
        th = self.thresholds
        return (
            f"ThresholdScan({th.size} thresholds {th[0]:.3g}..{th[-1]:.3g}, {self.start.size} events, "
            f"T_e^c={self.Te_c:.4g} with {int(self.counts[self.k_c])} events, m={self.m}, burn_in={self.burn_in})"
        )

    @property
    def te_index(self) -> np.ndarray:
        """Grid index of each event of :attr:`start`."""
        return np.repeat(np.arange(self.thresholds.size), self.counts)

    def events_at(self, k: int) -> pd.DataFrame:
        """Event table at ``thresholds[k]`` (same columns as :func:`online_events`)."""
        sl = slice(self.ptr[k], self.ptr[k + 1])
        table = make_table(self.start[sl], self.end[sl], self.time, extra={"complete": self.complete[sl]})
        table.attrs.update({"method": "online", "T_e": float(self.thresholds[k]), "m": self.m, "burn_in": self.burn_in})
        return table

    def critical_events(self) -> pd.DataFrame:
        """Event table at :math:`T_e^c`."""
        return self.events_at(self.k_c)

    def table(self) -> pd.DataFrame:
        """All events of the scan as one tidy table (``Te_index``, ``T_e``, ``start``, ...)."""
        ti = self.te_index
        df = make_table(self.start, self.end, self.time, extra={"complete": self.complete})
        df.insert(0, "T_e", self.thresholds[ti])
        df.insert(0, "Te_index", ti)
        return df


def scan_thresholds(
    nme: Any,
    T_e: Any = None,
    m: int = DEFAULT_M,
    burn_in: int = DEFAULT_BURN_IN,
) -> ThresholdScan:
    r"""Detect events at every threshold of a grid (paper, sec. III.A, fig. 7a).

    One numba pass per threshold over the series (the same detector as
    :func:`grandata.events.online_events`), no Python loop over thresholds.

    Parameters
    ----------
    nme
        Normalized model error.
    T_e
        Strictly increasing grid of thresholds; None for :func:`threshold_grid`'s 200.
    m, burn_in
        Detector parameters (see :mod:`grandata.events.online`).

    Returns
    -------
    ThresholdScan
        Counts per threshold, :math:`T_e^c` and every event.
    """
    e, time, _ = as_series(nme, "nme", allow_nan=True)
    m = check_nonneg_int(m, "m")
    burn_in = check_nonneg_int(burn_in, "burn_in")
    th = threshold_grid(e, burn_in=burn_in) if T_e is None else _check_grid(T_e)
    abs_e = np.abs(e)
    ptr, s, en, c = _scan_kernel(abs_e, th, m, burn_in)
    return ThresholdScan(th, ptr, s, en, c, abs_e, time, m, burn_in)


def critical_threshold(thresholds: np.ndarray, counts: np.ndarray) -> tuple[int, float]:
    r""":math:`T_e^c`: the threshold with the most detected events (paper, sec. III.A, fig. 7a).

    Returns ``(index, value)``; among tied maxima the smallest threshold is taken.
    """
    counts = np.asarray(counts)
    if counts.size == 0:
        raise ValueError("counts: empty scan")
    k = int(np.argmax(counts))
    return k, float(np.asarray(thresholds)[k])


# --------------------------------------------------------------------------------------
# matching
# --------------------------------------------------------------------------------------


@numba.njit(cache=True)
def _first_overlap_kernel(a_s, a_e, b_s, b_e):
    """For each a (sorted, disjoint), the index of the first b (sorted, disjoint) that
    shares a sample with it, or -1; and the number of b's it overlaps. O(len a + len b)."""
    na = a_s.shape[0]
    nb = b_s.shape[0]
    first = np.full(na, -1, np.int64)
    count = np.zeros(na, np.int64)
    j = 0
    for i in range(na):
        # b's ending before a_i starts can't overlap a_i nor any later a
        while j < nb and b_e[j] < a_s[i]:
            j += 1
        jj = j
        while jj < nb and b_s[jj] <= a_e[i]:
            if first[i] < 0:
                first[i] = jj
            count[i] += 1
            jj += 1
    return first, count


def first_overlap(a: pd.DataFrame, b: pd.DataFrame) -> np.ndarray:
    """Index (row position) in ``b`` of the earliest event overlapping each event of ``a``,
    or -1 when none does. Both tables sorted and internally disjoint."""
    a_s, a_e = check_table(a, "a")
    b_s, b_e = check_table(b, "b")
    return _first_overlap_kernel(a_s, a_e, b_s, b_e)[0]


def overlaps(a: pd.DataFrame, b: pd.DataFrame) -> np.ndarray:
    """Boolean mask over ``a``: True where the event matches (overlaps) some event of ``b``
    (paper, sec. III.B)."""
    return first_overlap(a, b) >= 0


def match_events(a: pd.DataFrame, b: pd.DataFrame) -> pd.DataFrame:
    """All matched pairs between two event tables (paper, sec. III.B).

    Returns
    -------
    pandas.DataFrame
        Columns ``a`` and ``b``: row positions of each overlapping pair, sorted by ``a``
        then ``b``. An event nested inside another, or touching it at one sample,
        matches; events with no common sample do not.
    """
    a_s, a_e = check_table(a, "a")
    b_s, b_e = check_table(b, "b")
    first, count = _first_overlap_kernel(a_s, a_e, b_s, b_e)
    ia = np.repeat(np.arange(a_s.size), count)
    offs = np.arange(ia.size) - np.repeat(np.cumsum(count) - count, count)
    ib = np.repeat(first, count) + offs
    return pd.DataFrame({"a": ia.astype(np.int64), "b": ib.astype(np.int64)})


def cross_detection(tables: Mapping[str, pd.DataFrame]) -> pd.DataFrame:
    """Share of the events of each table matched by each other table (paper, sec. III.B).

    Entry ``[A, B]`` is the fraction of A's events that overlap some event of B (e.g.
    93 % of the v_x events are detected by f_plr in the paper). NaN when A is empty.
    """
    names = list(tables)
    out = pd.DataFrame(np.nan, index=pd.Index(names, name="events_of"), columns=pd.Index(names, name="detected_by"))
    for a in names:
        for b in names:
            ta, tb = tables[a], tables[b]
            if len(ta):
                out.loc[a, b] = float(overlaps(ta, tb).mean())
    return out


@numba.njit(cache=True)
def _grouped_first_overlap(ev_s, ev_e, ptr, b_s, b_e):
    """Per scan event, first overlapping b (or -1); per (b, threshold), first overlapping
    scan event (global row, or -1)."""
    K = ptr.shape[0] - 1
    ev_first = np.full(ev_s.shape[0], -1, np.int64)
    b_first = np.full((b_s.shape[0], K), -1, np.int64)
    for k in range(K):
        lo, hi = ptr[k], ptr[k + 1]
        f, _ = _first_overlap_kernel(ev_s[lo:hi], ev_e[lo:hi], b_s, b_e)
        ev_first[lo:hi] = f
        g, _ = _first_overlap_kernel(b_s, b_e, ev_s[lo:hi], ev_e[lo:hi])
        for i in range(b_s.shape[0]):
            if g[i] >= 0:
                b_first[i, k] = lo + g[i]
    return ev_first, b_first


def _scan_vs(scan: ThresholdScan, table: pd.DataFrame, name: str) -> tuple[np.ndarray, np.ndarray]:
    b_s, b_e = check_table(table, name)
    return _grouped_first_overlap(scan.start, scan.end, scan.ptr, b_s, b_e)


# --------------------------------------------------------------------------------------
# counts and rates (sec. III.A-B, figs. 7 and 9)
# --------------------------------------------------------------------------------------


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
    ev_grp, _ = _scan_vs(scan, base, "baseline")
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
    ev_slip, slip_det = _scan_vs(scan, slips, "slips")
    ev_grp, _ = _scan_vs(scan, base, "baseline")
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
    _, det = _scan_vs(scan, events, "events")
    hit = det >= 0
    idx = np.where(hit.any(axis=1), scan.thresholds.size - 1 - np.argmax(hit[:, ::-1], axis=1), -1)
    return np.where(idx >= 0, scan.thresholds[np.maximum(idx, 0)], np.nan)


def _event_peak(abs_e: np.ndarray, events: pd.DataFrame, burn_in: int) -> np.ndarray:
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


# --------------------------------------------------------------------------------------
# advance notice and velocity at detection (sec. III.C, figs. 12-13)
# --------------------------------------------------------------------------------------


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
    _, det = _scan_vs(scan, slips, "slips")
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
    _, det = _scan_vs(scan, slips, "slips")
    t0p = _detection_start(scan, det)
    return np.where(det >= 0, np.abs(v)[t0p], np.nan)


def _nan_stats(x: np.ndarray) -> dict[str, np.ndarray]:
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


# --------------------------------------------------------------------------------------
# classes (sec. III.A)
# --------------------------------------------------------------------------------------


def micro_slips(vx_events: pd.DataFrame, slips: pd.DataFrame) -> pd.DataFrame:
    r"""Micro-slips: events of the :math:`v_x` model at its :math:`T_e^c` (paper: 0.1 on the
    discount path) that match no offline slip (paper, sec. III.A)."""
    return vx_events[~overlaps(vx_events, slips)]


def local_changes(w2b0_events: pd.DataFrame, fplr_events: pd.DataFrame) -> pd.DataFrame:
    r"""Local changes: events of the W2B0 model at its :math:`T_e^c` (paper: 0.4) that match
    no event of the :math:`f_{plr}` model at its :math:`T_e^c` (paper: 0.1) (sec. III.A)."""
    return w2b0_events[~overlaps(w2b0_events, fplr_events)]


def classify_events(
    events: pd.DataFrame,
    slips: pd.DataFrame,
    micro: pd.DataFrame | None = None,
    local: pd.DataFrame | None = None,
) -> np.ndarray:
    """Class of each event: ``"slip"`` if it matches an offline slip, else ``"micro-slip"``
    if it matches a micro-slip, else ``"local change"`` if it matches a local change,
    else ``"other"`` (paper, sec. III.A; colours of figs. 10-11)."""
    out = np.full(len(events), "other", dtype=object)
    for cls, table in (("local change", local), ("micro-slip", micro), ("slip", slips)):
        if table is not None and len(events):
            out[overlaps(events, table.reset_index(drop=True))] = cls
    return out


# --------------------------------------------------------------------------------------
# the whole analysis
# --------------------------------------------------------------------------------------


def _key_info(key: str) -> tuple[str, Path]:
    """``'v_x' -> ('v_x', 'dlm')``, ``'uc_v_x' -> ('v_x', 'uc')``."""
    if key.startswith("uc_"):
        return key[3:], "uc"
    return key, "dlm"


def _key(measure: str, path: Path) -> str:
    return measure if path == "dlm" else f"uc_{measure}"


@dataclass(eq=False, repr=False)
class EventAnalysis:
    """Everything :func:`analyze` computes, as tidy tables; :meth:`to_dataset` for netCDF.

    Attributes
    ----------
    slips
        Offline slips (with ``displacement`` when ``wall_x`` was available).
    scans
        Per key (``"v_x"``, ``"f_plr"``, ``"w2b0"`` on the discount path, ``"uc_v_x"`` ...
        on the statsmodels path, i.e. the NME variable name without ``nme_``): the scan.
    Te_c
        Per key: the threshold defining that key's baseline events and classes (found by
        the scan unless given).
    rates
        Per key: a table indexed by threshold with ``count``, ``count_adj``, ``r_tp``,
        ``r_fp``, ``r_fp_adj``, ``ta_median``, ``r_a``, ``vx_median``, ``vx_std``,
        ``vx_q25``, ``vx_q75``.
    events
        Per key: events at ``Te_c`` with ``nme_peak``, ``Te_m``, ``displacement``,
        ``slip`` (row of the first matching slip, -1 if none) and ``class``.
    slip_ta, slip_vx
        Per key: arrays (n_slips, K) of advance notice and |v_x| at detection.
    slip_Te_m
        Per key: :math:`T_e^m` of each slip for that key's detector.
    params
        Parameters of the analysis.
    source
        The dataset analysed (None when rebuilt without it).
    """

    slips: pd.DataFrame
    scans: dict[str, ThresholdScan]
    Te_c: dict[str, float]
    rates: dict[str, pd.DataFrame]
    events: dict[str, pd.DataFrame]
    slip_ta: dict[str, np.ndarray]
    slip_vx: dict[str, np.ndarray]
    slip_Te_m: dict[str, np.ndarray]
    params: dict[str, Any]
    source: xr.Dataset | None = None

    def __repr__(self) -> str:
        parts = [f"{k}: T_e^c={self.Te_c[k]:.4g}, {len(self.events[k])} events" for k in self.keys]
        return f"EventAnalysis({len(self.slips)} offline slips; " + "; ".join(parts) + ")"

    @property
    def keys(self) -> list[str]:
        """Analysed NME keys."""
        return list(self.scans)

    def key(self, measure: str, path: Path = "dlm") -> str:
        """Key of a measure on a path, checking it was analysed."""
        k = _key(measure, path)
        if k not in self.scans:
            raise KeyError(f"no NME for measure {measure!r} on path {path!r} (have: {self.keys})")
        return k

    def cross_detection(self, path: Path = "dlm") -> pd.DataFrame:
        """:func:`cross_detection` between the measures of one path, each at its ``Te_c``."""
        tabs = {_key_info(k)[0]: self.events[k] for k in self.keys if _key_info(k)[1] == path}
        return cross_detection(tabs)

    def summary(self) -> pd.DataFrame:
        """Headline numbers per key: T_e^c, events at T_e^c, r_tp, r_fp, r_fp_adj, median
        t_a and r_a at T_e^c, and the share of its events detected by no other measure of
        the same path."""
        rows = []
        for k in self.keys:
            measure, path = _key_info(k)
            r = self.rates[k]
            kc = int(np.searchsorted(self.scans[k].thresholds, self.Te_c[k]))
            kc = min(kc, len(r) - 1)
            others = [o for o in self.keys if o != k and _key_info(o)[1] == path]
            ev = self.events[k]
            only = np.ones(len(ev), bool)
            for o in others:
                only &= ~overlaps(ev, self.events[o])
            rows.append(
                {
                    "key": k,
                    "measure": measure,
                    "path": path,
                    "Te_c": self.Te_c[k],
                    "n_events": len(ev),
                    "n_slips": len(self.slips),
                    "r_tp": r["r_tp"].iloc[kc],
                    "r_fp": r["r_fp"].iloc[kc],
                    "r_fp_adj": r["r_fp_adj"].iloc[kc],
                    "ta_median": r["ta_median"].iloc[kc],
                    "r_a": r["r_a"].iloc[kc],
                    "only_this_measure": float(only.mean()) if len(ev) and others else np.nan,
                }
            )
        return pd.DataFrame(rows).set_index("key")

    # ---------------------------------------------------------------- netCDF round trip
    def to_dataset(self, base: xr.Dataset | None = None) -> xr.Dataset:
        """The analysis as an xarray Dataset (merged into ``base``, e.g. the NME dataset).

        Layout (every variable has ``units`` and ``long_name``):

        * dim ``event_slip``: ``slip_start``, ``slip_end``, ``slip_trigger``,
          ``slip_t_start``, ``slip_t_end``, ``slip_complete``, ``slip_start_clipped``,
          ``slip_displacement``;
        * per key K, dim ``Te_K`` (coordinate: the scan's thresholds): ``K_count``,
          ``K_count_adj``, ``K_r_tp``, ``K_r_fp``, ``K_r_fp_adj``, ``K_ta_median``,
          ``K_r_a``, ``K_vx_median``, ``K_vx_std``, ``K_vx_q25``, ``K_vx_q75``; scalar
          ``K_Te_c``;
        * per key, dims (``event_slip``, ``Te_K``): ``K_slip_ta``, ``K_slip_vx``; dim
          ``event_slip``: ``K_slip_Te_m``;
        * per key, dim ``event_K`` (events at ``Te_c``): ``K_event_start``, ``_end``,
          ``_t_start``, ``_t_end``, ``_complete``, ``_nme_peak``, ``_Te_m``,
          ``_displacement``, ``_slip``, ``_class`` (int8 flags, CF ``flag_meanings``);
        * per key, dim ``event_scan_K`` (all events of the scan): ``K_scan_Te_index``,
          ``K_scan_start``, ``K_scan_end``, ``K_scan_complete``.
        """
        ds = xr.Dataset() if base is None else strip_events(base)
        time_units = None
        if base is not None and "time" in base.coords:
            time_units = _units.unit_of(base["time"])
        tu = time_units or "1"
        p = self.params
        sl = self.slips

        def var(dims, data, units, long_name, **attrs):
            # units in the paper's scales ("d/tau_c") become CF "1" + grandata_unit
            return xr.Variable(dims, data, {**_units.attrs_for(units), "long_name": long_name, **attrs})

        method_off = (
            f"offline rule of paper sec. II.C.1 on |v_x|: v_l={p['v_l']}, v_s={p['v_s']}, window={p['window']}"
        )
        d = ("event_slip",)
        ds["slip_start"] = var(d, sl["start"].to_numpy(np.int64), "1", "first sample of the offline slip", method=method_off)
        ds["slip_end"] = var(d, sl["end"].to_numpy(np.int64), "1", "last sample of the offline slip (inclusive)", method=method_off)
        ds["slip_trigger"] = var(d, sl["trigger"].to_numpy(np.int64), "1", "first sample with |v_x| > v_l")
        if "t_start" in sl:
            ds["slip_t_start"] = var(d, sl["t_start"].to_numpy(), tu, "time of the slip start")
            ds["slip_t_end"] = var(d, sl["t_end"].to_numpy(), tu, "time of the slip end")
        ds["slip_complete"] = var(d, sl["complete"].to_numpy().astype(np.int8), "1", "slip ended before the series did (1) or is open (0)")
        ds["slip_start_clipped"] = var(
            d, sl["start_clipped"].to_numpy().astype(np.int8), "1", "no |v_x| < v_s before the trigger since the previous slip (1)"
        )
        if "displacement" in sl:
            ds["slip_displacement"] = var(d, sl["displacement"].to_numpy(float), "d", "top-wall displacement during the slip",
                                          method="wall_x[end] - wall_x[start]")

        flag_meanings = " ".join(c.replace(" ", "_").replace("-", "_") for c in CLASSES)
        for k in self.keys:
            sc = self.scans[k]
            measure, path = _key_info(k)
            te = f"Te_{k}"
            ev_dim = f"event_{k}"
            scan_dim = f"event_scan_{k}"
            common = {"measure": measure, "path": path, "nme_variable": f"nme_{k}", "m": sc.m, "burn_in": sc.burn_in}
            ds = ds.assign_coords({te: xr.Variable((te,), sc.thresholds, {"units": "1", "long_name": f"NME threshold T_e for nme_{k}"})})
            r = self.rates[k]
            specs = [
                ("count", "1", "number of events detected at T_e", "online detector of paper sec. III.A"),
                ("count_adj", "1", "aftershock-adjusted number of events", "events inside one T_e^c event counted once (sec. III.A); NaN for T_e < T_e^c"),
                ("r_tp", "1", "true positive rate r_tp", "slips matched by an event / all slips (sec. III.B)"),
                ("r_fp", "1", "false positive rate r_fp", "events matching no slip / all events (sec. III.B)"),
                ("r_fp_adj", "1", "aftershock-adjusted false positive rate", "groups of events in one T_e^c event; a group matching no slip is false (sec. III.B)"),
                ("ta_median", "1", "median advance notice <t_a> in output intervals", "median over detected slips of t0_offline - t0_online (sec. III.C)"),
                ("r_a", "1", "share of slips detected in advance r_a", "slips with t_a > 0 / all slips (sec. III.C)"),
                ("vx_median", "d/tau_c", "median |v_x| at detection", "median over detected slips of |v_x| at the online start (sec. III.C)"),
                ("vx_std", "d/tau_c", "standard deviation of |v_x| at detection", "over detected slips"),
                ("vx_q25", "d/tau_c", "first quartile of |v_x| at detection", "over detected slips"),
                ("vx_q75", "d/tau_c", "third quartile of |v_x| at detection", "over detected slips"),
            ]
            for col, units, ln, meth in specs:
                data = r[col].to_numpy()
                ds[f"{k}_{col}"] = var((te,), data.astype(np.int64) if col == "count" else data.astype(float), units, ln, method=meth, **common)
            ds[f"{k}_Te_c"] = var((), float(self.Te_c[k]), "1", "critical threshold T_e^c",
                                  method="grid value with the most events (smallest if tied)" if self.params["Te_c_source"][k] == "scan" else f"given ({self.params['Te_c_source'][k]})",
                                  **common)
            ds[f"{k}_slip_ta"] = var(("event_slip", te), self.slip_ta[k], "1", "advance notice t_a in output intervals",
                                     method="t0_offline - t0_online; > 0 is an early warning; NaN if not detected", **common)
            ds[f"{k}_slip_vx"] = var(("event_slip", te), self.slip_vx[k], "d/tau_c", "|v_x| at the online detection of the slip", **common)
            ds[f"{k}_slip_Te_m"] = var(("event_slip",), self.slip_Te_m[k], "1", "T_e^m of the slip", method="largest grid T_e at which an event matches it", **common)
            ev = self.events[k]
            ed = (ev_dim,)
            ds[f"{k}_event_start"] = var(ed, ev["start"].to_numpy(np.int64), "1", "first sample of the event at T_e^c", **common)
            ds[f"{k}_event_end"] = var(ed, ev["end"].to_numpy(np.int64), "1", "last sample of the event at T_e^c (inclusive)", **common)
            if "t_start" in ev:
                ds[f"{k}_event_t_start"] = var(ed, ev["t_start"].to_numpy(), tu, "time of the event start")
                ds[f"{k}_event_t_end"] = var(ed, ev["t_end"].to_numpy(), tu, "time of the event end")
            ds[f"{k}_event_complete"] = var(ed, ev["complete"].to_numpy().astype(np.int8), "1", "event ended before the series did (1)")
            ds[f"{k}_event_nme_peak"] = var(ed, ev["nme_peak"].to_numpy(float), "1", "largest |NME| during the event")
            ds[f"{k}_event_Te_m"] = var(ed, ev["Te_m"].to_numpy(float), "1", "T_e^m: largest grid T_e at which the event is detected")
            if "displacement" in ev:
                ds[f"{k}_event_displacement"] = var(ed, ev["displacement"].to_numpy(float), "d", "top-wall displacement during the event")
            ds[f"{k}_event_slip"] = var(ed, ev["slip"].to_numpy(np.int64), "1", "index of the first matching offline slip, -1 if none")
            codes = np.array([CLASSES.index(c) for c in ev["class"]], dtype=np.int8)
            ds[f"{k}_event_class"] = var(ed, codes, "1", "event class", flag_values=np.arange(len(CLASSES), dtype=np.int8),
                                         flag_meanings=flag_meanings, method="sec. III.A: slip, micro-slip, local change, other")
            sd = (scan_dim,)
            ds[f"{k}_scan_Te_index"] = var(sd, sc.te_index.astype(np.int32), "1", f"index along {te} of the event's threshold")
            ds[f"{k}_scan_start"] = var(sd, sc.start, "1", "first sample of the event")
            ds[f"{k}_scan_end"] = var(sd, sc.end, "1", "last sample of the event (inclusive)")
            ds[f"{k}_scan_complete"] = var(sd, sc.complete.astype(np.int8), "1", "event ended before the series did (1)")
        ds.attrs["events_v_l"] = p["v_l"]
        ds.attrs["events_v_s"] = p["v_s"]
        ds.attrs["events_window"] = p["window"]
        ds.attrs["events_m"] = p["m"]
        ds.attrs["events_burn_in"] = p["burn_in"]
        ds.attrs["events_keys"] = " ".join(self.keys)
        return ds

    @classmethod
    def from_dataset(cls, ds: xr.Dataset) -> EventAnalysis:
        """Rebuild the analysis from a dataset written by :meth:`to_dataset` (EVENTS.nc).

        The scans are rebuilt from the stored events and the NME variables, so figures
        and tables can be made from the file alone.
        """
        if "slip_start" not in ds or "events_keys" not in ds.attrs:
            raise ValueError("ds: not an events dataset (no 'slip_start' variable / 'events_keys' attribute)")
        time = ds["time"].values if "time" in ds.coords else None
        sl = make_table(ds["slip_start"].values, ds["slip_end"].values, time, extra={
            "trigger": ds["slip_trigger"].values.astype(np.int64),
            "start_clipped": ds["slip_start_clipped"].values.astype(bool),
            "complete": ds["slip_complete"].values.astype(bool),
        })
        if "slip_displacement" in ds:
            sl["displacement"] = ds["slip_displacement"].values
        a = ds.attrs
        params = {"v_l": float(a["events_v_l"]), "v_s": float(a["events_v_s"]), "window": int(a["events_window"]),
                  "m": int(a["events_m"]), "burn_in": int(a["events_burn_in"]), "Te_c_source": {}}
        scans, Te_c, rates, events, ta, vx, tem = {}, {}, {}, {}, {}, {}, {}
        for k in str(a["events_keys"]).split():
            th = ds[f"Te_{k}"].values
            counts = np.bincount(ds[f"{k}_scan_Te_index"].values, minlength=th.size)
            ptr = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
            abs_e = np.abs(ds[f"nme_{k}"].values.astype(float)) if f"nme_{k}" in ds else np.full(ds.sizes.get("time", 0), np.nan)
            scans[k] = ThresholdScan(th, ptr, ds[f"{k}_scan_start"].values.astype(np.int64), ds[f"{k}_scan_end"].values.astype(np.int64),
                                     ds[f"{k}_scan_complete"].values.astype(bool), abs_e, time, params["m"], params["burn_in"])
            Te_c[k] = float(ds[f"{k}_Te_c"].values)
            params["Te_c_source"][k] = "file"
            cols = ["count", "count_adj", "r_tp", "r_fp", "r_fp_adj", "ta_median", "r_a", "vx_median", "vx_std", "vx_q25", "vx_q75"]
            rates[k] = pd.DataFrame({c: ds[f"{k}_{c}"].values for c in cols}, index=pd.Index(th, name="T_e"))
            extra = {
                "complete": ds[f"{k}_event_complete"].values.astype(bool),
                "nme_peak": ds[f"{k}_event_nme_peak"].values,
                "Te_m": ds[f"{k}_event_Te_m"].values,
            }
            if f"{k}_event_displacement" in ds:
                extra["displacement"] = ds[f"{k}_event_displacement"].values
            extra["slip"] = ds[f"{k}_event_slip"].values.astype(np.int64)
            extra["class"] = np.array([CLASSES[c] for c in ds[f"{k}_event_class"].values], dtype=object)
            ev = make_table(ds[f"{k}_event_start"].values, ds[f"{k}_event_end"].values, time, extra=extra)
            ev.attrs["T_e"] = Te_c[k]
            events[k] = ev
            ta[k] = ds[f"{k}_slip_ta"].values
            vx[k] = ds[f"{k}_slip_vx"].values
            tem[k] = ds[f"{k}_slip_Te_m"].values
        return cls(sl, scans, Te_c, rates, events, ta, vx, tem, params, ds)


def _grid_for(T_e: Any, key: str) -> np.ndarray | None:
    """Resolve the ``T_e`` argument of :func:`analyze` for one key (None: the auto grid)."""
    if T_e is None or (isinstance(T_e, str) and T_e == "auto"):
        return None
    if isinstance(T_e, str):
        raise ValueError(f"T_e: expected 'auto', a grid, a {{start, stop, num}} table or a mapping, got {T_e!r}")
    if isinstance(T_e, Mapping):
        if {"start", "stop", "num"} <= set(T_e):
            start, stop, num = float(T_e["start"]), float(T_e["stop"]), int(T_e["num"])
            spacing = T_e.get("spacing", "geom")
            if spacing not in ("geom", "linear"):
                raise ValueError(f"T_e: spacing must be 'geom' or 'linear', got {spacing!r}")
            return np.geomspace(start, stop, num) if spacing == "geom" else np.linspace(start, stop, num)
        _, path = _key_info(key)
        if key in T_e:
            return _grid_for(T_e[key], key)
        if path in T_e:
            return _grid_for(T_e[path], key)
        return None
    return _check_grid(T_e)


def strip_events(ds: xr.Dataset) -> xr.Dataset:
    """``ds`` without the variables, coordinates and attributes an analysis added
    (so that EVENTS.nc can be analysed again, e.g. with other parameters)."""
    if "events_keys" not in ds.attrs:
        return ds.copy()
    keys = str(ds.attrs["events_keys"]).split()
    dims = {"event_slip"} | {f"{p}{k}" for k in keys for p in ("Te_", "event_", "event_scan_")}
    drop = [v for v in ds.variables if set(ds[v].dims) & dims]
    drop += [f"{k}_Te_c" for k in keys if f"{k}_Te_c" in ds]
    out = ds.drop_vars(sorted(set(drop)))
    out.attrs = {a: v for a, v in ds.attrs.items() if not a.startswith("events_")}
    return out


def _resolve_Te_c(
    Te_c: Any, keys: Sequence[str], scans: Mapping[str, ThresholdScan]
) -> tuple[dict[str, float], dict[str, str]]:
    out: dict[str, float] = {}
    src: dict[str, str] = {}
    for k in keys:
        measure, path = _key_info(k)
        if isinstance(Te_c, str) and Te_c == "scan":
            out[k], src[k] = scans[k].Te_c, "scan"
        elif isinstance(Te_c, str) and Te_c == "paper":
            if path != "dlm":
                raise ValueError(
                    f"Te_c='paper': the paper's thresholds belong to its discount filter; "
                    f"they do not apply to nme_{k} (statsmodels path). Use 'scan' or give a value."
                )
            if measure not in PAPER_TE_C:
                raise ValueError(f"Te_c='paper': the paper gives no T_e^c for measure {measure!r}")
            out[k], src[k] = PAPER_TE_C[measure], "paper"
        elif isinstance(Te_c, Mapping):
            unknown = set(Te_c) - set(keys)
            if unknown:
                raise ValueError(f"Te_c: unknown NME key(s) {sorted(unknown)} (analysed: {list(keys)})")
            if k in Te_c:
                out[k], src[k] = check_positive(Te_c[k], f"Te_c[{k!r}]"), "given"
            else:
                out[k], src[k] = scans[k].Te_c, "scan"
        else:
            raise ValueError(f"Te_c: expected 'scan', 'paper' or a mapping key -> threshold, got {Te_c!r}")
    return out, src


def analyze(
    ds: xr.Dataset,
    keys: Iterable[str] | None = None,
    *,
    T_e: Any = None,
    Te_c: Any = "scan",
    v_l: float = 2e-3,
    v_s: float = 2.5e-4,
    window: int = 50,
    m: int = DEFAULT_M,
    burn_in: int = DEFAULT_BURN_IN,
) -> EventAnalysis:
    r"""The paper's whole event analysis of an NME dataset (secs. II.C.1 and III).

    Steps: offline slips from ``v_x`` (sec. II.C.1); for every NME variable ``nme_K``
    a threshold scan (counts, :math:`T_e^c`, fig. 7a); aftershock-adjusted counts
    (fig. 7b); :math:`r_{tp}`, :math:`r_{fp}` and adjusted :math:`r_{fp}` (fig. 9);
    events at :math:`T_e^c` with their :math:`T_e^m` (figs. 10-11), wall displacement
    (fig. 11) and class (slip / micro-slip / local change, sec. III.A); advance notice,
    its median and :math:`r_a` (fig. 12); :math:`|v_x|` at detection (fig. 13).

    Parameters
    ----------
    ds
        NME dataset (contracts: measures + ``nme_M`` for the discount path and
        ``nme_uc_M`` for the statsmodels path). ``v_x`` gives the offline slips; without
        it (a run without a top wall) there are none, with a warning naming what is left
        out. ``wall_x`` is used for displacements when present.
    keys
        NME keys to analyse (variable names without ``nme_``, e.g. ``"v_x"``,
        ``"uc_w2b0"``); default all ``nme_*`` variables.
    T_e
        Threshold grid: None or ``"auto"`` for each key's :func:`threshold_grid` (the
        default, adapted to each NME's scale); an increasing array, or a table
        ``{start, stop, num[, spacing="geom"|"linear"]}`` (geometric by default: the scan
        cares about ratios), for all keys; or a mapping from a key (``"uc_v_x"``) or a path
        (``"dlm"``, ``"uc"``) to any of these (keys not listed use the auto grid). One
        grid for both paths is allowed but rarely right: the statsmodels NME has unit
        variance, the discount-path NME is far below 1 in the stick regime. A warning is
        raised when a key's count peaks at an end of its grid.
    Te_c
        Baseline threshold per key: ``"scan"`` (default: each key's peak, as DESIGN.md
        asks), ``"paper"`` (:data:`PAPER_TE_C`, discount path only; raises for the
        statsmodels path) or a mapping key -> value (missing keys use the scan).
        Micro-slips use the ``v_x`` key of the same path, local changes the ``w2b0`` and
        ``f_plr`` keys of the same path, each at its ``Te_c``.
    v_l, v_s, window
        Offline rule (:func:`grandata.events.offline_slips`).
    m, burn_in
        Online rule (:func:`grandata.events.online_events`).

    Returns
    -------
    EventAnalysis
    """
    if not isinstance(ds, xr.Dataset):
        raise TypeError(f"ds: expected an xarray.Dataset, got {type(ds).__name__}")
    all_keys = [str(v)[4:] for v in ds.data_vars if str(v).startswith("nme_")]
    if keys is None:
        keys = all_keys
    keys = list(keys)
    for k in keys:
        if f"nme_{k}" not in ds:
            raise ValueError(f"ds: missing variable 'nme_{k}' (have NME variables: {all_keys})")
    if not keys:
        raise ValueError("ds: no NME variable (nme_*) to analyse")
    m = check_nonneg_int(m, "m")
    burn_in = check_nonneg_int(burn_in, "burn_in")
    if "v_x" in ds:
        v_x = ds["v_x"]
    else:
        # a run without a top wall: no offline slips; everything else is computed
        warnings.warn(
            "no v_x in the dataset (the run has no top wall): no offline slips. Left out: "
            "matching with slips, r_tp, advance notice, |v_x| at detection (empty or NaN); "
            "computed: the online events of every NME, the T_e scans, T_e^c, T_e^m and the "
            "local changes", UserWarning, stacklevel=2)
        v_x = xr.zeros_like(ds[f"nme_{keys[0]}"]).rename("v_x")
    n = v_x.size
    slips = offline_slips(v_x, v_l=v_l, v_s=v_s, window=window)
    wall_x = None
    if "wall_x" in ds:
        wall_x, _, _ = as_series(ds["wall_x"], "wall_x", allow_nan=False)
        slips["displacement"] = wall_x[slips["end"].to_numpy()] - wall_x[slips["start"].to_numpy()]
    abs_vx = np.abs(as_series(v_x, "v_x", allow_nan=False)[0])

    scans: dict[str, ThresholdScan] = {}
    for k in keys:
        nme = ds[f"nme_{k}"]
        if nme.size != n:
            raise ValueError(f"nme_{k}: length {nme.size} differs from v_x's {n}")
        scans[k] = sc = scan_thresholds(nme, _grid_for(T_e, k), m=m, burn_in=burn_in)
        K = sc.thresholds.size
        if K > 2 and sc.k_c in (0, K - 1):
            warnings.warn(
                f"nme_{k}: the event count peaks at the {'lowest' if sc.k_c == 0 else 'highest'} threshold "
                f"of the grid (T_e = {sc.Te_c:.4g}); T_e^c probably lies outside it. Use T_e='auto' or a "
                f"grid that covers this NME's scale (the two model paths live on different scales).",
                RuntimeWarning,
                stacklevel=2,
            )
    Te_c_map, src = _resolve_Te_c(Te_c, keys, scans)

    # baseline events per key at its Te_c (the scan's own peak, or a given value)
    base: dict[str, pd.DataFrame] = {}
    for k in keys:
        sc = scans[k]
        if src[k] == "scan":
            base[k] = sc.critical_events()
        else:
            from .online import online_events

            base[k] = online_events(ds[f"nme_{k}"], Te_c_map[k], m=m, burn_in=burn_in)

    rates: dict[str, pd.DataFrame] = {}
    slip_ta: dict[str, np.ndarray] = {}
    slip_vx: dict[str, np.ndarray] = {}
    slip_Te_m: dict[str, np.ndarray] = {}
    for k in keys:
        sc = scans[k]
        r = detection_rates(sc, slips, base[k])
        ta = advance_notice(sc, slips)
        vx = velocity_at_detection(sc, slips, abs_vx)
        r["ta_median"] = median_advance_notice(ta)
        r["r_a"] = advance_ratio(ta)
        st = _nan_stats(vx)
        for name, arr in st.items():
            r[f"vx_{name}"] = arr
        rates[k], slip_ta[k], slip_vx[k] = r, ta, vx
        slip_Te_m[k] = max_detection_threshold(slips, sc)

    # classes, per path, each from the same path's thresholds
    events: dict[str, pd.DataFrame] = {}
    for k in keys:
        measure, path = _key_info(k)
        kv, kf, kw = _key("v_x", path), _key("f_plr", path), _key("w2b0", path)
        micro = micro_slips(base[kv], slips) if kv in base else None
        local = local_changes(base[kw], base[kf]) if (kw in base and kf in base) else None
        ev = base[k].copy()
        ev["nme_peak"] = _event_peak(scans[k].abs_e, ev, burn_in)
        ev["Te_m"] = max_detection_threshold(ev, scans[k])
        if wall_x is not None:
            ev["displacement"] = wall_x[ev["end"].to_numpy()] - wall_x[ev["start"].to_numpy()]
        ev["slip"] = first_overlap(ev, slips)
        ev["class"] = classify_events(ev, slips, micro, local)
        ev.attrs["T_e"] = Te_c_map[k]
        events[k] = ev

    params = {"v_l": float(v_l), "v_s": float(v_s), "window": int(window), "m": m, "burn_in": burn_in, "Te_c_source": src}
    return EventAnalysis(slips, scans, Te_c_map, rates, events, slip_ta, slip_vx, slip_Te_m, params, ds)
