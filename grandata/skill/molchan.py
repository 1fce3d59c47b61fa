r"""Molchan diagrams, probability gain and area skill of a score series (issue 23).

The definition (the one every function of :mod:`grandata.skill` uses):

* ``score`` is a 1-D series over outputs. An alarm raised at :math:`t'`
  (``score[t'] >= T``; a NaN raises none) stays on for the next ``horizon`` = H outputs,
  so the *alarm state* at :math:`t` is on when ``score[t'] >= T`` for some
  :math:`t' \in [t - H, t - 1]`, i.e. when :math:`M_t = \max_{t-H \le t' \le t-1}`
  ``score[t']`` (NaN ignored; :math:`-\infty` if the window holds no finite value)
  is :math:`\ge T`.
* A slip starting at :math:`s` (only slips with :math:`s \ge H` count) is *forecast*
  when the alarm state at :math:`s` is on.
* :math:`\tau(T)` = fraction of the stick outputs :math:`t \ge H` (outside every slip's
  closed ``[start, end]``) whose alarm state is on; :math:`\nu(T)` = fraction of the slips
  (:math:`s \ge H`) not forecast; ``gain`` = :math:`(1 - \nu) / \tau` (the probability gain).
* :math:`T` runs over every distinct finite score value.

Area skill = 1 - (area under :math:`\nu(\tau)`), the curve taken through the points of
every threshold with the end points (0, 1) and (1, 0) added and joined by straight
segments (random alarms: 0.5, a perfect score: 1). Because every finite :math:`M_t` is
one of the thresholds, the area skill equals the Mann-Whitney probability
:math:`P(M_{slip} > M_{stick}) + \tfrac12 P(M_{slip} = M_{stick})` (windows without a
finite value tie at :math:`-\infty`); :func:`grandata.skill.bootstrap.pair_counts` uses that identity for the
block bootstrap of :mod:`grandata.skill.bootstrap`.

Cost: one O(n) pass for the window maxima (numba, monotone deque) and sorts, O(n log n);
no loop over thresholds.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numba
import numpy as np
import pandas as pd
import xarray as xr

__all__ = ["molchan", "molchan_of", "area_skill", "alarm_windows", "AlarmWindows", "check_slips",
           "window_max", "nu_on_tau_grid"]


@numba.njit(cache=True)
def window_max(score: np.ndarray, horizon: int) -> np.ndarray:
    """``out[t] = max(score[t - horizon : t])`` (NaN ignored, -inf if none finite) for
    ``t >= horizon``; ``out[t] = -inf`` for ``t < horizon``. O(n): a monotone deque."""
    n = score.shape[0]
    out = np.full(n, -np.inf)
    dq = np.empty(n, np.int64)  # indices with decreasing values
    head = 0
    tail = 0
    for t in range(1, n):
        j = t - 1  # the newest output of the window [t - H, t - 1]
        v = score[j]
        if v == v:  # finite or inf, not NaN
            while tail > head and score[dq[tail - 1]] <= v:
                tail -= 1
            dq[tail] = j
            tail += 1
        while tail > head and dq[head] < t - horizon:
            head += 1
        if t >= horizon and tail > head:
            out[t] = score[dq[head]]
    return out


def check_slips(slips: Any, n: int, name: str = "slips") -> np.ndarray:
    """The slips as an (n_slips, 2) int64 array of closed ``[start, end]``, sorted and
    inside ``0..n-1``; a DataFrame with ``start`` and ``end`` columns is accepted."""
    if isinstance(slips, pd.DataFrame):
        if not {"start", "end"} <= set(slips.columns):
            raise ValueError(f"{name}: a table needs 'start' and 'end' columns")
        slips = slips[["start", "end"]].to_numpy()
    a = np.asarray(slips)
    if a.size == 0:
        return np.zeros((0, 2), np.int64)
    if a.ndim != 2 or a.shape[1] != 2:
        raise ValueError(f"{name}: expected an (n, 2) array of starts and ends, got shape {a.shape}")
    if a.dtype.kind == "f":
        if not np.all(np.isfinite(a)) or np.any(a != np.round(a)):
            raise ValueError(f"{name}: starts and ends must be whole sample indices")
    elif a.dtype.kind not in "iu":
        raise ValueError(f"{name}: starts and ends must be integers, got dtype {a.dtype}")
    a = a.astype(np.int64)
    if np.any(a[:, 1] < a[:, 0]) or a.min() < 0 or a.max() >= n:
        k = int(np.flatnonzero((a[:, 1] < a[:, 0]) | (a[:, 0] < 0) | (a[:, 1] >= n))[0])
        raise ValueError(f"{name}: slip {k} = [{a[k, 0]}, {a[k, 1]}] is not an interval inside the {n} outputs")
    if np.any(np.diff(a[:, 0]) < 0):
        raise ValueError(f"{name}: slips must be sorted by start")
    return a


def _check_score(score: Any, name: str = "score") -> np.ndarray:
    s = np.asarray(score.values if isinstance(score, (xr.DataArray, pd.Series)) else score)
    if s.ndim != 1:
        raise ValueError(f"{name}: expected a 1-D series over outputs, got shape {s.shape}")
    if s.dtype.kind not in "fiub":
        raise ValueError(f"{name}: expected numbers, got dtype {s.dtype}")
    s = s.astype(np.float64)
    if np.isinf(s).any():
        raise ValueError(f"{name}: infinite values (use NaN for 'no alarm')")
    return s


def _check_horizon(horizon: Any, n: int) -> int:
    if isinstance(horizon, bool) or not float(horizon).is_integer() or int(horizon) < 1:
        raise ValueError(f"horizon: expected a whole number of outputs >= 1, got {horizon!r}")
    h = int(horizon)
    if h >= n:
        raise ValueError(f"horizon: {h} outputs is not shorter than the series ({n} outputs)")
    return h


@dataclass(frozen=True)
class AlarmWindows:
    """Window maxima of a score at the stick outputs and at the forecastable slip starts.

    Attributes
    ----------
    m_stick
        :math:`M_t` at every stick output :math:`t \\ge H` (in time order).
    t_stick
        Those outputs.
    m_slip
        :math:`M_s` at every slip start :math:`s \\ge H`.
    slip_index
        Row of ``slips`` of each of those slips.
    slip_end
        Their ends (the slip cycles of :mod:`grandata.skill.bootstrap` end there).
    thresholds
        Every distinct finite score value, increasing.
    horizon
        H.
    """

    m_stick: np.ndarray
    t_stick: np.ndarray
    m_slip: np.ndarray
    slip_index: np.ndarray
    slip_end: np.ndarray
    thresholds: np.ndarray
    horizon: int


def alarm_windows(score: Any, slips: Any, horizon: int) -> AlarmWindows:
    """The window maxima behind :func:`molchan` (see the module docstring); raises
    ValueError when there is no finite score, no stick output or no slip with s >= H."""
    s = _check_score(score)
    n = s.size
    h = _check_horizon(horizon, n)
    sl = check_slips(slips, n)
    m = window_max(s, h)
    in_slip = np.zeros(n + 1, np.int64)
    np.add.at(in_slip, sl[:, 0], 1)
    np.add.at(in_slip, sl[:, 1] + 1, -1)
    stick = np.cumsum(in_slip[:n]) == 0
    stick[:h] = False
    t_stick = np.flatnonzero(stick)
    keep = np.flatnonzero(sl[:, 0] >= h)
    th = np.unique(s[np.isfinite(s)])
    if th.size == 0:
        raise ValueError("score: no finite value; no threshold to scan")
    if t_stick.size == 0:
        raise ValueError(f"slips: no stick output t >= horizon ({h}) outside the slips")
    if keep.size == 0:
        raise ValueError(f"slips: no slip starts at or after the horizon ({h} outputs)")
    return AlarmWindows(m[t_stick], t_stick, m[sl[keep, 0]], keep, sl[keep, 1], th, h)


def _tail_counts(sorted_m: np.ndarray, th: np.ndarray) -> np.ndarray:
    """Number of values >= each threshold."""
    return sorted_m.size - np.searchsorted(sorted_m, th, side="left")


def molchan(score: Any, slips: Any, horizon: int) -> xr.Dataset:
    r"""Molchan diagram of a score: :math:`\tau`, :math:`\nu` and the probability gain at
    every threshold.

    Definition: ``score`` is a 1-D series over outputs; an alarm raised at t'
    (``score[t'] >= T``; NaN raises none) stays on for the next ``horizon`` = H outputs,
    so the alarm state at t is on when ``score[t'] >= T`` for some t' in [t - H, t - 1];
    a slip starting at s (s >= H) is forecast when the alarm state at s is on;
    tau(T) = fraction of the stick outputs t >= H (outside every slip's closed
    [start, end]) whose alarm state is on; nu(T) = fraction of the slips (s >= H) not
    forecast; T runs over every distinct finite score value; gain = (1 - nu) / tau.

    Parameters
    ----------
    score
        1-D series over outputs (array, Series or DataArray); NaN raises no alarm.
    slips
        (n, 2) array of offline starts and ends (closed intervals, sample indices), or a
        table with ``start`` and ``end`` columns.
    horizon
        H, in outputs (>= 1).

    Returns
    -------
    xarray.Dataset
        Over dim ``threshold`` (increasing): ``tau``, ``nu``, ``gain`` (NaN where
        tau = 0: no alarm time, the gain is undefined); attributes ``horizon``,
        ``n_slips`` (slips with s >= H) and ``n_stick``.
    """
    return molchan_of(alarm_windows(score, slips, horizon))


def molchan_of(w: AlarmWindows) -> xr.Dataset:
    """:func:`molchan` from window maxima already computed (:func:`alarm_windows`)."""
    th = w.thresholds
    tau = _tail_counts(np.sort(w.m_stick), th) / w.m_stick.size
    nu = 1.0 - _tail_counts(np.sort(w.m_slip), th) / w.m_slip.size
    with np.errstate(divide="ignore", invalid="ignore"):
        gain = np.where(tau > 0, (1.0 - nu) / np.where(tau > 0, tau, 1.0), np.nan)
    ds = xr.Dataset(
        {
            "tau": ("threshold", tau, {"units": "1", "long_name": "fraction of stick outputs with the alarm on"}),
            "nu": ("threshold", nu, {"units": "1", "long_name": "fraction of slips not forecast (miss rate)"}),
            "gain": ("threshold", gain, {"units": "1", "long_name": "probability gain (1 - nu) / tau",
                                         "comment": "NaN where tau = 0 (undefined)"}),
        },
        coords={"threshold": ("threshold", th, {"units": "1", "long_name": "alarm threshold T on the score"})},
        attrs={"horizon": w.horizon, "n_slips": int(w.m_slip.size), "n_stick": int(w.m_stick.size),
               "definition": "alarm at t on iff score[t'] >= T for some t' in [t-H, t-1]; tau over stick "
                             "outputs t >= H; nu over slips starting at s >= H"},
    )
    return ds


def _curve(ds: xr.Dataset) -> tuple[np.ndarray, np.ndarray]:
    """(tau, nu) from T = +inf to the lowest threshold, with (0, 1) and (1, 0) added."""
    for v in ("tau", "nu"):
        if v not in ds:
            raise ValueError(f"area_skill: the dataset has no {v!r} variable (pass molchan's result)")
    th = np.asarray(ds["threshold"].values) if "threshold" in ds.coords else None
    order = slice(None, None, -1) if th is None or np.all(th[1:] > th[:-1]) else np.argsort(-th, kind="stable")
    tau = np.asarray(ds["tau"].values, float)[order]
    nu = np.asarray(ds["nu"].values, float)[order]
    if not (np.all(np.isfinite(tau)) and np.all(np.isfinite(nu))):
        raise ValueError("area_skill: tau or nu has NaN")
    return np.concatenate([[0.0], tau, [1.0]]), np.concatenate([[1.0], nu, [0.0]])


def area_skill(ds: xr.Dataset) -> float:
    """Area skill of a Molchan diagram: 1 - the area under nu(tau), through every
    threshold's point with the end points (0, 1) and (1, 0) added, joined by straight
    segments (trapezoids). Random alarms score 0.5, a perfect forecast 1."""
    x, y = _curve(ds)
    return float(1.0 - np.sum(np.diff(x) * (y[1:] + y[:-1]) / 2.0))


def nu_on_tau_grid(ds: xr.Dataset, tau_grid: np.ndarray) -> np.ndarray:
    """The Molchan curve (straight segments, end points added) read at ``tau_grid``;
    at a vertical step the lowest nu is taken (the best threshold at that alarm time)."""
    x, y = _curve(ds)
    g = np.clip(np.asarray(tau_grid, float), 0.0, 1.0)
    j = np.searchsorted(x, g, side="right") - 1  # the last point with x <= g (x[0] = 0)
    i = np.minimum(j, x.size - 2)
    x0, x1, y0, y1 = x[i], x[i + 1], y[i], y[i + 1]
    with np.errstate(divide="ignore", invalid="ignore"):
        lin = y0 + (y1 - y0) * (g - x0) / np.where(x1 > x0, x1 - x0, 1.0)
    return np.where(x[j] == g, y[j], lin)
