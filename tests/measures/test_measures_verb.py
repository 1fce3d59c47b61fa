"""``grandata measures RUN.nc -o MEASURES.nc [--only ...]``."""
from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

import grandata.measures as M
from _measures_helpers import random_run, ref_f_bc


def _write_run(ds: xr.Dataset, path: Path) -> Path:
    enc = {"contact_i": {"_FillValue": np.int32(-1)}, "contact_j": {"_FillValue": np.int32(-1)},
           "fn": {"_FillValue": np.nan}}
    ds.to_netcdf(path, encoding=enc)
    return path


def _main(argv: list[str]) -> int:
    try:
        from grandata.cli import main
    except ImportError:  # the lead's dispatcher: fall back to the verb module itself
        from grandata.cli import measures as _cli

        parser = argparse.ArgumentParser()
        _cli.add_arguments(parser)
        return _cli.run(parser.parse_args(argv[1:]))
    return main(argv)


@pytest.fixture(scope="module")
def run_file(tmp_path_factory) -> tuple[xr.Dataset, Path]:
    ds = random_run(31, n_frames=9, n_system=50, cutoff=2.0)
    return ds, _write_run(ds, tmp_path_factory.mktemp("run") / "RUN.nc")


def test_writes_measures(run_file, tmp_path, capsys) -> None:
    ds, path = run_file
    out = tmp_path / "MEASURES.nc"
    assert _main(["measures", str(path), "-o", str(out), "--chunk-frames", "4",
                  "--no-progress"]) == 0
    assert "wrote" in capsys.readouterr().out
    assert not (tmp_path / "MEASURES.nc.tmp").exists()
    with xr.open_dataset(out) as m:
        assert set(m.data_vars) == set(M.DEFAULT_MEASURES)
        assert m.attrs["grandata_schema"] == "grandata-measures 1.2"
        for v in m.data_vars:
            assert {"units", "long_name", "method"} <= set(m[v].attrs)
        ref = [ref_f_bc(ds, t) for t in range(ds.sizes["time"] - 1)] + [np.nan]
        np.testing.assert_allclose(m["f_bc"].values, ref, rtol=1e-13)
        expected = M.compute(ds).load()
        for v in m.data_vars:
            np.testing.assert_array_equal(m[v].values, expected[v].values)


def test_only_and_no_overwrite(run_file, tmp_path, capsys) -> None:
    _, path = run_file
    out = tmp_path / "M.nc"
    assert _main(["measures", str(path), "-o", str(out), "--only", "v_x,f_ptb",
                  "--no-progress"]) == 0
    with xr.open_dataset(out) as m:
        assert list(m.data_vars) == ["v_x", "f_ptb"]
    assert _main(["measures", str(path), "-o", str(out), "--no-progress"]) == 1
    assert "exists" in capsys.readouterr().err
    assert _main(["measures", str(path), "-o", str(out), "--only", "v_x", "--force",
                  "--no-progress"]) == 0


def test_scene_selection(run_file, tmp_path) -> None:
    _, path = run_file
    scene = tmp_path / "scene.toml"
    scene.write_text('[measures]\nnames = ["f_bc", "n_contacts"]\n')
    out = tmp_path / "M.nc"
    assert _main(["measures", str(path), "-o", str(out), "--scene", str(scene),
                  "--no-progress"]) == 0
    with xr.open_dataset(out) as m:
        assert list(m.data_vars) == ["f_bc", "n_contacts"]


def test_bad_input_exit_1(run_file, tmp_path, capsys) -> None:
    ds, path = run_file
    assert _main(["measures", str(path), "-o", str(tmp_path / "a.nc"), "--only", "nope"]) == 1
    assert "unknown measure 'nope'" in capsys.readouterr().err
    assert _main(["measures", str(tmp_path / "missing.nc"), "-o", str(tmp_path / "b.nc")]) == 1
    bad = ds.copy(deep=True)
    bad["fn"].values[6, 0] = -2.0
    bad_path = _write_run(bad, tmp_path / "BAD.nc")
    # the reader's sample validation or the measures' frame-level check catches it
    from grandata.cli import measures as _cli

    rc = _main(["measures", str(bad_path), "-o", str(tmp_path / "c.nc"), "--only", "f_bc",
                "--no-progress"])
    err = capsys.readouterr().err
    assert rc == 1 and ("time index 6" in err or "frame 6" in err), err
    assert not (tmp_path / "c.nc").exists() and not (tmp_path / "c.nc.tmp").exists()
    assert _cli  # the module is importable on its own


def test_open_run_then_compute_is_lazy(run_file) -> None:
    import dask

    from grandata.io import open_run
    from _measures_helpers import CountingScheduler

    _, path = run_file
    with dask.config.set(scheduler=CountingScheduler(0)):
        ds = open_run(path, chunks=4)
        out = M.compute(ds)
    assert out["w2b0"].data.chunks == ((4, 4, 1),)
