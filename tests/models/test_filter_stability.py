"""Numerical stability and edge cases of the discount filter / EKF."""
from __future__ import annotations

import warnings

import numpy as np
import pytest
import xarray as xr

from grandata.models import ModelSpec, preset, resolve, run
from grandata.models.components import build_state_space
from grandata.models.discount import discount_filter
from grandata.models.synthetic import stick_slip_series

N_LONG = 5_000_000


@pytest.fixture(scope="module")
def long_series():
    rng = np.random.default_rng(0)
    t = np.arange(N_LONG, dtype=float)
    return 1e-3 + 2e-4 * np.sin(0.25 * t) + 5e-5 * np.sin(0.5 * t + 1) + 3e-5 * rng.standard_normal(N_LONG)


@pytest.mark.parametrize("trend,delta", [("level", 0.5), ("level", 0.6), ("level", 0.93), ("level", 1.0),
                                         ("linear", 0.93), ("linear", 1.0)])
def test_five_million_samples_stay_finite_symmetric_pd(long_series, trend, delta):
    spec = ModelSpec(trend=trend, harmonics=2, omega=0.25, delta=delta)
    rs = spec.resolve(long_series[:1000])
    out = discount_filter(long_series, build_state_space(rs), delta=delta, alpha0=rs.alpha0, beta0=rs.beta0)
    assert np.all(np.isfinite(out.f[1:])) and np.all(np.isfinite(out.q[1:])) and np.all(np.isfinite(out.nme[1:]))
    assert np.all(out.q[1:] > 0)
    assert int(out.reinit.sum()) == 0
    C = out.state.C
    assert np.all(np.isfinite(C))
    assert np.array_equal(C, C.T)  # symmetric to the bit
    assert np.linalg.eigvalsh(C).min() > 0  # positive definite
    np.linalg.cholesky(C)


@pytest.mark.parametrize("name", ["v_x", "f_plr", "w2b0", "w2b0_loglinear"])
@pytest.mark.parametrize("factor", [1e-9, 1e9])
def test_scaled_inputs_finite_and_scale_free_option_invariant(name, factor):
    kind = "w2b0" if name.startswith("w2b0") else name
    s = stick_slip_series(8000, kind, seed=5)
    a = run(s.y * factor, preset(name))  # the paper's prior, on absurd units
    for v in ("f", "q", "nme", "s"):
        assert np.all(np.isfinite(a[v].values[1:])), v
    ref = run(s.y, preset(name, prior="scale-free")).nme.values
    b = run(s.y * factor, preset(name, prior="scale-free")).nme.values
    assert np.nanmax(np.abs(b - ref)) < 1e-9
    assert np.array_equal(np.isnan(b), np.isnan(ref))


def test_paper_prior_is_not_scale_free():
    """The reason for the option: under IG(2, 1e-3) the NME depends on the data's units."""
    s = stick_slip_series(8000, "v_x", seed=1)
    e1 = run(s.y, preset("v_x")).nme.values
    e2 = run(s.y * 1e3, preset("v_x")).nme.values
    assert np.nanstd(e2) > 5 * np.nanstd(e1)


def test_constant_series_gives_zero_nme():
    y = np.full(500, 2.5)
    with pytest.warns(UserWarning, match="flat calibration window"):
        ds = run(y, preset("v_x"))  # omega='auto' has nothing to find
    assert np.isnan(ds.nme.values[0])
    assert np.all(ds.nme.values[1:] == 0.0)
    assert np.all(ds.f.values[1:] == 2.5)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for name in ("f_plr", "w2b0", "w2b0_loglinear"):
            d = run(y, preset(name, omega=0.5))
            assert np.all(d.nme.values[1:] == 0.0), name


def test_single_value_series():
    ds = run(np.array([3.0]), preset("v_x"))
    assert ds.sizes["time"] == 1
    assert np.isnan(ds.f.values[0]) and np.isnan(ds.q.values[0]) and np.isnan(ds.nme.values[0])
    assert ds.s.values[0] == pytest.approx(1e-3 / 2.0)  # the prior's beta/alpha
    assert ds.reinit.values[0] == 0


def test_all_missing_and_leading_missing():
    ds = run(np.full(10, np.nan), preset("v_x", omega=0.3))
    assert np.all(np.isnan(ds.nme.values))
    y = np.r_[np.nan, np.nan, 1.0, 1.1, 0.9, 1.0]
    d = run(y, preset("v_x", omega=0.3))
    assert np.all(np.isnan(d.f.values[:3]))  # the first finite sample (index 2) sets the prior
    assert np.all(np.isfinite(d.nme.values[3:]))


def test_long_gap_reinitializes_and_recovers():
    """At delta 0.6 a 100-sample gap inflates R by 0.6^-100: the guard restarts the filter."""
    s = stick_slip_series(6000, "v_x", seed=2, stick_length=(6000, 6001))
    y = s.y.copy()
    y[3000:3100] = np.nan
    ds = run(y, preset("v_x", omega=s.omega))
    r = ds.reinit.values
    assert r[:3000].sum() == 0 and r.sum() >= 1
    assert 3000 <= int(np.argmax(r)) <= 3100
    assert np.all(np.isnan(ds.nme.values[3000:3100]))
    assert np.all(np.isfinite(ds.nme.values[3100:]))
    # a short gap does not trigger it
    y2 = s.y.copy()
    y2[3000:3010] = np.nan
    assert int(run(y2, preset("v_x", omega=s.omega)).reinit.sum()) == 0


@pytest.mark.parametrize("form", ["paper", "positive"])
def test_ekf_driven_to_divergence_is_handled(form):
    """W2B0 that collapses to ~0 (exp(-0.06 t)): the paper's EKF restarts, counts it and goes
    on; the positive form follows the decay (its level is a positive number all along)."""
    t = np.arange(3000)
    rng = np.random.default_rng(1)
    y = np.r_[0.05 * np.exp(-0.06 * t[:1500]), 0.05 * np.exp(-3e-4 * t[:1500])]
    y = y * (1 + 0.1 * np.sin(0.54 * np.r_[t[:1500], t[:1500]]) + 0.02 * rng.standard_normal(3000))
    with np.errstate(all="raise"):  # no floating-point exception escapes the kernel
        ds = run(y, preset("w2b0", omega=0.54, exponential=form))
    if form == "paper":
        assert ds.attrs["n_reinit"] >= 1
    else:
        assert ds.attrs["n_reinit"] == 0
        assert np.all(ds.state_mean.values[-1] > 0)
    assert int(ds.reinit.sum()) == ds.attrs["n_reinit"]
    assert np.array_equal(ds.reinit.values > 0, ds.reinit_cause.values > 0)
    for v in ("f", "q", "nme"):
        assert np.all(np.isfinite(ds[v].values[1:])), v
    # the second part (a healthy slow decay) is tracked again: NME back to stick-like values
    late = np.abs(ds.nme.values[2500:])
    assert np.median(late) < 0.5


def test_dataarray_input_keeps_time_and_units():
    s = stick_slip_series(3000, "v_x", seed=0)
    da = xr.DataArray(s.y, dims="time", coords={"time": np.arange(3000) * 0.2}, name="v_x",
                      attrs={"units": "d/tau_c"})
    ds = run(da, "v_x")
    assert np.array_equal(ds.time.values, da.time.values)
    # the paper's units, however spelled, come out CF: units "1" + grandata_unit
    assert ds.f.attrs["units"] == "1" and ds.f.attrs["grandata_unit"] == "d tau_c-1"
    assert ds.q.attrs["units"] == "1" and ds.q.attrs["grandata_unit"] == "d2 tau_c-2"
    for v in ds.data_vars:
        assert "units" in ds[v].attrs and "long_name" in ds[v].attrs
    assert ds.attrs["measure"] == "v_x" and ds.attrs["trend"] == "level"


@pytest.mark.parametrize("bad,err,match", [
    (np.zeros((3, 4)), ValueError, "1-D series"),
    (np.array(["a", "b"]), TypeError, "numeric"),
    (np.array([1.0, np.inf, 2.0]), ValueError, "inf"),
    (np.array([True, False]), TypeError, "numeric"),
])
def test_bad_series_rejected(bad, err, match):
    with pytest.raises(err, match=match):
        run(bad, preset("v_x", omega=0.3))


@pytest.mark.parametrize("kwargs,match", [
    ({"delta": 0.0}, "delta"), ({"delta": 1.5}, "delta"), ({"harmonics": -1}, "harmonics"),
    ({"trend": "quadratic"}, "trend"), ({"prior": (2.0, -1.0)}, "prior"), ({"omega": 4.0}, "omega"),
    ({"omega": "fast"}, "omega"), ({"transform": "sqrt"}, "transform"), ({"harmonics": 1.5}, "harmonics"),
    ({"prior": "vague"}, "prior"), ({"trend": "exponential", "transform": "log"}, "log"),
])
def test_bad_spec_rejected(kwargs, match):
    with pytest.raises((ValueError, TypeError), match=match):
        ModelSpec(**kwargs)


def test_log_transform_nonpositive_become_missing():
    s = stick_slip_series(3000, "w2b0", seed=0)
    y = s.y.copy()
    y[[10, 20]] = [0.0, -1.0]
    ds = run(y, "w2b0_loglinear")
    assert ds.attrs["n_nonpositive_as_missing"] == 2
    assert np.isnan(ds.nme.values[10]) and np.isnan(ds.nme.values[20])
    assert ds.f.attrs["units"] == "1"


def test_resolve_matches_run_attrs():
    s = stick_slip_series(5000, "f_plr", seed=0)
    rs = resolve(s.y, "f_plr")
    ds = run(s.y, "f_plr")
    assert rs.omega == ds.attrs["omega"]
    assert abs(rs.omega - s.omega) <= rs.omega_resolution
