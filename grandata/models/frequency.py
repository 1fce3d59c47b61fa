"""Dominant frequency of a measure: the paper's choice of omega (section II.C.3).

"For a given measure the frequency of the first harmonic component is set to its dominant
frequency omega, determined by Fourier analysis of the first 10% of the signal."
"""
from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np

__all__ = ["DominantFrequency", "dominant_frequency"]



@dataclass(frozen=True)
class DominantFrequency:
    """Result of :func:`dominant_frequency`.

    Attributes
    ----------
    omega : float
        Angular frequency of the largest periodogram bin, rad/sample.
    resolution : float
        Bin width ``2 pi / L`` (rad/sample): omega is known to +- resolution/2.
    period : float
        ``2 pi / omega`` in samples.
    n_window : int
        L, the number of samples analysed.
    method : str
        Human-readable description (goes into netCDF attrs).
    """

    omega: float
    resolution: float
    period: float
    n_window: int
    method: str

    def __float__(self) -> float:
        return self.omega


def dominant_frequency(y: np.ndarray, fraction: float = 0.1, *, detrend: str = "mean",
                       max_period: float | None = 200.0, search: str = "robust", segment: int = 1024,
                       min_samples: int = 64) -> DominantFrequency:
    """Dominant angular frequency (rad/sample) of the first ``fraction`` of a series by FFT.

    The window is the first ``L = max(ceil(fraction * n), min(n, min_samples))`` samples;
    NaNs inside it are filled by linear interpolation and the mean (or a straight line,
    ``detrend="linear"``) is removed. Only periods of at most ``max_period`` samples are
    searched (the zero frequency never is). Then:

    * ``search="power"``: omega is ``2 pi k / L`` for the bin ``k`` of the window's
      periodogram ``|FFT|^2`` with the largest power (the literal "largest Fourier
      coefficient");
    * ``search="robust"`` (default): the window is cut into segments of ``segment``
      samples (at most L/4), each Hann-tapered and FFT'd, and the *median* periodogram
      over segments locates the peak (a median Welch estimate: slips occupy a minority of
      segments and cannot move it); omega is then the largest bin of the whole window's
      periodogram within one segment bin of that peak, i.e. at the full ``2 pi / L``
      resolution.

    Parameters
    ----------
    y : array_like
        The series (time in samples).
    fraction : float
        Fraction of the series analysed, from its start (paper: 0.1).
    detrend : {"mean", "linear"}
        What to remove before the FFT.
    max_period : float or None
        Longest period (samples) considered; None: no limit.
    search : {"robust", "power"}
        Peak criterion (see above).
    segment : int
        Segment length of the robust search.
    min_samples : int
        Lower bound of the window length (short series use all their samples).

    Returns
    -------
    DominantFrequency

    Raises
    ------
    ValueError
        If the window has fewer than 4 finite samples, or on bad arguments.

    Notes
    -----
    Why not the plain argmax: the first 10 % of a stick-slip run holds slips and trends
    that last hundreds to thousands of samples and carry far more power than the stick
    oscillations the harmonics are meant for (the paper's omegas, 0.25-0.54 rad/sample,
    are periods of 12-25 samples). On the synthetic stick-slip series of
    :mod:`grandata.models.synthetic` (v_x, f_plr, W2B0 and log W2B0; 6 seeds; 2e3 to 5e5
    samples), ``"power"`` even with the 200-sample period cap returns the cap or a harmonic
    in a third of the W2B0 cases, a peak-over-local-background rule in a quarter, and the
    robust search finds the fundamental in all of them (median error 5e-4 rad/sample).

    A flat window (a constant series) has no dominant frequency: the function then warns
    and returns ``pi / 2`` (any frequency gives the same filter output on a constant
    series, whose harmonic states stay exactly zero).
    """
    y = np.asarray(y, dtype=float).ravel()
    if not (0 < fraction <= 1):
        raise ValueError(f"fraction must be in (0, 1], got {fraction!r}")
    if search not in ("robust", "power"):
        raise ValueError(f"search must be 'robust' or 'power', got {search!r}")
    if detrend not in ("mean", "linear"):
        raise ValueError(f"detrend must be 'mean' or 'linear', got {detrend!r}")
    if max_period is not None and not max_period > 2:
        raise ValueError(f"max_period must be > 2 samples or None, got {max_period!r}")
    if segment < 16:
        raise ValueError(f"segment must be >= 16 samples, got {segment}")
    n = y.size
    L = max(int(math.ceil(fraction * n)), min(n, min_samples))
    w = y[:L].copy()
    ok = np.isfinite(w)
    if np.count_nonzero(ok) < 4:
        raise ValueError(
            f"dominant_frequency: the calibration window (first {L} samples) has {np.count_nonzero(ok)} finite "
            "values; at least 4 are needed (pass omega explicitly)")
    if not ok.all():
        idx = np.arange(L)
        w = np.interp(idx, idx[ok], w[ok])
    if detrend == "mean":
        w = w - w.mean()
    else:
        x = np.arange(L, dtype=float)
        w = w - np.polyval(np.polyfit(x, w, 1), x)
    p = np.abs(np.fft.rfft(w)) ** 2
    res = 2 * math.pi / L

    def first_bin(length: int) -> int:
        k = 1 if max_period is None else max(1, int(math.ceil(length / max_period)))
        return k if k < length // 2 else 1

    kmin = first_bin(L)
    p[:kmin] = 0.0
    scale = max(float(np.sum(w**2)), float(np.sum(y[:L][ok] ** 2)), 1e-300)
    if not np.any(p > 0) or p.max() <= 1e-28 * scale * L:
        warnings.warn("dominant_frequency: flat calibration window (constant series); using omega = pi/2",
                      stacklevel=2)
        return DominantFrequency(math.pi / 2, res, 4.0, L, "fallback pi/2: flat calibration window")
    cap = "" if max_period is None else f", periods <= {max_period:g} samples"
    if search == "power" or L < 64:
        k = int(np.argmax(p))
        how = "largest power"
    else:
        seg = max(16, min(segment, L // 4))
        ns = L // seg
        X = w[: ns * seg].reshape(ns, seg)
        X = X - X.mean(axis=1, keepdims=True)
        P = np.abs(np.fft.rfft(X * np.hanning(seg), axis=1)) ** 2
        pm = np.median(P, axis=0)
        pm[: first_bin(seg)] = 0.0
        wc = 2 * math.pi / seg * int(np.argmax(pm))
        band = 2 * math.pi / seg
        lo = max(kmin, int(math.floor((wc - band) / res)))
        hi = min(p.size - 1, int(math.ceil((wc + band) / res)))
        k = lo + int(np.argmax(p[lo : hi + 1]))
        how = f"median periodogram of {ns} segments of {seg} samples, refined on the whole window"
    omega = res * k
    method = (f"FFT of the first {L} samples ({detrend} removed{cap}; {how}): bin {k} of {L}, "
              f"resolution 2 pi/{L} = {res:.4g} rad/sample")
    if k == kmin and max_period is not None and kmin > 1:
        # the peak sits on the period cap: the spectrum rises towards low frequencies (slips
        # in the calibration window, a drift), so no oscillation was resolved
        warnings.warn(f"dominant_frequency: the peak is at the search bound (period "
                      f"{2 * math.pi / omega:.0f} samples, max_period={max_period:g}): the "
                      f"spectrum of the calibration window is red; the harmonics will model "
                      f"the slowest allowed oscillation. Pass omega explicitly if the stick "
                      f"regime oscillates at a known frequency.", stacklevel=2)
        method += "; at the period cap (spectrum red, no oscillation resolved)"
    return DominantFrequency(omega, res, 2 * math.pi / omega, L, method)
