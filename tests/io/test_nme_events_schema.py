"""The schema of the NME and events files (2.0, ``data_schema/nme.json``, ``events.json``):
``grandata validate`` checks the root and every group, and a fault names the group and the
variable. The files are made from the committed 1.x files (``tests/data/schema1``), read
and written by the 2.0 code."""
from __future__ import annotations

from pathlib import Path

import pytest
import xarray as xr

import grandata
from grandata import SchemaError
from grandata.io import open_events, open_nme, write_dataset

DATA = Path(__file__).resolve().parents[1] / "data" / "schema1"


@pytest.fixture(scope="module")
def files(tmp_path_factory) -> dict[str, Path]:
    d = tmp_path_factory.mktemp("schema2")
    out = {"nme": d / "nme.nc", "events": d / "events.nc"}
    write_dataset(open_nme(DATA / "nme.nc"), out["nme"])  # validated before it is put in place
    write_dataset(open_events(DATA / "events.nc"), out["events"])
    return out


def _broken(src: Path, dst: Path, change) -> Path:
    with xr.open_datatree(src) as t:
        tree = t.load()
    tree = change(tree)
    tree.to_netcdf(dst)
    return dst


def test_written_files_are_valid_trees(files) -> None:
    for what, p in files.items():
        t = grandata.validate(p)
        assert isinstance(t, xr.DataTree) and t.attrs["grandata_schema"] == f"grandata-{what} 2.0"


def _drop(where: str, name: str):
    def change(tree):
        tree[where] = tree[where].to_dataset(inherit=False).drop_vars(name)
        return tree
    return change


def _attr(where: str, key: str, value):
    def change(tree):
        tree[where].attrs[key] = value
        return tree
    return change


def _no_units(where: str, name: str):
    def change(tree):
        del tree[where][name].attrs["units"]
        return tree
    return change


@pytest.mark.parametrize("what, change, variable, fault", [
    ("nme", _drop("uc/w2b0", "nme"), "uc/w2b0/nme", "missing required variable"),
    ("nme", _attr("dlm/v_x", "path", "uc"), "group dlm/v_x", "attribute 'path' is 'uc'"),
    ("nme", _no_units("dlm/w2b0", "f"), "dlm/w2b0/f", "missing attribute 'units'"),
    ("events", _drop("uc/w2b0", "count"), "uc/w2b0/count", "missing required variable of an analysed group"),
    ("events", _drop("uc/w2b0", "event_class"), "uc/w2b0/event_class", "missing required variable"),
])
def test_a_broken_group_is_named(files, tmp_path, what, change, variable, fault) -> None:
    bad = _broken(files[what], tmp_path / f"{what}.nc", change)
    with pytest.raises(SchemaError, match=fault) as exc:
        grandata.validate(bad)
    assert exc.value.variable == variable
    assert str(bad) in str(exc.value)


def test_the_verb_names_the_group(files, tmp_path, capsys) -> None:
    from grandata.cli import main

    bad = _broken(files["events"], tmp_path / "ev.nc", _drop("uc/w2b0", "scan_start"))
    assert main(["validate", str(bad)]) == 1
    err = capsys.readouterr().err
    assert "uc/w2b0/scan_start" in err and "missing required variable" in err
    assert main(["validate", str(files["events"])]) == 0
    assert "grandata-events 2.0" in capsys.readouterr().out
