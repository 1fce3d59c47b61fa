r"""Operating curves over the whole :math:`T_e` scan, with the leader attribution, and
matched operating points.

At every threshold of a scan (:class:`grandata.events.ThresholdScan`):

* **attribution** ``"leader"`` (the default): an event credits only its first slip (the
  earliest offline slip it overlaps, its *leader*); a slip overlapped only by events that
  credit an earlier slip is a *follower*, not a true positive. ``"paper"``: every slip an
  event overlaps is detected (paper sec. III.B). The follower share (followers / slips
  overlapped by some event) is reported under both rules;
* **end rule** ``"paper"``: an event ends at the paper's :math:`t_1` (m + 1 samples below
  :math:`T_e`, :mod:`grandata.events.online`); ``"authors"``: at the last exceedance + 1,
  the rule of the authors' code (``Times.get_times_from_error``: the end is recorded
  ``window_size`` samples before the sample that completes the below-threshold run);
* :math:`r_{tp}` = credited slips / all slips; :math:`r_{fp}` (paper) = events matching no
  slip / events; ``r_fp_authors`` = 1 - (slips matched) / events (the authors'
  ``Accuracy_Measures.my_measures_overlap``), slips matched under the attribution rule;
* advance notice :math:`t_a = t_0 - t_0'` of every credited slip, from the earliest event
  crediting it: median and quartiles; :math:`r_a` = credited slips with :math:`t_a > 0` /
  all slips.
"""
from __future__ import annotations

from dataclasses import replace

import numba
import numpy as np
import pandas as pd

from grandata.events.matching import scan_detections
from grandata.events.scan import ThresholdScan

__all__ = ["ATTRIBUTIONS", "END_RULES", "operating_curves", "authors_end", "matched_points",
           "OPERATING_POINTS"]

ATTRIBUTIONS = ("leader", "paper")
END_RULES = ("paper", "authors")


@numba.njit(cache=True)
def _last_exceedance_plus_one(abs_e, thresholds, te_index, start, end):
    n = abs_e.shape[0]
    out = end.copy()
    for i in range(start.shape[0]):
        T = thresholds[te_index[i]]
        t = end[i]
        while t > start[i] and not (abs_e[t] >= T):
            t -= 1
        out[i] = min(t + 1, n - 1)
    return out


def authors_end(scan: ThresholdScan) -> ThresholdScan:
    """The scan with every event ending at its last exceedance + 1 (the authors' rule)."""
    if scan.start.size == 0:
        return scan
    if not np.isfinite(scan.abs_e).any():
        raise ValueError("authors' end rule: the scan carries no NME values (abs_e), cannot find the last exceedance")
    end = _last_exceedance_plus_one(scan.abs_e, scan.thresholds, scan.te_index, scan.start, scan.end)
    return replace(scan, end=end)


def _quantiles(x: np.ndarray, mask: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    K = x.shape[1]
    med, q25, q75 = (np.full(K, np.nan) for _ in range(3))
    for k in np.flatnonzero(mask.any(axis=0)):
        v = x[mask[:, k], k]
        q25[k], med[k], q75[k] = np.quantile(v, [0.25, 0.5, 0.75])
    return med, q25, q75


def operating_curves(scan: ThresholdScan, slips: pd.DataFrame, *, attribution: str = "leader",
                     end_rule: str = "paper") -> pd.DataFrame:
    """r_tp, r_fp (both definitions), advance notice (median, IQR), r_a and the follower
    share at every threshold of ``scan`` (see the module docstring for the rules).

    Returns
    -------
    pandas.DataFrame
        Indexed by ``T_e``: ``count``, ``r_tp``, ``r_fp``, ``r_fp_authors``,
        ``ta_median``, ``ta_q25``, ``ta_q75``, ``r_a``, ``follower_share``, ``n_credited``,
        ``n_followers``. Ratios over an empty set are NaN.
    """
    if attribution not in ATTRIBUTIONS:
        raise ValueError(f"attribution: expected one of {ATTRIBUTIONS}, got {attribution!r}")
    if end_rule not in END_RULES:
        raise ValueError(f"end_rule: expected one of {END_RULES}, got {end_rule!r}")
    sc = authors_end(scan) if end_rule == "authors" else scan
    K = sc.thresholds.size
    S = len(slips)
    ti = sc.te_index
    ev_first, slip_first = scan_detections(sc, slips, "slips")  # (events,), (S, K)
    s0 = slips["start"].to_numpy(np.int64)
    overlapped = slip_first >= 0
    # leader: the earliest event at k whose first slip is this one
    led = np.zeros((S, K), bool)
    lead_start = np.zeros((S, K), np.int64)
    hit = np.flatnonzero(ev_first >= 0)
    if hit.size:
        keyv = ti[hit] * max(S, 1) + ev_first[hit]
        _, first = np.unique(keyv, return_index=True)  # events sorted by (k, start): first = earliest
        e = hit[first]
        led[ev_first[e], ti[e]] = True
        lead_start[ev_first[e], ti[e]] = sc.start[e]
    followers = overlapped & ~led
    if attribution == "leader":
        credited = led
        t0p = lead_start
    else:
        credited = overlapped
        t0p = np.where(overlapped, sc.start[np.maximum(slip_first, 0)] if sc.start.size else 0, 0)
    ta = np.where(credited, (s0[:, None] - t0p).astype(float), np.nan)
    counts = sc.counts.astype(float)
    n_cred = credited.sum(axis=0).astype(float)
    n_over = overlapped.sum(axis=0).astype(float)
    fp = np.bincount(ti, weights=(ev_first < 0).astype(float), minlength=K)
    with np.errstate(invalid="ignore", divide="ignore"):
        r_tp = n_cred / S if S else np.full(K, np.nan)
        r_fp = np.where(counts > 0, fp / np.where(counts > 0, counts, 1), np.nan)
        r_fp_a = np.where(counts > 0, 1.0 - n_cred / np.where(counts > 0, counts, 1), np.nan)
        fshare = np.where(n_over > 0, followers.sum(axis=0) / np.where(n_over > 0, n_over, 1), np.nan)
        r_a = (np.nan_to_num(ta, nan=0.0) > 0).sum(axis=0) / S if S else np.full(K, np.nan)
    med, q25, q75 = _quantiles(ta, credited)
    return pd.DataFrame(
        {"count": sc.counts, "r_tp": r_tp, "r_fp": r_fp, "r_fp_authors": r_fp_a, "ta_median": med,
         "ta_q25": q25, "ta_q75": q75, "r_a": r_a, "follower_share": fshare,
         "n_credited": n_cred, "n_followers": followers.sum(axis=0).astype(float)},
        index=pd.Index(sc.thresholds, name="T_e"),
    )


#: matched operating points: (label, description); the tau target is a parameter
OPERATING_POINTS = ("Te_c", "r_fp_0.5", "r_tp_0.95", "tau")


def matched_points(curves: pd.DataFrame, k_c: int, tau: np.ndarray, *, r_fp_target: float = 0.5,
                   r_tp_target: float = 0.95, tau_target: float = 0.1,
                   r_fp_column: str = "r_fp") -> np.ndarray:
    """Grid index of each operating point of :data:`OPERATING_POINTS` (-1 where the curve
    never reaches the target).

    * ``Te_c``: the count peak ``k_c``;
    * ``r_fp_0.5``: the smallest :math:`T_e` with r_fp <= ``r_fp_target``;
    * ``r_tp_0.95``: the largest :math:`T_e` with r_tp >= ``r_tp_target``;
    * ``tau``: the smallest :math:`T_e` whose alarm fraction ``tau`` (the Molchan tau of
      |NME| at that threshold) is <= ``tau_target``.

    A point is a grid threshold, never an interpolation: the quantities read there belong
    to one detector setting.
    """
    r_fp = curves[r_fp_column].to_numpy()
    r_tp = curves["r_tp"].to_numpy()

    def first(mask):
        idx = np.flatnonzero(mask)
        return int(idx[0]) if idx.size else -1

    def last(mask):
        idx = np.flatnonzero(mask)
        return int(idx[-1]) if idx.size else -1

    with np.errstate(invalid="ignore"):
        return np.array([int(k_c), first(r_fp <= r_fp_target), last(r_tp >= r_tp_target),
                         first(np.asarray(tau) <= tau_target)], np.int64)
