"""``grandata export``: a run opened by OVITO, ASE and MDAnalysis, with its own readers.

Each tool reads the exported file on its own; positions, radii and the number of frames
must equal the run's (to float32 rounding where the format or the reader stores float32:
AMBER NetCDF coordinates, MDAnalysis' positions). The force network comes out too: per
particle (fn_sum, checked against a sum over the contacts by hand) and as OVITO bonds.
"""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from grandata.io.export import contacts_path, parse_frames

START, STOP = 10, 40  # --frames 10:40
F32 = dict(rtol=0, atol=2e-6)  # float32 rounding of coordinates ~ 25 d


@pytest.fixture(scope="module")
def exported(short_demo: Path, tmp_path_factory) -> dict[str, Path]:
    out = tmp_path_factory.mktemp("export")
    paths = {}
    for fmt, name in (("extxyz", "run.extxyz"), ("lammps-dump", "run.dump"),
                      ("amber-nc", "run_amber.nc"), ("vtp", "run.pvd")):
        res = subprocess.run([sys.executable, "-m", "grandata.cli", "export",
                              str(short_demo / "run.nc"), "--to", fmt, "-o", str(out / name),
                              "--slice", f"{START}:{STOP}", "-q"],
                             capture_output=True, text=True)
        assert res.returncode == 0, res.stderr
        assert res.stdout.startswith("grandata export: wrote ")
        paths[fmt] = out / name
    return paths


@pytest.fixture(scope="module")
def ref(short_demo: Path) -> xr.Dataset:
    return xr.open_dataset(short_demo / "run.nc", decode_times=False, mask_and_scale={"time": False}).isel(time=slice(START, STOP)).load()


def test_ovito_reads_all_three(exported, ref) -> None:
    io = pytest.importorskip("ovito.io")
    n_t = ref.sizes["time"]
    for fmt, path in exported.items():
        if fmt == "vtp":
            continue  # ParaView's format: test_vtk_reads_the_pvd_series
        pl = io.import_file(str(path))
        assert pl.source.num_frames == n_t, fmt
        for k in (0, n_t - 1):
            d = pl.compute(k)
            pos = np.asarray(d.particles.positions)
            tol = F32 if fmt == "amber-nc" else dict(rtol=0, atol=1e-12)
            np.testing.assert_allclose(pos[:, 0], ref.x.values[k], **tol, err_msg=fmt)
            np.testing.assert_allclose(pos[:, 1], ref.y.values[k], **tol, err_msg=fmt)
            np.testing.assert_allclose(np.asarray(d.particles["Radius"]), ref.radius.values,
                                       rtol=1e-15, err_msg=fmt)


def test_ovito_loads_the_force_network_as_bonds(exported, ref) -> None:
    io = pytest.importorskip("ovito.io")
    from ovito.modifiers import LoadTrajectoryModifier

    pl = io.import_file(str(exported["lammps-dump"]))
    mod = LoadTrajectoryModifier()
    mod.source.load(str(contacts_path(exported["lammps-dump"])),
                    columns=["Particle Identifiers.1", "Particle Identifiers.2", "Force"])
    pl.modifiers.append(mod)
    k = 7
    d = pl.compute(k)
    nc = int(ref.n_contacts.values[k])
    assert d.particles.bonds.count == nc
    top = np.sort(np.asarray(d.particles.bonds.topology), axis=1)
    np.testing.assert_array_equal(top[:, 0], ref.contact_i.values[k, :nc])
    np.testing.assert_array_equal(top[:, 1], ref.contact_j.values[k, :nc])
    np.testing.assert_allclose(np.asarray(d.particles.bonds["Force"]), ref.fn.values[k, :nc],
                               rtol=1e-15)


def test_ase_reads_extxyz_and_amber(exported, ref) -> None:
    ase_io = pytest.importorskip("ase.io")
    n_t = ref.sizes["time"]
    xyz = ase_io.read(str(exported["extxyz"]), index=":")
    amb = ase_io.read(str(exported["amber-nc"]), index=":", format="netcdftrajectory")
    for frames, tol in ((xyz, dict(rtol=0, atol=0)), (amb, F32)):
        assert len(frames) == n_t
        for k in (0, n_t // 2, n_t - 1):
            np.testing.assert_allclose(frames[k].positions[:, 0], ref.x.values[k], **tol)
            np.testing.assert_allclose(frames[k].positions[:, 1], ref.y.values[k], **tol)
            np.testing.assert_array_equal(frames[k].arrays["radius"], ref.radius.values)
    # the per-particle force sum, against a plain loop over the contacts
    k = 3
    want = np.zeros(ref.sizes["particle"])
    for s in range(int(ref.n_contacts.values[k])):
        i, j, f = ref.contact_i.values[k, s], ref.contact_j.values[k, s], ref.fn.values[k, s]
        want[i] += f
        want[j] += f
    np.testing.assert_allclose(xyz[k].arrays["fn_sum"], want, rtol=1e-13, atol=1e-15)
    np.testing.assert_allclose(amb[k].arrays["fn_sum"], want, rtol=1e-13, atol=1e-15)
    assert xyz[k].info["Time"] == pytest.approx(float(ref.time.values[k]))


def test_mdanalysis_reads_lammps_dump_and_amber(exported, ref) -> None:
    mda = pytest.importorskip("MDAnalysis")
    from MDAnalysis.coordinates.TRJ import NCDFReader

    n_t = ref.sizes["time"]
    with pytest.warns(UserWarning):  # MDAnalysis guesses masses and dt, and says so
        u = mda.Universe(str(exported["lammps-dump"]), format="LAMMPSDUMP",
                         additional_columns=["radius"])
    assert len(u.trajectory) == n_t
    nc = NCDFReader(str(exported["amber-nc"]))  # "not a valid NetCDF 3 file" before
    assert nc.n_frames == n_t
    # MDAnalysis moves a dump's box origin to 0: positions relative to the box's lower bound
    head = exported["lammps-dump"].read_text().splitlines()[:8]
    ylo = float(head[6].split()[0])
    assert head[4].startswith("ITEM: BOX BOUNDS") and float(head[5].split()[0]) == 0.0
    for k in (0, n_t - 1):
        ts = u.trajectory[k]
        np.testing.assert_allclose(ts.positions[:, 0], ref.x.values[k], **F32)
        np.testing.assert_allclose(ts.positions[:, 1], ref.y.values[k] - ylo, **F32)
        np.testing.assert_allclose(ts.data["radius"], ref.radius.values, rtol=1e-15)
        np.testing.assert_allclose(nc[k].positions[:, 1], ref.y.values[k], **F32)


def test_frames_selection_and_refusals(short_demo: Path, tmp_path: Path) -> None:
    assert list(parse_frames("2:5", 10)) == [2, 3, 4]
    assert list(parse_frames("-3:", 10)) == [7, 8, 9]
    assert list(parse_frames("::4", 10)) == [0, 4, 8]
    for bad in ("5", "a:b", "5:5", "0:10:0"):
        with pytest.raises(ValueError, match="--slice"):
            parse_frames(bad, 10)
    run = str(short_demo / "run.nc")
    out = tmp_path / "a.extxyz"
    cmd = [sys.executable, "-m", "grandata.cli", "export", run, "--to", "extxyz", "-o",
           str(out), "--slice", "0:2", "-q"]
    assert subprocess.run(cmd, capture_output=True).returncode == 0
    again = subprocess.run(cmd, capture_output=True, text=True)
    assert again.returncode == 1 and "exists (use --force" in again.stderr
    assert subprocess.run(cmd + ["--force"], capture_output=True).returncode == 0
    meas = subprocess.run(cmd[:4] + [str(short_demo / "measures.nc")] + cmd[5:] + ["--force"],
                          capture_output=True, text=True)
    assert meas.returncode == 1 and "not a raw run" in meas.stderr
    # --frames N is a count (as in simulate, demo, sweep); a slice is --slice
    count = subprocess.run(cmd[:-3] + ["--frames", "3", "--force", "-q"], capture_output=True,
                           text=True)
    assert count.returncode == 0, count.stderr
    assert out.read_text().count("Lattice=") == 3
    old = subprocess.run(cmd[:-3] + ["--frames", "1:3", "--force"], capture_output=True,
                         text=True)
    assert old.returncode == 0 and "now --slice 1:3" in old.stderr
    assert out.read_text().count("Lattice=") == 2


def test_velocities_go_along_when_the_run_stores_them(tmp_path: Path) -> None:
    """A run with vx, vy (the tiny hand-made run): ASE and OVITO read them back."""
    ase_io = pytest.importorskip("ase.io")
    from _io_helpers import tiny_frames, write_tiny_run
    from grandata.io.export import export_run

    run = write_tiny_run(tmp_path / "tiny.nc")
    (xyz,) = export_run(run, tmp_path / "tiny.extxyz", "extxyz")
    frames = ase_io.read(str(xyz), index=":")
    want = tiny_frames()
    assert len(frames) == len(want)
    for got, f in zip(frames, want):
        np.testing.assert_array_equal(got.arrays["velo"][:, 0], f["vx"])
        np.testing.assert_array_equal(got.arrays["velo"][:, 1], f["vy"])
    io = pytest.importorskip("ovito.io")
    amber = export_run(run, tmp_path / "tiny_amber.nc", "amber-nc")[0]
    d = io.import_file(str(amber)).compute(3)
    np.testing.assert_allclose(np.asarray(d.particles["Velocity"])[:, 0], want[3]["vx"], rtol=1e-7)


def test_vtk_reads_the_pvd_series(exported, ref) -> None:
    """ParaView's files, read back by VTK's own reader: one .vtp per frame, listed in the
    PVD with its time; positions, radii, roles and one line per contact (i, j, fn)."""
    pytest.importorskip("vtkmodules")
    import xml.etree.ElementTree as ET

    from vtkmodules.util.numpy_support import vtk_to_numpy
    from vtkmodules.vtkIOXML import vtkXMLPolyDataReader

    pvd = exported["vtp"]
    sets = ET.parse(pvd).getroot().find("Collection").findall("DataSet")
    n_t = ref.sizes["time"]
    assert len(sets) == n_t
    np.testing.assert_array_equal([float(d.get("timestep")) for d in sets], ref.time.values)
    for k in (0, 7, n_t - 1):
        r = vtkXMLPolyDataReader()
        r.SetFileName(str(pvd.parent / sets[k].get("file")))
        r.Update()
        pd = r.GetOutput()
        pts = vtk_to_numpy(pd.GetPoints().GetData())
        np.testing.assert_array_equal(pts[:, 0], ref.x.values[k])
        np.testing.assert_array_equal(pts[:, 1], ref.y.values[k])
        assert not pts[:, 2].any()
        point = pd.GetPointData()
        np.testing.assert_array_equal(vtk_to_numpy(point.GetArray("radius")), ref.radius.values)
        np.testing.assert_array_equal(vtk_to_numpy(point.GetArray("role")), ref.role.values)
        nc = int(ref.n_contacts.values[k])
        assert pd.GetNumberOfLines() == nc and pd.GetNumberOfVerts() == ref.sizes["particle"]
        lines = vtk_to_numpy(pd.GetLines().GetConnectivityArray()).reshape(-1, 2)
        np.testing.assert_array_equal(lines[:, 0], ref.contact_i.values[k, :nc])
        np.testing.assert_array_equal(lines[:, 1], ref.contact_j.values[k, :nc])
        fn = vtk_to_numpy(pd.GetCellData().GetArray("fn"))[pd.GetNumberOfVerts():]
        np.testing.assert_array_equal(fn, ref.fn.values[k, :nc])
        field = pd.GetFieldData()
        assert vtk_to_numpy(field.GetArray("TimeValue"))[0] == ref.time.values[k]
        assert vtk_to_numpy(field.GetArray("grandata_dimension"))[0] == 2


def test_extxyz_keeps_particle_types_and_says_2d(exported, ref) -> None:
    """Not all "X": the species is the element of atomic number = type (1/2 small/large
    disk, 3/4 bottom/top wall), so ASE's numbers and OVITO's types are grandata's types."""
    ase_io = pytest.importorskip("ase.io")
    from grandata.io.export import particle_types

    want = particle_types(ref.radius.values, ref.role.values)
    assert set(want) >= {1, 2, 3, 4}
    frame = ase_io.read(str(exported["extxyz"]), index=0)
    np.testing.assert_array_equal(frame.get_atomic_numbers(), want)
    np.testing.assert_array_equal(frame.arrays["type"], want)
    assert frame.info["dimension"] == 2
    io = pytest.importorskip("ovito.io")
    d = io.import_file(str(exported["extxyz"])).compute(0)
    names = {t.id: t.name for t in d.particles.particle_types.types}
    got = np.array([names[t] for t in np.asarray(d.particles.particle_types)])
    np.testing.assert_array_equal(got, np.array(["H", "He", "Li", "Be"])[want - 1])
