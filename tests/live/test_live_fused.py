"""The fused warning live (issue 24, item 5): ``[live] fused_model`` scores every output of a
real LAMMPS live run as frames arrive; the score equals the batch ``score_dataset`` of the
finished run's files, survives a kill and ``--resume``, and bad model files are refused.

The model file is hand-written (valid JSON of the model-file format): every feature has a
nonzero coefficient on a standardisation of the order of the demo run's own spread, so an
error in any feature moves the score.
"""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

import grandata
from grandata.live.writer import LiveConfig, live_paths, open_live
from grandata.predict.modelfile import load_model, score_dataset
from grandata.sim import simulate
from grandata.sim.scene import Store

MEASURES = ["v_x", "wall_x", "f_plr", "w2b0", "f_bc"]
MODELS = {"v_x": "v_x", "f_plr": "f_plr", "w2b0": "w2b0"}
FRAMES = 3000
V_L = 5e-4  # the offline rule's v_l: 7 slips in these 3000 outputs (none at the paper's 2e-3)
NME_RTOL = 1e-12  # the live NME vs the batch NME (tests/live/test_live_runs.py)

#: feature -> (centre, scale) of the order of the demo run's values (hand-chosen)
FEATURES = {
    "log_abs_nme_v_x": (-3.6, 0.5), "log_max_nme_v_x": (-3.2, 0.25),
    "log_abs_nme_f_plr": (-3.4, 0.5), "log_max_nme_f_plr": (-2.7, 0.3),
    "log_abs_nme_w2b0": (-3.1, 0.8), "log_max_nme_w2b0": (-1.9, 0.6),
    "f_bc": (0.0, 3e-6),
    "log_var_v_x": (-7.6, 0.4), "kurt_v_x": (-0.9, 0.6), "acf1_v_x": (0.999, 0.002),
    "log_var_f_plr": (-11.1, 0.4), "kurt_f_plr": (0.7, 1.4), "acf1_f_plr": (0.75, 0.09),
    "log_var_w2b0": (-8.9, 0.7), "kurt_w2b0": (6.0, 8.0), "acf1_w2b0": (0.8, 0.13),
    "log_var_f_bc": (-14.6, 6.3), "kurt_f_bc": (80.0, 21.0), "acf1_f_bc": (-0.017, 0.006),
    "age": (600.0, 350.0), "spring_force": (0.05, 0.0013), "hazard": (0.3, 0.2),
}


def write_model(path: Path, coef_sign: int = 1) -> Path:
    """A valid model file: coefficients +-0.4 alternating, intercept 0."""
    names = list(FEATURES)
    centre = [FEATURES[f][0] for f in names]
    coef = [coef_sign * 0.4 * (-1) ** j for j in range(len(names))]
    d = {"format": "grandata-predict-model", "version": 1, "kind": "logistic", "horizon": 50,
         "features": {"max_window": 50, "stat_window": 100, "nme_keys": ["v_x", "f_plr", "w2b0"],
                      "measures": ["v_x", "f_plr", "w2b0", "f_bc"]},
         "gaps": [150, 300, 450, 600, 900],
         "model": {"features": names, "median": centre, "mean": centre,
                   "scale": [FEATURES[f][1] for f in names], "coef": coef, "intercept": 0.0},
         "train": {"runs": ["hand-written"], "n_rows": 0, "seed": 0}}
    path.write_text(json.dumps(d))
    return path


def _config(model: Path | None, threshold: float = 0.5) -> LiveConfig:
    return LiveConfig(measures=MEASURES, models=MODELS, thresholds={"v_x": 0.05}, burn_in=100,
                      store=Store(frames="all"), echo=False, v_l=V_L,
                      fused_model=None if model is None else str(model),
                      fused_threshold=threshold)


@pytest.fixture(scope="module")
def model_file(tmp_path_factory) -> Path:
    return write_model(tmp_path_factory.mktemp("model") / "fused.json")


@pytest.fixture(scope="module")
def live_fused(tmp_path_factory, model_file):
    out = tmp_path_factory.mktemp("livefused") / "run.nc"
    simulate("demo", out, frames=FRAMES, progress=False, live=_config(model_file))
    return out


@pytest.fixture(scope="module")
def batch_events(live_fused) -> Path:
    """The batch events file of the finished run at the live run's offline rule: the events
    stage (grandata.events.analyze, v_l = V_L) on its NME file."""
    from grandata.events import analyze
    from grandata.io import load_dataset, write_dataset

    paths = live_paths(live_fused)
    nme = load_dataset(paths["nme"])
    th = json.loads(load_dataset(paths["measures"]).attrs["grandata_live"])["thresholds"]
    dst = live_fused.parent / "batch.events.nc"
    write_dataset(analyze(nme, m=25, burn_in=100, v_l=V_L, Te_c=th).to_datatree(nme), dst)
    return dst


def _two_pass(x: np.ndarray, w: int) -> dict[str, np.ndarray]:
    """Rolling log10 variance, excess kurtosis and lag-1 correlation of every full window,
    by the two-pass formulas (numpy, independent of grandata.predict), NaN elsewhere."""
    from numpy.lib.stride_tricks import sliding_window_view

    n = x.size
    v = sliding_window_view(x, w)
    d = v - v.mean(axis=1, keepdims=True)
    m2, m4 = (d ** 2).mean(axis=1), (d ** 4).mean(axis=1)
    out = {k: np.full(n, np.nan) for k in ("log_var", "kurt", "acf1")}
    out["log_var"][w - 1:] = np.log10((d ** 2).sum(axis=1) / (w - 1) + 1e-30)
    with np.errstate(invalid="ignore", divide="ignore"):
        out["kurt"][w - 1:] = ((w + 1) * (m4 / m2 ** 2 - 3) + 6) * (w - 1) / ((w - 2) * (w - 3))
        p = v[1:] - v[1:].mean(axis=1, keepdims=True)   # window t - w + 1 .. t, t >= w
        q = v[:-1] - v[:-1].mean(axis=1, keepdims=True)  # its lag-1 copy
        out["acf1"][w:] = (p * q).sum(axis=1) / np.sqrt((p ** 2).sum(axis=1) * (q ** 2).sum(axis=1))
    return out


def score_tolerance(model, events: Path) -> float:
    """The bound of |live - batch| of the score, from the two computations.

    The score is sigmoid(eta), |d score| <= |d eta| / 4, eta = sum_j coef_j (x_j - mean_j)
    / scale_j: the bound is 1/4 sum_j |coef_j| / scale_j * delta_j, delta_j the largest
    difference of feature j between the live and the batch computation. The live measures
    are the batch's bit for bit (tests/live/test_live_runs.py), so:

    * log10 |NME| and its running max: the live NME equals the batch NME to NME_RTOL,
      delta = NME_RTOL / ln 10;
    * the rolling statistics of a measure read the same numbers by two formulas: pandas'
      online updates (batch) and the two-pass sums over the window (live); delta = twice
      the largest difference of pandas' value from the two-pass one computed here by numpy
      (:func:`_two_pass`: the stream's formulas, its rounding at most pandas' again);
    * age, hazard, f_bc, spring_force: the same operations on the same numbers, delta = 0.
    """
    from grandata.predict.features import FeatureSpec, feature_frame, load_run

    run = load_run(events)
    X = feature_frame(run, FeatureSpec())
    w = model.spec.stat_window
    delta = {}
    for k in model.spec.nme_keys:
        delta[f"log_abs_nme_{k}"] = delta[f"log_max_nme_{k}"] = NME_RTOL / np.log(10)
    for m in model.spec.measures:
        ref = _two_pass(run.measures[m], w)
        for stat, r in ref.items():
            b = X[f"{stat}_{m}"].to_numpy()
            ok = np.isfinite(b) & np.isfinite(r)
            delta[f"{stat}_{m}"] = 2 * float(np.max(np.abs(b[ok] - r[ok]))) if ok.any() else 0.0
    lm = model.model
    terms = [abs(c) / s * delta.get(f, 0.0) for f, c, s in zip(lm.features, lm.coef, lm.scale)]
    return 0.25 * float(np.sum(terms))


def test_live_fused_score_equals_batch(live_fused, model_file, batch_events):
    """live == batch: the streamed fused_score of every output equals score_dataset on the
    finished run's events file (its NMEs recomputed by the batch models, its slips by the
    offline rule on the whole series), within the bound of the computation; the score
    moves (not a constant that would match anything) and slip ends reset the age."""
    from grandata.predict.features import load_run

    paths = live_paths(live_fused)
    model = load_model(model_file)
    slips = load_run(batch_events).slips
    assert (slips[:, 1] + 50 < FRAMES).sum() >= 5, slips  # ends the live stream must find
    batch = score_dataset(model, batch_events)["fused_score"].values
    f = xr.load_dataset(paths["fused"])
    live = f["fused_score"].values
    assert live.shape == batch.shape == (FRAMES,)
    assert np.isfinite(live).all() and np.isfinite(batch).all()
    assert np.ptp(live) > 0.1, np.ptp(live)
    tol = score_tolerance(model, batch_events)
    diff = float(np.max(np.abs(live - batch)))
    print(f"live == batch: max |diff| = {diff:.3g}, bound {tol:.3g}")
    assert diff <= tol, (diff, tol)
    # the streamed series of the checkpoints is the file's
    assert np.array_equal(open_live(live_fused)["fused_score"].values, live)
    a = f["fused_score"].attrs
    assert a["units"] == "1" and "P(a slip starts within 50 outputs)" in a["long_name"]
    assert a["grandata_fused_model"] == model_file.name
    import hashlib

    assert a["grandata_fused_model_sha256"] == hashlib.sha256(model_file.read_bytes()).hexdigest()
    # warnings: the onsets of the NME detectors' rule on the score (after the burn-in)
    from grandata.events import online_events

    lines = [json.loads(s) for s in paths["warnings"].read_text().splitlines()]
    fused = [w for w in lines if w["measure"] == "fused"]
    ev = online_events(live, 0.5, m=25, burn_in=100)
    assert [w["frame"] for w in fused] == list(ev["start"])
    assert all(w["nme"] >= 0.5 and w["T_e"] == 0.5 for w in fused)


def test_live_fused_fails_on_the_wrong_input(live_fused, model_file, batch_events, tmp_path):
    """The comparison can fail: the batch score of another model (the coefficients'
    signs flipped), of the run with one input shifted by a sample, or of the slips of
    the paper's v_l (none here: the live ages would not reset) is far outside the bound."""
    paths = live_paths(live_fused)
    model = load_model(model_file)
    live = xr.load_dataset(paths["fused"])["fused_score"].values
    tol = score_tolerance(model, batch_events)

    def off(other, path) -> float:
        return float(np.max(np.abs(score_dataset(other, path)["fused_score"].values - live)))

    assert off(load_model(write_model(tmp_path / "flip.json", coef_sign=-1)), batch_events) > 100 * tol
    from grandata.io import load_dataset, write_dataset

    tree = load_dataset(batch_events)  # schema 2.0: the NME of w2b0 in group dlm/w2b0
    g = tree["dlm/w2b0"].to_dataset(inherit=False)
    g["nme"] = ("time", np.roll(g["nme"].values, 1), g["nme"].attrs)
    tree["dlm/w2b0"] = g
    write_dataset(tree, tmp_path / "shifted.events.nc")
    assert off(model, tmp_path / "shifted.events.nc") > 100 * tol
    from grandata.events import analyze

    th = json.loads(load_dataset(paths["measures"]).attrs["grandata_live"])["thresholds"]
    nme = load_dataset(paths["nme"])
    nme.dataset = nme.to_dataset(inherit=False).drop_vars(["stick_start", "stick_end"])
    paper = analyze(nme, m=25, burn_in=100, Te_c=th)  # the paper's v_l, 2e-3: no slip here
    write_dataset(paper.to_datatree(nme), tmp_path / "paper_vl.events.nc")
    assert off(model, tmp_path / "paper_vl.events.nc") > 100 * tol


def test_live_events_file_uses_the_scenes_offline_rule(live_fused, model_file, batch_events):
    """The live run's own RUN.events.nc (and its NME's stick windows) use the live config's
    offline rule (v_l = V_L here), as the batch stages do: its slips are those of the
    offline rule at V_L on the live v_x, and the fused score of that file is the live one
    (within the live == batch bound). Before, it used the paper's v_l whatever the scene."""
    from grandata.io import load_dataset
    from grandata.regime import offline_slips

    paths = live_paths(live_fused)
    ev = load_dataset(paths["events"]).to_dataset(inherit=False)  # the root: slips, windows
    assert float(ev["stick_start"].attrs["offline_v_l"]) == V_L
    vx = load_dataset(paths["measures"])["v_x"].values
    slips = offline_slips(vx, v_l=V_L)
    assert len(slips) > 0
    np.testing.assert_array_equal(ev["slip_start"].values, slips["start"].values)
    live = xr.load_dataset(paths["fused"])["fused_score"].values
    got = score_dataset(load_model(model_file), paths["events"])["fused_score"].values
    assert np.max(np.abs(got - live)) <= score_tolerance(load_model(model_file), batch_events)


def test_live_fused_resumed_equals_uninterrupted(tmp_path, live_fused, model_file):
    """Killed after its first checkpoints and resumed, the live run's fused scores equal the
    uninterrupted run's bit for bit (the score's stream state is restored exactly from the
    checkpoint and fed the same numbers), and so do its fused warnings."""
    from test_live_runs import _kill_when

    out = tmp_path / "killed.nc"
    (tmp_path / "tests_fused_cfg.py").write_text(
        "from grandata.live.writer import LiveConfig\nfrom grandata.sim.scene import Store\n"
        f"def cfg():\n    return LiveConfig(measures={MEASURES!r}, models={MODELS!r}, "
        f"thresholds={{'v_x': 0.05}}, burn_in=100, store=Store(frames='all'), echo=False, "
        f"v_l={V_L!r}, fused_model={str(model_file)!r}, fused_threshold=0.5)\n")
    code = ("from grandata.sim import simulate; from tests_fused_cfg import cfg; "
            f"simulate('demo', {str(out)!r}, frames={FRAMES}, progress=False, live=cfg())")
    _kill_when(out, 1000, code, tmp_path)
    assert not out.exists()
    part = open_live(out)["fused_score"].values
    assert part.size >= 1000 and np.isfinite(part[:900]).all()
    # a resume under another [live] analysis is refused in one line, and changes nothing
    other = write_model(tmp_path / "other.json", coef_sign=-1)
    same_name = tmp_path / "m2" / model_file.name
    same_name.parent.mkdir()
    write_model(same_name, coef_sign=-1)  # the checkpoint's file name, other bytes
    for cfg, fault in [(_config(other), "fused_model: 'fused.json' (sha256 "),
                       (_config(same_name), "fused_model: 'fused.json' (sha256 "),
                       (_config(None), "fused_model: 'fused.json' != none"),
                       (_config(model_file, threshold=0.3), "fused_threshold: 0.5 != 0.3")]:
        with pytest.raises(ValueError, match="differs from the one the run was started with") as ei:
            simulate("demo", out, frames=FRAMES, progress=False, live=cfg, resume=True)
        assert fault in str(ei.value) and "\n" not in str(ei.value)
    assert np.array_equal(open_live(out)["fused_score"].values, part, equal_nan=True)
    simulate("demo", out, frames=FRAMES, progress=False, live=_config(model_file), resume=True)
    a = xr.load_dataset(live_paths(live_fused)["fused"])["fused_score"].values
    b = xr.load_dataset(live_paths(out)["fused"])["fused_score"].values
    assert np.array_equal(a, b)
    wa, wb = ([json.loads(s) for s in live_paths(p)["warnings"].read_text().splitlines()]
              for p in (live_fused, out))
    assert [w["frame"] for w in wa if w["measure"] == "fused"] == \
        [w["frame"] for w in wb if w["measure"] == "fused"]


def _scene(tmp_path: Path, live: str) -> Path:
    text = (Path(grandata.__file__).parent / "scenes" / "demo.toml").read_text()
    scene = tmp_path / "s.toml"
    scene.write_text(text + "\n[live]\necho = false\n" + live)
    return scene


def test_scene_key_resolves_the_model_beside_the_scene(tmp_path, model_file):
    from grandata.config import DEFAULT_FUSED_THRESHOLD
    from grandata.live import live_config

    (tmp_path / "m").mkdir()
    write_model(tmp_path / "m" / "f.json")
    cfg = live_config(_scene(tmp_path, 'fused_model = "m/f.json"\n'))
    assert cfg.fused_model == str(tmp_path / "m" / "f.json")
    assert cfg.fused_threshold == DEFAULT_FUSED_THRESHOLD == 0.5
    assert cfg.events_window == 50 and cfg.v_l == 2e-3
    cfg = live_config(_scene(tmp_path, 'fused_model = "m/f.json"\nfused_threshold = 0.2\n'))
    assert cfg.fused_threshold == 0.2
    assert live_config(_scene(tmp_path, "")).fused_model is None


@pytest.mark.parametrize("live, fault", [
    ('fused_model = "nope.json"\n', "nope.json: no such model file"),
    ('fused_model = "bad.json"\n', "bad.json: not a JSON model file"),
    ('fused_model = "nogaps.json"\n', "nogaps.json: key 'gaps' missing"),
    ('fused_model = "needs_wz.json"\n', "needs_wz.json: the model's features need the measure(s) ['wz']"),
    ('fused_model = "needs_fbc.json"\n', "needs_fbc.json: the model's features need the NME(s) ['nme_f_bc']"),
    ('fused_model = "f.json"\nfused_threshold = 1.5\n', "[live] fused_threshold: a probability in (0, 1)"),
    ('fused_model = "f.json"\nfused_treshold = 0.5\n', "fused_treshold"),
])
def test_bad_model_files_are_refused_in_one_line(tmp_path, live, fault):
    """`grandata simulate SCENE --live` exits 1 with one line naming the file and the fault
    (before anything is simulated)."""
    good = json.loads(write_model(tmp_path / "f.json").read_text())
    (tmp_path / "bad.json").write_text("{nope")
    (tmp_path / "nogaps.json").write_text(json.dumps({k: v for k, v in good.items() if k != "gaps"}))
    wz = {**good, "features": {**good["features"], "measures": ["v_x", "f_plr", "wz"]}}
    (tmp_path / "needs_wz.json").write_text(json.dumps(wz))
    fbc = {**good, "features": {**good["features"], "nme_keys": ["v_x", "f_bc"]}}
    (tmp_path / "needs_fbc.json").write_text(json.dumps(fbc))
    scene = _scene(tmp_path, live)
    out = tmp_path / "run.nc"
    r = subprocess.run([sys.executable, "-m", "grandata", "simulate", str(scene), "-o", str(out),
                        "--frames", "100", "--live", "-q"], capture_output=True, text=True)
    lines = [ln for ln in r.stderr.strip().splitlines() if ln.strip()]
    assert r.returncode == 1, r.stderr
    assert len(lines) == 1 and fault in lines[0] and str(scene) in lines[0], r.stderr
    assert not out.exists()


def test_cli_and_live_run_write_the_fused_score(tmp_path):
    """`grandata simulate SCENE --live` with `[live] fused_model` writes RUN.fused.nc and
    names it; grandata.live.run gives the same scores and the fused warnings (callback)."""
    from grandata.live import run as live_run

    write_model(tmp_path / "f.json")
    scene = _scene(tmp_path, 'fused_model = "f.json"\ncalibration = 100\n')
    out = tmp_path / "cli.nc"
    r = subprocess.run([sys.executable, "-m", "grandata", "simulate", str(scene), "-o", str(out),
                        "--frames", "400", "--live"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    fused = live_paths(out)["fused"]
    assert str(fused) in r.stdout + r.stderr
    a = xr.load_dataset(fused)["fused_score"].values
    assert a.size == 400 and np.isfinite(a).all()  # a NaN feature is imputed by the model
    got = []
    paths = live_run(scene, tmp_path / "api.nc", on_warning=got.append, frames=400, progress=False)
    b = xr.load_dataset(paths["fused"])["fused_score"].values
    assert np.array_equal(a, b, equal_nan=True)
    lines = [json.loads(s) for s in paths["warnings"].read_text().splitlines()]
    assert [w.frame for w in got if w.measure == "fused"] == \
        [w["frame"] for w in lines if w["measure"] == "fused"]
