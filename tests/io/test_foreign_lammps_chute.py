"""Someone else's LAMMPS run end to end: the set-up of LAMMPS' examples/granular/in.chute.

``tests/data/in.chute_grandata`` is that example's 2D chute flow (LJ units, bidisperse
disks, Hertzian contacts, the floor layer frozen as a rough wall), minimally adapted: it
dumps what grandata ingests, adds ``limit_damping`` and runs fewer steps. The test runs it
on the package's LAMMPS and takes it through ingest -> measures -> models -> events ->
report -> export with the CLI; the files carry the run's own units (LAMMPS ``lj``, read from
the input script), its masses (the dump's column, not an assumed rule) and its frozen
floor as the bottom wall, given by the ids LAMMPS wrote.
"""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

INPUT = Path(__file__).resolve().parents[1] / "data" / "in.chute_grandata"
CLI = [sys.executable, "-m", "grandata.cli"]
RAW = {"decode_times": False, "mask_and_scale": {"time": False}}


def _cli(*args) -> subprocess.CompletedProcess:
    res = subprocess.run(CLI + [str(a) for a in args], capture_output=True, text=True)
    assert res.returncode == 0, f"{args[0]}: {res.stderr}"
    return res


@pytest.fixture(scope="module")
def chute(tmp_path_factory) -> Path:
    from grandata.sim.engine import new_instance

    d = tmp_path_factory.mktemp("chute")
    lmp = new_instance()
    try:
        lmp.command(f"variable out string {d}")
        lmp.file(str(INPUT))
    finally:
        lmp.close()
    return d


def _dump_first_frame(path: Path) -> dict[str, np.ndarray]:
    """The first snapshot of a dump custom, by plain Python (columns by name, by id)."""
    lines = path.read_text().splitlines()[:2000]
    n = int(lines[3])
    cols = lines[8].split()[2:]
    rows = np.array([[float(v) for v in ln.split()] for ln in lines[9:9 + n]])
    rows = rows[np.argsort(rows[:, cols.index("id")])]
    return {c: rows[:, k] for k, c in enumerate(cols)}


def test_chute_end_to_end_in_its_own_units(chute: Path) -> None:
    run = chute / "run.nc"
    res = _cli("ingest", "lammps", chute / "atoms.dump", chute / "contacts.dump", "-o", run,
               "--lammps-input", INPUT, "--bottom-wall", f"@{chute / 'floor.ids'}", "-q")
    assert res.stdout.startswith(f"grandata ingest: wrote {run}: 301 frames, 442 particles")
    ds = xr.open_dataset(run, **RAW)
    # units: LAMMPS lj, read from the input script, written as having no SI value
    assert ds.attrs["grandata_lammps_units"] == "lj"
    assert str(INPUT) in ds.attrs["grandata_units_source"]
    for b in ("d", "m", "tau_c"):
        assert ds.attrs[f"grandata_unit_{b}"] == "1 1"
    assert ds.attrs["dt"] == 0.05 and "timestep" in ds.attrs["grandata_dt_source"]
    assert ds.time.attrs["scale_factor"] == 1.0 and "nominal" in ds.time.attrs["comment"]
    np.testing.assert_allclose(ds.time.values, np.arange(60000, 72001, 40) * 0.05, rtol=1e-15)
    # masses: LAMMPS' own (the dump's column), not (r/r_small)^2
    first = _dump_first_frame(chute / "atoms.dump")
    np.testing.assert_array_equal(ds.mass.values, first["mass"])
    assert "mass column" in ds.attrs["grandata_mass_source"]
    assert not np.allclose(ds.mass.values, (ds.radius.values / ds.radius.values.min()) ** 2)
    # the frozen floor, by the ids LAMMPS wrote (write_dump floor custom FILE id)
    floor = np.loadtxt(chute / "floor.ids", skiprows=9, dtype=np.int64, ndmin=1)
    assert floor.size > 5
    got = np.flatnonzero(ds.role.values == 1) + 1  # ids 1..N are indices 0..N-1
    np.testing.assert_array_equal(got, np.sort(floor))
    assert not (ds.role.values == 2).any()  # a chute has no top wall
    # limit_damping: no attractive normal force was clipped away
    fn = ds.fn.values[np.isfinite(ds.fn.values)]
    assert fn.size and (fn >= 0).all()

    for verb, src, dst in (("measures", run, "m.nc"), ("models", "m.nc", "n.nc"),
                           ("events", "n.nc", "e.nc")):
        _cli(verb, chute / src, "-o", chute / dst, "-q")
    _cli("report", chute / "e.nc", "-o", chute / "report", "--run", run, "-q")
    html = (chute / "report" / "report.html").read_text()
    assert "no v_x (no top wall)" in html and "fig01a_snapshot" in html
    _cli("export", run, "--to", "vtp", "-o", chute / "chute.pvd", "--frames", "5", "-q")
    assert len(list((chute / "chute_frames").glob("*.vtp"))) == 5
    for name in ("m.nc", "n.nc", "e.nc"):  # the run's units travel with the analysis
        with xr.open_dataset(chute / name, **RAW) as out:
            assert out.attrs["grandata_lammps_units"] == "lj"
            assert out.attrs["grandata_unit_tau_c"] == "1 1"


def test_ingest_says_what_it_assumed(chute: Path, tmp_path: Path) -> None:
    """No units and no mass column: LAMMPS' default lj and the areal rule, said in a note
    and in the file; walls by an id list."""
    atoms = tmp_path / "atoms.dump"
    keep = []
    for ln in (chute / "atoms.dump").read_text().splitlines()[:3 * 451]:  # 3 frames
        keep.append(" ".join(ln.split()[:3] + ln.split()[4:]) if not ln.startswith("ITEM")
                    and len(ln.split()) == 9 else ln.replace(" mass", ""))
    atoms.write_text("\n".join(keep) + "\n")
    contacts = tmp_path / "contacts.dump"
    text = (chute / "contacts.dump").read_text().split("ITEM: TIMESTEP")
    contacts.write_text("".join("ITEM: TIMESTEP" + t for t in text[1:4]))
    out = tmp_path / "run.nc"
    res = subprocess.run(CLI + ["ingest", "lammps", str(atoms), str(contacts), "-o", str(out),
                                "--dt", "0.05", "--bottom-wall", "1,2,14"],
                         capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    assert "note: units: assumed: LAMMPS' default units lj" in res.stderr
    assert "note: mass: assumed (no mass column" in res.stderr
    ds = xr.open_dataset(out, **RAW)
    assert ds.attrs["grandata_unit_d"] == "1 1"
    np.testing.assert_array_equal(np.flatnonzero(ds.role.values == 1), [0, 1, 13])
    bad = subprocess.run(CLI + ["ingest", "lammps", str(atoms), str(contacts), "-o",
                                str(tmp_path / "x.nc"), "--dt", "0.05", "--units", "furlongs"],
                         capture_output=True, text=True)
    assert bad.returncode == 1 and "--units 'furlongs'" in bad.stderr


def test_lammps_input_groups_and_units(tmp_path: Path) -> None:
    from grandata.io.lammps_input import parse_ids, read_input, type_group

    script = tmp_path / "in.test"
    script.write_text("units real\ntimestep 2.0 # fs\ngroup floor id 1:3 7\n"
                      "group big type 2\nunits si\n")
    lin = read_input(script)
    assert lin.units == "si" and lin.timestep == 2.0  # the last one wins, as in LAMMPS
    np.testing.assert_array_equal(parse_ids("group:floor", lin), [1, 2, 3, 7])
    assert type_group("group:big", lin) == [2]
    np.testing.assert_array_equal(parse_ids("5, 3-4,9"), [3, 4, 5, 9])
    with pytest.raises(ValueError, match="write_dump"):
        parse_ids("group:nowhere", lin)
