"""Measures on real frames of a tiny LAMMPS run, against the independent references."""
from __future__ import annotations

import numpy as np
import pytest

import grandata.measures as M
from _measures_helpers import (
    frame_contacts,
    gudhi_pd0,
    gudhi_w2,
    ref_f_bc,
    ref_f_plr,
    ref_f_ptb,
    sort_dgm,
)

pytest.importorskip("gudhi")
pytest.importorskip("networkx")

TINY = {
    "scene": {"name": "tiny-measures-test"},
    "geometry": {"n_particles": 40, "width": 8.0},
    "protocol": {"frames": 30, "relax_ratio": 1e-2, "max_relax_time": 3000.0},
    "loading": {"preload": 0.5},
    "store": {"chunk_frames": 8},
}


@pytest.fixture(scope="module")
def real_run(tmp_path_factory):
    sim = pytest.importorskip("grandata.sim")
    try:
        import grandata.sim.engine  # noqa: F401  (LAMMPS available)
    except ImportError as exc:  # pragma: no cover - depends on the install
        pytest.skip(f"LAMMPS engine not importable: {exc}")
    from grandata.io import open_run

    tmp = tmp_path_factory.mktemp("real")
    path = sim.simulate(sim.load_scene(TINY), tmp / "RUN.nc", progress=False,
                        cache_dir=tmp / "cache")
    return open_run(path).load()


def test_real_frames_against_references(real_run) -> None:
    ds = real_run
    assert (ds["role"].values != 0).any()  # wall contacts present and filtered out
    out = M.compute(ds, ["v_x", "f_plr", "f_ptb", "w2b0", "f_bc", "n_contacts"], chunks=7).load()
    nt = ds.sizes["time"]
    np.testing.assert_array_equal(out["v_x"].values, ds["wall_vx"].values)
    table = M.persistence_diagrams(ds)
    starts = np.concatenate([[0], np.cumsum(table["n_points"].values)])
    dgms = []
    for t in range(nt):
        fn_t = frame_contacts(ds, t)
        assert out["n_contacts"].values[t] == len(fn_t)
        ref = gudhi_pd0(fn_t)
        pts = np.stack([table["birth"].values[starts[t]:starts[t + 1]],
                        table["death"].values[starts[t]:starts[t + 1]]], axis=1)
        np.testing.assert_array_equal(sort_dgm(pts), ref)
        dgms.append(ref)
    for t in range(nt - 1):
        np.testing.assert_equal(out["f_plr"].values[t], ref_f_plr(ds, t))
        np.testing.assert_equal(out["f_ptb"].values[t], ref_f_ptb(ds, t))
        np.testing.assert_allclose(out["f_bc"].values[t], ref_f_bc(ds, t), rtol=1e-12, atol=0)
        np.testing.assert_allclose(out["w2b0"].values[t], gudhi_w2(dgms[t], dgms[t + 1]),
                                   rtol=1e-9, atol=1e-15)
    for v in ("f_plr", "w2b0", "f_bc"):
        assert np.isnan(out[v].values[-1])
