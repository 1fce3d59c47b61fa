"""The fused score one output at a time (issue 24): the streaming twin of
:func:`grandata.predict.modelfile.score_dataset`.

:class:`StreamingScore` keeps the last ``max(stat_window, max_window) + 1`` outputs and
computes the features of the newest one with the formulas of
:func:`grandata.predict.features.feature_frame` (sample variance, pandas' bias-corrected
excess kurtosis, the Pearson correlation of the window with its lag-1 copy, the running
maximum of |NME|), so its scores equal the batch scores to rounding (tested). The end of a
slip is told by the caller when it becomes known (``slip_end`` of :meth:`StreamingScore.update`,
at ``end + window`` for the offline rule), as ``known_age`` reads it in batch.

Not wired into ``grandata simulate --live`` yet (that path has no streaming offline rule
to give the slip ends).
"""
from __future__ import annotations

from collections import deque
from typing import Mapping

import numpy as np
import pandas as pd

from .features import TINY, TINY_VAR, hazard_at
from .modelfile import FusedModel

__all__ = ["StreamingScore"]


def _kurt(x: np.ndarray) -> float:
    """pandas' rolling kurtosis of one full window (bias-corrected excess kurtosis; NaN
    for a constant window)."""
    n = x.size
    d = x - x.mean()
    m2 = float(np.mean(d ** 2))
    m4 = float(np.mean(d ** 4))
    if m2 <= 1e-14 * max(1.0, float(np.mean(x ** 2))):
        return float("nan")
    g2 = m4 / m2 ** 2 - 3.0
    return ((n + 1) * g2 + 6) * (n - 1) / ((n - 2) * (n - 3))


def _corr(a: np.ndarray, b: np.ndarray) -> float:
    da, db = a - a.mean(), b - b.mean()
    den = np.sqrt(np.sum(da ** 2) * np.sum(db ** 2))
    return float(np.sum(da * db) / den) if den > 0 else float("nan")


class StreamingScore:
    """Feed outputs one by one; each :meth:`update` returns the fused score of that output."""

    def __init__(self, model: FusedModel, spring: Mapping[str, float] | None = None) -> None:
        self.model = model
        self.spec = model.spec
        w = max(self.spec.stat_window, self.spec.max_window) + 1
        self._meas = {m: deque(maxlen=w) for m in self.spec.measures}
        self._nme = {k: deque(maxlen=self.spec.max_window) for k in self.spec.nme_keys}
        self._spring = dict(spring) if spring is not None else None
        self.t = -1
        self.last_end: int | None = None

    def features(self, measures: Mapping[str, float], nme: Mapping[str, float], *,
                 time: float | None = None, wall_x: float | None = None,
                 slip_end: int | None = None) -> dict[str, float]:
        """Append one output and return its features (the columns of ``feature_frame``)."""
        self.t += 1
        if slip_end is not None:
            self.last_end = int(slip_end)
        row: dict[str, float] = {}
        for k in self.spec.nme_keys:
            a = abs(float(nme[k]))
            self._nme[k].append(a)
            row[f"log_abs_nme_{k}"] = np.log10(a + TINY) if np.isfinite(a) else np.nan
            v = np.array(self._nme[k])
            v = v[np.isfinite(v)]
            row[f"log_max_nme_{k}"] = np.log10(v.max() + TINY) if v.size else np.nan
        row["f_bc"] = float(measures["f_bc"])
        w = self.spec.stat_window
        for m in self.spec.measures:
            self._meas[m].append(float(measures[m]))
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
