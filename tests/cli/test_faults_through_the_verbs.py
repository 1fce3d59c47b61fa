"""Issue 16, item by item: a crafted file must not run script, a bad input must not run to
rc 0, and no verb answers with a traceback.

Each test feeds one fault of the issue's list to the verb that met it, through the real
entry point (:func:`grandata.cli.main`, or the console script in a subprocess where a second
process is the point), and checks the exit code and that the one-line message names the file
and the fault. Full disks and read-only folders are real file systems (a small tmpfs mounted
for the test, when this process may mount one; else the test is skipped and
``test_full_disk_by_monkeypatch`` still runs, raising ``ENOSPC`` from the write call).
"""
from __future__ import annotations

import errno
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import xarray as xr


from _io_helpers import cli

ROOT = Path(__file__).resolve().parents[2]




def one_error(verb: str, err: list[str], *words: str) -> str:
    """The one error line of ``verb``, checked for each of ``words``."""
    assert len(err) == 1, err
    line = err[0]
    assert line.startswith(f"grandata {verb}: error: "), line
    assert "Traceback" not in line
    for w in words:
        assert str(w) in line, (w, line)
    return line


def console(*argv: str, env: dict | None = None, **kw) -> subprocess.CompletedProcess:
    """The console script in a subprocess (``python -m grandata.cli``)."""
    e = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    e.update(env or {})
    return subprocess.run([sys.executable, "-m", "grandata.cli", *map(str, argv)],
                          capture_output=True, text=True, env=e, **kw)


@pytest.fixture()
def flow(small_flow, tmp_path) -> dict[str, Path]:
    """Copies of the small valid flow (run, measures, NME, events), free to damage."""
    out = {}
    for k, p in small_flow.items():
        out[k] = tmp_path / p.name
        shutil.copy(p, out[k])
    return out


def rewrite(src: Path, dst: Path, edit) -> Path:
    """``dst`` = ``src`` with ``edit(ds)`` applied to its root (no CF decoding: the values as
    stored); the groups of an NME or events file (schema 2.0) are kept as they are."""
    with xr.open_datatree(src, decode_cf=False) as f:
        tree = f.load()
    if not tree.children:  # a file without groups: as it was written
        with xr.open_dataset(src, decode_cf=False) as f:
            ds = f.load()
        ds = edit(ds) or ds
        ds.to_netcdf(dst)
        return dst
    ds = tree.to_dataset(inherit=False)
    ds = edit(ds) or ds
    tree.dataset = ds
    tree.to_netcdf(dst)
    return dst


def _mount(path: Path, *opts: str) -> bool:
    path.mkdir(parents=True, exist_ok=True)
    if not hasattr(os, "geteuid") or os.geteuid() != 0 or not shutil.which("mount"):
        return False
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", ",".join(opts), "tmpfs", str(path)],
                       capture_output=True)
    return r.returncode == 0


def _umount(path: Path) -> None:
    # lazily if busy: HDF5 keeps the file of a failed write open until this process ends
    if subprocess.run(["umount", str(path)], capture_output=True).returncode:
        subprocess.run(["umount", "-l", str(path)], capture_output=True)


@pytest.fixture()
def full_disk(tmp_path):
    """A real 192 kB tmpfs (skipped where this process cannot mount one)."""
    mnt = tmp_path / "tiny disk"
    if not _mount(mnt, "size=192k"):
        pytest.skip("cannot mount a tmpfs here (not root); see test_full_disk_by_monkeypatch")
    yield mnt
    _umount(mnt)


@pytest.fixture()
def read_only(tmp_path):
    """A real read-only file system (a tmpfs mounted ro), else a folder without write
    permission (for a user who is not root)."""
    mnt = tmp_path / "read only"
    if _mount(mnt, "ro", "size=64k"):
        yield mnt
        _umount(mnt)
        return
    if hasattr(os, "geteuid") and os.geteuid() == 0:
        pytest.skip("root ignores permissions and cannot mount here")
    mnt.mkdir(exist_ok=True)
    mnt.chmod(0o555)
    yield mnt
    mnt.chmod(0o755)


# ------------------------------------------------------------------ 1. script injection
HOSTILE = "nme_x'onerror='document.body.dataset.pwned=1'"


def test_a_crafted_variable_name_runs_no_script_in_chromium(flow, tmp_path) -> None:
    from grandata.report.browser import check_report, find_chromium

    if find_chromium() is None:
        pytest.skip("Chromium not installed (apt-get install chromium)")

    # schema 2.0: the figure and table names come from the groups <path>/<measure>
    with xr.open_datatree(flow["nme"], decode_cf=False) as f:
        tree = f.load()
    crafted = tree["dlm/v_x"].to_dataset(inherit=False)
    crafted.attrs["measure"] = HOSTILE
    tree[f"dlm/{HOSTILE}"] = crafted
    tree["dlm/v_x"].attrs["omega"] = "<svg onload=document.body.dataset.pwned=2>"
    nme = tmp_path / "crafted_nme.nc"
    tree.to_netcdf(nme)
    assert cli("events", nme, "-o", tmp_path / "ev.nc", "-q")[0] == 0
    rc, out, err = cli("report", tmp_path / "ev.nc", "-o", tmp_path / "rep", "-q")
    assert rc == 0, err
    res = check_report(tmp_path / "rep" / "report.html")
    assert "pwned" not in res["dom"].split("<body", 1)[1].split(">", 1)[0], "a script ran"
    assert "data-pwned" not in res["dom"]
    assert res["loaded"] == res["total"] > 10  # every figure, the crafted one's included
    assert any("onerror" in c for c in res["captions"])  # the name is shown, as text
    # the test can fail: the same page with the name written unescaped runs the script
    page = (tmp_path / "rep" / "report.html").read_text()
    bad = tmp_path / "rep" / "unescaped.html"
    bad.write_text(page.replace("</body>", f"<img src='figures/diag_{HOSTILE}.png'></body>"))
    assert "data-pwned" in check_report(bad)["dom"]


def test_every_string_reaching_html_is_escaped_by_one_helper() -> None:
    from grandata.report.html import Markup, element, figure_file

    s = element("img", src=f"figures/{figure_file(HOSTILE)}", alt="a\"b'<c>")
    assert s == ('<img src="figures/nme_x_onerror__document.body.dataset.pwned_1_-'
                 f'{figure_file(HOSTILE)[-12:-4]}.png" alt="a&quot;b&#x27;&lt;c&gt;">')
    assert element("p", "<b>", Markup("<i>ok</i>")) == "<p>&lt;b&gt;<i>ok</i></p>"
    with pytest.raises(ValueError):
        element("img", onerror="x")
    assert figure_file("fig07_detection_counts") == "fig07_detection_counts.png"
    assert figure_file("a/b") != figure_file("a_b")  # unique after replacing


# ------------------------------------------------------------------ 2. replaced or accepted
def test_report_does_not_replace_an_existing_report_without_force(flow, tmp_path) -> None:
    rep = tmp_path / "rep"
    assert cli("report", flow["events"], "-o", rep, "-q")[0] == 0
    before = (rep / "report.html").stat().st_mtime_ns
    rc, _, err = cli("report", flow["events"], "-o", rep, "-q")
    assert rc == 1
    one_error("report", err, "report.html", "exists", "--force")
    assert (rep / "report.html").stat().st_mtime_ns == before
    assert cli("report", flow["events"], "-o", rep, "-q", "--force")[0] == 0
    assert (rep / "report.html").stat().st_mtime_ns != before
    assert sorted(p.name for p in rep.iterdir()) == [".grandata-report-manifest.json", "figures",
                                                     "report.html"]  # and its manifest


@pytest.mark.parametrize("fault, words", [
    ("duplicated time", ["time", "duplicated at index 5"]),
    ("float32 v_x", ["'v_x'", "float32", "float64"]),
])
@pytest.mark.parametrize("verb, stage", [("models", "measures"), ("events", "nme")])
def test_models_and_events_refuse_what_validate_refuses(flow, tmp_path, fault, words, verb,
                                                         stage) -> None:
    def edit(ds):
        if fault == "duplicated time":
            t = ds["time"].values.copy()
            t[5] = t[4]
            ds["time"] = ("time", t, ds["time"].attrs)
        else:
            ds["v_x"] = ("time", ds["v_x"].values.astype("float32"), ds["v_x"].attrs)

    bad = rewrite(flow[stage], tmp_path / f"bad_{stage}.nc", edit)
    out = tmp_path / "out.nc"
    rc, _, err = cli(verb, bad, "-o", out, "-q", *(["--paths", "dlm"] if verb == "models" else []))
    assert rc == 1 and not out.exists()
    one_error(verb, err, bad.name, *words)
    rc, _, err = cli("validate", bad)
    assert rc == 1
    one_error("validate", err, bad.name, *words)


def test_a_measure_listed_but_missing_is_refused(flow, tmp_path) -> None:
    bad = rewrite(flow["measures"], tmp_path / "no_w2b0.nc", lambda ds: ds.drop_vars("w2b0"))
    assert "w2b0" in xr.open_dataset(bad).attrs["grandata_measures"]
    rc, _, err = cli("validate", bad)
    one_error("validate", err, "no_w2b0.nc", "'w2b0'", "grandata_measures", "missing")
    rc, _, err = cli("models", bad, "-o", tmp_path / "n.nc", "-q")
    assert rc == 1
    one_error("models", err, "no_w2b0.nc", "'w2b0'", "missing")


# ------------------------------------------------------------------ 3. no tracebacks
def test_lammps_paths_are_quoted_by_one_function(tmp_path) -> None:
    from grandata.sim.engine import lammps_path

    assert lammps_path("/a b/c.restart") == '"/a b/c.restart"'
    assert lammps_path('/a"b/c') == "'/a\"b/c'"
    assert lammps_path("/a\"b'c/d") == '"""/a"b\'c/d"""'
    with pytest.raises(ValueError, match="line break"):
        lammps_path("/a\nb")
    target = tmp_path / "é ü" / "x.restart"
    alias = lammps_path(target, quote=False)
    assert alias.isascii() and os.path.realpath(alias) == str(target.resolve())


def test_simulate_and_demo_with_spaces_and_non_ascii_in_output_and_cache(tmp_path) -> None:
    from grandata.schema import validate

    scene = tmp_path / "tiny.toml"
    scene.write_text("[geometry]\nn_particles = 40\nwidth = 6.0\n[loading]\npreload = 0.2\n"
                     "[protocol]\nframes = 40\ntransient = 20.0\n[store]\nchunk_frames = 20\n"
                     "[measures]\nnames = [\"v_x\", \"f_bc\"]\n")
    # an ASCII path with a space, a comment and a variable sign is quoted; a non-ASCII one
    # (the cache, the log) reaches LAMMPS through an ASCII alias
    folder = tmp_path / "out put #$x"
    cache = tmp_path / "cache ü ß"
    out = folder / "run 1.nc"
    env = {"GRANDATA_CACHE": str(cache)}
    r = console("simulate", scene, "-o", out, "-q", "--log", folder / "lammps log é.txt",
                env=env, timeout=600)
    assert r.returncode == 0, r.stderr
    assert validate(out).sizes["time"] == 40
    assert list((cache / "states").glob("*.restart"))
    assert "LAMMPS" in (folder / "lammps log é.txt").read_text()
    assert sorted(p.name for p in folder.iterdir()) == ["lammps log é.txt", "run 1.nc"]
    r = console("simulate", scene, "-o", folder / "é ö" / "run ü.nc", "-q", env=env,
                timeout=600)
    assert r.returncode == 0, r.stderr
    assert sorted(p.name for p in (folder / "é ö").iterdir()) == ["run ü.nc"]
    r = console("demo", "--scene", scene, "-o", folder / "démo dir", "-q", env=env, timeout=600)
    assert r.returncode == 0, r.stderr
    assert validate(folder / "démo dir" / "measures.nc").sizes["time"] == 40


def test_a_run_that_fails_before_recording_leaves_nothing(tmp_path, monkeypatch) -> None:
    from grandata.sim.checks import SimulationError
    from grandata.sim.layer import Layer

    def refuse(cls, *a, **k):
        raise SimulationError("scene 'demo': reading the state: LAMMPS refused it: ERROR: test")

    monkeypatch.setattr(Layer, "from_restart", classmethod(refuse))
    rc, _, err = cli("simulate", "demo", "-o", tmp_path / "run.nc", "--frames", "10", "-q")
    assert rc == 1
    one_error("simulate", err, "LAMMPS refused it")
    assert list(tmp_path.iterdir()) == []  # no RUN.nc.lammps/ asking for --resume


def test_validate_reads_any_hdf5_chunking(flow, tmp_path) -> None:
    src = flow["run"]
    with xr.open_dataset(src, decode_cf=False) as f:
        ds = f.load()
    enc = {v: {"chunksizes": tuple([37 if v in ("x", "y") else 250][:1]
                                   + list(ds[v].shape[1:]))}
           for v in ds.variables if ds[v].dims[:1] == ("time",) and ds[v].ndim}
    ds.to_netcdf(tmp_path / "rechunked.nc", encoding=enc)
    rc, out, err = cli("validate", tmp_path / "rechunked.nc")
    assert rc == 0 and out.startswith("valid:"), err
    assert cli("measures", tmp_path / "rechunked.nc", "-o", tmp_path / "m.nc", "-q",
               "--only", "v_x")[0] == 0


@pytest.mark.parametrize("text, words", [
    (b"[geometry]\nwidth = \xff\n", ["not UTF-8", "offset 19"]),
    (None, ["is a folder"]),
    (b"[geometry]\nwidth = inf\n", ["[geometry] width", "finite", "inf"]),
    (b"[protocol]\nmax_relax_time = inf\n", ["[protocol] max_relax_time", "finite"]),
    (b"[material]\nmu = inf\n", ["[material] mu", "finite"]),
    (b"[material]\nmu_wall = inf\n", ["[material] mu_wall", "finite"]),
    (b"[material]\ngamma_t_ratio = inf\n", ["[material] gamma_t_ratio", "finite"]),
    (b"[protocol]\ncompress_drag = inf\n", ["[protocol] compress_drag", "finite"]),
    (b"[protocol]\nrelax_ratio = inf\n", ["[protocol] relax_ratio", "finite"]),
    (b"[loading]\nk_spring = -inf\n", ["[loading] k_spring", "finite"]),
    (b"", ["is empty"]),
    (b"[scene]\nname = \"x\"\n", ["no simulation table", "defaults"]),
])
def test_bad_scenes_are_refused_before_anything_runs(tmp_path, text, words, monkeypatch) -> None:
    """Refused before LAMMPS is started (asserted on what ran, not on seconds: issue 21,
    tests that hold under load): starting LAMMPS would be an internal error here."""
    import grandata.sim.engine as engine

    def no_lammps():
        raise AssertionError("LAMMPS was started for a bad scene")

    monkeypatch.setattr(engine, "load_lammps", no_lammps)
    scene = tmp_path / "bad.toml"
    if text is None:
        scene.mkdir()
    else:
        scene.write_bytes(text)
    rc, _, err = cli("simulate", scene, "-o", tmp_path / "run.nc", "-q")
    assert rc == 1, err
    one_error("simulate", err, "bad.toml", *words)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.toml"]  # nothing left


@pytest.mark.parametrize("content, words", [
    (None, ["no such file"]),
    (b"", ["not a readable netCDF file", "empty"]),
    (b"time,v_x\n0,1e-3\n", ["not a readable netCDF file", "another format"]),
    ("truncate", ["not a readable netCDF file", "truncated"]),
    ("run", ["is a raw run", "not an events file", "grandata measures"]),
    ("nme", ["is an NME file", "not an events file", "grandata events"]),
])
def test_report_and_models_answer_bad_inputs_in_one_line(flow, tmp_path, content, words) -> None:
    bad = tmp_path / "input.nc"
    if content == "truncate":
        bad.write_bytes(flow["events"].read_bytes()[:20000])
    elif content in ("run", "nme"):
        shutil.copy(flow[content], bad)
    elif content is not None:
        bad.write_bytes(content)
    rc, _, err = cli("report", bad, "-o", tmp_path / "rep", "-q")
    assert rc == 1
    one_error("report", err, "input.nc", *words)
    assert not (tmp_path / "rep").exists()
    if content not in (None, "run", "nme"):
        rc, _, err = cli("models", bad, "-o", tmp_path / "n.nc", "-q")
        one_error("models", err, "input.nc", *words)


def test_full_disk_is_a_plain_sentence_for_every_writer(flow, full_disk, tmp_path) -> None:
    from grandata.io import RunWriter
    from grandata.io.atomic import OutputError
    from _io_helpers import ATTRS, MASS, RADIUS, ROLE, tiny_frames

    # fill the disk but 16 kB: every output below is larger
    free = shutil.disk_usage(full_disk).free
    (full_disk / "filler.bin").write_bytes(b"\0" * (free - 16 * 1024))

    cases = {
        "models": ["models", flow["measures"], "-o", full_disk / "nme.nc", "--paths", "dlm"],
        "events": ["events", flow["nme"], "-o", full_disk / "ev.nc"],
        "report": ["report", flow["events"], "-o", full_disk / "rep"],
        "export": ["export", flow["run"], "--to", "extxyz", "-o", full_disk / "run.xyz"],
        "measures": ["measures", flow["run"], "-o", full_disk / "m.nc"],
    }
    for verb, argv in cases.items():
        rc, _, err = cli(*argv, "-q")
        assert rc == 1, (verb, err)
        one_error(verb, err, str(full_disk), "is full", "free", "write elsewhere")
        left = sorted(p.name for p in full_disk.iterdir())
        assert left == ["filler.bin"], (verb, left)  # no partial output, no figures/
    # the raw-run writer of simulate and ingest: its part files on the full disk
    with pytest.raises(OutputError, match="is full") as e:
        with RunWriter(full_disk / "run.nc", radius=RADIUS, mass=MASS, role=ROLE,
                       attrs=ATTRS, max_contacts=2000, chunk_frames=40) as w:
            for f in tiny_frames(400):
                w.append(**f)
    assert e.value.errno == errno.ENOSPC and "run.nc" in str(e.value)
    # simulate refuses at once a run that cannot fit, saying how much it needs
    rc, _, err = cli("simulate", "demo", "-o", full_disk / "big.nc", "--frames", "100000", "-q")
    one_error("simulate", err, "big.nc", "needs about", "GB", "free", "--frames")


def test_full_disk_by_monkeypatch(flow, tmp_path, monkeypatch) -> None:
    """The same sentence where no tmpfs can be mounted: the netCDF write raises ENOSPC."""
    def full(self, path, *a, **k):
        Path(path).write_bytes(b"\0" * 1000)  # a partial file, to be removed
        raise OSError(errno.ENOSPC, "No space left on device", str(path))

    monkeypatch.setattr(xr.Dataset, "to_netcdf", full)
    monkeypatch.setattr(xr.DataTree, "to_netcdf", full)  # NME / events files of schema 2.0
    rc, _, err = cli("models", flow["measures"], "-o", tmp_path / "n_out.nc", "--paths", "dlm",
                     "-q")
    assert rc == 1
    one_error("models", err, "n_out.nc", "is full", "write elsewhere")
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        p.name for p in flow.values())


def test_read_only_output_folders(flow, read_only) -> None:
    cases = {
        "models": ["models", flow["measures"], "-o", read_only / "nme.nc", "--paths", "dlm"],
        "report": ["report", flow["events"], "-o", read_only / "rep"],
        "simulate": ["simulate", "demo", "-o", read_only / "run.nc", "--frames", "10"],
        "demo": ["demo", "--scene", flow["scene"], "-o", read_only / "demo", "--frames", "10"],
    }
    for verb, argv in cases.items():
        rc, _, err = cli(*argv, "-q")
        assert rc == 1, (verb, err)
        line = one_error(verb, err, str(read_only), "cannot be written")
        assert "read-only file system" in line or "permission denied" in line, line


def test_a_second_run_into_the_same_place_says_so_and_exits(tmp_path) -> None:
    out = tmp_path / "run.nc"
    first = subprocess.Popen([sys.executable, "-m", "grandata.cli", "simulate", "demo", "-o",
                              str(out), "--frames", "5000", "-q"],
                             env=dict(os.environ, PYTHONPATH=str(ROOT)),
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    lock = tmp_path / ".run.nc.lock"
    for _ in range(600):
        if lock.exists() and lock.read_text().strip():
            break
        time.sleep(0.05)
    second = console("simulate", "demo", "-o", out, "--frames", "5000", "-q", timeout=120)
    assert second.returncode == 1
    one_error("simulate", second.stderr.splitlines(), "run.nc", "another grandata process",
              f"pid {first.pid}", "grandata simulate demo")
    assert first.wait(timeout=600) == 0, first.stderr.read()
    from grandata.schema import validate

    assert validate(out).sizes["time"] == 5000
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.nc"]  # no lock, no temporary


def test_a_second_pipeline_into_the_same_folder_says_so(small_flow, tmp_path) -> None:
    folder = tmp_path / "demo"
    holder = subprocess.Popen(
        [sys.executable, "-c", "import sys, time\nfrom grandata.io.atomic import output_lock\n"
         f"with output_lock({str(folder)!r}, folder=True):\n    print('held', flush=True)\n"
         "    time.sleep(60)"], env=dict(os.environ, PYTHONPATH=str(ROOT)),
        stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        rc, _, err = cli("demo", "--scene", small_flow["scene"], "-o", folder, "--frames", "10",
                         "-q")
        assert rc == 1
        one_error("demo", err, "demo", "another grandata process", f"pid {holder.pid}")
        assert sorted(p.name for p in folder.iterdir()) == [".grandata.lock"]  # nothing else
    finally:
        holder.kill()
        holder.wait()


def test_temporary_names_are_unique_and_leftovers_are_removed(tmp_path) -> None:
    from grandata.io.atomic import atomic_output, temp_path

    out = tmp_path / "x.nc"
    assert temp_path(out) != temp_path(out)
    stale = tmp_path / "x.nc.tmp-1-abcdef"  # what a killed writer left
    stale.write_text("half")
    (tmp_path / "x.nc.tmp").write_text("older")
    with atomic_output(out) as tmp:
        assert tmp.parent == tmp_path and tmp.name.startswith("x.nc.tmp-")
        tmp.write_text("done")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["x.nc"]
    with pytest.raises(FileExistsError, match="--force"):
        with atomic_output(out):
            pass


# ------------------------------------------------------------------ 4. messages
def test_messages_name_the_option_and_the_stage(flow, tmp_path) -> None:
    from grandata.io import write_dataset

    ds = xr.load_dataset(flow["measures"])
    with pytest.raises(FileExistsError, match="use --force") as e:
        write_dataset(ds, flow["nme"])
    assert "--overwrite" not in str(e.value)
    scene = tmp_path / "scene.toml"
    scene.write_text("[models.v_x]\ndelta = 1.5\n")
    rc, _, err = cli("models", flow["measures"], "-o", tmp_path / "n.nc", "--scene", scene, "-q")
    one_error("models", err, "scene.toml", "[models.v_x]", "delta", "1.5")
    rc, _, err = cli("events", flow["measures"], "-o", tmp_path / "e.nc", "-q")
    one_error("events", err, "measures.nc", "is a measures file", "not an NME file",
              "grandata models")
    rc, _, err = cli("measures", flow["measures"], "-o", tmp_path / "m.nc", "-q")
    one_error("measures", err, "measures.nc", "not a raw run", "grandata simulate")
    rc, _, err = cli("validate", tmp_path)
    one_error("validate", err, str(tmp_path), "is a folder")
    assert "bytes" not in err[0]


def test_huge_frame_counts_are_estimated_and_refused(tmp_path) -> None:
    scene = tmp_path / "big.toml"
    scene.write_text("[protocol]\nframes = 1e12\n")
    rc, _, err = cli("simulate", scene, "-o", tmp_path / "run.nc")
    assert rc == 1
    assert err[0].startswith("grandata simulate: note: 1,000,000,000,000 frames of 440 "
                             "particles: about ") and "PB" in err[0]
    one_error("simulate", err[1:], "run.nc", "needs about", "PB", "free")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["big.toml"]


def test_internal_errors_are_one_line_and_debug_shows_the_traceback(flow, tmp_path,
                                                                      monkeypatch) -> None:
    import grandata.models.dataset as dataset

    def boom(*a, **k):
        raise KeyError("a bug")

    monkeypatch.setattr(dataset, "fit_path", boom)  # every model fit goes through it
    args = ["models", flow["measures"], "-o", tmp_path / "n.nc", "-q"]
    rc, _, err = cli(*args)
    assert rc == 70 and len(err) == 1
    assert err[0].startswith("grandata models: internal error (a bug in grandata): KeyError")
    assert "--debug" in err[0]
    with pytest.raises(KeyError):
        cli(*args, "--debug")


# ------------------------------------------------------------------ 5. low
def test_a_huge_global_attribute_is_not_carried_into_outputs(flow, tmp_path) -> None:
    def big(ds):
        ds.attrs["comment"] = "x" * 2_000_000

    run = rewrite(flow["run"], tmp_path / "big_attr.nc", big)
    rc, _, err = cli("measures", run, "-o", tmp_path / "m.nc", "--only", "v_x")
    assert rc == 0, err
    assert any("left out global attribute" in e and "'comment'" in e for e in err), err
    assert "comment" not in xr.open_dataset(tmp_path / "m.nc").attrs
    assert (tmp_path / "m.nc").stat().st_size < 200_000


def test_series_too_short_or_all_nan_are_said(flow, tmp_path) -> None:
    from grandata.models import run
    from grandata.models.uc import run_uc

    for y in (np.array([3.0]), np.full(50, np.nan)):
        with pytest.warns(UserWarning, match="finite sample"):
            assert np.isnan(run(y, "v_x").nme.values).all()
        with pytest.raises(ValueError, match="at least 2"):
            run_uc(y, "v_x")
    def nan(ds):
        ds["f_plr"] = ("time", np.full(ds.sizes["time"], np.nan), ds["f_plr"].attrs)

    bad = rewrite(flow["measures"], tmp_path / "nan_f_plr.nc", nan)
    rc, _, err = cli("models", bad, "-o", tmp_path / "n.nc", "--only", "f_plr", "--paths",
                     "dlm", "-q")
    assert rc == 1
    one_error("models", err, "nan_f_plr.nc", "f_plr", "0 finite sample")


# ------------------------------------------------------------------ live and export
def test_live_run_is_locked_and_quoted_like_any_other(tmp_path) -> None:
    from grandata.live import live_paths

    folder = tmp_path / "live é x"
    out = folder / "run.nc"
    r = console("simulate", "demo", "-o", out, "--frames", "600", "--live", "-q", timeout=600)
    assert r.returncode == 0, r.stderr
    paths = live_paths(out)
    for name, p in paths.items():
        if p.suffix == ".nc" and name != "fused":  # RUN.fused.nc: only with [live] fused_model
            assert cli("validate", p)[0] == 0, p
    assert not paths["fused"].exists()
    rc, _, err = cli("simulate", "demo", "-o", out, "--frames", "600", "--live", "-q")
    one_error("simulate", err, "run.nc", "exists", "--force")


def test_export_refuses_damaged_frames(flow, tmp_path) -> None:
    def nan(ds):
        x = ds["x"].values.copy()
        x[300, 4] = np.nan
        ds["x"] = (ds["x"].dims, x, ds["x"].attrs)

    bad = rewrite(flow["run"], tmp_path / "nan_x.nc", nan)
    rc, _, err = cli("export", bad, "--to", "extxyz", "-o", tmp_path / "x.xyz", "-q",
                     "--frames", "250:350")
    assert rc == 1 and not (tmp_path / "x.xyz").exists()
    one_error("export", err, "nan_x.nc", "'x'", "not finite", "time index 300")
    assert cli("export", bad, "--to", "extxyz", "-o", tmp_path / "x.xyz", "-q",
               "--frames", "0:50")[0] == 0
