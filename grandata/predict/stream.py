"""The fused score one output at a time (issue 24): the streaming twin of
:func:`grandata.predict.modelfile.score_dataset`.

:class:`StreamingScore` keeps the last ``max(stat_window, max_window) + 1`` outputs and
computes the features of the newest one with the formulas of
:func:`grandata.predict.features.feature_frame` (sample variance, pandas' bias-corrected
excess kurtosis, the Pearson correlation of the window with its lag-1 copy, the running
maximum of |NME|), so its scores equal the batch scores to rounding (tested). The end of a
slip is found by :class:`StreamingSlipEnds`, the offline rule's end condition evaluated as
soon as its ``window`` future outputs have arrived (at ``end + window``, when ``known_age``
reads it in batch), or told by the caller (``slip_end`` of :meth:`StreamingScore.update`).

Live: ``[live] fused_model`` runs it in ``grandata simulate --live``
(:mod:`grandata.live.fused`, fed the live measures and NMEs of every output once they are
known). Its state (the trailing windows are plain lists, not deques) is saved in the live
checkpoint (:mod:`grandata.live.state`, data only), so a resumed run continues it exactly.
"""
from __future__ import annotations

import functools
from collections.abc import Mapping

import numpy as np
import pandas as pd

from .features import TINY, TINY_VAR, hazard_at
from .modelfile import FusedModel

__all__ = ["StreamingScore", "StreamingSlipEnds"]


class StreamingSlipEnds:
    """The ends of the offline rule's slips (:func:`grandata.regime.offline_slips`), one
    output at a time: :meth:`push` returns the end of a slip at the output where it
    becomes known (``end + window``), else None.

    The rule: a trigger is the first output with |v_x| > v_l after the previous end; the
    end is the first u > trigger with |v_x(u)| < v_l and the mean of |v_x| over the next
    ``window`` outputs < v_l. (Where the slip *starts* does not matter for the ends.)
    """

    def __init__(self, v_l: float, window: int) -> None:
        self.v_l = float(v_l)
        self.w = int(window)
        self.buf: list[float] = []  # |v_x| of outputs t - w .. t (a list: a live checkpoint saves it)
        self.t = -1
        self.trigger: int | None = None
        self.resume = 0  # the next output where a trigger may be

    def push(self, v_x: float) -> int | None:
        self.t += 1
        self.buf.append(abs(float(v_x)))
        del self.buf[:-(self.w + 1)]
        t, w = self.t, self.w
        if self.trigger is None and t >= self.resume and self.buf[-1] > self.v_l:
            self.trigger = t
        if self.trigger is None or len(self.buf) < w + 1:
            return None
        u = t - w
        if u <= self.trigger:
            return None
        b = np.array(self.buf)
        if b[0] < self.v_l and (w == 0 or float(np.mean(b[1:])) < self.v_l):
            self.trigger = None
            self.resume = u + 1
            # a trigger among u + 1 .. t (already seen)
            above = np.flatnonzero(b[1:] > self.v_l)
            if above.size:
                self.trigger = u + 1 + int(above[0])
            return u
        return None


@functools.cache
def _pandas_degenerate() -> tuple[float, bool]:
    """How the installed pandas' rolling kurtosis treats degenerate windows (its rule
    changed in pandas 3): the value of a constant window (-3 in pandas 2, NaN in 3), and
    whether a window of variance <= 1e-14 is NaN (pandas 2's floor; pandas 3 computes it).
    Read once from pandas itself, so that the stream follows the batch features' pandas."""
    k = pd.Series([0.0, 0.0, 0.0, 1e-9, 1.0, 1.0, 1.0, 1.0]).rolling(4).kurt().to_numpy()
    return float(k[7]), bool(np.isnan(k[3]))


def _kurt(x: np.ndarray) -> float:
    """pandas' rolling kurtosis of one full window (bias-corrected excess kurtosis), with
    the installed pandas' rule for a constant or near-constant window
    (:func:`_pandas_degenerate`)."""
    n = x.size
    constant, floor = _pandas_degenerate()
    if np.all(x == x[0]):
        return constant
    d = x - x.mean()
    m2 = float(np.mean(d ** 2))
    m4 = float(np.mean(d ** 4))
    if m2 == 0.0 or (floor and m2 <= 1e-14):
        return float("nan")
    g2 = m4 / m2 ** 2 - 3.0
    return ((n + 1) * g2 + 6) * (n - 1) / ((n - 2) * (n - 3))


def _corr(a: np.ndarray, b: np.ndarray) -> float:
    da, db = a - a.mean(), b - b.mean()
    den = np.sqrt(np.sum(da ** 2) * np.sum(db ** 2))
    return float(np.sum(da * db) / den) if den > 0 else float("nan")


class StreamingScore:
    """Feed outputs one by one; each :meth:`update` returns the fused score of that output."""

    def __init__(self, model: FusedModel, spring: Mapping[str, float] | None = None, *,
                 v_l: float | None = None, window: int | None = None, find_ends: bool = True) -> None:
        """``v_l``, ``window``: the offline rule of the run (the scene's ``[events]``;
        defaults: the paper's); ``find_ends=False``: the slip ends come only from the
        caller (``update(..., slip_end=...)``)."""
        from grandata.regime import DEFAULT_V_L, DEFAULT_WINDOW

        self.ends = StreamingSlipEnds(DEFAULT_V_L if v_l is None else v_l,
                                      DEFAULT_WINDOW if window is None else window)
        self.find_ends = bool(find_ends)
        self.model = model
        self.spec = model.spec
        # trailing windows as lists trimmed on append (not deques: the live checkpoint,
        # grandata.live.state, saves plain data only)
        self._keep = max(self.spec.stat_window, self.spec.max_window) + 1
        self._meas: dict[str, list[float]] = {m: [] for m in self.spec.measures}
        self._nme: dict[str, list[float]] = {k: [] for k in self.spec.nme_keys}
        self._spring = dict(spring) if spring is not None else None
        self.t = -1
        self.last_end: int | None = None

    def features(self, measures: Mapping[str, float], nme: Mapping[str, float], *,
                 time: float | None = None, wall_x: float | None = None,
                 slip_end: int | None = None) -> dict[str, float]:
        """Append one output and return its features (the columns of ``feature_frame``)."""
        self.t += 1
        found = self.ends.push(measures["v_x"]) if self.find_ends else None
        if slip_end is None:
            slip_end = found
        if slip_end is not None:
            self.last_end = int(slip_end)
        row: dict[str, float] = {}
        for k in self.spec.nme_keys:
            a = abs(float(nme[k]))
            self._nme[k].append(a)
            del self._nme[k][:-self.spec.max_window]
            row[f"log_abs_nme_{k}"] = np.log10(a + TINY) if np.isfinite(a) else np.nan
            v = np.array(self._nme[k])
            v = v[np.isfinite(v)]
            row[f"log_max_nme_{k}"] = np.log10(v.max() + TINY) if v.size else np.nan
        row["f_bc"] = float(measures["f_bc"])
        w = self.spec.stat_window
        for m in self.spec.measures:
            self._meas[m].append(float(measures[m]))
            del self._meas[m][:-self._keep]
            buf = np.array(self._meas[m])
            cur = buf[-w:]
            if cur.size == w and np.all(np.isfinite(cur)):
                row[f"log_var_{m}"] = np.log10(max(float(np.var(cur, ddof=1)), 0.0) + TINY_VAR)
                row[f"kurt_{m}"] = _kurt(cur)
            else:
                row[f"log_var_{m}"] = row[f"kurt_{m}"] = np.nan
            prev = buf[-w - 1:-1]
            if buf.size == w + 1 and np.all(np.isfinite(buf)):
                row[f"acf1_{m}"] = _corr(cur, prev)
            else:
                row[f"acf1_{m}"] = np.nan
        row["age"] = float(self.t - self.last_end) if self.last_end is not None else float(self.t)
        if self._spring is not None and time is not None and wall_x is not None:
            s = self._spring
            row["spring_force"] = s["k_spring"] * (s["spring_anchor0"] + s["v_spring"] * float(time) - float(wall_x))
        return {k: (v if np.isfinite(v) else np.nan) for k, v in row.items()}

    def update(self, measures: Mapping[str, float], nme: Mapping[str, float], **kw) -> float:
        """Append one output; its fused score."""
        row = self.features(measures, nme, **kw)
        row["hazard"] = float(hazard_at(self.model.hazard, np.array([row["age"]]))[0])
        return float(self.model.score_frame(pd.DataFrame([row]))[0])
