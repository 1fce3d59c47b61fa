"""The paper's figures 7-13: threshold scans, rates, T_e^m, displacement, advance notice.

Each function takes an :class:`grandata.events.EventAnalysis` (or an EVENTS dataset) and a
model ``path``; see :mod:`grandata.report.figures` for the conventions.
"""
from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from grandata.events import EventAnalysis, match_events
from grandata.naming import DEFAULT_PATH
from grandata.report.figure_common import (
    CLASS_COLOR,
    COLOR,
    LABEL,
    MEASURES,
    as_analysis,
    keys_on_path,
    panel_with_nme,
    set_xscale,
    source_dataset,
)

__all__ = ["fig7_detection_counts", "fig8_local_change", "fig9_rates", "fig10_Te_m_scatter",
           "fig11_displacement", "fig12_advance_notice", "fig13_velocity_at_detection"]


# ------------------------------------------------------------------------------ fig. 7


def fig7_detection_counts(source: Any, path: str = DEFAULT_PATH, xscale: str = "auto") -> Figure:
    """Fig. 7: (a) number of events against :math:`T_e` per measure, :math:`T_e^c` marked;
    (b) aftershock-adjusted counts for :math:`T_e \\ge T_e^c`. The dashed line is the
    number of offline slips."""
    an = as_analysis(source)
    keys = keys_on_path(an, path)
    fig = Figure(figsize=(10, 3.6), layout="constrained")
    ax_a, ax_b = fig.subplots(1, 2)
    for m, k in keys.items():
        r = an.rates[k]
        th = r.index.to_numpy()
        ax_a.plot(th, r["count"], color=COLOR.get(m), label=f"{LABEL.get(m, m)} ($T_e^c$={an.Te_c[k]:.3g})")
        kc = int(np.argmin(np.abs(th - an.Te_c[k])))
        ax_a.plot(th[kc], r["count"].iloc[kc], "o", color=COLOR.get(m))
        ax_b.plot(th, r["count_adj"], color=COLOR.get(m), label=LABEL.get(m, m))
        set_xscale(ax_a, th, xscale)
        set_xscale(ax_b, th, xscale)
    for ax, t in ((ax_a, "(a) events detected"), (ax_b, "(b) aftershocks removed")):
        ax.axhline(len(an.slips), color="k", ls="--", lw=0.8, label="offline slips")
        ax.set_xlabel("$T_e$")
        ax.set_ylabel("number of events")
        ax.set_title(t, loc="left", fontsize="small")
        ax.set_yscale("symlog", linthresh=1)
        ax.set_ylim(bottom=0)  # counts: no negative decades on the symlog axis
    ax_a.legend(fontsize="x-small")
    ax_b.legend(fontsize="x-small")
    return fig


# ------------------------------------------------------------------------------ fig. 8


def fig8_local_change(source: Any, event: int | None = None, path: str = DEFAULT_PATH) -> Figure:
    """Fig. 8: a local change (W2B0 event at its :math:`T_e^c` matching no :math:`f_{plr}`
    event), seen in (a) :math:`v_x`, (b) :math:`f_{plr}`, (c) W2B0 with NME insets, and
    (d) the broken-contact force :math:`f_{bc}`. The red dot marks the W2B0 detection.

    ``event``: row of the W2B0 events at :math:`T_e^c` classed local change (default the
    one with the largest :math:`T_e^m`).
    """
    an = as_analysis(source)
    keys = keys_on_path(an, path, need=False)
    if "w2b0" not in keys:
        raise ValueError(f"source: fig. 8 needs the W2B0 model on path {path!r}")
    evs = an.events[keys["w2b0"]]
    lc = evs[evs["class"] == "local change"]
    if event is None:
        if not len(lc):
            raise ValueError("source: no local-change event to show")
        event = int(lc.index[np.nanargmax(lc["Te_m"].to_numpy())])
    s, e = int(evs.loc[event, "start"]), int(evs.loc[event, "end"])
    n = source_dataset(an).sizes["time"]
    lo, hi = max(0, s - 150), min(n, e + 100)
    rows = [m for m in MEASURES if m in source_dataset(an)] + (["f_bc"] if "f_bc" in source_dataset(an) else [])
    fig = Figure(figsize=(6, 2.0 * len(rows)), layout="constrained")
    axes = np.atleast_1d(fig.subplots(len(rows), 1, sharex=True))
    for i, (ax, m) in enumerate(zip(axes, rows)):
        panel_with_nme(ax, an, m, keys.get(m) if m != "f_bc" else None, lo, hi, [s] if m == "w2b0" else [])
        ax.set_title(f"({chr(97 + i)})", loc="left", fontsize="small")
        if m == "f_bc":
            ax.axvline(s, color="red", lw=0.6, ls=":")
    axes[-1].set_xlabel(r"t ($\delta t$)")
    fig.suptitle(f"local change at t = {s} (W2B0 at $T_e^c$ = {an.Te_c[keys['w2b0']]:.3g}, path {path})", fontsize="small")
    return fig


# ------------------------------------------------------------------------------ fig. 9


def _above_c(an: EventAnalysis, k: str) -> pd.DataFrame:
    r = an.rates[k]
    return r[r.index >= an.Te_c[k]]


def _need_slips(an: EventAnalysis, what: str) -> None:
    """Refuse (ValueError, so :func:`all_figures` skips with the reason) a figure defined
    over the offline slips when the run has none: it would be drawn empty."""
    if len(an.slips) == 0:
        raise ValueError(f"source: no offline slip in this run, so {what} is undefined")


def fig9_rates(source: Any, path: str = DEFAULT_PATH, xscale: str = "auto") -> Figure:
    """Fig. 9: (a) true positive rate :math:`r_{tp}(T_e)`; (b) false positive rate
    :math:`r_{fp}` (dashed) and aftershock-adjusted :math:`r_{fp}` (solid), for
    :math:`T_e \\ge T_e^c`."""
    an = as_analysis(source)
    _need_slips(an, "r_tp (fig. 9)")
    fig = Figure(figsize=(10, 3.6), layout="constrained")
    ax_a, ax_b = fig.subplots(1, 2)
    for m, k in keys_on_path(an, path).items():
        r = _above_c(an, k)
        th = r.index.to_numpy()
        ax_a.plot(th, r["r_tp"], color=COLOR.get(m), label=LABEL.get(m, m))
        ax_b.plot(th, r["r_fp"], color=COLOR.get(m), ls="--")
        ax_b.plot(th, r["r_fp_adj"], color=COLOR.get(m), label=LABEL.get(m, m))
        set_xscale(ax_a, th, xscale)
        set_xscale(ax_b, th, xscale)
    ax_a.set_ylabel("$r_{tp}$")
    ax_b.set_ylabel("$r_{fp}$ (dashed), adjusted (solid)")
    for ax, t in ((ax_a, "(a)"), (ax_b, "(b)")):
        ax.set_xlabel("$T_e$")
        ax.set_ylim(-0.03, 1.03)
        ax.set_title(t, loc="left", fontsize="small")
        ax.legend(fontsize="x-small")
    return fig


# ------------------------------------------------------------------------ figs. 10-11


def fig10_Te_m_scatter(source: Any, path: str = DEFAULT_PATH) -> Figure:
    r"""Fig. 10: :math:`T_e^m` of events detected at :math:`T_e^c` by two measures (matched
    pairs): (a) :math:`v_x`–:math:`f_{plr}`, (b) W2B0–:math:`v_x`, (c)
    W2B0–:math:`f_{plr}`; blue: slip (either event matches an offline slip), green:
    micro-slip."""
    an = as_analysis(source)
    keys = keys_on_path(an, path, need=False)
    pairs = [("v_x", "f_plr"), ("w2b0", "v_x"), ("w2b0", "f_plr")]
    pairs = [(a, b) for a, b in pairs if a in keys and b in keys]
    if not pairs:
        raise ValueError(f"source: fig. 10 needs at least two of {MEASURES} on path {path!r}")
    pairs = [(a, b) for a, b in pairs
             if len(match_events(an.events[keys[a]], an.events[keys[b]]))]
    if not pairs:
        raise ValueError("source: no event detected at T_e^c by two measures (fig. 10)")
    fig = Figure(figsize=(3.6 * len(pairs), 3.4), layout="constrained")
    axes = np.atleast_1d(fig.subplots(1, len(pairs)))
    for i, (ax, (a, b)) in enumerate(zip(axes, pairs)):
        ea, eb = an.events[keys[a]], an.events[keys[b]]
        mt = match_events(ea, eb)
        slip = (ea["slip"].to_numpy()[mt["a"]] >= 0) | (eb["slip"].to_numpy()[mt["b"]] >= 0)
        x = eb["Te_m"].to_numpy()[mt["b"]]
        y = ea["Te_m"].to_numpy()[mt["a"]]
        for cls, sel in (("micro-slip", ~slip), ("slip", slip)):
            ax.scatter(x[sel], y[sel], s=10, color=CLASS_COLOR[cls], label=f"{cls} ({int(sel.sum())})")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel(f"$T_e^m$ of {LABEL.get(b, b)}")
        ax.set_ylabel(f"$T_e^m$ of {LABEL.get(a, a)}")
        ax.set_title(f"({chr(97 + i)})", loc="left", fontsize="small")
        ax.legend(fontsize="x-small")
    return fig


def fig11_displacement(source: Any, path: str = DEFAULT_PATH) -> Figure:
    """Fig. 11: wall displacement during each event detected at :math:`T_e^c` against its
    :math:`T_e^m`, for (a) :math:`v_x`, (b) :math:`f_{plr}`, (c) W2B0; blue slip, green
    micro-slip, red local change, grey other."""
    an = as_analysis(source)
    keys = keys_on_path(an, path)
    fig = Figure(figsize=(3.6 * len(keys), 3.4), layout="constrained")
    axes = np.atleast_1d(fig.subplots(1, len(keys)))
    for i, (ax, (m, k)) in enumerate(zip(axes, keys.items())):
        ev = an.events[k]
        if "displacement" not in ev:
            raise ValueError("source: no wall displacement (the dataset had no wall_x)")
        for cls in ("other", "local change", "micro-slip", "slip"):
            sel = (ev["class"] == cls).to_numpy()
            if sel.any():
                ax.scatter(ev["Te_m"].to_numpy()[sel], np.abs(ev["displacement"].to_numpy()[sel]), s=10,
                           color=CLASS_COLOR[cls], label=f"{cls} ({int(sel.sum())})")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel(f"$T_e^m$ of {LABEL.get(m, m)}")
        ax.set_ylabel("wall displacement (d)")
        ax.set_title(f"({chr(97 + i)})", loc="left", fontsize="small")
        ax.legend(fontsize="x-small")
    return fig


# ------------------------------------------------------------------------ figs. 12-13


# duplicates: kept: figs. 9 and 12 are the paper's two-panel plots over T_e >= T_e^c; each
# names its own columns, labels and axes, and a shared plotter would take more arguments
# than the loop has lines.
def fig12_advance_notice(source: Any, path: str = DEFAULT_PATH, xscale: str = "auto") -> Figure:
    r"""Fig. 12: (a) median advance notice :math:`\langle t_a\rangle` over the slips detected
    at :math:`T_e`; (b) share :math:`r_a` of slips detected in advance; :math:`T_e \ge
    T_e^c`."""
    an = as_analysis(source)
    _need_slips(an, "the advance notice (fig. 12)")
    fig = Figure(figsize=(10, 3.6), layout="constrained")
    ax_a, ax_b = fig.subplots(1, 2)
    for m, k in keys_on_path(an, path).items():
        r = _above_c(an, k)
        th = r.index.to_numpy()
        ax_a.plot(th, r["ta_median"], color=COLOR.get(m), label=LABEL.get(m, m))
        ax_b.plot(th, r["r_a"], color=COLOR.get(m), label=LABEL.get(m, m))
        set_xscale(ax_a, th, xscale)
        set_xscale(ax_b, th, xscale)
    ax_a.axhline(0, color="k", lw=0.6)
    ax_a.set_ylabel(r"$\langle t_a \rangle$ ($\delta t$)")
    ax_b.set_ylabel("$r_a$")
    ax_b.set_ylim(-0.03, 1.03)
    for ax, t in ((ax_a, "(a)"), (ax_b, "(b)")):
        ax.set_xlabel("$T_e$")
        ax.set_title(t, loc="left", fontsize="small")
        ax.legend(fontsize="x-small")
    return fig


def fig13_velocity_at_detection(source: Any, path: str = DEFAULT_PATH, xscale: str = "auto") -> Figure:
    r"""Fig. 13: median :math:`|v_x|` at the detection of slips against :math:`T_e \ge
    T_e^c` (lines) with one standard deviation (shaded); dashed: :math:`v_l` (black) and
    :math:`v_s` (red) of the offline method."""
    an = as_analysis(source)
    _need_slips(an, "|v_x| at the detection of slips (fig. 13)")
    fig = Figure(figsize=(5.5, 3.8), layout="constrained")
    ax = fig.subplots()
    for m, k in keys_on_path(an, path).items():
        r = _above_c(an, k)
        th = r.index.to_numpy()
        med, sd = r["vx_median"].to_numpy(), r["vx_std"].to_numpy()
        ax.plot(th, med, color=COLOR.get(m), label=LABEL.get(m, m))
        ax.fill_between(th, np.maximum(med - sd, 0), med + sd, color=COLOR.get(m), alpha=0.2, lw=0)
        set_xscale(ax, th, xscale)
    ax.axhline(an.params["v_l"], color="k", ls="--", lw=0.8, label="$v_l$")
    ax.axhline(an.params["v_s"], color="red", ls="--", lw=0.8, label="$v_s$")
    ax.set_xlabel("$T_e$")
    ax.set_ylabel(r"$|v_x|$ at detection (d/$\tau_c$)")
    ax.set_yscale("symlog", linthresh=an.params["v_s"] / 10)
    ax.set_ylim(bottom=0)
    ax.legend(fontsize="x-small")
    return fig
