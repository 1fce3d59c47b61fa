"""Helpers for the measures tests: hand-built raw runs and independent reference implementations.

Nothing here imports grandata.measures: the references (pure Python, networkx, gudhi)
are independent of the code under test.
"""
from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np
import xarray as xr

Edge = tuple[int, int]


# --------------------------------------------------------------------------- runs


def make_run(
    contacts: Sequence[Mapping[Edge, float]],
    *,
    role: Sequence[int],
    radius: Sequence[float] | None = None,
    x: np.ndarray | None = None,
    y: np.ndarray | None = None,
    wall_vx: Sequence[float] | None = None,
    wall_x: Sequence[float] | None = None,
    box_width: float = 10.0,
    periodic: bool = True,
    n_slots: int | None = None,
    dt: float = 0.02,
    output_every: int = 10,
) -> xr.Dataset:
    """A raw run (grandata-raw 1.0 contract) built from per-frame contact dicts.

    Parameters
    ----------
    contacts : sequence of mapping
        Per frame, ``{(i, j): fn}``; keys are sorted and written with ``i < j``.
    role : sequence of int
        Particle roles (0 system, 1 bottom wall, 2 top wall).
    radius : sequence of float, optional
        Radii (default 0.5).
    x, y : numpy.ndarray, shape (nt, N) or (N,), optional
        Positions (default: particles spread evenly in x, y = 1).
    wall_vx, wall_x : sequence of float, optional
        Top-wall series (default: 1e-3 * frame, cumulative).
    box_width : float
        ``L``.
    periodic : bool
        Global attribute ``periodic_x``.
    n_slots : int, optional
        Contact slots (default: the largest frame, at least 1).
    """
    nt = len(contacts)
    role_a = np.asarray(role, dtype=np.int8)
    n = role_a.shape[0]
    rad = np.full(n, 0.5) if radius is None else np.asarray(radius, dtype=float)
    if x is None:
        x = np.tile((np.arange(n) + 0.5) * box_width / n, (nt, 1))
    x = np.broadcast_to(np.asarray(x, dtype=float), (nt, n)).copy()
    y = np.ones((nt, n)) if y is None else np.broadcast_to(np.asarray(y, float), (nt, n)).copy()
    ns = max([len(c) for c in contacts] + [1]) if n_slots is None else n_slots
    ci = np.full((nt, ns), -1, np.int32)
    cj = np.full((nt, ns), -1, np.int32)
    fn = np.full((nt, ns), np.nan)
    nc = np.zeros(nt, np.int32)
    for t, frame in enumerate(contacts):
        items = sorted(((min(a, b), max(a, b)), w) for (a, b), w in frame.items())
        nc[t] = len(items)
        for s, ((a, b), w) in enumerate(items):
            ci[t, s], cj[t, s], fn[t, s] = a, b, w
    time = np.arange(nt) * dt * output_every
    vx = np.asarray(wall_vx if wall_vx is not None else 1e-3 * np.arange(nt), dtype=float)
    wx = np.asarray(wall_x if wall_x is not None else np.cumsum(vx), dtype=float)
    ds = xr.Dataset(
        {
            "radius": ("particle", rad, {"units": "d", "long_name": "particle radius"}),
            "mass": ("particle", np.ones(n), {"units": "m", "long_name": "particle mass"}),
            "role": ("particle", role_a, {"units": "1", "long_name": "particle role"}),
            "x": (("time", "particle"), x, {"units": "d", "long_name": "x"}),
            "y": (("time", "particle"), y, {"units": "d", "long_name": "y"}),
            "wall_x": ("time", wx, {"units": "d", "long_name": "top-wall x"}),
            "wall_y": ("time", np.full(nt, 5.0), {"units": "d", "long_name": "top-wall y"}),
            "wall_vx": ("time", vx, {"units": "d tau_c-1", "long_name": "top-wall vx"}),
            "wall_vy": ("time", np.zeros(nt), {"units": "d tau_c-1", "long_name": "top-wall vy"}),
            "spring_x": ("time", wx + 1.0, {"units": "d", "long_name": "anchor"}),
            "n_contacts": ("time", nc, {"units": "1", "long_name": "contacts"}),
            "contact_i": (("time", "contact"), ci, {"units": "1", "long_name": "i"}),
            "contact_j": (("time", "contact"), cj, {"units": "1", "long_name": "j"}),
            "fn": (("time", "contact"), fn, {"units": "m d tau_c-2", "long_name": "fn"}),
        },
        coords={
            "time": ("time", time, {"units": "tau_c", "long_name": "simulation time"}),
            "particle": ("particle", np.arange(n, dtype=np.int32),
                         {"units": "1", "long_name": "particle index"}),
        },
        attrs={
            "Conventions": "CF-1.11", "grandata_schema": "grandata-raw 1.0",
            "source": "tests/_measures_helpers.py", "history": "built by hand",
            "k_n": math.pi**2 / 2, "k_t": 6 / 7 * math.pi**2 / 2, "mu": 0.7, "mu_wall": 2.0,
            "e_n": 0.5, "dt": dt, "output_every": output_every, "pressure": 0.02,
            "v_spring": 1.5e-3, "k_spring": math.pi**2 / 800, "box_width": float(box_width),
            "periodic_x": int(periodic),
        },
    )
    return ds


def random_run(
    seed: int,
    n_frames: int = 12,
    n_system: int = 40,
    n_wall: int = 6,
    box_width: float = 8.0,
    height: float = 6.0,
    *,
    ties: bool = False,
    empty_frames: Sequence[int] = (),
    p_keep: float = 0.85,
    cutoff: float = 1.6,
) -> xr.Dataset:
    """A random geometric run: contacts between particles closer than ``cutoff``
    (periodic in x), a random subset per frame that drifts from frame to frame, forces
    exponential (or small integers if ``ties``), wall particles at the bottom and top.
    """
    rng = np.random.default_rng(seed)
    n = n_system + 2 * n_wall
    role = np.array([0] * n_system + [1] * n_wall + [2] * n_wall, np.int8)
    radius = np.where(rng.random(n) < 0.25, 0.625, 0.5)
    radius[n_system:] = 0.5
    x0 = rng.random(n) * box_width
    y0 = rng.random(n) * height
    y0[role == 1] = 0.0
    y0[role == 2] = height
    x0[role == 1] = (np.arange(n_wall) + 0.5) * box_width / n_wall
    x0[role == 2] = (np.arange(n_wall) + 0.5) * box_width / n_wall
    xs = np.empty((n_frames, n))
    frames: list[dict[Edge, float]] = []
    prev: dict[Edge, float] = {}
    for t in range(n_frames):
        x = (x0 + 0.05 * t * rng.standard_normal(n) * (role == 0)) % box_width
        xs[t] = x
        cand = []
        for a in range(n):
            for b in range(a + 1, n):
                if role[a] != 0 and role[b] != 0:
                    continue
                dx = abs(x[a] - x[b])
                dx = min(dx, box_width - dx)
                if math.hypot(dx, y0[a] - y0[b]) < cutoff:
                    cand.append((a, b))
        frame: dict[Edge, float] = {}
        if t not in empty_frames:
            for e in cand:
                if e in prev and rng.random() < p_keep:
                    w = prev[e] if rng.random() < 0.2 else _force(rng, ties)
                    frame[e] = w
                elif rng.random() < 0.5:
                    frame[e] = _force(rng, ties)
        frames.append(frame)
        prev = frame
    return make_run(frames, role=role, radius=radius, x=xs, y=y0, box_width=box_width,
                    wall_vx=rng.standard_normal(n_frames) * 1e-3)


def _force(rng: np.random.Generator, ties: bool) -> float:
    if ties:
        return float(rng.integers(0, 5))
    return float(rng.exponential(1.0))


def frame_contacts(ds: xr.Dataset, t: int, system_only: bool = True) -> dict[Edge, float]:
    """Contacts of frame ``t`` as ``{(i, j): fn}``, by plain Python loops."""
    role = ds["role"].values
    n = int(ds["n_contacts"].values[t])
    out = {}
    for s in range(n):
        a = int(ds["contact_i"].values[t, s])
        b = int(ds["contact_j"].values[t, s])
        if system_only and (role[a] != 0 or role[b] != 0):
            continue
        out[(a, b)] = float(ds["fn"].values[t, s])
    return out


# --------------------------------------------------------------------------- references


def ref_dfn(fn0: Mapping[Edge, float], fn1: Mapping[Edge, float]) -> dict[Edge, float]:
    """DFN by the paper's words: union of edges, |w1 - w0|, missing weight 0."""
    return {e: abs(fn1.get(e, 0.0) - fn0.get(e, 0.0)) for e in set(fn0) | set(fn1)}


def ref_percolation(
    edges: Mapping[Edge, float], nodes: Sequence[int], side_a: set[int], side_b: set[int],
) -> float:
    """Brute force: sweep thresholds downwards, networkx connectivity at each one.

    Returns the largest threshold ``f`` at which some connected component of the graph
    of edges with weight ``>= f`` holds a vertex of ``side_a`` and one of ``side_b``;
    NaN if none.
    """
    import networkx as nx

    for f in sorted(set(edges.values()), reverse=True):
        g = nx.Graph()
        g.add_nodes_from(nodes)
        g.add_edges_from(e for e, w in edges.items() if w >= f)
        for comp in nx.connected_components(g):
            if comp & side_a and comp & side_b:
                return f
    return math.nan


def ref_f_plr(ds: xr.Dataset, t: int) -> float:
    """f_plr(t) by brute force (threshold sweep + networkx), cut at x = 0."""
    role = ds["role"].values
    r = ds["radius"].values
    x = ds["x"].values[t]
    L = float(ds.attrs["box_width"])
    periodic = bool(ds.attrs["periodic_x"])
    dfn = ref_dfn(frame_contacts(ds, t), frame_contacts(ds, t + 1))
    if periodic:
        dfn = {(a, b): w for (a, b), w in dfn.items() if abs(x[a] - x[b]) <= L / 2}
    sys_ = [p for p in range(len(role)) if role[p] == 0]
    left = {p for p in sys_ if x[p] < r[p]}
    right = {p for p in sys_ if x[p] > L - r[p]}
    return ref_percolation(dfn, sys_, left, right)


def ref_f_ptb(ds: xr.Dataset, t: int) -> float:
    """f_ptb(t) by brute force: boundaries = system particles touching each wall at t."""
    role = ds["role"].values
    allc = frame_contacts(ds, t, system_only=False)
    bottom, top = set(), set()
    for a, b in allc:
        for p, q in ((a, b), (b, a)):
            if role[p] == 0 and role[q] == 1:
                bottom.add(p)
            if role[p] == 0 and role[q] == 2:
                top.add(p)
    if bottom & top:
        return math.inf
    dfn = ref_dfn(frame_contacts(ds, t), frame_contacts(ds, t + 1))
    sys_ = [p for p in range(len(role)) if role[p] == 0]
    return ref_percolation(dfn, sys_, bottom, top)


def ref_f_bc(ds: xr.Dataset, t: int) -> float:
    """f_bc(t): sum of fn(t) over FN(t) edges absent at t+1, by plain Python."""
    a = frame_contacts(ds, t)
    b = frame_contacts(ds, t + 1)
    return float(sum(w for e, w in a.items() if e not in b))


def gudhi_pd0(edges: Mapping[Edge, float]) -> np.ndarray:
    """PD0 of the superlevel filtration by gudhi's SimplexTree (filtration = -weight).

    Vertices are inserted at minus their largest incident weight, edges at minus their
    weight; intervals ``[-b, -d)`` map back to ``(b, d)``, essential ones die at 0;
    zero-length points dropped. Rows sorted lexicographically.
    """
    import gudhi

    st = gudhi.SimplexTree()
    birth: dict[int, float] = {}
    for (a, b), w in edges.items():
        birth[a] = max(birth.get(a, -math.inf), w)
        birth[b] = max(birth.get(b, -math.inf), w)
    for v, bv in birth.items():
        st.insert([v], filtration=-bv)
    for (a, b), w in edges.items():
        st.insert([a, b], filtration=-w)
    st.compute_persistence(min_persistence=-1.0)
    pts = []
    for lo, hi in st.persistence_intervals_in_dimension(0):
        b = -lo
        d = 0.0 if math.isinf(hi) else -hi
        if b != d:
            pts.append((b, d))
    return sort_dgm(np.array(pts, dtype=float).reshape(-1, 2))


def sort_dgm(d: np.ndarray) -> np.ndarray:
    """Diagram rows in lexicographic order (for exact comparison)."""
    d = np.asarray(d, dtype=float).reshape(-1, 2)
    return d[np.lexsort((d[:, 1], d[:, 0]))]


def gudhi_w2(a: np.ndarray, b: np.ndarray) -> float:
    """W2, L-inf ground metric, by gudhi/POT on (death, birth)-flipped diagrams."""
    from gudhi.wasserstein import wasserstein_distance

    a = np.asarray(a, dtype=float).reshape(-1, 2)[:, ::-1]
    b = np.asarray(b, dtype=float).reshape(-1, 2)[:, ::-1]
    return float(wasserstein_distance(a, b, order=2.0, internal_p=np.inf))

class CountingScheduler:
    """A dask scheduler that counts how often it is called (xarray's raise_if_dask_computes)."""

    def __init__(self, max_computes: int = 0) -> None:
        self.total = 0
        self.max_computes = max_computes

    def __call__(self, dsk, keys, **kwargs):
        self.total += 1
        if self.total > self.max_computes:
            raise RuntimeError(f"Too many computes: {self.total} > {self.max_computes}")
        import dask

        return dask.get(dsk, keys, **kwargs)
