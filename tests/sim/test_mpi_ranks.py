"""``grandata simulate`` on 2 MPI ranks (LAMMPS' domain decomposition, the lammps[mpi]
wheel's MPICH): the gathered frame is the 1-rank frame, the run file is a valid run of the
same format, a killed run resumes, and errors stop every rank."""
from __future__ import annotations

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

ROOT = Path(__file__).resolve().parents[2]
HELPER = Path(__file__).resolve().parents[1] / "_mpi_frame.py"

pytest.importorskip("mpi4py")

#: a tiny layer, 8 d wide: two sub-domains of 4 d (the neighbour cut-off is 1.55 d)
TINY = {
    "scene": {"name": "tiny-mpi"},
    "geometry": {"n_particles": 60, "width": 8.0},
    "loading": {"preload": 0.2},
    "protocol": {"frames": 400, "transient": 20.0},
    "store": {"chunk_frames": 100, "velocities": True, "rotations": True,
              "tangential_forces": True},
}


def _mpiexec() -> str:
    from grandata.sim.parallel import mpiexec

    try:
        return mpiexec()
    except FileNotFoundError as exc:  # pragma: no cover - depends on the install
        pytest.skip(str(exc))


@pytest.fixture(scope="module")
def env(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("mpi")
    return {**os.environ, "PYTHONPATH": str(ROOT), "GRANDATA_CACHE": str(tmp / "cache")}, tmp


@pytest.fixture(scope="module")
def scene_file(env):
    from grandata.sweep import dump_toml

    path = env[1] / "tiny.toml"
    path.write_text(dump_toml(TINY))
    return path


def _simulate(env, scene, out, *extra, timeout=300):
    cmd = [sys.executable, "-m", "grandata.cli", "simulate", str(scene), "-o", str(out), "-q",
           *extra]
    return subprocess.run(cmd, env=env[0], cwd=ROOT, capture_output=True, text=True,
                          timeout=timeout)


def test_world_is_serial_without_a_launcher(monkeypatch):
    from grandata.sim.parallel import world_size_from_env

    assert world_size_from_env({}) == 1
    assert world_size_from_env({"PMI_SIZE": "4"}) == 4
    assert world_size_from_env({"OMPI_COMM_WORLD_SIZE": "3"}) == 3


def test_a_frame_gathered_from_two_ranks_is_the_one_rank_frame(env, scene_file):
    """Right after a restart (the set-up phase: every force from the same positions and
    velocities) the frame gathered from 2 ranks equals the 1-rank frame bit for bit: the
    gather loses, duplicates and reorders nothing."""
    from grandata.sim import load_scene, prepare_state

    os.environ["GRANDATA_CACHE"] = env[0]["GRANDATA_CACHE"]
    scene = load_scene(str(scene_file))
    state = prepare_state(scene, cache_dir=env[0]["GRANDATA_CACHE"])
    sc_json = env[1] / "scene.json"
    sc_json.write_text(json.dumps(scene.to_dict(), default=str))
    out = {}
    for n in (1, 2):
        path = env[1] / f"frame{n}.npz"
        cmd = [sys.executable, str(HELPER), str(sc_json), str(state.restart),
               repr(float(state.meta["anchor0"])), "0", str(path)]
        if n > 1:
            cmd = [_mpiexec(), "-n", str(n)] + cmd
        subprocess.run(cmd, env=env[0], cwd=ROOT, check=True, timeout=120)
        out[n] = np.load(path)
    a, b = out[1], out[2]
    assert int(b["ranks"]) == 2 and int(a["ranks"]) == 1
    assert int(b["nlocal"]) == scene.n_total
    assert len(a["ci"]) > 50
    for key in ("x", "y", "vx", "vy", "omega", "wall_x", "wall_vx", "spring_x", "step", "ci",
                "cj", "fn", "ft", "gi", "gj", "gfn", "radius", "mass", "vmax", "wall"):
        np.testing.assert_array_equal(a[key], b[key], err_msg=key)
    for key in ("ke", "pe"):  # sums over the ranks: in another order
        np.testing.assert_allclose(b[key], a[key], rtol=1e-12, err_msg=key)


@pytest.fixture(scope="module")
def two_rank_run(env, scene_file):
    out = env[1] / "r2.nc"
    t0 = time.perf_counter()
    res = _simulate(env, scene_file, out, "--ranks", "2")
    assert res.returncode == 0, res.stderr[-3000:]
    return out, res, time.perf_counter() - t0


def test_two_ranks_write_a_valid_run_of_the_same_format(env, scene_file, two_rank_run):
    from grandata.schema import validate

    out, res, _ = two_rank_run
    lines = res.stdout.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"grandata simulate: wrote {out}")  # rank 0 only
    validate(out)
    one = env[1] / "r1.nc"
    r1 = _simulate(env, scene_file, one)
    assert r1.returncode == 0, r1.stderr[-3000:]
    a, b = xr.open_dataset(one), xr.open_dataset(out)
    assert set(a.variables) == set(b.variables)
    for v in a.variables:
        assert a[v].dims == b[v].dims and a[v].dtype == b[v].dtype, v
        assert a[v].attrs.keys() == b[v].attrs.keys(), v
        for k in a[v].attrs:
            np.testing.assert_array_equal(a[v].attrs[k], b[v].attrs[k], err_msg=f"{v}.{k}")
    assert dict(a.sizes) == dict(b.sizes)
    assert int(b.attrs["mpi_ranks"]) == 2 and "mpi_ranks" not in a.attrs
    assert set(a.attrs) | {"mpi_ranks"} == set(b.attrs)
    # the same prepared state and the same dynamics: the first frames agree closely (the
    # force sums differ in the last bits; the flow is chaotic, so later frames drift)
    np.testing.assert_allclose(b["x"].values[:20], a["x"].values[:20], atol=1e-9)
    np.testing.assert_array_equal(b["particle"].values, a["particle"].values)
    np.testing.assert_array_equal(b["radius"].values, a["radius"].values)
    assert np.isfinite(b["wall_x"].values).all()


def test_a_killed_two_rank_run_resumes(env, scene_file):
    from grandata.io import open_run
    from grandata.schema import validate

    out = env[1] / "killed.nc"
    cmd = [sys.executable, "-m", "grandata.cli", "simulate", str(scene_file), "-o", str(out),
           "-q", "--ranks", "2", "--frames", "3000"]
    proc = subprocess.Popen(cmd, env=env[0], cwd=ROOT, start_new_session=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    parts = Path(str(out) + ".parts")
    deadline = time.monotonic() + 240
    while time.monotonic() < deadline and proc.poll() is None:
        if parts.exists() and len(list(parts.glob("*.nc"))) >= 3:
            break
        time.sleep(0.1)
    assert proc.poll() is None, proc.communicate()
    os.killpg(proc.pid, signal.SIGKILL)  # the launcher and both ranks
    proc.wait()
    time.sleep(1.0)
    partial = open_run(out)
    n_partial = partial.sizes["time"]
    assert 100 <= n_partial < 3000
    res = subprocess.run(cmd + ["--resume"], env=env[0], cwd=ROOT, capture_output=True,
                         text=True, timeout=300)
    assert res.returncode == 0, res.stderr[-3000:]
    validate(out)
    ds = xr.open_dataset(out)
    assert ds.sizes["time"] == 3000
    assert np.all(np.diff(ds["time"].values) > 0)
    np.testing.assert_array_equal(ds["x"].values[:n_partial], partial["x"].values)


def test_errors_stop_every_rank_with_one_message(env, scene_file, two_rank_run):
    out, _, _ = two_rank_run
    res = _simulate(env, scene_file, out, "--ranks", "2", timeout=120)  # exists: refused
    assert res.returncode == 1
    assert res.stderr.count("grandata simulate: error:") == 1, res.stderr
    assert "exists" in res.stderr
    bad = _simulate(env, scene_file, out, "--ranks", "0")
    assert bad.returncode == 1 and "--ranks: must be >= 1" in bad.stderr
