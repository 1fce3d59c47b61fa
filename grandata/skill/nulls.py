r"""Null scores on the Molchan axes: random alarms and the renewal hazard.

* **random**: an iid uniform score (seeded). Its Molchan curve follows the diagonal
  (area skill 0.5 in expectation); its bootstrap CI shows the spread a score *without*
  skill has on this slip layout.
* **renewal** (and **renewal_loo**, leave one gap out): the empirical hazard of a slip starting within the alarm's horizon, as a
  function of the outputs since the previous slip's end (:func:`renewal_score`). It
  knows only the slip history, so it covers quasi-periodic recurrence (high hazard late
  in a cycle) and clustering (high hazard right after a slip) alike. A measure's warning
  has skill of its own only where it beats this null.
"""
from __future__ import annotations

from typing import Any

import numpy as np

from .molchan import check_slips

__all__ = ["renewal_score", "random_score", "slip_gaps", "slip_period"]


def slip_gaps(slips: Any, n: int) -> tuple[np.ndarray, int | None]:
    """Gaps g = (next start) - (previous end) >= 1 between consecutive slips, and the
    censored gap after the last slip (outputs from its end to the series end, or None
    without a slip)."""
    sl = check_slips(slips, n)
    if sl.shape[0] == 0:
        return np.zeros(0, np.int64), None
    return sl[1:, 0] - sl[:-1, 1], int(n - 1 - sl[-1, 1])


def slip_period(slips: Any, n: int) -> int:
    """The scene's own stick-slip period: the median interval between consecutive slip
    starts, in outputs (rounded); needs two slips."""
    sl = check_slips(slips, n)
    if sl.shape[0] < 2:
        raise ValueError("slips: the stick-slip period needs at least two slips")
    return int(round(float(np.median(np.diff(sl[:, 0])))))


def _hazard_parts(g: np.ndarray, censored: int | None, H: int, size: int) -> tuple[np.ndarray, np.ndarray]:
    """(#{g in [u+1, u+H]}, #{g at risk at u}) for u = 0..size-1."""
    cnt = np.bincount(g, minlength=size + H + 2).astype(float)
    cum = np.concatenate([[0.0], np.cumsum(cnt)])  # cum[k] = #{g < k}
    u = np.arange(size)
    events = cum[u + H + 1] - cum[u + 1]  # g in [u+1, u+H]
    at_risk = g.size - cum[u + 1]  # g >= u+1
    if censored is not None:
        at_risk = at_risk + (u + H <= censored)
    return events, at_risk


def _ratio(events: np.ndarray, at_risk: np.ndarray) -> np.ndarray:
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(at_risk > 0, events / np.where(at_risk > 0, at_risk, 1.0), np.nan)


def renewal_score(n: int, slips: Any, horizon: int, gaps: Any = None, *, leave_one_out: bool = False) -> np.ndarray:
    r"""The renewal null: the empirical hazard of a slip starting within the next
    ``horizon`` outputs, given the outputs since the previous slip's end.

    At output t' whose age is :math:`u = t' - e` (e: the end of the last slip with
    :math:`e \le t'`), the score is

    .. math:: h_H(u) = \#\{g : u + 1 \le g \le u + H\} / \#\{g : g \ge u + 1\},

    over the gaps g = (next start) - (previous end) >= 1, i.e. the probability that the
    next slip starts in :math:`(t', t' + H]`, the outputs an alarm raised at t' covers.
    The score is NaN (no alarm) before the first slip's end, inside a slip before its last
    output (a slip is under way), and at ages where no gap is at risk.

    Parameters
    ----------
    n
        Length of the series.
    slips
        (n_slips, 2) offline slips of the series to score.
    horizon
        H, in outputs.
    gaps
        Gaps to estimate the hazard from (e.g. pooled from *training* seeds). None: the
        in-sample estimate from ``slips`` themselves, with the open interval after the
        last slip counted at risk for every age whose window it covers without a slip
        (a censored gap). The in-sample null sees the very gaps it forecasts: it is
        optimistic, an upper bound for a renewal forecaster.
    leave_one_out
        In-sample only: the outputs between slip k's end and slip k+1's start are scored
        with the hazard of the *other* gaps (a cross-validated renewal forecaster, the
        honest stand-in for training seeds when a run has only its own slips).

    Returns
    -------
    ndarray of float, shape (n,)
    """
    sl = check_slips(slips, n)
    H = int(horizon)
    if H < 1:
        raise ValueError(f"horizon: expected >= 1 outputs, got {horizon!r}")
    out = np.full(n, np.nan)
    if sl.shape[0] == 0:
        return out
    if gaps is None:
        g, censored = slip_gaps(sl, n)
    else:
        if leave_one_out:
            raise ValueError("leave_one_out: only for the in-sample estimate (gaps=None)")
        g = np.asarray(gaps, dtype=float)
        if g.ndim != 1 or not np.all(np.isfinite(g)) or np.any(g < 1) or np.any(g != np.round(g)):
            raise ValueError("gaps: expected whole numbers of outputs >= 1")
        g, censored = g.astype(np.int64), None
    if g.size == 0 or (leave_one_out and g.size < 2):
        raise ValueError("slips: the renewal hazard needs gaps between slips (two slips, three to leave one out)")
    size = int(max(g.max(), censored or 0)) + H + 2
    events, at_risk = _hazard_parts(g, censored, H, size)
    h = _ratio(events, at_risk)
    t = np.arange(n)
    k = np.searchsorted(sl[:, 1], t, side="right") - 1  # last slip with end <= t
    ok = k >= 0
    age = np.where(ok, t - sl[np.maximum(k, 0), 1], -1)
    # inside a slip (start <= t < end): under way, no forecast
    j = np.searchsorted(sl[:, 0], t, side="right") - 1
    inside = (j >= 0) & (t < sl[np.maximum(j, 0), 1]) & (t >= sl[np.maximum(j, 0), 0])
    good = ok & ~inside & (age < size)
    out[good] = h[age[good]]
    if leave_one_out:
        bounds = np.searchsorted(k, np.arange(g.size + 1), side="left")  # k is non-decreasing in t
        for i in range(g.size):  # the segment forecasting gap i: ages from slip i's end
            sl_i = slice(bounds[i], bounds[i + 1])
            seg = good[sl_i]
            a = age[sl_i][seg]
            gi = g[i]  # remove gap i from the counts at these ages
            ev_i = events[a] - ((a + 1 <= gi) & (gi <= a + H))
            ar_i = at_risk[a] - (gi >= a + 1)
            out[sl_i][seg] = _ratio(ev_i, ar_i)
    return out


def random_score(n: int, seed: int = 0) -> np.ndarray:
    """An iid uniform score (no skill by construction), seeded."""
    return np.random.default_rng(seed).uniform(size=int(n))
