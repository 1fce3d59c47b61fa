"""Contact-based measures of the force network: f_bc and n_contacts.

* ``f_bc(t)`` -- broken-contact force (paper, sec. II.B; docs/design.md, "Measures"): the sum of ``fn(t)`` over
  the edges of FN(t) that are absent from FN(t + 1). Like every measure of section II.B it
  lives on FN, i.e. on contacts between system particles (contacts with wall particles are
  not counted). A frame without system-system contacts breaks nothing: ``f_bc = 0`` (the
  empty sum), which is the definition, not a fill value. Pair measure: NaN at the last
  frame.
* ``n_contacts(t)`` -- the number of edges of FN(t) (system-system contacts). The raw
  run's own ``n_contacts`` counts every contact slot, system-wall contacts included; this
  measure is the size of the network the other measures see.
"""
from __future__ import annotations

import numba as nb
import numpy as np
from numpy.typing import ArrayLike, NDArray

from grandata.measures.network import as_sorted_edges, fn_edges

__all__ = ["broken_contact_force", "f_bc_frames", "n_contacts_frames"]


@nb.njit(cache=True, nogil=True)
def _broken_sum(i0, j0, w0, i1, j1):  # pragma: no cover - numba
    """Sum of w0 over edges of list 0 absent from list 1 (both sorted by (i, j))."""
    n1 = i1.shape[0]
    b = 0
    total = 0.0
    for a in range(i0.shape[0]):
        while b < n1 and (i1[b] < i0[a] or (i1[b] == i0[a] and j1[b] < j0[a])):
            b += 1
        if b < n1 and i1[b] == i0[a] and j1[b] == j0[a]:
            continue
        total += w0[a]
    return total


# duplicates: kept: the consecutive-frame loop of the numba block kernels (here,
# percolation._f_plr_block / _f_ptb_block) is written out in each: numba inlines it so.
@nb.njit(cache=True, nogil=True)
def _f_bc_block(ci, cj, fn, nc, role):  # pragma: no cover - numba
    """f_bc for frames 0..nt-2 of a block."""
    nt = ci.shape[0]
    out = np.empty(max(nt - 1, 0), np.float64)
    if nt == 0:
        return out
    i0, j0, w0 = fn_edges(ci[0], cj[0], fn[0], nc[0], role)
    for t in range(nt - 1):
        i1, j1, w1 = fn_edges(ci[t + 1], cj[t + 1], fn[t + 1], nc[t + 1], role)
        out[t] = _broken_sum(i0, j0, w0, i1, j1)
        i0, j0, w0 = i1, j1, w1
    return out


@nb.njit(cache=True, nogil=True)
def _n_fn_block(ci, cj, nc, role):  # pragma: no cover - numba
    """Number of system-system contacts per frame."""
    nt = ci.shape[0]
    out = np.zeros(nt, np.float64)
    for t in range(nt):
        k = 0
        for s in range(nc[t]):
            if role[ci[t, s]] == 0 and role[cj[t, s]] == 0:
                k += 1
        out[t] = k
    return out


def broken_contact_force(
    fn_t: tuple[ArrayLike, ArrayLike, ArrayLike],
    fn_next: tuple[ArrayLike, ArrayLike, ArrayLike],
) -> float:
    """Broken-contact force between two force networks (paper, section II.B).

    ``f_bc(t) = sum of w_t(e) over edges e of FN(t) not in FN(t + 1)``.

    Parameters
    ----------
    fn_t, fn_next : tuple of array_like
        Edge lists ``(i, j, w)`` of FN(t) and FN(t + 1), sorted by ``(i, j)``, ``i < j``.

    Returns
    -------
    float
        ``f_bc(t)`` (0 if FN(t) has no edges).
    """
    i0, j0, w0 = as_sorted_edges(fn_t, "fn_t")
    i1, j1, _ = as_sorted_edges(fn_next, "fn_next")
    return float(_broken_sum(i0, j0, w0, i1, j1))


# duplicates: kept: every measure's block function has this signature (the registry's
# kernel interface, grandata.measures.registry); the shared shape is the interface itself.
def f_bc_frames(
    ci: NDArray[np.int64],
    cj: NDArray[np.int64],
    fn: NDArray[np.float64],
    nc: NDArray[np.int64],
    role: NDArray[np.int64],
) -> NDArray[np.float64]:
    """``f_bc(t)`` for the frames of a validated contact block (all but the last).

    Returns
    -------
    numpy.ndarray, shape (nt - 1,)
    """
    return _f_bc_block(ci, cj, fn, nc, role)


def n_contacts_frames(
    ci: NDArray[np.int64],
    cj: NDArray[np.int64],
    nc: NDArray[np.int64],
    role: NDArray[np.int64],
) -> NDArray[np.float64]:
    """Number of edges of FN(t) per frame of a validated contact block.

    Returns
    -------
    numpy.ndarray, shape (nt,)
    """
    return _n_fn_block(ci, cj, nc, role)
