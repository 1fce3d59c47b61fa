"""simulate(): end to end on a tiny scene, cache, failures, extreme scenes, SIGKILL + resume."""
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

from grandata.io import open_run
from grandata.schema import validate
from grandata.sim import SceneError, simulate
from grandata.sim.driver import SimulationError, checkpoint_dir, prepare_state
from grandata.sim.layer import Layer
from _sim_helpers import tiny_scene

FRAME_VARS = ("x", "y", "vx", "vy", "omega", "wall_x", "wall_y", "wall_vx", "wall_vy",
              "spring_x", "n_contacts", "contact_i", "contact_j", "fn", "ft")


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    return tmp_path_factory.mktemp("state-cache")


def _scene_toml(scene, path: Path) -> Path:
    lines = []
    for table, values in scene.sim_dict().items():
        lines.append(f"[{table}]")
        for k, v in values.items():
            if isinstance(v, bool):
                v = "true" if v else "false"
            elif isinstance(v, str):
                v = json.dumps(v)
            else:
                v = repr(v)
            lines.append(f"{k} = {v}")
    path.write_text("\n".join(lines) + "\n")
    return path


def test_tiny_run_is_valid_and_carries_the_scene(tmp_path, cache):
    scene = tiny_scene()
    out = simulate(scene, tmp_path / "run.nc", cache_dir=cache, progress=False)
    ds = validate(out)
    assert ds.sizes["time"] == 60
    assert not checkpoint_dir(out).exists() and not (tmp_path / "run.nc.parts").exists()
    dt, oe = scene.protocol.dt, scene.protocol.output_every
    t = ds.time.values
    np.testing.assert_allclose(np.diff(t), dt * oe, rtol=1e-12)
    for key, val in (("k_n", scene.material.k_n), ("mu", 0.7), ("mu_wall", 2.0),
                     ("dt", 0.02), ("output_every", 10), ("pressure", 0.02),
                     ("v_spring", 1.5e-3), ("box_width", 6.0), ("periodic_x", 1)):
        assert ds.attrs[key] == pytest.approx(val), key
    assert "LAMMPS" in ds.attrs["source"]
    # the spring anchor moves at v_spring from its start ahead of the wall (preload)
    np.testing.assert_allclose(ds.spring_x.values, ds.attrs["spring_anchor0"] + 1.5e-3 * t,
                               rtol=0, atol=1e-12)
    assert ds.spring_x.values[0] - ds.wall_x.values[0] == pytest.approx(
        0.2 * 0.02 * 6.0 / scene.loading.k_spring, rel=0.05)
    for name in FRAME_VARS:
        assert name in ds and ds[name].attrs["units"] and ds[name].attrs["long_name"]
    # x wrapped into the box; wall_x unwrapped: its displacement is the integral of wall_vx
    x = ds.x.values
    assert np.all((x >= 0) & (x < 6.0))
    wx, vx = ds.wall_x.values, ds.wall_vx.values
    assert np.max(np.abs(np.diff(wx))) < 0.1
    travel = np.trapezoid(vx, t)
    assert wx[-1] - wx[0] == pytest.approx(travel, rel=0.05, abs=1e-3)


def test_what_is_not_asked_is_not_stored(tmp_path, cache):
    scene = tiny_scene(store={"velocities": False, "tangential_forces": False,
                              "rotations": False})
    ds = validate(simulate(scene, tmp_path / "lean.nc", cache_dir=cache, progress=False))
    for name in ("vx", "vy", "omega", "ft"):
        assert name not in ds
    assert "wall_vx" in ds and "fn" in ds


def test_cached_and_fresh_preparations_give_the_same_frames(tmp_path, cache):
    scene = tiny_scene(protocol={"frames": 30})
    fresh = tmp_path / "fresh"
    a = open_run(simulate(scene, tmp_path / "a.nc", cache_dir=fresh, progress=False))
    state = prepare_state(scene, cache_dir=fresh)
    assert state.cached and state.restart.exists()
    b = open_run(simulate(scene, tmp_path / "b.nc", cache_dir=fresh, progress=False))
    c = open_run(simulate(scene, tmp_path / "c.nc", cache_dir=fresh, use_cache=False,
                          progress=False))
    for name in FRAME_VARS:
        np.testing.assert_array_equal(a[name].values, b[name].values)
        np.testing.assert_array_equal(a[name].values, c[name].values)


def test_existing_output_or_unfinished_run_is_refused(tmp_path, cache):
    scene = tiny_scene(protocol={"frames": 20})
    out = simulate(scene, tmp_path / "r.nc", cache_dir=cache, progress=False)
    with pytest.raises(FileExistsError, match="never overwrites"):
        simulate(scene, out, cache_dir=cache, progress=False)
    with pytest.raises(FileExistsError, match="already complete"):
        simulate(scene, out, resume=True, cache_dir=cache, progress=False)
    with pytest.raises(FileNotFoundError, match="no LAMMPS checkpoints"):
        simulate(scene, tmp_path / "none.nc", resume=True, cache_dir=cache, progress=False)


def _inject(monkeypatch, at_call: int, action):
    """Run ``action(layer)`` right after the ``at_call``-th Layer.run of the recording."""
    original = Layer.run
    calls = {"n": 0}

    def run(self, steps, *, setup_=False):
        original(self, steps, setup_=setup_)
        if self.spring_on and steps == self.scene.protocol.output_every:
            calls["n"] += 1
            if calls["n"] == at_call:
                action(self)

    monkeypatch.setattr(Layer, "run", run)


@pytest.mark.parametrize("recorder", ["process", "thread"])
@pytest.mark.parametrize("fault, words", [
    ("explode", ["exploding kinetic energy", "step 1850", "d per step"]),
    ("nan", ["non-finite", "step 1850"]),
    ("lost", ["Lost atoms", "LAMMPS stopped near step"]),
])
def test_failures_stop_naming_the_step_and_keep_the_frames(tmp_path, cache, monkeypatch,
                                                           fault, words, recorder):
    scene = tiny_scene(protocol={"frames": 60})
    out = tmp_path / f"{fault}.nc"
    prepare_state(scene, cache_dir=cache)  # prepared outside the injection

    def act(layer):
        if fault == "explode":
            layer.lmp.command("set atom 3 vx 50.0")
        elif fault == "nan":
            layer.lmp.numpy.extract_atom("v")[2, 0] = np.nan
        else:
            layer.lmp.command("set atom 3 y 500.0")
            layer.lmp.command("run 1 post no")

    # transient 20 tau_c = 1000 steps; frame 85 of 10 steps ends at step 1850
    _inject(monkeypatch, 85, act)
    with pytest.raises(SimulationError) as err:
        simulate(scene.replace(protocol={"frames": 120}), out, cache_dir=cache, progress=False,
                 recorder=recorder)
    msg = str(err.value)
    for w in words:
        assert w in msg, (w, msg)
    ds = open_run(out)  # the parts of the unfinished run
    assert ds.sizes["time"] == 84 or (fault == "lost" and ds.sizes["time"] >= 80)
    validate(ds)


@pytest.mark.parametrize("change", [
    {"loading": {"pressure": 0.2}},
    {"loading": {"pressure": 0.002}},
    {"material": {"mu": 0.0}},
    {"loading": {"v_spring": 1.5e-2}},
    {"loading": {"v_spring": 1.5e-4}},
    {"material": {"k_n": 10 * 5.2030233687139145}},
], ids=["p_x10", "p_div10", "mu_0", "v_x10", "v_div10", "k_n_x10"])
def test_extreme_scenes_run_to_the_end_with_finite_energy(tmp_path, cache, change):
    scene = tiny_scene(protocol={"frames": 40}, **change)
    ds = validate(simulate(scene, tmp_path / "x.nc", cache_dir=cache, progress=False))
    assert ds.sizes["time"] == 40
    m = ds.mass.values
    ke = 0.5 * (m * (ds.vx.values ** 2 + ds.vy.values ** 2)).sum(1)
    assert np.all(np.isfinite(ke)) and ke.max() < 1.0
    assert np.all(ds.fn.values[~np.isnan(ds.fn.values)] >= 0)


def test_too_stiff_scene_is_refused_before_running(tmp_path, cache):
    with pytest.raises(SceneError, match=r"dt = 0.02 is above the stability limit"):
        tiny_scene(material={"k_n": 100 * 5.2030233687139145})
    assert not (tmp_path / "x.nc.parts").exists()


def test_sigkill_then_resume_is_bitwise_equal_to_an_uninterrupted_run(tmp_path, cache):
    scene = tiny_scene(protocol={"frames": 300})
    toml = _scene_toml(scene, tmp_path / "tiny.toml")
    ref = open_run(simulate(toml, tmp_path / "ref.nc", cache_dir=cache, progress=False))
    out = tmp_path / "killed.nc"
    env = dict(os.environ, PYTHONPATH=str(Path(__file__).resolve().parents[2]))
    proc = subprocess.Popen([sys.executable, "-m", "grandata.cli", "simulate", str(toml), "-o",
                             str(out), "--cache-dir", str(cache), "-q"], env=env)
    parts = tmp_path / "killed.nc.parts"
    t0 = time.time()
    while time.time() - t0 < 60:
        if parts.exists() and len(list(parts.glob("part-*.nc"))) >= 5:
            break
        if proc.poll() is not None:
            break
        time.sleep(0.02)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert proc.returncode == -signal.SIGKILL, "the run finished before it could be killed"
    partial = validate(open_run(out))
    assert 100 <= partial.sizes["time"] < 300 and partial.attrs["grandata_partial"] == 1
    resumed = open_run(simulate(toml, out, resume=True, cache_dir=cache, progress=False))
    assert resumed.sizes["time"] == 300
    for name in ("time",) + FRAME_VARS:
        np.testing.assert_array_equal(resumed[name].values, ref[name].values, err_msg=name)
    assert not checkpoint_dir(out).exists()


def test_process_and_thread_recorders_write_identical_files(tmp_path, cache):
    scene = tiny_scene(protocol={"frames": 130}, store={"chunk_frames": 20})
    a = open_run(simulate(scene, tmp_path / "p.nc", cache_dir=cache, progress=False))
    b = open_run(simulate(scene, tmp_path / "t.nc", cache_dir=cache, progress=False,
                          recorder="thread"))
    assert a.sizes["time"] == 130
    for name in ("time",) + FRAME_VARS:
        np.testing.assert_array_equal(a[name].values, b[name].values, err_msg=name)
    with pytest.raises(ValueError, match="choose 'process' or 'thread'"):
        simulate(scene, tmp_path / "x.nc", cache_dir=cache, progress=False, recorder="fork")


def test_no_writer_process_falls_back_to_a_thread(tmp_path, cache, monkeypatch):
    from grandata.sim import recorder

    def no_shm(nbytes):
        raise OSError("no shared memory here")

    monkeypatch.setattr(recorder, "_shared_fd", no_shm)
    scene = tiny_scene(protocol={"frames": 30})
    with pytest.warns(RuntimeWarning, match="writer thread instead"):
        out = simulate(scene, tmp_path / "f.nc", cache_dir=cache, progress=False)
    assert validate(out).sizes["time"] == 30


def _writer_children(pid: int) -> list:
    psutil = pytest.importorskip("psutil")
    try:
        kids = psutil.Process(pid).children(recursive=True)
    except psutil.NoSuchProcess:
        return []
    return [k for k in kids if "_writer_process" in " ".join(k.cmdline())]


def _cli_run(toml: Path, out: Path, cache: Path, *extra: str) -> subprocess.Popen:
    env = dict(os.environ, PYTHONPATH=str(Path(__file__).resolve().parents[2]))
    return subprocess.Popen([sys.executable, "-m", "grandata.cli", "simulate", str(toml), "-o",
                             str(out), "--cache-dir", str(cache), "-q", *extra], env=env,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))


def _wait_for_parts(proc: subprocess.Popen, parts: Path, n: int) -> None:
    t0 = time.time()
    while time.time() - t0 < 60 and proc.poll() is None:
        if parts.exists() and len(list(parts.glob("part-*.nc"))) >= n:
            return
        time.sleep(0.02)


def test_writer_process_dies_with_a_killed_recording(tmp_path, cache):
    """SIGKILL of the recording kills its writer process too: no orphan writes parts."""
    psutil = pytest.importorskip("psutil")
    toml = _scene_toml(tiny_scene(protocol={"frames": 3000}), tmp_path / "tiny.toml")
    out = tmp_path / "k.nc"
    proc = _cli_run(toml, out, cache)
    _wait_for_parts(proc, tmp_path / "k.nc.parts", 3)
    writers = _writer_children(proc.pid)
    assert len(writers) == 1, "the recording runs one writer process"
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert proc.returncode == -signal.SIGKILL, "the run finished before it could be killed"
    gone, alive = psutil.wait_procs(writers, timeout=5)
    assert not alive, "the writer process outlived the recording"
    validate(open_run(out))


def test_ctrl_c_keeps_the_frames_and_resumes(tmp_path, cache):
    """SIGINT: exit 130, the frames copied out are in the parts, ``--resume`` completes."""
    toml = _scene_toml(tiny_scene(protocol={"frames": 3000}), tmp_path / "tiny.toml")
    out = tmp_path / "c.nc"
    proc = _cli_run(toml, out, cache)
    _wait_for_parts(proc, tmp_path / "c.nc.parts", 3)
    writers = _writer_children(proc.pid)
    proc.send_signal(signal.SIGINT)
    proc.wait(timeout=60)
    assert proc.returncode == 130
    assert not any(w.is_running() and w.status() != "zombie" for w in writers)
    n = validate(open_run(out)).sizes["time"]
    assert 60 <= n < 3000
    done = open_run(simulate(toml, out, resume=True, cache_dir=cache, progress=False))
    assert done.sizes["time"] == 3000


def test_a_dead_writer_process_stops_the_run_and_keeps_the_parts(tmp_path, cache, monkeypatch):
    """The writer process killed mid-run (OOM killer, say): a clear error, nothing hangs."""
    scene = tiny_scene(protocol={"frames": 200})
    ref = open_run(simulate(scene, tmp_path / "ref.nc", cache_dir=cache, progress=False))
    out = tmp_path / "w.nc"

    def kill_writer(layer):
        for w in _writer_children(os.getpid()):
            w.kill()
            w.wait(5)

    _inject(monkeypatch, 90, kill_writer)
    with pytest.raises(RuntimeError, match=r"writer process died .* --resume"):
        simulate(scene, out, cache_dir=cache, progress=False)
    monkeypatch.undo()
    assert 0 < validate(open_run(out)).sizes["time"] < 200
    ds = open_run(simulate(scene, out, resume=True, cache_dir=cache, progress=False))
    for name in ("time",) + FRAME_VARS:
        np.testing.assert_array_equal(ds[name].values, ref[name].values, err_msg=name)


def test_plain_lammps_restart_is_not_bitwise(cache, tmp_path):
    """Why grandata runs LAMMPS' set-up at every checkpoint: without it, a restart differs."""
    scene = tiny_scene()
    st = prepare_state(scene, cache_dir=cache)
    a0 = st.meta["anchor0"]

    def frames(layer, n):
        out = []
        for f in range(n):
            layer.run(10, setup_=(f == 0))
            out.append(layer.frame().x.copy())
        return out

    with Layer.from_restart(scene, st.restart, anchor0=a0) as layer:
        straight = frames(layer, 200)
    with Layer.from_restart(scene, st.restart, anchor0=a0) as layer:
        split = frames(layer, 100)
        layer.write_restart(tmp_path / "mid.restart")
    with Layer.from_restart(scene, tmp_path / "mid.restart", anchor0=a0) as layer:
        split += frames(layer, 100)
    assert all(np.array_equal(a, b) for a, b in zip(straight[:100], split[:100]))
    assert not np.array_equal(straight[100], split[100])


def test_resume_refuses_a_different_scene(tmp_path, cache, monkeypatch):
    scene = tiny_scene(protocol={"frames": 60})
    out = tmp_path / "r.nc"
    _inject(monkeypatch, 50, lambda layer: layer.lmp.command("set atom 3 vx 50.0"))
    with pytest.raises(SimulationError):
        simulate(scene, out, cache_dir=cache, progress=False)
    monkeypatch.undo()
    with pytest.raises(ValueError, match=r"\[material\] mu"):
        simulate(scene.replace(material={"mu": 0.5}), out, resume=True, cache_dir=cache,
                 progress=False)
    # same scene: resumes (the injected kick is not repeated) and completes
    ds = validate(simulate(scene, out, resume=True, cache_dir=cache, progress=False))
    assert ds.sizes["time"] == 60


def test_cli(tmp_path, cache, capsys):
    from grandata.cli import main

    bad = tmp_path / "bad.toml"
    bad.write_text("[protocol]\ndt = 1.0\n")
    assert main(["simulate", str(bad), "-o", str(tmp_path / "x.nc")]) == 1
    assert "stability limit" in capsys.readouterr().err
    toml = _scene_toml(tiny_scene(), tmp_path / "ok.toml")
    out = tmp_path / "ok.nc"
    assert main(["simulate", str(toml), "-o", str(out), "--frames", "25", "-q",
                 "--cache-dir", str(cache)]) == 0
    assert validate(out).sizes["time"] == 25
    assert main(["simulate", str(toml), "-o", str(out), "-q", "--cache-dir", str(cache)]) == 1
    assert "never overwrites" in capsys.readouterr().err


def test_missing_lammps_says_how_to_install(monkeypatch):
    from grandata.sim import engine

    engine.load_lammps.cache_clear()
    monkeypatch.setitem(sys.modules, "lammps", None)
    try:
        with pytest.raises(engine.LammpsNotAvailable, match=r'pip install "lammps\[mpi\]"'):
            engine.load_lammps()
    finally:
        monkeypatch.undo()
        engine.load_lammps.cache_clear()
    assert engine.load_lammps() is not None


def test_resume_when_killed_before_the_first_part(tmp_path, cache, monkeypatch):
    scene = tiny_scene(protocol={"frames": 50})
    ref = open_run(simulate(scene, tmp_path / "ref.nc", cache_dir=cache, progress=False))
    out = tmp_path / "early.nc"
    _inject(monkeypatch, 3, lambda layer: layer.lmp.command("set atom 3 vx 50.0"))
    with pytest.raises(SimulationError):
        simulate(scene, out, cache_dir=cache, progress=False)
    monkeypatch.undo()
    import shutil

    shutil.rmtree(tmp_path / "early.nc.parts")  # as if killed before the writer started
    ds = open_run(simulate(scene, out, resume=True, cache_dir=cache, progress=False))
    for name in ("time",) + FRAME_VARS:
        np.testing.assert_array_equal(ds[name].values, ref[name].values, err_msg=name)


def test_timings_and_wall_x_figure(tmp_path, cache):
    from grandata.sim.figures import plot_wall_x

    tm: dict = {}
    out = simulate(tiny_scene(protocol={"frames": 40}), tmp_path / "f.nc", cache_dir=cache,
                   progress=False, timings=tm)
    assert {"prepare", "record", "record_cpu", "finalize"} <= set(tm) and tm["record"] > 0
    png = tmp_path / "wall.png"
    fig = plot_wall_x(out, path=png)
    assert png.stat().st_size > 10_000
    assert "slips" in fig._suptitle.get_text()
