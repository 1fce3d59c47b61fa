"""f_bc, n_contacts, v_x and wall_x checked by hand on a fixture, and f_bc on random runs."""
from __future__ import annotations

import numpy as np
import pytest

import grandata.measures as M
from _measures_helpers import make_run, random_run, ref_f_bc


@pytest.fixture
def hand_run():
    # particles 0..3 system, 4 bottom wall, 5 top wall
    frames = [
        {(0, 1): 1.0, (1, 2): 2.0, (2, 3): 3.0, (0, 4): 7.0, (3, 5): 9.0},
        {(0, 1): 1.5, (2, 3): 3.0, (1, 3): 4.0, (3, 5): 9.0},
        {},
        {(0, 2): 0.25},
    ]
    return make_run(frames, role=[0, 0, 0, 0, 1, 2],
                    wall_vx=[0.0, 2e-3, -1e-4, 5e-4], wall_x=[10.0, 10.02, 10.019, 10.024])


def test_f_bc_by_hand(hand_run) -> None:
    out = M.compute(hand_run, ["f_bc", "n_contacts"]).load()
    # 0 -> 1: (1, 2) breaks (2.0); the wall contact (0, 4) breaking is not in FN
    # 1 -> 2: everything breaks: 1.5 + 3.0 + 4.0; 2 -> 3: nothing to break; last: NaN
    np.testing.assert_array_equal(out["f_bc"].values, [2.0, 8.5, 0.0, np.nan])
    np.testing.assert_array_equal(out["n_contacts"].values, [3.0, 3.0, 0.0, 1.0])


def test_v_x_and_wall_x_by_hand(hand_run) -> None:
    out = M.compute(hand_run, ["v_x", "wall_x"]).load()
    np.testing.assert_array_equal(out["v_x"].values, [0.0, 2e-3, -1e-4, 5e-4])
    np.testing.assert_array_equal(out["wall_x"].values, [10.0, 10.02, 10.019, 10.024])
    assert out["v_x"].attrs["units"] == "1" and out["v_x"].attrs["grandata_unit"] == "d tau_c-1"
    assert out["wall_x"].attrs["units"] == "1" and out["wall_x"].attrs["grandata_unit"] == "d"


def test_broken_contact_force_single_frame() -> None:
    f = M.broken_contact_force(([0, 1], [1, 2], [1.0, 2.0]), ([0], [1], [5.0]))
    assert f == 2.0
    with pytest.raises(ValueError, match="sorted"):
        M.broken_contact_force(([1, 0], [2, 1], [1.0, 2.0]), ([], [], []))


@pytest.mark.parametrize("seed", range(6))
def test_f_bc_random_runs(seed: int) -> None:
    ds = random_run(200 + seed, n_frames=7, empty_frames=(3,) if seed % 2 else ())
    out = M.compute(ds, "f_bc", chunks=3).load()
    ref = [ref_f_bc(ds, t) for t in range(ds.sizes["time"] - 1)] + [np.nan]
    np.testing.assert_allclose(out["f_bc"].values, ref, rtol=1e-13, atol=0)
