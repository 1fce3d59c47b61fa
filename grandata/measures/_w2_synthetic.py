"""Synthetic force networks and their PD0 diagrams, for W2 tests and benchmarks.

Until real DEM frames exist, the W2 solver is tested and benchmarked on force
networks that look like those of a sheared 2D disk packing: points of a
jittered triangular lattice in an ``L x L`` box, Delaunay edges pruned to
about 1.76 contacts per disk (4,400 contacts for 2,500 disks), exponential
normal forces of mean 1.  Consecutive frames apply a small multiplicative
noise to the forces and break / make a few contacts, as a stick-regime step
does.  The PD0 here is an independent plain-Python union-find (elder rule),
not the one of :mod:`grandata.measures`, and the tests cross-check it
against gudhi.

This module is private: it only feeds ``tests/measures/test_w2_exact.py``
and ``benchmarks/bench_wasserstein.py``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "ForceNetwork",
    "synthetic_network",
    "perturb_network",
    "pd0_superlevel",
    "diagram_sequence",
]


@dataclass(frozen=True)
class ForceNetwork:
    """A weighted contact graph of one frame.

    Attributes
    ----------
    n_nodes : int
        Number of particles (vertices).
    i, j : numpy.ndarray
        int64 endpoints of the contacts, ``i < j``.
    w : numpy.ndarray
        float64 contact forces (edge weights), > 0.
    pool_i, pool_j : numpy.ndarray
        All geometric neighbour pairs (Delaunay edges), from which broken
        contacts are re-made.
    """

    n_nodes: int
    i: NDArray[np.int64]
    j: NDArray[np.int64]
    w: NDArray[np.float64]
    pool_i: NDArray[np.int64]
    pool_j: NDArray[np.int64]


def synthetic_network(
    n_side: int = 50,
    contacts_per_disk: float = 1.76,
    mean_force: float = 1.0,
    rng: np.random.Generator | int | None = None,
) -> ForceNetwork:
    """Random force network resembling a 2D disk packing.

    Parameters
    ----------
    n_side : int, default 50
        The packing has ``n_side**2`` disks in an ``n_side x n_side`` box
        (unit spacing, jittered triangular lattice).
    contacts_per_disk : float, default 1.76
        Contacts divided by disks (``E / N``; 4,400 / 2,500 for the paper's
        scale).  Delaunay edges are pruned at random, longer ones first.
    mean_force : float, default 1.0
        Mean of the exponential force distribution.
    rng : numpy.random.Generator or int or None
        Random generator or seed.

    Returns
    -------
    ForceNetwork
    """
    from scipy.spatial import Delaunay

    rng = np.random.default_rng(rng)  # duplicates: kept: numpydoc "rng" / Returns blocks alike
    gx, gy = np.meshgrid(np.arange(n_side, dtype=float), np.arange(n_side, dtype=float))
    gx = gx + 0.5 * (np.arange(n_side)[:, None] % 2)
    pts = np.column_stack([gx.ravel(), gy.ravel() * np.sqrt(3) / 2])
    pts += rng.normal(scale=0.18, size=pts.shape)
    tri = Delaunay(pts)
    s = tri.simplices
    e = np.concatenate([s[:, [0, 1]], s[:, [1, 2]], s[:, [0, 2]]])
    e.sort(axis=1)
    e = np.unique(e, axis=0)
    length = np.linalg.norm(pts[e[:, 0]] - pts[e[:, 1]], axis=1)
    # keep short edges preferentially: rank by length times a random factor
    score = length * rng.uniform(0.7, 1.3, size=len(e))
    n_keep = min(len(e), int(round(contacts_per_disk * len(pts))))
    keep = np.sort(np.argsort(score)[:n_keep])
    w = rng.exponential(mean_force, size=n_keep)
    return ForceNetwork(
        n_nodes=len(pts),
        i=e[keep, 0].astype(np.int64),
        j=e[keep, 1].astype(np.int64),
        w=w,
        pool_i=e[:, 0].astype(np.int64),
        pool_j=e[:, 1].astype(np.int64),
    )


def perturb_network(
    net: ForceNetwork,
    noise: float = 0.02,
    n_break: int = 3,
    n_make: int = 3,
    rng: np.random.Generator | int | None = None,
) -> ForceNetwork:
    """Next frame: multiplicative force noise and a few broken / new contacts.

    Parameters
    ----------
    net : ForceNetwork
        Current frame.
    noise : float, default 0.02
        Standard deviation of the log-normal multiplicative noise on forces.
    n_break, n_make : int, default 3
        Number of contacts removed and of new contacts (from the Delaunay
        pool, exponential force) added.
    rng : numpy.random.Generator or int or None
        Random generator or seed.

    Returns
    -------
    ForceNetwork
    """
    rng = np.random.default_rng(rng)
    w = net.w * np.exp(rng.normal(scale=noise, size=len(net.w)))
    keep = np.ones(len(w), dtype=bool)
    if n_break > 0 and len(w) > 0:
        keep[rng.choice(len(w), size=min(n_break, len(w)), replace=False)] = False
    i, j, w = net.i[keep], net.j[keep], w[keep]
    if n_make > 0:
        present = set(zip(net.i.tolist(), net.j.tolist()))
        free = [k for k, ij in enumerate(zip(net.pool_i.tolist(), net.pool_j.tolist()))
                if ij not in present]
        if free:
            add = rng.choice(free, size=min(n_make, len(free)), replace=False)
            i = np.concatenate([i, net.pool_i[add]])
            j = np.concatenate([j, net.pool_j[add]])
            w = np.concatenate([w, rng.exponential(float(np.mean(net.w)), size=len(add))])
    return ForceNetwork(net.n_nodes, i, j, w, net.pool_i, net.pool_j)


def pd0_superlevel(
    i: NDArray[np.integer], j: NDArray[np.integer], w: NDArray[np.floating], n_nodes: int
) -> NDArray[np.float64]:
    """PD0 of the superlevel filtration of a weighted graph (reference union-find).

    A vertex enters with its largest incident edge; edges enter by
    decreasing weight; when two components merge, the younger one (smaller
    birth) dies at the edge weight (elder rule).  Points with
    ``birth == death`` are dropped; essential classes die at 0; vertices
    without edges are not part of the filtration.

    Parameters
    ----------
    i, j : numpy.ndarray
        Edge endpoints.
    w : numpy.ndarray
        Edge weights.
    n_nodes : int
        Number of vertices.

    Returns
    -------
    numpy.ndarray
        ``(k, 2)`` float64 array of ``(birth, death)``, ``birth > death``.
    """
    parent = list(range(n_nodes))
    birth = [-np.inf] * n_nodes
    for a, b, x in zip(i.tolist(), j.tolist(), w.tolist()):
        if x > birth[a]:
            birth[a] = x
        if x > birth[b]:
            birth[b] = x

    def find(x: int) -> int:
        while parent[x] != x:
            parent[x] = parent[parent[x]]
            x = parent[x]
        return x

    out: list[tuple[float, float]] = []
    order = np.argsort(-np.asarray(w, dtype=float), kind="stable")
    ii, jj, ww = i[order].tolist(), j[order].tolist(), np.asarray(w, float)[order].tolist()
    for a, b, x in zip(ii, jj, ww):
        ra, rb = find(a), find(b)
        if ra == rb:
            continue
        if birth[ra] < birth[rb]:
            ra, rb = rb, ra
        # rb is the younger component
        if birth[rb] > x:
            out.append((birth[rb], x))
        parent[rb] = ra
    for v in range(n_nodes):
        if parent[v] == v and birth[v] > -np.inf and birth[v] > 0.0:
            out.append((birth[v], 0.0))
    return np.array(out, dtype=np.float64).reshape(-1, 2)


def diagram_sequence(
    n_frames: int,
    n_side: int = 50,
    contacts_per_disk: float = 1.76,
    noise: float = 0.02,
    n_break: int = 3,
    n_make: int = 3,
    rng: np.random.Generator | int | None = None,
) -> list[NDArray[np.float64]]:
    """PD0 diagrams of a sequence of slowly evolving synthetic force networks.

    Parameters
    ----------
    n_frames : int
        Number of frames.
    n_side : int, default 50
        ``n_side**2`` disks (2,500 gives ~700 finite points per diagram).
    contacts_per_disk : float, default 1.76
        See :func:`synthetic_network`; lower values fragment the network
        (more essential classes, which then vary from frame to frame).
    noise, n_break, n_make
        Per-step perturbation, see :func:`perturb_network`.
    rng : numpy.random.Generator or int or None
        Random generator or seed.

    Returns
    -------
    list of numpy.ndarray
        One ``(k, 2)`` diagram per frame.
    """
    rng = np.random.default_rng(rng)
    net = synthetic_network(n_side=n_side, contacts_per_disk=contacts_per_disk, rng=rng)
    out = []
    for t in range(n_frames):
        if t:
            net = perturb_network(net, noise=noise, n_break=n_break, n_make=n_make, rng=rng)
        out.append(pd0_superlevel(net.i, net.j, net.w, net.n_nodes))
    return out
