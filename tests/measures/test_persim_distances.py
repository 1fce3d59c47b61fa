"""What grandata uses of persim (W1, bottleneck, drawing), checked against gudhi."""
from __future__ import annotations

import numpy as np
import pytest

import grandata.measures as M
from _measures_helpers import frame_contacts, gudhi_pd0, random_run

pytest.importorskip("persim")
gudhi = pytest.importorskip("gudhi")
pytest.importorskip("ot")


@pytest.fixture(scope="module")
def run():
    return random_run(41, n_frames=8, n_system=40, empty_frames=(3,))


def _flip(d):
    return np.asarray(d, float).reshape(-1, 2)[:, ::-1]


def test_w1_and_bottleneck_equal_gudhi(run) -> None:
    from gudhi.wasserstein import wasserstein_distance

    out = M.compute(run, ["w1b0", "bottleneck_b0"], chunks=3).load()
    dgms = [gudhi_pd0(frame_contacts(run, t)) for t in range(run.sizes["time"])]
    for t in range(len(dgms) - 1):
        a, b = _flip(dgms[t]), _flip(dgms[t + 1])
        w1 = wasserstein_distance(a, b, order=1.0, internal_p=2.0)
        bn = gudhi.bottleneck_distance(a, b)
        np.testing.assert_allclose(out["w1b0"].values[t], w1, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(out["bottleneck_b0"].values[t], bn, rtol=1e-9, atol=1e-12)
        assert M.persim_w1(dgms[t], dgms[t + 1]) == out["w1b0"].values[t]
    assert np.isnan(out["w1b0"].values[-1]) and np.isnan(out["bottleneck_b0"].values[-1])


def test_persim_needs_flipped_diagrams() -> None:
    import persim

    a = np.array([[3.0, 1.0], [2.0, 0.0]])
    b = np.array([[3.5, 1.0]])
    ref = gudhi.bottleneck_distance(_flip(a), _flip(b))
    assert M.persim_bottleneck(a, b) == pytest.approx(ref)
    # fed as they are, persim takes superlevel points as below-diagonal and errs
    assert persim.bottleneck(a, b) != pytest.approx(ref)
    with pytest.raises(ValueError, match="birth >= death"):
        M.persim_w1(_flip(a), b)


def test_plot_draws_points_above_the_diagonal() -> None:
    import matplotlib.pyplot as plt

    d = np.array([[3.0, 1.0], [2.0, 0.0]])
    fig, ax = plt.subplots()
    try:
        M.plot_persistence_diagram(d, ax=ax)
        offsets = np.concatenate([c.get_offsets() for c in ax.collections])
        np.testing.assert_array_equal(np.sort(offsets, axis=0), np.sort(_flip(d), axis=0))
        assert ax.get_ylabel().startswith("birth")
    finally:
        plt.close(fig)
