"""The fused warning (issue 24): "a slip starts within H outputs" from every causal feature.

:func:`design` stacks the features (:mod:`grandata.predict.features`) of several runs with
the renewal hazard of the training gaps (``hazard``) and the label. Two classifiers:

* :class:`LogisticModel` -- median imputation, standardisation, an L2 logistic regression
  (scikit-learn's ``lbfgs``, ``C = 1``); its parameters are the whole model, so the model
  file (:mod:`grandata.predict.modelfile`) stores it exactly and :meth:`LogisticModel.score`
  evaluates it with numpy alone (no scikit-learn at scoring time);
* :func:`fit_boosting` -- scikit-learn's ``HistGradientBoostingClassifier`` (NaN handled
  natively, fixed ``random_state``), for the comparison only: the model file holds the
  logistic model (its trees are not exported).

Outputs inside a slip are kept in training (an alarm raised there covers the stick outputs
after it); the label is 1 when a slip starts in (t, t + H].
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any
from collections.abc import Sequence

import numpy as np
import pandas as pd

from .features import FeatureSpec, RunData, feature_frame, hazard_at, labels

__all__ = ["Design", "design", "training_gaps", "LogisticModel", "fit_logistic", "fit_boosting"]


@dataclass
class Design:
    """Stacked rows of several runs: features ``X``, label ``y``, and the run of each row."""

    X: pd.DataFrame
    y: np.ndarray
    run: np.ndarray
    lengths: list[int] = field(default_factory=list)

    def split(self, values: np.ndarray) -> list[np.ndarray]:
        """``values`` (one per row) cut back into one array per run."""
        return np.split(np.asarray(values), np.cumsum(self.lengths)[:-1])


def training_gaps(runs: Sequence[RunData]) -> np.ndarray:
    """Gaps (next start - previous end) between consecutive slips of every run, pooled."""
    gs = [r.slips[1:, 0] - r.slips[:-1, 1] for r in runs if r.slips.shape[0] >= 2]
    g = np.concatenate(gs) if gs else np.zeros(0, np.int64)
    if g.size == 0:
        raise ValueError("training runs: need at least one pair of consecutive slips")
    return g.astype(np.int64)


def design(runs: Sequence[RunData], horizon: int, hazard: np.ndarray,
           spec: FeatureSpec = FeatureSpec()) -> Design:
    """Features (plus ``hazard``: the renewal hazard table read at the causal age) and
    labels of every output of every run."""
    frames, ys, idx, lens = [], [], [], []
    for i, r in enumerate(runs):
        df = feature_frame(r, spec)
        df["hazard"] = hazard_at(hazard, df["age"].to_numpy())
        frames.append(df)
        ys.append(labels(r.n, r.slips, horizon))
        idx.append(np.full(r.n, i))
        lens.append(r.n)
    X = pd.concat(frames, ignore_index=True)
    return Design(X, np.concatenate(ys), np.concatenate(idx), lens)


@dataclass
class LogisticModel:
    """A logistic regression on standardised, median-imputed features: every parameter."""

    features: list[str]
    median: np.ndarray
    mean: np.ndarray
    scale: np.ndarray
    coef: np.ndarray
    intercept: float

    def _z(self, X: pd.DataFrame) -> np.ndarray:
        missing = [f for f in self.features if f not in X.columns]
        if missing:
            raise ValueError(f"features: the model needs {missing}, which the data lack")
        a = X[self.features].to_numpy(dtype=float)
        a = np.where(np.isfinite(a), a, self.median[None, :])
        return (a - self.mean[None, :]) / self.scale[None, :]

    def score(self, X: pd.DataFrame) -> np.ndarray:
        """P(slip start within H) of every row (numpy only)."""
        eta = self._z(X) @ self.coef + self.intercept
        return 1.0 / (1.0 + np.exp(-eta))

    def to_dict(self) -> dict[str, Any]:
        return {"features": list(self.features), "median": self.median.tolist(),
                "mean": self.mean.tolist(), "scale": self.scale.tolist(),
                "coef": self.coef.tolist(), "intercept": float(self.intercept)}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> LogisticModel:
        f = [str(x) for x in d["features"]]
        arrs = [np.asarray(d[k], dtype=float) for k in ("median", "mean", "scale", "coef")]
        for k, a in zip(("median", "mean", "scale", "coef"), arrs):
            if a.shape != (len(f),):
                raise ValueError(f"{k}: expected {len(f)} values (one per feature), got shape {a.shape}")
            if not np.all(np.isfinite(a)):
                raise ValueError(f"{k}: non-finite value")
        if np.any(arrs[2] <= 0):
            raise ValueError("scale: must be > 0")
        b = float(d["intercept"])
        if not np.isfinite(b):
            raise ValueError("intercept: non-finite value")
        return cls(f, *arrs, b)


def _check_xy(X: pd.DataFrame, y: np.ndarray) -> None:
    if len(X) != len(y) or len(X) == 0:
        raise ValueError(f"training data: {len(X)} rows of features for {len(y)} labels")
    if np.unique(y).size < 2:
        raise ValueError("training data: the labels hold one class only (no slip within H?)")


def fit_logistic(X: pd.DataFrame, y: np.ndarray, features: Sequence[str] | None = None,
                 C: float = 1.0) -> LogisticModel:
    """Fit :class:`LogisticModel` (deterministic: lbfgs from zero)."""
    from sklearn.linear_model import LogisticRegression

    f = list(features) if features is not None else list(X.columns)
    _check_xy(X, y)
    a = X[f].to_numpy(dtype=float)
    med = np.nanmedian(np.where(np.isfinite(a), a, np.nan), axis=0)
    med = np.where(np.isfinite(med), med, 0.0)
    a = np.where(np.isfinite(a), a, med[None, :])
    mu = a.mean(axis=0)
    sd = a.std(axis=0)
    sd = np.where(sd > 0, sd, 1.0)
    z = (a - mu) / sd
    lr = LogisticRegression(C=C, max_iter=2000, solver="lbfgs")
    lr.fit(z, y)
    return LogisticModel(f, med, mu, sd, lr.coef_[0].astype(float), float(lr.intercept_[0]))


def fit_boosting(X: pd.DataFrame, y: np.ndarray, seed: int = 0, features: Sequence[str] | None = None,
                 stride: int = 5):
    """A ``HistGradientBoostingClassifier`` (150 iterations of 15-leaf trees, no early
    stopping, ``random_state=seed``) on every ``stride``-th row (consecutive outputs are
    nearly copies of each other: the stride costs little and saves the time of a loaded
    machine). Returns the fitted estimator (``predict_proba``)."""
    from sklearn.ensemble import HistGradientBoostingClassifier

    f = list(features) if features is not None else list(X.columns)
    _check_xy(X, y)
    m = HistGradientBoostingClassifier(max_iter=150, learning_rate=0.05, max_leaf_nodes=15,
                                       min_samples_leaf=40, l2_regularization=1.0,
                                       early_stopping=False, random_state=seed)
    m.fit(X[f].to_numpy(dtype=float)[::stride], np.asarray(y)[::stride])
    m.feature_names_ = f  # type: ignore[attr-defined]
    return m
