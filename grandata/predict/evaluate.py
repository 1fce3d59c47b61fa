"""Held-out forecast skill of a score over several runs (issue 24).

The Molchan diagram and the area skill of :mod:`grandata.skill` are defined on one series;
over several held-out runs the window maxima of each run are computed on that run alone
(no window crosses from one run into the next) and pooled: the stick outputs and the
forecastable slips of every run together, the slip cycles of every run the blocks of the
bootstrap (:func:`grandata.skill.bootstrap_area`). With one seed of the resampling, two
scores of the same runs draw the same cycles, so the difference of their samples is the
paired bootstrap of the difference of their areas.
"""
from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from grandata.skill import alarm_windows, area_skill, bootstrap_area
from grandata.skill.molchan import AlarmWindows, molchan_of

__all__ = ["pooled_windows", "pooled_skill", "paired_difference"]


def pooled_windows(scores: Sequence[np.ndarray], slips: Sequence[np.ndarray], horizon: int) -> AlarmWindows:
    """The window maxima of each run's score, pooled with the runs' outputs offset."""
    if len(scores) != len(slips) or not scores:
        raise ValueError(f"scores: {len(scores)} series for {len(slips)} slip tables")
    parts = [alarm_windows(np.asarray(s, float), sl, horizon) for s, sl in zip(scores, slips)]
    off = np.concatenate([[0], np.cumsum([np.asarray(s).size for s in scores])[:-1]])
    srow = np.concatenate([[0], np.cumsum([np.asarray(sl).shape[0] for sl in slips])[:-1]])
    cat = np.concatenate
    return AlarmWindows(
        cat([w.m_stick for w in parts]),
        cat([w.t_stick + o for w, o in zip(parts, off)]),
        cat([w.m_slip for w in parts]),
        cat([w.slip_index + r for w, r in zip(parts, srow)]),
        cat([w.slip_end + o for w, o in zip(parts, off)]),
        np.unique(cat([w.thresholds for w in parts])),
        int(horizon),
    )


def pooled_skill(scores: Sequence[np.ndarray], slips: Sequence[np.ndarray], horizon: int,
                 n_boot: int = 1000, seed: int = 0, level: float = 0.9):
    """(area, low, high, samples) of the pooled Molchan diagram; ``area`` equals
    :func:`grandata.skill.area_skill` of the pooled diagram."""
    w = pooled_windows(scores, slips, horizon)
    a, lo, hi, samples = bootstrap_area(w, n_boot=n_boot, level=level, seed=seed, return_samples=True)
    a_curve = area_skill(molchan_of(w))
    if not np.isclose(a, a_curve, rtol=0, atol=1e-9):
        raise RuntimeError(f"pooled area skill: pair counts {a} != curve {a_curve}")
    return a, lo, hi, samples


def paired_difference(samples_a: np.ndarray, samples_b: np.ndarray, level: float = 0.9) -> tuple[float, float]:
    """Percentile CI of area(a) - area(b) from paired bootstrap samples."""
    d = np.asarray(samples_a) - np.asarray(samples_b)
    d = d[np.isfinite(d)]
    lo, hi = np.quantile(d, [(1 - level) / 2, (1 + level) / 2])
    return float(lo), float(hi)
