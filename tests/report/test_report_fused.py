"""The report's fused-warning section (issue 24): ``grandata report EVENTS.nc --fused-model
MODEL.json`` scores the run with the model and judges the score beside the |NME|s.

The section's area skill is checked against the Molchan diagram computed here from its
definition (window maxima by a loop, every distinct threshold, trapezoids), on the score that
``grandata predict score`` writes: two routes that share only the model file.
"""
from __future__ import annotations

import json

import numpy as np
import pytest
import xarray as xr
from conftest import DEMO_SCENE

from _fuzz_helpers import run_verb


def _area_by_definition(score: np.ndarray, slips: np.ndarray, H: int) -> float:
    """1 - area under nu(tau): alarm at t when score[t'] >= T for some t' in [t - H, t - 1];
    tau over stick outputs t >= H (outside every closed [start, end]), nu over slips s >= H."""
    n = score.size
    wmax = np.full(n, -np.inf)
    for t in range(H, n):
        w = score[t - H:t]
        w = w[np.isfinite(w)]
        if w.size:
            wmax[t] = w.max()
    in_slip = np.zeros(n, bool)
    for s, e in slips:
        in_slip[s:e + 1] = True
    stick = np.arange(n)[(np.arange(n) >= H) & ~in_slip]
    starts = np.array([s for s, _ in slips if s >= H])
    ths = np.unique(score[np.isfinite(score)])[::-1]  # highest first
    tau = (wmax[stick][None, :] >= ths[:, None]).mean(axis=1)
    nu = 1.0 - (wmax[starts][None, :] >= ths[:, None]).mean(axis=1)
    x = np.concatenate([[0.0], tau, [1.0]])
    y = np.concatenate([[1.0], nu, [0.0]])
    return 1.0 - float(np.sum(np.diff(x) * (y[1:] + y[:-1]) / 2))


@pytest.fixture(scope="module")
def analysed(short_demo, tmp_path_factory):
    """The short demo's measures modelled and analysed with v_l = 5e-4 (slips in 3,000
    outputs), a model
    trained on that run folder (so its report is in-sample) and its score file."""
    d = tmp_path_factory.mktemp("fused_report")
    text = DEMO_SCENE.read_text()
    assert "\nv_l = 2e-3\n" in text
    scene = d / "scene.toml"
    scene.write_text(text.replace("\nv_l = 2e-3\n", "\nv_l = 5e-4\n"))
    run = d / "run"
    run.mkdir()
    nme, events, model, score = d / "nme.nc", run / "events.nc", d / "model.json", d / "score.nc"
    # one offline rule for the models' stick windows, the events and the report
    for argv in (["models", str(short_demo / "measures.nc"), "--scene", str(scene), "-o", str(nme)],
                 ["events", str(nme), "--scene", str(scene), "-o", str(events)],
                 ["predict", "train", str(run), "-o", str(model), "--horizon", "50"],
                 ["predict", "score", str(model), str(run), "-o", str(score)]):
        rc, _, err = run_verb(argv)
        assert rc == 0, (argv, rc, err)
    return {"events": events, "model": model, "score": score, "scene": scene, "dir": d}


def test_fused_section_area_skill_is_the_molchan_definition(analysed):
    from grandata.events import EventAnalysis
    from grandata.io import load_dataset
    from grandata.predict.modelfile import load_model
    from grandata.report.fused import FUSED, fused_skill

    an = EventAnalysis.from_dataset(load_dataset(analysed["events"], stage="events"))
    sk = fused_skill(an, load_model(analysed["model"]), n_boot=200)
    with xr.open_dataset(analysed["score"]) as ds:
        written = ds["fused_score"].values
    assert np.array_equal(sk.score, written)  # the section scores what `predict score` writes
    slips = an.slips[["start", "end"]].to_numpy(np.int64)
    assert len(slips) >= 3
    for H in (50, 100):
        want = _area_by_definition(written, slips, H)
        got = sk.table.loc[FUSED, (H, "area")]
        # both sum O(n) terms of size 1/n: round-off ~ n * eps
        assert abs(got - want) <= 10 * written.size * np.finfo(float).eps, (H, got, want)
        lo, hi = sk.table.loc[FUSED, (H, "low")], sk.table.loc[FUSED, (H, "high")]
        assert lo <= got <= hi or np.isclose(got, lo) or np.isclose(got, hi)
        best = sk.paired.loc["fused - best |NME|", (H, "best")]
        assert best.startswith("|NME| ")
        assert sk.paired.loc["fused - best |NME|", (H, "delta")] == pytest.approx(
            got - sk.table.loc[best, (H, "area")], abs=1e-15)
        # the best |NME| is the highest of the |NME| rows
        nme_rows = [r for r in sk.table.index if r.startswith("|NME|")]
        assert best == max(nme_rows, key=lambda r: sk.table.loc[r, (H, "area")])


def test_report_with_a_fused_model_has_the_section_and_says_in_sample(analysed, tmp_path):
    rep = tmp_path / "rep"
    rc, _, err = run_verb(["report", str(analysed["events"]), "--fused-model",
                           str(analysed["model"]), "-o", str(rep)])
    assert rc == 0, err
    html = (rep / "report.html").read_text()
    assert "Fused warning (model.json)" in html
    sec = html.split("Fused warning (model.json)")[-1].split("<h2")[0]  # the section (after the contents list)
    assert "In-sample: this run is one the model was trained on" in sec
    assert "fused_score" in sec and "fused_molchan_H50" in sec
    assert (rep / "figures" / "fused_score.png").is_file()
    # the model file is an input: listed, never written over
    assert json.loads(analysed["model"].read_text())["format"] == "grandata-predict-model"
    # another run's report (not a training run by path) is not called in-sample
    other = tmp_path / "other.nc"
    other.write_bytes(analysed["events"].read_bytes())
    rc, _, err = run_verb(["report", str(other), "--fused-model", str(analysed["model"]),
                           "-o", str(tmp_path / "rep2")])
    assert rc == 0, err
    sec = (tmp_path / "rep2" / "report.html").read_text().split("Fused warning")[-1].split("<h2")[0]
    assert "In-sample" not in sec and "not among the model" in sec


def test_report_refuses_a_bad_model_file_in_one_line_and_writes_nothing(analysed, tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({**json.loads(analysed["model"].read_text()), "format": "pickle"}))
    for model in (bad, tmp_path / "missing.json"):
        rep = tmp_path / f"rep_{model.stem}"
        rc, _, err = run_verb(["report", str(analysed["events"]), "--fused-model", str(model),
                               "-o", str(rep)])
        lines = [ln for ln in err if ln.strip()]
        assert rc == 1 and len(lines) == 1 and str(model) in lines[0], (rc, err)
        assert not (rep / "report.html").exists()


def test_scene_report_key_resolves_beside_the_scene_and_is_checked_before_running(analysed, tmp_path):
    from grandata.config import load_config
    from grandata.pipeline import plan

    (tmp_path / "m").mkdir()
    (tmp_path / "m" / "f.json").write_bytes(analysed["model"].read_bytes())
    scene = tmp_path / "s.toml"
    scene.write_text(DEMO_SCENE.read_text() + '\n[report]\nfused_model = "m/f.json"\n')
    assert load_config(scene).report.fused_model == str(tmp_path / "m" / "f.json")
    assert plan(scene).report.fused_model == str(tmp_path / "m" / "f.json")
    (tmp_path / "m" / "f.json").write_text("{nope")
    from grandata.sim import SceneError

    with pytest.raises(SceneError, match=r"\[report\] fused_model: .*f.json: not a JSON model file"):
        plan(scene)


def test_report_of_a_run_without_slips_says_the_section_is_not_computed(short_demo, analysed, tmp_path):
    """The demo at the paper's v_l = 2e-3 has no offline slip in 3,000 outputs: the report is
    written and its fused section says why it holds no skill (a bad model is still refused)."""
    rc, _, err = run_verb(["report", str(short_demo / "events.nc"), "--fused-model",
                           str(analysed["model"]), "-o", str(tmp_path / "rep")])
    assert rc == 0, err
    sec = (tmp_path / "rep" / "report.html").read_text().split("Fused warning")[-1].split("<h2")[0]
    assert "not computed: the run has no offline slip" in sec
