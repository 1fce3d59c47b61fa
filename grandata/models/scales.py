"""Data scales of the variance priors: the robust noise scale of the scale-free prior
(:func:`scale_free_variance`) and the stick-regime variance (:func:`stick_variance`), both
over the calibration window (the first ``fraction`` of a series) and both scaling as
``c^2`` under ``y -> c y``.
"""
from __future__ import annotations

import math

import numpy as np

from .frequency import calibration_length

__all__ = ["scale_free_variance", "stick_variance"]


def scale_free_variance(y: np.ndarray, fraction: float = 0.1, min_samples: int = 64) -> float:
    """Data scale ``s^2`` of the scale-free prior (a variance, in the data's units squared).

    ``s = 1.4826 MAD(diff(y_w)) / sqrt(2)`` over the calibration window ``y_w`` (the first
    ``max(ceil(fraction n), min(n, min_samples))`` samples, NaNs dropped): the robust
    standard deviation of the sample-to-sample noise. Falls back to the standard
    deviation of the differences, then to ``1e-6 * max|y_w|``, then to 1 (an all-zero
    window), so ``s^2`` scales exactly as ``c^2`` under ``y -> c y``.
    """
    w = _calibration_window(y, fraction, min_samples)
    if w is None:
        return 1.0
    if w.size >= 3:
        d = np.diff(w)
        mad = float(np.median(np.abs(d - np.median(d))))
        s = 1.4826 * mad / math.sqrt(2.0)
        if s > 0:
            return s * s
        sd = float(np.std(d)) / math.sqrt(2.0)
        if sd > 0:
            return sd * sd
    if w.size:
        m = float(np.max(np.abs(w)))
        if m > 0:
            return (1e-6 * m) ** 2
    return 1.0


def _calibration_window(y: np.ndarray, fraction: float, min_samples: int) -> np.ndarray | None:
    """The finite samples of the calibration window (the first ``fraction`` of ``y``, at
    least ``min_samples``), or None for an empty series."""
    y = np.asarray(y, dtype=float)
    n = y.size
    if n == 0:
        return None
    w = y[:calibration_length(n, fraction, min_samples)]
    return w[np.isfinite(w)]


def stick_variance(y: np.ndarray, fraction: float = 0.1, min_samples: int = 64) -> float:
    """Data scale ``v`` of the ``prior="stick"`` option: the series' stick-regime variance.

    ``v = (1.4826 MAD(y_w))^2`` over the calibration window ``y_w`` (as in
    :func:`scale_free_variance`), the median absolute deviation taken about the window's
    median: a robust variance of the series itself that slips (a minority of the
    samples) do not move, where :func:`scale_free_variance` measures the sample-to-sample
    noise. Falls back like :func:`scale_free_variance`; scales as ``c^2`` under
    ``y -> c y``.
    """
    w = _calibration_window(y, fraction, min_samples)
    if w is None:
        return 1.0
    if w.size >= 3:
        s = 1.4826 * float(np.median(np.abs(w - np.median(w))))
        if s > 0:
            return s * s
    return scale_free_variance(y, fraction=fraction, min_samples=min_samples)

