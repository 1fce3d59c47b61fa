"""Diagnostics of the NME over stick windows (the paper's model choice, section II.C.3).

"If the model is a good fit for the data, then the NMEs are uncorrelated and they are
distributed according to the standard normal distribution. We use the Ljung-Box
statistic to test for possible autocorrelation and the Shapiro-Wilk test to see if the
normalized errors are distributed according to the standard normal distribution."

* Ljung-Box (``statsmodels.stats.diagnostic.acorr_ljungbox``) is computed on each stick
  window separately (autocorrelation across a slip means nothing) and pooled: the
  statistics of independent windows add, and so do their degrees of freedom,
  ``Q = sum_w Q_w ~ chi2(lags * n_windows)``. ``lb_ratio = Q / df`` (about 1 for white
  noise) is what the model ranking uses.
* Shapiro-Wilk (``scipy.stats.shapiro``) on the pooled stick samples; above 5000 samples
  (where scipy's p-value is not reliable) an evenly spaced subsample of 5000 is tested.

Shapiro-Wilk tests normality, not unit variance: under the paper's prior the stick NME is
far below 1 in raw units, which neither test sees; ``nme_std`` reports it.

``burn_in`` drops the first samples of each window (the filter re-adapting after a
slip) and ``skip`` the start of the whole series.
"""
from __future__ import annotations

from typing import Any
from collections.abc import Sequence

import numpy as np
import xarray as xr

__all__ = ["stick_windows", "ljung_box", "shapiro_wilk", "diagnostics", "plot_diagnostics",
           "pooled_acf"]


def _as_1d(x: Any, name: str) -> np.ndarray:
    a = np.asarray(x.values if isinstance(x, xr.DataArray) else x)
    if a.ndim != 1:
        raise ValueError(f"{name} must be one-dimensional, got shape {a.shape}")
    return a


def _mask(stick: Any, n: int) -> np.ndarray:
    if stick is None:
        return np.ones(n, dtype=bool)
    m = _as_1d(stick, "stick")
    if m.dtype != bool:
        raise TypeError(f"stick must be a boolean mask (True = stick), got dtype {m.dtype}")
    if m.size != n:
        raise ValueError(f"stick has {m.size} samples, the NME {n}")
    return m


def stick_windows(stick: Any, *, min_length: int = 1) -> np.ndarray:
    """Runs of True in a boolean mask, as inclusive ``(start, end)`` rows (int64, shape (k, 2))."""
    m = _as_1d(stick, "stick")
    if m.dtype != bool:
        raise TypeError(f"stick must be a boolean mask, got dtype {m.dtype}")
    if m.size == 0:
        return np.zeros((0, 2), dtype=np.int64)
    d = np.diff(np.concatenate([[False], m, [False]]).astype(np.int8))
    starts = np.flatnonzero(d == 1)
    ends = np.flatnonzero(d == -1) - 1
    keep = (ends - starts + 1) >= min_length
    return np.stack([starts[keep], ends[keep]], axis=1).astype(np.int64)


def _segments(nme: np.ndarray, stick: np.ndarray, burn_in: int, skip: int) -> list[np.ndarray]:
    segs = []
    for s, e in stick_windows(stick):
        s = max(s + burn_in, skip)
        if s > e:
            continue
        x = nme[s : e + 1]
        x = x[np.isfinite(x)]
        if x.size:
            segs.append(x)
    return segs


def ljung_box(nme: Any, stick: Any = None, *, lags: int = 20, burn_in: int = 0, skip: int = 0) -> dict[str, float]:
    """Pooled Ljung-Box test of the NME over stick windows.

    Parameters
    ----------
    nme : array_like
        Normalized model errors (NaN skipped: a window's NaNs are dropped before the test).
    stick : boolean array_like, optional
        Stick mask (default: the whole series is one window).
    lags : int
        Number of autocorrelation lags in each window's statistic.
    burn_in : int
        Samples dropped at the start of every window.
    skip : int
        Samples dropped at the start of the series.

    Returns
    -------
    dict
        ``lb_stat`` (pooled Q), ``lb_df``, ``lb_pvalue``, ``lb_ratio`` (Q/df),
        ``lb_windows`` (windows long enough: more than ``2 lags`` samples), ``lb_n``.
    """
    from scipy.stats import chi2
    from statsmodels.stats.diagnostic import acorr_ljungbox

    if lags < 1:
        raise ValueError(f"lags must be >= 1, got {lags}")
    x = _as_1d(nme, "nme").astype(float)
    segs = [s for s in _segments(x, _mask(stick, x.size), burn_in, skip) if s.size > 2 * lags]
    Q = 0.0
    n = 0
    for s in segs:
        if np.all(s == s[0]):
            continue  # a constant window has no autocorrelation to speak of
        r = acorr_ljungbox(s, lags=[lags], return_df=True)
        Q += float(r["lb_stat"].iloc[0])
        n += s.size
    k = sum(1 for s in segs if not np.all(s == s[0]))
    df = lags * k
    if df == 0:
        return {"lb_stat": np.nan, "lb_df": 0, "lb_pvalue": np.nan, "lb_ratio": np.nan, "lb_windows": 0, "lb_n": 0}
    return {"lb_stat": Q, "lb_df": df, "lb_pvalue": float(chi2.sf(Q, df)), "lb_ratio": Q / df, "lb_windows": k,
            "lb_n": n}


def shapiro_wilk(nme: Any, stick: Any = None, *, burn_in: int = 0, skip: int = 0,
                 max_samples: int = 5000) -> dict[str, float]:
    """Shapiro-Wilk normality test of the pooled stick-window NME.

    Returns
    -------
    dict
        ``sw_stat`` (W, 1 for a perfect normal sample), ``sw_pvalue``, ``sw_n`` (samples
        tested), ``nme_mean``, ``nme_std`` (of all pooled samples).
    """
    from scipy.stats import shapiro

    x = _as_1d(nme, "nme").astype(float)
    segs = _segments(x, _mask(stick, x.size), burn_in, skip)
    pool = np.concatenate(segs) if segs else np.zeros(0)
    out = {"nme_mean": float(pool.mean()) if pool.size else np.nan,
           "nme_std": float(pool.std()) if pool.size else np.nan}
    if pool.size < 3 or np.all(pool == pool[0]):
        out.update({"sw_stat": np.nan, "sw_pvalue": np.nan, "sw_n": int(pool.size)})
        return out
    if pool.size > max_samples:
        pool = pool[np.linspace(0, pool.size - 1, max_samples).round().astype(np.int64)]
    W, p = shapiro(pool)
    out.update({"sw_stat": float(W), "sw_pvalue": float(p), "sw_n": int(pool.size)})
    return out


def diagnostics(nme: Any, stick: Any = None, *, lags: int = 20, burn_in: int = 0, skip: int = 0) -> dict[str, float]:
    """Ljung-Box and Shapiro-Wilk of the NME over stick windows, in one dict."""
    out = ljung_box(nme, stick, lags=lags, burn_in=burn_in, skip=skip)
    out.update(shapiro_wilk(nme, stick, burn_in=burn_in, skip=skip))
    return out


def pooled_acf(segs: Sequence[np.ndarray], lags: int) -> tuple[np.ndarray, int]:
    """ACF pooled over segments: each segment's lag products (its own mean removed), summed
    over segments and divided by their summed variance; statsmodels' ``acf`` per segment,
    weighted by its sum of squares. Returns ``(acf[0..lags], samples)`` (``samples`` 0: no
    variance at all, ``acf`` zeros)."""
    from statsmodels.tsa.stattools import acf as sm_acf

    num = np.zeros(lags + 1)
    den = 0.0
    n = 0
    for s in segs:
        s = np.asarray(s, dtype=np.float64)
        c = s - s.mean()
        d = float(c @ c)
        n += s.size
        den += d
        if s.size >= 2 and d > 0:
            m = min(lags, s.size - 1)
            num[: m + 1] += sm_acf(s, nlags=m, fft=m > 20) * d
    return (num / den, n) if den > 0 else (num, 0)


def plot_diagnostics(nme: Any, stick: Any = None, *, lags: int = 40, burn_in: int = 0, skip: int = 0,
                     title: str | None = None, max_points: int = 5000):
    """Q-Q plot (against the standard normal) and ACF of the stick-window NME.

    The NME is standardized by its own pooled standard deviation for the Q-Q plot (the
    paper's prior gives it a spread far from 1; the line is y = x). The ACF pools the
    windows (lag products within windows only) with the +-1.96/sqrt(n) white-noise
    band. Returns a :class:`matplotlib.figure.Figure` (no pyplot state, nothing shown).
    """
    from matplotlib.figure import Figure
    from scipy.stats import norm

    x = _as_1d(nme, "nme").astype(float)
    segs = _segments(x, _mask(stick, x.size), burn_in, skip)
    fig = Figure(figsize=(9, 3.6), layout="constrained")
    ax1, ax2 = fig.subplots(1, 2)
    pool = np.concatenate(segs) if segs else np.zeros(0)
    if pool.size >= 3 and pool.std() > 0:
        z = (pool - pool.mean()) / pool.std()
        if z.size > max_points:
            z = z[np.linspace(0, z.size - 1, max_points).round().astype(np.int64)]
        z = np.sort(z)
        p = (np.arange(1, z.size + 1) - 0.5) / z.size
        th = norm.ppf(p)
        ax1.plot(th, z, ".", ms=2)
        lim = [min(th[0], z[0]), max(th[-1], z[-1])]
        ax1.plot(lim, lim, "k--", lw=0.8)
    ax1.set_xlabel("standard normal quantile")
    ax1.set_ylabel("standardized NME quantile")
    ax1.set_title(f"Q-Q (std(NME) = {pool.std():.3g})" if pool.size else "Q-Q (no data)")
    acf, n = pooled_acf(segs, lags)
    if n:
        ax2.vlines(np.arange(lags + 1), 0, acf)
        ax2.axhline(0, color="k", lw=0.5)
        band = 1.96 / np.sqrt(n)
        ax2.axhspan(-band, band, color="C0", alpha=0.2)
    ax2.set_xlabel("lag (samples)")
    ax2.set_ylabel("autocorrelation")
    ax2.set_title("ACF over stick windows")
    if title:
        fig.suptitle(title)
    return fig
