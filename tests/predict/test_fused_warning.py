"""grandata.predict (issue 24): causal features, leakage, the model file, the CLI.

The runs here are synthetic ``events.nc`` files (real netCDF, the variables the pipeline
writes) whose slips are placed by a memoryless (geometric) clock: nothing in the past says
when the next slip starts, so a causal warning cannot beat chance, while a feature that
reads the future can forecast them perfectly.
"""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from grandata.predict import FeatureSpec, feature_frame, hazard_at, hazard_table, load_run
from grandata.predict.evaluate import pooled_skill
from grandata.predict.features import labels, time_to_next
from grandata.predict.modelfile import ModelFileError, load_model, save_model, score_dataset, train
from grandata.predict.ttf import renewal_ttf, true_age
from grandata.skill import renewal_score, window_max

SLIP_LEN = 60  # longer than H = 50: no stick output right after a slip sees its start
END_WINDOW = 50


def _synthetic_run(path: Path, seed: int, n: int = 12000, mean_gap: float = 300.0) -> Path:
    """A run folder with an ``events.nc`` of memoryless slips (gaps geometric, so the
    hazard is flat) and measures that are noise outside slips and large inside them."""
    rng = np.random.default_rng(seed)
    slips, t = [], int(rng.geometric(1 / mean_gap)) + 200
    while t + SLIP_LEN + END_WINDOW < n:
        slips.append((t, t + SLIP_LEN - 1))
        t = t + SLIP_LEN - 1 + int(rng.geometric(1 / mean_gap))
    sl = np.array(slips, np.int64)
    inside = np.zeros(n, bool)
    for s, e in sl:
        inside[s:e] = True  # the end is the first calm output, as in the offline rule
    vx = 1e-4 * rng.standard_normal(n) + np.where(inside, 5e-3, 0.0)
    meas = {"v_x": vx, "f_plr": 0.3 + 0.01 * rng.standard_normal(n) + 0.1 * inside,
            "w2b0": 1.0 + 0.05 * rng.standard_normal(n) + 0.5 * inside,
            "f_bc": np.abs(1e-3 * rng.standard_normal(n)) * (rng.uniform(size=n) < 0.1)}
    time = 3000.0 + 0.2 * np.arange(n)
    wall_x = 8.0 + np.cumsum(np.abs(vx)) * 0.2
    ds = xr.Dataset({k: ("time", v) for k, v in meas.items()}, coords={"time": time})
    ds["wall_x"] = ("time", wall_x)
    ds["slip_start"] = ("event_slip", sl[:, 0])
    ds["slip_end"] = ("event_slip", sl[:, 1])
    ds.attrs.update({"spring_anchor0": 7.8, "v_spring": 1.5e-3, "k_spring": 0.013, "events_window": END_WINDOW})
    # schema 2.0: one group <path>/<measure> per NME, with its events at T_e^c
    groups = {}
    for k in ("v_x", "f_plr", "w2b0"):
        groups[f"dlm/{k}"] = xr.Dataset({"nme": ("time", rng.standard_normal(n) * (1 + 5 * inside))})
    for k in ("v_x", "f_plr", "w2b0"):
        groups[f"uc/{k}"] = xr.Dataset({"nme": ("time", rng.standard_normal(n))})
    # W2B0 events: every 150 outputs (8 long); f_plr events: every 300 (so half are local changes)
    for k, every in (("w2b0", 150), ("f_plr", 300)):
        e0 = np.arange(120, n - 20, every)
        groups[f"dlm/{k}"]["event_start"] = ("event", e0)
        groups[f"dlm/{k}"]["event_end"] = ("event", e0 + 8)
    path.mkdir(parents=True, exist_ok=True)
    xr.DataTree.from_dict({"/": ds, **groups}).to_netcdf(path / "events.nc")
    return path


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> list[Path]:
    base = tmp_path_factory.mktemp("predict")
    return [_synthetic_run(base / f"r{s}", seed=s) for s in range(4)]


def test_features_read_only_the_past(runs):
    """Every feature at t is the same whether the series stops at t or goes on."""
    run = load_run(runs[0])
    full = feature_frame(run)
    for m in (700, 3333, 9001):
        cut = load_run(runs[0])
        cut.measures = {k: v[:m] for k, v in cut.measures.items()}
        cut.nme = {k: v[:m] for k, v in cut.nme.items()}
        cut.time = cut.time[:m]
        cut.spring = cut.spring[:m]
        cut.slips = cut.slips[cut.slips[:, 1] < m]  # the offline rule on the prefix: ended slips
        part = feature_frame(cut)
        np.testing.assert_allclose(part.to_numpy(), full.iloc[:m].to_numpy(), rtol=1e-12, atol=0, equal_nan=True)


def test_a_feature_reading_the_future_forecasts_the_causal_pipeline_does_not(runs):
    """Leakage check: the slips are memoryless, so a causal score has no skill (area ~0.5),
    while a feature that reads the future (minus the outputs to the next slip start, what a
    forward window of v_x gives away) forecasts every slip (area 1)."""
    H = 50
    model = train(runs[:3], H)
    test = load_run(runs[3])
    fused = score_dataset(model, runs[3])["fused_score"].values
    future = -time_to_next(test.n, test.slips)
    a_future = pooled_skill([future], [test.slips], H, n_boot=10)[0]
    a_fused = pooled_skill([fused], [test.slips], H, n_boot=10)[0]
    assert a_future > 0.99
    # chance level with ~35 slips: sd of the area about 0.05
    assert a_fused < 0.7, a_fused


def test_hazard_feature_is_the_skill_renewal_null(runs):
    """The hazard table read at the true age equals grandata.skill.renewal_score with the
    same gaps (an independent implementation), at every output where the null is defined."""
    r = load_run(runs[1])
    gaps = np.array([5, 17, 17, 40, 120, 300, 301])
    for H in (1, 25, 100):
        ref = renewal_score(r.n, r.slips, H, gaps=gaps)
        mine = hazard_at(hazard_table(gaps, H), true_age(r.n, r.slips))
        ok = np.isfinite(ref)
        assert ok.sum() > 1000
        np.testing.assert_allclose(mine[ok], ref[ok], rtol=0, atol=1e-15)


def test_renewal_ttf_by_hand():
    g = np.array([10, 20, 30])
    got = renewal_ttf(np.array([0.0, 15.0, 29.0, 30.0, np.nan]), g)
    np.testing.assert_allclose(got[:4], [20.0, 10.0, 1.0, 1.0])
    assert np.isnan(got[4])


def test_labels_by_hand():
    y = labels(12, np.array([[5, 6], [10, 11]]), 3)
    #            t: 0  1  2  3  4  5  6  7  8  9 10 11
    assert y.tolist() == [0, 0, 1, 1, 1, 0, 0, 1, 1, 1, 0, 0]


def test_pooled_area_is_the_mann_whitney_of_the_runs_together(runs):
    """Pooled area skill = P(M_slip > M_stick) + P(=)/2 over both runs' window maxima,
    counted by brute force (each run's windows on that run only)."""
    H = 40
    rng = np.random.default_rng(3)
    rs = [load_run(p) for p in runs[:2]]
    scores = [np.round(rng.uniform(size=r.n), 2) for r in rs]
    ms, mk = [], []
    for s, r in zip(scores, rs):
        m = window_max(s, H)
        t = np.arange(r.n)
        stick = t >= H
        for a, b in r.slips:
            stick &= ~((t >= a) & (t <= b))
        mk.append(m[stick])
        ms.append(m[r.slips[r.slips[:, 0] >= H, 0]])
    ms, mk = np.concatenate(ms), np.concatenate(mk)
    gt = (ms[:, None] > mk[None, :]).mean() + 0.5 * (ms[:, None] == mk[None, :]).mean()
    a = pooled_skill(scores, [r.slips for r in rs], H, n_boot=10)[0]
    assert a == pytest.approx(gt, abs=1e-12)


def test_train_and_score_are_deterministic_and_the_file_is_exact(runs, tmp_path):
    from sklearn.linear_model import LogisticRegression

    m1, m2 = train(runs[:2], 50, seed=7), train(runs[:2], 50, seed=7)
    f1, f2 = save_model(m1, tmp_path / "a.json"), save_model(m2, tmp_path / "b.json")
    assert f1.read_text() == f2.read_text()
    back = load_model(f1)
    s1 = score_dataset(back, runs[2])["fused_score"].values
    s2 = score_dataset(load_model(f2), runs[2])["fused_score"].values
    assert np.array_equal(s1, s2) and np.isfinite(s1).all()
    # the file's numpy scoring against scikit-learn's own predict_proba
    lm = back.model
    X = feature_frame(load_run(runs[2]), FeatureSpec())
    X["hazard"] = hazard_at(back.hazard, X["age"].to_numpy())
    sk = LogisticRegression()
    sk.classes_ = np.array([0, 1])
    sk.coef_ = lm.coef[None, :]
    sk.intercept_ = np.array([lm.intercept])
    np.testing.assert_allclose(s1, sk.predict_proba(lm._z(X))[:, 1], rtol=1e-12)


def _cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "grandata", *args], capture_output=True, text=True)


def test_cli_train_score_and_bad_model_files(runs, tmp_path):
    model = tmp_path / "m.json"
    r = _cli("predict", "train", str(runs[0]), str(runs[1]), "-o", str(model), "--horizon", "50", "-q")
    assert r.returncode == 0, r.stderr
    r = _cli("predict", "score", str(model), str(runs[2]), "-o", str(tmp_path / "s.nc"), "-q")
    assert r.returncode == 0, r.stderr
    with xr.open_dataset(tmp_path / "s.nc") as ds:
        assert ds["fused_score"].attrs["units"] == "1" and ds.sizes["time"] == 12000
    good = json.loads(model.read_text())
    bad = {
        "not json": "{nope",
        "format": json.dumps({**good, "format": "pickle"}),
        "coef": json.dumps({**good, "model": {**good["model"], "coef": good["model"]["coef"][:-1]}}),
        "missing key": json.dumps({k: v for k, v in good.items() if k != "gaps"}),
        "gaps": json.dumps({**good, "gaps": [3.5, -1]}),
        "scale": json.dumps({**good, "model": {**good["model"], "scale": [0.0] * len(good["model"]["scale"])}}),
    }
    for name, text in bad.items():
        p = tmp_path / f"bad_{name.replace(' ', '_')}.json"
        p.write_text(text)
        with pytest.raises(ModelFileError):
            load_model(p)
        r = _cli("predict", "score", str(p), str(runs[2]), "-o", str(tmp_path / f"{name}.nc"))
        assert r.returncode == 1, (name, r.stderr)
        lines = [ln for ln in r.stderr.strip().splitlines() if ln.strip()]
        assert len(lines) == 1 and str(p) in lines[0], (name, r.stderr)
        assert not (tmp_path / f"{name}.nc").exists()


def test_streaming_score_equals_batch(runs):
    """Live == batch: the fused score fed one output at a time (slip ends told at
    end + window, as the offline rule knows them) equals score_dataset's."""
    from grandata.predict.stream import StreamingScore

    model = train(runs[:2], 50)
    run = load_run(runs[2])
    batch = score_dataset(model, runs[2])["fused_score"].values
    with xr.open_dataset(runs[2] / "events.nc") as ds:
        attrs = dict(ds.attrs)
        wall = ds["wall_x"].values
    st = StreamingScore(model, {k: float(attrs[k]) for k in ("spring_anchor0", "v_spring", "k_spring")},
                        find_ends=False)
    known = {int(e) + END_WINDOW: int(e) for e in run.slips[:, 1]}
    m = 2500  # a few slips and every window filled
    live = np.array([st.update({k: run.measures[k][t] for k in run.measures},
                               {k: run.nme[k][t] for k in run.nme}, time=run.time[t], wall_x=wall[t],
                               slip_end=known.get(t)) for t in range(m)])
    assert run.slips[run.slips[:, 1] + END_WINDOW < m].shape[0] >= 3
    np.testing.assert_allclose(live, batch[:m], rtol=1e-7, atol=1e-12)


def test_precision_at_recall_by_hand():
    from grandata.predict.openq import precision_at_recall

    s, y = np.array([0.9, 0.8, 0.7, 0.1]), np.array([1, 0, 1, 0])
    assert precision_at_recall(s, y, 0.5)[:2] == (1.0, 0.5)
    p, r, th = precision_at_recall(s, y, 1.0)
    assert (p, r, th) == (pytest.approx(2 / 3), 1.0, 0.7)


def test_streaming_slip_ends_are_the_offline_rule(runs):
    """The streaming end rule finds every offline slip's end at end + window, and the
    streaming score, told no slip, equals the batch score of the offline rule's slips."""
    from grandata.predict.stream import StreamingScore, StreamingSlipEnds
    from grandata.regime import offline_slips

    run = load_run(runs[1])
    ref = offline_slips(run.measures["v_x"], v_l=2e-3, window=END_WINDOW)
    ref = ref[ref["complete"]]
    rule = StreamingSlipEnds(2e-3, END_WINDOW)
    found = {t: e for t in range(run.n) if (e := rule.push(run.measures["v_x"][t])) is not None}
    assert list(found.values()) == ref["end"].tolist()
    assert list(found.keys()) == (ref["end"] + END_WINDOW).tolist()
    assert len(found) >= 20
    model = train(runs[:2], 50)
    with xr.open_dataset(runs[1] / "events.nc") as ds:
        attrs = dict(ds.attrs)
        wall = ds["wall_x"].values
    st = StreamingScore(model, {k: float(attrs[k]) for k in ("spring_anchor0", "v_spring", "k_spring")},
                        v_l=2e-3, window=END_WINDOW)
    m = 2500
    live = np.array([st.update({k: run.measures[k][t] for k in run.measures},
                               {k: run.nme[k][t] for k in run.nme}, time=run.time[t], wall_x=wall[t])
                     for t in range(m)])
    # the batch from the offline rule's slips (back-to-back synthetic slips merge there)
    run.slips = ref[["start", "end"]].to_numpy().astype(np.int64)
    X = feature_frame(run)
    X["hazard"] = hazard_at(model.hazard, X["age"].to_numpy())
    batch = model.score_frame(X)[:m]
    assert (ref["end"] + END_WINDOW < m).sum() >= 3
    np.testing.assert_allclose(live, batch, rtol=1e-7, atol=1e-12)


def test_streaming_kurtosis_is_pandas_on_degenerate_windows():
    """The stream's kurtosis equals pandas' rolling one where the window is constant or its
    variance is tiny (f_bc between rare contacts: spikes of 1e-7 on zeros, the case a real
    live run met), whatever the pandas version's rule; and a run without slips has ages
    counted from the start (it raised IndexError)."""
    import pandas as pd

    from grandata.predict.features import known_age
    from grandata.predict.stream import _kurt

    x = np.zeros(800)
    x[[50, 120, 121, 300, 500]] = [3e-7, 1e-3, 2e-9, 0.5, 4.8e-7]  # 500: alone in its windows
    x[200:260] = 0.3
    w = 100
    ref = pd.Series(x).rolling(w, min_periods=w).kurt().to_numpy()
    got = np.array([np.nan] * (w - 1) + [_kurt(x[t - w + 1:t + 1]) for t in range(w - 1, x.size)])
    assert np.array_equal(np.isnan(ref), np.isnan(got))
    ok = np.isfinite(ref)
    assert ok.sum() > 100 and (~ok[w:]).sum() > 10  # both kinds of window are there
    np.testing.assert_allclose(got[ok], ref[ok], rtol=1e-9)
    assert known_age(5, np.zeros((0, 2), np.int64), 50).tolist() == [0.0, 1.0, 2.0, 3.0, 4.0]
