"""What the figures of :mod:`grandata.report.figures` share: labels, colours and data access."""
from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import xarray as xr
from matplotlib.ticker import LogLocator, MaxNLocator

from grandata.events import EventAnalysis
from grandata import naming
from grandata.naming import PAPER_MEASURES
from grandata.naming import Key

__all__ = ["MEASURES", "LABEL", "COLOR", "CLASS_COLOR", "FIG6_STYLES", "as_analysis",
           "source_dataset", "nme_series", "series", "keys_on_path", "set_xscale", "dots", "sparse_ticks",
           "panel_with_nme"]

MEASURES = PAPER_MEASURES
LABEL = {"v_x": r"$|v_x|$", "f_plr": r"$f_{plr}$", "w2b0": "W2B0", "f_bc": r"$f_{bc}$"}
COLOR = {"v_x": "tab:blue", "f_plr": "tab:orange", "w2b0": "tab:purple"}
CLASS_COLOR = {"slip": "tab:blue", "micro-slip": "tab:green", "local change": "tab:red", "other": "tab:gray"}
#: the paper's detection thresholds of fig. 6 (discount path), with their line styles
FIG6_STYLES = (("tab:green", "-"), ("tab:orange", "--"), ("tab:red", ":"))


def as_analysis(source: Any) -> EventAnalysis:
    """An EventAnalysis, or an EVENTS dataset turned into one."""
    if isinstance(source, EventAnalysis):
        return source
    if isinstance(source, (xr.Dataset, xr.DataTree)):
        return EventAnalysis.from_datatree(source)
    raise TypeError(f"source: expected an EventAnalysis or an EVENTS tree (or 1.x Dataset), got {type(source).__name__}")


def source_dataset(an: EventAnalysis) -> xr.Dataset:
    """The root of the tree an analysis was made from: the measures, ``time`` and the slips
    (ValueError if it holds none)."""
    if an.source is None:
        raise ValueError("source: this analysis holds no dataset; the figure needs the measure series")
    return naming.root(naming.as_tree(an.source))


def nme_series(an: EventAnalysis, key: Key) -> np.ndarray:
    """The NME series of ``(measure, path)`` in the analysed tree (group ``path/measure``)."""
    if an.source is None:
        raise ValueError("source: this analysis holds no dataset; the figure needs the NME series")
    return naming.node(naming.as_tree(an.source), key)["nme"].values


def series(an: EventAnalysis, name: str) -> np.ndarray:
    """A variable of the analysed dataset as floats (``|v_x|`` for ``v_x``)."""
    ds = source_dataset(an)
    if name not in ds:
        raise ValueError(f"source: the dataset has no variable {name!r}, needed by this figure")
    v = np.asarray(ds[name].values, dtype=float)
    return np.abs(v) if name == "v_x" else v


def keys_on_path(an: EventAnalysis, path: str, measures: Sequence[str] = MEASURES, need: bool = True) -> dict[str, Key]:
    """``{measure: (measure, path)}`` of the measures analysed on ``path``."""
    out = {m: (m, path) for m in measures if (m, path) in an.results}
    if need and not out:
        raise ValueError(f"source: no NME of {list(measures)} on path {path!r} was analysed "
                         f"(have {[naming.label(k) for k in an.keys]})")
    return out


def set_xscale(ax, thresholds: np.ndarray, xscale: str) -> None:
    """Log scale for a threshold axis spanning more than a factor 30 (``xscale="auto"``)."""
    if xscale == "auto":
        th = thresholds[thresholds > 0]
        xscale = "log" if th.size > 2 and th.max() / th.min() > 30 else "linear"
    ax.set_xscale(xscale)


def dots(ax, y: np.ndarray, idx: np.ndarray, lo: int, hi: int, color: str, label: str | None = None) -> None:
    """Mark ``y[idx]`` for the indices in ``[lo, hi)``."""
    idx = np.asarray(idx, dtype=np.int64)
    idx = idx[(idx >= lo) & (idx < hi)]
    if idx.size:
        ax.plot(idx, y[idx], "o", color=color, ms=4, zorder=5, label=label)


def sparse_ticks(ax: Any, log_y: bool = False) -> None:
    """Few tick labels on a small inset, so that they never overlap."""
    ax.tick_params(labelsize=6)
    ax.xaxis.set_major_locator(MaxNLocator(nbins=3, integer=True, prune="both"))
    if log_y:
        ax.yaxis.set_major_locator(LogLocator(numticks=3))
    else:
        ax.yaxis.set_major_locator(MaxNLocator(nbins=3, prune="both"))
        ax.yaxis.get_offset_text().set_fontsize(6)


def panel_with_nme(ax, an, measure, key, lo, hi, marks, thresholds=None, dets=None, mark_color="red"):
    """Draw |measure| over [lo, hi) with its |NME| on a twin axis, marks and detections."""
    y = series(an, measure)
    t = np.arange(lo, hi)
    ax.plot(t, y[lo:hi], color=COLOR.get(measure, "k"), lw=0.7)
    dots(ax, y, np.asarray(marks, np.int64), lo, hi, mark_color)
    ax.set_ylabel(LABEL.get(measure, measure))
    if key is None:
        return
    e = np.abs(nme_series(an, key)[lo:hi])
    ins = ax.inset_axes([0.62, 0.52, 0.35, 0.43])
    ins.plot(t, e, "k-", lw=0.6)
    ins.set_yscale("log")
    sparse_ticks(ins, log_y=True)
    ins.set_title("|NME|" if thresholds is None else "|NME|; $T_e$ = " + ", ".join(f"{T:.2g}" for T in thresholds),
                  fontsize=6, pad=1)
    if thresholds is not None and dets is not None:
        for (c, ls), T, d in zip(FIG6_STYLES, thresholds, dets):
            ins.axhline(T, color=c, ls=ls, lw=0.6)
            if d is not None and lo <= d < hi:
                ins.axvline(d, color=c, ls=ls, lw=1)
                ax.axvline(d, color=c, ls=ls, lw=0.8)
