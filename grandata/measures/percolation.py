"""Percolation forces of the differential force network: f_plr (and f_ptb), section II.B.

``f_plr(t)`` is "the maximal force for which DFN(t) percolates between the left and right
boundary of the domain". This module fixes what that means in a box periodic in x (docs/design.md, "Measures"):

* the domain is cut at ``x = 0``: an edge of DFN(t) whose minimal image crosses the cut
  (``|x_j - x_i| > L / 2`` for positions wrapped into ``[0, L)``) is dropped;
* the left boundary is the set of system particles with ``x < r`` (they touch the cut
  from the right), the right boundary those with ``x > L - r`` (``r`` = own radius);
* DFN(t) *percolates at force f* if the subgraph of the edges of weight ``>= f``
  contains a path from a left-boundary particle to a right-boundary particle, i.e. one
  connected component holds particles of both boundaries. The two sets are disjoint
  (a particle on both would need a diameter larger than ``L``; such a run raises
  ValueError), so the spanning edge set is never empty: it always runs around the box
  from one side of the cut to the other, and the edges across the cut, which would join
  the two boundaries directly, are exactly the ones dropped.

``f_plr(t)`` is the largest such ``f``: the bottleneck (maximin) weight of the best
left-to-right path. The kernel is a union-find over the kept edges sorted by decreasing
weight, tracking per component which boundaries it touches; the weight of the edge that
first joins both is ``f_plr``. O(E log E) per frame.

Defined values: if DFN(t) does not connect the boundaries even with all its edges (e.g.
a frame pair with no system-system contacts), no ``f >= 0`` works and ``f_plr(t)`` is NaN
("does not percolate"), never 0 (0 would claim percolation with all edges).

Positions: DFN(t) is laid out on the configuration at time t (``x(t)``), for edges of
FN(t) and of FN(t + 1) alike.

``f_ptb(t)`` (top-bottom, used by the paper's predecessor, Kramar et al. 2022) is the same
maximin force between the bottom boundary -- system particles in contact with a
bottom-wall particle (role 1) at time t -- and the top boundary (in contact with a
top-wall particle, role 2, at time t). No cut is made for it (periodic contacts are real
contacts). A system particle touching both walls at once joins the boundaries with no
edge at all: then ``f_ptb(t) = +inf``.
"""
from __future__ import annotations

import numba as nb
import numpy as np
from numpy.typing import ArrayLike, NDArray

from grandata.measures.network import (
    argsort_weights,
    as_edges,
    dfn_merge,
    fn_edges,
    uf_find,
)

__all__ = ["percolation_force", "f_plr", "f_plr_frames", "f_ptb_frames"]

_LEFT = 1
_RIGHT = 2


@nb.njit(cache=True, nogil=True)
def _percolation_force(ei, ej, ew, keep, side):  # pragma: no cover - numba
    """Largest f whose superlevel edge set joins a side-1 and a side-2 vertex (else NaN)."""
    n = side.shape[0]
    for v in range(n):
        if side[v] == 3:
            return np.inf
    parent = np.arange(n)
    size = np.ones(n, np.int64)
    flags = side.copy()
    order = argsort_weights(ew)
    for idx in range(ei.shape[0] - 1, -1, -1):
        e = order[idx]
        if not keep[e]:
            continue
        ra = uf_find(parent, ei[e])
        rb = uf_find(parent, ej[e])
        if ra == rb:
            continue
        if size[ra] < size[rb]:
            ra, rb = rb, ra
        parent[rb] = ra
        size[ra] += size[rb]
        flags[ra] |= flags[rb]
        if flags[ra] == 3:
            return ew[e]
    return np.nan


@nb.njit(cache=True, nogil=True)
def _lr_sides(x_row, radius, role, box_width):  # pragma: no cover - numba
    """Boundary flags: 1 left (x < r), 2 right (x > L - r), system particles only."""
    n = x_row.shape[0]
    side = np.zeros(n, np.uint8)
    for p in range(n):
        if role[p] != 0:
            continue
        if x_row[p] < radius[p]:
            side[p] |= 1
        if x_row[p] > box_width - radius[p]:
            side[p] |= 2
    return side


@nb.njit(cache=True, nogil=True)
def _cut_keep(ei, ej, x_row, box_width, periodic):  # pragma: no cover - numba
    """Edges kept by the cut at x = 0: minimal image does not cross (|dx| <= L/2)."""
    m = ei.shape[0]
    keep = np.ones(m, np.bool_)
    if periodic:
        half = 0.5 * box_width
        for e in range(m):
            if abs(x_row[ej[e]] - x_row[ei[e]]) > half:
                keep[e] = False
    return keep


# duplicates: kept: the loop over consecutive frames as in contacts._f_bc_block.
@nb.njit(cache=True, nogil=True)
def _f_plr_block(ci, cj, fn, nc, x, radius, role, box_width, periodic):  # pragma: no cover
    """f_plr for frames 0..nt-2 of a block (DFN of frames t, t+1; positions at t)."""
    nt = ci.shape[0]
    out = np.empty(max(nt - 1, 0), np.float64)
    if nt == 0:
        return out
    i0, j0, w0 = fn_edges(ci[0], cj[0], fn[0], nc[0], role)
    for t in range(nt - 1):
        i1, j1, w1 = fn_edges(ci[t + 1], cj[t + 1], fn[t + 1], nc[t + 1], role)
        ei, ej, ew = dfn_merge(i0, j0, w0, i1, j1, w1)
        keep = _cut_keep(ei, ej, x[t], box_width, periodic)
        side = _lr_sides(x[t], radius, role, box_width)
        out[t] = _percolation_force(ei, ej, ew, keep, side)
        i0, j0, w0 = i1, j1, w1
    return out


@nb.njit(cache=True, nogil=True)
def _tb_sides(ci_row, cj_row, n, role):  # pragma: no cover - numba
    """Boundary flags: 1 system particle touching the bottom wall, 2 the top wall."""
    side = np.zeros(role.shape[0], np.uint8)
    for s in range(n):
        a = ci_row[s]
        b = cj_row[s]
        ra = role[a]
        rb = role[b]
        if ra == 0 and rb != 0:
            side[a] |= 1 if rb == 1 else 2
        elif rb == 0 and ra != 0:
            side[b] |= 1 if ra == 1 else 2
    return side


@nb.njit(cache=True, nogil=True)
def _f_ptb_block(ci, cj, fn, nc, role):  # pragma: no cover - numba
    """f_ptb for frames 0..nt-2 of a block."""
    nt = ci.shape[0]
    out = np.empty(max(nt - 1, 0), np.float64)
    if nt == 0:
        return out
    i0, j0, w0 = fn_edges(ci[0], cj[0], fn[0], nc[0], role)
    for t in range(nt - 1):
        i1, j1, w1 = fn_edges(ci[t + 1], cj[t + 1], fn[t + 1], nc[t + 1], role)
        ei, ej, ew = dfn_merge(i0, j0, w0, i1, j1, w1)
        keep = np.ones(ei.shape[0], np.bool_)
        side = _tb_sides(ci[t], cj[t], nc[t], role)
        out[t] = _percolation_force(ei, ej, ew, keep, side)
        i0, j0, w0 = i1, j1, w1
    return out


def _check_box(radius: NDArray[np.float64], role: NDArray[np.int64], box_width: float) -> None:
    """Raise if the box is too narrow for the left and right boundaries to be disjoint."""
    if not (np.isfinite(box_width) and box_width > 0):
        raise ValueError(f"box_width must be finite and > 0, got {box_width}")
    sys_r = radius[role == 0]
    if sys_r.size and 2.0 * sys_r.max() >= box_width:
        raise ValueError(
            f"box_width = {box_width} is not larger than the largest system-particle "
            f"diameter {2.0 * sys_r.max()}: the left and right boundaries of f_plr overlap"
        )


def percolation_force(
    i: ArrayLike,
    j: ArrayLike,
    w: ArrayLike,
    side: ArrayLike,
    keep: ArrayLike | None = None,
) -> float:
    """Largest force at which a weighted graph percolates between two vertex sets.

    The graph percolates at ``f`` if the edges with weight ``>= f`` (and ``keep``) hold a
    path from a vertex with ``side & 1`` to a vertex with ``side & 2``. This is the core
    of ``f_plr`` and ``f_ptb`` (paper, section II.B).

    Parameters
    ----------
    i, j : array_like of int, shape (E,)
        Edge end vertices, ids in ``[0, len(side))``.
    w : array_like of float, shape (E,)
        Edge weights (finite, ``>= 0``).
    side : array_like of int, shape (V,)
        Per vertex: 0 none, 1 first boundary, 2 second boundary, 3 both.
    keep : array_like of bool, shape (E,), optional
        Edges allowed (default all), e.g. the periodic cut.

    Returns
    -------
    float
        The percolation force; NaN if the two sets are not connected at any ``f``; ``+inf``
        if a vertex belongs to both sets.
    """
    ia, ja, wa = as_edges(i, j, w, what="percolation_force")
    s = np.ascontiguousarray(side, dtype=np.uint8)
    if s.ndim != 1:
        raise ValueError("percolation_force: side must be a 1-D array")
    if np.any(s > 3):
        raise ValueError("percolation_force: side values must be 0, 1, 2 or 3")
    if ia.size and max(ia.max(), ja.max()) >= s.shape[0]:
        raise ValueError("percolation_force: an edge end vertex is not in side")
    k = np.ones(ia.shape[0], np.bool_) if keep is None else np.ascontiguousarray(keep, np.bool_)
    if k.shape != ia.shape:
        raise ValueError("percolation_force: keep must have one entry per edge")
    return float(_percolation_force(ia, ja, wa, k, s))


def f_plr(
    i: ArrayLike,
    j: ArrayLike,
    w: ArrayLike,
    x: ArrayLike,
    radius: ArrayLike,
    box_width: float,
    periodic: bool = True,
    role: ArrayLike | None = None,
) -> float:
    """Left-right percolation force of one differential force network (section II.B).

    Parameters
    ----------
    i, j, w : array_like
        Edges of DFN(t) (see
        :func:`grandata.measures.network.differential_force_network`).
    x : array_like, shape (N,)
        Particle x positions at time t, wrapped into ``[0, box_width)``.
    radius : array_like, shape (N,)
        Particle radii.
    box_width : float
        Box width ``L``.
    periodic : bool, default True
        If True, edges whose minimal image crosses ``x = 0`` are dropped.
    role : array_like, shape (N,), optional
        Particle roles; only system particles (0) can be boundary particles (default:
        all particles are system particles).

    Returns
    -------
    float
        ``f_plr``; NaN if DFN(t) does not connect the left and right boundaries.
    """
    ia, ja, wa = as_edges(i, j, w, what="f_plr")
    xa = np.ascontiguousarray(x, dtype=np.float64)
    ra = np.ascontiguousarray(radius, dtype=np.float64)
    rl = np.zeros(xa.shape[0], np.int64) if role is None else np.ascontiguousarray(role, np.int64)
    if not (xa.ndim == ra.ndim == rl.ndim == 1 and xa.shape == ra.shape == rl.shape):
        raise ValueError("f_plr: x, radius and role must be 1-D arrays of one length")
    if ia.size and max(ia.max(), ja.max()) >= xa.shape[0]:
        raise ValueError("f_plr: an edge end vertex has no position in x")
    _check_box(ra, rl, float(box_width))
    keep = _cut_keep(ia, ja, xa, float(box_width), bool(periodic))
    side = _lr_sides(xa, ra, rl, float(box_width))
    return float(_percolation_force(ia, ja, wa, keep, side))


def f_plr_frames(
    ci: NDArray[np.int64],
    cj: NDArray[np.int64],
    fn: NDArray[np.float64],
    nc: NDArray[np.int64],
    x: NDArray[np.float64],
    radius: NDArray[np.float64],
    role: NDArray[np.int64],
    box_width: float,
    periodic: bool,
) -> NDArray[np.float64]:
    """``f_plr(t)`` for the frames of a validated contact block (all but the last).

    Parameters
    ----------
    ci, cj, fn, nc : numpy.ndarray
        Validated contact block of ``nt`` frames
        (:func:`grandata.measures.network.as_contact_block`).
    x : numpy.ndarray, shape (nt, N)
        Particle x positions.
    radius, role : numpy.ndarray, shape (N,)
        Particle radii and roles.
    box_width : float
        Box width ``L``.
    periodic : bool
        Whether the box is periodic in x (then the cut at x = 0 applies).

    Returns
    -------
    numpy.ndarray, shape (nt - 1,)
    """
    xa = np.ascontiguousarray(x, dtype=np.float64)
    ra = np.ascontiguousarray(radius, np.float64)
    _check_box(ra, role, float(box_width))
    return _f_plr_block(ci, cj, fn, nc, xa, ra, role, float(box_width), bool(periodic))


def f_ptb_frames(
    ci: NDArray[np.int64],
    cj: NDArray[np.int64],
    fn: NDArray[np.float64],
    nc: NDArray[np.int64],
    role: NDArray[np.int64],
) -> NDArray[np.float64]:
    """``f_ptb(t)`` (top-bottom percolation force of DFN(t)) for a validated block.

    Boundaries: system particles in contact with a bottom-wall (top-wall) particle at
    time t. NaN where DFN(t) does not connect them.

    Returns
    -------
    numpy.ndarray, shape (nt - 1,)
    """
    return _f_ptb_block(ci, cj, fn, nc, role)
