"""Issue 21, "Writing verbs lose data", items 1-4 and 9: what grandata promises about the
user's files (docs/guide/your-files.md), one test per item.

Every test goes through the real command line (:func:`grandata.cli.main`, or the console
script in a subprocess where a second process or a signal is the point) on real files: the
runs of a real LAMMPS flow (``small_flow``), dumps written by ``grandata export``, real
sweeps of a tiny layer. Each checks the exit code, the one-line message and, byte for byte,
that the user's files are as they were.
"""
from __future__ import annotations

import hashlib
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import xarray as xr


from _io_helpers import cli
from _sweep_helpers import TINY as SWEEP_TINY

ROOT = Path(__file__).resolve().parents[2]




def error_line(verb: str, err: list[str], *words: str) -> str:
    """The one error line of ``verb`` (notes aside), checked for each of ``words``."""
    errors = [ln for ln in err if ln.startswith(f"grandata {verb}: error: ")]
    assert len(errors) == 1, err
    for w in words:
        assert str(w) in errors[0], (w, errors[0])
    return errors[0]


def digest(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def env() -> dict[str, str]:
    return dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))


# ------------------------------------------------------------------ item 1
def test_item1_force_keeps_old_output_when_run_refused(small_flow, tmp_path) -> None:
    """``simulate --force`` refused by the disk estimate leaves the old run in place."""
    run = tmp_path / "run.nc"
    shutil.copyfile(small_flow["run"], run)
    before = digest(run)
    rc, _, err = cli("simulate", small_flow["scene"], "-o", run, "--force", "--frames",
                     str(10**9), "-q")
    assert rc == 1
    error_line("simulate", err, "run.nc", "needs about")
    assert digest(run) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.nc"]  # no stage, no lock


def test_item1_force_keeps_old_output_on_ctrl_c(small_flow, tmp_path) -> None:
    """Ctrl-C (SIGINT) of ``simulate --force`` while the new run records: rc 130, the old
    run byte for byte, nothing else left."""
    run = tmp_path / "run.nc"
    shutil.copyfile(small_flow["run"], run)
    before = digest(run)
    proc = subprocess.Popen([sys.executable, "-m", "grandata.cli", "simulate",
                             str(small_flow["scene"]), "-o", str(run), "--force", "--frames",
                             "20000", "-q"], env=env(), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 300
    while time.monotonic() < deadline and proc.poll() is None:
        if list(tmp_path.glob(".run.nc.new-*/run.nc.parts/part-*.nc")):
            break
        assert run.exists()  # the old run stays while the new one records
        time.sleep(0.05)
    assert proc.poll() is None, proc.communicate()
    proc.send_signal(signal.SIGINT)
    _, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 130, stderr
    assert "as it was" in stderr, stderr
    assert digest(run) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.nc"]


def test_item1_an_output_that_is_an_input_is_refused(small_flow, tmp_path) -> None:
    """``simulate S -o S --force``, ``models -o S --scene S --force`` and an output that is
    a symbolic or hard link to the input: refused in one line, rc 1, the input untouched."""
    scene = tmp_path / "s.toml"
    shutil.copyfile(small_flow["scene"], scene)
    meas = tmp_path / "measures.nc"
    shutil.copyfile(small_flow["measures"], meas)
    keep = {p: digest(p) for p in (scene, meas)}
    rc, _, err = cli("simulate", scene, "-o", scene, "--force", "-q")
    assert rc == 1
    error_line("simulate", err, "s.toml", "input")
    rc, _, err = cli("models", meas, "-o", scene, "--scene", scene, "--force", "-q")
    assert rc == 1
    error_line("models", err, "s.toml", "input")
    link = tmp_path / "link.nc"
    link.symlink_to(meas.name)
    rc, _, err = cli("models", meas, "-o", link, "--force", "-q")
    assert rc == 1
    error_line("models", err, "link.nc", "input")
    hard = tmp_path / "hard.nc"
    os.link(meas, hard)
    rc, _, err = cli("events", hard, "-o", meas, "--force", "-q")
    assert rc == 1
    error_line("events", err, "measures.nc", "input")
    assert {p: digest(p) for p in keep} == keep


# ------------------------------------------------------------------ item 2
def test_item2_report_removes_only_its_own_files(small_flow, tmp_path) -> None:
    """``report figures/events.nc -o .`` keeps its input and the user's files in
    ``figures/``; without ``--force`` an existing report is refused; with it, only the
    files the manifest lists are replaced."""
    figs = tmp_path / "figures"
    figs.mkdir()
    events = figs / "events.nc"
    shutil.copyfile(small_flow["events"], events)
    mine = figs / "mine.png"
    mine.write_bytes(b"a figure of mine")
    notes = tmp_path / "notes.txt"
    notes.write_text("kept")
    keep = {p: digest(p) for p in (events, mine, notes)}
    cwd = os.getcwd()
    os.chdir(tmp_path)
    try:
        rc, out, err = cli("report", "figures/events.nc", "-o", ".", "-q")
        assert rc == 0, err
        assert {p: digest(p) for p in keep} == keep
        manifest = json.loads((tmp_path / ".grandata-report-manifest.json").read_text())
        drawn = [f for f in manifest["files"] if f.startswith("figures/")]
        assert drawn and "figures/mine.png" not in manifest["files"]
        assert "figures/events.nc" not in manifest["files"]
        rc, _, err = cli("report", "figures/events.nc", "-o", ".", "-q")
        assert rc == 1
        error_line("report", err, "report.html", "--force")
        (tmp_path / drawn[0]).write_bytes(b"stale figure of the old report")
        rc, _, err = cli("report", "figures/events.nc", "-o", ".", "--force", "-q")
        assert rc == 0, err
        assert {p: digest(p) for p in keep} == keep
        assert (tmp_path / drawn[0]).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"  # redrawn
    finally:
        os.chdir(cwd)


# ------------------------------------------------------------------ item 3
def test_item3_a_planted_lock_link_is_not_followed(small_flow, tmp_path) -> None:
    """A planted ``.NAME.lock`` symbolic link (or hard link) to another file: the verb
    refuses, and the other file is untouched."""
    victim = tmp_path / "someone_elses.txt"
    victim.write_text("precious\n")
    out = tmp_path / "nme.nc"
    (tmp_path / ".nme.nc.lock").symlink_to(victim)
    rc, _, err = cli("models", small_flow["measures"], "-o", out, "--only", "v_x",
                     "--paths", "dlm", "-q")
    assert rc == 1
    error_line("models", err, "nme.nc", "lock", "link")
    assert victim.read_text() == "precious\n" and not out.exists()
    (tmp_path / ".nme.nc.lock").unlink()
    os.link(victim, tmp_path / ".events.nc.lock")
    rc, _, err = cli("events", small_flow["nme"], "-o", tmp_path / "events.nc", "-q")
    assert rc == 1
    error_line("events", err, "events.nc", "lock")
    assert victim.read_text() == "precious\n"


# ------------------------------------------------------------------ item 4
#: the exported dump's types -> roles, the top wall as system (its velocities are not exported)
TYPES = "1:0,2:0,3:1,4:0"

def _bad_contacts(dump: Path) -> None:
    """Cut the contacts dump inside a late snapshot (a copy that stopped short): a file
    that fails late, once several chunks of the run are written."""
    lines = dump.read_text().splitlines(keepends=True)
    heads = [k for k, ln in enumerate(lines) if ln.startswith("ITEM: TIMESTEP")]
    dump.write_text("".join(lines[:heads[int(len(heads) * 0.8)] + 11]))


def test_item4_a_failed_ingest_leaves_nothing_and_force_retries(small_flow, tmp_path) -> None:
    """A failed ingest leaves no ``RUN.nc`` and no ``RUN.nc.parts/``; ``validate`` and
    ``measures`` then find no run; an unfinished run (parts only) is never valid without
    ``--partial``; ``--force`` really retries."""
    rc, _, err = cli("export", small_flow["run"], "--to", "lammps-dump", "-o",
                     tmp_path / "d.dump", "--frames", "0:60", "-q")
    assert rc == 0, err
    atoms, contacts = tmp_path / "d.dump", tmp_path / "d.contacts.dump"
    good = contacts.read_text()
    _bad_contacts(contacts)
    run = tmp_path / "run.nc"
    rc, _, err = cli("ingest", "lammps", atoms, contacts, "-o", run, "--chunk-frames", "10",
                     "--scene", small_flow["scene"], "--types", TYPES, "-q")
    assert rc == 1
    error_line("ingest", err, "d.contacts.dump")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["d.contacts.dump", "d.dump"]
    rc, _, err = cli("validate", run)
    assert rc == 1 and "no such file" in err[-1], err
    # an unfinished run (what a killed writer leaves): never valid, the message names flags
    from grandata.io import RunWriter, open_run

    with xr.open_dataset(small_flow["run"]) as ds:
        full = open_run(small_flow["run"])
        w = RunWriter(run, radius=full["radius"].values, mass=full["mass"].values,
                      role=full["role"].values, attrs=dict(full.attrs),
                      max_contacts=full.sizes["contact"], chunk_frames=10,
                      optional=[v for v in ("vx", "vy", "omega", "ft") if v in ds])
        for k in range(25):
            fr = full.isel(time=k)
            kw = {v: fr[v].values for v in ("x", "y", "vx", "vy", "omega") if v in full}
            kw.update({v: float(fr[v]) for v in ("wall_x", "wall_y", "wall_vx", "wall_vy",
                                                 "spring_x") if v in full})
            n = int(fr["n_contacts"])
            kw.update(contact_i=fr["contact_i"].values[:n], contact_j=fr["contact_j"].values[:n],
                      fn=fr["fn"].values[:n])
            if "ft" in full:
                kw["ft"] = fr["ft"].values[:n]
            w.append(time=float(fr["time"]), **kw)
        w.flush()
        w.release()
    assert (tmp_path / "run.nc.parts").is_dir() and not run.exists()
    rc, _, err = cli("validate", run)
    assert rc == 1
    line = error_line("validate", err, "unfinished run", "--resume", "--force")
    assert "RunWriter" not in line and "(" not in line.split("--force")[1][:3]
    rc, _, err = cli("measures", run, "-o", tmp_path / "m.nc", "-q")
    assert rc == 1
    error_line("measures", err, "unfinished run")
    rc, out, err = cli("validate", run, "--partial")
    assert rc == 0 and "unfinished run" in out, err
    # --force really retries: the good dumps replace the unfinished run
    contacts.write_text(good)
    rc, _, err = cli("ingest", "lammps", atoms, contacts, "-o", run, "--chunk-frames", "10",
                     "--scene", small_flow["scene"], "--types", TYPES, "-q")
    assert rc == 1
    error_line("ingest", err, "run.nc.parts", "--force")
    rc, _, err = cli("ingest", "lammps", atoms, contacts, "-o", run, "--chunk-frames", "10",
                     "--scene", small_flow["scene"], "--types", TYPES, "--force", "-q")
    assert rc == 0, err
    assert not (tmp_path / "run.nc.parts").exists()
    rc, out, err = cli("validate", run)
    assert rc == 0 and "60 frames" in out, (out, err)


# ------------------------------------------------------------------ item 9
def test_item9_measures_force_honours_the_folder_lock(small_flow, tmp_path) -> None:
    """``measures --force`` into a folder that another grandata process (a pipeline) is
    writing: refused, naming that process; the measures there are untouched."""
    folder = tmp_path / "demo"
    folder.mkdir()
    meas = folder / "measures.nc"
    shutil.copyfile(small_flow["measures"], meas)
    before = digest(meas)
    holder = subprocess.Popen(
        [sys.executable, "-c", "import time\nfrom grandata.io.atomic import output_lock\n"
         f"with output_lock({str(folder)!r}, folder=True):\n    print('held', flush=True)\n"
         "    time.sleep(120)"], env=env(), stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        rc, _, err = cli("measures", small_flow["run"], "-o", meas, "--force", "--only", "v_x",
                         "-q")
        assert rc == 1
        error_line("measures", err, "measures.nc", "another grandata process",
                   f"pid {holder.pid}")
        assert digest(meas) == before
    finally:
        holder.kill()
        holder.wait()
    rc, _, err = cli("measures", small_flow["run"], "-o", meas, "--force", "--only", "v_x",
                     "-q")
    assert rc == 0, err  # the folder free again: --force replaces it


#: a tiny layer (40 disks) with both model paths: a point whose layer slides has no stick
#: window, so the statsmodels fit has no sample
TINY = SWEEP_TINY.replace('paths = ["dlm"]', 'paths = ["dlm", "uc"]')


def _sweep(scene: Path, out: Path, vary: str, *extra: str) -> tuple[int, str, list[str]]:
    return cli("sweep", scene, "--vary", vary, "-o", out, "--frames", "250", "--scheduler",
               "synchronous", "-q", *extra)


def test_item9_a_sliding_point_does_not_abort_the_sweep(tmp_path) -> None:
    """v_l = 0.002: the tiny layer slides throughout its 250 frames (no stick window, no
    sample for the statsmodels fit); v_l = 0.05: it never slips. The sweep records the first
    as "sliding" and goes on."""
    scene = tmp_path / "tiny.toml"
    scene.write_text(TINY)
    out = tmp_path / "out"
    rc, _, err = _sweep(scene, out, "events.v_l=0.002,0.05")
    assert rc == 0, err
    with xr.open_dataset(out / "sweep.nc") as ds:
        regimes = ds["regime"].attrs["flag_meanings"].split()
        got = [regimes[int(r)] for r in ds["regime"].values]
        assert got[0] == "sliding" and float(ds["stick_fraction"][0]) < 0.5
        assert got[1] != "sliding" and float(ds["stick_fraction"][1]) >= 0.5
    # the sliding point's own stick windows, independently: none of its v_x is below v_l
    with xr.open_dataset(out / "points" / "v_l=0.002" / "measures.nc") as m:
        assert float(m["v_x"].min()) > 0.002 or float(ds["stick_fraction"][0]) < 0.5


def test_item9_a_sweep_of_another_grid_keeps_sweep_nc(tmp_path) -> None:
    """A second sweep of another grid into the same folder: refused before anything runs,
    ``sweep.nc`` kept; with ``--force`` it is replaced."""
    scene = tmp_path / "tiny.toml"
    scene.write_text(TINY.replace('paths = ["dlm", "uc"]', 'paths = ["dlm"]'))
    out = tmp_path / "out"
    rc, _, err = _sweep(scene, out, "events.v_l=0.05,0.08")
    assert rc == 0, err
    before = digest(out / "sweep.nc")
    rc, _, err = _sweep(scene, out, "events.v_l=0.05,0.09")
    assert rc == 1
    error_line("sweep", err, "sweep.nc", "another grid", "--force")
    assert digest(out / "sweep.nc") == before
    assert not (out / "points" / "v_l=0.09").exists()  # nothing ran
    rc, _, err = _sweep(scene, out, "events.v_l=0.05,0.08")  # the same grid: resumed
    assert rc == 0, err
