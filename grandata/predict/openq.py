"""The paper's open question (issue 24): which local changes grow into slips?

A *local change* is a W2B0 event (discount path, at its T_e^c, as ``events.nc`` stores it)
that overlaps no f_plr event (:func:`grandata.events.local_changes`, the paper's sec. III.A).
That class is defined in hindsight (the f_plr event may come later in the W2B0 event); the
*prediction* reads only the causal features at the W2B0 event's detection time t0 (its
start: the first output with :math:`|NME| \\ge T_e`, known at t0). The label is "a slip
starts in (t0, t0 + H]". Local changes that start inside a slip ([start, end]) are left out:
the slip is already under way.

The comparison is "every W2B0 event": alarming at each one has recall 1 and the precision of
the base rate; any subset picked at random has that precision at every recall. The
classifier's precision at a given recall (the threshold set on the held-out scores to reach
that recall) is read against it, with a bootstrap CI over the events.
"""
from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pandas as pd

from grandata.events import local_changes

from .features import RunData, labels

__all__ = ["event_rows", "precision_at_recall", "average_precision", "bootstrap_pr", "permutation_importance"]


def _inside_slip(t: np.ndarray, slips: np.ndarray) -> np.ndarray:
    j = np.searchsorted(slips[:, 0], t, side="right") - 1
    return (j >= 0) & (t <= slips[np.maximum(j, 0), 1])


def event_rows(run: RunData, horizon: int, *, local_only: bool = True) -> pd.DataFrame:
    """Detection times of the W2B0 events of a run (local changes only by default) outside
    slips, with their label (a slip starts in (t0, t0 + H])."""
    if run.w2b0_events is None or run.f_plr_events is None:
        raise ValueError(f"{run.path}: the W2B0 / f_plr event tables (groups dlm/w2b0, "
                         f"dlm/f_plr: event_start) are missing")
    ev = local_changes(run.w2b0_events, run.f_plr_events) if local_only else run.w2b0_events
    t0 = ev["start"].to_numpy(np.int64)
    keep = ~_inside_slip(t0, run.slips) if run.slips.size else np.ones(t0.size, bool)
    t0 = t0[keep]
    y = labels(run.n, run.slips, horizon)[t0]
    return pd.DataFrame({"t0": t0, "y": y.astype(np.int8), "size": (ev["end"].to_numpy() - ev["start"].to_numpy())[keep]})


def precision_at_recall(score: np.ndarray, y: np.ndarray, recall: float) -> tuple[float, float, float]:
    """(precision, recall reached, threshold) of the lowest-alarm threshold whose recall
    is >= ``recall`` (ties at the threshold all alarmed)."""
    s = np.asarray(score, float)
    y = np.asarray(y).astype(bool)
    if y.sum() == 0:
        return float("nan"), float("nan"), float("nan")
    pos = np.sort(s[y])[::-1]
    k = int(np.ceil(recall * pos.size)) - 1
    th = pos[max(k, 0)]
    alarm = s >= th
    return float(y[alarm].mean()), float(alarm[y].mean()), float(th)


def average_precision(score: np.ndarray, y: np.ndarray) -> float:
    """Area under the precision-recall curve (step-wise, as scikit-learn's)."""
    from sklearn.metrics import average_precision_score

    y = np.asarray(y).astype(int)
    return float(average_precision_score(y, score)) if 0 < y.sum() < y.size else float("nan")


def bootstrap_pr(score: np.ndarray, y: np.ndarray, recalls: Sequence[float], n_boot: int = 1000,
                 seed: int = 0, level: float = 0.9) -> dict[str, list[float]]:
    """Precision at each recall, the base rate and the average precision with percentile CIs
    from resampling the events."""
    s = np.asarray(score, float)
    y = np.asarray(y).astype(int)
    rng = np.random.default_rng(seed)
    q = [(1 - level) / 2, (1 + level) / 2]
    out: dict[str, list[float]] = {}
    samples: dict[str, list[float]] = {f"precision@{r}": [] for r in recalls}
    samples["base_rate"] = []
    samples["average_precision"] = []
    for _ in range(int(n_boot)):
        i = rng.integers(0, s.size, s.size)
        for r in recalls:
            samples[f"precision@{r}"].append(precision_at_recall(s[i], y[i], r)[0])
        samples["base_rate"].append(float(y[i].mean()))
        samples["average_precision"].append(average_precision(s[i], y[i]))
    point = {f"precision@{r}": precision_at_recall(s, y, r)[0] for r in recalls}
    point["base_rate"] = float(y.mean())
    point["average_precision"] = average_precision(s, y)
    for k, v in samples.items():
        a = np.asarray(v, float)
        a = a[np.isfinite(a)]
        lo, hi = np.quantile(a, q) if a.size else (np.nan, np.nan)
        out[k] = [float(point[k]), float(lo), float(hi)]
    return out


def permutation_importance(predict, X: pd.DataFrame, y: np.ndarray, n_repeats: int = 20,
                           seed: int = 0) -> pd.DataFrame:
    """Drop of the average precision when one feature's column is shuffled (mean and std
    over ``n_repeats`` shuffles); ``predict(X) -> score``."""
    rng = np.random.default_rng(seed)
    base = average_precision(predict(X), y)
    rows = []
    for c in X.columns:
        drops = []
        for _ in range(n_repeats):
            Xp = X.copy()
            Xp[c] = rng.permutation(Xp[c].to_numpy())
            drops.append(base - average_precision(predict(Xp), y))
        rows.append({"feature": c, "importance": float(np.mean(drops)), "std": float(np.std(drops))})
    return pd.DataFrame(rows).sort_values("importance", ascending=False, ignore_index=True)
