"""Foundation: the raw schema, validation, lazy opening, the crash-safe writer, the CLI."""
from __future__ import annotations

import re
import shutil
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import dask
import netCDF4
import numpy as np
import pytest
import xarray as xr

import grandata
from grandata import SchemaError, open_run, validate
from grandata.io import RunWriter, parts_dir, write_dataset
from grandata.cli import main as cli_main

from _io_helpers import ATTRS, MASS, RADIUS, ROLE, tiny_frames, write_tiny_run

REPO = Path(__file__).resolve().parents[2]


class CountingScheduler:
    """Counts dask computations (like xarray's ``raise_if_dask_computes``)."""

    def __init__(self) -> None:
        self.n = 0

    def __call__(self, dsk, keys, **kwargs):
        self.n += 1
        return dask.get(dsk, keys, **kwargs)


@pytest.fixture
def run_path(tmp_path: Path) -> Path:
    return write_tiny_run(tmp_path / "run.nc")


# ----------------------------------------------------------------------------- round trip
def test_round_trip_values_dtypes_attrs(run_path: Path) -> None:
    frames = tiny_frames()
    ds = open_run(run_path)
    assert ds.sizes == {"time": 7, "particle": 6, "contact": 8}
    np.testing.assert_array_equal(ds.time.values, [f["time"] for f in frames])
    np.testing.assert_array_equal(ds.x.values, np.stack([f["x"] for f in frames]))
    np.testing.assert_array_equal(ds.radius.values, RADIUS)
    assert ds.role.dtype == np.int8 and ds.contact_i.dtype == np.int32
    assert ds.n_contacts.dtype == np.int32 and ds.fn.dtype == np.float64
    # frame 0 has 5 contacts, stored i < j and sorted by (i, j): hand-sorted list
    np.testing.assert_array_equal(ds.n_contacts.values, [5, 4, 5, 4, 5, 4, 5])
    np.testing.assert_array_equal(ds.contact_i.values[0], [0, 0, 1, 1, 2, -1, -1, -1])
    np.testing.assert_array_equal(ds.contact_j.values[0], [1, 3, 2, 5, 4, -1, -1, -1])
    np.testing.assert_allclose(ds.fn.values[0, :5], [0.1, 0.05, 0.2, 0.3, 0.02])
    assert np.isnan(ds.fn.values[0, 5:]).all()
    np.testing.assert_allclose(ds.ft.values[0, :5], 0.5 * ds.fn.values[0, :5])
    for k, v in ATTRS.items():
        if k != "history":
            assert ds.attrs[k] == v, k
    assert ds.attrs["Conventions"] == "CF-1.11"
    assert ds.attrs["grandata_schema"] == "grandata-raw 1.2"
    for name, var in ds.variables.items():
        assert "units" in var.attrs and "long_name" in var.attrs, name


def test_open_is_lazy_and_chunked_like_the_file(run_path: Path) -> None:
    counter = CountingScheduler()
    with dask.config.set(scheduler=counter):
        ds = open_run(run_path)
        assert counter.n == 0, "opening (with sample validation) must not compute"
        assert ds.x.chunks[0] == (3, 3, 1)  # the file's chunks (chunk_frames=3)
        assert ds.fn.chunks == ((3, 3, 1), (8,))
        ds.x.mean().compute()
    assert counter.n == 1
    with pytest.warns(UserWarning, match="separate the stored chunks"):
        ds4 = open_run(run_path, chunks=4)
    assert ds4.x.chunks[0] == (4, 3)


def test_optional_variables_not_stored_unless_asked(tmp_path: Path) -> None:
    p = write_tiny_run(tmp_path / "lean.nc", optional=())
    ds = open_run(p)
    for name in ("vx", "vy", "omega", "ft"):
        assert name not in ds
    validate(p)


def test_never_overwrites(run_path: Path) -> None:
    with pytest.raises(FileExistsError, match="never overwrites"):
        RunWriter(run_path, radius=RADIUS, mass=MASS, role=ROLE, attrs=ATTRS, max_contacts=8)
    ds = open_run(run_path)
    with pytest.raises(FileExistsError, match="input"):
        write_dataset(ds, run_path, overwrite=True)


def test_write_dataset_is_atomic_and_lazy_friendly(run_path: Path, tmp_path: Path) -> None:
    ds = open_run(run_path)
    out = write_dataset(ds[["wall_x"]].assign(v=ds.wall_vx * 2), tmp_path / "m.nc")
    back = xr.open_dataset(out)
    np.testing.assert_allclose(back.v.values, 0.1)
    assert not (tmp_path / "m.nc.tmp").exists()


def test_too_many_contacts_and_bad_frames_raise(tmp_path: Path) -> None:
    w = RunWriter(tmp_path / "r.nc", radius=RADIUS, mass=MASS, role=ROLE, attrs=ATTRS,
                  max_contacts=2)
    f = tiny_frames(1)[0]
    with pytest.raises(ValueError, match="max_contacts"):
        w.append(**f)
    f2 = dict(f, contact_i=f["contact_i"][:2], contact_j=f["contact_j"][:2], fn=f["fn"][:2])
    w.append(**f2)
    with pytest.raises(ValueError, match="time"):
        w.append(**f2)  # same time again
    with pytest.raises(ValueError, match="missing global attribute"):
        RunWriter(tmp_path / "s.nc", radius=RADIUS, mass=MASS, role=ROLE,
                  attrs={"source": "x"}, max_contacts=2)


def test_exception_keeps_frames_and_resume_completes(tmp_path: Path) -> None:
    path = tmp_path / "r.nc"
    frames = tiny_frames(7)
    with pytest.raises(RuntimeError):
        with RunWriter(path, radius=RADIUS, mass=MASS, role=ROLE, attrs=ATTRS, max_contacts=8,
                       optional=("ft",), chunk_frames=3) as w:
            for f in frames[:4]:
                w.append(**f)
            raise RuntimeError("engine died")
    assert not path.exists() and parts_dir(path).exists()
    part = open_run(path)  # partial run: all 4 frames (3 + the flushed 1)
    assert part.attrs["grandata_partial"] == 1 and part.sizes["time"] == 4
    validate(path)
    w = RunWriter.resume(path)
    assert w.frames_done == 4 and w.last_time == pytest.approx(frames[3]["time"])
    for f in frames[4:]:
        w.append(**f)
    w.close()
    assert path.exists() and not parts_dir(path).exists()
    full = open_run(path, validate="full")
    np.testing.assert_array_equal(full.time.values, [f["time"] for f in frames])
    np.testing.assert_allclose(full.fn.values[6, :5], [0.7, 0.05, 0.2, 0.3, 0.02])


# ----------------------------------------------------------------------------- kill test
KILL_SCRIPT = textwrap.dedent("""
    import sys, time
    sys.path.insert(0, {tests!r})
    from _io_helpers import ATTRS, MASS, RADIUS, ROLE, tiny_frames
    from grandata.io import RunWriter
    w = RunWriter({path!r}, radius=RADIUS, mass=MASS, role=ROLE, attrs=ATTRS, max_contacts=8,
                  optional=("ft",), chunk_frames=4)
    for k, f in enumerate(tiny_frames(400)):
        w.append(**f)
        print(k, flush=True)
        time.sleep(0.004)
    w.close()
""")


def test_killed_writer_leaves_readable_run(tmp_path: Path) -> None:
    path = tmp_path / "killed.nc"
    script = KILL_SCRIPT.format(tests=str(Path(__file__).resolve().parents[1]), path=str(path))
    proc = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True)
    # wait for ~20 frames (5 chunks) then kill -9, in the middle of whatever it does
    for line in proc.stdout:
        if int(line) >= 21:
            break
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert not path.exists(), "a killed run must not leave a file under the final name"
    ds = open_run(path)  # opens the parts
    n = ds.sizes["time"]
    assert n % 4 == 0 and n >= 20, n  # every complete chunk, nothing half-written
    # an unfinished run is never valid as a run (issue 21); --partial checks its chunks
    assert grandata.cli.main(["validate", str(path)]) == 1
    assert grandata.cli.main(["validate", "--partial", str(path)]) == 0
    expected = tiny_frames(n)
    np.testing.assert_array_equal(ds.x.values, np.stack([f["x"] for f in expected]))
    np.testing.assert_array_equal(ds.time.values, [f["time"] for f in expected])


# ----------------------------------------------------------------------------- ncdump / CDL
def _parse_cdl(text: str) -> tuple[dict, set]:
    """Variables -> (type, dims, units, long_name, fill) and global attribute names."""
    variables: dict[str, dict] = {}
    gattrs: set[str] = set()
    for line in text.splitlines():
        line = line.split("//")[0].rstrip()
        m = re.match(r"^\t(\w+) (\w+)\(([^)]*)\) ;$", line)
        if m:
            variables[m.group(2)] = {"type": m.group(1),
                                     "dims": tuple(d.strip() for d in m.group(3).split(","))}
            continue
        m = re.match(r'^\t\t(\w+):(units|grandata_unit|long_name|axis|valid_min|_FillValue) '
                     r'= (.*) ;$', line)
        if m and m.group(1) in variables:
            variables[m.group(1)][m.group(2)] = m.group(3).strip('"').replace("NaNf", "NaN")
            continue
        m = re.match(r"^\t\t:(\w+) = ", line)
        if m:
            gattrs.add(m.group(1))
    return variables, gattrs


@pytest.mark.skipif(shutil.which("ncdump") is None,
                    reason="ncdump not installed (Debian package netcdf-bin; .ci/run installs it)")
@pytest.mark.parametrize("optional,top_wall", [(("vx", "vy", "omega", "ft"), True), ((), True),
                                               (("vx",), False)])
def test_ncdump_header_matches_cdl(tmp_path: Path, optional, top_wall) -> None:
    p = write_tiny_run(tmp_path / "run.nc", optional=optional, top_wall=top_wall)
    header = subprocess.run(["ncdump", "-h", str(p)], capture_output=True, text=True,
                            check=True).stdout
    got_vars, got_attrs = _parse_cdl(header)
    cdl_text = (REPO / "data_schema" / "raw.cdl").read_text()
    want_vars, want_attrs = _parse_cdl(cdl_text)
    optional_in_cdl = {m.group(1) for m in re.finditer(r"\w+ (\w+)\([^)]*\) ; // optional",
                                                        cdl_text)}
    walls = {"wall_x", "wall_y", "wall_vx", "wall_vy", "spring_x"}
    assert optional_in_cdl == {"vx", "vy", "omega", "ft"} | walls
    present = set(optional) | (walls if top_wall else set())
    expected = {k: v for k, v in want_vars.items()
                if k not in optional_in_cdl or k in present}
    assert got_vars == expected
    optional_attrs = set(re.findall(r"^\t\t:(\w+) = .*\(optional: when the run has it\)",
                                    cdl_text, re.M))
    assert {"pressure", "v_spring", "k_spring", "k_n"} <= optional_attrs
    assert want_attrs - optional_attrs <= got_attrs


# ----------------------------------------------------------------------------- faults
def _copy(src: Path, dst: Path) -> Path:
    shutil.copy(src, dst)
    return dst


def _edit(path: Path, var: str, index, value) -> None:
    with netCDF4.Dataset(path, "a") as nc:
        nc.set_auto_maskandscale(False)  # stored values (time: tau_c, not CF seconds)
        nc[var][index] = value


def _rewrite(src: Path, dst: Path, fn) -> Path:
    with xr.open_dataset(src, mask_and_scale=False, decode_times=False) as ds:
        ds = fn(ds.load())
        ds.to_netcdf(dst)
    return dst


FAULTS = {
    # name: (how to break a valid file, variable named in the message, words in the message)
    "missing variable": (lambda s, d: _rewrite(s, d, lambda ds: ds.drop_vars("fn")),
                         "fn", "missing required variable"),
    "missing attribute": (lambda s, d: _rewrite(s, d, lambda ds: _drop_attr(ds, "box_width")),
                          "box_width", "missing required global attribute"),
    "wrong dims": (lambda s, d: _rewrite(s, d, lambda ds: ds.assign(
        wall_vx=ds.wall_vx.expand_dims(extra=1, axis=1))), "wall_vx", "dims"),
    "wrong dtype": (lambda s, d: _rewrite(s, d, lambda ds: ds.assign(
        n_contacts=ds.n_contacts.astype(np.float32))), "n_contacts", "dtype"),
    "id out of range": (lambda s, d: (_copy(s, d), _edit(d, "contact_j", (2, 0), 6))[0],
                        "contact_j", "out of range"),
    "i equals j": (lambda s, d: (_copy(s, d), _edit(d, "contact_j", (2, 0), 0))[0],
                   "contact_j", "i == j"),
    "i greater than j": (lambda s, d: (_copy(s, d), _edit(d, "contact_i", (2, 4), 5))[0],
                         "contact_i", "i < j"),
    "unsorted contacts": (lambda s, d: (_copy(s, d), _edit(d, "contact_i", (2, 0), 2),
                                        _edit(d, "contact_j", (2, 0), 3))[0],
                          "contact_i", "not sorted"),
    "negative fn": (lambda s, d: (_copy(s, d), _edit(d, "fn", (3, 1), -0.01))[0],
                    "fn", "negative force"),
    "NaN fn": (lambda s, d: (_copy(s, d), _edit(d, "fn", (3, 1), np.nan))[0],
               "fn", "NaN"),
    "fill where a contact should be": (lambda s, d: (_copy(s, d), _edit(d, "n_contacts", 0, 6))[0],
                                       "contact_i", "out of range"),
    "contact beyond n_contacts": (lambda s, d: (_copy(s, d), _edit(d, "n_contacts", 0, 4))[0],
                                  "contact_i", "fill value -1 expected"),
    "force in padding": (lambda s, d: (_copy(s, d), _edit(d, "fn", (1, 6), 0.5))[0],
                         "fn", "fill value NaN expected"),
    "non-monotonic time": (lambda s, d: (_copy(s, d), _edit(d, "time", 3, 0.1))[0],
                           "time", "decreasing"),
    "duplicated time": (lambda s, d: (_copy(s, d), _edit(d, "time", 3, 0.4))[0],
                        "time", "duplicated"),
    "NaN position": (lambda s, d: (_copy(s, d), _edit(d, "x", (5, 2), np.nan))[0],
                     "x", "not finite"),
}


def _drop_attr(ds: xr.Dataset, name: str) -> xr.Dataset:
    ds.attrs.pop(name)
    return ds


@pytest.mark.parametrize("fault", sorted(FAULTS))
def test_each_fault_is_named(fault: str, run_path: Path, tmp_path: Path, capsys) -> None:
    make, variable, words = FAULTS[fault]
    bad = make(run_path, tmp_path / "bad.nc")
    with pytest.raises(SchemaError) as err:
        validate(bad)
    assert f"'{variable}'" in str(err.value) or f"attribute {variable}" in str(err.value)
    assert words in str(err.value)
    assert str(bad) in str(err.value)
    code = cli_main(["validate", str(bad)])
    msg = capsys.readouterr().err
    assert code == 1 and variable in msg and words in msg


def test_truncated_and_foreign_files(run_path: Path, tmp_path: Path, capsys) -> None:
    data = run_path.read_bytes()
    trunc = tmp_path / "trunc.nc"
    trunc.write_bytes(data[: len(data) // 2])
    text = tmp_path / "notes.nc"
    text.write_text("this is not netCDF\n")
    for bad in (trunc, text):
        with pytest.raises(SchemaError, match="not a readable netCDF file"):
            validate(bad)
        assert cli_main(["validate", str(bad)]) == 1
        assert str(bad) in capsys.readouterr().err
    assert cli_main(["validate", str(tmp_path / "absent.nc")]) == 1


def test_dataset_validation_without_file(run_path: Path) -> None:
    ds = open_run(run_path).load()
    ds.attrs.pop("grandata_schema")
    with pytest.raises(SchemaError, match="grandata_schema"):
        validate(ds)


# ----------------------------------------------------------------------------- CLI
def test_cli_help_lists_verbs() -> None:
    out = subprocess.run([sys.executable, "-m", "grandata.cli", "--help"], capture_output=True,
                         text=True, check=True).stdout
    for verb in ("demo", "simulate", "ingest", "validate", "measures", "models", "events",
                 "report", "bench"):
        assert re.search(rf"^\s+{verb}\s", out, re.M), verb
    exe = shutil.which("grandata")
    if exe:
        assert "validate" in subprocess.run([exe, "--help"], capture_output=True,
                                            text=True).stdout


def test_cli_validate_ok(run_path: Path, capsys) -> None:
    assert cli_main(["validate", str(run_path)]) == 0
    assert "valid" in capsys.readouterr().out


@pytest.mark.skipif(shutil.which("ncdump") is None,
                    reason="ncdump not installed (Debian package netcdf-bin; .ci/run installs it)")
def test_ncdump_header_of_measures_matches_cdl(run_path: Path, tmp_path: Path) -> None:
    from grandata.measures import compute

    names = ["v_x", "wall_x", "f_plr", "w2b0", "f_bc", "n_contacts"]
    out = write_dataset(compute(open_run(run_path), names=names), tmp_path / "m.nc")
    header = subprocess.run(["ncdump", "-h", str(out)], capture_output=True, text=True,
                            check=True).stdout
    got, got_attrs = _parse_cdl(header)
    want, want_attrs = _parse_cdl((REPO / "data_schema" / "measures.cdl").read_text())
    keys = ("type", "dims", "units", "grandata_unit", "long_name", "axis")
    assert set(got) == set(names) | {"time"}
    for name, decl in got.items():
        assert {k: decl.get(k) for k in keys} == {k: want[name].get(k) for k in keys}, name
    assert "_FillValue" not in got["time"]
    assert want_attrs <= got_attrs


def test_sample_validation_reads_a_sample_not_the_run(tmp_path: Path) -> None:
    """open_run must not load whole contact arrays (it once did, to unmask the fill -1)."""
    import tracemalloc

    n_frames, n_contacts = 1500, 400
    ids = np.arange(n_contacts)
    path = tmp_path / "long.nc"
    radius = np.full(n_contacts + 1, 0.5)
    with RunWriter(path, radius=radius, mass=np.ones_like(radius),
                   role=np.zeros(radius.size, np.int8), attrs=ATTRS, max_contacts=n_contacts,
                   chunk_frames=50) as w:
        for k in range(n_frames):
            w.append(time=0.2 * k, x=np.linspace(0, 3.9, radius.size), y=np.ones(radius.size),
                     wall_x=0.0, wall_y=1.0, wall_vx=0.0, wall_vy=0.0, spring_x=0.0,
                     contact_i=ids, contact_j=ids + 1, fn=np.full(n_contacts, 0.1))
    whole = n_frames * n_contacts * (4 + 4 + 8)  # bytes of contact_i, contact_j, fn
    open_run(write_tiny_run(tmp_path / "warm.nc"))  # imports done: measure the open only
    tracemalloc.start()
    ds = open_run(path)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    assert ds.sizes["time"] == n_frames
    assert peak < whole / 4, f"open_run allocated {peak / 1e6:.1f} MB for a {whole / 1e6:.1f} MB run"
