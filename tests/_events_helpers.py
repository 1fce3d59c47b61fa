"""Helpers for the events tests: independent reference rules and a small synthetic dataset.

The reference implementations here are written straight from the paper's text, with
plain Python loops and slices, and share no code with :mod:`grandata.events`.
"""
from __future__ import annotations

import math

import numpy as np
import xarray as xr


def ref_offline(v, v_l=2e-3, v_s=2.5e-4, window=50):
    """Offline rule (paper sec. II.C.1) as plain Python: list of (start, end, complete)."""
    a = [abs(float(x)) for x in v]
    n = len(a)
    out = []
    prev_end = -1
    t = 0
    while t < n:
        if not a[t] > v_l:
            t += 1
            continue
        # step back to the last sample below v_s, not into the previous slip
        start = None
        for s in range(t - 1, prev_end, -1):
            if a[s] < v_s:
                start = s
                break
        if start is None:
            start = prev_end + 1
        end = None
        for u in range(t + 1, n):
            future = a[u + 1 : u + 1 + window]
            if len(future) < window:
                break
            if a[u] < v_l and (window == 0 or sum(future) / window < v_l):
                end = u
                break
        if end is None:
            out.append((start, n - 1, False))
            break
        out.append((start, end, True))
        prev_end = end
        t = end + 1
    return out


def ref_online(e, T, m=25, burn_in=0):
    """Online rule (paper sec. III.A) by its definition, checking each condition on slices.

    A sample is "known below" when it is finite, after the burn-in and < T; "known above"
    when finite, after the burn-in and >= T. Start at t0: e[t0-1] known below and e[t0]
    known above, outside an event. End: first t1 > t0 with e[t1-m..t1] all known below.
    """
    n = len(e)

    def known(t):
        return t >= burn_in and not math.isnan(e[t])

    def below(t):
        return known(t) and abs(e[t]) < T

    def above(t):
        return known(t) and abs(e[t]) >= T

    out = []
    t = 1
    while t < n:
        if above(t) and below(t - 1):
            t0 = t
            t1 = None
            for u in range(t0 + m + 1, n):
                if all(below(j) for j in range(u - m, u + 1)):
                    t1 = u
                    break
            if t1 is None:
                out.append((t0, n - 1, False))
                break
            out.append((t0, t1, True))
            t = t1 + 1
        else:
            t += 1
    return out


def synthetic_dataset(n: int = 6000, seed: int = 0, n_slips: int = 6) -> xr.Dataset:
    """A small NME dataset with the contracts' variables, built without the models stage.

    Stick regime: v_x oscillates around 5e-5 with amplitude < v_s; each slip is a bump of
    |v_x| up to ~1e-2 lasting ~100 samples, some followed by an aftershock. Between slips,
    a few micro-slips (bumps to ~1e-3, below v_l) and local changes (spikes in w2b0 only).
    The NME series are small noise (std 0.02 on the discount path, 1 on the statsmodels
    path) with excursions during the bumps: w2b0 leads, then f_plr, then v_x.
    """
    rng = np.random.default_rng(seed)
    t = np.arange(n)
    vx = 5e-5 + 3e-5 * np.sin(0.2476 * t) + 1e-5 * rng.standard_normal(n)
    nme = {k: 0.02 * rng.standard_normal(n) for k in ("v_x", "f_plr", "w2b0")}
    w2b0 = 0.05 * np.exp(-((t % 1000) / 800.0)) * (1 + 0.1 * np.sin(0.5387 * t)) + 1e-3
    f_plr = 0.2 + 0.05 * np.sin(0.5401 * t) - 1e-5 * (t % 1000)
    f_bc = np.abs(0.01 * rng.standard_normal(n))
    centres = np.linspace(0.12 * n, 0.92 * n, n_slips).astype(int)

    def bump(c, width, height, arr, lead=0):
        # Gaussian bump centred at c - lead, evaluated over +-8 widths only
        mu = c - lead
        lo, hi = max(0, int(mu - 8 * width)), min(n, int(mu + 8 * width) + 1)
        k = np.arange(lo, hi)
        arr[lo:hi] += height * np.exp(-0.5 * ((k - mu) / width) ** 2)

    for i, c in enumerate(centres):
        bump(c, 25, 1e-2, vx)
        bump(c, 8, 2.0, nme["v_x"], lead=55)
        bump(c, 8, 1.5, nme["f_plr"], lead=62)
        bump(c, 8, 3.0, nme["w2b0"], lead=75)
        if i % 2 == 0:  # aftershock after the slip's end, detected separately at high T
            bump(c + 200, 6, 1.5e-3, vx)
            bump(c + 200, 4, 0.8, nme["v_x"])
            bump(c + 200, 4, 0.6, nme["f_plr"])
            bump(c + 200, 4, 0.9, nme["w2b0"])
        # micro-slip half-way to the next slip
        cm = c + int(0.45 * n / n_slips)
        if cm < n - 100:
            bump(cm, 10, 1.2e-3, vx)
            bump(cm, 5, 0.3, nme["v_x"])
            bump(cm, 5, 0.3, nme["f_plr"], lead=2)
            bump(cm, 5, 0.6, nme["w2b0"], lead=5)
        # local change: w2b0 only, with a spike of broken force
        cl = c + int(0.25 * n / n_slips)
        if cl < n - 100:
            bump(cl, 4, 1.0, nme["w2b0"])
            bump(cl, 3, 0.2, f_bc)
            bump(cl, 3, 0.02, w2b0)
    nme_uc = {k: v / 0.02 for k, v in nme.items()}
    dt_out = 0.2
    time = t * dt_out
    wall_x = np.cumsum(vx) * dt_out
    ds = xr.Dataset(coords={"time": ("time", time, {"units": "tau_c", "long_name": "time"})})
    ds["v_x"] = ("time", vx, {"units": "d/tau_c", "long_name": "top-wall x velocity"})
    ds["wall_x"] = ("time", wall_x, {"units": "d", "long_name": "top-wall x position"})
    f_plr[-1] = np.nan
    w2b0[-1] = np.nan
    f_bc[-1] = np.nan
    ds["f_plr"] = ("time", f_plr, {"units": "m d/tau_c^2", "long_name": "left-right percolation force"})
    ds["w2b0"] = ("time", w2b0, {"units": "m d/tau_c^2", "long_name": "W2 distance of PD0"})
    ds["f_bc"] = ("time", f_bc, {"units": "m d/tau_c^2", "long_name": "broken-contact force"})
    for k, v in nme.items():
        v = v.copy()
        if k != "v_x":
            v[-1] = np.nan
        ds[f"nme_{k}"] = ("time", v, {"units": "1", "long_name": f"NME of {k}", "path": "dlm"})
        vu = nme_uc[k].copy()
        if k != "v_x":
            vu[-1] = np.nan
        ds[f"nme_uc_{k}"] = ("time", vu, {"units": "1", "long_name": f"NME of {k} (UC)", "path": "uc"})
    ds.attrs.update({"Conventions": "CF-1.11", "grandata_schema": "grandata-measures 1.0", "dt": 0.02, "output_every": 10,
                     "history": "tests/_events_helpers.py: synthetic_dataset"})
    return ds

#: thresholds above the synthetic noise (std 0.02 on the discount path, 1 on the statsmodels
#: path), so that the classes of sec. III.A (micro-slips, local changes) all occur
TE_C = {"v_x": 0.1, "f_plr": 0.1, "w2b0": 0.4, "uc_v_x": 5.0, "uc_f_plr": 5.0, "uc_w2b0": 20.0}


def tiny_run():
    """A raw-run frame by hand: 4 system disks in a square, 2 wall disks, 5 contacts."""
    x = np.array([[1.0, 2.0, 1.0, 2.0, 1.0, 2.0]])
    y = np.array([[1.0, 1.0, 2.0, 2.0, 0.0, 0.0]])
    ci = np.array([[0, 0, 1, 2, 0, 1, -1]], np.int32)
    cj = np.array([[1, 2, 3, 3, 4, 5, -1]], np.int32)
    fn = np.array([[1.0, 2.0, 0.5, 1.5, 3.0, 3.0, np.nan]])
    return xr.Dataset(
        {
            "x": (("time", "particle"), x), "y": (("time", "particle"), y),
            "radius": ("particle", np.full(6, 0.5)), "role": ("particle", np.array([0, 0, 0, 0, 1, 1], np.int8)),
            "contact_i": (("time", "contact"), ci), "contact_j": (("time", "contact"), cj),
            "fn": (("time", "contact"), fn), "n_contacts": ("time", np.array([6], np.int32)),
        },
        coords={"time": [0.0], "particle": np.arange(6, dtype=np.int32)},
        attrs={"box_width": 3.0},
    )
