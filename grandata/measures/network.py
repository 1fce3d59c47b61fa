"""Force networks FN(t) and differential force networks DFN(t) (paper, section II.B).

The raw run stores contacts padded per frame (``contact_i, contact_j, fn`` of shape
``(time, contact)``, the first ``n_contacts(time)`` slots real, sorted by ``(i, j)``; see
``data_schema/raw.json``). This module turns one frame (or a block of frames) into edge
lists:

* :func:`force_network` -- FN(t): the contacts between *system* particles (``role == 0``;
  contacts with wall particles are dropped, as the paper's contact network has one vertex
  per particle "excluding those in the top and bottom walls"), weight ``fn``.
* :func:`differential_force_network` -- DFN(t): the union of the edges of FN(t) and
  FN(t + 1), weight ``|fn(t + 1) - fn(t)|`` where a missing edge counts as 0.
* :func:`validate_contacts` -- per-frame checks of the padded contact arrays; a frame that
  fails raises :class:`ContactValidationError` naming the frame.

Edge lists are triples of 1-D arrays ``(i, j, w)`` with ``i < j`` sorted by ``(i, j)``
(int64, int64, float64). The numba kernels here (``fn_edges``, ``dfn_merge``, the
union-find helpers) are shared by :mod:`.percolation`, :mod:`.persistence` and
:mod:`.contacts`, whose per-block kernels call them.
"""
from __future__ import annotations

import numba as nb
import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "ContactValidationError",
    "force_network",
    "differential_force_network",
    "validate_contacts",
    "as_contact_block",
]

#: reason of each validation error code returned by ``_validate_block``
_REASONS = {
    1: "n_contacts is negative or larger than the number of contact slots",
    2: "particle id out of range [0, N)",
    3: "contact ids must satisfy contact_i < contact_j",
    4: "contacts not sorted by (contact_i, contact_j), or duplicated",
    5: "normal force fn is NaN or infinite on a real contact",
    6: "normal force fn is negative on a real contact",
    7: "slot beyond n_contacts does not hold the fill value -1",
}


class ContactValidationError(ValueError):
    """The padded contacts of one frame do not follow the raw-run contract.

    Attributes
    ----------
    frame : int
        Position of the frame along ``time`` in the dataset handed to the measure.
    time : float
        The frame's ``time`` coordinate value.
    slot : int
        The contact slot at fault (``-1`` when the fault is ``n_contacts`` itself).
    reason : str
        What is wrong.
    """

    def __init__(self, frame: int, time: float, slot: int, reason: str, detail: str = "") -> None:
        self.frame = int(frame)
        self.time = float(time)
        self.slot = int(slot)
        self.reason = reason
        where = f"contact slot {slot}: " if slot >= 0 else ""
        super().__init__(
            f"contacts of frame {frame} (time = {time:g}) fail validation: {where}{reason}"
            + (f" ({detail})" if detail else "")
        )


# --------------------------------------------------------------------------- validation


@nb.njit(cache=True, nogil=True)
def _validate_block(ci, cj, fn, nc, n_particles, check_fn):  # pragma: no cover - numba
    """Error code and slot per frame (0, -1 when the frame is valid)."""
    nt, ns = ci.shape
    codes = np.zeros(nt, np.int8)
    slots = np.full(nt, -1, np.int64)
    for t in range(nt):
        n = nc[t]
        if n < 0 or n > ns:
            codes[t] = 1
            continue
        pa = -1
        pb = -1
        for s in range(n):
            a = ci[t, s]
            b = cj[t, s]
            code = 0
            if a < 0 or b < 0 or a >= n_particles or b >= n_particles:
                code = 2
            elif a >= b:
                code = 3
            elif a < pa or (a == pa and b <= pb):
                code = 4
            elif check_fn:
                w = fn[t, s]
                if not np.isfinite(w):
                    code = 5
                elif w < 0.0:
                    code = 6
            if code != 0:
                codes[t] = code
                slots[t] = s
                break
            pa = a
            pb = b
        if codes[t] != 0:
            continue
        for s in range(n, ns):
            if ci[t, s] != -1 or cj[t, s] != -1:
                codes[t] = 7
                slots[t] = s
                break
    return codes, slots


def _as_ids(arr: ArrayLike, name: str) -> NDArray[np.int64]:
    """Contact ids as int64; float arrays (CF-masked by xarray) get NaN -> -1."""
    a = np.asarray(arr)
    if a.dtype.kind == "f":
        a = np.where(np.isnan(a), -1.0, a)
        if not np.all(a == np.round(a)):
            raise ValueError(f"{name}: contact ids must be integers, found non-integral values")
        return a.astype(np.int64)
    if a.dtype.kind not in "iu":
        raise TypeError(f"{name}: contact ids must be integers, got dtype {a.dtype}")
    return a.astype(np.int64, copy=False)


def as_contact_block(
    contact_i: ArrayLike,
    contact_j: ArrayLike,
    fn: ArrayLike | None,
    n_contacts: ArrayLike,
    n_particles: int,
    frame: ArrayLike,
    time: ArrayLike,
) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.float64], NDArray[np.int64]]:
    """Convert and validate a block of padded contacts.

    Parameters
    ----------
    contact_i, contact_j : array_like, shape (nt, n_slots)
        Padded particle ids (fill ``-1``; float arrays with NaN fill are accepted).
    fn : array_like, shape (nt, n_slots), or None
        Normal force magnitudes; ``None`` skips the force checks (measures that do not
        read forces).
    n_contacts : array_like, shape (nt,)
        Number of real slots per frame.
    n_particles : int
        Number of particles ``N`` (ids must lie in ``[0, N)``).
    frame, time : array_like, shape (nt,)
        Frame positions and time values, for the error message.

    Returns
    -------
    ci, cj, fn, nc : numpy.ndarray
        int64, int64, float64 (C-contiguous) and int64 arrays.

    Raises
    ------
    ContactValidationError
        For the first frame (in time order) that fails; the message names the frame, its
        time, the slot and the fault.
    """
    ci = np.ascontiguousarray(_as_ids(contact_i, "contact_i"))
    cj = np.ascontiguousarray(_as_ids(contact_j, "contact_j"))
    if ci.ndim != 2 or ci.shape != cj.shape:
        raise ValueError(
            f"contact_i and contact_j must be (time, contact) arrays of one shape, got "
            f"{ci.shape} and {cj.shape}"
        )
    check_fn = fn is not None
    if fn is None:
        f = np.zeros(ci.shape, np.float64)
    else:
        f = np.ascontiguousarray(fn, dtype=np.float64)
        if f.shape != ci.shape:
            raise ValueError(f"fn must have the shape of contact_i {ci.shape}, got {f.shape}")
    nca = np.asarray(n_contacts)
    if nca.dtype.kind == "f":
        if not np.all(np.isfinite(nca)) or not np.all(nca == np.round(nca)):
            bad = int(np.flatnonzero(~np.isfinite(nca) | (nca != np.round(nca)))[0])
            raise ContactValidationError(
                int(np.asarray(frame)[bad]), float(np.asarray(time)[bad]), -1,
                "n_contacts is not a finite integer",
            )
    nc = np.ascontiguousarray(nca, dtype=np.int64)
    if nc.shape != ci.shape[:1]:
        raise ValueError(f"n_contacts must have shape {ci.shape[:1]}, got {nc.shape}")
    codes, slots = _validate_block(ci, cj, f, nc, np.int64(n_particles), check_fn)
    bad = np.flatnonzero(codes)
    if bad.size:
        k = int(bad[0])
        s = int(slots[k])
        detail = ""
        if s >= 0:
            detail = f"contact_i = {ci[k, s]}, contact_j = {cj[k, s]}"
            if check_fn:
                detail += f", fn = {f[k, s]!r}"
            if codes[k] == 2:
                detail += f", N = {n_particles}"
        else:
            detail = f"n_contacts = {nc[k]}, slots = {ci.shape[1]}"
        raise ContactValidationError(
            int(np.asarray(frame)[k]), float(np.asarray(time)[k]), s,
            _REASONS[int(codes[k])], detail,
        )
    return ci, cj, f, nc


def validate_contacts(
    contact_i: ArrayLike,
    contact_j: ArrayLike,
    fn: ArrayLike,
    n_contacts: ArrayLike,
    n_particles: int,
    *,
    frame_offset: int = 0,
    time: ArrayLike | None = None,
) -> None:
    """Check padded contacts frame by frame against the raw-run contract.

    Per frame: ``0 <= n_contacts <= n_slots``; the first ``n_contacts`` slots hold ids in
    ``[0, N)`` with ``contact_i < contact_j``, strictly increasing in ``(i, j)`` (no
    duplicates), and a finite ``fn >= 0``; the other slots hold ``-1``.

    Parameters
    ----------
    contact_i, contact_j, fn : array_like, shape (nt, n_slots)
        Padded contacts of ``nt`` frames.
    n_contacts : array_like, shape (nt,)
        Real slots per frame.
    n_particles : int
        Number of particles.
    frame_offset : int, default 0
        Position of the first frame, for the error message.
    time : array_like, optional
        Time values of the frames, for the error message (default: the frame positions).

    Raises
    ------
    ContactValidationError
        Naming the first frame that fails.
    """
    nt = np.shape(n_contacts)[0]
    frames = np.arange(frame_offset, frame_offset + nt)
    times = frames.astype(float) if time is None else np.asarray(time, dtype=float)
    as_contact_block(contact_i, contact_j, fn, n_contacts, n_particles, frames, times)


# --------------------------------------------------------------------------- kernels


@nb.njit(cache=True, nogil=True)
def fn_edges(ci_row, cj_row, fn_row, n, role):  # pragma: no cover - numba
    """Edges of FN for one frame: real slots between system particles (role 0)."""
    m = 0
    for s in range(n):
        if role[ci_row[s]] == 0 and role[cj_row[s]] == 0:
            m += 1
    ei = np.empty(m, np.int64)
    ej = np.empty(m, np.int64)
    ew = np.empty(m, np.float64)
    k = 0
    for s in range(n):
        a = ci_row[s]
        b = cj_row[s]
        if role[a] == 0 and role[b] == 0:
            ei[k] = a
            ej[k] = b
            ew[k] = fn_row[s]
            k += 1
    return ei, ej, ew


@nb.njit(cache=True, nogil=True)
def dfn_merge(i0, j0, w0, i1, j1, w1):  # pragma: no cover - numba
    """Union of two (i, j)-sorted edge lists, weight |w1 - w0| (missing edge = 0)."""
    n0 = i0.shape[0]
    n1 = i1.shape[0]
    ei = np.empty(n0 + n1, np.int64)
    ej = np.empty(n0 + n1, np.int64)
    ew = np.empty(n0 + n1, np.float64)
    a = 0
    b = 0
    k = 0
    while a < n0 or b < n1:
        if b >= n1 or (a < n0 and (i0[a] < i1[b] or (i0[a] == i1[b] and j0[a] < j1[b]))):
            ei[k] = i0[a]
            ej[k] = j0[a]
            ew[k] = w0[a]
            a += 1
        elif a >= n0 or (i1[b] < i0[a] or (i1[b] == i0[a] and j1[b] < j0[a])):
            ei[k] = i1[b]
            ej[k] = j1[b]
            ew[k] = w1[b]
            b += 1
        else:
            ei[k] = i0[a]
            ej[k] = j0[a]
            ew[k] = abs(w1[b] - w0[a])
            a += 1
            b += 1
        k += 1
    return ei[:k], ej[:k], ew[:k]


@nb.njit(cache=True, nogil=True)
def argsort_weights(w):  # pragma: no cover - numba
    """Stable ascending argsort of finite weights ``>= 0`` (LSD radix sort, 11-bit digits).

    For non-negative IEEE-754 doubles the bit pattern, read as an unsigned integer, sorts
    like the value, so six counting passes replace the comparison sort (3-4x faster on
    the ~4,400 edges of a frame; the sort is most of the cost of PD0 and f_plr). ``-0.0``
    is read as ``+0.0``. Passes whose digit is the same for every key are skipped.
    """
    n = w.shape[0]
    keys = (w + 0.0).view(np.uint64)
    idx = np.arange(n)
    tmp = np.empty(n, np.int64)
    cnt = np.zeros(2049, np.int64)
    for shift in range(0, 64, 11):
        cnt[:] = 0
        for k in range(n):
            cnt[((keys[k] >> np.uint64(shift)) & np.uint64(2047)) + 1] += 1
        if n == 0 or cnt.max() == n:
            continue  # every key has the same digit: the pass would not move anything
        for b in range(2048):
            cnt[b + 1] += cnt[b]
        for k in range(n):
            e = idx[k]
            d = (keys[e] >> np.uint64(shift)) & np.uint64(2047)
            tmp[cnt[d]] = e
            cnt[d] += 1
        idx, tmp = tmp, idx
    return idx


@nb.njit(cache=True, nogil=True)
def uf_find(parent, a):  # pragma: no cover - numba
    """Root of ``a`` with path halving."""
    while parent[a] != a:
        parent[a] = parent[parent[a]]
        a = parent[a]
    return a


# --------------------------------------------------------------------------- public API


def as_edges(
    i: ArrayLike, j: ArrayLike, w: ArrayLike, what: str
) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.float64]]:
    """Validate one edge list (equal lengths, ids >= 0, i != j, w finite and >= 0)."""
    ia = np.asarray(i)
    ja = np.asarray(j)
    wa = np.asarray(w)
    for name, arr in (("i", ia), ("j", ja)):
        if arr.ndim != 1:
            raise ValueError(f"{what}: {name} must be a 1-D array, got shape {arr.shape}")
        if arr.size and arr.dtype.kind not in "iu":
            if arr.dtype.kind == "f" and np.all(np.isfinite(arr)) and np.all(arr == np.round(arr)):
                continue
            raise TypeError(f"{what}: {name} must hold integer vertex ids, got dtype {arr.dtype}")
    if wa.ndim != 1:
        raise ValueError(f"{what}: w must be a 1-D array, got shape {wa.shape}")
    if not (ia.shape == ja.shape == wa.shape):
        raise ValueError(
            f"{what}: i, j and w must have one length, got {ia.shape[0]}, {ja.shape[0]}, "
            f"{wa.shape[0]}"
        )
    if wa.size and wa.dtype.kind not in "fiu":
        raise TypeError(f"{what}: w must be real, got dtype {wa.dtype}")
    ia = ia.astype(np.int64)
    ja = ja.astype(np.int64)
    wa = np.ascontiguousarray(wa, dtype=np.float64)
    if ia.size:
        if ia.min() < 0 or ja.min() < 0:
            raise ValueError(f"{what}: vertex ids must be >= 0")
        if np.any(ia == ja):
            k = int(np.flatnonzero(ia == ja)[0])
            raise ValueError(f"{what}: edge {k} is a self-loop ({ia[k]}, {ja[k]})")
        if not np.all(np.isfinite(wa)):
            k = int(np.flatnonzero(~np.isfinite(wa))[0])
            raise ValueError(f"{what}: weight of edge {k} is {wa[k]} (must be finite)")
        if np.any(wa < 0):
            k = int(np.flatnonzero(wa < 0)[0])
            raise ValueError(f"{what}: weight of edge {k} is {wa[k]} (must be >= 0)")
    return ia, ja, wa


def as_sorted_edges(
    edges: tuple[ArrayLike, ArrayLike, ArrayLike], what: str
) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.float64]]:
    """Validate an edge list of FN: :func:`as_edges`, plus ``i < j`` and sorted by ``(i, j)``."""
    i, j, w = as_edges(*edges, what=what)
    if np.any(i >= j):
        raise ValueError(f"{what}: edges must satisfy i < j")
    if i.size > 1:
        key_ok = (np.diff(i) > 0) | ((np.diff(i) == 0) & (np.diff(j) > 0))
        if not np.all(key_ok):
            raise ValueError(f"{what}: edges must be sorted by (i, j) without duplicates")
    return i, j, w


def force_network(
    contact_i: ArrayLike,
    contact_j: ArrayLike,
    fn: ArrayLike,
    role: ArrayLike,
    n_contacts: int | None = None,
) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.float64]]:
    """Force network FN(t) of one frame (paper, section II.B).

    One vertex per system particle (``role == 0``); one edge per contact between two
    system particles, weighted by the normal force magnitude ``fn``. Contacts with wall
    particles (roles 1 and 2) are not edges of FN.

    Parameters
    ----------
    contact_i, contact_j, fn : array_like, shape (n_slots,)
        One frame's padded contacts (``i < j``, sorted by ``(i, j)``).
    role : array_like, shape (N,)
        Particle roles (0 system, 1 bottom wall, 2 top wall).
    n_contacts : int, optional
        Number of real slots (default: all slots with ``contact_i >= 0``).

    Returns
    -------
    i, j, w : numpy.ndarray
        Edges of FN, sorted by ``(i, j)``.

    Raises
    ------
    ContactValidationError
        If the contacts fail validation (the frame is reported as frame 0).
    """
    ci = _as_ids(contact_i, "contact_i").reshape(1, -1)
    cj = _as_ids(contact_j, "contact_j").reshape(1, -1)
    r = np.ascontiguousarray(role, dtype=np.int64)
    n = int(np.count_nonzero(ci[0] >= 0)) if n_contacts is None else int(n_contacts)
    ci, cj, f, nc = as_contact_block(
        ci, cj, np.asarray(fn, dtype=float).reshape(1, -1), np.array([n]), r.shape[0],
        np.array([0]), np.array([0.0]),
    )
    return fn_edges(ci[0], cj[0], f[0], nc[0], r)


def differential_force_network(
    fn_t: tuple[ArrayLike, ArrayLike, ArrayLike],
    fn_next: tuple[ArrayLike, ArrayLike, ArrayLike],
) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.float64]]:
    """Differential force network DFN(t) (paper, section II.B).

    Edges: the union of the edges of FN(t) and FN(t + delta t). Weight: the absolute
    difference of the two weights, a missing edge counting as weight 0.

    Parameters
    ----------
    fn_t, fn_next : tuple of array_like
        Edge lists ``(i, j, w)`` of FN(t) and FN(t + delta t), each sorted by ``(i, j)``
        without duplicates (as :func:`force_network` returns them).

    Returns
    -------
    i, j, w : numpy.ndarray
        Edges of DFN(t), sorted by ``(i, j)``.

    Raises
    ------
    ValueError
        If an edge list is malformed or not sorted by ``(i, j)``.
    """
    i0, j0, w0 = as_sorted_edges(fn_t, "fn_t")
    i1, j1, w1 = as_sorted_edges(fn_next, "fn_next")
    return dfn_merge(i0, j0, w0, i1, j1, w1)
