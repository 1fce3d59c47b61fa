"""run_dataset (NME.nc = measures + model outputs) and the ``grandata models`` verb."""
from __future__ import annotations

import argparse
import sys

import numpy as np
import pytest
import xarray as xr

from grandata.models import preset, run, run_dataset, stick_mask_from_windows
from grandata.cli import models as _cli
from grandata.models.synthetic import synthetic_measures

SPEC_ATTRS = ("trend", "harmonics", "omega", "delta", "prior", "path")


@pytest.fixture(scope="module")
def measures():
    return synthetic_measures(8000, seed=3)


def test_dlm_outputs_added_with_attrs(measures):
    ds = measures.drop_vars("stick")
    out = run_dataset(ds, paths=("dlm",))  # the NME tree: the measures at its root
    assert set(ds.data_vars) <= set(out.ds.data_vars)
    assert set(ds.data_vars) == set(measures.data_vars) - {"stick"}  # the input is untouched
    for m in ("v_x", "f_plr", "w2b0"):
        g = out[f"dlm/{m}"]
        for k in SPEC_ATTRS:  # the model's spec: the group's attributes
            assert k in g.attrs, (m, k)
        for v in ("nme", "f", "q", "s", "reinit"):
            a = g[v].attrs
            assert a["units"] and a["long_name"], (m, v)
            assert g[v].dims == ("time",)
        assert g["reinit"].dtype == np.int8
        # the same numbers as run() on the measure alone
        np.testing.assert_array_equal(g["nme"].values, run(ds[m], preset(m)).nme.values)
    fv = out["dlm/v_x"]["f"].attrs
    assert fv["units"] == "1" and fv["grandata_unit"] == "d tau_c-1"
    assert out["dlm/v_x"]["q"].attrs["grandata_unit"] == "d2 tau_c-2"  # the square of v_x's unit
    assert out["dlm/w2b0"].attrs["trend"] == "exponential" and out["dlm/w2b0"].attrs["path"] == "dlm"
    assert "run_dataset" in out.attrs["history"]
    assert np.array_equal(out["time"].values, ds.time.values)


def test_uc_path_with_given_stick_and_per_measure_paths(measures):
    ds = measures.drop_vars("stick")
    out = run_dataset(ds, {"v_x": "v_x", "f_plr": {"preset": "f_plr", "delta": 0.9}},
                      paths={"v_x": ["uc"], "f_plr": ["dlm"]}, stick=measures.stick.values, uc_max_fit_samples=1500)
    groups = {n.path for n in out.subtree if n is not out}
    assert groups == {"/uc", "/uc/v_x", "/dlm", "/dlm/f_plr"}, groups
    assert {"nme", "f", "q"} <= set(out["uc/v_x"].ds.data_vars)
    assert out["dlm/f_plr"].attrs["delta"] == 0.9
    a = {**out["uc/v_x"].attrs, **out["uc/v_x"]["nme"].attrs}
    assert a["path"] == "uc" and a["uc_n_fit"] == 1500 and a["units"] == "1"
    e = out["uc/v_x"]["nme"].values
    fitted = measures.stick.values & (np.arange(e.size) < a["uc_fit_end"])
    assert np.nanstd(e[fitted]) == pytest.approx(1.0, abs=0.15)  # unit variance where the MLE saw the data


def test_uc_stick_defaults_to_offline_slips(measures, monkeypatch):
    ds = measures.drop_vars("stick")
    import grandata.regime.stick as st  # the offline rule's one caller in the models stage

    calls = []
    real = st.offline_slips

    def spy(v, **kw):
        calls.append(v.name)
        return real(v, **kw)

    monkeypatch.setattr(st, "offline_slips", spy)
    out = run_dataset(ds, {"v_x": "v_x"}, paths=["uc"], uc_max_fit_samples=1000)
    assert calls == ["v_x"] and "nme" in out["uc/v_x"]
    # the windows it used are stored, and a second run reuses them instead of the rule
    root = out.to_dataset(inherit=False)
    assert "stick_start" in root and root.stick_start.attrs["offline_v_l"] == 2e-3
    run_dataset(root, {"v_x": "v_x"}, paths=["uc"], uc_max_fit_samples=1000)
    assert calls == ["v_x"]


def test_uc_without_events_module(measures, monkeypatch):
    # the models stage looks only down: it finds the slips without grandata.events
    monkeypatch.setitem(sys.modules, "grandata.events", None)
    out = run_dataset(measures.drop_vars("stick"), {"v_x": "v_x"}, paths=["uc"], uc_max_fit_samples=800)
    assert "nme" in out["uc/v_x"]


def test_run_dataset_errors(measures):
    ds = measures.drop_vars("stick")
    with pytest.raises(ValueError, match="'f_bc' is not in the dataset"):
        run_dataset(ds, {"f_bc": "v_x"}, paths=["dlm"])
    with pytest.raises(ValueError, match="unknown path"):
        run_dataset(ds, {"v_x": "v_x"}, paths=["kalman"])
    with pytest.raises(TypeError, match="Dataset"):
        run_dataset(ds.v_x)
    with pytest.raises(ValueError, match="unknown key"):
        run_dataset(ds, {"v_x": {"trend": "level", "deltaa": 0.5}}, paths=["dlm"])


def test_stick_mask_from_windows():
    m = stick_mask_from_windows(10, [2, 6], [3, 6])
    assert m.tolist() == [True, True, False, False, True, True, False, True, True, True]
    assert stick_mask_from_windows(10, [2], [3], inside=True).sum() == 2
    with pytest.raises(ValueError):
        stick_mask_from_windows(10, [5], [12])


def _args(**kw):
    p = argparse.ArgumentParser()
    _cli.add_arguments(p)
    argv = [kw.pop("input"), "-o", kw.pop("output")]
    for k, v in kw.items():
        flag = "--" + k.replace("_", "-")
        argv += [flag] if v is True else [flag, str(v)]
    return p.parse_args(argv)


def test_cli_writes_nme_file(measures, tmp_path, capsys):
    src = tmp_path / "measures.nc"
    measures.drop_vars("stick").to_netcdf(src)
    scene = tmp_path / "scene.toml"
    scene.write_text('[models.v_x]\ntrend = "level"\nharmonics = 2\nomega = "auto"\ndelta = 0.6\n'
                     'prior = [2.0, 1e-3]\npaths = ["dlm"]\n\n[models.f_plr]\npreset = "f_plr"\npaths = ["dlm"]\n')
    dst = tmp_path / "nme.nc"
    assert _cli.run(_args(input=str(src), output=str(dst), scene=str(scene))) == 0
    with xr.open_datatree(dst) as out:  # schema 2.0: a group <path>/<measure> per output
        assert set(out["dlm"].children) == {"v_x", "f_plr"} and "uc" not in out.children
        assert out["dlm/v_x"].attrs["trend"] == "level"  # the model's spec on its group
        np.testing.assert_allclose(out["dlm/v_x"]["nme"].values, run(measures.v_x, "v_x").nme.values,
                                   rtol=0, atol=0)
    assert "wrote" in capsys.readouterr().out
    # existing output without --force, and a bad --only
    assert _cli.run(_args(input=str(src), output=str(dst), scene=str(scene))) == 1
    assert _cli.run(_args(input=str(src), output=str(tmp_path / "x.nc"), only="f_bc", paths="dlm")) == 1
    err = capsys.readouterr().err
    assert "exists" in err and "f_bc" in err


def test_cli_rejects_bad_scene_table(measures, tmp_path, capsys):
    src = tmp_path / "measures.nc"
    measures.drop_vars("stick").to_netcdf(src)
    scene = tmp_path / "bad.toml"
    scene.write_text('[models.v_x]\ntrend = "level"\ndiscount = 0.6\n')
    assert _cli.run(_args(input=str(src), output=str(tmp_path / "o.nc"), scene=str(scene))) == 1
    assert "discount" in capsys.readouterr().err
