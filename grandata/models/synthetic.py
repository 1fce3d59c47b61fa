"""Synthetic stick-slip series shaped like the paper's measures (for tests, demos, benchmarks).

These are *inputs*, not references: no test compares a model output with them. Each
series alternates stick windows (oscillations at the paper's dominant frequency around a
level that is constant for ``v_x``, decreasing linearly for ``f_plr`` and decaying
exponentially for ``w2b0``) with slip windows where the signal leaves that regime.
Time is in samples.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    import xarray as xr

__all__ = ["SyntheticSeries", "stick_slip_series", "synthetic_measures"]

#: dominant frequencies reported by the paper (rad/sample)
PAPER_OMEGA = {"v_x": 0.2476, "f_plr": 0.5401, "w2b0": 0.5387}


@dataclass(frozen=True)
class SyntheticSeries:
    """A synthetic measure with its ground-truth regimes.

    Attributes
    ----------
    y : ndarray (n,)
    stick : ndarray of bool (n,)
        True in stick windows.
    slips : ndarray (k, 2) of int
        Inclusive ``(start, end)`` sample indices of the slips.
    omega : float
        Fundamental frequency used (rad/sample).
    kind : str
    """

    y: np.ndarray
    stick: np.ndarray
    slips: np.ndarray
    omega: float
    kind: str


def stick_slip_series(n: int, kind: str = "v_x", *, seed: int = 0, stick_length: tuple[int, int] = (2000, 6000),
                      slip_length: tuple[int, int] = (150, 400), noise: float | None = None) -> SyntheticSeries:
    """A stick-slip series of ``n`` samples shaped like measure ``kind``.

    Parameters
    ----------
    n : int
        Number of samples.
    kind : {"v_x", "f_plr", "w2b0"}
        Which measure to imitate (units as in the paper's figures: v_x ~ 1e-4 d/tau_c in
        stick, f_plr ~ 0.5 and W2B0 ~ 0.05 in force units).
    seed : int
        Random seed.
    stick_length, slip_length : (int, int)
        Ranges of the window lengths (uniform).
    noise : float, optional
        Observation-noise standard deviation (relative to the level for w2b0); default
        per kind.
    """
    if kind not in PAPER_OMEGA:
        raise ValueError(f"kind must be one of {sorted(PAPER_OMEGA)}, got {kind!r}")
    if n < 1:
        raise ValueError(f"n must be >= 1, got {n}")
    # the schedule of windows depends on the seed only, so the three kinds share their slips
    sched = np.random.default_rng(seed)
    rng = np.random.default_rng([seed, 1 + sorted(PAPER_OMEGA).index(kind)])
    w = PAPER_OMEGA[kind]
    y = np.empty(n)
    stick = np.zeros(n, dtype=bool)
    slips: list[tuple[int, int]] = []
    t = 0
    level = {"v_x": 1e-4, "f_plr": 0.5, "w2b0": 0.05}[kind]
    while t < n:
        Ls = int(sched.integers(*stick_length))
        Lp = int(sched.integers(*slip_length))
        s = np.arange(min(Ls, n - t), dtype=float)
        phase1, phase2 = rng.uniform(0, 2 * np.pi, 2)
        if kind == "v_x":
            amp = 4e-4 * np.exp(-s / 800.0) + 6e-5
            sd = 3e-5 if noise is None else noise
            x = (level + amp * np.sin(w * s + phase1) + 0.35 * amp * np.sin(2 * w * s + phase2)
                 + sd * rng.standard_normal(s.size))
        elif kind == "f_plr":
            slope = -rng.uniform(2e-5, 6e-5)
            base = level * rng.uniform(0.9, 1.1)
            amp = 0.01 * (1 + np.exp(-s / 500.0))
            sd = 3e-3 if noise is None else noise
            x = (base + slope * s + amp * np.sin(w * s + phase1) + 0.4 * amp * np.sin(2 * w * s + phase2)
                 + sd * rng.standard_normal(s.size))
        else:
            mu = -rng.uniform(2e-4, 6e-4)
            base = level * rng.uniform(0.8, 1.25) * np.exp(mu * s)
            sd = 0.03 if noise is None else noise
            x = base * (1 + 0.15 * np.sin(w * s + phase1) + 0.05 * np.sin(2 * w * s + phase2)
                        + sd * rng.standard_normal(s.size))
        y[t : t + s.size] = x
        stick[t : t + s.size] = True
        t += s.size
        if t >= n:
            break
        Lp = min(Lp, n - t)
        p = np.arange(Lp, dtype=float)
        bump = np.sin(np.pi * (p + 1) / (Lp + 1)) ** 2
        if kind == "v_x":
            x = rng.uniform(3e-3, 2e-2) * bump + 2e-4 * rng.standard_normal(Lp)
        elif kind == "f_plr":
            x = level * (0.6 + 0.4 * rng.random(Lp)) + 0.05 * rng.standard_normal(Lp) * bump
        else:
            x = level * (1 + rng.uniform(3, 15) * bump) * np.exp(0.3 * rng.standard_normal(Lp))
        y[t : t + Lp] = x
        slips.append((t, t + Lp - 1))
        t += Lp
    return SyntheticSeries(y=y, stick=stick, slips=np.asarray(slips, dtype=np.int64).reshape(-1, 2), omega=w,
                           kind=kind)


def synthetic_measures(n: int, *, seed: int = 0, dt: float = 0.2, **kwargs) -> xr.Dataset:
    """A measures-like Dataset (``v_x``, ``f_plr``, ``w2b0`` sharing their slips) of n samples.

    ``time`` is in tau_c with ``dt`` between samples (the paper's delta t = 10 * 0.02).
    The boolean ``stick`` variable holds the ground-truth regimes. ``kwargs`` go to
    :func:`stick_slip_series`.
    """
    import xarray as xr

    from grandata import units as _units

    out = {}
    truth = None
    for kind, units, long in (("v_x", "d/tau_c", "top-wall x velocity"),
                              ("f_plr", "m d/tau_c^2", "left-right percolation force of the DFN"),
                              ("w2b0", "m d/tau_c^2", "W2 distance between consecutive PD0 diagrams")):
        s = stick_slip_series(n, kind, seed=seed, **kwargs)
        truth = s.stick
        out[kind] = (("time",), s.y, {**_units.var_attrs(units), "long_name": long,
                                      "method": f"synthetic ({__name__}.stick_slip_series, seed {seed})"})
    out["stick"] = (("time",), truth, {"long_name": "ground-truth stick regime", "units": "1"})
    ds = xr.Dataset(out, coords={"time": ("time", np.arange(n) * dt,
                                          {**_units.time_attrs(), "long_name": "time"})})
    ds.attrs = {"Conventions": "CF-1.11", "grandata_schema": "grandata-measures 1.2",
                "title": "grandata synthetic stick-slip measures",
                "source": "grandata.models.synthetic", "history": "synthetic stick-slip measures"}
    return ds
