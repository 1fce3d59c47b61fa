"""The stick windows of a run as an artifact: computed once, stored, read back by every stage.

One run must use one offline rule everywhere: the statsmodels fit windows of the models,
the slips of the events analysis and the stick windows of the report's diagnostics all come
from the same :func:`~grandata.regime.offline_slips` with the same ``v_l``, ``v_s`` and
``window``. :class:`StickWindows` holds those windows with the rule that made them; the
models stage stores it in NME.nc (variables ``stick_start``, ``stick_end`` on the dimension
``stick_window``, the rule in their attributes), and later stages read it back with
:meth:`StickWindows.from_dataset` instead of recomputing the slips.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import xarray as xr

from .offline import DEFAULT_V_L, DEFAULT_V_S, DEFAULT_WINDOW, offline_slips
from .windows import stick_mask, stick_windows

__all__ = ["StickWindows", "STICK_DIM", "STICK_VARIABLES"]

#: dimension of the stored windows
STICK_DIM = "stick_window"
#: the stored variables: first sample of each window, and one past its last
STICK_VARIABLES = ("stick_start", "stick_end")


@dataclass(frozen=True, eq=False)
class StickWindows:
    """Half-open stick windows ``[a, b)`` of a series of ``n`` samples, and their origin.

    Attributes
    ----------
    windows
        ``(k, 2)`` int64 array, sorted, as :func:`grandata.regime.stick_windows` returns.
    n
        Length of the series.
    v_l, v_s, window
        The offline rule that found the slips between the windows (NaN / -1 for windows
        that were given as a mask rather than found by the rule).
    """

    windows: np.ndarray
    n: int
    v_l: float = DEFAULT_V_L
    v_s: float = DEFAULT_V_S
    window: int = DEFAULT_WINDOW

    @classmethod
    def from_v_x(cls, v_x: Any, v_l: float = DEFAULT_V_L, v_s: float = DEFAULT_V_S,
                 window: int = DEFAULT_WINDOW) -> StickWindows:
        """Windows between the offline slips of ``v_x`` (sec. II.C.1): stick = not in a slip."""
        slips = offline_slips(v_x, v_l=v_l, v_s=v_s, window=window)
        n = int(np.asarray(v_x).size)
        return cls(stick_windows(slips, n), n, float(v_l), float(v_s), int(window))

    @classmethod
    def from_mask(cls, mask: Any) -> StickWindows:
        """Windows of a boolean mask (True = stick), e.g. known stick windows of synthetic data."""
        m = np.asarray(mask.values if isinstance(mask, xr.DataArray) else mask)
        if m.dtype != bool or m.ndim != 1:
            raise TypeError(f"stick must be a 1-D boolean mask, got dtype {m.dtype}, shape {m.shape}")
        d = np.diff(np.concatenate([[False], m, [False]]).astype(np.int8))
        w = np.stack([np.flatnonzero(d == 1), np.flatnonzero(d == -1)], axis=1).astype(np.int64)
        return cls(w.reshape(-1, 2), int(m.size), float("nan"), float("nan"), -1)

    @property
    def mask(self) -> np.ndarray:
        """Boolean mask of length ``n``, True on stick samples."""
        return stick_mask(self.windows, self.n)

    @property
    def rule(self) -> dict[str, float]:
        """The offline rule's parameters, ``{"v_l", "v_s", "window"}``."""
        return {"v_l": self.v_l, "v_s": self.v_s, "window": self.window}

    def same_rule(self, v_l: float, v_s: float, window: int) -> bool:
        """Whether these windows were found by the offline rule with these parameters."""
        return (self.v_l, self.v_s, self.window) == (float(v_l), float(v_s), int(window))

    def to_variables(self) -> dict[str, xr.Variable]:
        """The stored form: ``stick_start``, ``stick_end`` on ``stick_window``."""
        found = self.window >= 0
        method = (f"half-open windows [start, end) between the offline slips of v_x (paper sec. "
                  f"II.C.1: v_l={self.v_l:g}, v_s={self.v_s:g}, window={self.window})" if found
                  else "half-open windows [start, end) of a given stick mask")
        attrs = {"units": "1", "method": method, "offline_v_l": self.v_l,
                 "offline_v_s": self.v_s, "offline_window": np.int64(self.window),
                 "series_length": np.int64(self.n)}
        return {
            "stick_start": xr.Variable((STICK_DIM,), self.windows[:, 0].copy(),
                                       {**attrs, "long_name": "first sample of the stick window"}),
            "stick_end": xr.Variable((STICK_DIM,), self.windows[:, 1].copy(),
                                     {**attrs, "long_name": "one past the last sample of the stick window"}),
        }

    def add_to(self, ds: xr.Dataset) -> xr.Dataset:
        """A copy of ``ds`` holding these windows (replacing any stored ones)."""
        out = ds.drop_vars([v for v in STICK_VARIABLES if v in ds])
        for name, var in self.to_variables().items():
            out[name] = var
        return out

    @classmethod
    def from_dataset(cls, ds: xr.Dataset) -> StickWindows | None:
        """The windows stored in ``ds`` (None if it holds none)."""
        if not all(v in ds for v in STICK_VARIABLES):
            return None
        a = ds["stick_start"].attrs
        w = np.stack([ds["stick_start"].values, ds["stick_end"].values], axis=1).astype(np.int64)
        n = int(a["series_length"])
        if w.size and (w[:, 0].min() < 0 or w[:, 1].max() > n or (w[:, 1] < w[:, 0]).any()):
            from grandata.schema import SchemaError

            raise SchemaError(f"stick windows must satisfy 0 <= start <= end <= {n} (the "
                              f"series length), got {w[(w[:, 0] < 0) | (w[:, 1] > n) | (w[:, 1] < w[:, 0])][0].tolist()}",
                              file=ds.encoding.get("source"), variable="stick_start")
        return cls(w.reshape(-1, 2), n, float(a["offline_v_l"]),
                   float(a["offline_v_s"]), int(a["offline_window"]))
