"""0-dimensional persistence diagrams PD0(t) of force networks, and W2B0 (section II.B).

PD0(t) describes the superlevel sets of the force network FN(t): the subgraph made of the
edges with weight (normal force) ``>= f`` as ``f`` decreases from ``+inf`` to 0. Here, as
fixed here (docs/design.md, "Measures"; docs/science/choices.md):

* a vertex enters the filtration with its largest incident edge (a particle without
  system-system contacts is not in the filtration at all);
* when an edge of weight ``w`` joins two components, the younger one (smaller birth) dies:
  the elder rule gives the point ``(birth_younger, w)``;
* components alive when all edges are in (the essential classes) die at 0: ``(b, 0)``;
* points with ``birth == death`` are dropped.

So every point has ``birth > death >= 0``. The algorithm is a union-find over the edges
sorted by decreasing weight, O(E log E) per frame (numba kernel ``_pd0_edges``).

``w2b0(t)`` is the order-2 Wasserstein distance, L-infinity ground metric, between PD0(t)
and PD0(t + 1), computed by :func:`grandata.measures.optimal_transport.wasserstein_consecutive`.
"""
from __future__ import annotations

from collections.abc import Sequence

import numba as nb
import numpy as np
import xarray as xr
from numpy.typing import ArrayLike, NDArray

from grandata.measures.network import (
    argsort_weights,
    as_edges,
    fn_edges,
    uf_find,
    as_contact_block,
)

__all__ = [
    "persistence_diagram",
    "pd0_frames",
    "w2b0_frames",
    "persistence_diagrams",
    "persim_w1",
    "persim_bottleneck",
    "w1b0_frames",
    "bottleneck_b0_frames",
    "plot_persistence_diagram",
]


@nb.njit(cache=True, nogil=True)
def _pd0_edges(ei, ej, ew, n_vertices):  # pragma: no cover - numba
    """PD0 of the superlevel filtration of a weighted graph (elder rule, union-find)."""
    m = ei.shape[0]
    birth = np.full(n_vertices, -1.0)
    for e in range(m):
        w = ew[e]
        if w > birth[ei[e]]:
            birth[ei[e]] = w
        if w > birth[ej[e]]:
            birth[ej[e]] = w
    parent = np.arange(n_vertices)
    size = np.ones(n_vertices, np.int64)
    cbirth = birth.copy()  # birth of the component, valid at its root
    out = np.empty((n_vertices, 2), np.float64)
    k = 0
    order = argsort_weights(ew)
    for idx in range(m - 1, -1, -1):
        e = order[idx]
        w = ew[e]
        ra = uf_find(parent, ei[e])
        rb = uf_find(parent, ej[e])
        if ra == rb:
            continue
        ba = cbirth[ra]
        bb = cbirth[rb]
        young = bb if ba >= bb else ba
        old = ba if ba >= bb else bb
        if young > w:
            out[k, 0] = young
            out[k, 1] = w
            k += 1
        if size[ra] < size[rb]:
            ra, rb = rb, ra
        parent[rb] = ra
        size[ra] += size[rb]
        cbirth[ra] = old
    for v in range(n_vertices):
        if parent[v] == v and birth[v] >= 0.0 and cbirth[v] > 0.0:
            out[k, 0] = cbirth[v]
            out[k, 1] = 0.0
            k += 1
    return out[:k].copy()


def persistence_diagram(i: ArrayLike, j: ArrayLike, w: ArrayLike) -> NDArray[np.float64]:
    """PD0 of the superlevel filtration of a weighted graph (paper, section II.B).

    A point ``(b, d)`` says that a connected component appears in the subgraph of the
    edges with weight ``>= b`` and merges into an older component once the edges of weight
    ``>= d`` are in (elder rule). A vertex enters with its largest incident edge; the
    components that never merge (essential classes) die at 0; points with ``b == d`` are
    dropped, so ``b > d >= 0`` for every point.

    Parameters
    ----------
    i, j : array_like of int, shape (E,)
        End vertices of the edges (any non-negative ids, ``i != j``). Vertices without an
        edge are not part of the filtration.
    w : array_like of float, shape (E,)
        Edge weights, finite and ``>= 0`` (for FN(t): the normal forces).

    Returns
    -------
    numpy.ndarray, shape (k, 2)
        ``(birth, death)`` rows, finite points in the order they die (decreasing death),
        then the essential classes ``(b, 0)``.

    Raises
    ------
    ValueError, TypeError
        If the edge list is malformed (lengths, negative ids, self-loops, NaN/negative
        weights).

    Examples
    --------
    >>> persistence_diagram([0, 1, 2], [1, 2, 3], [3.0, 1.0, 2.0])
    array([[2., 1.],
           [3., 0.]])
    """
    ia, ja, wa = as_edges(i, j, w, what="persistence_diagram")
    n = int(max(ia.max(), ja.max())) + 1 if ia.size else 0
    return _pd0_edges(ia, ja, wa, n)


def pd0_frames(
    ci: NDArray[np.int64],
    cj: NDArray[np.int64],
    fn: NDArray[np.float64],
    nc: NDArray[np.int64],
    role: NDArray[np.int64],
) -> list[NDArray[np.float64]]:
    """PD0(t) of the force network FN(t) of each frame of a validated contact block.

    Parameters
    ----------
    ci, cj, fn, nc : numpy.ndarray
        Contact block as returned by :func:`grandata.measures.network.as_contact_block`.
    role : numpy.ndarray, shape (N,)
        Particle roles; FN(t) keeps the contacts between system particles (role 0).

    Returns
    -------
    list of numpy.ndarray
        One ``(k_t, 2)`` diagram per frame. A frame without system-system contacts has
        the empty diagram (shape ``(0, 2)``).
    """
    n = role.shape[0]
    out = []
    for t in range(ci.shape[0]):
        ei, ej, ew = fn_edges(ci[t], cj[t], fn[t], nc[t], role)
        out.append(_pd0_edges(ei, ej, ew, n))
    return out


# duplicates: kept: the registry's block-function signature (see contacts.f_bc_frames).
def w2b0_frames(
    ci: NDArray[np.int64],
    cj: NDArray[np.int64],
    fn: NDArray[np.float64],
    nc: NDArray[np.int64],
    role: NDArray[np.int64],
) -> NDArray[np.float64]:
    """W2B0(t) between consecutive frames of a block (paper, section II.B).

    ``W2B0(t) = W_2(PD0(t), PD0(t + 1))`` with the L-infinity ground metric, points
    matched to the diagonal at cost ``((b - d) / 2)^2``; exact, by
    :func:`grandata.measures.optimal_transport.wasserstein_consecutive`. Two empty diagrams are
    at distance 0; an empty and a non-empty diagram at the distance of the latter to the
    diagonal.

    Parameters
    ----------
    ci, cj, fn, nc, role : numpy.ndarray
        Validated contact block of ``nt`` frames and particle roles.

    Returns
    -------
    numpy.ndarray, shape (nt - 1,)
        ``W2B0`` of frames ``0 .. nt - 2`` of the block.
    """
    from grandata.measures.optimal_transport import wasserstein_consecutive

    dgms = pd0_frames(ci, cj, fn, nc, role)
    return np.asarray(wasserstein_consecutive(dgms, order=2.0, internal_p=np.inf), np.float64)


def _flip(dgm: ArrayLike, name: str) -> NDArray[np.float64]:
    """A superlevel diagram (birth >= death) as the (death, birth) array persim expects."""
    d = np.asarray(dgm, dtype=np.float64)
    if d.size == 0:
        return np.empty((0, 2))
    if d.ndim != 2 or d.shape[1] != 2:
        raise ValueError(f"{name}: a persistence diagram must have shape (k, 2), got {d.shape}")
    if not np.all(np.isfinite(d)):
        raise ValueError(f"{name}: diagram coordinates must be finite (essential classes die at 0)")
    if np.any(d[:, 0] < d[:, 1]):
        raise ValueError(f"{name}: superlevel diagrams need birth >= death on every point")
    return np.ascontiguousarray(d[:, ::-1])


def persim_w1(dgm_a: ArrayLike, dgm_b: ArrayLike) -> float:
    """Order-1 Wasserstein distance by persim, Euclidean (L2) ground metric.

    An optional variant of W2B0 (section II.B) for users of persim. persim assumes points
    above the diagonal (birth < death) -- on superlevel diagrams it returns negative
    distances -- so the diagrams are handed to it as ``(death, birth)``. Its ground metric
    is L2 (``sklearn`` pairwise distances), the diagonal cost ``(b - d) / sqrt(2)``.

    Parameters
    ----------
    dgm_a, dgm_b : array_like, shape (k, 2)
        Superlevel diagrams ``(birth, death)``, ``birth >= death``.

    Returns
    -------
    float
        ``W_1`` with the L2 ground metric (equal to
        ``gudhi.wasserstein.wasserstein_distance(order=1, internal_p=2)`` on flipped
        diagrams).
    """
    import persim

    return float(persim.wasserstein(_flip(dgm_a, "dgm_a"), _flip(dgm_b, "dgm_b")))


def persim_bottleneck(dgm_a: ArrayLike, dgm_b: ArrayLike) -> float:
    """Bottleneck distance by persim, L-infinity ground metric (diagrams fed as (d, b)).

    Parameters
    ----------
    dgm_a, dgm_b : array_like, shape (k, 2)
        Superlevel diagrams ``(birth, death)``, ``birth >= death``.

    Returns
    -------
    float
        ``W_inf`` (equal to ``gudhi.bottleneck_distance`` on flipped diagrams).
    """
    import persim

    return float(persim.bottleneck(_flip(dgm_a, "dgm_a"), _flip(dgm_b, "dgm_b")))


# duplicates: kept: the block functions of the PD0 distances share the registry's
# kernel interface (contacts.f_bc_frames); each names its distance.
def w1b0_frames(
    ci: NDArray[np.int64],
    cj: NDArray[np.int64],
    fn: NDArray[np.float64],
    nc: NDArray[np.int64],
    role: NDArray[np.int64],
) -> NDArray[np.float64]:
    """``W1(PD0(t), PD0(t + 1))`` (persim, L2 ground metric) for a validated block.

    Returns
    -------
    numpy.ndarray, shape (nt - 1,)
    """
    return _consecutive(pd0_frames(ci, cj, fn, nc, role), persim_w1)


def bottleneck_b0_frames(
    ci: NDArray[np.int64],
    cj: NDArray[np.int64],
    fn: NDArray[np.float64],
    nc: NDArray[np.int64],
    role: NDArray[np.int64],
) -> NDArray[np.float64]:
    """Bottleneck distance between PD0(t) and PD0(t + 1) (persim) for a validated block.

    Returns
    -------
    numpy.ndarray, shape (nt - 1,)
    """
    return _consecutive(pd0_frames(ci, cj, fn, nc, role), persim_bottleneck)


def _consecutive(dgms: list[np.ndarray], distance) -> NDArray[np.float64]:
    """``distance(dgms[t], dgms[t + 1])`` for every t."""
    return np.array([distance(a, b) for a, b in zip(dgms[:-1], dgms[1:])], dtype=np.float64)


def plot_persistence_diagram(
    dgms: ArrayLike | Sequence[ArrayLike],
    ax=None,
    labels: str | Sequence[str] | None = None,
    **kwargs,
):
    """Draw superlevel PD0 diagrams with persim (points above the diagonal).

    persim draws ``(birth, death)`` with ``birth < death``; a superlevel point
    ``(b, d)``, ``b > d``, is drawn at ``x = d`` (death), ``y = b`` (birth) and the axes are
    labelled so.

    Parameters
    ----------
    dgms : array_like or sequence of array_like
        One ``(k, 2)`` diagram or a list of them (one colour each).
    ax : matplotlib.axes.Axes, optional
        Axes to draw on (default: the current axes).
    labels : str or sequence of str, optional
        Legend labels (default ``"PD0"``, or ``"PD0 #k"``).
    **kwargs
        Passed to :func:`persim.plot_diagrams` (``size``, ``xy_range``, ``title`` ...).

    Returns
    -------
    matplotlib.axes.Axes
    """
    import matplotlib.pyplot as plt
    import persim

    single = isinstance(dgms, np.ndarray) and dgms.ndim == 2
    items = [dgms] if single else list(dgms)
    flipped = [_flip(d, f"dgms[{k}]") for k, d in enumerate(items)]
    if labels is None:
        labels = ["PD0"] if len(items) == 1 else [f"PD0 #{k}" for k in range(len(items))]
    elif isinstance(labels, str):
        labels = [labels]
    ax = plt.gca() if ax is None else ax
    persim.plot_diagrams(flipped, ax=ax, labels=list(labels), **kwargs)
    ax.set_xlabel("death (force)")
    ax.set_ylabel("birth (force)")
    return ax


def persistence_diagrams(
    ds: xr.Dataset,
    frames: slice | Sequence[int] | NDArray[np.integer] | None = None,
    *,
    chunk_frames: int = 1000,
) -> xr.Dataset:
    """PD0(t) for a range of frames of a run, as a CF contiguous ragged array.

    Parameters
    ----------
    ds : xarray.Dataset
        A raw run (``contact_i``, ``contact_j``, ``fn``, ``n_contacts``, ``role``), lazy or
        in memory.
    frames : slice or sequence of int, optional
        Positions along ``time`` (default: all frames). Select by time value first with
        ``ds.sel(time=...)`` if you prefer.
    chunk_frames : int, default 1000
        Frames read at once (memory stays bounded by one block).

    Returns
    -------
    xarray.Dataset
        Dims ``time`` (the selected frames) and ``point``: ``birth(point)``,
        ``death(point)``, ``frame(point)`` (position of the point's frame in ``ds``), and
        ``n_points(time)`` with ``sample_dimension = "point"`` -- the points of frame ``k``
        are ``n_points[:k].sum()`` to ``n_points[:k + 1].sum()``. ``.to_dataframe()`` of the
        ``point`` variables gives a table with one row per point.

    Raises
    ------
    ContactValidationError
        If the contacts of a selected frame fail validation.
    """
    pos = _frame_positions(ds, frames, chunk_frames)
    return _pd0_dataset(ds, pos, _pd0_blocks(ds, pos, chunk_frames))


def _frame_positions(ds: xr.Dataset, frames: slice | Sequence[int] | NDArray[np.integer] | None,
                     chunk_frames: int) -> NDArray[np.int64]:
    """The selected frame positions (negative ones counted from the end), checked with the
    run's variables."""
    nt = ds.sizes["time"]
    if frames is None:
        pos = np.arange(nt)
    elif isinstance(frames, slice):
        pos = np.arange(nt)[frames]
    else:
        pos = np.asarray(frames, dtype=np.int64)
        if pos.ndim != 1:
            raise ValueError("frames: expected a 1-D sequence of frame positions")
        if pos.size and (pos.min() < -nt or pos.max() >= nt):
            raise IndexError(f"frames: positions must lie in [0, {nt}), got {pos.min()}..{pos.max()}")
        pos = np.where(pos < 0, pos + nt, pos)
    if chunk_frames < 1:
        raise ValueError(f"chunk_frames must be >= 1, got {chunk_frames}")
    for name in ("contact_i", "contact_j", "fn", "n_contacts", "role"):
        if name not in ds.variables:
            raise ValueError(f"persistence_diagrams: the run has no variable '{name}'")
    return pos


def _pd0_blocks(ds: xr.Dataset, pos: NDArray[np.int64], chunk_frames: int
                ) -> list[NDArray[np.float64]]:
    """PD0 of every selected frame, reading ``chunk_frames`` frames at a time."""
    role = np.asarray(ds["role"].values, dtype=np.int64)
    times = np.asarray(ds["time"].values, dtype=float)
    dgms: list[NDArray[np.float64]] = []
    for s in range(0, pos.size, chunk_frames):
        sel = pos[s : s + chunk_frames]
        blk = ds[["contact_i", "contact_j", "fn", "n_contacts"]].isel(time=sel).load()
        ci, cj, fn, nc = as_contact_block(
            blk["contact_i"].values, blk["contact_j"].values, blk["fn"].values,
            blk["n_contacts"].values, role.shape[0], sel, times[sel],
        )
        dgms.extend(pd0_frames(ci, cj, fn, nc, role))
    return dgms


def _pd0_dataset(ds: xr.Dataset, pos: NDArray[np.int64],
                 dgms: list[NDArray[np.float64]]) -> xr.Dataset:
    """The diagrams as a CF contiguous ragged array (see :func:`persistence_diagrams`)."""
    counts = np.array([d.shape[0] for d in dgms], dtype=np.int64)
    pts = np.concatenate(dgms) if dgms else np.empty((0, 2))
    units = ds["fn"].attrs.get("units", "m d tau_c-2")
    out = xr.Dataset(
        {
            "n_points": (("time",), counts, {
                "long_name": "number of points of PD0(t)", "units": "1",
                "sample_dimension": "point",
            }),
            "birth": (("point",), pts[:, 0].copy(), {
                "long_name": "birth of a PD0 point (superlevel: birth > death)",
                "units": units,
            }),
            "death": (("point",), pts[:, 1].copy(), {
                "long_name": "death of a PD0 point (essential classes die at 0)",
                "units": units,
            }),
            "frame": (("point",), np.repeat(pos, counts), {
                "long_name": "position along time of the frame of the point", "units": "1",
            }),
        },
        coords={"time": ds["time"].isel(time=pos)},
        attrs={
            "title": "PD0(t): 0-dimensional persistence diagrams of the force networks",
            "method": (
                "superlevel filtration of FN(t) (system-system contacts, weight fn) by edge "
                "weight; vertex enters with its largest incident edge; elder rule; essential "
                "classes die at 0; points with birth == death dropped (grandata.measures."
                "persistence_diagram)"
            ),
            "featureType": "timeSeries",
        },
    )
    return out
