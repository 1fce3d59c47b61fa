"""Figures of a simulated run: the top wall's x against time, slips marked (paper fig. 1b)."""
from __future__ import annotations

import os
from typing import Any

import numpy as np

from grandata.regime.offline import DEFAULT_V_L, DEFAULT_V_S, DEFAULT_WINDOW, offline_slips

__all__ = ["plot_wall_x"]


def plot_wall_x(run: Any, slips: Any = None, *, ax: Any = None, v_l: float = DEFAULT_V_L,
                v_s: float = DEFAULT_V_S, window: int = DEFAULT_WINDOW, path: str | os.PathLike | None = None,
                title: str | None = None) -> Any:
    """Plot the top wall's x position against time, with the slip starts and ends marked.

    Parameters
    ----------
    run
        A raw run (:class:`xarray.Dataset` with ``wall_x``, ``wall_vx``, ``spring_x``) or
        the path of one (opened with :func:`grandata.io.open_run`).
    slips
        Slip table with integer ``start`` and ``end`` columns (sample indices); default:
        :func:`grandata.regime.offline_slips` of ``wall_vx`` with ``v_l``, ``v_s``, ``window``.
    ax
        Matplotlib axes to draw into (default: a new figure with two panels, wall x and
        spring force on top, ``|v_x|`` below).
    v_l, v_s, window
        Offline-rule parameters (paper sec. II.C.1) when ``slips`` is not given.
    path
        Save the figure there (PNG, 150 dpi) if given.
    title
        Figure title (default: the scene name and the number of slips).

    Returns
    -------
    matplotlib.figure.Figure
    """
    import matplotlib.pyplot as plt

    if isinstance(run, (str, os.PathLike)):
        from grandata.io import open_run

        run = open_run(run)
    wall_x = np.asarray(run["wall_x"].values, dtype=float)
    vx = np.asarray(run["wall_vx"].values, dtype=float)
    k = np.arange(wall_x.size)
    if slips is None:
        slips = offline_slips(vx, v_l=v_l, v_s=v_s, window=window)
    start = np.asarray(slips["start"], dtype=int)
    end = np.asarray(slips["end"], dtype=int)
    if ax is None:
        fig, axes = plt.subplots(2, 1, figsize=(9, 5.5), sharex=True,
                                 gridspec_kw={"height_ratios": [2, 1]})
        ax, ax_v = axes
    else:
        fig, ax_v = ax.figure, None
    ax.plot(k, wall_x, color="0.2", lw=0.9, label="top wall x")
    ax.plot(start, wall_x[start], "o", color="tab:red", ms=4, label="slip start (offline rule)")
    ax.plot(end, wall_x[end], "o", color="tab:green", ms=3, label="slip end")
    ax.set_ylabel("wall x (d)")
    ax.legend(loc="upper left", fontsize=8, frameon=False)
    if ax_v is not None:
        ax_v.semilogy(k, np.abs(vx) + 1e-12, color="0.3", lw=0.6)
        ax_v.axhline(v_l, color="tab:red", lw=0.8, ls="--", label=f"v_l = {v_l:g}")
        ax_v.axhline(v_s, color="tab:orange", lw=0.8, ls=":", label=f"v_s = {v_s:g}")
        ax_v.set_ylim(1e-7, None)
        ax_v.set_ylabel("|v_x| (d/tau_c)")
        ax_v.set_xlabel("sample index (units of delta t)")
        ax_v.legend(loc="lower left", fontsize=8, frameon=False, ncol=2)
    else:
        ax.set_xlabel("sample index (units of delta t)")
    name = run.attrs.get("scene_name", "run")
    fig.suptitle(title or f"{name}: top-wall x, {len(start)} slips by the offline rule",
                 fontsize=10)
    fig.tight_layout()
    if path is not None:
        fig.savefig(path, dpi=150)
    return fig
