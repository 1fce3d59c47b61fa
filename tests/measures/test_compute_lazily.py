"""grandata.measures.compute: laziness, chunk invariance, metadata, bad input, W2B0."""
from __future__ import annotations

import dask
import dask.array as da
import numpy as np
import pytest
import xarray as xr

import grandata.measures as M
from _measures_helpers import (
    CountingScheduler,
    frame_contacts,
    gudhi_pd0,
    gudhi_w2,
    make_run,
    random_run,
)

ALL = ["v_x", "wall_x", "f_plr", "f_ptb", "w2b0", "f_bc", "n_contacts"]




def _boom(block):
    raise AssertionError("this variable must not be read")


def _poisoned(ds: xr.Dataset, names: list[str]) -> xr.Dataset:
    """``ds`` with ``names`` replaced by dask arrays that raise when computed."""
    ds = ds.copy()
    for v in names:
        arr = da.from_array(ds[v].values, chunks=-1)
        ds[v] = (ds[v].dims, arr.map_blocks(_boom, dtype=arr.dtype), ds[v].attrs)
    return ds


@pytest.fixture(scope="module")
def run() -> xr.Dataset:
    return random_run(11, n_frames=13, empty_frames=(5,))


def test_building_the_graph_computes_nothing(run) -> None:
    lazy = run.chunk(time=4)
    with dask.config.set(scheduler=CountingScheduler(0)):
        out = M.compute(lazy, ALL)
    for v in ALL:
        assert isinstance(out[v].data, da.Array)
    assert out["v_x"].data.chunks == ((4, 4, 4, 1),)


def test_only_needed_variables_are_read(run) -> None:
    contacts = ["contact_i", "contact_j", "fn", "n_contacts", "x", "radius", "role"]
    poisoned = _poisoned(run, contacts + ["y", "wall_x"])
    vx = M.compute(poisoned, "v_x").load()
    np.testing.assert_array_equal(vx["v_x"].values, run["wall_vx"].values)
    # f_bc reads contacts and role, never positions
    ok = M.compute(_poisoned(run, ["x", "y", "radius", "wall_vx", "wall_x"]), "f_bc").load()
    assert ok["f_bc"].shape == (run.sizes["time"],)
    with pytest.raises(AssertionError, match="must not be read"):
        M.compute(poisoned, "f_bc").load()


@pytest.mark.parametrize("chunks", [1, 2, 3, 5, 12])
def test_identical_with_any_chunking(run, chunks) -> None:
    one = M.compute(run, ALL).load()  # one chunk
    assert one["f_plr"].data.size == run.sizes["time"]
    many = M.compute(run, ALL, chunks=chunks).load()
    for v in ALL:
        np.testing.assert_array_equal(many[v].values, one[v].values, err_msg=v)
    # chunks of the input are respected as well
    dask_in = M.compute(run.chunk(time=chunks), ALL)
    assert dask_in["f_bc"].data.chunks[0][0] == chunks
    xr.testing.assert_identical(dask_in.load().drop_attrs(), one.drop_attrs())


def test_pair_measures_nan_at_last_frame_only() -> None:
    dense = random_run(0, n_frames=10, n_system=60, cutoff=2.0)  # DFN percolates throughout
    out = M.compute(dense, ALL, chunks=4).load()
    for v in ("f_plr", "w2b0", "f_bc"):
        assert np.isnan(out[v].values[-1])
        assert np.isfinite(out[v].values[:-1]).all(), v
    for v in ("v_x", "wall_x", "n_contacts"):
        assert np.isfinite(out[v].values).all()


def test_metadata(run) -> None:
    out = M.compute(run)
    assert list(out.data_vars) == list(M.DEFAULT_MEASURES)
    assert "f_ptb" not in out
    for v in out.data_vars:
        assert out[v].dtype == np.float64
        for a in ("units", "long_name", "method"):
            assert out[v].attrs.get(a), (v, a)
    assert out.attrs["grandata_schema"] == "grandata-measures 1.2"
    assert out.attrs["box_width"] == run.attrs["box_width"]
    assert "grandata.measures.compute" in out.attrs["history"]
    np.testing.assert_array_equal(out["time"].values, run["time"].values)
    # a 1.0-style run ("m d tau_c-2" in units) gives CF units: "1" + the unit it named
    assert out["f_plr"].attrs["units"] == "1"
    assert out["f_plr"].attrs["grandata_unit"] == run["fn"].attrs["units"]


def test_schema_validates_the_measures(run) -> None:
    schema = pytest.importorskip("grandata.schema")
    schema.validate(M.compute(random_run(0, n_frames=8, n_system=60, cutoff=2.0)).load())


def test_w2b0_equals_gudhi_on_independent_diagrams(run) -> None:
    pytest.importorskip("gudhi")
    pytest.importorskip("ot")
    out = M.compute(run, "w2b0", chunks=3).load()["w2b0"].values
    dgms = [gudhi_pd0(frame_contacts(run, t)) for t in range(run.sizes["time"])]
    ref = [gudhi_w2(dgms[t], dgms[t + 1]) for t in range(len(dgms) - 1)]
    np.testing.assert_allclose(out[:-1], ref, rtol=1e-9, atol=1e-12)


def test_float_contact_ids_from_cf_masking(run) -> None:
    masked = run.copy()
    for v in ("contact_i", "contact_j"):
        masked[v] = masked[v].where(masked[v] >= 0)  # -1 -> NaN, float64
    a = M.compute(masked, ["f_bc", "n_contacts"]).load()
    b = M.compute(run, ["f_bc", "n_contacts"]).load()
    xr.testing.assert_identical(a.drop_attrs(), b.drop_attrs())


def _corrupt(ds: xr.Dataset, var: str, t: int, s: int, value) -> xr.Dataset:
    ds = ds.copy(deep=True)
    ds[var].values[t, s] = value
    return ds


@pytest.mark.parametrize(
    "var, slot, value, match",
    [
        ("contact_j", 0, 10_000, "out of range"),
        ("contact_j", 1, -5, "out of range"),
        ("contact_i", 0, 10_000, "out of range"),
        ("fn", 2, -1.0, "negative"),
        ("fn", 2, np.nan, "NaN"),
        ("contact_i", -1, 3, "fill value"),
    ],
)
def test_bad_contacts_raise_naming_the_frame(run, var, slot, value, match) -> None:
    s = slot if slot >= 0 else run.sizes["contact"] - 1
    bad = _corrupt(run, var, 7, s, value)
    for name in ("f_bc", "w2b0", "f_plr"):
        with pytest.raises(M.ContactValidationError, match=rf"frame 7 \(time = 1.4\).*{match}"):
            M.compute(bad, name, chunks=3).load()


def test_unsorted_and_duplicated_contacts_raise() -> None:
    ds = make_run([{(0, 1): 1.0, (1, 2): 1.0}] * 3, role=[0, 0, 0])
    bad = ds.copy(deep=True)
    bad["contact_i"].values[1, :2] = [1, 0]
    bad["contact_j"].values[1, :2] = [2, 1]
    with pytest.raises(M.ContactValidationError, match="frame 1 .*not sorted"):
        M.compute(bad, "f_bc").load()
    bad["contact_i"].values[1, :2] = [0, 0]
    bad["contact_j"].values[1, :2] = [1, 1]
    with pytest.raises(M.ContactValidationError, match="frame 1 .*duplicated"):
        M.compute(bad, "n_contacts").load()
    bad = ds.copy(deep=True)
    bad["n_contacts"].values[2] = 5
    with pytest.raises(M.ContactValidationError, match="frame 2 .*n_contacts"):
        M.compute(bad, "f_bc").load()


def test_nan_position_and_velocity_raise_naming_the_frame(run) -> None:
    bad = run.copy(deep=True)
    bad["x"].values[4, 3] = np.nan
    with pytest.raises(ValueError, match=r"x of frame 4 \(time = 0.8\) is NaN"):
        M.compute(bad, "f_plr").load()
    bad["wall_vx"].values[9] = np.inf
    with pytest.raises(ValueError, match="wall_vx of frame 9"):
        M.compute(bad, "v_x", chunks=2).load()


def test_bad_requests(run) -> None:
    with pytest.raises(ValueError, match="unknown measure 'f_xyz'"):
        M.compute(run, "v_x,f_xyz")
    with pytest.raises(ValueError, match="wall_vx"):
        M.compute(run.drop_vars("wall_vx"), "v_x")
    no_attr = run.copy()
    del no_attr.attrs["box_width"]
    with pytest.raises(ValueError, match="box_width"):
        M.compute(no_attr, "f_plr")
    with pytest.raises(ValueError, match="no frames"):
        M.compute(run.isel(time=slice(0, 0)))
    with pytest.raises(ValueError, match="chunks"):
        M.compute(run, chunks=0)
    with pytest.raises(TypeError):
        M.compute(run.to_array())


def test_single_frame_run() -> None:
    ds = make_run([{(0, 1): 1.0}], role=[0, 0], x=np.array([0.1, 9.9]))
    out = M.compute(ds, ALL).load()
    assert np.isnan(out["f_bc"].values).all() and np.isnan(out["w2b0"].values).all()
    assert out["n_contacts"].values.tolist() == [1.0]


@pytest.mark.parametrize("chunks, window", [(1, 1), (2, 1), (3, 2), (4, 5), (None, None)])
def test_evaluate_window_by_window_equals_compute(run, chunks, window) -> None:
    ref = M.compute(run, ALL).load()
    out = M.evaluate(run, ALL, chunks=chunks, window_chunks=window)
    for v in ALL:
        assert isinstance(out[v].data, np.ndarray)
        np.testing.assert_array_equal(out[v].values, ref[v].values, err_msg=v)
        assert out[v].attrs == ref[v].attrs


def test_evaluate_names_frames_globally(run) -> None:
    bad = _corrupt(run, "fn", 11, 0, -1.0)
    with pytest.raises(M.ContactValidationError, match=r"frame 11 \(time = 2.2\)"):
        M.evaluate(bad, "f_bc", chunks=2, window_chunks=2)


def test_evaluate_progress_bar(run, capsys, monkeypatch) -> None:
    # text bars are drawn on a terminal only (grandata.progress): the captured stderr says it is one
    import sys

    monkeypatch.setattr(sys.stderr, "isatty", lambda: True, raising=False)
    monkeypatch.delenv("TQDM_DISABLE", raising=False)
    out = M.evaluate(run, "f_bc", chunks=3, window_chunks=2, progress=True)
    assert np.isnan(out["f_bc"].values[-1])
    assert "13/13" in capsys.readouterr().err
