"""Input checks and event tables, shared by the offline rule and :mod:`grandata.events`.

An *event table* is a :class:`pandas.DataFrame` with one row per event, sorted by ``start``,
with integer sample-index columns ``start`` and ``end`` (both inclusive) and, when the
series carried a time coordinate, ``t_start`` and ``t_end`` in that coordinate's units.
Within one table the intervals ``[start, end]`` are disjoint.
"""
from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd
import xarray as xr

from grandata.checks import check_nonneg_int, check_positive

__all__ = [
    "as_series",
    "check_table",
    "make_table",
    "check_positive",
    "check_nonneg_int",
]


def as_series(x: Any, name: str, *, allow_nan: bool, allow_empty: bool = False
              ) -> tuple[np.ndarray, np.ndarray | None, str | None]:
    """Turn a 1-D array-like into a float64 array, returning ``(values, time, time_units)``.

    The one series check of grandata (the regime rules, the events and the models).

    Parameters
    ----------
    x
        numpy array, list, :class:`pandas.Series` or 1-D :class:`xarray.DataArray`.
    name
        Name of the variable, used in error messages.
    allow_nan
        If False, NaN raises :class:`ValueError` (infinity always does).
    allow_empty
        If False, an empty series raises :class:`ValueError`.

    Returns
    -------
    values : ndarray of float64, shape (n,)
    time : ndarray or None
        The values of the DataArray's single dimension coordinate when it has one.
    time_units : str or None
        Its ``units`` attribute.
    """
    time = None
    time_units = None
    if isinstance(x, xr.DataArray):
        if x.ndim != 1:
            raise ValueError(f"{name}: expected a 1-D series, got dims {x.dims}")
        dim = x.dims[0]
        if dim in x.coords:
            time = np.asarray(x.coords[dim].values)
            attrs = x.coords[dim].attrs
            time_units = attrs.get("grandata_unit", attrs.get("units"))
        values = x.values
    elif isinstance(x, pd.Series):
        values = x.to_numpy()
    else:
        values = x
    try:
        raw = np.asarray(values)
    except Exception as exc:  # pragma: no cover - exotic inputs
        raise TypeError(f"{name}: expected a numeric 1-D series ({exc})") from None
    if raw.dtype == bool or np.iscomplexobj(raw) or not np.issubdtype(raw.dtype, np.number):
        raise TypeError(f"{name}: expected a real numeric 1-D series, got dtype {raw.dtype}")
    arr = raw.astype(np.float64, copy=False)
    if arr.ndim != 1:
        raise ValueError(f"{name}: expected a 1-D series, got shape {arr.shape}")
    if arr.size == 0 and not allow_empty:
        raise ValueError(f"{name}: the series is empty")
    if np.isinf(arr).any():
        i = int(np.flatnonzero(np.isinf(arr))[0])
        raise ValueError(f"{name}: infinite value at sample {i} (NaN marks a missing sample; "
                         f"inf is not data)")
    if not allow_nan and np.isnan(arr).any():
        i = int(np.flatnonzero(np.isnan(arr))[0])
        raise ValueError(f"{name}: NaN at sample {i} (this rule needs a complete series)")
    return np.ascontiguousarray(arr), time, time_units


def make_table(
    start: np.ndarray,
    end: np.ndarray,
    time: np.ndarray | None,
    extra: dict[str, np.ndarray] | None = None,
) -> pd.DataFrame:
    """Build an event table from start/end indices (+ times when ``time`` is given)."""
    data: dict[str, np.ndarray] = {
        "start": np.asarray(start, dtype=np.int64),
        "end": np.asarray(end, dtype=np.int64),
    }
    if time is not None:
        data["t_start"] = np.asarray(time)[data["start"]]
        data["t_end"] = np.asarray(time)[data["end"]]
    if extra:
        data.update(extra)
    df = pd.DataFrame(data)
    df.index.name = "event"
    return df


def check_table(table: Any, name: str) -> tuple[np.ndarray, np.ndarray]:
    """Validate an event table and return its ``start`` and ``end`` as int64 arrays.

    The table must have integer ``start`` and ``end`` columns with ``start <= end``, be
    sorted by ``start``, and its intervals must be disjoint (what every detector of this
    package returns). Anything else raises :class:`ValueError` naming ``name``.
    """
    if not isinstance(table, pd.DataFrame):
        raise TypeError(f"{name}: expected an event table (pandas.DataFrame), got {type(table).__name__}")
    for col in ("start", "end"):
        if col not in table.columns:
            raise ValueError(f"{name}: missing column {col!r}")
    s = table["start"].to_numpy()
    e = table["end"].to_numpy()
    if len(s) and not (np.issubdtype(s.dtype, np.integer) and np.issubdtype(e.dtype, np.integer)):
        raise ValueError(f"{name}: columns 'start' and 'end' must be integer sample indices")
    s = s.astype(np.int64)
    e = e.astype(np.int64)
    if len(s):
        if (s < 0).any():
            raise ValueError(f"{name}: negative 'start' at row {int(np.flatnonzero(s < 0)[0])}")
        bad = np.flatnonzero(e < s)
        if bad.size:
            raise ValueError(f"{name}: 'end' < 'start' at row {int(bad[0])}")
        bad = np.flatnonzero(s[1:] <= e[:-1])
        if bad.size:
            raise ValueError(
                f"{name}: events must be sorted by 'start' and disjoint; rows {int(bad[0])} "
                f"and {int(bad[0]) + 1} overlap or are out of order"
            )
    return np.ascontiguousarray(s), np.ascontiguousarray(e)
