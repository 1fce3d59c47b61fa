"""CF conventions: every file of a short demo passes a CF check made of independent tools.

**compliance-checker** (IOOS, ``--test=cf:1.11``; it runs offline, with the standard-name
table it ships) finds no error in any of them; **cf-units** (UDUNITS-2) parses every
``units`` attribute -- of every variable, and the scale attributes ``grandata_unit_*`` --
and **cf-xarray** finds the time axis and the coordinates. On top:
coordinate variables for the dims that have one, ids that stay integers under plain
``xr.open_dataset``, ``standard_name`` only with units its table allows, and SI
conversion through the stated scales checked against the paper's numbers by hand.
"""
from __future__ import annotations

import locale
import os
import re
import sys
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

FILES = ("run.nc", "measures.nc", "nme.nc", "events.nc")
#: grandata's reading of its files: time as stored (tau_c), not unpacked to CF seconds
RAW_TIME = {"decode_times": False, "mask_and_scale": {"time": False}}


@pytest.mark.parametrize("fname", FILES)
def test_compliance_checker_finds_no_error(short_demo: Path, fname: str, tmp_path: Path) -> None:
    """IOOS compliance-checker, CF-1.11: no high-priority failure (its "Errors"), and of the
    medium ones only §8.1 on the packed time (it wants packed data to be integers; CF-1.11
    allows a scale_factor of the variable's own type, which is what time uses)."""
    import json
    import shutil
    import subprocess

    exe = shutil.which("compliance-checker", path=str(Path(sys.executable).parent))
    if exe is None:
        pytest.skip("compliance-checker is not installed (pip install -e '.[test]')")
    report = tmp_path / "cc.json"
    res = subprocess.run([exe, "--test=cf:1.11", "--format=json_new", "-o", str(report),
                          str(short_demo / fname)], capture_output=True, text=True,
                         timeout=600, env={**os.environ, "NO_PROXY": "*"})
    assert report.is_file(), res.stdout + res.stderr
    r = json.loads(report.read_text())[str(short_demo / fname)]["cf:1.11"]
    failed = {lvl: [(c["name"], c["msgs"]) for c in r[f"{lvl}_priorities"]
                    if c["value"][0] < c["value"][1]] for lvl in ("high", "medium", "low")}
    assert failed["high"] == [], failed["high"]
    assert [n for n, _ in failed["medium"]] in ([], ["§8.1 Packed Data"]), failed["medium"]
    for _, msgs in failed["medium"]:
        assert all("variable time " in m for m in msgs), msgs
    ds = xr.open_dataset(short_demo / fname, **RAW_TIME)
    assert ds.attrs["title"]
    assert ds["time"].attrs["standard_name"] == "time"


def _checker_failures(exe: str, path: Path, report: Path) -> dict[str, list]:
    """compliance-checker's failed checks of one file, per priority."""
    import json
    import subprocess

    res = subprocess.run([exe, "--test=cf:1.11", "--format=json_new", "-o", str(report),
                          str(path)], capture_output=True, text=True, timeout=600,
                         env={**os.environ, "NO_PROXY": "*"})
    assert report.is_file(), res.stdout + res.stderr
    r = json.loads(report.read_text())[str(path)]["cf:1.11"]
    return {lvl: [(c["name"], c["msgs"]) for c in r[f"{lvl}_priorities"]
                  if c["value"][0] < c["value"][1]] for lvl in ("high", "medium", "low")}


@pytest.mark.parametrize("fname", ["nme.nc", "events.nc"])
def test_compliance_checker_finds_no_error_in_the_groups(short_demo: Path, fname: str,
                                                        tmp_path: Path) -> None:
    """Schema 2.0 keeps each model output in a group ``<path>/<measure>`` (CF 1.8+ allows
    groups). compliance-checker reads the root group only, so each group is checked
    flattened: its variables with the root's coordinates and attributes inherited, encoded
    as grandata writes them, one file per group of each path."""
    import shutil

    from grandata import naming
    from grandata.io import default_encoding

    exe = shutil.which("compliance-checker", path=str(Path(sys.executable).parent))
    if exe is None:
        pytest.skip("compliance-checker is not installed (pip install -e '.[test]')")
    with xr.open_datatree(short_demo / fname, **RAW_TIME) as t:
        tree = t.load()
    first = {}
    for k in naming.outputs(tree):
        first.setdefault(k[1], k)
    assert len(first) == 2, first
    for k in first.values():
        g = tree[naming.group(*k)].to_dataset(inherit=True)
        g.attrs = {**tree.attrs, **g.attrs}
        g["time"].encoding = dict(tree["time"].encoding)
        p = tmp_path / f"{k[1]}_{k[0]}.nc"
        g.to_netcdf(p, encoding=default_encoding(g))
        failed = _checker_failures(exe, p, tmp_path / f"{p.stem}.json")
        assert failed["high"] == [], (k, failed["high"])
        assert [n for n, _ in failed["medium"]] in ([], ["§8.1 Packed Data"]), failed["medium"]


@pytest.fixture(scope="module")
def cf_units():
    # PySide6 (imported by OVITO in other tests) sets LC_NUMERIC to C.UTF-8, which
    # cf_units' own locale switch cannot restore on Python 3.11: go back to "C" first
    locale.setlocale(locale.LC_NUMERIC, "C")
    return pytest.importorskip("cf_units")


def _units_attrs(ds: xr.Dataset):
    for name, var in ds.variables.items():
        yield name, var.attrs.get("units")
    for k, v in ds.attrs.items():
        if k.startswith("grandata_unit_"):
            yield f"attribute {k}", v


@pytest.mark.parametrize("fname", FILES)
def test_every_unit_parses_and_time_axis_is_found(short_demo: Path, fname: str, cf_units) -> None:
    cfx = pytest.importorskip("cf_xarray")  # noqa: F841 - registers the .cf accessor
    path = short_demo / fname
    ds = xr.open_dataset(path, **RAW_TIME)  # plain xarray, no grandata decoding
    errors = []
    for name, u in _units_attrs(ds):
        if u is None:
            errors.append(f"{name}: no units")
            continue
        try:
            cf_units.Unit(u)
        except ValueError as exc:
            errors.append(f"{name}: units {u!r} do not parse ({exc})")
    # the old failure: 'd' parsed as days and 'm' as metres
    for name, var in ds.variables.items():
        u = var.attrs.get("units")
        if u is not None and u != "1" and not name.startswith(("nme", "reinit", "time")):
            unit = cf_units.Unit(u)
            if unit.is_time_reference() or unit.is_convertible("s") or unit.is_convertible("m"):
                errors.append(f"{name}: units {u!r} are dimensional (the paper's are not)")
    assert errors == [], f"{fname}: {len(errors)} CF errors:\n" + "\n".join(errors)
    assert ds.cf["T"].name == "time"
    assert "time" in ds.cf.axes["T"]
    assert ds["time"].attrs["grandata_unit"] == "tau_c"
    # the CF time: stored tau_c packed to seconds by the paper's tau_c = 1.25e-3 s
    assert cf_units.Unit(ds["time"].attrs["units"]).is_time_reference()
    assert ds["time"].attrs["scale_factor"] == 1.25e-3
    cf_time = xr.open_dataset(path, decode_times=False)["time"]  # unpacked, not decoded
    np.testing.assert_allclose(cf_time.values, ds["time"].values * 1.25e-3, rtol=1e-15)
    # coordinate variables for the dims that have one
    for dim in ds.dims:
        if dim == "time" or dim.startswith("Te_") or dim == "particle":
            assert dim in ds.coords, (fname, dim)
    assert ds.attrs["Conventions"] == "CF-1.11"
    for b in ("d", "m", "tau_c"):
        assert f"grandata_unit_{b}" in ds.attrs, (fname, b)


def test_contact_ids_stay_integers_under_plain_xarray(short_demo: Path) -> None:
    ds = xr.open_dataset(short_demo / "run.nc")
    assert ds.contact_i.dtype == np.int32 and ds.contact_j.dtype == np.int32
    assert ds.particle.dtype == np.int32 and ds.role.dtype == np.int8
    nc = ds.n_contacts.values[0]
    assert (ds.contact_i.values[0, nc:] == -1).all()  # the padding, below valid_min
    assert (ds.contact_i.values[0, :nc] >= ds.contact_i.attrs["valid_min"]).all()


def test_standard_names_agree_with_units(short_demo: Path, cf_units) -> None:
    """A standard_name, where one is set, must come with units its canonical unit allows.

    All quantities but time are non-dimensional (units "1"), so no dimensional standard
    name ("projection_x_coordinate") may be set on them; time has standard_name "time".
    """
    canonical = {"projection_x_coordinate": "m", "projection_y_coordinate": "m"}
    for fname in FILES:
        ds = xr.open_dataset(short_demo / fname, **RAW_TIME)
        for name, var in ds.variables.items():
            sn = var.attrs.get("standard_name")
            if sn == "time":  # a time reference in seconds, and only on the time axis
                assert name == "time", (fname, name)
                assert cf_units.Unit(var.attrs["units"]).is_time_reference(), (fname, name)
            elif sn in canonical:
                assert cf_units.Unit(var.attrs["units"]).is_convertible(canonical[sn]), \
                    (fname, name, sn)


def test_si_conversion_uses_the_papers_scales(short_demo: Path, cf_units) -> None:
    """d = 1.27 cm, m = 1.32 g, tau_c = 1.25e-3 s (paper sec. II.A), by hand."""
    from grandata.units import to_si

    run = xr.open_dataset(short_demo / "run.nc", **RAW_TIME)
    r = to_si(run.radius, run.attrs)
    assert cf_units.Unit(r.attrs["units"]) == cf_units.Unit("m")
    np.testing.assert_allclose(r.values, run.radius.values * 0.0127, rtol=1e-15)
    v = to_si(run.wall_vx, run.attrs)
    assert cf_units.Unit(v.attrs["units"]).is_convertible("m/s")
    np.testing.assert_allclose(v.values, run.wall_vx.values * 0.0127 / 1.25e-3, rtol=1e-14)
    f = to_si(run.fn, run.attrs)
    assert cf_units.Unit(f.attrs["units"]).is_convertible("N")
    np.testing.assert_allclose(f.values, run.fn.values * 1.32e-3 * 0.0127 / 1.25e-3**2,
                               rtol=1e-14)
    t = to_si(run.time, run.attrs)
    assert cf_units.Unit(t.attrs["units"]) == cf_units.Unit("s")


def test_old_files_are_read_with_a_note(short_demo: Path, tmp_path: Path) -> None:
    """A file written the 1.0 way (paper units in 'units', _FillValue on ids) validates, and
    says so; grandata.units.upgrade gives the 1.1 attributes."""
    import subprocess
    import sys

    import grandata
    from grandata.units import upgrade

    src = xr.open_dataset(short_demo / "measures.nc", **RAW_TIME).load()
    old = src.copy()
    for k in ("standard_name", "calendar", "units_metadata", "scale_factor", "comment"):
        old["time"].attrs.pop(k, None)
    for var in old.variables.values():
        if "grandata_unit" in var.attrs:
            var.attrs["units"] = var.attrs.pop("grandata_unit")
    old.attrs["grandata_schema"] = "grandata-measures 1.0"
    for k in [k for k in old.attrs if k.startswith("grandata_unit")]:
        del old.attrs[k]
    p = tmp_path / "old.nc"
    old.to_netcdf(p)
    out = subprocess.run([sys.executable, "-m", "grandata.cli", "validate", str(p)],
                         capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert re.search(r"note: written with schema grandata-measures 1\.0", out.stdout)
    grandata.validate(p)
    new = upgrade(xr.open_dataset(p, **RAW_TIME))
    for name in ("v_x", "f_plr", "w2b0", "time"):
        assert new[name].attrs["units"] == src[name].attrs["units"]
        assert new[name].attrs["grandata_unit"] == src[name].attrs["grandata_unit"]
    assert new["time"].attrs["scale_factor"] == src["time"].attrs["scale_factor"]
    assert new.attrs["grandata_schema"] == "grandata-measures 1.2"


def test_schema_1_1_files_are_read_as_before(short_demo: Path, tmp_path: Path) -> None:
    """A run and a measures file written the 1.1 way (time units "1", axis T, no CF time
    packing, no title) open, validate and analyse with the same time values."""
    import grandata
    from grandata import measures

    for fname, tag in (("run.nc", "grandata-raw 1.1"), ("measures.nc", "grandata-measures 1.1")):
        src = xr.open_dataset(short_demo / fname, **RAW_TIME).load()
        old = src.copy()
        old["time"].attrs = {"units": "1", "grandata_unit": "tau_c", "axis": "T",
                             "long_name": "simulation time"}
        old["time"].encoding.pop("scale_factor", None)
        old.attrs["grandata_schema"] = tag
        old.attrs.pop("title", None)
        p = tmp_path / fname
        old.to_netcdf(p)
        ds = grandata.validate(p)
        np.testing.assert_array_equal(ds["time"].values, src["time"].values)
        assert ds["time"].attrs["units"] == "1"
        if fname == "run.nc":
            m = measures.compute(grandata.open_run(p), names=["v_x"]).load()
            np.testing.assert_array_equal(m["time"].values, src["time"].values)
            ref = xr.open_dataset(short_demo / "measures.nc", **RAW_TIME)
            np.testing.assert_array_equal(m["v_x"].values, ref["v_x"].values)
