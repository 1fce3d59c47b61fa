"""Ljung-Box / Shapiro-Wilk over stick windows, model ranking, and the Q-Q/ACF figure."""
from __future__ import annotations

import numpy as np
import pytest
from scipy import stats
from statsmodels.stats.diagnostic import acorr_ljungbox

from grandata.models import ModelSpec, diagnostics, ljung_box, plot_diagnostics, select_model, shapiro_wilk
from grandata.models import stick_windows

from _models_helpers import oscillating


def _ar1(n, phi, rng):
    x = np.empty(n)
    x[0] = rng.standard_normal()
    for t in range(1, n):
        x[t] = phi * x[t - 1] + rng.standard_normal()
    return x


def test_stick_windows_runs():
    m = np.array([0, 1, 1, 0, 0, 1, 0, 1, 1, 1], dtype=bool)
    assert stick_windows(m).tolist() == [[1, 2], [5, 5], [7, 9]]
    assert stick_windows(m, min_length=2).tolist() == [[1, 2], [7, 9]]
    with pytest.raises(TypeError):
        stick_windows(np.array([0, 1]))


def test_ljung_box_pools_windows_like_statsmodels():
    rng = np.random.default_rng(0)
    e = rng.standard_normal(3000)
    stick = np.ones(3000, dtype=bool)
    stick[1000:1200] = False
    r = ljung_box(e, stick, lags=10)
    q1 = acorr_ljungbox(e[:1000], lags=[10])["lb_stat"].iloc[0]
    q2 = acorr_ljungbox(e[1200:], lags=[10])["lb_stat"].iloc[0]
    assert r["lb_stat"] == pytest.approx(q1 + q2, rel=1e-12)
    assert r["lb_df"] == 20 and r["lb_windows"] == 2
    assert r["lb_pvalue"] == pytest.approx(stats.chi2.sf(q1 + q2, 20), rel=1e-12)


def test_ljung_box_separates_white_from_correlated():
    rng = np.random.default_rng(1)
    assert ljung_box(rng.standard_normal(4000), lags=20)["lb_pvalue"] > 1e-3
    assert ljung_box(_ar1(4000, 0.5, rng), lags=20)["lb_pvalue"] < 1e-10


def test_shapiro_wilk_is_scipys_on_the_pooled_stick_samples():
    rng = np.random.default_rng(2)
    e = rng.standard_normal(1500)
    e[:100] = 50.0  # a slip: excluded by the mask
    stick = np.ones(1500, dtype=bool)
    stick[:100] = False
    r = shapiro_wilk(e, stick)
    W, p = stats.shapiro(e[100:])
    assert r["sw_stat"] == pytest.approx(W, rel=1e-12) and r["sw_pvalue"] == pytest.approx(p, rel=1e-9)
    assert r["sw_n"] == 1400
    big = shapiro_wilk(rng.standard_t(3, 20_000))
    assert big["sw_n"] == 5000 and big["sw_pvalue"] < 1e-6


def test_diagnostics_handles_nan_and_burn_in():
    rng = np.random.default_rng(3)
    e = rng.standard_normal(2000)
    e[::97] = np.nan
    d = diagnostics(e, lags=10, burn_in=50)
    assert np.isfinite(d["lb_stat"]) and np.isfinite(d["sw_stat"])
    assert d["sw_n"] == np.count_nonzero(np.isfinite(e[50:]))


def test_select_model_prefers_the_true_number_of_harmonics():
    y = oscillating(6000, omega=0.3, seed=4, noise=0.01)
    table = select_model(y, ModelSpec(trend="level", omega=0.3), harmonics=(0, 1, 2), deltas=(0.8, 0.95), lags=20)
    assert list(table.columns[:2]) == ["harmonics", "delta"]
    assert table["rank"].tolist() == list(range(1, 7))
    assert table.iloc[0]["harmonics"] == 2
    assert table.loc[table.harmonics == 0, "lb_ratio"].min() > 10 * table.iloc[0]["lb_ratio"]


def test_plot_diagnostics_returns_a_figure_without_pyplot():
    import io

    from matplotlib.figure import Figure

    rng = np.random.default_rng(5)
    e = rng.standard_normal(3000)
    stick = np.ones(3000, dtype=bool)
    stick[1000:1100] = False
    fig = plot_diagnostics(e, stick, lags=30, title="v_x")
    assert isinstance(fig, Figure) and len(fig.axes) == 2
    assert fig.canvas.manager is None  # not a pyplot figure: nothing to show or close
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    assert buf.getvalue()[:4] == b"\x89PNG"


def test_select_model_over_trends_prefers_the_true_trend():
    from grandata.models.synthetic import stick_slip_series

    s = stick_slip_series(30_000, "f_plr", seed=2)
    table = select_model(s.y, ModelSpec(trend="level", omega=s.omega), s.stick, harmonics=(2,), deltas=(0.93,),
                         trends=("level", "linear"), burn_in=50)
    assert set(table.trend) == {"level", "linear"}
    assert "turn_in_memory" in table.columns
    assert table.iloc[0]["trend"] == "linear"
    with pytest.raises(ValueError, match="unknown trend"):
        select_model(s.y, ModelSpec(trend="level", omega=s.omega), trends=("cubic",))


def test_pooled_acf_is_the_hand_loop_of_lag_products() -> None:
    """The plots' ACF (statsmodels' acf per stick window, weighted by its sum of squares)
    against the plain loop it replaced: lag products within windows, pooled variance."""
    from grandata.models.diagnostics import pooled_acf

    rng = np.random.default_rng(3)
    segs = [rng.standard_normal(n).cumsum() * 0.1 + rng.standard_normal(n)
            for n in (300, 45, 7, 1, 120)]
    segs.append(np.full(9, 2.5))  # a constant window: no variance, counts in n
    lags = 40
    num, den, n = np.zeros(lags + 1), 0.0, 0
    for s in segs:
        c = s - s.mean()
        den += float(c @ c)
        n += c.size
        for k in range(min(lags, c.size - 1) + 1):
            num[k] += float(c[: c.size - k] @ c[k:])
    got, n_got = pooled_acf(segs, lags)
    assert n_got == n
    np.testing.assert_allclose(got, num / den, rtol=1e-12, atol=1e-14)
    assert got[0] == pytest.approx(1.0)


def test_one_spectrum_kernel_gives_both_spectra_bit_for_bit() -> None:
    """stick_spectrum (mean over segments) and dominant_frequency's robust spectrum (median)
    share grandata.regime.windows.segment_power; both equal the plain formula exactly."""
    from grandata.regime.windows import segment_power, stick_spectrum

    rng = np.random.default_rng(5)
    y = np.sin(0.3 * np.arange(4096)) + 0.2 * rng.standard_normal(4096)
    X = y[:4 * 512].reshape(4, 512)
    t = np.arange(512.0) - 255.5
    lin = X - X.mean(axis=1, keepdims=True)
    lin = lin - ((lin @ t) / (t @ t))[:, None] * t[None, :]
    want_lin = np.abs(np.fft.rfft(lin * np.hanning(512), axis=1)) ** 2
    want_mean = np.abs(np.fft.rfft((X - X.mean(axis=1, keepdims=True)) * np.hanning(512),
                                   axis=1)) ** 2
    np.testing.assert_array_equal(segment_power(X, "mean"), want_mean)
    np.testing.assert_allclose(segment_power(X, "linear"), want_lin, rtol=1e-12, atol=1e-12)
    _, p, n = stick_spectrum(y, np.array([[0, 4 * 512]]), segment=512, detrend="mean")
    assert n == 4
    np.testing.assert_array_equal(p, want_mean.mean(axis=0))
