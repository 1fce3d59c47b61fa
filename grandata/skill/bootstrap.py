r"""Confidence intervals of the area skill by a block bootstrap over slip cycles.

A *slip cycle* is the stick run before a slip together with the slip: cycle c holds the
outputs after the end of the previous forecastable slip up to the end of slip c (the
first cycle starts at the series start, the outputs after the last slip join the last
cycle). Only slips starting at :math:`s \ge H` define cycles (the others are not
forecast, see :mod:`grandata.skill.molchan`). Resampling whole cycles keeps the
correlation of the alarm state inside a cycle (an alarm stays on for H outputs; a
precursor builds up over a cycle) and the one-slip-per-cycle structure.

The area skill is the Mann-Whitney probability
:math:`P(M_{slip} > M_{stick}) + \tfrac12 P(=)`, a ratio of pair counts, so a resample with
cycle multiplicities :math:`w` has area
:math:`w^\top A w / ((w \cdot n_{slip})(w \cdot n_{stick}))` with :math:`A_{cc'}` the
(slip of c, stick output of c') pair score: one matrix of C x C pair counts, then every
resample is a quadratic form (no Molchan curve is rebuilt per resample).

Coverage, measured on synthetic series of independent cycles (tests/skill/test_null_scores.py):
the 90 % percentile interval covers the true area 87.5 % of the time with 40 cycles at
area 0.74; at area 0.88 (a strong precursor seen through H = 10 windows) it covers 85 %
with 40 cycles, 86 % with 120 and about 81 % with 18 (the demo's slip count): the spread is
underestimated by ~10 % when the per-cycle influence is skewed. Read the CIs of an
18-slip run as slightly optimistic.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .molchan import AlarmWindows

__all__ = ["PairCounts", "pair_counts", "bootstrap_area", "cycle_of"]


@dataclass(frozen=True)
class PairCounts:
    """Pair counts by slip cycle (see the module docstring).

    Attributes
    ----------
    A
        (C, C): sum over the slips of cycle c and the stick outputs of cycle c' of
        1(M_slip > M_stick) + 1/2 1(M_slip = M_stick).
    n_slip, n_stick
        (C,): slips and stick outputs per cycle.
    """

    A: np.ndarray
    n_slip: np.ndarray
    n_stick: np.ndarray

    def area(self, w: np.ndarray | None = None) -> np.ndarray:
        """Area skill for cycle multiplicities ``w`` (shape (C,) or (B, C); None: all 1)."""
        if w is None:
            w = np.ones(self.n_slip.size)
        w = np.asarray(w, float)
        if w.ndim == 2:  # resamples: float32 BLAS (pair counts < 2^24 per entry: exact enough)
            num = np.sum((w.astype(np.float32) @ self.A.astype(np.float32)) * w, axis=-1, dtype=np.float64)
        else:
            num = w @ self.A @ w
        den = (w @ self.n_slip) * (w @ self.n_stick)
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(den > 0, num / np.where(den > 0, den, 1.0), np.nan)


def cycle_of(t: np.ndarray, cycle_ends: np.ndarray) -> np.ndarray:
    """Cycle index of outputs ``t``: the first cycle whose end is >= t (the tail after the
    last end joins the last cycle)."""
    return np.minimum(np.searchsorted(cycle_ends, t, side="left"), cycle_ends.size - 1)


def pair_counts(w: AlarmWindows) -> PairCounts:
    """:class:`PairCounts` of the window maxima ``w`` over their slip cycles."""
    ends = w.slip_end
    C = ends.size
    cyc_stick = cycle_of(w.t_stick, ends)
    A = np.zeros((C, C))
    n_stick = np.bincount(cyc_stick, minlength=C).astype(float)
    order = np.argsort(cyc_stick, kind="stable")
    bounds = np.concatenate([[0], np.cumsum(n_stick).astype(np.int64)])
    m_sorted_by_cycle = w.m_stick[order]
    for c in range(C):
        v = np.sort(m_sorted_by_cycle[bounds[c]:bounds[c + 1]])
        lo = np.searchsorted(v, w.m_slip, side="left")
        hi = np.searchsorted(v, w.m_slip, side="right")
        A[:, c] = lo + 0.5 * (hi - lo)  # slip i is the only slip of cycle i
    return PairCounts(A, np.ones(C), n_stick)


def bootstrap_area(
    w: AlarmWindows,
    n_boot: int = 1000,
    level: float = 0.9,
    seed: int = 0,
    return_samples: bool = False,
) -> tuple[float, float, float] | tuple[float, float, float, np.ndarray]:
    """Area skill with a percentile confidence interval from a block bootstrap over slip
    cycles.

    Parameters
    ----------
    w
        Window maxima (:func:`grandata.skill.molchan.alarm_windows`).
    n_boot
        Resamples (each draws C cycles with replacement).
    level
        Confidence level of the interval (0 < level < 1).
    seed
        Seed of the resampling (numpy default_rng): the same inputs give the same CI.

    return_samples
        Also return the resampled areas. Two scores of the same slips and horizon have the
        same cycles, so with one seed they are resampled with the same cycle
        multiplicities: the difference of their samples is the paired bootstrap of the
        difference of their areas (what "a measure beats the null" is read from).

    Returns
    -------
    (area, low, high[, samples])
        The area skill of the data and the ``(1 - level)/2``, ``(1 + level)/2``
        percentiles of the resampled areas.
    """
    if not 0.0 < level < 1.0:
        raise ValueError(f"level: expected a confidence level in (0, 1), got {level!r}")
    if int(n_boot) < 10:
        raise ValueError(f"n_boot: need at least 10 resamples, got {n_boot!r}")
    pc = pair_counts(w)
    C = pc.n_slip.size
    rng = np.random.default_rng(seed)
    areas = np.empty(int(n_boot))
    step = max(1, int(2e7 // max(C * C, 1)))  # keep the (B, C) x (C, C) products small
    for b0 in range(0, int(n_boot), step):
        nb = min(step, int(n_boot) - b0)
        draws = rng.integers(0, C, size=(nb, C)) + C * np.arange(nb)[:, None]  # C cycles per resample
        wts = np.bincount(draws.ravel(), minlength=nb * C).reshape(nb, C).astype(float)
        areas[b0:b0 + nb] = pc.area(wts)
    a = float(pc.area())
    ok = areas[np.isfinite(areas)]
    lo, hi = np.quantile(ok, [(1 - level) / 2, (1 + level) / 2])
    if return_samples:
        return a, float(lo), float(hi), areas
    return a, float(lo), float(hi)
