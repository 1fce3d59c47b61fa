"""The layer's interval-free observables: its stick line and its slip cycle (issue 22).

What a stick-slip layer does can be compared with another layer (the paper authors' own
run, a reading of the paper scene) on observables that do not depend on how often it is
sampled. From ``v_x`` and its offline slips:

* the offline slips per 1e4 outputs, their median duration (``end - start``), the median gap
  between them (``next start - end``) and the median cycle (``next start - start``);
* the *stick line*: the most prominent line of the stick-window spectrum (Welch spectrum of
  Hann-tapered, linearly detrended segments of 512 outputs lying wholly between slips,
  :func:`grandata.regime.stick_spectrum`), i.e. the bin standing highest above its local
  background (running median of the log power over +-8 bins); its prominence (that
  ratio) and its power share (its bin and the two beside it, the Hann main lobe, over the
  power from three bins up);
* the stick periods per slip cycle (median cycle x omega / 2 pi) and the slip duration in
  stick periods (median duration x omega / 2 pi).

* the second line (``line2_*``): the most prominent other local maximum of that spectrum
  (:func:`stick_lines`), since a layer may have two modes.

The slip rate and omega scale with the output interval; the prominence, the share and the
two counts of periods do not -- for lines well inside the windows only: a line in the
windows' lowest bins is no candidate (the search starts three bins up and keeps clear of
the median window's one-sided end), so the same layer sampled at another interval can show
another most prominent line. Compare runs at one output interval, or with windows of one
physical length (``segment`` in proportion to the interval). Issue 22 met this: the paper
layer's slow line (329 tau_c) is bin 9 of the windows at 288 steps per output and bin 3
at 100. :func:`observable_noise` gives the sampling noise of these
observables for a run of a given length (a bootstrap over slip cycles and stick segments),
which sets the tolerances of a comparison.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
import pandas as pd

from .offline import DEFAULT_V_L, DEFAULT_V_S, DEFAULT_WINDOW, offline_slips
from .windows import (line_ratios, segment_periodograms, spectral_line, stick_spectrum,
                      stick_windows)

__all__ = ["StickLine", "stick_line", "stick_lines", "slip_cycle", "layer_observables", "observable_noise",
           "finite_windows", "INTERVAL_FREE"]

#: the observables that do not depend on the output interval
INTERVAL_FREE = ("line_prominence", "line_share", "periods_per_cycle", "periods_per_slip")


@dataclass(frozen=True)
class StickLine:
    """Result of :func:`stick_line`.

    Attributes
    ----------
    omega
        Angular frequency of the most prominent line (rad/output); NaN without a segment.
    prominence
        Its power over the local background (x1: no line).
    share
        Power of its bin and the two beside it over the power from three bins up.
    resolution
        ``2 pi / segment`` (rad/output).
    segment, n_segments
        Segment length and the number of segments averaged.
    """

    omega: float
    prominence: float
    share: float
    resolution: float
    segment: int
    n_segments: int

    def as_dict(self) -> dict[str, Any]:
        """Plain dict (JSON-ready)."""
        return asdict(self)


def finite_windows(y: Any, windows: np.ndarray) -> np.ndarray:
    """The half-open ``windows`` cut where ``y`` is not finite (so every segment is)."""
    y = np.asarray(y, dtype=np.float64).ravel()
    good = np.isfinite(y)
    out = []
    for a, b in np.asarray(windows, dtype=np.int64).reshape(-1, 2):
        g = np.concatenate([[False], good[a:b], [False]]).astype(np.int8)
        d = np.diff(g)
        out.extend((a + s, a + e) for s, e in zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1)))
    return np.asarray(out, dtype=np.int64).reshape(-1, 2)


def _line_of(omega: np.ndarray, power: np.ndarray, nseg: int, segment: int) -> StickLine:
    res = 2 * math.pi / segment
    if nseg == 0:
        return StickLine(math.nan, math.nan, math.nan, res, segment, 0)
    sel = omega >= 3 * res - 1e-12
    w, ratio = spectral_line(omega, power, sel)
    if not math.isfinite(w):
        return StickLine(math.nan, math.nan, math.nan, res, segment, nseg)
    k = int(round(w / res))
    return StickLine(float(w), float(ratio), _share(power, sel, k), res, segment, nseg)


def _share(power: np.ndarray, sel: np.ndarray, k: int) -> float:
    """Power of bin ``k`` and the two beside it (the Hann main lobe) over that of ``sel``."""
    total = float(power[sel].sum())
    return float(power[max(k - 1, 0): k + 2].sum() / total) if total > 0 else math.nan


def stick_line(y: Any, windows: np.ndarray, *, segment: int = 512) -> StickLine:
    """The most prominent line of the stick-window spectrum of ``y``.

    Parameters
    ----------
    y
        The series (one value per output; non-finite samples cut the windows).
    windows
        ``(k, 2)`` half-open stick windows (:func:`grandata.regime.stick_windows`).
    segment
        Segment length (outputs): the resolution is ``2 pi / segment``.
    """
    omega, power, nseg = stick_spectrum(y, finite_windows(y, windows), segment=segment)
    return _line_of(omega, power, nseg, segment)


def stick_lines(y: Any, windows: np.ndarray, *, segment: int = 512, n: int = 2) -> list[StickLine]:
    """The ``n`` most prominent lines of the stick-window spectrum of ``y``, most prominent first.

    A line is a local maximum of the spectrum among the candidate bins of
    :func:`stick_line` (from three bins up, away from the ends of the median window), ranked
    by its prominence; a line within two bins of a stronger one (its main lobe and skirt) is
    not another line. The first is :func:`stick_line`'s when that is a local maximum. A layer
    with two modes (the paper layer: a slow line of ~330 tau_c and the layer line of ~146
    tau_c, ``experiments/results/layer_calibration.md``) shows both; fewer than ``n`` lines:
    the list is shorter.
    """
    omega, power, nseg = stick_spectrum(y, finite_windows(y, windows), segment=segment)
    return _lines_of(omega, power, nseg, segment, n)


def _lines_of(omega: np.ndarray, power: np.ndarray, nseg: int, segment: int,
              n: int) -> list[StickLine]:
    res = 2 * math.pi / segment
    if nseg == 0:
        return []
    sel = omega >= 3 * res - 1e-12
    idx, r = line_ratios(power, sel)
    peak = np.array([power[k] >= power[k - 1] and (k + 1 >= power.size or power[k] >= power[k + 1])
                     for k in idx], dtype=bool)
    out: list[StickLine] = []
    taken: list[int] = []
    for j in np.argsort(-r, kind="stable"):
        k = int(idx[j])
        if len(out) == n:
            break
        if not peak[j] or any(abs(k - t) <= 2 for t in taken):
            continue
        taken.append(k)
        out.append(StickLine(float(omega[k]), float(np.exp(r[j])), _share(power, sel, k), res,
                             segment, nseg))
    return out


def _slip_array(slips: Any) -> np.ndarray:
    if isinstance(slips, pd.DataFrame):
        return np.stack([slips["start"].to_numpy(np.int64),
                         slips["end"].to_numpy(np.int64)], axis=1).reshape(-1, 2)
    s = np.asarray(slips, dtype=np.int64)
    if s.size and (s.ndim != 2 or s.shape[1] != 2):
        raise ValueError(f"slips: a table with start and end or a (k, 2) array, got shape {s.shape}")
    return s.reshape(-1, 2)


def slip_cycle(slips: Any, n: int) -> dict[str, float]:
    """Slips per 1e4 outputs and the median duration, gap and cycle (outputs) of ``slips``.

    ``slips`` holds start and end samples (a table of :func:`offline_slips` or a ``(k, 2)``
    array); duration ``end - start``, gap ``next start - end``, cycle ``next start - start``.
    A slip cut by the run's first or last sample (in progress when the recording started or
    ended) counts as a slip, but its duration and its cycle are not known and not used.
    """
    s = _slip_array(slips)
    if n <= 0:
        raise ValueError(f"n must be > 0, got {n}")
    whole = (s[:, 0] > 0) & (s[:, 1] < n - 1)  # not cut by the start or the end of the run
    dur = (s[:, 1] - s[:, 0])[whole]
    gap = s[1:, 0] - s[:-1, 1]
    cyc = np.diff(s[:, 0])[whole[:-1] & whole[1:]] if len(s) > 1 else np.empty(0, np.int64)

    def med(x: np.ndarray) -> float:
        return float(np.median(x)) if x.size else math.nan

    return {"outputs": int(n), "slips": int(len(s)), "slips_per_1e4": 1e4 * len(s) / n,
            "median_slip": med(dur), "median_gap": med(gap), "median_cycle": med(cyc)}


def _rows(cycle: dict[str, float], line: StickLine) -> dict[str, Any]:
    per = line.omega / (2 * math.pi)
    return {**cycle, "line_omega": line.omega, "line_prominence": line.prominence,
            "line_share": line.share, "line_segments": line.n_segments,
            "line_resolution": line.resolution,
            "periods_per_cycle": cycle["median_cycle"] * per,
            "periods_per_slip": cycle["median_slip"] * per}


def layer_observables(v_x: Any, slips: Any = None, *, y: Any = None, segment: int = 512,
                      v_l: float = DEFAULT_V_L, v_s: float = DEFAULT_V_S,
                      window: int = DEFAULT_WINDOW) -> dict[str, Any]:
    """Every observable of the module docstring, as a flat dict.

    Parameters
    ----------
    v_x
        Top-wall velocity, one value per output.
    slips
        The slips (start, end); default the offline slips of ``v_x`` (paper's rule with
        ``v_l``, ``v_s``, ``window``).
    y
        The series whose stick line is measured (default ``v_x``), e.g. a forecast of it.
    segment
        Segment length of the stick spectrum.
    """
    v = np.asarray(v_x, dtype=np.float64).ravel()
    if slips is None:
        slips = offline_slips(v, v_l=v_l, v_s=v_s, window=window)
    s = _slip_array(slips)
    wins = stick_windows(pd.DataFrame({"start": s[:, 0], "end": s[:, 1]}), v.size)
    ys = v if y is None else y
    # one spectrum for the line and the second line
    omega, power, nseg = stick_spectrum(ys, finite_windows(ys, wins), segment=segment)
    line = _line_of(omega, power, nseg, segment)
    row = _rows(slip_cycle(s, v.size), line)
    lines = _lines_of(omega, power, nseg, segment, 2)
    other = [ln for ln in lines if ln.omega != line.omega][:1]
    row["line2_omega"] = other[0].omega if other else math.nan
    row["line2_prominence"] = other[0].prominence if other else math.nan
    row["line2_share"] = other[0].share if other else math.nan
    return row


def observable_noise(v_x: Any, slips: Any = None, *, outputs: int = 10_000, y: Any = None,
                     segment: int = 512, n_boot: int = 1000, coverage: float = 0.998, seed: int = 0,
                     v_l: float = DEFAULT_V_L, v_s: float = DEFAULT_V_S,
                     window: int = DEFAULT_WINDOW) -> dict[str, dict[str, float]]:
    """Sampling noise of the observables of a run of ``outputs`` outputs.

    A bootstrap: each replicate draws, with replacement, as many slip cycles (duration,
    gap) as a run of ``outputs`` holds on average, and as many of the run's stick segments
    (their periodograms) as such a run holds, and recomputes the medians and the line
    from them. The spread of the replicates is the noise a run of ``outputs`` outputs
    shows around the long run's values (its slips and segments taken as independent).

    Returns
    -------
    dict
        Per observable: ``sd`` (standard deviation of the replicates) and ``lo``, ``hi``
        (their central ``coverage`` interval: a run of ``outputs`` outputs of the same layer
        falls outside it with probability ``1 - coverage``, per observable). The line's
        prominence of a short run is heavy-tailed (few segments: the largest of many
        chi-square ratios), so the interval, not ``sd``, is the tolerance to use.
    """
    v = np.asarray(v_x, dtype=np.float64).ravel()
    ys = v if y is None else np.asarray(y, dtype=np.float64).ravel()
    if slips is None:
        slips = offline_slips(v, v_l=v_l, v_s=v_s, window=window)
    s = _slip_array(slips)
    n = v.size
    if len(s) < 3:
        raise ValueError(f"observable_noise: {len(s)} slips; at least 3 are needed")
    wins = finite_windows(ys, stick_windows(pd.DataFrame({"start": s[:, 0], "end": s[:, 1]}), n))
    omega, P = segment_periodograms(ys, wins, segment)
    if P.shape[0] < 2:
        raise ValueError(f"observable_noise: {P.shape[0]} stick segments of {segment}; at least 2 are needed")
    # cycles (gap, then the slip that ends it) of slips not cut by the run's ends
    whole = (s[:, 0] > 0) & (s[:, 1] < n - 1)
    dur = (s[1:, 1] - s[1:, 0]).astype(float)[whole[1:]]
    gap = (s[1:, 0] - s[:-1, 1]).astype(float)[whole[1:]]
    if dur.size < 2:
        raise ValueError(f"observable_noise: {dur.size} whole slip cycles; at least 2 are needed")
    k_cyc = max(2, int(round(len(s) * outputs / n)))
    k_seg = max(1, int(round(P.shape[0] * outputs / n)))
    rng = np.random.default_rng(seed)
    keys = ("slips_per_1e4", "median_slip", "median_gap", "median_cycle", "line_omega",
            *INTERVAL_FREE)
    reps: dict[str, list[float]] = {k: [] for k in keys}
    for _ in range(n_boot):
        i = rng.integers(0, dur.size, k_cyc)
        d, g = dur[i], gap[i]
        cyc = {"median_slip": float(np.median(d)), "median_gap": float(np.median(g)),
               "median_cycle": float(np.median(d + g)),
               "slips_per_1e4": 1e4 * rng.poisson(len(s) * outputs / n) / outputs}
        j = rng.integers(0, P.shape[0], k_seg)
        line = _line_of(omega, P[j].mean(axis=0), k_seg, segment)
        row = _rows({**cyc, "outputs": outputs, "slips": k_cyc}, line)
        for k in keys:
            reps[k].append(row[k])
    q = (1 - coverage) / 2
    out = {}
    for k, v_ in reps.items():
        r = np.asarray(v_, dtype=float)
        r = r[np.isfinite(r)]
        out[k] = ({"sd": float(np.std(r, ddof=1)), "lo": float(np.quantile(r, q)),
                   "hi": float(np.quantile(r, 1 - q))} if r.size > 1
                  else {"sd": math.nan, "lo": math.nan, "hi": math.nan})
    return out
