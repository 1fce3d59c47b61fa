"""``grandata sweep``: the grid, the point scenes, and a real sweep on a LocalCluster of 2
workers, killed with SIGKILL and resumed without redoing the points already done; its numbers
against independent computations on the points' own files."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
import tomllib
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from _events_helpers import ref_offline
from _sweep_helpers import TINY
from grandata.sim import SceneError
from grandata.sweep import dump_toml, grid_points, parse_vary
from grandata.sweep.grid import check_points, read_base

ROOT = Path(__file__).resolve().parents[2]



def test_vary_specs_make_named_axes():
    base, _ = read_base("demo")
    axes = parse_vary(["loading.pressure=0.01,0.02", "v_spring=1e-3, 3e-3",
                       "models.v_x.delta=0.5,0.6", "pressure_unit=k_n,\"m d/tau_c^2\""], base)
    assert [(a.table, a.key, a.name) for a in axes] == [
        ("loading", "pressure", "pressure"), ("loading", "v_spring", "v_spring"),
        ("models.v_x", "delta", "delta"), ("loading", "pressure_unit", "pressure_unit")]
    assert axes[1].values == (1e-3, 3e-3) and axes[3].values == ("k_n", "m d/tau_c^2")
    pts = grid_points(axes[:2])
    assert [p.index for p in pts] == [(0, 0), (0, 1), (1, 0), (1, 1)]
    assert pts[1].name == "pressure=0.01,v_spring=0.003"


@pytest.mark.parametrize("spec, message", [
    (["pressure"], "expected KEY=V1,V2"),
    (["mu_wal=1,2"], "no simulation table has a key 'mu_wal'"),
    (["frames=1,2"], "ambiguous"),
    (["loading.pressure=0.01,0.01"], "repeated values"),
    (["pressure=0.1", "loading.pressure=0.2"], "given twice"),
])
def test_bad_vary_specs_are_clear_errors(spec, message):
    with pytest.raises(ValueError, match=message):
        parse_vary(spec, read_base("demo")[0])


def test_every_point_is_checked_before_anything_runs():
    base, name = read_base("demo")
    axes = parse_vary(["loading.pressure=0.02,-1"], base)
    with pytest.raises(SceneError, match=r"point pressure=-1: .*\[loading\] pressure.*must be > 0"):
        check_points(base, axes, grid_points(axes), where=name)


def test_point_scenes_round_trip_through_toml():
    base, _ = read_base("demo")
    axes = parse_vary(["pressure=0.04", "models.w2b0.delta=0.7"], base)
    doc = check_points(base, axes, grid_points(axes), extra={"report": {"enabled": False}})[0]
    text = dump_toml(doc)
    back = tomllib.loads(text)
    assert back == doc
    assert back["loading"]["pressure"] == 0.04 and back["models"]["w2b0"]["delta"] == 0.7
    assert back["material"]["k_n"] == "collision"  # symbolic values stay symbolic
    assert back["models"]["v_x"]["prior"] == [2.0, 1e-3]


def _tree(pid: int) -> list[int]:
    import psutil

    try:
        return [c.pid for c in psutil.Process(pid).children(recursive=True)]
    except psutil.NoSuchProcess:
        return []


def _alive(pids: list[int]) -> list[int]:
    import psutil

    out = []
    for p in pids:
        try:
            if psutil.Process(p).status() != psutil.STATUS_ZOMBIE:
                out.append(p)
        except psutil.NoSuchProcess:
            pass
    return out


@pytest.fixture(scope="module")
def killed_and_resumed(tmp_path_factory):
    """A 2 x 3 sweep on a LocalCluster of 2 workers, SIGKILLed after its first point, then
    resumed by the same command."""
    pytest.importorskip("psutil")
    tmp = tmp_path_factory.mktemp("sweep")
    scene = tmp / "tiny.toml"
    scene.write_text(TINY)
    out = tmp / "out"
    env = {**os.environ, "PYTHONPATH": str(ROOT), "GRANDATA_CACHE": str(tmp / "cache")}
    cmd = [sys.executable, "-m", "grandata.cli", "sweep", str(scene),
           "--vary", "loading.pressure=0.01,0.02", "--vary", "v_spring=1e-3,2e-3,3e-3",
           "-o", str(out), "--workers", "2", "-q"]
    proc = subprocess.Popen(cmd, env=env, cwd=ROOT, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, start_new_session=True)
    deadline = time.monotonic() + 300
    done: list[Path] = []
    family: set[int] = set()
    while time.monotonic() < deadline and proc.poll() is None:
        family.update(_tree(proc.pid))
        done = sorted((out / "points").glob("*/summary.json"))
        if done:
            break
        time.sleep(0.05)
    assert proc.poll() is None, f"the sweep ended before it could be killed: {proc.communicate()}"
    family.update(_tree(proc.pid))
    os.kill(proc.pid, signal.SIGKILL)  # the sweep only: its workers must die with it
    proc.wait()
    before = {p.parent.name: (p.stat().st_mtime_ns, p.read_text()) for p in
              sorted((out / "points").glob("*/summary.json"))}
    deadline = time.monotonic() + 30
    while _alive(sorted(family)) and time.monotonic() < deadline:
        time.sleep(0.2)
    orphans = _alive(sorted(family))
    assert 1 <= len(before) < 6
    res = subprocess.run(cmd, env=env, cwd=ROOT, capture_output=True, text=True, timeout=600)
    return {"out": out, "before": before, "orphans": orphans, "family": family, "resume": res}


def test_a_killed_sweep_leaves_nothing_running(killed_and_resumed):
    assert len(killed_and_resumed["family"]) >= 2  # the workers were there
    assert killed_and_resumed["orphans"] == []


def test_a_resumed_sweep_does_not_redo_finished_points(killed_and_resumed):
    r = killed_and_resumed
    assert r["resume"].returncode == 0, r["resume"].stderr[-3000:]
    line = r["resume"].stdout.strip()
    assert line.startswith("grandata sweep: wrote ") and "6 points" in line, line
    out, before = r["out"], r["before"]
    for name, (mtime, text) in before.items():
        p = out / "points" / name / "summary.json"
        assert p.stat().st_mtime_ns == mtime and p.read_text() == text, name
    manifest = json.loads((out / "sweep.json").read_text())
    reused = {p["point"] for p in manifest["points"] if p["reused"]}
    assert reused == set(before)
    assert len(manifest["points"]) == 6
    assert (out / "sweep.png").stat().st_size > 10_000


def test_the_sweep_dataset_against_the_points_files(killed_and_resumed):
    from grandata.io import load_dataset

    out = killed_and_resumed["out"]
    ds = xr.open_dataset(out / "sweep.nc")
    assert dict(ds["n_slips"].sizes) == {"pressure": 2, "v_spring": 3}
    np.testing.assert_array_equal(ds["pressure"].values, [0.01, 0.02])
    np.testing.assert_array_equal(ds["v_spring"].values, [1e-3, 2e-3, 3e-3])
    for v in ds.variables:
        assert "long_name" in ds[v].attrs, v
        if v not in ("measure", "nme_measure", "path"):
            assert "units" in ds[v].attrs, v
    assert ds["slip_rate"].attrs["grandata_unit"] == "tau_c-1"
    for i, p in enumerate(ds["pressure"].values):
        for j, v in enumerate(ds["v_spring"].values):
            folder = out / "points" / f"pressure={float(p)!r},v_spring={float(v)!r}"
            ev = load_dataset(folder / "events.nc")
            scene = tomllib.loads((folder / "scene.toml").read_text())
            assert scene["loading"]["pressure"] == p and scene["loading"]["v_spring"] == v
            assert float(ev.attrs["pressure"]) == p and float(ev.attrs["v_spring"]) == v
            slips = [s for s in ref_offline(ev["v_x"].values) if s[2]]  # plain-Python rule
            dt_out = float(ev.attrs["dt"]) * float(ev.attrs["output_every"])
            assert int(ds["n_slips"][i, j]) == len(slips)
            np.testing.assert_allclose(float(ds["slip_rate"][i, j]),
                                       len(slips) / (ev.sizes["time"] * dt_out), rtol=1e-12)
            wall = ev["wall_x"].values
            sizes = [wall[e] - wall[s] for s, e, _ in slips]
            durations = [(e - s + 1) * dt_out for s, e, _ in slips]
            if slips:
                np.testing.assert_allclose(float(ds["slip_size_mean"][i, j]), np.mean(sizes))
                np.testing.assert_allclose(float(ds["slip_duration_mean"][i, j]),
                                           np.mean(durations))
            if len(slips) > 1:
                np.testing.assert_allclose(float(ds["slip_size_std"][i, j]),
                                           np.std(sizes, ddof=1))
            stick = np.ones(ev.sizes["time"], bool)
            for s, e, _ in ref_offline(ev["v_x"].values):
                stick[s:e + 1] = False
            np.testing.assert_allclose(float(ds["stick_fraction"][i, j]), stick.mean())
            assert float(ds["Te_c"].sel(nme_measure="v_x", path="dlm")[i, j]) == \
                float(ev["dlm/v_x"]["Te_c"].values)  # schema 2.0: the group dlm/v_x
            regime = ds["regime"].attrs["flag_meanings"].split()[int(ds["regime"][i, j])]
            assert regime == ("no_slip" if not slips else
                              "sliding" if stick.mean() < 0.5 else "stick_slip")
