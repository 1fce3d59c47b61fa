"""The paper's figures, one function each, from an event analysis (and a raw run for 1a).

Every function returns a :class:`matplotlib.figure.Figure` built without pyplot (so it
never opens a window, never calls pyplot's show and displays once in Jupyter); save it
with ``fig.savefig(...)``. Time axes are in samples (units of the output interval
:math:`\\delta t`), as in the paper.

The *source* argument of figs. 1b-13 is either an
:class:`grandata.events.EventAnalysis` (from :func:`grandata.events.analyze`) or an
EVENTS dataset (written by ``grandata events``), which is turned into one with
:meth:`~grandata.events.EventAnalysis.from_dataset`. ``path`` selects the model path
(``"dlm"``: discount filter / EKF, ``"uc"``: statsmodels); each path uses its own
thresholds :math:`T_e^c`.
"""
from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import pandas as pd
import xarray as xr
from matplotlib.collections import EllipseCollection, LineCollection
from matplotlib.colors import LogNorm
from matplotlib.figure import Figure

from grandata.events import EventAnalysis, first_overlap, online_events
from grandata.models.paths import get_path
from grandata.naming import DEFAULT_PATH, Key
from grandata.report.figure_common import (
    COLOR,
    FIG6_STYLES,
    LABEL,
    MEASURES,
    as_analysis,
    dots,
    keys_on_path,
    panel_with_nme,
    series,
    nme_series,
    source_dataset,
    sparse_ticks,
)
from grandata.report.figures_detection import (
    fig7_detection_counts,
    fig8_local_change,
    fig9_rates,
    fig10_Te_m_scatter,
    fig11_displacement,
    fig12_advance_notice,
    fig13_velocity_at_detection,
)

__all__ = [
    "fig1a_snapshot",
    "fig1b_wall_position",
    "fig2_measures",
    "fig3_vx_samples",
    "fig4_fplr_samples",
    "fig5_w2b0_samples",
    "fig6_detection_examples",
    "fig7_detection_counts",
    "fig8_local_change",
    "fig9_rates",
    "fig10_Te_m_scatter",
    "fig11_displacement",
    "fig12_advance_notice",
    "fig13_velocity_at_detection",
    "all_figures",
]


# ------------------------------------------------------------------------------ fig. 1


def fig1a_snapshot(run: xr.Dataset, frame: int = 0, *, force_lines: bool = True, cmap: str = "viridis") -> Figure:
    """Fig. 1a: the particles of one frame of a raw run, coloured by contact force.

    Each system particle is coloured by the sum of the normal forces at its contacts; wall
    particles are grey. With ``force_lines``, system-system contacts are drawn as
    segments of width proportional to their force (the force network FN; contacts whose
    minimal image crosses the periodic boundary are omitted).

    Parameters
    ----------
    run
        Raw run dataset (contracts: ``x``, ``y``, ``radius``, ``role``, ``contact_i``,
        ``contact_j``, ``fn``, ``n_contacts``; attr ``box_width``).
    frame
        Index along ``time``.
    """
    for v in ("x", "y", "radius", "role", "contact_i", "contact_j", "fn", "n_contacts"):
        if v not in run:
            raise ValueError(f"run: missing variable {v!r} (fig. 1a needs a raw run dataset)")
    nt = run.sizes["time"]
    if not -nt <= frame < nt:
        raise ValueError(f"frame: {frame} out of range for {nt} frames")
    fr = run.isel(time=frame)
    x = np.asarray(fr["x"].values, float)
    y = np.asarray(fr["y"].values, float)
    r = np.asarray(run["radius"].values, float)
    role = np.asarray(run["role"].values)
    nc = int(fr["n_contacts"].values)
    ci = np.asarray(fr["contact_i"].values[:nc], np.int64)
    cj = np.asarray(fr["contact_j"].values[:nc], np.int64)
    fn = np.asarray(fr["fn"].values[:nc], float)
    load = np.zeros(x.size)
    np.add.at(load, ci, fn)
    np.add.at(load, cj, fn)
    sysm = role == 0
    fig = Figure(figsize=(8, 4), layout="constrained")
    ax = fig.subplots()
    # log colour scale (force sums span decades): from 1e-3 of the largest, or the smallest
    # positive sum if larger; unloaded particles get the bottom colour
    norm_max = float(load[sysm].max()) if sysm.any() and load[sysm].max() > 0 else 1.0
    pos = load[sysm][load[sysm] > 0]
    norm_min = max(float(pos.min()) if pos.size else norm_max * 1e-3, norm_max * 1e-3)
    if norm_min >= norm_max:
        norm_min = norm_max / 10
    col = EllipseCollection(2 * r[sysm], 2 * r[sysm], 0, units="xy", offsets=np.c_[x[sysm], y[sysm]],
                            offset_transform=ax.transData, cmap=cmap, edgecolors="none",
                            norm=LogNorm(vmin=norm_min, vmax=norm_max, clip=True))
    col.set_array(np.clip(load[sysm], norm_min, None))
    ax.add_collection(col)
    if (~sysm).any():
        walls = EllipseCollection(2 * r[~sysm], 2 * r[~sysm], 0, units="xy", offsets=np.c_[x[~sysm], y[~sysm]],
                                  offset_transform=ax.transData, facecolors="0.6", edgecolors="none")
        ax.add_collection(walls)
    if force_lines and nc:
        box = float(run.attrs.get("box_width", np.inf))
        ok = sysm[ci] & sysm[cj] & (np.abs(x[ci] - x[cj]) < box / 2)
        if ok.any():
            segs = np.stack([np.c_[x[ci[ok]], y[ci[ok]]], np.c_[x[cj[ok]], y[cj[ok]]]], axis=1)
            mean_f = fn[ok].mean() if fn[ok].mean() > 0 else 1.0
            ax.add_collection(LineCollection(segs, linewidths=1.5 * fn[ok] / mean_f, colors="k", alpha=0.6))
    ax.set_xlim(x.min() - r.max(), x.max() + r.max())
    ax.set_ylim(y.min() - r.max(), y.max() + r.max())
    ax.set_aspect("equal")
    ax.set_xlabel("x (d)")
    ax.set_ylabel("y (d)")
    t = run["time"].values[frame] if "time" in run.coords else frame
    ax.set_title(f"(a) frame {frame} (t = {t:g}); {nc} contacts")
    fig.colorbar(col, ax=ax, shrink=0.8, label="sum of contact normal forces (log scale)")
    return fig


def fig1b_wall_position(source: Any, n: int = 10_000) -> Figure:
    """Fig. 1b: top-wall position over the first ``n`` outputs, red dots at the starts of
    the offline slips."""
    an = as_analysis(source)
    x = series(an, "wall_x")
    hi = min(n, x.size)
    fig = Figure(figsize=(7, 3), layout="constrained")
    ax = fig.subplots()
    ax.plot(np.arange(hi), x[:hi], "k-", lw=0.8)
    dots(ax, x, an.slips["start"].to_numpy(), 0, hi, "red", "slip start (offline)")
    ax.set_xlabel(r"t ($\delta t$)")
    ax.set_ylabel("top-wall x (d)")
    ax.set_title(f"(b) wall position, {_first(hi, x.size)}; "
                 f"{int((an.slips['start'] < hi).sum())} offline slip starts")
    if ax.get_legend_handles_labels()[0]:
        ax.legend(loc="upper left", fontsize="small")
    return fig


def fig2_measures(source: Any, n: int = 10_000, measures: Sequence[str] = MEASURES) -> Figure:
    """Fig. 2: samples of the measures over the first ``n`` outputs, with the offline slip
    starts in red."""
    an = as_analysis(source)
    ds = source_dataset(an)
    measures = [m for m in measures if m in ds]
    if not measures:
        raise ValueError("source: none of the measures is in the dataset")
    fig = Figure(figsize=(7, 2.2 * len(measures)), layout="constrained")
    axes = np.atleast_1d(fig.subplots(len(measures), 1, sharex=True))
    starts = an.slips["start"].to_numpy()
    for i, (ax, m) in enumerate(zip(axes, measures)):
        y = series(an, m)
        hi = min(n, y.size)
        ax.plot(np.arange(hi), y[:hi], color=COLOR.get(m, "k"), lw=0.6)
        dots(ax, y, starts, 0, hi, "red")
        ax.set_ylabel(LABEL.get(m, m))
        ax.set_title(f"({chr(97 + i)})", loc="left", fontsize="small")
    axes[-1].set_xlabel(r"t ($\delta t$)")
    fig.suptitle(f"measures, {_first(hi, y.size)}; red: offline slip starts", fontsize="medium")
    return fig


def _first(shown: int, total: int) -> str:
    """``"first 10,000 of 50,000 outputs"`` (or ``"all 3,000 outputs"``)."""
    return (f"first {shown:,} of {total:,} outputs" if shown < total
            else f"all {total:,} outputs")


# -------------------------------------------------------------------------- figs. 3-5


def _pick_slips(an: EventAnalysis, which: Sequence[int] | None, k: int = 3) -> list[int]:
    n = len(an.slips)
    if n == 0:
        raise ValueError("source: no offline slip to show")
    if which is not None:
        bad = [w for w in which if not 0 <= w < n]
        if bad:
            raise ValueError(f"which: slip indices {bad} out of range (0..{n - 1})")
        return list(which)
    comp = np.flatnonzero(an.slips["complete"].to_numpy())
    pool = comp if comp.size else np.arange(n)
    return sorted(set(pool[np.linspace(0, pool.size - 1, min(k, pool.size)).round().astype(int)].tolist()))


def _window(an: EventAnalysis, i: int, n: int) -> tuple[int, int, int | None]:
    s, e = int(an.slips["start"].iloc[i]), int(an.slips["end"].iloc[i])
    L = max(e - s, 1)
    lo = max(0, s - max(100, L))
    nxt = int(an.slips["start"].iloc[i + 1]) if i + 1 < len(an.slips) else None
    if nxt is not None and nxt - e < 3000:
        hi = min(n, nxt + 40)
    else:
        hi = min(n, e + max(300, 2 * L))
        nxt = None
    return lo, hi, nxt


def _samples(an: EventAnalysis, measure: str, which: Sequence[int] | None, title: str) -> Figure:
    y = series(an, measure)
    idx = _pick_slips(an, which)
    fig = Figure(figsize=(7, 2.3 * len(idx)), layout="constrained")
    axes = np.atleast_1d(fig.subplots(len(idx), 1))
    starts = an.slips["start"].to_numpy()
    ends = an.slips["end"].to_numpy()
    for j, (ax, i) in enumerate(zip(axes, idx)):
        lo, hi, nxt = _window(an, i, y.size)
        t = np.arange(lo, hi)
        ax.plot(t, y[lo:hi], color=COLOR.get(measure, "k"), lw=0.7)
        dots(ax, y, starts, lo, hi, "red", "start" if j == 0 else None)
        dots(ax, y, ends, lo, hi, "green", "end" if j == 0 else None)
        ax.set_ylabel(LABEL.get(measure, measure))
        ax.set_title(f"({chr(97 + j)}) slip {i}", loc="left", fontsize="small")
        if nxt is not None and nxt - 150 > lo:
            ins = ax.inset_axes([0.6, 0.5, 0.37, 0.45])
            zl, zh = max(lo, nxt - 150), min(hi, nxt + 5)
            ins.plot(np.arange(zl, zh), y[zl:zh], color=COLOR.get(measure, "k"), lw=0.7)
            dots(ins, y, starts, zl, zh, "red")
            sparse_ticks(ins)
    axes[0].legend(loc="upper left", fontsize="small")
    axes[-1].set_xlabel(r"t ($\delta t$)")
    fig.suptitle(title, fontsize="medium")
    return fig


def fig3_vx_samples(source: Any, which: Sequence[int] | None = None) -> Figure:
    """Fig. 3: three slips seen in :math:`|v_x|`, offline starts (red) and ends (green);
    insets zoom into the time just before the next slip. ``which``: slip indices
    (default three complete slips spread over the run)."""
    return _samples(as_analysis(source), "v_x", which, "wall velocity around slip events")


def fig4_fplr_samples(source: Any, which: Sequence[int] | None = None) -> Figure:
    """Fig. 4: the same slips as fig. 3 seen in :math:`f_{plr}`."""
    return _samples(as_analysis(source), "f_plr", which, "left-right percolation force around slip events")


def fig5_w2b0_samples(source: Any, which: Sequence[int] | None = None) -> Figure:
    """Fig. 5: the same slips as fig. 3 seen in W2B0."""
    return _samples(as_analysis(source), "w2b0", which, "W2B0 around slip events")


# ------------------------------------------------------------------------------ fig. 6


#: the paper's fig. 6 thresholds (discount path, T_e^c = 0.1 for v_x) and their ratios
PAPER_FIG6_TE = (0.1, 0.4, 1.5)
FIG6_RATIOS = (1.0, 4.0, 15.0)


def _fig6_thresholds(an: EventAnalysis, key: Key, path: str, thresholds: Any) -> tuple[float, ...]:
    if thresholds is None:
        return tuple(an.Te_c[key] * r for r in FIG6_RATIOS)
    if isinstance(thresholds, str):
        if thresholds != "paper":
            raise ValueError(f"thresholds: expected None, 'paper' or numbers, got {thresholds!r}")
        if not get_path(path).paper_thresholds:
            raise ValueError(f"thresholds='paper': the paper's values belong to its discount filter, not to path {path!r}")
        return PAPER_FIG6_TE
    out = tuple(float(t) for t in thresholds)
    if not 1 <= len(out) <= len(FIG6_STYLES):
        raise ValueError(f"thresholds: give 1 to {len(FIG6_STYLES)} values")
    return out


def _detections(an: EventAnalysis, key: Key, target: pd.DataFrame, thresholds: Sequence[float]) -> list[int | None]:
    """Start of the earliest event at each threshold that matches ``target`` (one row)."""
    nme = nme_series(an, key)
    out: list[int | None] = []
    for T in thresholds:
        evs = online_events(nme, T, m=an.params["m"], burn_in=an.params["burn_in"])
        j = first_overlap(target[["start", "end"]].reset_index(drop=True), evs)[0] if len(evs) else -1
        out.append(int(evs["start"].iloc[j]) if j >= 0 else None)
    return out


def fig6_detection_examples(
    source: Any,
    slip: int | None = None,
    micro: int | None = None,
    thresholds: Sequence[float] | str | None = None,
    path: str = DEFAULT_PATH,
) -> Figure:
    """Fig. 6: detection of (a-c) a slip and (d-f) a micro-slip by each measure's model,
    with insets of the NME and vertical lines at the detection times at three thresholds
    (solid green, dashed orange, dotted red; paper: :math:`T_e` = 0.1, 0.4, 1.5).

    Parameters
    ----------
    slip
        Offline slip index (default: the complete slip of median duration).
    micro
        Row of the ``v_x`` events at :math:`T_e^c` classed micro-slip (default: the one
        with the largest NME peak).
    thresholds
        None (default): each model's own :math:`T_e^c` times (1, 4, 15), the ratios of the
        paper's 0.1, 0.4, 1.5 to its :math:`T_e^c` = 0.1 (an NME's scale depends on the
        measure and the path, so one set of values rarely fits all); ``"paper"``: 0.1, 0.4,
        1.5 for every measure (discount path only); or up to three values for all.
    """
    an = as_analysis(source)
    keys = keys_on_path(an, path)
    per_key = {m: _fig6_thresholds(an, k, path, thresholds) for m, k in keys.items()}
    n = source_dataset(an).sizes["time"]
    cols = []
    if len(an.slips):
        if slip is None:
            comp = an.slips[an.slips["complete"]]
            pool = comp if len(comp) else an.slips
            dur = (pool["end"] - pool["start"]).to_numpy()
            slip = int(pool.index[np.argsort(dur)[len(dur) // 2]])
        cols.append(("slip", an.slips.loc[[slip]]))
    kv = keys.get("v_x")
    if kv is not None:
        evs = an.events[kv]
        ms = evs[evs["class"] == "micro-slip"]
        if len(ms):
            if micro is None:
                micro = int(ms.index[np.argmax(ms["nme_peak"].to_numpy())])
            cols.append(("micro-slip", evs.loc[[micro]]))
    if not cols:
        raise ValueError("source: no slip and no micro-slip to show")
    measures = [m for m in MEASURES if m in source_dataset(an)]
    fig = Figure(figsize=(max(6.0, 5 * len(cols)), 2.4 * len(measures)), layout="constrained")
    axes = np.asarray(fig.subplots(len(measures), len(cols), squeeze=False))
    letter = 0
    for c, (kind, target) in enumerate(cols):
        s, e = int(target["start"].iloc[0]), int(target["end"].iloc[0])
        lo, hi = max(0, s - 150), min(n, max(e, s + 60) + 60)
        for r, m in enumerate(measures):
            key = keys.get(m)
            ths = per_key.get(m)
            dets = _detections(an, key, target, ths) if key else None
            marks = [s] if kind == "slip" else []
            panel_with_nme(axes[r, c], an, m, key, lo, hi, marks, ths, dets)
            axes[r, c].set_title(f"({chr(97 + letter)}) {kind}, {LABEL.get(m, m)}", loc="left", fontsize="small")
            letter += 1
        axes[-1, c].set_xlabel(r"t ($\delta t$)")
    how = r"$T_e^c \times$ (1, 4, 15)" if thresholds is None else "given $T_e$"
    fig.suptitle(f"detection at {how}: green, orange dashed, red dotted (path {path})", fontsize="small")
    return fig


# ------------------------------------------------------------------------------- all


def all_figures(
    source: Any, run: xr.Dataset | None = None, path: str = DEFAULT_PATH, frame: int = 0
) -> tuple[dict[str, Figure], dict[str, str]]:
    """Every figure that the data allows: ``({stem: Figure}, {stem: reason skipped})``.

    Stems are ``fig01a_snapshot`` ... ``fig13_velocity_at_detection``; fig. 1a needs the
    raw ``run``. A figure whose inputs are missing (e.g. no local change for fig. 8) is
    skipped with its reason, never drawn empty.
    """
    an = as_analysis(source)
    makers: list[tuple[str, Any]] = []
    if run is not None:
        makers.append(("fig01a_snapshot", lambda: fig1a_snapshot(run, frame)))
    makers += [
        ("fig01b_wall_position", lambda: fig1b_wall_position(an)),
        ("fig02_measures", lambda: fig2_measures(an)),
        ("fig03_vx_samples", lambda: fig3_vx_samples(an)),
        ("fig04_fplr_samples", lambda: fig4_fplr_samples(an)),
        ("fig05_w2b0_samples", lambda: fig5_w2b0_samples(an)),
        ("fig06_detection_examples", lambda: fig6_detection_examples(an, path=path)),
        ("fig07_detection_counts", lambda: fig7_detection_counts(an, path)),
        ("fig08_local_change", lambda: fig8_local_change(an, path=path)),
        ("fig09_rates", lambda: fig9_rates(an, path)),
        ("fig10_Te_m_scatter", lambda: fig10_Te_m_scatter(an, path)),
        ("fig11_displacement", lambda: fig11_displacement(an, path)),
        ("fig12_advance_notice", lambda: fig12_advance_notice(an, path)),
        ("fig13_velocity_at_detection", lambda: fig13_velocity_at_detection(an, path)),
    ]
    figs: dict[str, Figure] = {}
    skipped: dict[str, str] = {}
    for stem, make in makers:
        try:
            figs[stem] = make()
        except ValueError as exc:
            skipped[stem] = str(exc)
    return figs, skipped
