"""Matching events by overlapping intervals (paper sec. III.B).

Event intervals ``[start, end]`` are inclusive. Two events *match* when their intervals
share at least one sample: ``a.start <= b.end and b.start <= a.end`` ("matched if the time
intervals over which they take place overlap"). Touching intervals (``a.end == b.start``)
therefore match; adjacent ones (``a.end + 1 == b.start``) do not.
"""
from __future__ import annotations

from collections.abc import Mapping

import numba
import numpy as np
import pandas as pd

from grandata.regime.tables import check_table

from .scan import ThresholdScan

__all__ = ["first_overlap", "overlaps", "match_events", "cross_detection", "scan_detections"]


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


def scan_detections(scan: ThresholdScan, table: pd.DataFrame, name: str) -> tuple[np.ndarray, np.ndarray]:
    """Matches between every event of a scan and a table: per scan event, the row of the
    first overlapping event of ``table`` (or -1); per (row of ``table``, threshold), the
    first overlapping scan event (global row, or -1)."""
    b_s, b_e = check_table(table, name)
    return _grouped_first_overlap(scan.start, scan.end, scan.ptr, b_s, b_e)
