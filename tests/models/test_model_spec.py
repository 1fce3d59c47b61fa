"""Model specs, presets, scene tables and the dominant-frequency estimate."""
from __future__ import annotations

import math

import numpy as np
import pytest
import xarray as xr

from grandata.models import PRESETS, ModelSpec, dominant_frequency, preset, run, scale_free_variance
from grandata.models.components import build_state_space, harmonic_block


def test_presets_are_the_papers_models():
    assert (PRESETS["v_x"].trend, PRESETS["v_x"].harmonics, PRESETS["v_x"].delta) == ("level", 2, 0.6)
    assert (PRESETS["f_plr"].trend, PRESETS["f_plr"].harmonics, PRESETS["f_plr"].delta) == ("linear", 2, 0.93)
    assert (PRESETS["w2b0"].trend, PRESETS["w2b0"].harmonics, PRESETS["w2b0"].delta) == ("exponential", 2, 0.67)
    for p in ("v_x", "f_plr", "w2b0"):
        assert PRESETS[p].prior == (2.0, 1e-3) and PRESETS[p].c0 == 1.0 and PRESETS[p].omega == "auto"
    lg = PRESETS["w2b0_loglinear"]
    assert (lg.trend, lg.transform, lg.delta) == ("linear", "log", 0.67)
    with pytest.raises(ValueError, match="unknown model preset"):
        preset("v_y")


def test_state_space_matches_paper_equations():
    rs = preset("f_plr", omega=0.54).resolve(np.zeros(10))
    ss = build_state_space(rs)
    w = 0.54
    # eqs. 7a-b: theta1' = theta2 sin w + theta1 cos w ; theta2' = theta2 cos w - theta1 sin w
    theta = np.array([0.3, -0.7, 0.2, 0.1, 0.01, 5.0])
    new = ss.G @ theta
    assert new[0] == pytest.approx(theta[1] * math.sin(w) + theta[0] * math.cos(w))
    assert new[1] == pytest.approx(theta[1] * math.cos(w) - theta[0] * math.sin(w))
    assert new[2] == pytest.approx(theta[3] * math.sin(2 * w) + theta[2] * math.cos(2 * w))
    # eqs. 9a-b (typo fixed)
    assert new[4] == theta[4] and new[5] == theta[5] + theta[4]
    # eq. 8: F sums theta1, theta3 and the level
    assert ss.F.tolist() == [1, 0, 1, 0, 0, 1]
    assert np.array_equal(harmonic_block(w), ss.G[:2, :2])
    assert np.array_equal(ss.C0, np.eye(6))


def test_from_mapping_reads_a_scene_table():
    table = {"trend": "linear", "harmonics": 2, "omega": "auto", "delta": 0.93, "prior": [2.0, 1e-3],
             "paths": ["dlm", "uc"]}
    s = ModelSpec.from_mapping(table)
    assert s.prior == (2.0, 1e-3) and s.delta == 0.93
    assert ModelSpec.from_mapping({"preset": "w2b0", "delta": 0.7}).trend == "exponential"
    with pytest.raises(ValueError, match="unknown key.*'discount'"):
        ModelSpec.from_mapping({"discount": 0.6}, where="models.v_x")


def test_spec_attrs_are_netcdf_safe(tmp_path):
    ds = run(np.sin(0.3 * np.arange(400)) + 2.0, preset("v_x"))
    ds.to_netcdf(tmp_path / "x.nc")
    back = xr.open_dataset(tmp_path / "x.nc")
    assert back.attrs["trend"] == "level" and back.attrs["path"] == "dlm"
    assert list(back.attrs["prior"]) == [2.0, 1e-3]


def test_dominant_frequency_on_a_bin_frequency_is_exact():
    L = 1000
    k = 40
    y = 3.0 + np.sin(2 * np.pi * k / L * np.arange(10 * L))
    est = dominant_frequency(y, fraction=0.1)
    assert est.n_window == L
    assert est.omega == pytest.approx(2 * np.pi * k / L, rel=1e-12)
    assert est.resolution == pytest.approx(2 * np.pi / L)


@pytest.mark.parametrize("omega", [0.2476, 0.5401, 1.3])
def test_dominant_frequency_within_half_a_bin(omega):
    rng = np.random.default_rng(0)
    y = np.sin(omega * np.arange(20_000) + 0.4) + 0.3 * rng.standard_normal(20_000)
    for search in ("robust", "power"):
        est = dominant_frequency(y, search=search)
        assert abs(est.omega - omega) <= est.resolution / 2 + 1e-12


@pytest.mark.parametrize("kind", ["v_x", "f_plr", "w2b0"])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_dominant_frequency_of_stick_slip_series(kind, seed):
    from grandata.models.synthetic import stick_slip_series

    s = stick_slip_series(50_000, kind, seed=seed)
    assert abs(dominant_frequency(s.y).omega - s.omega) < 0.005
    if kind == "w2b0":
        assert abs(dominant_frequency(np.log(s.y)).omega - s.omega) < 0.005


def test_dominant_frequency_ignores_a_slip_in_the_window():
    t = np.arange(5000, dtype=float)
    y = 4e-4 * np.sin(0.25 * t)
    y[2000:2300] += 1e-2 * np.sin(np.pi * np.arange(300) / 300) ** 2  # a velocity pulse
    est = dominant_frequency(y, fraction=1.0)
    assert abs(est.omega - 0.25) <= est.resolution
    plain = dominant_frequency(y, fraction=1.0, search="power", max_period=None)
    assert plain.omega < 0.05  # the literal argmax is the slip, not the oscillation


def test_dominant_frequency_nan_and_errors():
    y = np.sin(0.5 * np.arange(2000))
    y[[3, 50, 51]] = np.nan
    assert abs(dominant_frequency(y).omega - 0.5) < 0.02
    with pytest.raises(ValueError, match="finite"):
        dominant_frequency(np.array([1.0, np.nan, np.nan, 2.0]))
    with pytest.raises(ValueError, match="fraction"):
        dominant_frequency(y, fraction=0)


def test_scale_free_variance_scales_as_c_squared():
    rng = np.random.default_rng(2)
    y = rng.standard_normal(5000) * 0.1
    s2 = scale_free_variance(y)
    # robust sigma of white noise: MAD(diff)/sqrt(2) ~ sigma
    assert s2 == pytest.approx(0.01, rel=0.15)
    assert scale_free_variance(y * 1e6) == pytest.approx(s2 * 1e12, rel=1e-12)
    assert scale_free_variance(np.full(100, 3.0)) == pytest.approx((3e-6) ** 2)
    assert scale_free_variance(np.zeros(100)) == 1.0


def test_stick_variance_is_the_robust_variance_of_the_series():
    from grandata.models import stick_variance

    rng = np.random.default_rng(3)
    y = 2.0 + 0.5 * rng.standard_normal(20_000)
    y[1000:1100] += 50.0  # a slip in the calibration window: the MAD does not see it
    v = stick_variance(y)
    assert v == pytest.approx(0.25, rel=0.2)  # 5 % of the window in the slip: +13 % (MAD quantile shift)
    assert v < 0.3 and np.var(y[:2000]) > 100 * v  # the plain variance sees the slip
    assert stick_variance(y * 1e-7) == pytest.approx(v * 1e-14, rel=1e-12)


@pytest.mark.parametrize("name", ["v_x", "f_plr", "w2b0"])
def test_stick_prior_nme_is_unit_free(name):
    from grandata.models.synthetic import stick_slip_series

    s = stick_slip_series(6000, name, seed=4)
    a = run(s.y, preset(name, prior="stick")).nme.values
    b = run(s.y * 1e6, preset(name, prior="stick")).nme.values
    assert np.nanmax(np.abs(a - b)) < 1e-8 * np.nanmax(np.abs(a))


@pytest.mark.parametrize("kwargs,match", [
    ({"exponential": "log"}, "exponential"), ({"variance_discount": 0.0}, "variance_discount"),
    ({"variance_discount": 1.2}, "variance_discount"), ({"level_anchor": -1.0}, "level_anchor"),
    ({"mu_var_max": 0.0}, "mu_var_max"), ({"level_floor": -1e-6}, "level_floor"),
    ({"max_period": "long"}, "max_period"), ({"prior": "vague"}, "stick"),
])
def test_new_spec_options_validated(kwargs, match):
    with pytest.raises((ValueError, TypeError), match=match):
        ModelSpec(**kwargs)


def test_spec_defaults_and_attrs():
    s = preset("w2b0")
    assert s.exponential == "positive" and s.max_period == "auto" and s.variance_discount == 1.0
    assert preset("w2b0", level_anchor=np.inf).level_anchor == np.inf
    ds = run(np.sin(0.3 * np.arange(4000)) * 0.1 + 2.0, preset("w2b0"))
    for k in ("omega_bound", "omega_prominence", "omega_q", "omega_at_bound", "exponential", "turn_in_memory",
              "reinit_summary"):
        assert k in ds.attrs, k
    assert ds.attrs["omega_at_bound"] == 0 and ds.attrs["omega_prominence"] > 100
