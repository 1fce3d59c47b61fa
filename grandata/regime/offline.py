"""Offline slip detection from the top-wall velocity (paper, sec. II.C.1).

The offline rule uses future samples, so it is a reference for judging the online
detectors, not a predictor. The paper's events found by this rule are called *slips*.
"""
from __future__ import annotations

from typing import Any

import numba
import numpy as np
import pandas as pd

from .defaults import DEFAULT_V_L, DEFAULT_V_S, DEFAULT_WINDOW
from .tables import as_series, check_nonneg_int, check_positive, check_table, make_table

__all__ = ["offline_slips", "slip_displacement", "DEFAULT_V_L", "DEFAULT_V_S", "DEFAULT_WINDOW"]



@numba.njit(cache=True)
def _offline_kernel(a: np.ndarray, v_l: float, v_s: float, window: int):
    """Scan ``a = |v_x|`` once; return (start, trigger, end, start_clipped, complete) arrays.

    O(n): every sample is visited a bounded number of times (the backward search never
    crosses the previous event's end), the forward mean comes from a cumulative sum.
    """
    n = a.shape[0]
    cs = np.zeros(n + 1)
    for i in range(n):
        cs[i + 1] = cs[i] + a[i]
    cap = n // 2 + 1
    start = np.empty(cap, np.int64)
    trig = np.empty(cap, np.int64)
    end = np.empty(cap, np.int64)
    clipped = np.zeros(cap, np.bool_)
    complete = np.ones(cap, np.bool_)
    k = 0
    prev_end = -1
    t = 0
    while t < n:
        if a[t] <= v_l:
            t += 1
            continue
        # trigger: |v_x| > v_l. Step back to the last sample with |v_x| < v_s, never into
        # the previous event.
        s = t - 1
        while s > prev_end and a[s] >= v_s:
            s -= 1
        if s > prev_end:
            start[k] = s
        else:
            start[k] = prev_end + 1
            clipped[k] = True
        trig[k] = t
        # end: first u > t with |v_x[u]| < v_l and mean(|v_x[u+1 .. u+window]|) < v_l.
        u = t + 1
        found = False
        while u < n:
            if u + window > n - 1:
                break  # not enough future samples to evaluate the rule: event stays open
            if a[u] < v_l and (window == 0 or (cs[u + window + 1] - cs[u + 1]) / window < v_l):
                found = True
                break
            u += 1
        if found:
            end[k] = u
        else:
            end[k] = n - 1
            complete[k] = False
        k += 1
        if not found:
            break
        prev_end = u
        t = u + 1
    return start[:k], trig[:k], end[:k], clipped[:k], complete[:k]


def offline_slips(
    v_x: Any,
    v_l: float = DEFAULT_V_L,
    v_s: float = DEFAULT_V_S,
    window: int = DEFAULT_WINDOW,
) -> pd.DataFrame:
    r"""Slip events of the offline method (paper, sec. II.C.1, "Offline approach").

    The rule works on :math:`|v_x|`:

    1. a slip is flagged at the first sample ``trigger`` with :math:`|v_x| > v_l`;
    2. its ``start`` is found by stepping back from ``trigger`` to the last sample with
       :math:`|v_x| < v_s` (that sample itself is the start);
    3. its ``end`` is the first sample ``u > trigger`` with :math:`|v_x(u)| < v_l` *and*
       :math:`\frac{1}{w}\sum_{j=1}^{w}|v_x(u+j)| < v_l` (mean over the next ``window``
       outputs, excluding ``u``), so that a brief drop below :math:`v_l` at the start of a
       slip does not end it;
    4. the search for the next trigger resumes at ``end + 1``.

    Parameters
    ----------
    v_x
        Top-wall x velocity, one value per output (1-D array, Series or DataArray). NaN is
        rejected: the rule needs a complete series.
    v_l
        Slip threshold (paper: :math:`2\times10^{-3}` d/tau_c).
    v_s
        Start threshold, ``0 < v_s <= v_l`` (paper: :math:`2.5\times10^{-4}` d/tau_c).
    window
        Number of future outputs averaged by the end rule (paper: 50). ``0`` drops the
        mean condition.

    Returns
    -------
    pandas.DataFrame
        One row per slip, sorted, with columns

        ``start``, ``end``
            inclusive sample indices;
        ``trigger``
            first sample with :math:`|v_x| > v_l`;
        ``start_clipped``
            True when no sample below :math:`v_s` lies between the previous slip's end
            (or the series' beginning) and ``trigger``: the start is then set to the
            sample after the previous end (or 0) and is a lower bound of the true start;
        ``complete``
            False for a slip still running at the end of the series: the end rule needs
            ``window`` future samples, so a slip whose end cannot be evaluated before the
            last sample is *open* and gets ``end = n - 1``;
        ``t_start``, ``t_end``
            when ``v_x`` is a DataArray with a coordinate on its dimension, the
            coordinate's values at ``start`` and ``end``.

    Raises
    ------
    ValueError
        If ``v_x`` is not 1-D, is empty or contains NaN/inf, or if the thresholds are not
        ``0 < v_s <= v_l``, or ``window < 0``.

    Notes
    -----
    Back-to-back slips: when the wall does not calm below :math:`v_s` between two slips,
    the second one starts right after the first one's end (``start_clipped`` is True).
    This is the paper's rule made explicit; the slips of one table never overlap.
    """
    a, time, _ = as_series(v_x, "v_x", allow_nan=False)
    v_l = check_positive(v_l, "v_l")
    v_s = check_positive(v_s, "v_s")
    if v_s > v_l:
        raise ValueError(f"v_s: must be <= v_l (got v_s={v_s}, v_l={v_l})")
    window = check_nonneg_int(window, "window")
    start, trig, end, clipped, complete = _offline_kernel(np.abs(a), v_l, v_s, window)
    table = make_table(start, end, time,
                       extra={"trigger": trig, "start_clipped": clipped, "complete": complete})
    table.attrs.update(
        {"method": "offline", "v_l": v_l, "v_s": v_s, "window": window, "n_samples": a.size})
    return table


def slip_displacement(events: pd.DataFrame, wall_x: Any) -> np.ndarray:
    r"""Top-wall displacement during each event (paper, sec. III.B, fig. 11).

    :math:`\Delta x = x_{wall}(\mathrm{end}) - x_{wall}(\mathrm{start})`, with the
    unwrapped wall position (contracts: ``wall_x`` keeps growing across periodic images).

    Parameters
    ----------
    events
        Event table with ``start`` and ``end``.
    wall_x
        Top-wall x position, same sampling as the series the events came from.

    Returns
    -------
    ndarray of float64
        One displacement per event, in the units of ``wall_x`` (d).
    """
    s, e = check_table(events, "events")
    x, _, _ = as_series(wall_x, "wall_x", allow_nan=False)
    if len(e) and e.max() >= x.size:
        raise ValueError(f"events: 'end' {int(e.max())} is beyond wall_x's last sample {x.size - 1}")
    return x[e] - x[s]
