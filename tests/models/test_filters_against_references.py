"""grandata's filters against independent implementations: statsmodels, pybats, numpy."""
from __future__ import annotations

import math

import numpy as np
import pytest

from grandata.models import ModelSpec, kalman_filter, run

from _models_helpers import numpy_dlm, oscillating, paper_matrices, pybats_filter, rel_err, statsmodels_fixed


@pytest.mark.parametrize("trend", ["level", "linear"])
def test_fixed_kalman_matches_statsmodels(trend):
    """Known W (full, random SPD) and V: f and q equal statsmodels' to 1e-10 relative."""
    rng = np.random.default_rng(11)
    N = 3000
    y = oscillating(N, seed=1, trend=-2e-5 if trend == "linear" else 0.0)
    G, F = paper_matrices(trend, 2, 0.3)
    n = F.size
    B = 0.01 * rng.standard_normal((n, n))
    W = B @ B.T + 1e-6 * np.eye(n)
    V = 1e-4
    m0 = np.zeros(n)
    m0[-1] = y[0]
    C0 = 0.5 * np.eye(n)
    ours = kalman_filter(y, G, F, W, V, m0, C0)
    f_ref, q_ref = statsmodels_fixed(y, G, F, W, V, G @ m0, G @ C0 @ G.T + W)
    assert rel_err(ours.f, f_ref) < 1e-10
    assert rel_err(ours.q, q_ref) < 1e-10
    assert rel_err(ours.nme, (y - f_ref) / np.sqrt(q_ref)) < 1e-9


def test_fixed_kalman_dense_G_matches_statsmodels():
    """A G with more than two non-zeros per row takes the dense kernel path; same check."""
    rng = np.random.default_rng(5)
    n = 4
    G = 0.5 * np.eye(n) + 0.1 * rng.standard_normal((n, n))
    F = np.array([1.0, 0.5, 0.0, -0.3])
    B = 0.1 * rng.standard_normal((n, n))
    W = B @ B.T
    y = rng.standard_normal(1500)
    ours = kalman_filter(y, G, F, W, 0.2, np.zeros(n), np.eye(n))
    f_ref, q_ref = statsmodels_fixed(y, G, F, W, 0.2, np.zeros(n), G @ G.T + W)
    assert rel_err(ours.f, f_ref) < 1e-10
    assert rel_err(ours.q, q_ref) < 1e-10


@pytest.mark.parametrize("trend,delta,prior", [("level", 0.6, (2.0, 1e-3)), ("linear", 0.93, (2.0, 1e-3)),
                                               ("level", 0.8, (3.5, 0.2))])
def test_discount_filter_matches_pybats(trend, delta, prior):
    """Unknown variance, whole-matrix discount: f, q and NME equal pybats' to 1e-10 relative."""
    period = 20
    omega = 2 * math.pi / period
    y = oscillating(4000, omega=omega, seed=3, trend=-1e-5 if trend == "linear" else 0.0)
    spec = ModelSpec(trend=trend, harmonics=2, omega=omega, delta=delta, prior=prior, level0=float(y[0]))
    ds = run(y, spec)
    f, q, e = pybats_filter(y, trend, 2, period, delta, prior[0], prior[1], level0=float(y[0]))
    assert rel_err(ds.f.values, f) < 1e-10
    assert rel_err(ds.q.values, q) < 1e-10
    assert np.max(np.abs(ds.nme.values - e)) < 1e-10 * max(1.0, np.max(np.abs(e)))


def test_first_sample_sets_the_prior_like_a_shifted_pybats_run():
    """Default (level0=None): sample 0 sets the level's prior, samples 1.. match pybats started there."""
    period = 25
    omega = 2 * math.pi / period
    y = oscillating(2000, omega=omega, seed=8)
    ds = run(y, ModelSpec(trend="level", harmonics=2, omega=omega, delta=0.6))
    assert np.isnan(ds.f.values[0]) and np.isnan(ds.nme.values[0])
    f, q, e = pybats_filter(y[1:], "level", 2, period, 0.6, 2.0, 1e-3, level0=float(y[0]))
    assert rel_err(ds.f.values[1:], f) < 1e-10
    assert rel_err(ds.q.values[1:], q) < 1e-10


def _decaying(n=1200, seed=4):
    rng = np.random.default_rng(seed)
    t = np.arange(n)
    # decays by exp(-0.06 t): the level underflows the EKF floor (1e-12 of its start) near t ~ 460
    return 0.05 * np.exp(-0.06 * t) * (1 + 0.1 * np.sin(0.54 * t) + 0.02 * rng.standard_normal(n))


def test_ekf_matches_numpy_until_first_reinit():
    """The paper's exponential model (EKF) equals a plain numpy EKF to 1e-10 until it re-initializes."""
    rng = np.random.default_rng(0)
    n = 3000
    t = np.arange(n)
    y = 0.05 * np.exp(-3e-4 * t) * (1 + 0.15 * np.sin(0.54 * t) + 0.03 * rng.standard_normal(n))
    spec = ModelSpec(trend="exponential", harmonics=2, omega=0.54, delta=0.67, level0=float(y[0]),
                     exponential="paper")
    ds = run(y, spec)
    assert int(ds.reinit.sum()) == 0
    G, F = paper_matrices("exponential", 2, 0.54)
    m0 = np.zeros(6)
    m0[5] = y[0]
    f, q, e = numpy_dlm(y, G, F, m0, np.eye(6), 0.67, 2.0, 1e-3, exponential=True, i_mu=4, i_lv=5)
    assert rel_err(ds.f.values, f) < 1e-10
    assert rel_err(ds.q.values, q) < 1e-10
    assert np.max(np.abs(ds.nme.values - e)) < 1e-10 * max(1.0, np.max(np.abs(e)))


def test_ekf_divergence_reinitializes_and_matches_numpy_before():
    y = _decaying()
    spec = ModelSpec(trend="exponential", harmonics=2, omega=0.54, delta=0.67, level0=float(y[0]),
                     exponential="paper")
    ds = run(y, spec)
    flags = ds.reinit.values
    assert flags.dtype == np.int8
    first = int(np.argmax(flags))
    assert flags[first] == 1 and ds.attrs["n_reinit"] >= 1
    G, F = paper_matrices("exponential", 2, 0.54)
    m0 = np.zeros(6)
    m0[5] = y[0]
    with np.errstate(all="ignore"):
        f, q, e = numpy_dlm(y[:first], G, F, m0, np.eye(6), 0.67, 2.0, 1e-3, exponential=True, i_mu=4, i_lv=5)
    assert rel_err(ds.f.values[:first], f) < 1e-10
    assert rel_err(ds.q.values[:first], q) < 1e-10
    # after the restart the outputs stay finite
    assert np.all(np.isfinite(ds.nme.values[first:]))
    assert np.all(np.isfinite(ds.q.values[first:])) and np.all(ds.q.values[first:] > 0)


def test_nan_gaps_match_numpy_reference():
    """Missing samples: no update, NaN NME, the discount still applies (numpy reference)."""
    y = oscillating(3000, seed=6)
    y[100] = np.nan
    y[500:520] = np.nan
    y[2990:] = np.nan
    spec = ModelSpec(trend="level", harmonics=2, omega=0.3, delta=0.6, level0=float(y[0]))
    ds = run(y, spec)
    G, F = paper_matrices("level", 2, 0.3)
    m0 = np.zeros(5)
    m0[4] = y[0]
    f, q, e = numpy_dlm(y, G, F, m0, np.eye(5), 0.6, 2.0, 1e-3)
    assert rel_err(ds.f.values, f) < 1e-10
    assert rel_err(ds.q.values, q) < 1e-10
    assert np.array_equal(np.isnan(ds.nme.values), np.isnan(y))
    assert int(ds.reinit.sum()) == 0


def test_linear_trend_is_the_fixed_typo():
    """Paper eq. (9b) read literally (level doubling) is not what the linear trend does."""
    from grandata.models.components import linear_trend_block

    G = linear_trend_block()
    slope, level = 0.1, 2.0
    new = G @ np.array([slope, level])
    assert new.tolist() == [slope, level + slope]


def test_textbook_update_without_symmetrization_blows_up_but_ours_does_not():
    """The pitfall of the textbook covariance update, reproduced: the bare C = R - A A' Q goes NaN at delta 0.6."""
    y = oscillating(4000, seed=6)
    G, F = paper_matrices("level", 2, 0.3)
    m0 = np.zeros(5)
    m0[4] = y[0]
    with np.errstate(all="ignore"):
        f_bad, _, _ = numpy_dlm(y, G, F, m0, np.eye(5), 0.6, 2.0, 1e-3, symmetrize=False)
    assert np.isnan(f_bad).any()
    ds = run(y, ModelSpec(trend="level", harmonics=2, omega=0.3, delta=0.6, level0=float(y[0])))
    assert np.all(np.isfinite(ds.f.values))


@pytest.mark.parametrize("trend,delta,vd", [("level", 0.6, 0.99), ("linear", 0.93, 0.95)])
def test_variance_discount_matches_pybats_delvar(trend, delta, vd):
    """variance_discount = pybats' delVar: f, q and NME equal pybats' to 1e-10 relative."""
    period = 20
    omega = 2 * math.pi / period
    y = oscillating(3000, omega=omega, seed=9, trend=-1e-5 if trend == "linear" else 0.0)
    spec = ModelSpec(trend=trend, harmonics=2, omega=omega, delta=delta, level0=float(y[0]), variance_discount=vd)
    ds = run(y, spec)
    f, q, _, mod = pybats_filter(y, trend, 2, period, delta, 2.0, 1e-3, float(y[0]), delVar=vd,
                                 full=True)
    assert rel_err(ds.f.values, f) < 1e-10
    assert rel_err(ds.q.values, q) < 1e-10
    # degrees of freedom: ours at the last forecast, pybats' n after the last update,
    # n = vd (dof + 1); both saturate at vd / (1 - vd)
    assert abs(mod.n - vd * (ds.dof.values[-1] + 1)) < 1e-9 * mod.n
    assert abs(ds.dof.values[-1] - vd / (1 - vd)) < 1e-3 * ds.dof.values[-1]
