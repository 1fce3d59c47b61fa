"""The stick regime of a run: its windows, its spectra, its amplitude.

The paper describes its layer by what it does between slips: during the stick regime
``v_x`` "oscillates with decreasing amplitude around a roughly constant value" below the
offline threshold ``v_l``, with a dominant angular frequency of 0.2476 rad/output, and
``f_plr`` and W2B0 oscillate at 0.5401 and 0.5387 rad/output (sec. II.C.2). These
functions measure the same observables on any run, from its offline slips:

* :func:`stick_windows` -- the half-open intervals between offline slips;
* :func:`stick_spectrum` -- the Welch power spectrum of a series over the segments that lie
  wholly inside stick windows (each segment linearly detrended and Hann-tapered, so slips
  and the slow loading trend cannot dominate it);
* :func:`stick_frequency` -- the peak of that spectrum and the share of its power in
  frequency bands;
* :func:`stick_quantile` -- a quantile of ``|y|`` over the stick windows (e.g. the 99th
  percentile of ``|v_x|``, which the paper's offline rule needs below ``v_l``).

They are what ``experiments/paper_scene.py`` uses to calibrate the paper scene, and
they take plain arrays, so they apply to runs that grandata did not simulate.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

__all__ = ["stick_windows", "stick_mask", "stick_spectrum", "segment_periodograms", "spectral_line",
           "stick_frequency", "stick_quantile", "StickFrequency", "DEFAULT_BANDS", "segment_power"]

#: frequency bands (rad/output) of :func:`stick_frequency`'s power shares; 0.15-0.35
#: holds the paper's v_x frequency (0.2476), 0.35-0.8 its f_plr and W2B0 frequencies (0.54)
DEFAULT_BANDS: tuple[tuple[float, float], ...] = (
    (0.0, 0.05), (0.05, 0.15), (0.15, 0.35), (0.35, 0.8), (0.8, math.pi))


def stick_windows(slips: pd.DataFrame, n: int, *, settle: int = 0,
                  min_length: int = 1) -> np.ndarray:
    """Half-open sample intervals ``[a, b)`` between the offline slips of a series.

    Parameters
    ----------
    slips
        Offline slips (:func:`grandata.regime.offline_slips`), with inclusive ``start`` and
        ``end`` sample indices.
    n
        Length of the series.
    settle
        Samples dropped after each slip's end (0: the ringing after a slip belongs to the
        stick regime, as in the paper's fig. 2).
    min_length
        Windows shorter than this are left out.

    Returns
    -------
    numpy.ndarray
        ``(k, 2)`` int64 array of ``[a, b)`` intervals, sorted; the stretch before the first
        slip and after the last one count as windows too.
    """
    if n < 0:
        raise ValueError(f"n must be >= 0, got {n}")
    if settle < 0 or min_length < 1:
        raise ValueError(f"settle must be >= 0 and min_length >= 1, got {settle}, {min_length}")
    starts = np.asarray(slips["start"], dtype=np.int64) if len(slips) else np.empty(0, np.int64)
    ends = np.asarray(slips["end"], dtype=np.int64) if len(slips) else np.empty(0, np.int64)
    a = np.concatenate([[0], ends + 1 + settle])
    b = np.concatenate([starts, [n]])
    keep = (b - a) >= min_length
    return np.stack([a[keep], b[keep]], axis=1).astype(np.int64).reshape(-1, 2)


def stick_mask(windows: np.ndarray, n: int) -> np.ndarray:
    """Boolean mask of length ``n``: True on the samples of the half-open ``windows``.

    With the windows of :func:`stick_windows` (``settle=0``) this is "not inside an offline
    slip", the mask the statsmodels fit and the model diagnostics use.
    """
    w = np.asarray(windows, dtype=np.int64).reshape(-1, 2)
    if w.size and (w[:, 0].min() < 0 or w[:, 1].max() > n or (w[:, 1] < w[:, 0]).any()):
        raise ValueError(f"windows must satisfy 0 <= a <= b <= {n}")
    d = np.zeros(n + 1, dtype=np.int64)
    np.add.at(d, w[:, 0], 1)
    np.add.at(d, w[:, 1], -1)
    return np.cumsum(d[:-1]) > 0


def _segments(windows: np.ndarray, segment: int) -> list[tuple[int, int]]:
    out: list[tuple[int, int]] = []
    for a, b in np.asarray(windows, dtype=np.int64).reshape(-1, 2):
        k = (int(b) - int(a)) // segment
        # centre the segments in the window (the ends touch slips)
        off = int(a) + ((int(b) - int(a)) - k * segment) // 2
        out.extend((off + i * segment, off + (i + 1) * segment) for i in range(k))
    return out


def stick_spectrum(y: Any, windows: np.ndarray, *, segment: int = 512,
                   detrend: str = "linear") -> tuple[np.ndarray, np.ndarray, int]:
    """Welch power spectrum of ``y`` over the segments inside stick windows.

    Each window holds ``floor(length / segment)`` non-overlapping segments (centred in
    it); each segment is detrended (its mean or its least-squares line removed),
    multiplied by a Hann taper and Fourier transformed; the periodograms are averaged.

    Parameters
    ----------
    y
        The series, one value per output (NaN not allowed inside a used segment).
    windows
        ``(k, 2)`` half-open intervals, e.g. from :func:`stick_windows`.
    segment
        Segment length (samples); the frequency resolution is ``2 pi / segment``.
    detrend : {"linear", "mean"}
        What each segment loses before the FFT.

    Returns
    -------
    omega, power, n_segments
        Angular frequencies (rad/sample, ``0 .. pi``), the mean periodogram, and the number
        of segments averaged (0: no window holds a segment; ``power`` is then all NaN).
    """
    omega, P = segment_periodograms(y, windows, segment, detrend=detrend)
    if P.shape[0] == 0:
        return omega, np.full(omega.shape, np.nan), 0
    return omega, P.mean(axis=0), P.shape[0]


def segment_periodograms(y: Any, windows: np.ndarray, segment: int = 512, *,
                         detrend: str = "linear") -> tuple[np.ndarray, np.ndarray]:
    """The periodograms that :func:`stick_spectrum` averages, one row per segment.

    Returns ``omega`` (rad/sample) and a ``(n_segments, segment // 2 + 1)`` array (no rows
    when no window holds a segment).
    """
    y = np.asarray(y, dtype=np.float64).ravel()
    if segment < 8:
        raise ValueError(f"segment must be >= 8 samples, got {segment}")
    if detrend not in ("linear", "mean"):
        raise ValueError(f"detrend must be 'linear' or 'mean', got {detrend!r}")
    segs = _segments(windows, segment)
    omega = 2 * np.pi * np.fft.rfftfreq(segment)
    if not segs:
        return omega, np.empty((0, omega.size))
    X = np.stack([y[a:b] for a, b in segs])
    if not np.all(np.isfinite(X)):
        bad = int(np.argwhere(~np.isfinite(X))[0, 0])
        raise ValueError(f"stick_spectrum: non-finite value in the segment "
                         f"[{segs[bad][0]}, {segs[bad][1]})")
    return omega, segment_power(X, detrend)


def segment_power(X: np.ndarray, detrend: str = "mean") -> np.ndarray:
    """Periodogram of each row of ``X`` (segments of equal length): its mean (``"mean"``)
    or least-squares line (``"linear"``) removed, a Hann taper, ``|rfft|^2``. The one
    spectrum kernel of grandata: averaged by :func:`stick_spectrum`, its median over
    segments is the robust spectrum of :func:`grandata.models.dominant_frequency`."""
    X = np.asarray(X, dtype=np.float64)
    segment = X.shape[1]
    if detrend == "linear":
        tc = np.arange(segment, dtype=np.float64)
        tc = tc - tc.mean()
        slope = (X - X.mean(axis=1, keepdims=True)) @ tc / (tc @ tc)
        X = X - X.mean(axis=1, keepdims=True) - slope[:, None] * tc[None, :]
    else:
        X = X - X.mean(axis=1, keepdims=True)
    return np.abs(np.fft.rfft(X * np.hanning(segment), axis=1)) ** 2


@dataclass(frozen=True)
class StickFrequency:
    """Result of :func:`stick_frequency`.

    Attributes
    ----------
    omega
        Peak angular frequency of the stick-window spectrum (rad/sample), NaN when no
        segment fits in the windows.
    resolution
        ``2 pi / segment`` (rad/sample).
    n_segments
        Number of segments averaged.
    band_share
        Fraction of the spectrum's power (bins from ``omega_min`` up) in each band,
        keyed ``"lo-hi"`` (rad/sample).
    peak_prominence
        Peak power over the median power of the searched bins (> 1; large = sharp peak).
    at_floor
        True when the peak is the lowest frequency searched: the spectrum rises towards
        low frequencies (no oscillation resolved above ``omega_min``).
    line_omega, line_ratio
        The most prominent spectral line: the bin whose power stands highest above the
        local background (the running median of the log power over +-8 bins), and that
        ratio. In a red spectrum, where ``omega`` sits at the floor, this is where an
        oscillation shows (a ratio of a few: a clear line; ~1: none).
    """

    omega: float
    resolution: float
    n_segments: int
    band_share: dict[str, float] = field(default_factory=dict)
    peak_prominence: float = math.nan
    at_floor: bool = False
    line_omega: float = math.nan
    line_ratio: float = math.nan

    def as_dict(self) -> dict[str, Any]:
        """Plain dict (JSON-ready)."""
        return {"omega": self.omega, "resolution": self.resolution,
                "n_segments": self.n_segments, "band_share": dict(self.band_share),
                "peak_prominence": self.peak_prominence, "at_floor": self.at_floor,
                "line_omega": self.line_omega, "line_ratio": self.line_ratio}


def spectral_line(omega: np.ndarray, power: np.ndarray, sel: np.ndarray,
                  half: int = 8) -> tuple[float, float]:
    """The most prominent line of a spectrum: its frequency and its prominence.

    The bin of ``power`` (among ``sel``) standing highest above its local background, the
    running median of the log power over +-``half`` bins, and that ratio; bins within
    ``half // 2`` of either end of the selection are not candidates (their median window
    is one-sided). NaN, NaN when fewer than ``2 half + 1`` bins have power.
    """
    idx, r = line_ratios(power, sel, half)
    if idx.size == 0:
        return math.nan, math.nan
    j = int(np.argmax(r))
    return float(omega[idx[j]]), float(np.exp(r[j]))


def line_ratios(power: np.ndarray, sel: np.ndarray, half: int = 8) -> tuple[np.ndarray, np.ndarray]:
    """The candidate bins of :func:`spectral_line` and their log power over the background.

    Returns the bin indices and ``log power - running median of log power (+-half bins)``
    for the bins of ``sel`` with power that lie at least ``half // 2`` bins from either
    end of the selection; both empty when fewer than ``2 half + 1`` bins have power.
    """
    idx = np.flatnonzero(sel & (power > 0))
    if idx.size < 2 * half + 1:
        return np.empty(0, np.int64), np.empty(0)
    lp = np.log(power[idx])
    bg = np.array([np.median(lp[max(0, i - half): i + half + 1]) for i in range(lp.size)])
    # away from the ends, where the median window is one-sided
    inner = np.arange(lp.size)
    ok = (inner >= half // 2) & (inner < lp.size - half // 2)
    return idx[ok], (lp - bg)[ok]


def stick_frequency(y: Any, windows: np.ndarray, *, segment: int = 512,
                    omega_min: float | None = None,
                    bands: tuple[tuple[float, float], ...] = DEFAULT_BANDS) -> StickFrequency:
    """Dominant angular frequency of ``y`` in the stick regime, and where its power lies.

    Parameters
    ----------
    y, windows, segment
        As :func:`stick_spectrum` (linear detrend).
    omega_min
        Lowest frequency searched (rad/sample); default three resolution bins,
        ``3 * 2 pi / segment``, below which the detrended segments' leakage sits.
    bands
        ``(lo, hi)`` bands (rad/sample) of the power shares.

    Returns
    -------
    StickFrequency
    """
    omega, power, nseg = stick_spectrum(y, windows, segment=segment)
    res = 2 * np.pi / segment
    if omega_min is None:
        omega_min = 3 * res
    if nseg == 0:
        return StickFrequency(math.nan, res, 0, {f"{lo:g}-{hi:g}": math.nan for lo, hi in bands})
    sel = omega >= omega_min - 1e-12
    p = np.where(sel, power, 0.0)
    k = int(np.argmax(p))
    total = float(p.sum())
    shares = {}
    for lo, hi in bands:
        m = sel & (omega >= lo) & (omega < hi if hi < np.pi else omega <= hi)
        shares[f"{lo:g}-{hi:g}"] = float(p[m].sum() / total) if total > 0 else math.nan
    med = float(np.median(power[sel])) if np.any(sel) else math.nan
    prom = float(power[k] / med) if med > 0 else math.inf
    kmin = int(np.argmax(sel))
    lw, lr = spectral_line(omega, power, sel)
    return StickFrequency(float(omega[k]), res, nseg, shares, prom, at_floor=(k == kmin),
                          line_omega=lw, line_ratio=lr)


def stick_quantile(y: Any, windows: np.ndarray, q: float = 0.99) -> float:
    """Quantile ``q`` of ``|y|`` over the samples of the stick windows (NaN: none)."""
    y = np.abs(np.asarray(y, dtype=np.float64).ravel())
    parts = [y[int(a):int(b)] for a, b in np.asarray(windows).reshape(-1, 2)]
    vals = np.concatenate(parts) if parts else np.empty(0)
    vals = vals[np.isfinite(vals)]
    return float(np.quantile(vals, q)) if vals.size else math.nan
