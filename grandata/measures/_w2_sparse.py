"""Exact Wasserstein matching of persistence diagrams on a certified sparse graph.

Private kernels of :mod:`grandata.measures.optimal_transport`.

Problem
-------
Diagram ``A`` has ``n`` points, ``B`` has ``m``; ``c_ij = ||a_i - b_j||_q^p``
is the cost of matching ``a_i`` to ``b_j`` and ``D_i``, ``E_j`` the costs
of sending them to the diagonal.  The optimal partial matching is the
min-cost flow on the transshipment network

* rows ``a_i`` (supply 1), columns ``b_j`` (demand 1) and one diagonal hub
  (supply ``m - n``; the diagonal has unlimited capacity);
* arcs ``a_i -> b_j`` (cost ``c_ij``), ``a_i -> hub`` (``D_i``) and
  ``hub -> b_j`` (``E_j``).

Its LP dual is ``U_i + V_j <= c_ij``, ``U_i <= D_i``, ``V_j <= E_j``; a
primal matching and a dual satisfying these on **all** ``n m`` pairs, with
complementary slackness, prove optimality.  (A single hub replaces the
``m x n`` zero block of the usual ``(n + m)``-square assignment matrix, and
keeps the dual values of the order of the matching costs instead of the
diagonal costs, which is what makes the certificate below cheap.)

Algorithm
---------
1. Candidate graph: the ``k0 = 3`` nearest points of ``B`` for points of
   ``A`` with an obvious partner (nearest neighbour closer than 0.1 times
   the third), ``k = 8`` for the others (a sweep over ``B`` sorted by
   birth, ground metric); the hub arcs are all present.
2. Greedy start (columns cheaper on the diagonal than on any candidate arc
   are fed by the hub, rows take their cheapest arc when free), augmenting
   row reduction (Jonker & Volgenant 1987), then successive shortest paths
   (Dijkstra on reduced costs with a binary heap; rows are reached through
   their tight arcs; node potentials kept) until every row and column is
   served.  This is exact on the candidate graph and yields its duals.
3. Certificate: with ``pot`` the row potentials and ``pb`` the column
   potentials, every pair must have ``c_ij + pot_i - pb_j >= -tol``
   (``tol`` = 64 ulp of the largest cost or potential).  A row whose
   ``k``-th neighbour is farther than ``max(pb) - pot_i`` passes at once
   (non-candidates cost at least that); the others scan the columns within
   that L-infinity radius (by birth).  If every pair passes, the sparse
   optimum is the optimum of the full problem.  Else each failing row gets
   its 4 most violated pairs, is re-opened (a free row's potential only has
   to satisfy its own arcs) and the shortest paths resume from the current
   potentials; only rows whose potential went down (column potentials
   never go up) or that failed are re-checked.
4. When the first graph is clearly too sparse (its shortest paths scan more
   than ``15 (n + m)`` columns, or more than 20 % of the rows (and more than
   16) fail the first certificate: very different diagrams), the solve restarts with 6 times
   as many neighbours, up to all of ``B`` (where the certificate cannot
   fail), so the result is always exact.

The returned cost is summed from the original costs of the final matching.

Why one module of ~1,250 lines: the kernels above are one algorithm (candidate graph,
shortest paths on reduced costs, certificate, re-opening) sharing its data layout (CSR
arcs, potentials, the row/column matching) and numba's inlining across them; split, every
piece would import every other's private layout. Its tuning is one :class:`W2Settings`.
"""

from __future__ import annotations

from typing import NamedTuple

import numba as nb
import numpy as np
from numpy.typing import NDArray


class W2Settings(NamedTuple):
    """The tuning of the certified sparse solver, threaded as one value through its kernels.

    None of these changes the result (the certificate makes every answer exact); they set
    how much work the first candidate graph does before it is certified or rebuilt. The
    defaults are the measured best on consecutive force-network diagrams
    (``benchmarks/results/wasserstein.md``); see :func:`wasserstein_power_sparse`.
    """

    k: int = 8                 # nearest points of B per point of A in the first graph ...
    k0: int = 3                # ... k0 for points with an obvious partner:
    near_ratio: float = 0.1    # nearest closer than near_ratio times the k0-th
    k_back: int = 0            # nearest points of A per point of B added
    arr_steps: int = 2         # augmenting row reduction steps per row
    max_rounds: int = 200      # solve / certificate rounds before giving up
    per_row: int = 4           # pairs added per violating row
    restart_frac: float = 0.2  # restart with 6x neighbours if more rows than this fail ...
    scan_budget: int = 30      # ... or the first shortest paths scan more than this (n + m) / 2


_DEFAULT = W2Settings()

# ---------------------------------------------------------------------------
# ground costs


@nb.njit(cache=True, inline="always")
def _ground(dx: float, dy: float, q: float) -> float:
    """``L_q`` norm of ``(dx, dy)``; ``q = inf`` for L-infinity."""
    dx = abs(dx)
    dy = abs(dy)
    if q == np.inf:
        return dx if dx > dy else dy
    if q == 1.0:
        return dx + dy
    if q == 2.0:
        return np.sqrt(dx * dx + dy * dy)
    return (dx**q + dy**q) ** (1.0 / q)


@nb.njit(cache=True, inline="always")
def _powp(x: float, p: float) -> float:
    """``x ** p`` with exact fast paths for ``p`` in {1, 2}."""
    if p == 2.0:
        return x * x
    if p == 1.0:
        return x
    return x**p


@nb.njit(cache=True)
def _diag_costs(dgm: NDArray[np.float64], p: float, q: float) -> NDArray[np.float64]:
    """``(|b - d| 2^{1/q - 1})^p`` for each point ``(b, d)``."""
    f = 2.0 ** (1.0 / q - 1.0)
    out = np.empty(dgm.shape[0])
    for i in range(dgm.shape[0]):
        out[i] = _powp(abs(dgm[i, 0] - dgm[i, 1]) * f, p)
    return out


# ---------------------------------------------------------------------------
# candidate graph: k nearest neighbours by a sweep over births
# duplicates: kept: the numba kernels of this module take the same CSR arrays (indptr, indices,
# cost) one by one (numba has no struct of arrays that costs nothing); the W2 kernel module.


@nb.njit(cache=True)
def _knn_sweep(
    rows: NDArray[np.int64],
    a: NDArray[np.float64],
    bx: NDArray[np.float64],
    by: NDArray[np.float64],
    b_order: NDArray[np.int64],
    k: int,
    q: float,
    out: NDArray[np.int64],
    kth: NDArray[np.float64],
    near: NDArray[np.float64],
) -> None:
    """The ``k`` nearest points of ``B`` to ``a_i`` for ``i`` in ``rows``, by a sweep over births.

    ``bx, by`` are the births and deaths of ``B`` sorted by birth and
    ``b_order`` the permutation (``bx[t] = B[b_order[t], 0]``).  Writes the
    neighbours' indices (into ``B``) to ``out[i, :k]`` (the rest of the row
    is -1), the smallest ``L_q`` distance to ``near[i]`` and the ``k``-th
    smallest to ``kth[i]``: every point of ``B`` not in ``out[i]`` is at
    least that far from ``a_i``.  The sweep starts from the
    ``k`` points nearest in birth and scans outwards while the birth gap is
    below the current ``k``-th distance (``||x||_q >= |x_0|``).  When
    ``m < k`` the row is padded with -1 and ``kth[i] = inf``.
    """
    m = bx.shape[0]
    kk = min(k, m)
    bd = np.empty(max(kk, 1))
    bi = np.empty(max(kk, 1), dtype=np.int64)
    for s_ in range(rows.shape[0]):
        i = rows[s_]
        x = a[i, 0]
        y = a[i, 1]
        lo = 0
        hi = m
        while lo < hi:
            mid = (lo + hi) >> 1
            if bx[mid] < x:
                lo = mid + 1
            else:
                hi = mid
        l0 = min(max(lo - kk // 2, 0), m - kk)
        # seed with kk consecutive points, insertion-sorted by distance
        for s in range(kk):
            t = l0 + s
            dist = _ground(bx[t] - x, by[t] - y, q)
            u = s
            while u > 0 and bd[u - 1] > dist:
                bd[u] = bd[u - 1]
                bi[u] = bi[u - 1]
                u -= 1
            bd[u] = dist
            bi[u] = t
        worst = bd[kk - 1] if kk > 0 else np.inf
        t = l0 + kk
        while t < m and bx[t] - x < worst:
            dist = _ground(bx[t] - x, by[t] - y, q)
            if dist < worst:
                u = kk - 1
                while u > 0 and bd[u - 1] > dist:
                    bd[u] = bd[u - 1]
                    bi[u] = bi[u - 1]
                    u -= 1
                bd[u] = dist
                bi[u] = t
                worst = bd[kk - 1]
            t += 1
        t = l0 - 1
        while t >= 0 and x - bx[t] < worst:
            dist = _ground(bx[t] - x, by[t] - y, q)
            if dist < worst:
                u = kk - 1
                while u > 0 and bd[u - 1] > dist:
                    bd[u] = bd[u - 1]
                    bi[u] = bi[u - 1]
                    u -= 1
                bd[u] = dist
                bi[u] = t
                worst = bd[kk - 1]
            t -= 1
        for s in range(out.shape[1]):
            out[i, s] = b_order[bi[s]] if s < kk else -1
        kth[i] = worst if kk == k else np.inf
        near[i] = bd[0] if kk > 0 else np.inf


@nb.njit(cache=True)
def _build_csr(
    n: int,
    m: int,
    knn_ab: NDArray[np.int64],
    knn_ba: NDArray[np.int64],
    extra_i: NDArray[np.int64],
    extra_j: NDArray[np.int64],
) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Row-wise adjacency (CSR) of the union of A->B and B->A neighbours and extra edges.

    Returns ``indptr`` (``n + 1``) and ``indices`` (columns in ``0..m-1``),
    without duplicates.  Diagonal slots are implicit.
    """
    counts = np.zeros(n + 1, dtype=np.int64)
    for i in range(n):
        for s in range(knn_ab.shape[1]):
            if knn_ab[i, s] >= 0:
                counts[i + 1] += 1
    for j in range(m):
        for s in range(knn_ba.shape[1]):
            i = knn_ba[j, s]
            if i >= 0:
                counts[i + 1] += 1
    for e in range(extra_i.shape[0]):
        counts[extra_i[e] + 1] += 1
    indptr = np.cumsum(counts)
    fill = indptr[:-1].copy()
    raw = np.empty(indptr[n], dtype=np.int64)
    for i in range(n):
        for s in range(knn_ab.shape[1]):
            j = knn_ab[i, s]
            if j >= 0:
                raw[fill[i]] = j
                fill[i] += 1
    for j in range(m):
        for s in range(knn_ba.shape[1]):
            i = knn_ba[j, s]
            if i >= 0:
                raw[fill[i]] = j
                fill[i] += 1
    for e in range(extra_i.shape[0]):
        i = extra_i[e]
        raw[fill[i]] = extra_j[e]
        fill[i] += 1
    # deduplicate per row with a stamp array
    stamp = np.full(m, -1, dtype=np.int64)
    out_ptr = np.zeros(n + 1, dtype=np.int64)
    out = np.empty(indptr[n], dtype=np.int64)
    w = 0
    for i in range(n):
        for t in range(indptr[i], indptr[i + 1]):
            j = raw[t]
            if stamp[j] != i:
                stamp[j] = i
                out[w] = j
                w += 1
        out_ptr[i + 1] = w
    return out_ptr, out[:w]


# ---------------------------------------------------------------------------
# binary heap on (key, column)


@nb.njit(cache=True, inline="always")
def _heap_push(hk: NDArray[np.float64], hv: NDArray[np.int64], size: int, key: float, val: int) -> int:
    """Push ``(key, val)`` on the binary min-heap ``hk, hv`` of ``size`` entries; return the new size."""
    s = size
    while s > 0:
        parent = (s - 1) >> 1
        if hk[parent] <= key:
            break
        hk[s] = hk[parent]
        hv[s] = hv[parent]
        s = parent
    hk[s] = key
    hv[s] = val
    return size + 1


@nb.njit(cache=True, inline="always")
def _heap_pop(hk: NDArray[np.float64], hv: NDArray[np.int64], size: int) -> int:
    """Remove the root (caller reads ``hk[0], hv[0]`` first); return the new size."""
    size -= 1
    key = hk[size]
    val = hv[size]
    s = 0
    while True:
        c = 2 * s + 1
        if c >= size:
            break
        if c + 1 < size and hk[c + 1] < hk[c]:
            c += 1
        if hk[c] >= key:
            break
        hk[s] = hk[c]
        hv[s] = hv[c]
        s = c
    if size > 0:
        hk[s] = key
        hv[s] = val
    return size


# ---------------------------------------------------------------------------
# successive shortest paths on the transshipment network with one diagonal hub


_FREE = -1
_DIAG = -2


@nb.njit(cache=True)
def _edge_costs(
    a: NDArray[np.float64],
    b: NDArray[np.float64],
    indptr: NDArray[np.int64],
    indices: NDArray[np.int64],
    p: float,
    q: float,
) -> NDArray[np.float64]:
    """``c_ij = ||a_i - b_j||_q^p`` on the edges of the CSR graph."""
    out = np.empty(indices.shape[0])
    for i in range(a.shape[0]):
        for t in range(indptr[i], indptr[i + 1]):
            j = indices[t]
            out[t] = _powp(_ground(a[i, 0] - b[j, 0], a[i, 1] - b[j, 1], q), p)
    return out


@nb.njit(cache=True, inline="always")
def _row_pot(
    i: int,
    row2col: NDArray[np.int64],
    row2edge: NDArray[np.int64],
    cost: NDArray[np.float64],
    pa: NDArray[np.float64],
    pb: NDArray[np.float64],
    phub: float,
    da: NDArray[np.float64],
) -> float:
    """Potential of row ``i``: implicit (tight arc) when assigned, stored when free."""
    j = row2col[i]
    if j >= 0:
        return pb[j] - cost[row2edge[i]]
    if j == _DIAG:
        return phub - da[i]
    return pa[i]


@nb.njit(cache=True)
def _ssp(
    indptr: NDArray[np.int64],
    indices: NDArray[np.int64],
    cost: NDArray[np.float64],
    da: NDArray[np.float64],
    db: NDArray[np.float64],
    row2col: NDArray[np.int64],
    row2edge: NDArray[np.int64],
    col2row: NDArray[np.int64],
    pa: NDArray[np.float64],
    pb: NDArray[np.float64],
    hub: NDArray[np.float64],
    hub_excess: NDArray[np.int64],
    counters: NDArray[np.int64],
    scan_budget: int,
) -> int:
    """Route every excess to a deficit along shortest paths; return the number of paths.

    Returns -1 instead if more than ``scan_budget`` (>= 0) columns were
    scanned before all excesses were routed (the state is then a valid but
    incomplete pseudo-flow).

    Network: rows ``a_i`` (supply 1), columns ``b_j`` (demand 1) and the
    diagonal hub (supply ``m - n``), arcs ``a_i -> b_j`` (cost ``c_ij``, the
    CSR edges), ``a_i -> hub`` (``D_i``) and ``hub -> b_j`` (``E_j``).
    ``row2col[i]`` is the column of row ``i``, ``_DIAG`` or ``_FREE``;
    ``col2row[j]`` the row feeding column ``j``, ``_DIAG`` or ``_FREE``.
    Node potentials ``pb`` (columns), ``hub[0]`` and implicit row potentials
    (``pa`` for free rows) keep every residual arc at a non-negative reduced
    cost ``c(x, y) + p(x) - p(y)``; they must do so on entry, and do on exit.
    Dijkstra runs on columns and the hub only (a row is reached through its
    tight arc, at the distance of its column or of the hub), with a binary
    heap, pruning at the best sink distance found so far.
    """
    n = da.shape[0]
    m = db.shape[0]
    hubn = m  # node index of the hub in dist / done / heap
    dist = np.full(m + 1, np.inf)
    done = np.zeros(m + 1, dtype=np.bool_)
    pred_col = np.empty(m, dtype=np.int64)  # row index, or _DIAG for the hub
    pred_edge = np.empty(m, dtype=np.int64)
    touched = np.empty(m + 1, dtype=np.int64)
    scanned = np.empty(m + 1, dtype=np.int64)
    hcap = indices.shape[0] + 2 * (n + m) + 8
    hk = np.empty(hcap)
    hv = np.empty(hcap, dtype=np.int64)
    n_paths = 0
    scan0 = counters[0]
    src = 0
    while True:
        if scan_budget >= 0 and counters[0] - scan0 > scan_budget:
            return -1
        # next source: a free row, else the hub if it has excess
        while src < n and row2col[src] != _FREE:
            src += 1
        if src >= n and hub_excess[0] <= 0:
            break
        from_hub = src >= n
        phub = hub[0]
        n_t = 0
        n_s = 0
        size = 0
        bound = np.inf
        pred_hub = 0  # row index >= 0, or -(k + 1) for column k
        hub_is_sink = (not from_hub) and hub_excess[0] < 0
        # stack of rows to relax: (row, base distance)
        sink = -1
        if from_hub:
            dist[hubn] = 0.0
            touched[n_t] = hubn
            n_t += 1
            size = _heap_push(hk, hv, size, 0.0, hubn)
        else:
            # relax the out-arcs of the source row at distance 0
            i = src
            pot = pa[i]
            for t in range(indptr[i], indptr[i + 1]):
                j = indices[t]
                nd = cost[t] + pot - pb[j]
                if nd < dist[j] and nd < bound:
                    if dist[j] == np.inf:
                        touched[n_t] = j
                        n_t += 1
                    dist[j] = nd
                    pred_col[j] = i
                    pred_edge[j] = t
                    size = _heap_push(hk, hv, size, nd, j)
                    if col2row[j] == _FREE:
                        bound = nd
            nd = da[i] + pot - phub
            if nd < dist[hubn] and nd < bound:
                if dist[hubn] == np.inf:
                    touched[n_t] = hubn
                    n_t += 1
                dist[hubn] = nd
                pred_hub = i
                size = _heap_push(hk, hv, size, nd, hubn)
                if hub_is_sink:
                    bound = nd
        while True:
            x = -1
            key = 0.0
            while size > 0:
                key = hk[0]
                xx = hv[0]
                size = _heap_pop(hk, hv, size)
                if not done[xx] and key == dist[xx]:
                    x = xx
                    break
            if x < 0:
                raise RuntimeError("W2 sparse solver: no augmenting path")
            if x < m:
                if col2row[x] == _FREE:
                    sink = x
                    break
            elif hub_is_sink:
                sink = x
                break
            done[x] = True
            scanned[n_s] = x
            n_s += 1
            counters[0] += 1
            if x == hubn:
                counters[1] += 1
            # rows reached at distance `key`, and the hub's own arcs
            if x < m:
                r = col2row[x]
                if r == _DIAG:
                    # reverse arc b_x -> hub (cancel the diagonal feed)
                    if not done[hubn]:
                        nd = key - db[x] + pb[x] - phub
                        if nd < dist[hubn] and nd < bound:
                            if dist[hubn] == np.inf:
                                touched[n_t] = hubn
                                n_t += 1
                            dist[hubn] = nd
                            pred_hub = -(x + 1)
                            size = _heap_push(hk, hv, size, nd, hubn)
                            if hub_is_sink:
                                bound = nd
                    r_lo = 0
                    r_hi = 0
                else:
                    r_lo = r
                    r_hi = r + 1
            else:
                # forward arcs hub -> b_k: free columns first, for a tight bound
                for k in range(m):
                    if col2row[k] == _FREE:
                        nd = key + db[k] + phub - pb[k]
                        if nd < dist[k] and nd < bound:
                            if dist[k] == np.inf:
                                touched[n_t] = k
                                n_t += 1
                            dist[k] = nd
                            pred_col[k] = _DIAG
                            pred_edge[k] = -1
                            size = _heap_push(hk, hv, size, nd, k)
                            bound = nd
                for k in range(m):
                    if done[k] or col2row[k] == _DIAG or col2row[k] == _FREE:
                        continue
                    nd = key + db[k] + phub - pb[k]
                    if nd < dist[k] and nd < bound:
                        if dist[k] == np.inf:
                            touched[n_t] = k
                            n_t += 1
                        dist[k] = nd
                        pred_col[k] = _DIAG
                        pred_edge[k] = -1
                        size = _heap_push(hk, hv, size, nd, k)
                        if col2row[k] == _FREE:
                            bound = nd
                # diagonal rows are reached from the hub by tight reverse arcs
                r_lo = 0
                r_hi = n
            for i in range(r_lo, r_hi):
                if x == hubn and row2col[i] != _DIAG:
                    continue
                pot = _row_pot(i, row2col, row2edge, cost, pa, pb, phub, da)
                own = row2edge[i]
                for t in range(indptr[i], indptr[i + 1]):
                    if t == own:
                        continue
                    j = indices[t]
                    if done[j]:
                        continue
                    nd = key + cost[t] + pot - pb[j]
                    if nd < dist[j] and nd < bound:
                        if dist[j] == np.inf:
                            touched[n_t] = j
                            n_t += 1
                        dist[j] = nd
                        pred_col[j] = i
                        pred_edge[j] = t
                        size = _heap_push(hk, hv, size, nd, j)
                        if col2row[j] == _FREE:
                            bound = nd
                if row2col[i] != _DIAG and not done[hubn]:
                    nd = key + da[i] + pot - phub
                    if nd < dist[hubn] and nd < bound:
                        if dist[hubn] == np.inf:
                            touched[n_t] = hubn
                            n_t += 1
                        dist[hubn] = nd
                        pred_hub = i
                        size = _heap_push(hk, hv, size, nd, hubn)
                        if hub_is_sink:
                            bound = nd
        dsink = dist[sink]
        # potentials of the finished nodes (rows follow implicitly)
        for s in range(n_s):
            x = scanned[s]
            if x < m:
                pb[x] += dist[x] - dsink
            else:
                hub[0] += dist[x] - dsink
        if not from_hub:
            pa[src] -= dsink
        # flip the path, walking back from the sink
        node = sink
        if sink == hubn:
            hub_excess[0] += 1
        while True:
            if node < m:
                j = node
                pr = pred_col[j]
                if pr == _DIAG:
                    col2row[j] = _DIAG
                    node = hubn
                    continue
                i = pr
                old = row2col[i]
                col2row[j] = i
                row2col[i] = j
                row2edge[i] = pred_edge[j]
                if i == src:
                    break
                node = old if old >= 0 else hubn
            else:
                if from_hub:
                    hub_excess[0] -= 1
                    break
                ph = pred_hub
                if ph >= 0:
                    i = ph
                    old = row2col[i]
                    row2col[i] = _DIAG
                    row2edge[i] = -1
                    if i == src:
                        break
                    node = old
                else:
                    node = -ph - 1
        for s in range(n_t):
            x = touched[s]
            dist[x] = np.inf
            done[x] = False
        n_paths += 1
    return n_paths


@nb.njit(cache=True)
def _greedy_start(
    indptr: NDArray[np.int64],
    indices: NDArray[np.int64],
    cost: NDArray[np.float64],
    da: NDArray[np.float64],
    db: NDArray[np.float64],
    row2col: NDArray[np.int64],
    row2edge: NDArray[np.int64],
    col2row: NDArray[np.int64],
    pa: NDArray[np.float64],
    pb: NDArray[np.float64],
    hub_excess: NDArray[np.int64],
) -> None:
    """Initial pseudo-flow and potentials (hub potential 0).

    A column whose diagonal cost ``E_j`` is below all its candidate arcs is
    fed by the hub (``pb_j = E_j``, which keeps every arc into it feasible);
    then each row takes its cheapest arc (reduced by ``pb``): the hub, or a
    column that is still free.  Rows left free get ``pa = -min`` reduced
    cost, so all their arcs are feasible.
    """
    n = da.shape[0]
    m = db.shape[0]
    cmin = np.full(m, np.inf)
    for t in range(indices.shape[0]):
        j = indices[t]
        if cost[t] < cmin[j]:
            cmin[j] = cost[t]
    for j in range(m):
        if db[j] < cmin[j]:
            col2row[j] = _DIAG
            pb[j] = db[j]
            hub_excess[0] -= 1
    for i in range(n):
        best = da[i]
        bt = -1
        for t in range(indptr[i], indptr[i + 1]):
            h = cost[t] - pb[indices[t]]
            if h < best:
                best = h
                bt = t
        if bt < 0:
            row2col[i] = _DIAG
            hub_excess[0] += 1
            continue
        j = indices[bt]
        if col2row[j] == _FREE:
            col2row[j] = i
            row2col[i] = j
            row2edge[i] = bt
        else:
            pa[i] = -best


@nb.njit(cache=True)
def _row_reduction(
    indptr: NDArray[np.int64],
    indices: NDArray[np.int64],
    cost: NDArray[np.float64],
    da: NDArray[np.float64],
    row2col: NDArray[np.int64],
    row2edge: NDArray[np.int64],
    col2row: NDArray[np.int64],
    pa: NDArray[np.float64],
    pb: NDArray[np.float64],
    hub: NDArray[np.float64],
    max_steps: int,
) -> None:
    """Augmenting row reduction (Jonker & Volgenant 1987) for the free rows.

    A free row takes the column of its smallest reduced cost ``u1``; that
    column's potential drops by ``u2 - u1`` (``u2``: second smallest), so
    the row's other arcs stay feasible, and the row that held the column
    is freed and goes on the same way.  Column potentials only decrease;
    rows whose best arc is the diagonal hub, or a column fed by the hub,
    are left to the shortest-path phase.  At most ``max_steps`` steps.
    """
    n = da.shape[0]
    phub = hub[0]
    steps = 0
    for r in range(n):
        i = r
        while row2col[i] == _FREE and steps < max_steps:
            steps += 1
            u1 = da[i] - phub
            u2 = np.inf
            t1 = -1
            t2 = -1
            for t in range(indptr[i], indptr[i + 1]):
                h = cost[t] - pb[indices[t]]
                if h < u2:
                    if h < u1:
                        u2 = u1
                        t2 = t1
                        u1 = h
                        t1 = t
                    else:
                        u2 = h
                        t2 = t
            if t1 < 0:
                break  # the hub is the best arc
            j1 = indices[t1]
            i0 = col2row[j1]
            if i0 == _DIAG:
                break
            if u1 < u2:
                pb[j1] -= u2 - u1
            elif i0 >= 0 and t2 >= 0 and col2row[indices[t2]] == _FREE:
                # tie: take the free second column instead
                t1 = t2
                j1 = indices[t1]
                i0 = _FREE
            if i0 >= 0:
                # the displaced row keeps its current (implicit) potential, stored explicitly
                pa[i0] = pb[j1] + (u2 - u1 if u1 < u2 else 0.0) - cost[row2edge[i0]]
                row2col[i0] = _FREE
                row2edge[i0] = -1
            col2row[j1] = i
            row2col[i] = j1
            row2edge[i] = t1
            if i0 >= 0 and u1 < u2:
                i = i0
            else:
                break


# ---------------------------------------------------------------------------
# certificate


@nb.njit(cache=True)
def _row_potentials(
    row2col: NDArray[np.int64],
    row2edge: NDArray[np.int64],
    cost: NDArray[np.float64],
    pa: NDArray[np.float64],
    pb: NDArray[np.float64],
    phub: float,
    da: NDArray[np.float64],
) -> NDArray[np.float64]:
    """Potentials of all rows."""
    n = da.shape[0]
    out = np.empty(n)
    for i in range(n):
        out[i] = _row_pot(i, row2col, row2edge, cost, pa, pb, phub, da)
    return out


@nb.njit(cache=True)
def _certify(
    rows: NDArray[np.int64],
    a: NDArray[np.float64],
    bx: NDArray[np.float64],
    by: NDArray[np.float64],
    b_order: NDArray[np.int64],
    kth: NDArray[np.float64],
    pot_a: NDArray[np.float64],
    pb: NDArray[np.float64],
    p: float,
    q: float,
    tol: float,
    per_row: int,
    out_i: NDArray[np.int64],
    out_j: NDArray[np.int64],
    n_out: NDArray[np.int64],
) -> int:
    """Check ``c_ij + pot_a[i] - pb[j] >= -tol`` for rows ``i`` in ``rows`` and all columns ``j``.

    Returns the number of violating pairs.  For each violating row, its
    ``per_row`` most violated pairs (smallest reduced cost) are written to
    ``out_i``, ``out_j`` (``n_out[0]`` of them; ``out_i`` must hold
    ``per_row * len(rows)``).  A violation needs ``c_ij < R_i = max(pb) -
    pot_a[i] - tol``.  Non-candidate columns of row ``i`` have ``c_ij >=
    kth[i]^p`` (they are not among its nearest neighbours), so a row with
    ``kth[i]^p >= R_i`` passes at once; otherwise the columns whose birth is
    within ``R_i^{1/p}`` of ``a_i``'s (``c_ij >= |birth gap|^p`` for any
    ``L_q``) are checked one by one.
    """
    m = bx.shape[0]
    gmax = -np.inf
    for j in range(m):
        if pb[j] > gmax:
            gmax = pb[j]
    inv_p = 1.0 / p
    nviol = 0
    w = 0
    best_rc = np.empty(per_row)
    best_j = np.empty(per_row, dtype=np.int64)
    for s in range(rows.shape[0]):
        i = rows[s]
        pi = pot_a[i] + tol
        room = gmax - pi
        if room <= 0.0 or _powp(kth[i], p) >= room:
            continue
        x = a[i, 0]
        y = a[i, 1]
        r = room**inv_p
        lo = 0
        hi = m
        xlo = x - r
        while lo < hi:
            mid = (lo + hi) >> 1
            if bx[mid] < xlo:
                lo = mid + 1
            else:
                hi = mid
        xhi = x + r
        cnt = 0
        for t in range(lo, m):
            if bx[t] > xhi:
                break
            if abs(by[t] - y) >= r:
                continue
            j = b_order[t]
            rc = _powp(_ground(bx[t] - x, by[t] - y, q), p) + pi - pb[j]
            if rc < 0.0:
                nviol += 1
                if cnt < per_row or rc < best_rc[per_row - 1]:
                    u = cnt if cnt < per_row else per_row - 1
                    while u > 0 and best_rc[u - 1] > rc:
                        best_rc[u] = best_rc[u - 1]
                        best_j[u] = best_j[u - 1]
                        u -= 1
                    best_rc[u] = rc
                    best_j[u] = j
                    if cnt < per_row:
                        cnt += 1
        for u in range(cnt):
            out_i[w] = i
            out_j[w] = best_j[u]
            w += 1
    n_out[0] = w
    return nviol


@nb.njit(cache=True)
def _reopen_rows(
    rows: NDArray[np.int64],
    indptr: NDArray[np.int64],
    indices: NDArray[np.int64],
    cost: NDArray[np.float64],
    da: NDArray[np.float64],
    row2col: NDArray[np.int64],
    row2edge: NDArray[np.int64],
    col2row: NDArray[np.int64],
    pa: NDArray[np.float64],
    pb: NDArray[np.float64],
    hub: NDArray[np.float64],
    hub_excess: NDArray[np.int64],
) -> None:
    """Free the given rows and give them potentials that make all their arcs feasible.

    Used after new arcs were added: a free row has no incoming residual
    arc, so its potential only has to satisfy ``pa >= p(y) - c(a, y)`` on
    its out-arcs.  Its former column becomes a deficit (or the hub loses
    one unit of inflow).
    """
    phub = hub[0]
    for s in range(rows.shape[0]):
        i = rows[s]
        j = row2col[i]
        if j == _FREE:
            continue
        if j >= 0:
            col2row[j] = _FREE
        else:
            hub_excess[0] -= 1
        row2col[i] = _FREE
        row2edge[i] = -1
        best = phub - da[i]
        for t in range(indptr[i], indptr[i + 1]):
            val = pb[indices[t]] - cost[t]
            if val > best:
                best = val
        pa[i] = best


@nb.njit(cache=True)
def _remap_edges(
    indptr: NDArray[np.int64],
    indices: NDArray[np.int64],
    row2col: NDArray[np.int64],
    row2edge: NDArray[np.int64],
) -> None:
    """Recompute ``row2edge`` (edge index of each matched arc) for a new CSR graph."""
    for i in range(row2col.shape[0]):
        j = row2col[i]
        row2edge[i] = -1
        if j >= 0:
            for t in range(indptr[i], indptr[i + 1]):
                if indices[t] == j:
                    row2edge[i] = t
                    break


@nb.njit(cache=True)
def _matching_cost(
    a: NDArray[np.float64],
    b: NDArray[np.float64],
    da: NDArray[np.float64],
    db: NDArray[np.float64],
    row2col: NDArray[np.int64],
    p: float,
    q: float,
) -> float:
    """Total original cost of a complete matching (``row2col`` with ``_DIAG`` for the diagonal)."""
    m = b.shape[0]
    used = np.zeros(m, dtype=np.bool_)
    total = 0.0
    for i in range(a.shape[0]):
        j = row2col[i]
        if j >= 0:
            used[j] = True
            total += _powp(_ground(a[i, 0] - b[j, 0], a[i, 1] - b[j, 1], q), p)
        else:
            total += da[i]
    for j in range(m):
        if not used[j]:
            total += db[j]
    return total


# ---------------------------------------------------------------------------
# driver


class _NotCertified(RuntimeError):
    """The sparse solve could not be certified within the round limit (caller falls back)."""


@nb.njit(cache=True)
def _w2_attempt(
    a: NDArray[np.float64],
    b: NDArray[np.float64],
    da: NDArray[np.float64],
    db: NDArray[np.float64],
    bx: NDArray[np.float64],
    by: NDArray[np.float64],
    ob: NDArray[np.int64],
    p: float,
    q: float,
    settings: W2Settings,
    row2col: NDArray[np.int64],
    info: NDArray[np.int64],
) -> int:
    """One certified sparse solve with a given candidate graph; see :func:`_w2_power_kernel`.

    Returns 0 when certified (``row2col`` then holds an optimal matching),
    1 when the first round's shortest paths scanned more than ``scan_budget
    * (n + m) / 2`` columns or its certificate found more than
    ``restart_frac * n`` (and more than 16) violating rows (the graph is too sparse for these diagrams: the caller
    restarts with more neighbours rather than patch it pair by pair),
    2 when ``max_rounds`` rounds were not enough.  ``info`` accumulates
    ``rounds, edges, violations, paths, scanned columns, hub scans``.
    """
    k, k0, near_ratio, k_back, arr_steps, max_rounds, per_row, restart_frac, scan_budget = settings
    n = a.shape[0]
    m = b.shape[0]
    # candidates: k0 nearest neighbours; k for rows whose nearest neighbour is not
    # clearly closer than the k0-th (those are the rows whose match may lie further)
    knn_ab = np.empty((n, max(k, k0)), dtype=np.int64)
    kth = np.empty(n)
    near = np.empty(n)
    _knn_sweep(np.arange(n), a, bx, by, ob, min(k0, k), q, knn_ab, kth, near)
    if k > k0:
        hard = np.nonzero(near > near_ratio * kth)[0]
        _knn_sweep(hard, a, bx, by, ob, k, q, knn_ab, kth, near)
    knn_ba = np.empty((m, k_back), dtype=np.int64)
    if k_back > 0:
        oa = np.argsort(a[:, 0], kind="mergesort")
        ax = np.empty(n)
        ay = np.empty(n)
        for t in range(n):
            ax[t] = a[oa[t], 0]
            ay[t] = a[oa[t], 1]
        _knn_sweep(np.arange(m), b, ax, ay, oa, k_back, q, knn_ba, np.empty(m), np.empty(m))
    extra_i = np.empty(0, dtype=np.int64)
    extra_j = np.empty(0, dtype=np.int64)
    row2col[:] = _FREE
    row2edge = np.full(n, -1, dtype=np.int64)
    col2row = np.full(m, _FREE, dtype=np.int64)
    pa = np.zeros(n)
    pb = np.zeros(m)
    hub = np.zeros(1)
    hub_excess = np.array([m - n], dtype=np.int64)
    out_i = np.empty(per_row * n, dtype=np.int64)
    out_j = np.empty(per_row * n, dtype=np.int64)
    n_out = np.zeros(1, dtype=np.int64)
    rows = np.arange(n)
    pot_prev = np.empty(n)
    counters = np.zeros(2, dtype=np.int64)
    eps = np.finfo(np.float64).eps
    rounds = 0
    status = 2
    while rounds < max_rounds:
        rounds += 1
        indptr, indices = _build_csr(n, m, knn_ab, knn_ba, extra_i, extra_j)
        info[1] = indices.shape[0]
        cost = _edge_costs(a, b, indptr, indices, p, q)
        violated = np.unique(out_i[: n_out[0]])
        if rounds == 1:
            _greedy_start(indptr, indices, cost, da, db, row2col, row2edge, col2row, pa, pb,
                          hub_excess)
            if arr_steps > 0:
                _row_reduction(indptr, indices, cost, da, row2col, row2edge, col2row, pa, pb,
                               hub, arr_steps * n)
        else:
            _remap_edges(indptr, indices, row2col, row2edge)
            _reopen_rows(violated, indptr, indices, cost, da, row2col, row2edge, col2row,
                         pa, pb, hub, hub_excess)
        budget = scan_budget * (n + m) // 2 if (rounds == 1 and scan_budget >= 0) else -1
        n_paths = _ssp(indptr, indices, cost, da, db, row2col, row2edge, col2row,
                       pa, pb, hub, hub_excess, counters, budget)
        if n_paths < 0:
            status = 1
            break
        info[3] += n_paths
        pot_a = _row_potentials(row2col, row2edge, cost, pa, pb, hub[0], da)
        if rounds > 1:
            # column potentials never increase: only rows whose potential went down can
            # fail, and the rows that failed last time (only their worst pairs were added)
            recheck = pot_a < pot_prev
            recheck[violated] = True
            rows = np.nonzero(recheck)[0]
        scale = max(da.max(), db.max(), np.abs(pb).max(), np.abs(pot_a).max(), abs(hub[0]))
        tol = 64.0 * eps * max(scale, 1e-300)
        nviol = _certify(rows, a, bx, by, ob, kth, pot_a, pb, p, q, tol, per_row,
                         out_i, out_j, n_out)
        info[2] += nviol
        if nviol == 0:
            status = 0
            break
        n_bad = np.unique(out_i[: n_out[0]]).shape[0]
        if rounds == 1 and n_bad > restart_frac * n and n_bad > 16:
            status = 1
            break
        pot_prev[:] = pot_a
        extra_i = np.concatenate((extra_i, out_i[: n_out[0]]))
        extra_j = np.concatenate((extra_j, out_j[: n_out[0]]))
    info[0] += rounds
    info[4] += counters[0]
    info[5] += counters[1]
    return status


@nb.njit(cache=True)
def _w2_power_kernel(
    a: NDArray[np.float64],
    b: NDArray[np.float64],
    p: float,
    q: float,
    settings: W2Settings,
    info: NDArray[np.int64],
) -> float:
    """Certified sparse solve of ``W_p^p(A, B)`` for non-empty ``A`` and ``B``.

    Tries the candidate graph of ``k`` (``k0`` for points with an obvious
    partner) nearest neighbours; when its first certificate fails on many
    rows, restarts with 6 times as many neighbours for every point (up to all
    of ``B``, where the certificate cannot fail).  Returns the optimal cost,
    or NaN when some attempt ran out of rounds.  ``info`` receives
    ``rounds, edges, violations, paths, scanned columns, hub scans,
    restarts``.
    """
    n = a.shape[0]
    m = b.shape[0]
    da = _diag_costs(a, p, q)
    db = _diag_costs(b, p, q)
    ob = np.argsort(b[:, 0], kind="mergesort")
    bx = np.empty(m)
    by = np.empty(m)
    for t in range(m):
        bx[t] = b[ob[t], 0]
        by[t] = b[ob[t], 1]
    row2col = np.empty(n, dtype=np.int64)
    st = settings
    kk = st.k
    kk0 = st.k0
    while True:
        # the scan budget only guards the first, cheap graph
        budget = st.scan_budget if kk == st.k else -1
        attempt = W2Settings(kk, kk0, st.near_ratio, st.k_back, st.arr_steps, st.max_rounds,
                             st.per_row, st.restart_frac, budget)
        status = _w2_attempt(a, b, da, db, bx, by, ob, p, q, attempt, row2col, info)
        if status != 1 or kk >= m:
            break
        kk = min(6 * kk, m)
        kk0 = kk
        info[6] += 1
    if status != 0 and not (status == 1 and kk >= m):
        return np.nan
    if status == 1:
        # complete graph: kth = inf for every row, so this attempt cannot fail
        last = W2Settings(m, m, st.near_ratio, 0, st.arr_steps, st.max_rounds, st.per_row,
                          2.0, -1)
        status = _w2_attempt(a, b, da, db, bx, by, ob, p, q, last, row2col, info)
        if status != 0:
            return np.nan
    return _matching_cost(a, b, da, db, row2col, p, q)


@nb.njit(cache=True)
def w2_distance_kernel(
    a: NDArray[np.float64],
    b: NDArray[np.float64],
    p: float,
    q: float,
    settings: W2Settings,
    info: NDArray[np.int64],
) -> float:
    """``W_p(A, B)`` of validated diagrams (either may be empty); NaN if not certified.

    Both diagrams are first multiplied by the power of two ``s`` that brings
    their largest coordinate into [1, 2): exact in binary floating point,
    and ``W_p(sA, sB) = s W_p(A, B)``, so costs ``distance^p`` can neither
    overflow nor underflow for huge or tiny coordinates.
    """
    n = a.shape[0]
    m = b.shape[0]
    big = 0.0
    for i in range(n):
        big = max(big, abs(a[i, 0]), abs(a[i, 1]))
    for j in range(m):
        big = max(big, abs(b[j, 0]), abs(b[j, 1]))
    if big == 0.0:
        return 0.0
    s = 2.0 ** (-np.floor(np.log2(big)))
    sa = a * s
    sb = b * s
    if n == 0 or m == 0:
        power = _diag_costs(sa, p, q).sum() + _diag_costs(sb, p, q).sum()
    else:
        if m > n:
            # W is symmetric; with rows >= columns the diagonal hub is a sink, not a source
            sa, sb = sb, sa
        power = _w2_power_kernel(sa, sb, p, q, settings, info)
    return power ** (1.0 / p) / s


def wasserstein_power_sparse(
    a: NDArray[np.float64],
    b: NDArray[np.float64],
    order: float,
    internal_p: float,
    k: int = _DEFAULT.k,
    k0: int = _DEFAULT.k0,
    near_ratio: float = _DEFAULT.near_ratio,
    k_back: int | None = _DEFAULT.k_back,
    arr_steps: int = _DEFAULT.arr_steps,
    max_rounds: int = _DEFAULT.max_rounds,
    per_row: int = _DEFAULT.per_row,
    restart_frac: float = _DEFAULT.restart_frac,
    scan_budget: int = _DEFAULT.scan_budget,
    stats: dict | None = None,
) -> float:
    """``W_p^p(A, B)`` exactly, by a certified sparse transshipment.

    Parameters
    ----------
    a, b : numpy.ndarray
        Validated, C-contiguous ``(n, 2)`` and ``(m, 2)`` float64 diagrams.
    order, internal_p : float
        Wasserstein order ``p`` and ground metric ``L_q``.
    k : int, default 8
        Nearest points of ``B`` per point of ``A`` in the first candidate graph...
    k0, near_ratio : int and float, default 3 and 0.1
        ... except for the points whose nearest neighbour is closer than
        ``near_ratio`` times their ``k0``-th: they keep ``k0`` (in quiet
        frames most points have one obvious partner).
    k_back : int or None, default 0
        Nearest points of ``A`` per point of ``B`` added to it (``None``: ``k``).
    arr_steps : int, default 2
        Budget of augmenting-row-reduction steps, per row, before the
        shortest paths.
    max_rounds : int, default 200
        Solve / certificate rounds before giving up.
    per_row : int, default 4
        Pairs added per violating row after a failed certificate (its most
        violated ones).
    restart_frac, scan_budget : float and int, default 0.2 and 30
        If the first round's shortest paths scan more than ``scan_budget *
        (n + m) / 2`` columns, or its certificate fails on more than
        ``restart_frac * n`` rows (and more than 16), restart with 6 times as many neighbours for all points
        (very different diagrams: patching a too sparse graph pair by pair
        costs more).
    stats : dict, optional
        If given, filled with ``rounds`` (solve + certificate rounds),
        ``edges``, ``violations`` (pairs added by failed certificates),
        ``paths`` (augmenting paths), ``scanned`` and ``hub_scans``
        (Dijkstra work).

    Returns
    -------
    float
        The optimal total cost ``W_p^p``, summed from the original costs of
        the optimal matching.

    Raises
    ------
    _NotCertified
        If no certificate was reached within ``max_rounds`` rounds.
    """
    n, m = a.shape[0], b.shape[0]
    if n == 0 or m == 0:
        return float(_diag_costs(a, order, internal_p).sum()
                     + _diag_costs(b, order, internal_p).sum())
    if k_back is None:
        k_back = k
    if m > n:
        a, b = b, a  # rows >= columns: the diagonal hub is then a sink (W is symmetric)
    info = np.zeros(7, dtype=np.int64)
    settings = W2Settings(int(k), int(k0), float(near_ratio), int(k_back), int(arr_steps),
                          int(max_rounds), int(per_row), float(restart_frac), int(scan_budget))
    power = _w2_power_kernel(a, b, float(order), float(internal_p), settings, info)
    if stats is not None:
        stats.update(rounds=int(info[0]), edges=int(info[1]), violations=int(info[2]),
                     paths=int(info[3]), scanned=int(info[4]), hub_scans=int(info[5]),
                     restarts=int(info[6]))
    if np.isnan(power):
        raise _NotCertified(f"no certificate after {max_rounds} rounds")
    return float(power)
