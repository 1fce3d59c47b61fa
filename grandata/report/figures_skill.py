"""Figures of the forecast skill (issue 23), drawn from a SKILL dataset
(:func:`grandata.skill.skill_dataset`): the Molchan diagram, area skill against the
horizon, and the operating curves over the T_e scan on a common alarm-fraction axis."""
from __future__ import annotations

from typing import Any

import numpy as np
import xarray as xr
from matplotlib.figure import Figure

from grandata.models.paths import model_paths
from grandata.naming import DEFAULT_PATH
from grandata.report.figure_common import COLOR, LABEL

__all__ = ["molchan_figure", "molchan_axes", "area_vs_horizon_figure", "operating_curves_figure"]

_NULL_STYLE = {"renewal": ("black", "-"), "renewal_loo": ("dimgray", "--"), "abs_v_x": ("tab:cyan", ":"),
               "random": ("silver", "-.")}
_LINES = ("-", "--", ":", "-.")


def _path_style(path: object) -> str:
    """Line style of a path: solid for the first registered (dlm), dashed for the second (uc), ..."""
    names = model_paths()
    return _LINES[names.index(str(path)) % len(_LINES)] if str(path) in names else "-"


def _label(m: str) -> str:
    return LABEL.get(m, m)


def molchan_figure(sk: xr.Dataset, horizon: int = 50) -> Figure:
    """nu(tau) of |NME| per measure (solid: discount path, dashed: UC) beside the
    reference scores; the diagonal is random alarms."""
    if horizon not in sk["horizon"].values:
        horizon = int(sk["horizon"].values[0])
    fig = Figure(figsize=(5.2, 4.8))
    ax = fig.add_subplot()
    tau = sk["tau"].values
    s = sk.sel(horizon=horizon)
    for m in s["measure"].values:
        for p in s["path"].values:
            nu = s["molchan_nu"].sel(measure=m, path=p).values
            if np.isfinite(nu).any():
                a = float(s["area_skill"].sel(measure=m, path=p))
                ax.plot(tau, nu, color=COLOR.get(m, None), ls=_path_style(p),
                        label=f"{_label(m)} ({p}) {a:.2f}")
    for n in s["score"].values:
        nu = s["null_molchan_nu"].sel(score=n).values
        if np.isfinite(nu).any():
            c, ls = _NULL_STYLE.get(str(n), ("gray", "-"))
            ax.plot(tau, nu, color=c, ls=ls, lw=1, label=f"{n} {float(s['null_area_skill'].sel(score=n)):.2f}")
    molchan_axes(ax, horizon)
    fig.tight_layout()
    return fig


def molchan_axes(ax: Any, horizon: int) -> None:
    """The frame of a Molchan diagram drawn on ``ax``: the diagonal of random alarms, the
    unit square, the axis labels, the title naming H and the legend of area skills."""
    ax.plot([0, 1], [1, 0], color="lightgray", lw=0.8)
    ax.set_xlim(0, 1)
    ax.set_ylim(0, 1)
    ax.set_xlabel(r"$\tau$: fraction of stick outputs in alarm")
    ax.set_ylabel(r"$\nu$: fraction of slips missed")
    ax.set_title(f"Molchan diagram, H = {horizon} outputs (legend: area skill)", fontsize=9)
    ax.legend(fontsize=7, loc="upper right")


def area_vs_horizon_figure(sk: xr.Dataset) -> Figure:
    """Area skill (with its CI) against the horizon H, per score."""
    fig = Figure(figsize=(6.0, 4.2))
    ax = fig.add_subplot()
    hs = sk["horizon"].values.astype(float)
    for m in sk["measure"].values:
        for k, p in enumerate(sk["path"].values):
            q = sk.sel(measure=m, path=p)
            a = q["area_skill"].values
            if not np.isfinite(a).any():
                continue
            x = hs * (1 + 0.03 * (k - 0.5))
            ax.errorbar(x, a, yerr=[a - q["area_skill_low"].values, q["area_skill_high"].values - a],
                        color=COLOR.get(m, None), ls=_path_style(p), marker="o", ms=3, capsize=2,
                        lw=1, label=f"{_label(m)} ({p})")
    for n in sk["score"].values:
        q = sk.sel(score=n)
        a = q["null_area_skill"].values
        if not np.isfinite(a).any():
            continue
        c, ls = _NULL_STYLE.get(str(n), ("gray", "-"))
        ax.fill_between(hs, q["null_area_skill_low"].values, q["null_area_skill_high"].values, color=c, alpha=0.08)
        ax.plot(hs, a, color=c, ls=ls, lw=1, label=str(n))
    ax.axhline(0.5, color="lightgray", lw=0.8)
    ax.set_xscale("log")
    ax.set_xlabel("horizon H (outputs; the last is the stick-slip period)")
    ax.set_ylabel("area skill")
    ax.set_ylim(0.2, 1.0)
    ax.legend(fontsize=7, ncol=2, loc="lower left")
    fig.tight_layout()
    return fig


def operating_curves_figure(sk: xr.Dataset, path: str = DEFAULT_PATH, attribution: str = "leader",
                            end_rule: str = "paper") -> Figure:
    """r_tp, r_fp, the median advance notice (IQR band) and the follower share over the
    T_e scan, against the alarm fraction of each threshold (so measures are compared at
    equal alarm time); the T_e^c point is marked."""
    fig = Figure(figsize=(8.0, 6.0))
    axs = fig.subplots(2, 2, sharex=True)
    s = sk.sel(path=path, attribution=attribution, end_rule=end_rule)
    for m in s["measure"].values:
        q = s.sel(measure=m)
        x = q["alarm_fraction"].values
        if not np.isfinite(x).any():
            continue
        c = COLOR.get(m, None)
        kc = int(q["point_te_index"].sel(operating_point="Te_c"))
        for ax, v in zip(axs.flat, ("r_tp", "r_fp", "ta_median", "follower_share")):
            y = q[v].values
            ax.plot(x, y, color=c, lw=1, label=_label(m))
            if v == "ta_median":
                ax.fill_between(x, q["ta_q25"].values, q["ta_q75"].values, color=c, alpha=0.12)
            if kc >= 0:
                ax.plot([x[kc]], [y[kc]], "o", color=c, ms=4)
    titles = {"r_tp": r"$r_{tp}$ (leader credited)" if attribution == "leader" else r"$r_{tp}$",
              "r_fp": r"$r_{fp}$ (paper)", "ta_median": "median advance notice (outputs), IQR band",
              "follower_share": "follower share"}
    for ax, v in zip(axs.flat, titles):
        ax.set_title(titles[v], fontsize=9)
        ax.set_xscale("log")
    for ax in axs[1]:
        ax.set_xlabel(rf"alarm fraction $\tau$ at H = {int(sk.attrs.get('skill_tau_horizon', 50))}")
    axs[1, 0].axhline(0, color="lightgray", lw=0.8)
    axs[0, 0].legend(fontsize=8)
    fig.suptitle(f"Operating curves over the T_e scan ({path} path; dots: T_e^c)", fontsize=10)
    fig.tight_layout()
    return fig
