"""Size and place of a change of the force network (issue 24, the paper's open question).

A local change (a W2B0 event without an f_plr event, :mod:`grandata.predict.openq`) is
detected at an output t0. What changed in the network between the outputs t0 - 1 and t0,
how much, how spread out and how near a wall, is read here from those two raw frames only,
so the same numbers can be computed live (no later frame is read).

Definitions (FN(t): the force network of :mod:`grandata.measures.network`, edges between
*system* particles weighted by the normal force ``fn``; DFN: the differential force network
of the two frames, the union of the edges of FN(t0 - 1) and FN(t0) weighted by
:math:`|fn_{t_0}(e) - fn_{t_0-1}(e)|`, a missing edge counting as 0):

``c_p`` (per system particle p)
    the change of p's contacts: the sum of the DFN weights of the edges incident to p
    (m d/tau_c^2). A contact made or broken counts with its whole force.
``S`` (the particles that changed most)
    the system particles with :math:`c_p \\ge \\phi \\max_q c_q`, ``phi`` =
    ``fraction`` (default :data:`FRACTION` = 0.5). Empty when nothing changed
    (:math:`\\max c = 0`).
``geo_size``
    :math:`|S|`, the number of those particles.
``geo_max_change``
    :math:`\\max_p c_p` (m d/tau_c^2).
``geo_total_change``
    the sum of the DFN weights, :math:`\\sum_e |\\Delta fn_e| = \\tfrac12 \\sum_p c_p`
    (m d/tau_c^2).
``geo_made``, ``geo_broken``
    the number of FN edges in FN(t0) and not in FN(t0 - 1) (made), and the reverse (broken).
``geo_rg``
    the radius of gyration of S (d), weights :math:`c_p`, positions at t0:
    :math:`\\sqrt{\\sum_{p\\in S} c_p |r_p - r_c|^2 / \\sum_{p\\in S} c_p}`, x periodic with
    the box width ``box_width`` when the file's ``periodic_x`` is 1 (differences taken as
    the nearest image, in :math:`[-L/2, L/2)`). The centroid :math:`r_c` is the weighted mean
    of the positions unwrapped around the weighted circular mean of x (Bai & Breen 2008),
    so it is the ordinary weighted mean of S as one piece for a set narrower than L/2,
    wherever it sits across the periodic boundary.
``geo_wall_dist``
    the distance (d) of :math:`r_c` (its y) to the nearer wall line, each wall's line being
    the mean y of its particles at t0 (``role`` 1: bottom, 2: top):
    :math:`\\min(y_c - y_b, y_t - y_c)`.
``geo_wall_frac``
    ``geo_wall_dist`` / :math:`(y_t - y_b)`, the layer height: 0 at a wall, 0.5 midway.

When nothing changed (``S`` empty) ``geo_size``, ``geo_max_change``, ``geo_total_change``
are 0 and ``geo_rg``, ``geo_wall_dist``, ``geo_wall_frac`` are NaN (there is no place); that
is the only NaN these features take.

Frames are found in the raw file by their time value (within half an output interval), so
a run that keeps only some frames (``[store] frames = "every"`` or ``"events"``) works
where it kept both t0 - 1 and t0. Where it did not, :func:`change_geometry` raises
:class:`MissingFrameError` naming the output and its time (``missing="raise"``, the
default), or leaves that detection time out (``missing="drop"``): the rows left out are
listed in ``attrs["dropped"]`` of the returned table, never filled with NaN.
"""
from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
import pandas as pd
import xarray as xr
from numpy.typing import ArrayLike, NDArray

from grandata.measures.network import differential_force_network, force_network

__all__ = ["FRACTION", "GEOMETRY_FEATURES", "MissingFrameError", "FramePair", "frame_change",
           "change_geometry", "read_frame_pair"]

#: the default fraction phi of the largest change that puts a particle in S
FRACTION = 0.5
#: the columns of :func:`frame_change` / :func:`change_geometry`, in order
GEOMETRY_FEATURES = ("geo_size", "geo_max_change", "geo_total_change", "geo_made",
                     "geo_broken", "geo_rg", "geo_wall_dist", "geo_wall_frac")
_FRAME_VARS = ("x", "y", "contact_i", "contact_j", "fn", "n_contacts")


class MissingFrameError(KeyError):
    """The raw file does not hold a frame the geometry of a change needs."""

    def __init__(self, path: str, output: int, time: float | None, t0: int) -> None:
        self.path, self.output, self.time, self.t0 = path, output, time, t0
        at = "before the series start" if time is None else f"time {time:g} tau_c"
        super().__init__(f"{path}: no frame for output {output} ({at}); the change at t0 = "
                         f"{t0} needs the frames of outputs t0 - 1 and t0 (a run that keeps "
                         f"only some frames, [store] frames != \"all\"?)")

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0])


@dataclass(frozen=True)
class FramePair:
    """Two consecutive raw frames (t0 - 1, t0) and what the features read of the run.

    ``prev`` and ``cur`` map ``x``, ``y`` (shape (N,)), ``contact_i``, ``contact_j``,
    ``fn`` (padded, shape (n_slots,)) and ``n_contacts`` (int) of each frame.
    """

    prev: Mapping[str, Any]
    cur: Mapping[str, Any]
    role: NDArray[np.int64]
    box_width: float
    periodic: bool


def _fn(frame: Mapping[str, Any], role: NDArray[np.int64]):
    return force_network(frame["contact_i"], frame["contact_j"], frame["fn"], role,
                         int(frame["n_contacts"]))


def _made_broken(e0, e1, n: int) -> tuple[int, int]:
    k0 = e0[0] * n + e0[1]
    k1 = e1[0] * n + e1[1]
    return int(np.setdiff1d(k1, k0).size), int(np.setdiff1d(k0, k1).size)


def _periodic_centroid(x: NDArray[np.float64], w: NDArray[np.float64], L: float | None
                       ) -> tuple[float, NDArray[np.float64]]:
    """Weighted centroid of x and the offsets from it (nearest image when ``L``)."""
    if L is None:
        xc = float(np.sum(w * x) / np.sum(w))
        return xc, x - xc
    th = 2 * np.pi * x / L
    ref = L * np.arctan2(np.sum(w * np.sin(th)), np.sum(w * np.cos(th))) / (2 * np.pi)
    d = (x - ref + L / 2) % L - L / 2
    xc = (ref + float(np.sum(w * d) / np.sum(w))) % L
    return float(xc), (x - xc + L / 2) % L - L / 2


def _walls(y: NDArray[np.float64], role: NDArray[np.int64]) -> tuple[float, float]:
    if not (np.any(role == 1) and np.any(role == 2)):
        raise ValueError("the geometry needs both walls: particles of role 1 (bottom) and "
                         "2 (top)")
    return float(np.mean(y[role == 1])), float(np.mean(y[role == 2]))


def frame_change(pair: FramePair, fraction: float = FRACTION) -> dict[str, float]:
    """The geometry features of the change between two consecutive frames.

    Parameters
    ----------
    pair
        The frames of outputs t0 - 1 and t0 (:class:`FramePair`).
    fraction
        ``phi`` in (0, 1]: a particle is in S when its change is at least ``phi`` times the
        largest one.

    Returns
    -------
    dict
        One value per name of :data:`GEOMETRY_FEATURES` (defined in the module docstring).

    Raises
    ------
    ValueError
        ``fraction`` outside (0, 1], a run without both walls.
    grandata.measures.network.ContactValidationError
        Contacts of either frame that break the raw schema.
    """
    if not 0 < fraction <= 1:
        raise ValueError(f"fraction: must be in (0, 1], got {fraction!r}")
    role = pair.role
    e0, e1 = _fn(pair.prev, role), _fn(pair.cur, role)
    i, j, w = differential_force_network(e0, e1)
    n = role.size
    c = np.bincount(i, w, minlength=n) + np.bincount(j, w, minlength=n)
    made, broken = _made_broken(e0, e1, n)
    out = {"geo_size": 0.0, "geo_max_change": float(c.max(initial=0.0)),
           "geo_total_change": float(w.sum()), "geo_made": float(made),
           "geo_broken": float(broken), "geo_rg": np.nan, "geo_wall_dist": np.nan,
           "geo_wall_frac": np.nan}
    yb, yt = _walls(np.asarray(pair.cur["y"], float), role)
    if out["geo_max_change"] <= 0:
        return out
    s = np.flatnonzero((role == 0) & (c >= fraction * out["geo_max_change"]))
    ws = c[s]
    x = np.asarray(pair.cur["x"], float)[s]
    y = np.asarray(pair.cur["y"], float)[s]
    _, dx = _periodic_centroid(x, ws, pair.box_width if pair.periodic else None)
    yc = float(np.sum(ws * y) / np.sum(ws))
    dist = min(yc - yb, yt - yc)
    out.update(geo_size=float(s.size),
               geo_rg=float(np.sqrt(np.sum(ws * (dx**2 + (y - yc) ** 2)) / np.sum(ws))),
               geo_wall_dist=float(dist), geo_wall_frac=float(dist / (yt - yb)))
    return out


def _frame_index(times: NDArray[np.float64], t: float, tol: float) -> int | None:
    k = int(np.searchsorted(times, t - tol))
    return k if k < times.size and abs(times[k] - t) <= tol else None


def _frames(ds: xr.Dataset, ks: list[int]) -> list[dict[str, Any]]:
    sub = ds[list(_FRAME_VARS)].isel(time=ks).load()
    out = []
    for n in range(len(ks)):
        f: dict[str, Any] = {v: np.asarray(sub[v].values[n]) for v in _FRAME_VARS}
        f["n_contacts"] = int(f["n_contacts"])
        out.append(f)
    return out


def _pair_indices(ds: xr.Dataset, t0: int, times: NDArray[np.float64]) -> tuple[int, int]:
    """Positions in the file of the frames of outputs t0 - 1 and t0."""
    if not 0 <= t0 < times.size:
        raise ValueError(f"t0 = {t0}: not an output of the series (0..{times.size - 1})")
    src = str(ds.encoding.get("source", "the run"))
    if t0 == 0:
        raise MissingFrameError(src, -1, None, t0)
    ft = ds.indexes["time"].to_numpy(float) if "time" in ds.indexes else ds["time"].values
    tol = 0.5 * float(ds.attrs["dt"]) * float(ds.attrs["output_every"])
    ks = []
    for out in (t0 - 1, t0):
        k = _frame_index(np.asarray(ft, float), float(times[out]), tol)
        if k is None:
            raise MissingFrameError(src, out, float(times[out]), t0)
        ks.append(k)
    return ks[0], ks[1]


def _pair(ds: xr.Dataset, prev: Mapping[str, Any], cur: Mapping[str, Any]) -> FramePair:
    return FramePair(prev, cur, np.asarray(ds["role"].values, np.int64),
                     float(ds.attrs["box_width"]), int(ds.attrs.get("periodic_x", 1)) == 1)


def read_frame_pair(ds: xr.Dataset, t0: int, times: ArrayLike) -> FramePair:
    """The raw frames of outputs t0 - 1 and t0 of an opened run.

    Parameters
    ----------
    ds
        A raw run as :func:`grandata.io.open_run` opens it.
    t0
        The output (index into ``times``).
    times
        The time value of every output of the series (the measures' / events' ``time``).

    Raises
    ------
    MissingFrameError
        Naming the output and its time when the file does not hold that frame (or t0 = 0,
        whose previous output is before the series start).
    ValueError
        ``t0`` is not an output of ``times``.
    """
    k0, k1 = _pair_indices(ds, int(t0), np.asarray(times, float))
    prev, cur = _frames(ds, [k0, k1])
    return _pair(ds, prev, cur)


#: detection times whose frames are read from the file in one go
_BATCH = 128


def change_geometry(raw: str | os.PathLike | xr.Dataset, t0: ArrayLike, times: ArrayLike, *,
                    fraction: float = FRACTION,
                    missing: Literal["raise", "drop"] = "raise") -> pd.DataFrame:
    """The geometry features of the change at each detection time, from a raw run.

    Parameters
    ----------
    raw
        ``RUN.nc`` (opened with :func:`grandata.io.open_run`) or a run opened so.
    t0
        Detection times (outputs, indices into ``times``).
    times
        The time value of every output of the analysed series (``RunData.time``); the
        frames are looked up in the raw file by these values.
    fraction
        ``phi`` of the set S (see the module docstring).
    missing
        ``"raise"`` (default): a frame the file does not hold raises
        :class:`MissingFrameError`; ``"drop"``: that detection time is left out and listed
        in ``attrs["dropped"]`` of the result.

    Returns
    -------
    pandas.DataFrame
        One row per (kept) detection time, in the order given, index ``t0``, columns
        :data:`GEOMETRY_FEATURES`.
    """
    if missing not in ("raise", "drop"):
        raise ValueError(f"missing: must be 'raise' or 'drop', got {missing!r}")
    from grandata.io import open_run

    ds = raw if isinstance(raw, xr.Dataset) else open_run(raw, stage="raw")
    tv = np.asarray(times, float)
    kept, pairs, dropped = [], [], []
    for t in np.asarray(t0, np.int64).ravel():
        try:
            pairs.append(_pair_indices(ds, int(t), tv))
        except MissingFrameError:
            if missing == "raise":
                raise
            dropped.append(int(t))
            continue
        kept.append(int(t))
    rows = []
    for b in range(0, len(pairs), _BATCH):
        ks = sorted({k for p in pairs[b:b + _BATCH] for k in p})
        fr = dict(zip(ks, _frames(ds, ks)))
        rows += [frame_change(_pair(ds, fr[k0], fr[k1]), fraction) for k0, k1 in pairs[b:b + _BATCH]]
    df = pd.DataFrame(rows, columns=list(GEOMETRY_FEATURES),
                      index=pd.Index(kept, name="t0", dtype=np.int64))
    df.attrs["dropped"] = dropped
    return df
