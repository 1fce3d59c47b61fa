"""Live runs on LAMMPS (issue 13): measures, NME and events equal the batch pipeline's,
storage follows the scene, and a SIGKILLed live run resumes to the same events."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

import grandata
from grandata.events import online_events
from grandata.live.writer import LiveConfig, live_paths, open_live
from grandata.sim.scene import Store
from grandata.measures import evaluate
from grandata.models import preset, run
from grandata.sim import simulate

MEASURES = ["v_x", "wall_x", "f_plr", "w2b0", "f_bc"]
MODELS = {"v_x": "v_x", "f_plr": "f_plr", "w2b0": "w2b0"}


def _config(frames: str = "all", v_l: float = 2e-3, **kw) -> LiveConfig:
    return LiveConfig(measures=MEASURES, models=MODELS, thresholds={"v_x": 0.05},
                      burn_in=100, store=Store(frames=frames, **kw), echo=False, v_l=v_l)


@pytest.fixture(scope="module")
def live_all(tmp_path_factory):
    out = tmp_path_factory.mktemp("liveall") / "run.nc"
    simulate("demo", out, frames=1200, progress=False, live=_config("all"))
    return out


def test_live_measures_nme_events_equal_batch(live_all):
    paths = live_paths(live_all)
    raw = grandata.open_run(live_all)
    batch = evaluate(raw, MEASURES)
    live = xr.load_dataset(paths["measures"])
    for m in MEASURES:
        assert np.array_equal(batch[m].values, live[m].values, equal_nan=True), m
        assert live[m].attrs["long_name"] == batch[m].attrs["long_name"]
        assert live[m].attrs["units"] == batch[m].attrs["units"]
    streamed = open_live(live_all)
    nme_file = grandata.open_nme(paths["nme"])  # schema 2.0: a group per model output
    events = grandata.open_events(paths["events"])
    assert events.sizes["time"] == 1200
    import json

    thresholds = json.loads(live.attrs["grandata_live"])["thresholds"]
    for m, p in MODELS.items():
        ref = run(batch[m].values, preset(p)).nme.values  # batch path, omega="auto"
        for got in (streamed[f"nme_{m}"].values, nme_file[f"dlm/{m}"]["nme"].values):
            ok = np.isfinite(ref)
            assert np.array_equal(ok, np.isfinite(got)), m
            np.testing.assert_allclose(got[ok], ref[ok], rtol=1e-12, atol=0, err_msg=m)
        ev = online_events(ref, thresholds[m], m=25, burn_in=100)
        lines = [json.loads(s) for s in paths["warnings"].read_text().splitlines()]
        assert sorted(w["frame"] for w in lines if w["measure"] == m) == sorted(ev["start"]), m


def test_store_modes_keep_what_they_say(tmp_path, live_all):
    every = tmp_path / "every.nc"
    simulate("demo", every, frames=1200, progress=False, live=_config("every", every=100))
    ev = grandata.open_run(every)
    t_all = grandata.open_run(live_all)["time"].values
    assert np.array_equal(ev["time"].values, t_all[::100])
    grandata.validate(every)
    # the measures of a run that keeps every 100th frame are the full run's (streamed)
    a = xr.load_dataset(live_paths(every)["measures"])
    b = xr.load_dataset(live_paths(live_all)["measures"])
    for m in MEASURES:
        assert np.array_equal(a[m].values, b[m].values, equal_nan=True), m
    # events: frame 0 and windows around the slips (|v_x| > v_l)
    evs = tmp_path / "events.nc"
    simulate("demo", evs, frames=3000, progress=False,
             live=_config("events", v_l=5e-4, before=20, after=20))
    kept = np.round(grandata.open_run(evs)["time"].values / 0.2).astype(np.int64)
    vx = xr.load_dataset(live_paths(evs)["measures"])["v_x"].values
    t0 = kept[0]
    idx = kept - t0
    slipping = np.abs(vx) > 5e-4
    assert slipping.any() and not slipping.all()
    expect = np.zeros(vx.size, bool)
    expect[: 21] = True
    for t in np.flatnonzero(slipping):
        expect[max(0, t - 20): t + 21] = True
    assert np.array_equal(idx, np.flatnonzero(expect))
    grandata.validate(evs)
    # span = "onset": only the frames around each slip's first frame (hand-computed set)
    ons = tmp_path / "onsets.nc"
    simulate("demo", ons, frames=3000, progress=False,
             live=_config("events", v_l=5e-4, before=20, after=20, span="onset"))
    idx = np.round(grandata.open_run(ons)["time"].values / 0.2).astype(np.int64) - t0
    starts = np.flatnonzero(slipping & ~np.r_[False, slipping[:-1]])
    expect = np.zeros(vx.size, bool)
    expect[: 21] = True
    for t in starts:
        expect[max(0, t - 20): t + 21] = True
    assert np.array_equal(idx, np.flatnonzero(expect))
    assert idx.size < kept.size
    grandata.validate(ons)


def _kill_when(out: Path, frames_done: int, code: str, extra_path: Path,
               timeout: float = 120.0) -> None:
    path = os.pathsep.join([str(extra_path), str(Path(grandata.__file__).parents[1])])
    proc = subprocess.Popen([sys.executable, "-c", code], env={**os.environ, "PYTHONPATH": path})
    from grandata.live.state import STATE_FILE

    state = live_paths(out)["state"] / STATE_FILE
    t0 = time.time()
    from grandata.live.state import load_state

    try:
        while time.time() - t0 < timeout:
            if state.exists():
                try:
                    if load_state(state)["frames_done"] >= frames_done:
                        break
                except Exception:
                    pass
            if proc.poll() is not None:
                pytest.fail("the live run ended before it could be killed")
            time.sleep(0.05)
        proc.send_signal(signal.SIGKILL)
    finally:
        proc.wait()


def test_live_run_killed_and_resumed_gives_the_same_events(tmp_path):
    ref = tmp_path / "ref.nc"
    simulate("demo", ref, frames=3000, progress=False, live=_config("events"))
    out = tmp_path / "killed.nc"
    code = ("from grandata.sim import simulate; from tests_live_cfg import cfg; "
            f"simulate('demo', {str(out)!r}, frames=3000, progress=False, live=cfg())")
    (tmp_path / "tests_live_cfg.py").write_text(
        "from grandata.live.writer import LiveConfig\nfrom grandata.sim.scene import Store\n"
        f"def cfg():\n    return LiveConfig(measures={MEASURES!r}, models={MODELS!r}, "
        "thresholds={'v_x': 0.05}, burn_in=100, store=Store(frames='events'), echo=False)\n")
    _kill_when(out, 1000, code, tmp_path)
    assert not out.exists()
    part = open_live(out)  # readable up to the last checkpoint
    assert part.sizes["time"] >= 1000
    simulate("demo", out, frames=3000, progress=False, live=_config("events"), resume=True)
    a, b = live_paths(ref), live_paths(out)
    ta, tb = grandata.open_events(a["events"]), grandata.open_events(b["events"])
    assert [n.path for n in ta.subtree] == [n.path for n in tb.subtree]
    for na, nb in zip(ta.subtree, tb.subtree):  # the root (slips) and every group
        ea, eb = na.to_dataset(inherit=False), nb.to_dataset(inherit=False)
        for v in ea.data_vars:
            if "event" in " ".join(ea[v].dims):
                assert np.array_equal(ea[v].values, eb[v].values), (na.path, v)
    assert a["warnings"].read_text().count("\n") == b["warnings"].read_text().count("\n")
    wa = [ln.rsplit('"wall_clock"', 1)[0] for ln in a["warnings"].read_text().splitlines()]
    wb = [ln.rsplit('"wall_clock"', 1)[0] for ln in b["warnings"].read_text().splitlines()]
    assert wa == wb
    ma, mb = xr.load_dataset(a["measures"]), xr.load_dataset(b["measures"])
    for m in MEASURES:
        assert np.array_equal(ma[m].values, mb[m].values, equal_nan=True), m


def test_batch_pair_measures_are_nan_across_gaps(tmp_path, live_all):
    """A run that keeps every 100th frame: pair measures of the file are NaN, not wrong."""
    out = tmp_path / "every.nc"
    simulate("demo", out, frames=600, progress=False, live=_config("every", every=100))
    m = evaluate(grandata.open_run(out), ["v_x", "f_plr", "w2b0", "f_bc"])
    assert np.all(np.isnan(m["f_plr"].values)) and np.all(np.isnan(m["w2b0"].values))
    assert np.all(np.isfinite(m["v_x"].values))


def test_cli_live_and_the_iterator(tmp_path):
    """`grandata simulate --live` from a scene file, and grandata.live.warnings in Python."""
    from grandata.live import live_config, warnings as live_warnings
    from grandata.sim import load_scene

    scene_file = tmp_path / "s.toml"
    text = (Path(grandata.__file__).parent / "scenes" / "demo.toml").read_text()
    text = text.replace('chunk_frames = 500', 'chunk_frames = 500\nframes = "events"\nbefore = 30\nafter = 30')
    text += '\n[live]\nT_e = { v_x = 0.05 }\ncalibration = 300\necho = false\n'
    scene_file.write_text(text)
    sc = load_scene(scene_file)
    cfg = live_config(sc)
    assert cfg.store.frames == "events" and cfg.calibration == 300 and cfg.thresholds == {"v_x": 0.05}
    out = tmp_path / "cli.nc"
    r = subprocess.run([sys.executable, "-m", "grandata", "simulate", str(scene_file), "-o",
                        str(out), "--frames", "1000", "-q"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    p = live_paths(out)
    assert p["events"].exists() and p["warnings"].exists()
    got = list(live_warnings(sc, tmp_path / "it.nc", frames=1000, progress=False))
    import json

    cli = [json.loads(s) for s in p["warnings"].read_text().splitlines()]
    assert [(w.measure, w.frame) for w in got] == [(d["measure"], d["frame"]) for d in cli]
    assert len(got) > 0
    # a scene that keeps only some frames cannot run without the live analysis
    with pytest.raises(ValueError, match="needs the live analysis"):
        simulate(sc, tmp_path / "nolive.nc", frames=100, progress=False)
    bad = text.replace("calibration = 300", "calibration = -3")
    scene_file.write_text(bad)
    with pytest.raises(ValueError, match=r"\[live\] calibration"):
        live_config(load_scene(scene_file))


def test_pipeline_runs_a_scene_that_keeps_only_some_frames(tmp_path):
    """A scene with [store] frames = "events": the pipeline simulates live, reuses the live
    measures, and models, events and report run as for a fully stored run."""
    from grandata import pipeline

    text = (Path(grandata.__file__).parent / "scenes" / "demo.toml").read_text()
    text = text.replace("chunk_frames = 500", 'chunk_frames = 500\nframes = "events"')
    text = text.replace('paths = ["dlm", "uc"]', 'paths = ["dlm"]')
    text += "\n[report]\nenabled = false\n"
    scene = tmp_path / "s.toml"
    scene.write_text(text)
    res = pipeline.run(scene, tmp_path / "out", quiet=True, frames=2000)
    names = [r.name for r in res]
    assert names == ["simulate", "measures", "models", "events"]
    out = tmp_path / "out"
    raw = grandata.open_run(out / "run.nc")
    assert raw.sizes["time"] < 2000
    m = xr.load_dataset(out / "measures.nc")
    assert m.sizes["time"] == 2000 and np.isfinite(m["w2b0"].values[:-1]).all()
    lm = xr.load_dataset(live_paths(out / "run.nc")["measures"])
    assert np.array_equal(lm["f_plr"].values, m["f_plr"].values, equal_nan=True)
    ev = grandata.open_events(out / "events.nc")
    assert "nme" in ev["dlm/w2b0"].ds
