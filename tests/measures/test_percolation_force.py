"""f_plr (and f_ptb) against a brute-force networkx threshold sweep; hand cases for the cut."""
from __future__ import annotations

import math

import numpy as np
import pytest

import grandata.measures as M
from _measures_helpers import make_run, random_run, ref_f_plr, ref_f_ptb

pytest.importorskip("networkx")


def _chain_run(periodic: bool) -> object:
    # L = 10; particle 0 on the left boundary (x = 0.2 < r), 3 on the right (x = 9.8 > L - r)
    # frame 0 -> frame 1 force changes: 0-1 by 5, 1-2 by 2, 2-3 by 4, and the edge 0-3,
    # whose minimal image crosses x = 0, by 100.
    f0 = {(0, 1): 1.0, (1, 2): 1.0, (2, 3): 1.0, (0, 3): 1.0}
    f1 = {(0, 1): 6.0, (1, 2): 3.0, (2, 3): 5.0, (0, 3): 101.0}
    x = np.array([0.2, 3.0, 6.0, 9.8])
    return make_run([f0, f1], role=[0, 0, 0, 0], x=x, box_width=10.0, periodic=periodic)


def test_hand_chain_periodic_cut_drops_crossing_edge() -> None:
    out = M.compute(_chain_run(periodic=True), "f_plr").load()
    # path 0-1-2-3 around the box: bottleneck min(5, 2, 4) = 2; the edge 0-3 is cut
    np.testing.assert_array_equal(out["f_plr"].values, [2.0, np.nan])


def test_hand_chain_not_periodic_keeps_every_edge() -> None:
    out = M.compute(_chain_run(periodic=False), "f_plr").load()
    np.testing.assert_array_equal(out["f_plr"].values, [100.0, np.nan])


def test_hand_missing_edge_counts_as_zero_and_walls_excluded() -> None:
    # particles: 0 left, 1 middle, 2 right (system); 3 a wall particle bridging 0 and 2
    x = np.array([0.3, 5.0, 9.7, 5.0])
    f0 = {(0, 1): 2.0, (0, 3): 50.0, (2, 3): 50.0}
    f1 = {(0, 1): 2.5, (1, 2): 1.5, (0, 3): 0.0, (2, 3): 0.0}
    ds = make_run([f0, f1], role=[0, 0, 0, 1], x=x, box_width=10.0)
    out = M.compute(ds, "f_plr").load()
    # DFN: 0-1 weight 0.5, 1-2 weight |1.5 - 0| = 1.5 (new edge); wall edges not in FN
    assert out["f_plr"].values[0] == 0.5


def test_no_percolation_is_nan_not_zero() -> None:
    x = np.array([0.2, 5.0, 9.8])
    ds = make_run([{(0, 1): 1.0}, {(0, 1): 2.0}, {}], role=[0, 0, 0], x=x, box_width=10.0)
    out = M.compute(ds, "f_plr").load()
    assert np.isnan(out["f_plr"].values).all()


@pytest.mark.parametrize("seed", range(16))
def test_random_runs_equal_networkx(seed: int) -> None:
    ds = random_run(100 + seed, n_frames=6, ties=seed % 2 == 1,
                    empty_frames=(2,) if seed % 4 == 0 else ())
    if seed % 3 == 2:
        ds.attrs["periodic_x"] = 0
    out = M.compute(ds, ["f_plr", "f_ptb"], chunks=2).load()
    for t in range(ds.sizes["time"] - 1):
        np.testing.assert_equal(out["f_plr"].values[t], ref_f_plr(ds, t))
        np.testing.assert_equal(out["f_ptb"].values[t], ref_f_ptb(ds, t))
    assert np.isnan(out["f_plr"].values[-1]) and np.isnan(out["f_ptb"].values[-1])


def test_single_frame_functions() -> None:
    dfn = M.differential_force_network(([0, 1], [1, 2], [1.0, 2.0]), ([1], [2], [5.0]))
    np.testing.assert_array_equal(dfn[0], [0, 1])
    np.testing.assert_array_equal(dfn[2], [1.0, 3.0])
    f = M.f_plr(*dfn, x=[0.1, 5.0, 9.9], radius=[0.5] * 3, box_width=10.0)
    assert f == 1.0
    assert M.percolation_force([0], [1], [3.0], side=[1, 2]) == 3.0
    assert math.isnan(M.percolation_force([0], [1], [3.0], side=[1, 0]))


def test_box_narrower_than_a_particle_raises() -> None:
    ds = make_run([{(0, 1): 1.0}, {(0, 1): 1.0}], role=[0, 0], radius=[0.5, 0.6],
                  x=np.array([0.1, 0.5]), box_width=1.1)
    with pytest.raises(ValueError, match="box_width"):
        M.compute(ds, "f_plr").load()
