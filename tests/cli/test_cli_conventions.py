"""The command line speaks in its own terms and keeps the habits of the ecosystem (issue 26).

Messages that reach a CLI user name CLI flags (``--dt``, ``--resume``), never Python
keyword arguments or calls (``dt=``, ``RunWriter.resume(...)``).
"""
from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

GRANDATA = [sys.executable, "-m", "grandata.cli"]
#: a Python keyword argument or call in a message: ``dt=``, ``clip_attractive=True``,
#: ``attrs['dt']``, ``RunWriter.resume(``
PYTHONIC = re.compile(r"(?<![-\w])[a-z_]+=(?:True|False|None|,|\)|$)|\battrs\[|\w\.\w+\(|"
                      r"\bgive [a-z_]+=")


def _cli(*args: str, **kw) -> subprocess.CompletedProcess:
    return subprocess.run(GRANDATA + [str(a) for a in args], capture_output=True, text=True,
                          **kw)


def _dumps(d: Path) -> tuple[Path, Path]:
    """Two frames of two touching disks as LAMMPS text dumps (with a negative force)."""
    atoms, contacts = d / "a.dump", d / "c.dump"
    a, c = [], []
    for step in (0, 10):
        a += ["ITEM: TIMESTEP", str(step), "ITEM: NUMBER OF ATOMS", "2",
              "ITEM: BOX BOUNDS pp ff pp", "0 4", "0 4", "-0.5 0.5",
              "ITEM: ATOMS id type radius x y", "1 1 0.5 1.0 1.0", "2 1 0.5 1.99 1.0"]
        c += ["ITEM: TIMESTEP", str(step), "ITEM: NUMBER OF ENTRIES", "1",
              "ITEM: BOX BOUNDS pp ff pp", "0 4", "0 4", "-0.5 0.5",
              "ITEM: ENTRIES c_p[1] c_p[2] c_f[1]", f"1 2 {-0.1 if step else 0.2}"]
    atoms.write_text("\n".join(a) + "\n")
    contacts.write_text("\n".join(c) + "\n")
    return atoms, contacts


def test_ingest_messages_name_cli_flags(tmp_path: Path) -> None:
    atoms, contacts = _dumps(tmp_path)
    out = tmp_path / "run.nc"
    res = _cli("ingest", "lammps", atoms, contacts, "-o", out)  # no --dt
    assert res.returncode == 1 and "--dt" in res.stderr, res.stderr
    assert not PYTHONIC.search(res.stderr), res.stderr
    res = _cli("ingest", "lammps", atoms, contacts, "-o", out, "--dt", "0.01")  # fn < 0
    assert res.returncode == 1 and "--clip-attractive" in res.stderr, res.stderr
    assert "limit_damping" in res.stderr and not PYTHONIC.search(res.stderr), res.stderr
    (tmp_path / "run.nc.parts").mkdir()  # what a killed ingest leaves
    res = _cli("ingest", "lammps", atoms, contacts, "-o", out, "--dt", "0.01",
               "--clip-attractive")
    assert res.returncode == 1 and "run.nc.parts" in res.stderr, res.stderr
    assert "RunWriter" not in res.stderr and not PYTHONIC.search(res.stderr), res.stderr


@pytest.mark.parametrize("text", [
    "give dt=, a scene", "Pass clip_attractive=True", "RunWriter.resume('x.nc')",
    "attrs['dt']", "--resume (resume=True)"])
def test_the_pythonic_pattern_catches_keyword_arguments(text: str) -> None:
    assert PYTHONIC.search(text)


@pytest.mark.parametrize("text", ["give --dt, a scene (--scene) or --attr dt=VALUE",
                                  "--clip-attractive to store max(fn, 0)"])
def test_the_pythonic_pattern_spares_flags(text: str) -> None:
    assert not PYTHONIC.search(text)


@pytest.mark.parametrize("code", [
    "from grandata.sim.lmp import lammps\nlmp = lammps(cmdargs=['-screen', 'none', '-log', 'none'])",
    "import grandata.sim\nlmp = grandata.sim.lammps(cmdargs=['-screen', 'none', '-log', 'none'])",
])
def test_the_packages_lammps_is_importable_for_a_users_script(code: str, tmp_path: Path) -> None:
    """A fresh interpreter (no grandata loader run before): the user's own LAMMPS script
    runs -- ``from lammps import lammps`` alone fails in a venv (libmpi.so.12)."""
    script = code + """
lmp.commands_string('''
units lj
dimension 2
atom_style sphere
region box block 0 4 0 4 -0.5 0.5
create_box 1 box
create_atoms 1 single 1.0 1.0 0.0
create_atoms 1 single 2.5 1.0 0.0
''')
print(lmp.get_natoms(), lmp.has_style("pair", "granular"))
import lammps  # the plain module now imports too
print(lammps.__name__)
lmp.close()
"""
    res = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                         cwd=tmp_path, timeout=300)
    assert res.returncode == 0, res.stderr
    assert res.stdout.split() == ["2", "True", "lammps"]


# ------------------------------------------------------------------ the CLI's habits
def test_bare_grandata_prints_usage_on_stderr_with_rc_2() -> None:
    res = _cli()
    assert res.returncode == 2 and res.stdout == ""
    assert res.stderr.startswith("usage: grandata") and "demo" in res.stderr
    assert _cli("--help").returncode == 0


def test_global_options_before_the_verb(tmp_path: Path) -> None:
    from _io_helpers import write_tiny_run

    run = write_tiny_run(tmp_path / "tiny.nc")
    for opts in (["-q"], ["--debug"], ["-v"], ["-vv"], ["--log-level", "info"],
                 ["-q", "--log-level=warning"]):
        res = _cli(*opts, "export", run, "--to", "extxyz", "-o", tmp_path / "a.xyz", "--force")
        assert res.returncode == 0, (opts, res.stderr)
        assert res.stdout.startswith("grandata export: wrote "), opts
    # -v logs on stderr (Python logging of the libraries), after the verb too
    res = _cli("export", run, "--to", "extxyz", "-o", tmp_path / "a.xyz", "--force", "-vv")
    assert res.returncode == 0 and res.stdout.startswith("grandata export: wrote ")
    assert _cli("--bogus", "demo").returncode == 2
    assert _cli("--log-level", "loud", "validate", run).returncode == 2


def test_shell_completion_knows_every_verb_and_option() -> None:
    res = _cli("completion", "bash")
    assert res.returncode == 0, res.stderr
    from grandata.cli import VERBS

    for word in list(VERBS) + ["--slice", "--bottom-wall", "--lammps-input", "--scheduler",
                               "--log-level"]:
        assert word in res.stdout, word
    assert "_shtab_grandata" in res.stdout
    assert _cli("completion", "zsh").returncode == 0


def test_progress_bars_only_on_a_terminal_and_tqdm_disable(monkeypatch) -> None:
    from grandata import progress

    class Tty:
        def __init__(self, tty: bool) -> None:
            self.tty = tty

        def isatty(self) -> bool:
            return self.tty

        def write(self, s: str) -> int:
            return len(s)

        def flush(self) -> None:
            pass

    monkeypatch.delenv("TQDM_DISABLE", raising=False)
    assert progress.tqdm(total=3, file=Tty(True)).disable is False
    assert progress.tqdm(total=3, file=Tty(False)).disable is True  # a pipe, a log file
    assert progress.tqdm(total=3, file=Tty(True), disable=True).disable is True
    monkeypatch.setenv("TQDM_DISABLE", "1")
    assert progress.tqdm(total=3, file=Tty(True)).disable is True


def test_no_progress_bar_in_a_pipe(tmp_path: Path) -> None:
    """stderr is a pipe here: the export says nothing but its result (no bar, no -q)."""
    from _io_helpers import write_tiny_run

    run = write_tiny_run(tmp_path / "tiny.nc")
    res = _cli("export", run, "--to", "extxyz", "-o", tmp_path / "a.xyz")
    assert res.returncode == 0 and res.stderr == "", res.stderr


def test_the_environment_names_the_scheduler_and_its_dashboard_is_said(tmp_path: Path) -> None:
    """GRANDATA_SCHEDULER and dask's own DASK_SCHEDULER_ADDRESS choose where the work runs
    when --scheduler is not given; a cluster is announced with its dashboard (a note)."""
    import os

    from distributed import LocalCluster
    from _io_helpers import write_tiny_run

    run = write_tiny_run(tmp_path / "tiny.nc")
    env = {k: v for k, v in os.environ.items()
           if k not in ("GRANDATA_SCHEDULER", "DASK_SCHEDULER_ADDRESS")}
    res = subprocess.run(GRANDATA + ["measures", str(run), "-o", str(tmp_path / "a.nc"),
                                     "--only", "v_x", "--workers", "1"],
                         capture_output=True, text=True, env={**env, "GRANDATA_SCHEDULER": "local"})
    assert res.returncode == 0, res.stderr
    assert "note: dask.distributed LocalCluster (1 worker processes): " in res.stderr
    assert "dashboard http" in res.stderr or "no dashboard" in res.stderr
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False, protocol="tcp://",
                      host="127.0.0.1", scheduler_port=0, dashboard_address=":0") as cluster:
        res = subprocess.run(GRANDATA + ["measures", str(run), "-o", str(tmp_path / "b.nc"),
                                         "--only", "v_x"], capture_output=True, text=True,
                             env={**env, "DASK_SCHEDULER_ADDRESS": cluster.scheduler_address})
    assert res.returncode == 0, res.stderr
    assert f"note: dask.distributed at {cluster.scheduler_address}: " in res.stderr
    quiet = subprocess.run(GRANDATA + ["measures", str(run), "-o", str(tmp_path / "c.nc"),
                                       "--only", "v_x", "-q"], capture_output=True, text=True,
                           env={**env, "GRANDATA_SCHEDULER": "synchronous"})
    assert quiet.returncode == 0 and quiet.stderr == "", quiet.stderr


def test_a_run_too_short_for_its_analysis_is_said(short_demo: Path) -> None:
    """`demo --frames 3000` records no offline slip: the pipeline says so before simulating
    (the scene's measured outputs per slip) and after the events (none found)."""
    import warnings

    from grandata import pipeline
    from conftest import DEMO_SCENE

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        pipeline.run(DEMO_SCENE, short_demo, quiet=True, frames=3000)  # every stage reused
    said = [str(w.message) for w in caught if issubclass(w.category, UserWarning)]
    assert any("3000 outputs of the demo scene" in m and "expect 1.1 offline slip" in m
               and "--frames" in m for m in said), said
    assert any(m.startswith("no offline slip in the 3000 outputs") for m in said), said


def test_a_sweep_shows_what_its_running_points_do(tmp_path: Path) -> None:
    """The sweep's bar shows progress inside a point, read from the point's folder: the
    frames its run has recorded so far, then the stage under way."""
    from _io_helpers import ATTRS, MASS, RADIUS, ROLE, tiny_frames
    from grandata.io import RunWriter
    from grandata.sweep.run import point_status

    pt = tmp_path / "p=1"
    pt.mkdir()
    assert point_status(pt) is None  # not started
    (pt / "scene.toml").write_text("")
    assert point_status(pt) == "simulate: preparing"
    w = RunWriter(pt / "run.nc", radius=RADIUS, mass=MASS, role=ROLE, attrs=ATTRS,
                  max_contacts=8, optional=("vx", "vy", "omega", "ft"), chunk_frames=3)
    for f in tiny_frames(7)[:6]:
        w.append(**f)  # two chunks of 3 written, none buffered
    assert point_status(pt) == "simulate: 6 frames"
    w.append(**tiny_frames(7)[6])
    w.close()
    assert point_status(pt) == "measures"
    (pt / "measures.nc").write_bytes(b"")
    assert point_status(pt) == "models"
    (pt / "summary.json").write_text("{}")
    assert point_status(pt) is None  # done
