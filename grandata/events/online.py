r"""Online event detection on a normalized model error (paper, sec. III.A).

An event of the NME :math:`e_t` at threshold :math:`T_e`

* **starts** at :math:`t_0` when :math:`|e_{t_0-1}| < T_e \le |e_{t_0}|`;
* **ends** at :math:`t_1`, the first time after :math:`t_0` at which
  :math:`|e_{t_1-m}|, \dots, |e_{t_1}|` are all :math:`< T_e` (``m + 1`` samples).

Choices this module makes where the paper is silent (the same in the batch detector
:func:`online_events`, the streaming detector :class:`StreamingDetector` and the scan
:func:`grandata.events.scan.scan_thresholds`):

NaN
    A NaN NME (a missing observation of the model) is *unknown*: it is neither above nor
    below :math:`T_e`. So a NaN never starts an event, a sample right after a NaN cannot
    start one either (its predecessor is not known to be below), and a NaN inside an event
    interrupts the run of below-threshold samples that ends it (a NaN never silently counts
    as below threshold; a gap in the data prolongs an event, it never ends one).
Burn-in
    The first ``burn_in`` samples (default :data:`DEFAULT_BURN_IN` = 100 outputs, about four
    periods of the dominant stick-regime oscillation of :math:`v_x`, :math:`2\pi/0.2476
    \approx 25` outputs, while the filter forgets its prior) are treated as NaN: no event
    starts before ``burn_in + 1``.
End of series
    An event still running at the last sample is *open*: it is reported with
    ``end = n - 1`` and ``complete = False``. Drop it with ``table[table.complete]`` when
    only finished events are wanted.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Literal

import numba
import numpy as np
import pandas as pd

from grandata.events.params import DEFAULT_BURN_IN, DEFAULT_M
from grandata.regime.tables import as_series, check_nonneg_int, check_positive, make_table

__all__ = [
    "DEFAULT_BURN_IN",
    "DEFAULT_M",
    "online_events",
    "StreamingDetector",
]



@numba.njit(cache=True)
def exceedances(abs_e: np.ndarray, T: float, burn_in: int, idx: np.ndarray) -> int:
    """Write the samples t >= burn_in with |e_t| >= T (NaN never is) into ``idx``, in
    order; return their number. Branch-free compaction."""
    c = 0
    for t in range(burn_in, abs_e.shape[0]):
        idx[c] = t
        c += abs_e[t] >= T
    return c


@numba.njit(cache=True)
def closing_sample(abs_e: np.ndarray, nan_cum: np.ndarray, lo: int, hi: int, m: int) -> int:
    """First sample of ``lo..hi-1`` (all below threshold or NaN) that completes a run of
    ``m + 1`` finite samples counted from ``lo``, or -1 if there is none."""
    if nan_cum[hi] - nan_cum[lo] == 0:  # no NaN in the gap: only its length matters
        return lo + m if hi - lo >= m + 1 else -1
    run = 0
    for t in range(lo, hi):
        if np.isnan(abs_e[t]):
            run = 0
        else:
            run += 1
            if run == m + 1:
                return t
    return -1


@numba.njit(cache=True)
def events_from_exceedances(
    abs_e: np.ndarray,
    nan_cum: np.ndarray,
    idx: np.ndarray,
    c: int,
    T: float,
    m: int,
    burn_in: int,
    starts: np.ndarray,
    ends: np.ndarray,
    complete: np.ndarray,
) -> int:
    """The detector of this module, run over the exceedances only.

    ``idx[:c]`` are the samples (>= burn_in) with |e| >= T, in order; ``nan_cum[t]`` is the
    number of NaN in ``abs_e[:t]``. Between two exceedances every sample is below T or NaN,
    so an event running at exceedance ``p`` ends at the first sample after ``p`` that
    completes ``m + 1`` finite samples in a row before the next exceedance; otherwise it
    goes on. Outside an event, an exceedance ``x`` starts one iff ``x - 1`` is after the
    burn-in, finite and below T. This is the state machine of :class:`StreamingDetector`,
    in O(number of exceedances) (plus the length of gaps that contain NaN). Writes at most
    ``c + 1`` events; returns their number.
    """
    n = abs_e.shape[0]
    k = 0
    in_event = False
    t0 = 0
    last = 0
    for i in range(c):
        x = idx[i]
        if in_event:
            end = closing_sample(abs_e, nan_cum, last + 1, x, m)
            if end < 0:
                last = x
                continue
            starts[k] = t0
            ends[k] = end
            complete[k] = True
            k += 1
            in_event = False
        p = x - 1
        if p >= burn_in and abs_e[p] < T:  # NaN compares False: an unknown predecessor never arms
            in_event = True
            t0 = x
            last = x
    if in_event:
        end = closing_sample(abs_e, nan_cum, last + 1, n, m)
        starts[k] = t0
        if end < 0:
            ends[k] = n - 1
            complete[k] = False
        else:
            ends[k] = end
            complete[k] = True
        k += 1
    return k


@numba.njit(cache=True)
def nan_cumsum(abs_e: np.ndarray) -> np.ndarray:
    """``out[t]`` = number of NaN in ``abs_e[:t]`` (length n + 1)."""
    n = abs_e.shape[0]
    out = np.zeros(n + 1, np.int64)
    for t in range(n):
        out[t + 1] = out[t] + (1 if np.isnan(abs_e[t]) else 0)
    return out


@numba.njit(cache=True)
def _detect(abs_e: np.ndarray, T: float, m: int, burn_in: int):
    """Events of one threshold: (starts, ends, complete)."""
    n = abs_e.shape[0]
    idx = np.empty(max(n - burn_in, 0), np.int64)
    c = exceedances(abs_e, T, burn_in, idx)
    nan_cum = nan_cumsum(abs_e)
    starts = np.empty(c + 1, np.int64)
    ends = np.empty(c + 1, np.int64)
    complete = np.empty(c + 1, np.bool_)
    k = events_from_exceedances(abs_e, nan_cum, idx, c, T, m, burn_in, starts, ends, complete)
    return starts[:k].copy(), ends[:k].copy(), complete[:k].copy()


def online_events(
    nme: Any,
    T_e: float,
    m: int = DEFAULT_M,
    burn_in: int = DEFAULT_BURN_IN,
) -> pd.DataFrame:
    r"""Events of the NME at threshold :math:`T_e` (paper, sec. III.A).

    Start at :math:`t_0` when :math:`|e_{t_0-1}| < T_e \le |e_{t_0}|`; end at the first
    :math:`t_1` with :math:`|e_{t_1-m}|,\dots,|e_{t_1}| < T_e`. NaN, burn-in and the end
    of the series are handled as described in :mod:`grandata.events.online`.

    Parameters
    ----------
    nme
        Normalized model error :math:`e_t` (1-D array, Series or DataArray). NaN allowed.
    T_e
        Threshold, > 0.
    m
        End rule: the event ends once ``m + 1`` consecutive finite samples are below
        ``T_e`` (paper: 25).
    burn_in
        Number of initial samples ignored (default 100).

    Returns
    -------
    pandas.DataFrame
        Columns ``start``, ``end`` (inclusive sample indices), ``complete`` (False for an
        event still open at the last sample, whose ``end`` is then ``n - 1``), and
        ``t_start``, ``t_end`` when ``nme`` is a DataArray with a coordinate.
    """
    e, time, _ = as_series(nme, "nme", allow_nan=True)
    T = check_positive(T_e, "T_e")
    m = check_nonneg_int(m, "m")
    burn_in = check_nonneg_int(burn_in, "burn_in")
    starts, ends, complete = _detect(np.abs(e), T, m, burn_in)
    table = make_table(starts, ends, time, extra={"complete": complete})
    table.attrs.update({"method": "online", "T_e": T, "m": m, "burn_in": burn_in, "n_samples": e.size})
    return table


Transition = Literal["start", "end"]


@dataclass
class StreamingDetector:
    r"""Threshold detector that takes one NME sample at a time (O(1) time and memory).

    It applies exactly the rule of :func:`online_events` (same NaN, burn-in and
    end-of-series conventions) and reports each start and end as soon as it happens, so
    it can run beside a simulation or a streaming filter.

    Parameters
    ----------
    T_e
        Threshold, > 0.
    m
        End rule length (paper: 25).
    burn_in
        Number of initial samples ignored.
    keep
        Keep the finished events in :attr:`events` (a list that grows with the number of
        events, not with the number of samples). Set False for unbounded streams.

    Examples
    --------
    >>> det = StreamingDetector(T_e=0.1, m=2, burn_in=0)
    >>> [det.update(x) for x in [0.0, 0.5, 0.0, 0.0, 0.0, 0.0]]
    [None, 'start', None, None, 'end', None]
    >>> det.events
    [(1, 4)]
    """

    T_e: float
    m: int = DEFAULT_M
    burn_in: int = DEFAULT_BURN_IN
    keep: bool = True
    #: index of the next sample
    t: int = field(default=0, init=False)
    #: True while an event is running
    in_event: bool = field(default=False, init=False)
    #: start of the running event (valid while :attr:`in_event`)
    current_start: int = field(default=-1, init=False)
    #: finished events as (start, end) pairs, if ``keep``
    events: list[tuple[int, int]] = field(default_factory=list, init=False)
    #: number of finished events (kept or not)
    n_events: int = field(default=0, init=False)
    _armed: bool = field(default=False, init=False, repr=False)
    _below_run: int = field(default=0, init=False, repr=False)

    def __post_init__(self) -> None:
        self.T_e = check_positive(self.T_e, "T_e")
        self.m = check_nonneg_int(self.m, "m")
        self.burn_in = check_nonneg_int(self.burn_in, "burn_in")

    def update(self, e_t: float) -> Transition | None:
        """Take the next NME sample; return ``"start"``, ``"end"`` or None.

        A start is reported at its own sample; an end is reported at the sample that
        completes the ``m + 1`` below-threshold run (the event's ``end``). A sample never
        both ends and starts an event (an end sample is below threshold, a start above).
        """
        t = self.t
        self.t = t + 1
        x = abs(float(e_t))
        if t < self.burn_in or x != x:  # burn-in or NaN: unknown
            self._armed = False
            self._below_run = 0
            return None
        above = x >= self.T_e
        out: Transition | None = None
        if self.in_event:
            if above:
                self._below_run = 0
            else:
                self._below_run += 1
                if self._below_run >= self.m + 1:
                    self.in_event = False
                    self.n_events += 1
                    if self.keep:
                        self.events.append((self.current_start, t))
                    out = "end"
        elif above and self._armed:
            self.in_event = True
            self.current_start = t
            self._below_run = 0
            out = "start"
        self._armed = not above
        return out

    def finish(self) -> pd.DataFrame:
        """Event table of everything seen so far, as :func:`online_events` would give.

        An event still running is included as open (``end`` = last sample seen,
        ``complete`` False); the detector itself is left unchanged and can go on.
        """
        pairs = list(self.events)
        complete = [True] * len(pairs)
        if self.in_event:
            pairs.append((self.current_start, self.t - 1))
            complete.append(False)
        arr = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
        table = make_table(arr[:, 0], arr[:, 1], None, extra={"complete": np.asarray(complete, bool)})
        table.attrs.update({"method": "online-streaming", "T_e": self.T_e, "m": self.m, "burn_in": self.burn_in})
        return table
