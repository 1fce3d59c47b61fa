"""The registry of model paths is real: a third path, registered here, runs through the models
stage, the events analysis and the report with no other edit of the package; and the two
paths of the package, taken from the registry, give the numbers of their own functions."""
from __future__ import annotations

import numpy as np
import pytest
import xarray as xr

from grandata import naming
from grandata.models import (ModelPath, filter, get_path, model_file, model_paths, preset,
                             register_path, resolve, run, run_dataset, run_uc, unregister_path)
from grandata.models.synthetic import synthetic_measures
from grandata.regime import StickWindows

WINDOW = 20  # samples of the toy path's rolling scale


def persistence(y, spec, *, stick=None, name=None, **options) -> object:
    """The toy path: f_t = y_{t-1}, q_t = mean of the last WINDOW squared first differences
    seen before t, nme_t = (y_t - f_t) / sqrt(q_t) (NaN until WINDOW differences are seen)."""
    da = y if isinstance(y, xr.DataArray) else None
    x = np.asarray(y, dtype=float)
    n = x.size
    f = np.full(n, np.nan)
    f[1:] = x[:-1]
    d2 = np.diff(x) ** 2                      # d2[s - 1] = (y_s - y_{s-1})^2
    c = np.concatenate([[0.0], np.cumsum(d2)])
    q = np.full(n, np.nan)
    t = np.arange(WINDOW + 1, n)              # the differences 1..t-1 exist: the last WINDOW of them
    q[t] = (c[t - 1] - c[t - 1 - WINDOW]) / WINDOW
    e = (x - f) / np.sqrt(q)
    dim = da.dims[0] if da is not None else "time"
    u = da.attrs.get("units", "1") if da is not None else "1"
    ds = xr.Dataset({
        "nme": ((dim,), e, {"units": "1", "long_name": "persistence forecast error / rolling scale"}),
        "f": ((dim,), f, {"units": u, "long_name": "persistence forecast y_{t-1}"}),
        "q": ((dim,), q, {"units": f"({u})2" if u != "1" else "1",
                          "long_name": f"mean of the last {WINDOW} squared first differences"}),
    }, attrs={"method": f"persistence, rolling scale over {WINDOW} differences"})
    return PERSIST.results(name or str(getattr(y, "name", None) or "y"), ds)


PERSIST = ModelPath("persist", "persistence", ("nme", "f", "q"), persistence,
                    about="a persistence forecast with a rolling scale (the test's toy path)")


def hand_nme(x: np.ndarray, t: int) -> float:
    """The toy NME at one sample by its definition, with plain Python."""
    diffs = [(x[s] - x[s - 1]) ** 2 for s in range(t - WINDOW, t)]
    return (x[t] - x[t - 1]) / (sum(diffs) / WINDOW) ** 0.5


@pytest.fixture
def toy():
    register_path(PERSIST)
    yield PERSIST
    unregister_path("persist")


@pytest.fixture(scope="module")
def measures():
    return synthetic_measures(5000, seed=11)


def test_the_package_registers_its_two_paths():
    assert model_paths()[:2] == ("dlm", "uc") and get_path("uc").needs == {"stick"}
    with pytest.raises(ValueError, match="unknown model path 'kalman'"):
        get_path("kalman")
    with pytest.raises(ValueError, match="exists"):
        register_path(get_path("dlm"))


def test_dlm_and_uc_through_the_registry_are_run_and_run_uc(measures):
    y = measures.v_x
    got = get_path("dlm").fit(y, preset("v_x"), name="v_x")
    ref = run(y, preset("v_x"), name="v_x")
    for v in ref.data_vars:
        assert got.dataset[v].values.tobytes() == ref[v].values.tobytes(), v
    stick = StickWindows.from_v_x(y).mask
    u = get_path("uc").fit(y, "v_x", stick=stick, name="v_x", max_fit_samples=800)
    r = run_uc(y, "v_x", stick, name="v_x", max_fit_samples=800)
    for a, b in (("nme", "nme_uc"), ("f", "f_uc"), ("q", "q_uc")):
        assert u.dataset[a].values.tobytes() == r[b].values.tobytes(), a


def test_dlm_append_is_one_run_over_the_concatenated_series(measures):
    for m in ("v_x", "f_plr", "w2b0"):
        y = measures[m]
        first = filter(y[:2000], m)
        res = first.append(y[2000:3100]).append(y[3100:])
        # one run over the whole series with the resolved spec of the first part
        ref = run(y, resolve(y[:2000], m))
        for v in ("f", "q", "nme", "s", "dof", "reinit", "reinit_cause", "state_mean", "state_cov"):
            assert res.dataset[v].values.tobytes() == ref[v].values.tobytes(), (m, v)
        assert res.dataset.attrs["reinit_summary"] == ref.attrs["reinit_summary"]
        assert res.dataset.attrs["n_observed"] == ref.attrs["n_observed"]
        assert first.nme.size == 2000  # append returned new results, the first are untouched
        assert "Model results: nme_" + m in res.summary()


def test_uc_append_is_statsmodels_append(measures):
    from statsmodels.tsa.statespace.structural import UnobservedComponents

    y = measures.v_x
    stick = StickWindows.from_v_x(y[:3000])
    first = filter(y[:3000], "v_x", path="uc", stick=stick, max_fit_samples=800)
    res = first.append(y[3000:])
    a = first.dataset.attrs  # statsmodels' own append of the fitted model, no refit
    z = (y.values - a["uc_loc"]) / a["uc_scale"]
    kw = {"level": a["uc_level"], "freq_seasonal": [{"period": 2 * np.pi / a["omega"],
                                                      "harmonics": int(a["harmonics"])}]}
    sm = UnobservedComponents(z[:3000], **kw).filter(a["uc_params"]).append(z[3000:])
    e = np.asarray(sm.standardized_forecasts_error[0], dtype=float)
    ok = np.isfinite(res.nme.values)
    assert ok.sum() > 4900
    np.testing.assert_allclose(res.nme.values[ok], e[ok], rtol=1e-9, atol=1e-12)
    assert "uc (statsmodels)" in res.summary()


def test_a_path_without_continuation_says_so(measures, toy):
    r = filter(measures.v_x, "v_x", path="persist")
    with pytest.raises(NotImplementedError, match="'persist'"):
        r.append(measures.v_x[:10])


def test_a_registered_path_runs_through_the_stages(measures, toy, tmp_path):
    from grandata.events import EventAnalysis, analyze

    out = run_dataset(measures, {"v_x": "v_x", "f_plr": "f_plr", "w2b0": "w2b0"},
                      paths=["dlm", "persist"])
    x = measures.v_x.values
    e = out[naming.group("v_x", "persist")]["nme"].values
    assert out["persist/v_x"].attrs["path"] == "persist"
    for t in (WINDOW + 1, 777, 4999):
        assert e[t] == pytest.approx(hand_nme(x, t), rel=1e-12)
    assert np.isnan(e[:WINDOW + 1]).all() and "f" in out["persist/w2b0"] and "q" in out["persist/f_plr"]
    # the discount path in the same run is untouched
    assert out["dlm/v_x"]["nme"].values.tobytes() == \
        run(measures.v_x, "v_x", name="v_x").nme.values.tobytes()
    an = analyze(out, burn_in=100)
    assert set(an.keys) == {(m, p) for m in ("v_x", "f_plr", "w2b0") for p in ("dlm", "persist")}
    sel = an.sel(measure="v_x", path="persist")
    assert sel.key == ("v_x", "persist") and len(sel.events) > 0
    assert set(an.cross_detection("persist").index) == {"v_x", "f_plr", "w2b0"}
    back = EventAnalysis.from_datatree(an.to_datatree(out))
    assert back.Te_c["v_x", "persist"] == an.Te_c["v_x", "persist"] == an.Te_c["persist_v_x"]
    with pytest.raises(ValueError, match="persistence path"):
        analyze(out, keys=["persist_v_x"], Te_c="paper")


def test_a_registered_path_on_files_and_in_the_report(small_flow, toy, tmp_path):
    from grandata.events.analysis import analyze_file
    from grandata.report.build import build_report, open_inputs

    nme, added = model_file(small_flow["measures"], tmp_path / "nme.nc", paths=["dlm", "persist"])
    assert "persist/v_x/nme" in added and "dlm/v_x/nme" in added and "uc/v_x/nme" not in added
    analyze_file(tmp_path / "nme.nc", tmp_path / "events.nc")
    html = build_report(open_inputs(tmp_path / "events.nc", None)[0], tmp_path / "report")
    text = html.read_text()
    assert "The persistence path" in text and "persist_fig07_detection_counts" in text
