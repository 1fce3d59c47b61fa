"""Issue 21, items 6 and 10: what grandata refuses at once, in one line, instead of crashing,
hanging or growing until killed.

* item 6: a crafted netCDF file of a few kB declaring terabytes; ``harmonics = 100000``;
* item 10: a simulation whose memory estimate exceeds the machine's; ``SIGTERM`` handled
  like ``Ctrl-C``; a ValueError raised inside a library (numpy) is a bug, not the user's
  fault; a FIFO or ``/dev/zero`` as input; impossible event tables in an events file.

Everything runs through the real entry point (:func:`grandata.cli.main`, or the console
script in a subprocess where a second process is the point: a hang, a signal, memory).
"""
from __future__ import annotations

import contextlib
import io
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import xarray as xr


from _io_helpers import cli

ROOT = Path(__file__).resolve().parents[1]




def one_error(verb: str, err: list[str], *words) -> str:
    assert len(err) == 1 and err[0].startswith(f"grandata {verb}: error: "), err
    for w in words:
        assert str(w) in err[0], (w, err[0])
    return err[0]


def _env() -> dict[str, str]:
    return dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))


#: the console script, reporting at exit its own peak resident memory (kB, Linux). VmHWM of
#: /proc/self/status, not getrusage's ru_maxrss: the kernel carries ru_maxrss across exec, so
#: a child of a large pytest process (the whole suite: ~1 GB) reports its parent's size
_MEASURED = ("import atexit, sys\n"
             "def _hwm():\n"
             "    for ln in open('/proc/self/status'):\n"
             "        if ln.startswith('VmHWM:'):\n"
             "            return int(ln.split()[1])\n"
             "atexit.register(lambda: print('MAXRSS', _hwm()))\n"
             "from grandata.cli import main\n"
             "sys.exit(main(sys.argv[1:]))\n")


def measured(*argv, timeout: float = 300) -> tuple[subprocess.CompletedProcess, int]:
    r = subprocess.run([sys.executable, "-c", _MEASURED, *map(str, argv)], capture_output=True,
                       text=True, env=_env(), timeout=timeout)
    rss = [int(ln.split()[1]) for ln in r.stdout.splitlines() if ln.startswith("MAXRSS")]
    return r, rss[-1]


# ----------------------------------------------------------------------------- item 6
def craft_bomb(path: Path, n: int = 300_000_000, nt: int = 100) -> None:
    """A raw run that declares ``n`` particles and ``3 n`` contact slots, written with no
    data (HDF5 leaves unwritten chunks out: the file is a few kB), whose fill values are
    valid ones (radius 0.5, mass 1): read, it is 3.4 TB of a "valid" run."""
    import netCDF4

    from grandata.schema import SCHEMA_DIR

    sch = json.loads((SCHEMA_DIR / "raw.json").read_text())
    sizes = {"time": nt, "particle": n, "contact": 3 * n}
    with netCDF4.Dataset(path, "w") as nc:
        for d, k in sizes.items():
            nc.createDimension(d, k)
        for name, spec in sch["variables"].items():
            dims = tuple(spec["dims"])
            chunks = tuple(min(sizes[d], 1 if d == "time" else 1_000_000) for d in dims)
            v = nc.createVariable(name, spec["dtype"], dims, chunksizes=chunks, zlib=True,
                                  fill_value={"radius": 0.5, "mass": 1.0}.get(name))
            v.units, v.long_name = "1", name
        nc["time"][:] = np.arange(nt, dtype=float)
        nc.setncatts({"Conventions": "CF-1.11", "grandata_schema": "grandata-raw " + sch["version"],
                      "source": "crafted", "history": "crafted", "dt": 0.005,
                      "output_every": 10, "box_width": 10.0, "periodic_x": 1})


def test_item6_a_crafted_file_declaring_terabytes_is_refused_unread(tmp_path):
    """Before: ``validate`` read it (2.3 GB resident for the index of its particle
    dimension alone) and called it valid. Now: refused from its header, in one line, in a
    process that stays under 400 MB (the interpreter and its imports are ~150 MB)."""
    bomb = tmp_path / "bomb.nc"
    craft_bomb(bomb)
    assert bomb.stat().st_size < 200_000
    for verb in (["validate"], ["measures", "-o", tmp_path / "m.nc"],
                 ["export", "--to", "extxyz", "-o", tmp_path / "x.xyz"]):
        r, rss = measured(verb[0], bomb, *verb[1:])
        assert r.returncode == 1, (verb, r.returncode, r.stderr[-2000:])
        err = [ln for ln in r.stderr.splitlines() if ln]
        one_error(verb[0], err, bomb, "declares", "not read")
        assert rss < 400_000, (verb, rss)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bomb.nc"]


def test_item6_harmonics_1e5_in_a_scene_is_a_one_line_error(small_flow, tmp_path):
    """``harmonics = 100000`` asked the filter for a 200,001-component state (5 TB of
    matrices): rc 70 (MemoryError). Now rc 1, naming the measure and the parameter."""
    text = small_flow["scene"].read_text()
    assert "harmonics = 2\n" in text
    scene = tmp_path / "h.toml"
    scene.write_text(text.replace("harmonics = 2\n", "harmonics = 100000\n"))
    rc, out, err = cli("models", small_flow["measures"], "--scene", scene, "-o",
                       tmp_path / "nme.nc", "-q")
    assert rc == 1, err
    one_error("models", err, "harmonics = 100000", "components", "memory")
    assert not (tmp_path / "nme.nc").exists()
    # a float is refused by the scene's own check (it was already)
    scene.write_text(text.replace("harmonics = 2\n", "harmonics = 1e5\n"))
    rc, out, err = cli("models", small_flow["measures"], "--scene", scene, "-o",
                       tmp_path / "nme.nc", "-q")
    assert rc == 1
    one_error("models", err, "harmonics", "int")


# ----------------------------------------------------------------------------- item 10
def test_item10_a_simulation_that_cannot_fit_in_memory_is_refused_before_lammps(tmp_path, monkeypatch):
    """2e7 particles passed the disk check and grew until killed; now refused before LAMMPS
    starts, with the estimate and the machine's available memory in the message."""
    import grandata.sim.engine as engine
    from grandata.limits import available_memory, human_bytes

    def no_lammps():
        raise AssertionError("LAMMPS was started")

    monkeypatch.setattr(engine, "load_lammps", no_lammps)
    scene = tmp_path / "big.toml"
    scene.write_text("[geometry]\nn_particles = 20000000\nwidth = 6000.0\n[protocol]\nframes = 10\n")
    rc, out, err = cli("simulate", scene, "-o", tmp_path / "run.nc", "-q")
    assert rc == 1, err
    line = one_error("simulate", err, "20,012,000 particles", "memory", "available now",
                     "for LAMMPS")
    avail = available_memory()
    assert avail is not None and human_bytes(avail).split()[1] in line
    assert sorted(p.name for p in tmp_path.iterdir()) == ["big.toml"]


def test_item10_the_memory_estimate_counts_lammps_and_the_writer_buffer():
    """The estimate by hand: 1,000 B per particle for LAMMPS, plus (2 min(chunk, frames) +
    2) frames of the writer, each 8 B per stored per-particle value and 24 B per contact
    slot (two int32 ids and two float64 forces, 3 slots per particle)."""
    from grandata.sim.estimate import estimate_output
    from grandata.sim.scene import Scene

    scene = Scene(name="x").replace(geometry={"n_particles": 1000, "width": 30.0},
                                    store={"tangential_forces": True, "chunk_frames": 50,
                                           "velocities": True, "rotations": False})
    est = estimate_output(scene, 400)
    n = scene.n_total
    per_frame = 8 * 6 + 4 + 8 * 4 * n + 3 * n * 24  # x, y, vx, vy; i, j, fn, ft
    assert est.sim_memory == pytest.approx(1000 * n + (2 * 50 + 2) * per_frame)


def _tiny(tmp_path: Path, frames: int) -> Path:
    scene = tmp_path / "tiny.toml"
    scene.write_text("[geometry]\nn_particles = 40\nwidth = 6.0\n[loading]\npreload = 0.2\n"
                     f"[protocol]\nframes = {frames}\ntransient = 20.0\n[store]\n"
                     "chunk_frames = 10\n")
    return scene


def test_item10_sigterm_keeps_every_frame_done_like_ctrl_c(tmp_path):
    """SIGTERM (a batch system's, ``kill``'s) killed the run where it stood; now it is
    handled like Ctrl-C: one line, exit code 143, and the run stays readable with every
    frame recorded (the unfinished run's parts; ``--resume`` continues it)."""
    from grandata.schema import parts_dir, validate

    scene, out = _tiny(tmp_path, 100_000), tmp_path / "run.nc"
    env = dict(_env(), GRANDATA_CACHE=str(tmp_path / "cache"))
    proc = subprocess.Popen([sys.executable, "-m", "grandata.cli", "simulate", str(scene), "-o",
                             str(out), "-q"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env=env)
    parts = parts_dir(out)
    t0 = time.monotonic()
    while len(list(parts.glob("part-*.nc"))) < 2:  # recording (not a timing: a time-out)
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() - t0 < 600, "the run never started recording"
        time.sleep(0.2)
    on_disk = len(list(parts.glob("part-*.nc")))
    proc.send_signal(signal.SIGTERM)
    _, stderr = proc.communicate(timeout=300)
    assert proc.returncode == 143, (proc.returncode, stderr[-2000:])
    lines = [ln for ln in stderr.splitlines() if ln]
    assert any("interrupted" in ln and "--resume" in ln for ln in lines), lines
    ds = validate(parts)
    assert ds.sizes["time"] >= 10 * on_disk


def test_item10_a_library_valueerror_is_a_bug_not_the_users_fault():
    """Every ValueError was reported as the user's error, so numpy's or matplotlib's raw
    messages reached the user as if they were at fault, naming no file. A ValueError that
    grandata raised (a check of an input) is still rc 1; one raised inside a library's code
    is rc 70, an internal error saying where."""
    from grandata.cli.errors import guard
    from grandata.live.analysis import calibration_length

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc_lib = guard("report", lambda args: np.percentile([1.0, 2.0], 200), None)
        rc_own = guard("report", lambda args: calibration_length(0), None)
    lines = err.getvalue().splitlines()
    assert rc_lib == 70 and "internal error" in lines[0] and "Percentiles" in lines[0]
    assert rc_own == 1 and lines[1].startswith("grandata report: error: n_frames")


@pytest.mark.parametrize("kind", ["fifo", "/dev/zero"])
def test_item10_a_fifo_or_a_device_as_input_is_refused_at_once(tmp_path, kind):
    """A FIFO (nobody writing) or /dev/zero hung ``validate``, ``measures``, ``ingest`` and
    ``simulate`` (or read for ever); each is refused at once: not a regular file."""
    if kind == "fifo":
        src = tmp_path / "in.nc"
        os.mkfifo(src)
    else:
        src = Path("/dev/zero")
        if not src.exists():
            pytest.skip("no /dev/zero")
    dump = tmp_path / "a.dump"
    dump.write_text("ITEM: TIMESTEP\n0\n")
    for verb, argv in (("validate", [src]), ("measures", [src, "-o", tmp_path / "m.nc"]),
                       ("export", [src, "--to", "extxyz", "-o", tmp_path / "x.xyz"]),
                       ("report", [src, "-o", tmp_path / "rep"]),
                       ("ingest", ["lammps", src, dump, "-o", tmp_path / "r.nc"]),
                       ("simulate", [src, "-o", tmp_path / "r.nc"])):
        r = subprocess.run([sys.executable, "-m", "grandata.cli", verb, *map(str, argv)],
                           capture_output=True, text=True, env=_env(), timeout=120)
        assert r.returncode == 1, (verb, r.returncode, r.stderr[-1000:])
        err = [ln for ln in r.stderr.splitlines() if ln]
        one_error(verb, err, src, "not a regular file")


def _events_copy(small_flow, tmp_path, change) -> Path:
    with xr.open_datatree(small_flow["events"]) as src:  # schema 2.0: one group per key
        ds = src.load()
    change(ds)
    out = tmp_path / "ev.nc"
    ds.to_netcdf(out)
    return out


def _key(ds):
    """The dataset of the first analysed group with two events or more (changed in place)."""
    from grandata import naming

    return next(naming.node(ds, k).ds for k in naming.analysed(ds)
                if naming.node(ds, k).sizes["event"] >= 2)


@pytest.mark.parametrize("fault", ["overlap", "out of order", "scan overlap", "end before start"])
def test_item10_validate_refuses_impossible_event_tables(small_flow, tmp_path, fault):
    """Events of one detector (one table, or one threshold of a scan) are in time order and
    disjoint, and each ends after it starts; ``validate`` refuses a file where they are not
    (the overlaps were accepted before; an end before its start was refused already)."""
    def change(ds):
        g = _key(ds)
        s, e = g["event_start"].values, g["event_end"].values
        if fault == "overlap":
            s[1] = e[0]
        elif fault == "out of order":
            s[[0, 1]], e[[0, 1]] = s[[1, 0]].copy(), e[[1, 0]].copy()
        elif fault == "end before start":
            e[0] = s[0] - 1
        else:
            ss, se = g["scan_start"].values, g["scan_end"].values
            g = g["scan_Te_index"].values
            i = int(np.flatnonzero(g[1:] == g[:-1])[0])
            ss[i + 1] = se[i]
    ev = _events_copy(small_flow, tmp_path, change)
    assert cli("validate", small_flow["events"], "-q")[0] == 0
    rc, out, err = cli("validate", ev)
    assert rc == 1, (out, err)
    one_error("validate", err, ev, "not inside" if fault == "end before start" else "same detector")
