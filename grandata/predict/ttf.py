"""Time-to-failure regression (issue 24; Rouet-Leduc et al. 2017's framing).

The target at output t is the number of outputs until the next slip start after t
(:func:`grandata.predict.features.time_to_next`); it is scored on the *stick* outputs
(outside every slip's closed [start, end], before the last slip start), where a forecast is
asked for. The phase of a stick output is the fraction of its stick interval elapsed,
(t - previous end) / (next start - previous end), in hindsight: it only bins the errors.

* :func:`fit_ttf` -- a ``HistGradientBoostingRegressor`` (squared error, fixed seed) on the
  causal features;
* :func:`renewal_ttf` -- the renewal null's own prediction: the conditional mean of the time
  left given the age u since the last slip's end, :math:`E[g - u \\mid g > u]` over the
  training gaps g (the age known at t, as the renewal null of :mod:`grandata.skill` reads
  it; beyond the longest training gap the null predicts 1 output: imminent);
* :func:`ttf_table` -- R^2 and the mean absolute error, overall and per phase quarter.
"""
from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pandas as pd

__all__ = ["stick_rows", "phase", "fit_ttf", "renewal_ttf", "true_age", "ttf_table"]


def stick_rows(n: int, slips: np.ndarray) -> np.ndarray:
    """Boolean mask of the stick outputs after the first slip's end and before the last
    slip's start (a previous end and a next start both exist)."""
    t = np.arange(n)
    m = np.zeros(n, bool)
    for (_s0, e0), (s1, _) in zip(slips[:-1], slips[1:]):
        m[(t > e0) & (t < s1)] = True
    return m


def true_age(n: int, slips: np.ndarray) -> np.ndarray:
    """Outputs since the end of the last slip with end <= t (NaN before the first end)."""
    t = np.arange(n)
    ends = slips[:, 1]
    k = np.searchsorted(ends, t, side="right") - 1
    return np.where(k >= 0, t - ends[np.maximum(k, 0)], np.nan).astype(float)


def phase(n: int, slips: np.ndarray) -> np.ndarray:
    """Fraction of the stick interval elapsed at each stick output (NaN elsewhere)."""
    out = np.full(n, np.nan)
    t = np.arange(n)
    for (_s0, e0), (s1, _) in zip(slips[:-1], slips[1:]):
        sel = (t > e0) & (t < s1)
        out[sel] = (t[sel] - e0) / float(s1 - e0)
    return out


def fit_ttf(X: pd.DataFrame, target: np.ndarray, seed: int = 0, stride: int = 5):
    """A gradient-boosting regressor of the time to the next slip start (every
    ``stride``-th row, as :func:`grandata.predict.fused.fit_boosting`)."""
    from sklearn.ensemble import HistGradientBoostingRegressor

    ok = np.isfinite(target)
    m = HistGradientBoostingRegressor(max_iter=150, learning_rate=0.05, max_leaf_nodes=15,
                                      min_samples_leaf=40, l2_regularization=1.0,
                                      early_stopping=False, random_state=seed)
    m.fit(X.to_numpy(dtype=float)[ok][::stride], target[ok][::stride])
    return m


def renewal_ttf(age: np.ndarray, gaps: np.ndarray) -> np.ndarray:
    """:math:`E[g - u \\mid g > u]` of the training gaps at each age u (NaN for a NaN age)."""
    g = np.sort(np.asarray(gaps, float))
    a = np.asarray(age, float)
    out = np.full(a.shape, np.nan)
    ok = np.isfinite(a)
    csum = np.concatenate([[0.0], np.cumsum(g)])
    i = np.searchsorted(g, a[ok], side="right")  # gaps > u are g[i:]
    cnt = g.size - i
    tail = csum[-1] - csum[i]
    with np.errstate(invalid="ignore", divide="ignore"):
        out[ok] = np.where(cnt > 0, tail / np.maximum(cnt, 1) - a[ok], 1.0)
    return out


def _r2(y: np.ndarray, p: np.ndarray) -> float:
    ss = float(np.sum((y - y.mean()) ** 2))
    return float(1.0 - np.sum((y - p) ** 2) / ss) if ss > 0 else float("nan")


def ttf_table(y: np.ndarray, preds: dict[str, np.ndarray], ph: np.ndarray,
              bins: Sequence[float] = (0.0, 0.25, 0.5, 0.75, 1.0)) -> pd.DataFrame:
    """R^2 and mean absolute error (outputs) of each prediction, overall and per phase bin."""
    rows = []
    for name, p in preds.items():
        ok = np.isfinite(y) & np.isfinite(p) & np.isfinite(ph)
        row = {"model": name, "n": int(ok.sum()), "r2": _r2(y[ok], p[ok]),
               "mae": float(np.mean(np.abs(y[ok] - p[ok])))}
        for lo, hi in zip(bins[:-1], bins[1:]):
            sel = ok & (ph >= lo) & (ph < hi if hi < 1 else ph <= hi)
            row[f"mae_{lo:.2f}-{hi:.2f}"] = float(np.mean(np.abs(y[sel] - p[sel]))) if sel.any() else float("nan")
            row[f"r2_{lo:.2f}-{hi:.2f}"] = _r2(y[sel], p[sel]) if sel.sum() > 1 else float("nan")
        rows.append(row)
    return pd.DataFrame(rows)
