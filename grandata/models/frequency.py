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
                       max_period: float | None = 200.0, search: str = "prominence",
                       min_samples: int = 64) -> DominantFrequency:
    """Dominant angular frequency (rad/sample) of the first ``fraction`` of a series by FFT.

    The window is the first ``L = max(ceil(fraction * n), min(n, min_samples))`` samples;
    NaNs inside it are filled by linear interpolation; the mean (or a straight line,
    ``detrend="linear"``) is removed and the periodogram ``P_k = |FFT|^2`` is searched,
    among the bins with a period ``L / k`` of at most ``max_period`` samples (``k = 0``
    always excluded), for

    * ``search="prominence"`` (default): the bin of largest ``P_k / median(P_{k-25..k+25})``,
      i.e. the strongest *peak* above the local spectral background;
    * ``search="power"``: the bin of largest ``P_k`` (the literal "largest Fourier
      coefficient").

    omega is ``2 pi k / L``.

    Why a period cap: the first 10 % of a stick-slip run holds slips and trends that last
    hundreds to thousands of samples; their power sits in the lowest bins and would be
    "dominant" although the model's harmonics are meant for the stick oscillations (the
    paper's omegas, 0.25-0.54 rad/sample, are periods of 12-25 samples). The default
    ``max_period=200`` keeps every oscillation up to 200 samples; ``None`` searches all
    bins.

    Why prominence: slips inside the window (velocity pulses, bursts of broadband noise in
    W2B0) put more total power in the spectrum than the stick oscillations, but as a
    smooth background, not as a narrow peak; on synthetic stick-slip series whose window
    holds one slip, ``"power"`` picks the period cap (0.031 rad/sample) and
    ``"prominence"`` the oscillation (0.249 and 0.538 rad/sample, truth 0.2476 and
    0.5387). Windows without slips give the same bin either way.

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
    search : {"prominence", "power"}
        Peak criterion (see above).
    min_samples : int
        Lower bound of the window length (short series use all their samples).

    Returns
    -------
    DominantFrequency

    Raises
    ------
    ValueError
        If the window has fewer than 4 finite samples.

    Notes
    -----
    A flat window (a constant series) has no dominant frequency: the function then
    warns and returns ``pi / 2`` (any frequency gives the same filter output on a
    constant series, whose harmonic states stay exactly zero).
    """
    y = np.asarray(y, dtype=float).ravel()
    if not (0 < fraction <= 1):
        raise ValueError(f"fraction must be in (0, 1], got {fraction!r}")
    if search not in ("prominence", "power"):
        raise ValueError(f"search must be 'prominence' or 'power', got {search!r}")
    if detrend not in ("mean", "linear"):
        raise ValueError(f"detrend must be 'mean' or 'linear', got {detrend!r}")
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
    p[0] = 0.0
    kmin = 1
    if max_period is not None:
        if not max_period > 2:
            raise ValueError(f"max_period must be > 2 samples or None, got {max_period!r}")
        kmin = max(1, int(math.ceil(L / max_period)))
        if kmin >= p.size:
            kmin = 1
    res = 2 * math.pi / L
    score = p.copy()
    score[:kmin] = 0.0
    flat = not np.any(score > 0) or score.max() <= 1e-28 * max(float(np.sum(y[:L][ok] ** 2)), 1e-300)
    if not flat and search == "prominence":
        from scipy.ndimage import median_filter

        width = min(51, 2 * (p.size // 4) + 1)
        if width >= 5:
            full = p.copy()
            full[0] = full[1] if full.size > 1 else 0.0
            bg = median_filter(full, size=width, mode="nearest")
            pos = bg > 0
            score = np.zeros_like(p)
            score[pos] = full[pos] / bg[pos]
            score[~pos & (full > 0)] = np.inf
            score[:kmin] = 0.0
    p = score
    if flat:
        warnings.warn("dominant_frequency: flat calibration window (constant series); using omega = pi/2",
                      stacklevel=2)
        return DominantFrequency(math.pi / 2, res, 4.0, L, "fallback pi/2: flat calibration window")
    k = int(np.argmax(p))
    if not np.isfinite(p[k]):
        k = int(np.flatnonzero(np.isinf(p))[0])
    omega = res * k
    cap = "" if max_period is None else f", periods <= {max_period:g} samples"
    method = (f"FFT of the first {L} samples ({detrend} removed{cap}, largest {search}): bin {k} of {L}, "
              f"resolution 2 pi/{L} = {res:.4g} rad/sample")
    return DominantFrequency(omega, res, 2 * math.pi / omega, L, method)
