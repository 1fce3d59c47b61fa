"""The statsmodels UnobservedComponents path."""
from __future__ import annotations

import math

import numpy as np
import pytest

from grandata.models import ModelSpec, fit_uc, kalman_filter, run_uc
from grandata.models.uc import uc_model

SPEC = ModelSpec(trend="level", harmonics=1, omega=2 * math.pi / 16)


def _simulated(n=3000, seed=0):
    """A series drawn from the UC model itself (irregular 1, level 1e-3, seasonal 1e-3)."""
    mod = uc_model(np.zeros(n), {"level": "llevel", "freq_seasonal": [{"period": 16, "harmonics": 1}]})
    rng = np.random.default_rng(seed)
    true = np.array([1.0, 1e-3, 1e-3])
    y = mod.simulate(true, n, initial_state=np.array([5.0, 2.0, 0.0]), rng=rng)
    return np.asarray(y), true


def test_uc_path_is_the_kalman_filter_of_the_uc_matrices():
    """With fixed parameters, f_uc and q_uc are the fixed-W Kalman filter of UC's own matrices."""
    y, true = _simulated()
    y = 1e-3 * y + 0.02  # arbitrary units: the path centres and scales internally
    ds = run_uc(y, SPEC, params=true)
    loc, scale = ds.attrs["uc_loc"], ds.attrs["uc_scale"]
    z = (y - loc) / scale
    mod = uc_model(z, {"level": "llevel", "freq_seasonal": [{"period": 16, "harmonics": 1}]})
    mod.update(true)
    G = mod["transition"]
    Rsel = mod["selection"]
    W = Rsel @ mod["state_cov"] @ Rsel.T
    V = float(mod["obs_cov"][0, 0])
    P1 = mod.ssm.initial_variance * np.eye(G.shape[0])  # approximate diffuse
    Ginv = np.linalg.inv(G)
    C0 = Ginv @ (P1 - W) @ Ginv.T
    ours = kalman_filter(z, G, mod["design"][0], W, V, np.zeros(G.shape[0]), C0)
    burn = ds.attrs["uc_burn_in"]
    np.testing.assert_allclose(ds.f_uc.values[burn:], loc + scale * ours.f[burn:], rtol=1e-8, atol=1e-12)
    np.testing.assert_allclose(ds.q_uc.values[burn:], scale**2 * ours.q[burn:], rtol=1e-8)
    # (statsmodels may switch to its steady-state gain: NME agrees to ~1e-8 absolute)
    np.testing.assert_allclose(ds.nme_uc.values[burn:], ours.nme[burn:], rtol=0, atol=1e-6)
    assert np.all(np.isnan(ds.nme_uc.values[:burn]))


def test_fit_recovers_the_simulating_parameters_and_unit_variance():
    y, true = _simulated(seed=1)
    fit = fit_uc(y, SPEC, max_fit_samples=3000)
    assert fit.param_names[0] == "sigma2.irregular"
    p = fit.params * fit.scale**2  # back to the data's units
    assert p[0] == pytest.approx(true[0], rel=0.2)
    ds = run_uc(y, fit=fit)
    assert np.nanstd(ds.nme_uc.values) == pytest.approx(1.0, abs=0.1)
    assert ds.attrs["uc_n_fit"] == 3000


def test_fit_sees_stick_samples_only():
    y, _ = _simulated(seed=2)
    stick = np.ones(y.size, dtype=bool)
    stick[800:1100] = False
    stick[2000:2200] = False
    dirty = y.copy()
    dirty[~stick] += 500 * np.random.default_rng(0).standard_normal(np.count_nonzero(~stick))
    clean_fit = fit_uc(y, SPEC, stick, max_fit_samples=2000)
    dirty_fit = fit_uc(dirty, SPEC, stick, max_fit_samples=2000)
    # the two series differ only outside the mask: same likelihood, same optimum, same NME
    np.testing.assert_allclose(dirty_fit.params * dirty_fit.scale**2, clean_fit.params * clean_fit.scale**2,
                               rtol=1e-6)
    assert dirty_fit.fit_end < y.size and dirty_fit.n_fit == 2000
    with pytest.raises(TypeError, match="boolean"):
        fit_uc(y, SPEC, stick.astype(int))
    with pytest.raises(ValueError, match="shape"):
        fit_uc(y, SPEC, stick[:10])


def test_uc_nme_is_unit_free_and_exponential_maps_to_log():
    y, true = _simulated(seed=3)
    a = run_uc(y, SPEC, params=true).nme_uc.values
    b = run_uc(y * 1e7, SPEC, params=true).nme_uc.values
    np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-12)
    w = np.exp(0.01 * y - 3.0)
    spec = ModelSpec(trend="exponential", harmonics=1, omega=2 * math.pi / 16)
    ds = run_uc(w, spec, params=np.array([1.0, 1e-3, 1e-6, 1e-3]))
    assert ds.attrs["uc_log"] == 1 and ds.attrs["uc_level"] == "lltrend"
    assert ds.f_uc.attrs["units"] == "1" and "log" in ds.f_uc.attrs["long_name"]
    with pytest.raises(ValueError, match="params"):
        run_uc(w, spec, params=np.ones(2))
