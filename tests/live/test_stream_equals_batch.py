"""Live analysis (issue 13): the stream gives the batch pipeline's numbers.

A short real demo run is simulated on LAMMPS and written to netCDF; its frames are then
fed, one at a time and with their contacts shuffled and flipped (as they come out of
LAMMPS, before the writer sorts them), to :class:`grandata.live.LiveAnalysis`. The batch
path (``grandata.measures.evaluate`` on the file, ``grandata.models.run``,
``grandata.events.online_events``) is the reference.
"""
from __future__ import annotations

import pickle

import numpy as np
import pytest

import grandata
from grandata.events import online_events
from grandata.live import LiveAnalysis, calibration_length
from grandata.measures import evaluate
from grandata.measures.stream import MeasureStream, canonical_contacts
from grandata.models import preset, run

NAMES = ["v_x", "wall_x", "f_plr", "w2b0", "f_bc", "n_contacts"]


@pytest.fixture(scope="module")
def demo_run(tmp_path_factory):
    from grandata.sim import simulate

    out = tmp_path_factory.mktemp("live") / "run.nc"
    simulate("demo", out, frames=300, progress=False)
    return grandata.open_run(out).load()


def _frames(ds, shuffle=True):
    rng = np.random.default_rng(7)
    for t in range(ds.sizes["time"]):
        nc = int(ds.n_contacts[t])
        ci, cj, fn = (ds[v].values[t, :nc] for v in ("contact_i", "contact_j", "fn"))
        if shuffle:
            p = rng.permutation(nc)
            flip = rng.random(nc) < 0.5
            ci, cj, fn = np.where(flip, cj[p], ci[p]), np.where(flip, ci[p], cj[p]), fn[p]
        yield {"time": float(ds.time[t]), "wall_vx": float(ds.wall_vx[t]),
               "wall_x": float(ds.wall_x[t]), "x": ds.x.values[t],
               "contact_i": ci, "contact_j": cj, "fn": fn}


def test_canonical_contacts_is_the_stored_order(demo_run):
    ds = demo_run
    t = 17
    nc = int(ds.n_contacts[t])
    ci, cj, fn = (ds[v].values[t, :nc] for v in ("contact_i", "contact_j", "fn"))
    p = np.random.default_rng(0).permutation(nc)
    lo, hi, f = canonical_contacts(cj[p], ci[p], ds.sizes["particle"], fn[p])
    assert np.array_equal(lo, ci) and np.array_equal(hi, cj) and np.array_equal(f, fn)


def test_measure_stream_equals_batch_bit_for_bit(demo_run):
    ds = demo_run
    ref = evaluate(ds, NAMES)
    ms = MeasureStream(NAMES, radius=ds.radius.values, role=ds.role.values,
                       box_width=ds.attrs["box_width"])
    got = {n: np.full(ds.sizes["time"], -1.0) for n in NAMES}
    for fr in _frames(ds):
        for name, i, v in ms.push(fr):
            got[name][i] = v
    for name, i, v in ms.finish():
        got[name][i] = v
    for n in NAMES:
        assert np.array_equal(ref[n].values, got[n], equal_nan=True), n


def test_live_nme_and_events_equal_batch(demo_run):
    ds = demo_run
    n = ds.sizes["time"]
    models = {"v_x": "v_x", "f_plr": "f_plr", "w2b0": "w2b0"}
    seen = []
    la = LiveAnalysis(["v_x", "f_plr", "w2b0", "f_bc"], models, radius=ds.radius.values,
                      role=ds.role.values, box_width=ds.attrs["box_width"], n_frames=n,
                      thresholds={"v_x": 0.02}, burn_in=40, on_warning=seen.append)
    assert la.calibration == calibration_length(n) == 64
    for fr in _frames(ds):
        la.push(fr)
    ref = evaluate(ds, ["v_x", "f_plr", "w2b0"])
    for m, p in models.items():
        batch = run(ref[m].values, preset(p)).nme.values
        live = la.nme[m]
        assert np.array_equal(np.isnan(batch), np.isnan(live)), m
        ok = np.isfinite(batch)
        np.testing.assert_allclose(live[ok], batch[ok], rtol=1e-12, atol=0, err_msg=m)
        ev = online_events(batch, la.thresholds[m], m=25, burn_in=40)
        lv = la.events()[m]
        assert np.array_equal(ev[["start", "end"]].to_numpy(), lv[["start", "end"]].to_numpy()), m
        assert np.array_equal(ev["complete"].to_numpy(), lv["complete"].to_numpy()), m
        # one warning per event start, at the sample that crossed
        starts = sorted(w.frame for w in seen if w.measure == m)
        assert starts == sorted(ev["start"].tolist()), m
    assert la.thresholds["v_x"] == 0.02
    # the learned thresholds are the T_e^c of the calibration window's NME
    from grandata.events import scan_thresholds

    e = run(ref["f_plr"].values, preset("f_plr")).nme.values[: la.calibration]
    assert la.thresholds["f_plr"] == scan_thresholds(e, m=25, burn_in=40).Te_c


def test_live_state_pickles_and_resumes(demo_run):
    """Stopping after k frames, pickling and continuing gives the uninterrupted numbers."""
    ds = demo_run
    n = ds.sizes["time"]
    kw = dict(radius=ds.radius.values, role=ds.role.values, box_width=ds.attrs["box_width"],
              n_frames=n, thresholds={"w2b0": 0.01}, burn_in=40)
    full = LiveAnalysis(["v_x", "w2b0"], {"w2b0": "w2b0"}, **kw)
    frames = list(_frames(ds, shuffle=False))
    for fr in frames:
        full.push(fr)
    part = LiveAnalysis(["v_x", "w2b0"], {"w2b0": "w2b0"}, **kw)
    for fr in frames[:150]:
        part.push(fr)
    resumed = pickle.loads(pickle.dumps(part))
    for fr in frames[150:]:
        resumed.push(fr)
    assert np.array_equal(full.nme["w2b0"], resumed.nme["w2b0"], equal_nan=True)
    assert [(w.frame, w.nme) for w in full.warnings] == [(w.frame, w.nme) for w in resumed.warnings]


def test_live_rejects_bad_setup(demo_run):
    ds = demo_run
    kw = dict(radius=ds.radius.values, role=ds.role.values, box_width=ds.attrs["box_width"])
    with pytest.raises(ValueError, match="not among the measures"):
        LiveAnalysis(["v_x"], {"w2b0": "w2b0"}, n_frames=10, **kw)
    with pytest.raises(ValueError, match="T_e for 'v_x'"):
        LiveAnalysis(["v_x"], {"v_x": "v_x"}, n_frames=10, thresholds={"v_x": -1.0}, **kw)
    with pytest.raises(ValueError, match="calibration"):
        LiveAnalysis(["v_x"], {"v_x": "v_x"}, n_frames=10, calibration=11, **kw)
