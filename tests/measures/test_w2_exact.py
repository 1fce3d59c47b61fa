"""Tests of the exact W2 distance between PD0 diagrams (grandata.measures.optimal_transport).

The reference is POT through ``gudhi.wasserstein.wasserstein_distance(order,
internal_p)`` on ``(death, birth)``-flipped diagrams (gudhi assumes points
above the diagonal), plus hand-computed cases and a brute-force enumeration
of partial matchings on tiny diagrams.  Diagrams come from synthetic force
networks whose PD0 (an independent union-find) is first checked against a
gudhi SimplexTree.  Over 500 pairs are compared with POT at 1e-9 relative.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest

gudhi = pytest.importorskip("gudhi")
gw = pytest.importorskip("gudhi.wasserstein")

from grandata.measures import _w2_sparse  # noqa: E402
from grandata.measures._w2_synthetic import (  # noqa: E402
    diagram_sequence,
    pd0_superlevel,
    perturb_network,
    synthetic_network,
)
from grandata.measures.optimal_transport import wasserstein, wasserstein_consecutive  # noqa: E402

RTOL = 1e-9


def pot_w(a: np.ndarray, b: np.ndarray, order: float = 2.0, internal_p: float = np.inf) -> float:
    """POT / gudhi reference on (d, b)-flipped diagrams."""
    a = np.asarray(a, float).reshape(-1, 2)
    b = np.asarray(b, float).reshape(-1, 2)
    return float(
        gw.wasserstein_distance(a[:, ::-1], b[:, ::-1], order=order, internal_p=internal_p)
    )


def assert_close(ours: float, ref: float, what: str = "") -> None:
    scale = max(abs(ref), 1e-300)
    assert abs(ours - ref) <= RTOL * scale or (ref == 0.0 and ours == 0.0), (
        f"{what}: ours {ours!r} vs reference {ref!r} (rel {abs(ours - ref) / scale:.3g})"
    )


def brute_force_w(a: np.ndarray, b: np.ndarray, order: float = 2.0) -> float:
    """Min over all partial matchings (tiny diagrams only), L-infinity ground metric."""
    n, m = len(a), len(b)
    da = ((a[:, 0] - a[:, 1]) / 2) ** order
    db = ((b[:, 0] - b[:, 1]) / 2) ** order
    best = np.inf
    # assign each point of a to a distinct point of b or to the diagonal (-1)
    for assign in itertools.product(range(-1, m), repeat=n):
        used = [j for j in assign if j >= 0]
        if len(used) != len(set(used)):
            continue
        cost = 0.0
        for i, j in enumerate(assign):
            cost += da[i] if j < 0 else np.max(np.abs(a[i] - b[j])) ** order
        cost += sum(db[j] for j in range(m) if j not in used)
        best = min(best, cost)
    return best ** (1 / order)


def random_diagram(rng: np.random.Generator, k: int, scale: float = 1.0) -> np.ndarray:
    x = rng.exponential(scale, size=(k, 2))
    x.sort(axis=1)
    return np.ascontiguousarray(x[:, ::-1])


# ---------------------------------------------------------------------------
# the synthetic diagrams are realistic PD0s: check the generator against gudhi


def gudhi_pd0(i, j, w, n_nodes) -> np.ndarray:
    """PD0 of the superlevel filtration via gudhi (lower-star on negated weights)."""
    st = gudhi.SimplexTree()
    top = np.full(n_nodes, -np.inf)
    np.maximum.at(top, i, w)
    np.maximum.at(top, j, w)
    for v in np.flatnonzero(np.isfinite(top)):
        st.insert([int(v)], -top[v])
    for a, b, x in zip(i.tolist(), j.tolist(), w.tolist()):
        st.insert([a, b], -x)
    st.compute_persistence(persistence_dim_max=False)
    p = -st.persistence_intervals_in_dimension(0)
    p[~np.isfinite(p[:, 1]), 1] = 0.0  # essential classes die at 0
    return p[p[:, 0] != p[:, 1]]


def sorted_rows(x: np.ndarray) -> np.ndarray:
    return x[np.lexsort((x[:, 1], x[:, 0]))]


@pytest.mark.parametrize("seed,cpd", [(0, 1.76), (1, 1.76), (2, 1.0)])
def test_synthetic_pd0_matches_gudhi(seed: int, cpd: float) -> None:
    net = synthetic_network(n_side=50, contacts_per_disk=cpd, rng=seed)
    ours = pd0_superlevel(net.i, net.j, net.w, net.n_nodes)
    ref = gudhi_pd0(net.i, net.j, net.w, net.n_nodes)
    np.testing.assert_array_equal(sorted_rows(ours), sorted_rows(ref))
    assert (ours[:, 0] > ours[:, 1]).all()
    if cpd == 1.76:
        # the paper-scale network: 2,500 disks, 4,400 contacts, ~700 finite points
        assert len(net.w) == 4400
        assert 600 <= len(ours) <= 800
    nxt = perturb_network(net, rng=seed + 10)
    np.testing.assert_array_equal(
        sorted_rows(pd0_superlevel(nxt.i, nxt.j, nxt.w, nxt.n_nodes)),
        sorted_rows(gudhi_pd0(nxt.i, nxt.j, nxt.w, nxt.n_nodes)),
    )


# ---------------------------------------------------------------------------
# hand-computed and brute-force cases


def test_hand_computed_single_points() -> None:
    a = np.array([[3.0, 1.0]])
    b = np.array([[2.5, 1.2]])
    # matched: max(0.5, 0.2)^2 = 0.25; both to the diagonal: 1^2 + 0.65^2 = 1.4225
    assert wasserstein(a, b) == pytest.approx(0.5, rel=1e-15)
    far = np.array([[30.0, 29.0]])
    # to the diagonal: 1 + 0.25 = 1.25 < 27^2
    assert wasserstein(a, far) == pytest.approx(np.sqrt(1.25), rel=1e-15)
    # W1 with L-infinity: min(0.5, 1 + 0.65)
    assert wasserstein(a, b, order=1) == pytest.approx(0.5, rel=1e-15)


def test_empty_diagrams() -> None:
    e = np.empty((0, 2))
    a = np.array([[3.0, 1.0], [5.0, 0.0]])
    assert wasserstein(e, e) == 0.0
    assert wasserstein([], []) == 0.0
    expected = np.sqrt(1.0**2 + 2.5**2)  # half-persistences 1 and 2.5
    assert wasserstein(a, e) == pytest.approx(expected, rel=1e-15)
    assert wasserstein(e, a) == pytest.approx(expected, rel=1e-15)
    assert_close(wasserstein(a, e), pot_w(a, e))


def test_identical_diagrams_are_at_distance_zero() -> None:
    dgms = diagram_sequence(2, n_side=30, rng=3)
    a = dgms[0]
    assert wasserstein(a, a.copy()) == 0.0
    dup = np.repeat(a[:50], 3, axis=0)
    assert wasserstein(dup, dup[::-1].copy()) == 0.0
    # identical points are not cancelled: a diagram and a copy with one point removed
    assert_close(wasserstein(a, a[1:]), pot_w(a, a[1:]))


def test_brute_force_tiny() -> None:
    rng = np.random.default_rng(11)
    for _ in range(40):
        n, m = rng.integers(0, 5, size=2)
        a = np.round(random_diagram(rng, n), 1)  # rounding makes ties
        b = np.round(random_diagram(rng, m), 1)
        ref = brute_force_w(a, b)
        assert_close(wasserstein(a, b), ref, f"brute force n={n} m={m}")
        assert_close(wasserstein(a, b, method="dense"), ref, "dense vs brute force")


# ---------------------------------------------------------------------------
# >= 500 pairs against POT


def _sequences():
    """Consecutive PD0 pairs of synthetic force networks, varied sizes and dynamics."""
    specs = [
        # n_side, contacts/disk, noise, broken, made, frames, seed
        (12, 1.76, 0.02, 2, 2, 31, 1),
        (16, 1.76, 0.03, 3, 3, 31, 2),
        (20, 1.76, 0.01, 1, 1, 31, 3),
        (20, 1.0, 0.05, 10, 10, 31, 4),  # fragmented: many, varying essential classes
        (25, 1.76, 0.10, 8, 8, 31, 5),
        (25, 1.3, 0.30, 30, 30, 21, 6),  # slip-like reshuffles
        (30, 1.76, 0.02, 3, 3, 21, 7),
        (14, 0.8, 0.20, 15, 15, 31, 8),
    ]
    for n_side, cpd, noise, nb, nm, frames, seed in specs:
        d = diagram_sequence(frames, n_side=n_side, contacts_per_disk=cpd, noise=noise,
                             n_break=nb, n_make=nm, rng=seed)
        yield f"seq{seed}", d


SEQUENCES = list(_sequences())
N_SEQ_PAIRS = sum(len(d) - 1 for _, d in SEQUENCES)


@pytest.mark.parametrize("name,dgms", SEQUENCES, ids=[s[0] for s in SEQUENCES])
def test_consecutive_pairs_against_pot(name: str, dgms: list[np.ndarray]) -> None:
    ours = wasserstein_consecutive(dgms)
    assert ours.shape == (len(dgms) - 1,)
    sizes = {(len(a), len(b)) for a, b in zip(dgms[:-1], dgms[1:])}
    for t in range(len(dgms) - 1):
        assert_close(ours[t], pot_w(dgms[t], dgms[t + 1]), f"{name} pair {t}")
    assert len(sizes) > 1  # pairs with different numbers of points


def test_sequences_cover_varying_essential_classes() -> None:
    ess = {int((d[:, 1] == 0).sum()) for _, dgms in SEQUENCES for d in dgms}
    assert len(ess) > 10
    assert N_SEQ_PAIRS >= 200


def test_paper_scale_consecutive_pairs_against_pot() -> None:
    dgms = diagram_sequence(16, n_side=50, rng=21)
    assert all(600 <= len(d) <= 800 for d in dgms)
    ours = wasserstein_consecutive(dgms)
    for t in range(len(dgms) - 1):
        assert_close(ours[t], pot_w(dgms[t], dgms[t + 1]), f"paper-scale pair {t}")


def test_unrelated_random_pairs_against_pot() -> None:
    rng = np.random.default_rng(5)
    for r in range(120):
        n, m = rng.integers(1, 120, size=2)
        a = random_diagram(rng, n, scale=rng.choice([0.5, 1.0, 3.0]))
        b = random_diagram(rng, m, scale=rng.choice([0.5, 1.0, 3.0]))
        if r % 3 == 0:  # essential classes (b, 0)
            a[: max(1, n // 10), 1] = 0.0
            b[: max(1, m // 7), 1] = 0.0
        assert_close(wasserstein(a, b), pot_w(a, b), f"random pair {r} ({n}, {m})")


def test_ties_and_duplicates_against_pot() -> None:
    rng = np.random.default_rng(6)
    for r in range(100):
        n, m = rng.integers(1, 60, size=2)
        # integer coordinates: many equal costs; repeated points
        a = np.sort(rng.integers(0, 6, size=(n, 2)), axis=1)[:, ::-1].astype(float)
        b = np.sort(rng.integers(0, 6, size=(m, 2)), axis=1)[:, ::-1].astype(float)
        if r % 4 == 0:
            a = np.concatenate([a, a[: n // 2]])
            b = np.concatenate([b, a[: n // 3]])  # shared points
        assert_close(wasserstein(a, b), pot_w(a, b), f"ties pair {r}")


@pytest.mark.parametrize("scale", [1e-9, 1e9])
def test_huge_and_tiny_magnitudes(scale: float) -> None:
    """W is homogeneous: compare with POT on unit-scale data times the scale.

    (POT itself is not reliable on 1e-9-scale data: its network simplex
    works with absolute tolerances and returned 2-3x too large distances in
    our checks, so the reference is POT at unit scale.)
    """
    dgms = diagram_sequence(11, n_side=20, rng=9)
    for t in range(10):
        a, b = dgms[t], dgms[t + 1]
        ref = pot_w(a, b) * scale
        assert_close(wasserstein(a * scale, b * scale), ref, f"scale {scale} pair {t}")
    rng = np.random.default_rng(int(np.log10(scale)) + 20)
    for t in range(10):
        a, b = random_diagram(rng, 40), random_diagram(rng, 55)
        assert_close(wasserstein(a * scale, b * scale), pot_w(a, b) * scale, f"random {t}")


@pytest.mark.parametrize("order,internal_p", [(1.0, np.inf), (3.0, np.inf), (2.0, 2.0),
                                              (1.0, 1.0), (2.5, 3.0)])
def test_other_orders_and_ground_metrics(order: float, internal_p: float) -> None:
    dgms = diagram_sequence(9, n_side=18, rng=12)
    ours = wasserstein_consecutive(dgms, order=order, internal_p=internal_p)
    for t in range(8):
        assert_close(ours[t], pot_w(dgms[t], dgms[t + 1], order, internal_p),
                     f"order {order} internal_p {internal_p} pair {t}")


# ---------------------------------------------------------------------------
# the certificate really does the work


def test_column_generation_recovers_from_a_too_sparse_graph() -> None:
    """With 1 neighbour per point the first graph misses optimal pairs; rounds add them."""
    dgms = diagram_sequence(4, n_side=30, rng=13)
    for t in range(3):
        a, b = dgms[t], dgms[t + 1]
        stats: dict = {}
        power = _w2_sparse.wasserstein_power_sparse(a, b, 2.0, np.inf, k=1, k_back=0,
                                                    arr_steps=0, stats=stats)
        assert stats["rounds"] > 1 and stats["violations"] > 0
        assert_close(np.sqrt(power), pot_w(a, b), f"k=1 pair {t}")


def test_restarts_with_more_neighbours_on_very_different_frames() -> None:
    """Slip-like reshuffles trip the first graph's budgets; restarts stay exact."""
    dgms = diagram_sequence(4, n_side=30, noise=0.3, n_break=30, n_make=30, rng=31)
    for t in range(3):
        a, b = dgms[t], dgms[t + 1]
        ref = pot_w(a, b)
        stats: dict = {}
        power = _w2_sparse.wasserstein_power_sparse(a, b, 2.0, np.inf, stats=stats)
        assert stats["restarts"] >= 1
        assert_close(np.sqrt(power), ref, f"restart pair {t}")
        # force the whole ladder: 2 neighbours, no scan budget to speak of, up to all of B
        stats = {}
        power = _w2_sparse.wasserstein_power_sparse(a, b, 2.0, np.inf, k=2, k0=2,
                                                    scan_budget=0, restart_frac=0.0,
                                                    stats=stats)
        assert stats["restarts"] >= 2
        assert_close(np.sqrt(power), ref, f"ladder pair {t}")


def test_sparse_and_dense_agree_on_adversarial_pairs() -> None:
    rng = np.random.default_rng(14)
    cases = [
        (random_diagram(rng, 200), random_diagram(rng, 3)),  # very different sizes
        (random_diagram(rng, 100, 0.01), random_diagram(rng, 100, 100.0)),  # scales apart
        (np.array([[1.0, 1.0]] * 20), np.array([[2.0, 0.0]] * 5)),  # zero-persistence points
        (np.array([[5.0, 0.0]] * 30), np.array([[5.0, 0.0]] * 29 + [[4.0, 0.0]])),
    ]
    for a, b in cases:
        assert_close(wasserstein(a, b), wasserstein(a, b, method="dense"))
        assert_close(wasserstein(a, b), pot_w(a, b))


def test_symmetry_and_permutation_invariance() -> None:
    dgms = diagram_sequence(2, n_side=25, rng=15)
    a, b = dgms
    w = wasserstein(a, b)
    assert_close(wasserstein(b, a), w, "symmetry")
    rng = np.random.default_rng(0)
    assert_close(wasserstein(a[rng.permutation(len(a))], b[rng.permutation(len(b))]), w,
                 "permutation")


def test_consecutive_matches_pairwise_calls() -> None:
    dgms = diagram_sequence(6, n_side=15, rng=16)
    ours = wasserstein_consecutive(dgms)
    np.testing.assert_array_equal(ours, [wasserstein(x, y) for x, y in zip(dgms[:-1], dgms[1:])])
    assert wasserstein_consecutive(dgms[:1]).shape == (0,)
    assert wasserstein_consecutive([]).shape == (0,)


# ---------------------------------------------------------------------------
# bad input


@pytest.mark.parametrize(
    "bad,exc,match",
    [
        (np.zeros((3, 3)), ValueError, r"dgm_b: .*shape \(k, 2\)"),
        (np.zeros(4), ValueError, r"dgm_b: .*shape"),
        (np.array([[1.0, np.nan]]), ValueError, r"dgm_b: point 0 .*finite"),
        (np.array([[0.5, 0.1], [np.inf, 0.0]]), ValueError, r"dgm_b: point 1 .*finite"),
        (np.array([[1.0, 2.0]]), ValueError, r"dgm_b: point 0 has birth 1.0 < death 2.0"),
        (np.array([["a", "b"]]), TypeError, r"dgm_b: .*real-valued"),
    ],
)
def test_bad_diagrams(bad, exc, match) -> None:
    good = np.array([[2.0, 1.0]])
    with pytest.raises(exc, match=match):
        wasserstein(good, bad)


def test_bad_parameters_and_named_frames() -> None:
    a = np.array([[2.0, 1.0]])
    with pytest.raises(ValueError, match="order"):
        wasserstein(a, a, order=0.5)
    with pytest.raises(ValueError, match="order"):
        wasserstein(a, a, order=np.inf)
    with pytest.raises(ValueError, match="internal_p"):
        wasserstein(a, a, internal_p=0.5)
    with pytest.raises(ValueError, match="method"):
        wasserstein(a, a, method="approximate")
    with pytest.raises(ValueError, match=r"dgms\[2\]: point 0 has birth"):
        wasserstein_consecutive([a, a, np.array([[0.0, 1.0]])])


def test_module_docstring_examples() -> None:
    import doctest
    import importlib

    mod = importlib.import_module("grandata.measures.optimal_transport")
    res = doctest.testmod(mod)
    assert res.attempted >= 4 and res.failed == 0


# ---------------------------------------------------------------------------
# property-based and slow checks


def test_random_small_diagrams_sparse_equals_dense() -> None:
    """Hypothesis: tiny diagrams with ties, zero persistence and essential classes."""
    hyp = pytest.importorskip("hypothesis")
    st = pytest.importorskip("hypothesis.strategies")

    coord = st.sampled_from([0.0, 0.5, 1.0, 1.5, 2.0, 3.0, 10.0]) | st.floats(0.0, 5.0)
    point = st.tuples(coord, coord).map(lambda t: (max(t), min(t)))
    dgm = st.lists(point, min_size=0, max_size=12).map(lambda x: np.array(x, float).reshape(-1, 2))

    @hyp.settings(max_examples=300, deadline=None, derandomize=True)
    @hyp.given(dgm, dgm, st.sampled_from([1.0, 2.0]), st.sampled_from([np.inf, 2.0]))
    def check(a, b, order, internal_p):
        ref = wasserstein(a, b, order, internal_p, method="dense")
        assert_close(wasserstein(a, b, order, internal_p), ref, "sparse vs dense")

    check()


@pytest.mark.slow
def test_many_paper_scale_pairs_against_pot() -> None:
    """200 paper-scale pairs in three regimes (quiet, active, very different) vs POT."""
    for noise, nb_, seed, frames in [(0.002, 0, 41, 61), (0.02, 3, 42, 101), (0.2, 40, 43, 41)]:
        dgms = diagram_sequence(frames, n_side=50, noise=noise, n_break=nb_, n_make=nb_,
                                rng=seed)
        ours = wasserstein_consecutive(dgms)
        for t in range(frames - 1):
            assert_close(ours[t], pot_w(dgms[t], dgms[t + 1]), f"noise {noise} pair {t}")
