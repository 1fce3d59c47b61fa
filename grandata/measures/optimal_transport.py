"""Wasserstein distance between 0-dimensional persistence diagrams (W2B0).

The paper's ``W2B0(t)`` (section II.B) is the order-2 Wasserstein distance,
with the L-infinity ground metric, between the persistence diagrams PD0(t) and
PD0(t + delta t) of consecutive force networks.  Diagrams follow the
superlevel convention of the paper: each point is ``(birth, death)`` with
``birth >= death``; essential classes are represented as points ``(b, 0)``
(they "die at 0"), so every point is finite.

Definition
----------
For diagrams ``A`` (``n`` points) and ``B`` (``m`` points), a partial
matching pairs some points of ``A`` with points of ``B``; the others go to the
diagonal.  With ground metric ``||.||_q`` (``q = internal_p``) and order
``p``,

.. math::

    W_p(A, B) = \\Big( \\min_{\\sigma} \\sum_{(a, b) \\in \\sigma}
        \\|a - b\\|_q^p + \\sum_{a \\text{ unmatched}} \\delta(a)^p
        + \\sum_{b \\text{ unmatched}} \\delta(b)^p \\Big)^{1/p},

where ``delta((b, d)) = |b - d| 2^{1/q - 1}`` is the ``L_q`` distance of a
point to the diagonal (``|b - d| / 2`` for ``q = inf``).  This is exactly what
``gudhi.wasserstein.wasserstein_distance(order=p, internal_p=q)`` computes on
``(death, birth)``-flipped diagrams.  Identical points are never cancelled
before matching (that biases W2 upwards).  (The paper defines W2B0 in the text
of section II.B, with no equation number.)

Computation
-----------
Exact by default and by every method offered (there is no approximate mode):

* ``method="sparse"`` (default): successive shortest paths on a
  nearest-neighbour candidate graph plus the diagonal, whose optimality for the
  *full* problem is certified by LP duality on all ``n m`` pairs; pairs that
  fail the certificate are added and the solve resumes (see
  :mod:`grandata.measures._w2_sparse`).  On consecutive force-network diagrams
  of the paper's size (~700 points) it takes ~0.3 ms (quiet frames) to ~1.5 ms
  (active frames) per pair against 30-40 ms for POT; on unrelated diagrams it
  is still exact and about 2x faster than POT.
* ``method="dense"``: :func:`scipy.optimize.linear_sum_assignment` on the
  ``(n + m)``-square augmented cost matrix (a reference, ~70-80 ms per pair).

Results agree with POT to ~1e-15 relative.  Coordinates are rescaled by a
power of two (exact) before solving, so huge (1e9) and tiny (1e-9) diagrams
are handled alike; POT is not reliable on the latter (its network simplex
uses absolute tolerances: it returned 2-3x too large distances at 1e-9 scale).

Examples
--------
>>> import numpy as np
>>> from grandata.measures import wasserstein
>>> a = np.array([[3.0, 1.0]])
>>> b = np.array([[2.5, 1.2]])
>>> wasserstein(a, b)  # matched: max(|3 - 2.5|, |1 - 1.2|) = 0.5
0.5
>>> wasserstein(a, np.empty((0, 2)))  # to the diagonal: (3 - 1) / 2
1.0
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Literal

import numba as nb
import numpy as np
from numpy.typing import ArrayLike, NDArray

from grandata.measures._w2_sparse import W2Settings, w2_distance_kernel

__all__ = ["wasserstein", "wasserstein_consecutive"]


@nb.njit(cache=True)
def _first_bad_point(arr: NDArray[np.float64]) -> tuple[int, int]:
    """``(1, row)`` for the first non-finite point, else ``(2, row)`` for the first point
    with ``birth < death``, else ``(0, -1)``."""
    for i in range(arr.shape[0]):
        if not (np.isfinite(arr[i, 0]) and np.isfinite(arr[i, 1])):
            return 1, i
    for i in range(arr.shape[0]):
        if arr[i, 0] < arr[i, 1]:
            return 2, i
    return 0, -1


def _as_diagram(dgm: ArrayLike, name: str) -> NDArray[np.float64]:
    """Validate a persistence diagram and return it as a C-contiguous float64 array.

    Parameters
    ----------
    dgm : array_like
        ``(k, 2)`` array of ``(birth, death)`` with ``birth >= death``;
        ``k`` may be 0 (an empty list or a ``(0,)`` array is accepted too).
    name : str
        Name of the argument, used in error messages.

    Returns
    -------
    numpy.ndarray
        ``(k, 2)`` float64 array.

    Raises
    ------
    TypeError
        If the diagram is not numeric.
    ValueError
        If the shape is not ``(k, 2)``, a coordinate is NaN or infinite, or a
        point has ``birth < death``.
    """
    arr = np.asarray(dgm)
    if arr.size == 0 and arr.dtype == object:
        arr = arr.astype(np.float64)
    if not (np.issubdtype(arr.dtype, np.floating) or np.issubdtype(arr.dtype, np.integer)):
        raise TypeError(
            f"{name}: a persistence diagram must be a real-valued (k, 2) array, "
            f"got dtype {arr.dtype}"
        )
    if arr.size == 0 and arr.ndim <= 2 and (arr.ndim < 2 or arr.shape[1] in (0, 2)):
        return np.empty((0, 2), dtype=np.float64)
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise ValueError(
            f"{name}: a persistence diagram must have shape (k, 2) of (birth, death), "
            f"got shape {arr.shape}"
        )
    arr = np.ascontiguousarray(arr, dtype=np.float64)
    code, row = _first_bad_point(arr)
    if code == 1:
        raise ValueError(
            f"{name}: point {row} is {tuple(arr[row].tolist())}; coordinates must be finite "
            "(essential classes die at 0: give them as (b, 0))"
        )
    if code == 2:
        bad = arr[:, 0] < arr[:, 1]
        raise ValueError(
            f"{name}: point {row} has birth {float(arr[row, 0])!r} < death "
            f"{float(arr[row, 1])!r}; "
            f"superlevel diagrams need birth >= death ({int(bad.sum())} such points)"
        )
    return arr


def _check_params(order: float, internal_p: float) -> tuple[float, float]:
    """Validate ``order`` and ``internal_p`` and return them as floats."""
    try:
        order_f = float(order)
        p_f = float(internal_p)
    except (TypeError, ValueError):
        raise TypeError(
            f"order and internal_p must be real numbers, got {order!r} and {internal_p!r}"
        ) from None
    if not (np.isfinite(order_f) and order_f >= 1.0):
        raise ValueError(f"order must be a finite number >= 1, got {order!r}")
    if np.isnan(p_f) or p_f < 1.0:
        raise ValueError(f"internal_p must be >= 1 (or numpy.inf), got {internal_p!r}")
    return order_f, p_f


def _diag_cost(dgm: NDArray[np.float64], order: float, internal_p: float) -> NDArray[np.float64]:
    """Cost ``delta(x)^order`` of matching each point to the diagonal."""
    return ((dgm[:, 0] - dgm[:, 1]) * 2.0 ** (1.0 / internal_p - 1.0)) ** order


def _pair_cost(
    a: NDArray[np.float64], b: NDArray[np.float64], order: float, internal_p: float
) -> NDArray[np.float64]:
    """Dense ``(n, m)`` matrix of ``||a_i - b_j||_q^order``."""
    diff = np.abs(a[:, None, :] - b[None, :, :])
    if np.isinf(internal_p):
        dist = diff.max(axis=2)
    elif internal_p == 1.0:
        dist = diff.sum(axis=2)
    elif internal_p == 2.0:
        dist = np.sqrt((diff * diff).sum(axis=2))
    else:
        dist = (diff**internal_p).sum(axis=2) ** (1.0 / internal_p)
    return dist**order


def _wasserstein_power_dense(
    a: NDArray[np.float64], b: NDArray[np.float64], order: float, internal_p: float
) -> float:
    """``W_p^p`` by a dense assignment on the augmented ``(n + m)`` square matrix.

    Rows are the points of ``a`` then one diagonal copy per point of ``b``;
    columns are the points of ``b`` then one diagonal copy per point of ``a``.
    Solved by :func:`scipy.optimize.linear_sum_assignment` (exact).
    """
    from scipy.optimize import linear_sum_assignment

    n, m = len(a), len(b)
    da = _diag_cost(a, order, internal_p)
    db = _diag_cost(b, order, internal_p)
    if n == 0 or m == 0:
        return float(da.sum() + db.sum())
    big = np.inf
    cost = np.zeros((n + m, m + n))
    cost[:n, :m] = _pair_cost(a, b, order, internal_p)
    cost[:n, m:] = big
    cost[np.arange(n), m + np.arange(n)] = da
    cost[n:, :m] = big
    cost[n + np.arange(m), np.arange(m)] = db
    rows, cols = linear_sum_assignment(cost)
    return float(cost[rows, cols].sum())


_METHODS = ("sparse", "dense")
#: tuning of the sparse solver (its defaults; see grandata.measures._w2_sparse.W2Settings)
_SPARSE_SETTINGS = W2Settings()


def _check_method(method: str) -> str:
    if method not in _METHODS:
        raise ValueError(f"method must be one of {_METHODS}, got {method!r}")
    return method


def _pow2_scale(a: NDArray[np.float64], b: NDArray[np.float64]) -> float:
    """A power of two ``s`` with ``max |coordinate| * s`` in [1, 2) (1 for all-zero diagrams).

    Multiplying by a power of two is exact in binary floating point, and
    ``W_p`` is homogeneous of degree 1, so solving on ``s A, s B`` and
    dividing by ``s`` changes nothing but keeps ``cost = distance^p`` away
    from overflow and underflow for huge or tiny coordinates.
    """
    big = 0.0
    if a.size:
        big = max(big, float(np.abs(a).max()))
    if b.size:
        big = max(big, float(np.abs(b).max()))
    if big == 0.0:
        return 1.0
    return float(2.0 ** (-np.floor(np.log2(big))))


def _wasserstein_exact(
    a: NDArray[np.float64], b: NDArray[np.float64], order: float, internal_p: float, method: str
) -> float:
    """``W_p`` of validated diagrams by the chosen exact method."""
    if method == "sparse":
        info = np.zeros(7, dtype=np.int64)
        w = float(w2_distance_kernel(a, b, order, internal_p, _SPARSE_SETTINGS, info))
        if not np.isnan(w):
            return w
        # no certificate within the round limit (never seen): exact dense solve instead
    if a.shape[0] == 0 and b.shape[0] == 0:
        return 0.0
    s = _pow2_scale(a, b)
    if s != 1.0:
        a = a * s
        b = b * s
    return _wasserstein_power_dense(a, b, order, internal_p) ** (1.0 / order) / s


def wasserstein(
    dgm_a: ArrayLike,
    dgm_b: ArrayLike,
    order: float = 2.0,
    internal_p: float = np.inf,
    *,
    method: Literal["sparse", "dense"] = "sparse",
) -> float:
    """Exact Wasserstein distance between two superlevel persistence diagrams.

    Parameters
    ----------
    dgm_a, dgm_b : array_like
        ``(k, 2)`` arrays of ``(birth, death)`` with ``birth >= death`` and
        finite coordinates (essential classes as ``(b, 0)``); ``k`` may be 0.
    order : float, default 2.0
        Wasserstein order ``p >= 1`` (2 for the paper's W2B0).
    internal_p : float, default numpy.inf
        Ground metric ``L_q`` on the plane, ``q >= 1`` or ``inf`` (the paper's
        choice).
    method : {"sparse", "dense"}, default "sparse"
        Both are exact.  ``"sparse"``: successive shortest paths on a
        nearest-neighbour candidate graph, certified optimal for the full
        problem by LP duality (missing pairs are added until the
        certificate holds); ~20x faster than POT on consecutive force-network
        diagrams.  ``"dense"``: :func:`scipy.optimize.linear_sum_assignment`
        on the ``(n + m)``-square augmented cost matrix (reference).

    Returns
    -------
    float
        ``W_p(dgm_a, dgm_b)``, equal to
        ``gudhi.wasserstein.wasserstein_distance(a[:, ::-1], b[:, ::-1],
        order=p, internal_p=q)``.

    Raises
    ------
    TypeError
        If a diagram is not numeric.
    ValueError
        If a diagram has a wrong shape, a NaN/infinite coordinate or a point
        with ``birth < death``; if ``order`` or ``internal_p`` is out of range.
    """
    order_f, p_f = _check_params(order, internal_p)
    _check_method(method)
    a = _as_diagram(dgm_a, "dgm_a")
    b = _as_diagram(dgm_b, "dgm_b")
    return _wasserstein_exact(a, b, order_f, p_f, method)


def wasserstein_consecutive(
    dgms: Sequence[ArrayLike],
    order: float = 2.0,
    internal_p: float = np.inf,
    *,
    method: Literal["sparse", "dense"] = "sparse",
) -> NDArray[np.float64]:
    """Wasserstein distances between consecutive diagrams of a sequence.

    Parameters
    ----------
    dgms : sequence of array_like
        Persistence diagrams ``PD0(t)`` in time order, each as in
        :func:`wasserstein`.
    order : float, default 2.0
        Wasserstein order ``p >= 1``.
    internal_p : float, default numpy.inf
        Ground metric ``L_q``, ``q >= 1`` or ``inf``.
    method : {"sparse", "dense"}, default "sparse"
        Exact method, see :func:`wasserstein`.

    Returns
    -------
    numpy.ndarray
        float64 array of length ``len(dgms) - 1`` (empty for fewer than two
        diagrams): element ``t`` is ``W_p(dgms[t], dgms[t + 1])``.

    Notes
    -----
    Each diagram is validated once.  No matching or dual is carried from one
    pair to the next: pairs ``(t, t+1)`` and ``(t+1, t+2)`` share a diagram
    but their perturbations are independent, so the previous optimum says
    nothing about the next one; what consecutive diagrams share - most points
    have a close partner - is what the sparse solver exploits within a pair.
    The result is identical to calling :func:`wasserstein` pair by pair.

    Raises
    ------
    TypeError, ValueError
        As :func:`wasserstein`; the message names the offending diagram index.
    """
    order_f, p_f = _check_params(order, internal_p)
    _check_method(method)
    arrs = [_as_diagram(d, f"dgms[{t}]") for t, d in enumerate(dgms)]
    out = np.empty(max(len(arrs) - 1, 0), dtype=np.float64)
    for t in range(len(out)):
        out[t] = _wasserstein_exact(arrs[t], arrs[t + 1], order_f, p_f, method)
    return out
