"""FN / DFN edge lists, contact validation and the weight sort, against plain Python."""
from __future__ import annotations

import numpy as np
import pytest

import grandata.measures as M
from grandata.measures.network import argsort_weights
from _measures_helpers import frame_contacts, random_run, ref_dfn


@pytest.mark.parametrize(
    "w",
    [
        np.random.default_rng(0).exponential(size=4400),
        np.random.default_rng(1).integers(0, 4, size=500).astype(float),
        np.array([]),
        np.array([0.0, -0.0, 1.0, 0.0, 5e-324, 1e300]),
        np.random.default_rng(2).exponential(size=9) * 1e-300,
    ],
)
def test_radix_argsort_sorts_like_numpy(w) -> None:
    order = argsort_weights(w)
    np.testing.assert_array_equal(w[order], np.sort(w))
    np.testing.assert_array_equal(order, np.argsort(w + 0.0, kind="stable"))


def test_force_and_differential_networks_equal_plain_python() -> None:
    ds = random_run(5, n_frames=4)
    role = ds["role"].values
    nets = []
    for t in range(4):
        i, j, w = M.force_network(ds["contact_i"].values[t], ds["contact_j"].values[t],
                                  ds["fn"].values[t], role, int(ds["n_contacts"].values[t]))
        ref = frame_contacts(ds, t)
        assert dict(zip(zip(i.tolist(), j.tolist()), w.tolist())) == ref
        nets.append((i, j, w))
    for t in range(3):
        i, j, w = M.differential_force_network(nets[t], nets[t + 1])
        got = dict(zip(zip(i.tolist(), j.tolist()), w.tolist()))
        assert got == ref_dfn(frame_contacts(ds, t), frame_contacts(ds, t + 1))
        assert list(zip(i, j)) == sorted(zip(i, j))


def test_validate_contacts_names_frame_with_offset() -> None:
    ds = random_run(6, n_frames=3)
    fn = ds["fn"].values.copy()
    fn[2, 1] = np.inf
    with pytest.raises(M.ContactValidationError, match="frame 12 .*NaN or infinite") as exc:
        M.validate_contacts(ds["contact_i"].values, ds["contact_j"].values, fn,
                            ds["n_contacts"].values, ds.sizes["particle"], frame_offset=10)
    assert exc.value.frame == 12 and exc.value.slot == 1
    with pytest.raises(ValueError, match="sorted"):
        M.differential_force_network(([1, 0], [2, 1], [1.0, 1.0]), ([], [], []))
