"""End to end: a scene file drives exactly what it asks for; outputs are reused or redone.

All runs here are short real LAMMPS runs of the demo layer (the prepared state is cached,
so they share its preparation with the other tests).
"""
from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import netCDF4
import numpy as np
import pytest
import xarray as xr

from grandata import pipeline
from grandata.measures import registry
from grandata.report.browser import check_report, find_chromium

DEMO = Path(__file__).resolve().parents[1] / "grandata" / "scenes" / "demo.toml"
MARK = "# ---- pipeline tables"


def scene_with(tmp_path: Path, tables: str, name: str = "scene.toml") -> Path:
    """The demo scene's simulation tables followed by the given pipeline tables."""
    text = DEMO.read_text()
    assert MARK in text, "demo.toml lost its pipeline-tables marker"
    path = tmp_path / name
    path.write_text(text.split(MARK)[0] + "\n" + tables)
    return path


def _forbid(monkeypatch, names):
    """Make the kernels of the given measures raise if anything calls them."""
    for name in names:
        m = registry.REGISTRY[name]

        def boom(*a, _name=name, **k):
            raise AssertionError(f"kernel of {_name} called although not requested")

        monkeypatch.setitem(registry.REGISTRY, name, dataclasses.replace(m, kernel=boom))


def test_v_x_only_never_builds_force_networks(tmp_path: Path, monkeypatch) -> None:
    scene = scene_with(tmp_path, '[measures]\nnames = ["v_x"]\n')
    p = pipeline.plan(scene)
    assert p.measures == ["v_x"] and not p.models and p.events is None and p.report is None
    _forbid(monkeypatch, [n for n in registry.REGISTRY if n != "v_x"])
    res = pipeline.run(scene, tmp_path / "out", quiet=True, frames=300)
    assert [r.name for r in res] == ["simulate", "measures"]
    with xr.open_dataset(tmp_path / "out" / "measures.nc") as ds:
        assert list(ds.data_vars) == ["v_x"]
        run = xr.open_dataset(tmp_path / "out" / "run.nc")
        np.testing.assert_array_equal(ds.v_x.values, run.wall_vx.values)
    assert not (tmp_path / "out" / "nme.nc").exists()


def test_dlm_only_never_fits_statsmodels(tmp_path: Path, monkeypatch) -> None:
    import grandata.models.paths as mpaths  # every path is fitted through the registry

    def no_uc(*a, **k):
        raise AssertionError("statsmodels path run although the scene asks for dlm only")

    monkeypatch.setattr(mpaths, "run_uc_fitted", no_uc)
    scene = scene_with(tmp_path, '[measures]\nnames = ["v_x"]\n\n[models.v_x]\n'
                                 'trend = "level"\nharmonics = 2\ndelta = 0.6\n'
                                 'paths = ["dlm"]\n\n[events]\nburn_in = 100\n\n'
                                 '[report]\nenabled = false\n')
    _forbid(monkeypatch, ["f_plr", "f_ptb", "w2b0", "f_bc", "w1b0", "bottleneck_b0"])
    p = pipeline.plan(scene)
    assert p.report is None
    res = pipeline.run(scene, tmp_path / "out", quiet=True, frames=600)
    assert [r.name for r in res] == ["simulate", "measures", "models", "events"]
    with xr.open_datatree(tmp_path / "out" / "events.nc") as ds:  # schema 2.0: groups
        assert "nme" in ds["dlm/v_x"].ds and "uc" not in ds.children
        assert set(ds.ds.data_vars) >= {"v_x", "wall_x"}


def test_outputs_are_reused_until_a_parameter_changes(tmp_path: Path) -> None:
    tables = ('[measures]\nnames = ["v_x", "f_bc"]\n\n[models.v_x]\ntrend = "level"\n'
              'harmonics = 2\ndelta = 0.6\npaths = ["dlm"]\n\n[events]\nburn_in = 100\n\n'
              '[report]\nenabled = false\n')
    scene = scene_with(tmp_path, tables)
    out = tmp_path / "out"
    first = pipeline.run(scene, out, quiet=True, frames=400)
    assert not any(r.reused for r in first)
    fps = {}
    for name in ("run", "measures", "nme", "events"):
        with netCDF4.Dataset(out / f"{name}.nc") as nc:
            fps[name] = nc.grandata_fingerprint
    again = pipeline.run(scene, out, quiet=True, frames=400)
    assert all(r.reused for r in again)
    # a model parameter changes: models and events are redone, simulation and measures not
    scene2 = scene_with(tmp_path, tables.replace("delta = 0.6", "delta = 0.7"))
    third = {r.name: r.reused for r in pipeline.run(scene2, out, quiet=True, frames=400)}
    assert third == {"simulate": True, "measures": True, "models": False, "events": False}
    with netCDF4.Dataset(out / "nme.nc") as nc:
        assert nc.grandata_fingerprint != fps["nme"]
        assert json.loads(nc.grandata_params_models)["v_x"]["spec"]["delta"] == 0.7
    manifest = json.loads((out / "pipeline.json").read_text())
    assert [s["name"] for s in manifest["stages"]] == ["simulate", "measures", "models",
                                                        "events"]


def test_unknown_measure_or_unlisted_model_is_refused(tmp_path: Path) -> None:
    bad = scene_with(tmp_path, '[measures]\nnames = ["v_x", "speed"]\n', "bad.toml")
    with pytest.raises(ValueError, match="speed"):
        pipeline.plan(bad)
    bad2 = scene_with(tmp_path, '[measures]\nnames = ["v_x"]\n\n[models.w2b0]\n'
                                'trend = "exponential"\n', "bad2.toml")
    with pytest.raises(ValueError, match="models.w2b0"):
        pipeline.plan(bad2)


@pytest.mark.skipif(find_chromium() is None,
                    reason="chromium not installed (Debian package; .ci/run installs it)")
def test_report_opens_in_chromium_with_every_figure(tmp_path: Path) -> None:
    text = DEMO.read_text()
    scene = tmp_path / "demo.toml"
    scene.write_text(text)
    res = pipeline.run(scene, tmp_path / "out", quiet=True, frames=3000)
    html = next(r.path for r in res if r.name == "report")
    check = check_report(html, tmp_path / "shot.png")
    assert check["total"] >= 10, check
    assert check["loaded"] == check["total"], check
    assert (tmp_path / "shot.png").stat().st_size > 10_000
    page = Path(html).read_text()
    assert "paper (DLM)" in page


def test_a_killed_pipeline_resumes_its_run(tmp_path: Path) -> None:
    """SIGKILL during the simulation, then run again: the run is continued, not restarted."""
    import signal
    import subprocess
    import sys
    import time

    scene = scene_with(tmp_path, '[measures]\nnames = ["v_x"]\n')
    out = tmp_path / "out"
    code = (f"from grandata import pipeline; "
            f"pipeline.run({str(scene)!r}, {str(out)!r}, quiet=True, frames=6000)")
    proc = subprocess.Popen([sys.executable, "-c", code])
    parts = out / "run.nc.parts"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None:
        if parts.exists() and len(list(parts.glob("part-*.nc"))) >= 2:
            break
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    done = sorted(parts.glob("part-*.nc"))
    assert done and not (out / "run.nc").exists(), "the kill came too late to test a resume"
    res = pipeline.run(scene, out, quiet=True, frames=6000)
    assert [r.name for r in res] == ["simulate", "measures"]
    with xr.open_dataset(out / "run.nc") as run:
        assert run.sizes["time"] == 6000
        t = run.time.values
        assert np.all(np.diff(t) > 0)
