"""The stick-slip map of a sweep: regime, slip rate and slip size over two varied keys.

The paper finds its stick-slip regime "by experimenting" with the pressure and the spring's
speed; :func:`plot_sweep` draws what such experiments find, over the first two dimensions
of a sweep's Dataset (for the paper's question: ``pressure`` x ``v_spring``):

(a) the regime of each point (:data:`grandata.sweep.summary.REGIMES`; a cross marks
    ``no_slip``, hatching ``sliding``) coloured by the slip rate, with the number of slips;
(b) the mean slip size (top-wall displacement) with its spread;
(c) the share of the run in stick windows, with the dominant stick-regime frequency of
    v_x (rad per output; the paper's 0.2476 in the title); "≤" marks a spectrum that rises
    to the lowest frequency searched (no oscillation resolved above it).

A sweep of one key gets the same three panels as curves; further keys are fixed at their
first value (said in the title).
"""
from __future__ import annotations

from typing import Any

import numpy as np
import xarray as xr

from .summary import REGIMES

__all__ = ["plot_sweep"]

_PAPER_OMEGA_VX = 0.2476


def _label(ds: xr.Dataset, dim: str) -> str:
    c = ds[dim]
    key = c.attrs.get("grandata_scene_key", dim)
    unit = c.attrs.get("grandata_unit", c.attrs.get("units", "1"))
    short = {"loading.pressure": "p", "loading.v_spring": "v_spring"}.get(key, key)
    return f"{short} ({unit})" if unit != "1" else short


def _ticks(values: np.ndarray) -> list[str]:
    return [f"{v:g}" if isinstance(v, (int, float, np.number)) else str(v) for v in values]


def plot_sweep(ds: xr.Dataset, dims: tuple[str, str] | None = None) -> Any:
    """The stick-slip map of a sweep Dataset (:func:`grandata.sweep.sweep`).

    Parameters
    ----------
    ds
        The sweep's Dataset (``sweep.nc``).
    dims
        The two dimensions to draw (x, y); default the first two varied keys (with
        ``pressure`` on x and ``v_spring`` on y when both are there).

    Returns
    -------
    matplotlib.figure.Figure
    """
    import matplotlib.pyplot as plt

    grid_dims = [d for d in ds["regime"].dims]
    if dims is None:
        if "pressure" in grid_dims and "v_spring" in grid_dims:
            dims = ("pressure", "v_spring")
        else:
            dims = tuple(grid_dims[:2])  # type: ignore[assignment]
    fixed = {d: 0 for d in grid_dims if d not in dims}
    sub = ds.isel(fixed) if fixed else ds
    title = f"grandata sweep: {ds.attrs.get('scene', '')}"
    if fixed:
        title += " (" + ", ".join(f"{d} = {ds[d].values[0]:g}" for d in fixed) + ")"
    fig, axes = plt.subplots(1, 3, figsize=(13.5, 4.3), constrained_layout=True)
    if len(dims) == 1:
        _curves(axes, ds, sub, dims[0])
        fig.suptitle(title)
        return fig
    _maps(fig, axes, ds, sub.transpose(dims[1], dims[0], ...), dims[0], dims[1])
    frames = ds.attrs.get("frames_per_point", -1)
    fig.suptitle(title + (f", {frames} frames per point" if frames and frames > 0 else "")
                 + "  —  x: no slip, hatched: sliding")
    return fig


def _curves(axes: Any, ds: xr.Dataset, sub: xr.Dataset, xd: str) -> None:
    """A sweep of one key: the three panels as curves."""
    x = sub[xd].values
    axes[0].plot(x, sub["slip_rate"].values * 1e3, "o-")
    axes[0].set_ylabel("slips per 1000 tau_c")
    axes[1].errorbar(x, sub["slip_size_mean"].values, yerr=sub["slip_size_std"].values,
                     fmt="o-", capsize=3)
    axes[1].set_ylabel("slip size (d)")
    if "stick_omega" in sub and "v_x" in sub["measure"].values:
        axes[2].plot(x, sub["stick_omega"].sel(measure="v_x").values, "o-")
    axes[2].axhline(_PAPER_OMEGA_VX, color="0.5", ls=":", label="paper")
    axes[2].set_ylabel("v_x stick omega (rad/output)")
    for ax in axes:
        ax.set_xlabel(_label(ds, xd))


def _maps(fig: Any, axes: Any, ds: xr.Dataset, sub: xr.Dataset, xd: str, yd: str) -> None:
    """A sweep of two keys (``sub`` ordered (y, x)): the three panels as maps."""
    nx, ny = sub.sizes[xd], sub.sizes[yd]
    regime = sub["regime"].values
    rate = sub["slip_rate"].values * 1e3
    nsl = sub["n_slips"].values
    size = sub["slip_size_mean"].values
    spread = sub["slip_size_std"].values
    has_vx = "stick_omega" in sub and "v_x" in sub["measure"].values
    omega = sub["stick_omega"].sel(measure="v_x").values if has_vx else np.full((ny, nx), np.nan)
    floor = (sub["stick_omega_at_floor"].sel(measure="v_x").values.astype(bool)
             if has_vx and "stick_omega_at_floor" in sub else np.zeros((ny, nx), bool))
    grid = (ds, sub, xd, yd, regime)
    _panel(fig, axes[0], grid, rate, "viridis", "slips per 1000 tau_c",
           [[f"{REGIMES[int(regime[j, i])].replace('_', '-')}\n{int(nsl[j, i])} slips"
             for i in range(nx)] for j in range(ny)])
    axes[0].set_title("(a) regime and slip rate")
    _panel(fig, axes[1], grid, size, "magma", "mean slip size (d)",
           [[("-" if not np.isfinite(size[j, i]) else
              f"{size[j, i]:.2g}" + (f" ± {spread[j, i]:.1g}" if np.isfinite(spread[j, i]) else ""))
             for i in range(nx)] for j in range(ny)])
    axes[1].set_title("(b) slip size: mean ± std")
    share = sub["stick_fraction"].values
    _panel(fig, axes[2], grid, share, "cividis", "share of the run in stick windows",
           [[f"{share[j, i]:.2f}\n" + ("ω -" if not np.isfinite(omega[j, i]) else
                                         "ω " + ("≤ " if floor[j, i] else "") + f"{omega[j, i]:.3f}")
             for i in range(nx)] for j in range(ny)])
    axes[2].set_title(f"(c) stick share; v_x stick ω (rad/output; paper {_PAPER_OMEGA_VX})",
                      fontsize=10)


def _panel(fig: Any, ax: Any, grid: tuple, values: np.ndarray, cmap: str, label: str,
           texts: list[list[str]]) -> None:
    """One map: ``values`` coloured, ``texts`` in the cells, the regime marked (a cross:
    no slip; hatching: sliding)."""
    import matplotlib.pyplot as plt
    from matplotlib.colors import Normalize

    ds, sub, xd, yd, regime = grid
    ny, nx = values.shape
    finite = values[np.isfinite(values)]
    norm = Normalize(*(finite.min(), finite.max()) if finite.size else (0, 1))
    im = ax.imshow(np.ma.masked_invalid(values), origin="lower", cmap=cmap, norm=norm,
                   aspect="auto")
    fig.colorbar(im, ax=ax, label=label, shrink=0.9)
    for j in range(ny):
        for i in range(nx):
            ax.text(i, j, texts[j][i], ha="center", va="center", fontsize=8,
                    color="black", bbox=dict(boxstyle="round,pad=0.2", fc="white",
                                             ec="none", alpha=0.7))
            r = REGIMES[int(regime[j, i])]
            if r == "no_slip":
                ax.plot(i, j, "x", color="0.3", ms=28, mew=1.2, alpha=0.6)
            elif r == "sliding":
                ax.add_patch(plt.Rectangle((i - 0.5, j - 0.5), 1, 1, fill=False,
                                           hatch="//", ec="0.3", lw=0))
    ax.set_xticks(range(nx), _ticks(sub[xd].values))
    ax.set_yticks(range(ny), _ticks(sub[yd].values))
    ax.set_xlabel(_label(ds, xd))
    ax.set_ylabel(_label(ds, yd))
