r"""Threshold scans (paper sec. III.A, fig. 7a): the online detector at every threshold of a grid.

A threshold scan runs the detector of :mod:`grandata.events.online` at every threshold of an
increasing grid; :math:`T_e^c` is the grid value with the most events (the smallest such
value if several tie). It is found per measure *and* per model path: the paper's values
(:data:`grandata.events.PAPER_TE_C`) belong to its discount filter with the IG(2, 1e-3)
prior and are never carried over to the statsmodels path.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numba
import numpy as np
import pandas as pd

from grandata.regime.tables import as_series, check_nonneg_int, make_table

from .online import DEFAULT_BURN_IN, DEFAULT_M, events_from_exceedances, exceedances, nan_cumsum
from .params import check_grid

__all__ = ["ThresholdScan", "threshold_grid", "scan_thresholds", "critical_threshold"]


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
    nan_cum = nan_cumsum(abs_e)
    idx = np.empty(max(n - burn_in, 0), np.int64)
    c = exceedances(abs_e, thresholds[0], burn_in, idx)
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
        nk = events_from_exceedances(abs_e, nan_cum, idx, c, T, m, burn_in, buf_s, buf_e, buf_c)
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
    th = threshold_grid(e, burn_in=burn_in) if T_e is None else check_grid(T_e)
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
