"""PD0 (superlevel, elder rule, essential classes die at 0) against gudhi's SimplexTree."""
from __future__ import annotations

import math

import numpy as np
import pytest

import grandata.measures as M
from _measures_helpers import frame_contacts, gudhi_pd0, random_run, sort_dgm

pytest.importorskip("gudhi")


def _random_graph(rng: np.random.Generator) -> dict[tuple[int, int], float]:
    n = int(rng.integers(1, 40))
    p = float(rng.uniform(0.02, 0.5))
    kind = rng.integers(0, 3)
    edges = {}
    for a in range(n):
        for b in range(a + 1, n):
            if rng.random() < p:
                if kind == 0:
                    w = float(rng.exponential())
                elif kind == 1:  # many ties, zeros included
                    w = float(rng.integers(0, 4))
                else:  # ties on a coarse grid
                    w = float(np.round(rng.exponential(), 1))
                edges[(a, b)] = w
    return edges


def test_hand_example() -> None:
    # path 0-1 (3), 1-2 (1), 2-3 (2): components {0,1} born 3, {2,3} born 2, merge at 1
    dgm = M.persistence_diagram([0, 1, 2], [1, 2, 3], [3.0, 1.0, 2.0])
    np.testing.assert_array_equal(sort_dgm(dgm), [[2.0, 1.0], [3.0, 0.0]])


def test_hand_two_components_and_zero_weight() -> None:
    # triangle 0-1-2 with weights 5, 4, 1; separate edge 3-4 of weight 2; edge 5-6 weight 0
    i = [0, 1, 0, 3, 5]
    j = [1, 2, 2, 4, 6]
    w = [5.0, 4.0, 1.0, 2.0, 0.0]
    dgm = sort_dgm(M.persistence_diagram(i, j, w))
    # vertex 2 is born at 4 and joins at 4 (dropped); essential classes: 5 and 2 die at 0;
    # the weight-0 component is born at 0 and dies at 0 (dropped)
    np.testing.assert_array_equal(dgm, [[2.0, 0.0], [5.0, 0.0]])


def test_empty_graph() -> None:
    dgm = M.persistence_diagram([], [], [])
    assert dgm.shape == (0, 2)


@pytest.mark.parametrize("seed", range(300))
def test_random_graphs_equal_gudhi(seed: int) -> None:
    rng = np.random.default_rng(seed)
    edges = _random_graph(rng)
    i = np.array([e[0] for e in edges], dtype=np.int64)
    j = np.array([e[1] for e in edges], dtype=np.int64)
    w = np.array(list(edges.values()), dtype=float)
    # shuffle the edge order and swap ends: PD0 must not depend on either
    perm = rng.permutation(len(w))
    flip = rng.random(len(w)) < 0.5
    ii = np.where(flip, j, i)[perm]
    jj = np.where(flip, i, j)[perm]
    ours = M.persistence_diagram(ii, jj, w[perm])
    assert np.all(ours[:, 0] > ours[:, 1])
    np.testing.assert_array_equal(sort_dgm(ours), gudhi_pd0(edges))


def test_force_network_frames_equal_gudhi() -> None:
    ds = random_run(7, n_frames=8, n_system=60, empty_frames=(3,))
    table = M.persistence_diagrams(ds)
    counts = table["n_points"].values
    starts = np.concatenate([[0], np.cumsum(counts)])
    assert table.sizes["point"] == counts.sum()
    for t in range(ds.sizes["time"]):
        pts = np.stack([table["birth"].values[starts[t]:starts[t + 1]],
                        table["death"].values[starts[t]:starts[t + 1]]], axis=1)
        assert np.all(table["frame"].values[starts[t]:starts[t + 1]] == t)
        np.testing.assert_array_equal(sort_dgm(pts), gudhi_pd0(frame_contacts(ds, t)))
    assert counts[3] == 0  # the empty frame has the empty diagram


def test_persistence_diagrams_subset_and_attrs() -> None:
    ds = random_run(8, n_frames=6)
    full = M.persistence_diagrams(ds)
    part = M.persistence_diagrams(ds, frames=[4, 1], chunk_frames=1)
    assert list(part["frame"].to_series().unique()) == [4, 1]
    np.testing.assert_array_equal(part["time"].values, ds["time"].values[[4, 1]])
    starts = np.concatenate([[0], np.cumsum(full["n_points"].values)])
    np.testing.assert_array_equal(
        part["birth"].values[: part["n_points"].values[0]],
        full["birth"].values[starts[4]:starts[5]],
    )
    for v in ("n_points", "birth", "death", "frame"):
        assert {"units", "long_name"} <= set(part[v].attrs)
    assert part["n_points"].attrs["sample_dimension"] == "point"
    sliced = M.persistence_diagrams(ds, frames=slice(2, 4))
    np.testing.assert_array_equal(sliced["n_points"].values, full["n_points"].values[2:4])


@pytest.mark.parametrize(
    "args, match",
    [
        (([0], [1], [-1.0]), "must be >= 0"),
        (([0], [1], [math.nan]), "must be finite"),
        (([0], [0], [1.0]), "self-loop"),
        (([0, 1], [1], [1.0]), "one length"),
        (([-1], [1], [1.0]), ">= 0"),
        (([0.5], [1], [1.0]), "integer"),
    ],
)
def test_bad_input(args, match) -> None:
    with pytest.raises((ValueError, TypeError), match=match):
        M.persistence_diagram(*args)
