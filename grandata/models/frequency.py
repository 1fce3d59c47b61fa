"""Dominant frequency of a measure: the paper's choice of omega (section II.C.3).

"For a given measure the frequency of the first harmonic component is set to its dominant
frequency omega, determined by Fourier analysis of the first 10% of the signal."

The search bound of :func:`dominant_frequency`
----------------------------------------------
``max_period="auto"`` (default) derives the bound from the window: a third of the
robust search's segment (three cycles per segment, outside the Hann main lobe of the
removed mean), i.e. a twelfth of windows of 1,024 to 4,095 samples and 341 samples
for longer ones; a third of the window itself for windows shorter than 1,024. The result reports the
bound, whether the peak sits on it, and how sharp the peak is (prominence over its background, Q factor).

Why not the plain argmax
------------------------
The first 10 % of a stick-slip run holds slips and trends
that last hundreds to thousands of samples and carry far more power than the stick
oscillations the harmonics are meant for (the paper's omegas, 0.25-0.54 rad/sample,
are periods of 12-25 samples). On the synthetic stick-slip series of
:mod:`grandata.models.synthetic` (v_x, f_plr, W2B0 and log W2B0; 6 seeds; 2e3 to 5e5
samples), ``"power"`` even with the 200-sample period cap returns the cap or a harmonic
in a third of the W2B0 cases, a peak-over-local-background rule in a quarter, and the
robust search finds the fundamental in all of them (median error 5e-4 rad/sample).

A peak that is not a local maximum of the spectrum (the spectrum keeps rising down
to the bound) is reported with ``at_bound=True`` and a warning. A flat window (a
constant series) has no dominant frequency: the function then warns and returns
``pi / 2`` (any frequency gives the same filter output on a constant series, whose
harmonic states stay exactly zero).
"""
from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np

__all__ = ["DominantFrequency", "dominant_frequency", "auto_segment", "stick_line_frequency",
           "estimate_omega", "STICK_LINE_SEGMENTS", "OMEGA_ESTIMATORS"]

#: the data-derived omegas of a model spec: the literal FFT estimate and the stick line
OMEGA_ESTIMATORS: tuple[str, ...] = ("auto", "stick-line")
#: segment lengths tried by :func:`stick_line_frequency`, longest first
STICK_LINE_SEGMENTS: tuple[int, ...] = (512, 256, 128)


def calibration_length(n: int, fraction: float = 0.1, min_samples: int = 64) -> int:
    """Samples of the calibration window of a series of ``n`` samples: the first
    ``max(ceil(fraction n), min(n, min_samples))`` (the paper's first 10 %, at least 64).

    The one rule of :func:`dominant_frequency`, the scale-free and stick priors
    (:mod:`grandata.models.spec`) and the live analysis (:mod:`grandata.live`).
    """
    return max(int(math.ceil(fraction * n)), min(n, min_samples))

@dataclass(frozen=True)
class DominantFrequency:
    """Result of :func:`dominant_frequency`.

    Attributes
    ----------
    omega : float
        Angular frequency of the peak, rad/sample.
    resolution : float
        Bin width ``2 pi / L`` (rad/sample): omega is known to +- resolution/2.
    period : float
        ``2 pi / omega`` in samples.
    n_window : int
        L, the number of samples analysed.
    method : str
        Human-readable description (goes into netCDF attrs).
    bound : float
        Longest period searched (samples; inf: no bound).
    at_bound : bool
        True if no peak lies inside the search range and omega is the bound itself
        (the spectrum rises towards low frequencies: no oscillation resolved).
    prominence : float
        Sharpness of the peak: its power over the median power of the octave on either
        side (``omega/2 .. 2 omega``, the peak's own three bins left out), in the
        spectrum that located it. The largest maximum of white noise stands 2-5 times
        above its background; a resolved oscillation 10-10^4 times (measured: 2,400
        for a sine in noise, 6.5 for the paper-scale run's W2B0, 1.3 for the demo's).
    q_factor : float
        ``omega / FWHM``, FWHM the full width at half power of the peak (linear
        interpolation between bins; limited by the resolution: a line at bin k of the
        segment has Q of about k / 1.4 with the Hann taper); NaN if the half-power
        points are not both found.
    """

    omega: float
    resolution: float
    period: float
    n_window: int
    method: str
    bound: float = math.inf
    at_bound: bool = False
    prominence: float = math.nan
    q_factor: float = math.nan

    def __float__(self) -> float:
        return self.omega


def _sharpness(p: np.ndarray, k: int, dw: float) -> tuple[float, float]:
    """Prominence (peak over the median of the octave either side) and Q of bin k of p."""
    lo = max(1, k // 2)
    hi = min(p.size - 1, 2 * k)
    idx = np.r_[lo : max(lo, k - 1), min(hi + 1, k + 2) : hi + 1]
    bg = float(np.median(p[idx])) if idx.size else math.nan
    prom = float(p[k] / bg) if bg > 0 else math.inf
    half = 0.5 * p[k]
    left = k
    while left > 0 and p[left] > half:
        left -= 1
    right = k
    while right < p.size - 1 and p[right] > half:
        right += 1
    if p[left] > half or p[right] > half:
        return prom, math.nan
    # linear interpolation of the half-power crossings
    wl = left + (half - p[left]) / (p[left + 1] - p[left])
    wr = right - (half - p[right]) / (p[right - 1] - p[right])
    fwhm = (wr - wl) * dw
    return prom, float(k * dw / fwhm) if fwhm > 0 else math.nan


def auto_segment(L: int, segment: int = 1024) -> int:
    """Segment length of the robust search: ``max(16, min(segment, L // 4))``.

    At least four segments (their median is the robust spectrum) and at most ``segment``
    samples: longer segments resolve the recurrence of the slips, which the median then
    takes for the dominant oscillation (measured on the synthetic stick-slip series of
    :mod:`grandata.models.synthetic`, 5e5 samples: 9 of 24 v_x and W2B0 series with
    segments growing to L/8, none with 1024).
    """
    return max(16, min(segment, L // 4))


def dominant_frequency(y: np.ndarray, fraction: float = 0.1, *, detrend: str = "mean",
                       max_period: float | str | None = "auto", search: str = "robust", segment: int = 1024,
                       min_samples: int = 64) -> DominantFrequency:
    """Dominant angular frequency (rad/sample) of the first ``fraction`` of a series by FFT.

    The window is the first ``L = max(ceil(fraction * n), min(n, min_samples))`` samples;
    NaNs inside it are filled by linear interpolation and the mean (or a straight line,
    ``detrend="linear"``) is removed. Only periods of at most ``max_period`` samples are
    searched (the zero frequency never is). Then:

    * ``search="power"``: omega is ``2 pi k / L`` for the bin ``k`` of the window's
      periodogram ``|FFT|^2`` with the largest power (the literal "largest Fourier
      coefficient");
    * ``search="robust"`` (default): the window is cut into segments of ``seg`` samples
      (:func:`auto_segment`: at least four, at most 1024), each Hann-tapered and FFT'd,
      and the *median* periodogram over segments (a median Welch estimate: slips occupy a
      minority of segments and cannot move it) locates the peak: its largest *local
      maximum* in the search range, so a spectrum that rises towards the search bound
      (slips, the loading trend) does not put the peak on the bound. omega is then the
      largest bin of the whole window's periodogram within one segment bin of that
      peak, i.e. at the full ``2 pi / L`` resolution.

    Parameters
    ----------
    y : array_like
        The series (time in samples).
    fraction : float
        Fraction of the series analysed, from its start (paper: 0.1).
    detrend : {"mean", "linear"}
        What to remove before the FFT.
    max_period : float, "auto" or None
        Longest period (samples) considered; None: no limit; "auto": derived from the
        window (the module docstring).
    search : {"robust", "power"}
        Peak criterion (see above).
    segment : int
        Base segment length of the robust search (see :func:`auto_segment`).
    min_samples : int
        Lower bound of the window length (short series use all their samples).

    Returns
    -------
    DominantFrequency

    Raises
    ------
    ValueError
        If the window has fewer than 4 finite samples, or on bad arguments.
    """
    y = np.asarray(y, dtype=float).ravel()
    auto = _check_arguments(fraction, search, detrend, max_period, segment)
    L = calibration_length(y.size, fraction, min_samples)
    w, ok = _calibration_window(y, L, detrend)
    p = np.abs(np.fft.rfft(w)) ** 2
    res = 2 * math.pi / L
    robust = search == "robust" and L >= 64
    seg = auto_segment(L, segment) if robust else L
    if auto:
        # 3 cycles per robust segment (>= 256 samples) for windows >= 1024, else in the window
        max_period = seg / 3.0 if robust and L >= 1024 else max(L / 3.0, 3.0)
    kmin = _first_bin(L, max_period)
    p[:kmin] = 0.0
    scale = max(float(np.sum(w**2)), float(np.sum(y[:L][ok] ** 2)), 1e-300)
    bound = math.inf if max_period is None else float(max_period)
    if not np.any(p > 0) or p.max() <= 1e-28 * scale * L:
        warnings.warn("dominant_frequency: flat calibration window (constant series); using omega = pi/2",
                      stacklevel=2)
        return DominantFrequency(math.pi / 2, res, 4.0, L, "fallback pi/2: flat calibration window", bound)
    cap = "" if max_period is None else f", periods <= {max_period:g} samples"
    if robust:
        k, at_bound, prom, qf, how = _robust_peak(w, p, L, seg, kmin, res, max_period)
    else:
        k, at_bound, prom, qf, how = _largest_power(p, kmin)
    omega = res * k
    method = (f"FFT of the first {L} samples ({detrend} removed{cap}; {how}): bin {k} of {L}, "
              f"resolution 2 pi/{L} = {res:.4g} rad/sample; peak prominence {prom:.3g}, Q {qf:.3g}")
    if at_bound:
        _warn_at_bound(omega, max_period)
        method += "; at the period cap (spectrum red, no oscillation resolved)"
    return DominantFrequency(omega, res, 2 * math.pi / omega, L, method, bound, at_bound, prom, qf)


def _warn_at_bound(omega: float, max_period: float) -> None:
    """The peak sits on the period cap: the spectrum rises towards low frequencies (slips in
    the calibration window, a drift), so no oscillation was resolved."""
    warnings.warn(f"dominant_frequency: the peak is at the search bound (period "
                  f"{2 * math.pi / omega:.0f} samples, the longest searched {max_period:g}): the "
                  f"spectrum of the calibration window is red; the harmonics will model "
                  f"the slowest allowed oscillation. Set omega (a number in rad/output: the "
                  f"scene's [models.M] omega) if the stick regime oscillates at a known "
                  f"frequency.", stacklevel=3)


def _check_arguments(fraction: float, search: str, detrend: str, max_period: float | str | None,
                     segment: int) -> bool:
    """The arguments of :func:`dominant_frequency` checked; True for ``max_period="auto"``."""
    if not (0 < fraction <= 1):
        raise ValueError(f"fraction must be in (0, 1], got {fraction!r}")
    if search not in ("robust", "power"):
        raise ValueError(f"search must be 'robust' or 'power', got {search!r}")
    if detrend not in ("mean", "linear"):
        raise ValueError(f"detrend must be 'mean' or 'linear', got {detrend!r}")
    auto = isinstance(max_period, str)
    if auto and max_period != "auto":
        raise ValueError(f"max_period must be a number of samples > 2, 'auto' or None, got {max_period!r}")
    if not auto and max_period is not None and not max_period > 2:
        raise ValueError(f"max_period must be > 2 samples, 'auto' or None, got {max_period!r}")
    if segment < 16:
        raise ValueError(f"segment must be >= 16 samples, got {segment}")
    return auto


def _calibration_window(y: np.ndarray, L: int, detrend: str) -> tuple[np.ndarray, np.ndarray]:
    """The first ``L`` samples, NaNs filled linearly, mean or line removed; and the mask of
    the finite samples."""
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
    return w, ok


def _first_bin(length: int, max_period: float | None) -> int:
    """The first FFT bin of a ``length``-sample segment within the period bound."""
    k = 1 if max_period is None else max(1, int(math.ceil(length / max_period)))
    return k if k < length // 2 else 1


def _largest_power(p: np.ndarray, kmin: int) -> tuple[int, bool, float, float, str]:
    """The plain search: (bin of the largest power, at the bound, prominence, Q, how)."""
    k = int(np.argmax(p))
    prom, qf = _sharpness(p, k, 1.0)
    return k, k == kmin and kmin > 1, prom, qf, "largest power"


def _robust_peak(w: np.ndarray, p: np.ndarray, L: int, seg: int, kmin: int, res: float,
                 max_period: float | None) -> tuple[int, bool, float, float, str]:
    """The robust search: (bin of the whole window, at the bound, prominence, Q, how)."""
    from grandata.regime.windows import segment_power

    at_bound = False
    ns = L // seg
    pm = np.median(segment_power(w[: ns * seg].reshape(ns, seg), "mean"), axis=0)
    ks = _first_bin(seg, max_period)
    # the largest local maximum at or above the first searched bin, compared with its
    # true neighbours (a bin on the bound with more power just below it is no peak)
    inner = np.arange(max(ks, 1), pm.size - 1)
    lm = inner[(pm[inner] > pm[inner - 1]) & (pm[inner] >= pm[inner + 1])]
    pm[:ks] = 0.0
    if lm.size:
        kc = int(lm[np.argmax(pm[lm])])
    else:
        kc = ks
        at_bound = ks > 1
    wc = 2 * math.pi / seg * kc
    band = 2 * math.pi / seg
    lo = max(kmin, int(math.floor((wc - band) / res)))
    hi = min(p.size - 1, int(math.ceil((wc + band) / res)))
    k = lo + int(np.argmax(p[lo : hi + 1]))
    prom, qf = _sharpness(pm, kc, 1.0)
    how = ("largest local maximum of the median periodogram of "
           f"{ns} segments of {seg} samples, refined on the whole window")
    return k, at_bound, prom, qf, how


def stick_line_frequency(y: np.ndarray, v_x: np.ndarray | None = None, fraction: float = 0.1, *,
                         stick: np.ndarray | None = None, min_samples: int = 64,
                         min_segments: int = 4) -> DominantFrequency:
    """The paper's omega: the most prominent line of the calibration window's stick spectrum.

    The paper finds omega = 0.2476 rad/output "from the first 10 % of the data"; on the
    authors' own v_x the literal estimators (:func:`dominant_frequency`) give 0.008-0.039,
    and only the stick-window line gives 0.245 (issue 22). This estimator: the calibration
    window is the first :func:`calibration_length` samples; its stick windows are the
    stretches between the offline slips of ``v_x`` inside it (or ``stick``, half-open
    ``(k, 2)`` windows); the Welch spectrum of ``y`` over the Hann-tapered, linearly
    detrended segments lying wholly inside them (:func:`grandata.regime.stick_line`) gives
    the line standing highest above its local background. Segments of 512 samples, or the
    longest of :data:`STICK_LINE_SEGMENTS` that gives ``min_segments`` segments (else the
    one that gives most).

    Parameters
    ----------
    y
        The series (the model's input); non-finite samples cut the windows.
    v_x
        The top-wall velocity of the same run (its offline slips make the stick windows);
        ignored when ``stick`` is given.
    fraction, min_samples
        The calibration window (:func:`calibration_length`).
    stick
        Stick windows of the whole series (clipped to the calibration window).

    Returns
    -------
    DominantFrequency
        ``omega`` the line, ``prominence`` its ratio to the local background, ``resolution``
        ``2 pi / segment``, ``n_window`` the calibration window, ``method`` a description.

    Raises
    ------
    ValueError
        If neither ``v_x`` nor ``stick`` is given, or no stick window of the calibration
        window holds a segment of 128 samples.
    """
    from grandata.regime import offline_slips, stick_line, stick_windows

    y = np.asarray(y, dtype=float).ravel()
    L = calibration_length(y.size, fraction, min_samples)
    if stick is None:
        if v_x is None:
            raise ValueError("omega='stick-line' needs the stick windows: pass v_x (its offline slips) "
                             "or stick")
        vx = np.asarray(v_x, dtype=float).ravel()[:L]
        vx = np.where(np.isfinite(vx), vx, 0.0)
        wins = stick_windows(offline_slips(vx), L)
        how = "in the stick windows between the offline slips of v_x"
    else:
        w = np.asarray(stick, dtype=np.int64).reshape(-1, 2)
        wins = np.stack([w[:, 0], np.minimum(w[:, 1], L)], axis=1)
        wins = wins[wins[:, 1] > wins[:, 0]]
        how = "in the given stick windows"
    best = None
    for seg in STICK_LINE_SEGMENTS:
        line = stick_line(y[:L], wins, segment=seg)
        if best is None or line.n_segments > best.n_segments:
            best = line
        if line.n_segments >= min_segments:
            best = line
            break
    if best is None or best.n_segments == 0 or not math.isfinite(best.omega):
        raise ValueError(f"omega='stick-line': no stick window of the calibration window (first {L} "
                         f"samples) holds a segment of {STICK_LINE_SEGMENTS[-1]} samples with a "
                         f"spectrum; give omega as a number or use a longer calibration window")
    method = (f"stick line of the first {L} samples: most prominent line (bin highest above the "
              f"running median of the log power over +-8 bins) of the Welch spectrum of "
              f"{best.n_segments} Hann-tapered, linearly detrended segments of {best.segment} "
              f"samples lying wholly {how}; resolution 2 pi/{best.segment} = "
              f"{best.resolution:.4g} rad/sample; prominence {best.prominence:.3g}")
    return DominantFrequency(best.omega, best.resolution, 2 * math.pi / best.omega, L, method,
                             prominence=best.prominence)


def estimate_omega(y: np.ndarray, how: str = "auto", *, fraction: float = 0.1,
                   max_period: float | str | None = "auto", search: str = "robust",
                   stick: np.ndarray | None = None, name: str | None = None
                   ) -> tuple[DominantFrequency, dict]:
    """omega of a model spec (``omega = "auto"`` or ``"stick-line"``) and its NME attrs.

    ``"auto"``: :func:`dominant_frequency` (the literal "first 10 %" estimate); attrs
    ``omega_bound``, ``omega_at_bound``, ``omega_prominence``, ``omega_q``.
    ``"stick-line"``: :func:`stick_line_frequency` on the stick windows ``stick`` (those
    between the offline slips of v_x; a series named ``"v_x"`` may omit them and use its
    own slips), the paper's omega (0.245 on the authors' own run, where the literal
    estimate is 0.02); attrs ``omega_prominence`` (the line's) and the literal estimate
    beside it, ``omega_literal``, ``omega_literal_method``.
    """
    with warnings.catch_warnings():
        if how == "stick-line":  # the literal estimate is only reported: no warning of it
            warnings.simplefilter("ignore")
        est = dominant_frequency(y, fraction=fraction, max_period=max_period, search=search)
    if how == "auto":
        return est, {"omega_bound": est.bound, "omega_at_bound": int(est.at_bound),
                     "omega_prominence": est.prominence, "omega_q": est.q_factor}
    if how != "stick-line":
        raise ValueError(f"omega estimator must be 'auto' or 'stick-line', got {how!r}")
    if stick is None and name != "v_x":
        raise ValueError(f"{name or 'series'}: omega='stick-line' needs the stick windows of the "
                         f"run (those of v_x's offline slips): pass stick=")
    line = stick_line_frequency(y, y if stick is None else None, fraction, stick=stick)
    return line, {"omega_literal": est.omega, "omega_literal_method": est.method,
                  "omega_prominence": line.prominence}
