"""The null scores and the block bootstrap of grandata.skill: the renewal hazard on a
strictly periodic series (hand-computed Molchan points) and the CI coverage on a
synthetic process whose true area skill is known."""
from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import binom

from grandata.skill import alarm_windows, area_skill, bootstrap_area, molchan, renewal_score, slip_gaps, slip_period


def periodic(N=20, G=500, L=50, first=300, tail=100):
    starts = first + G * np.arange(N)
    slips = np.c_[starts, starts + L]
    n = int(slips[-1, 1] + tail + 1)
    return slips, n


def test_renewal_hazard_by_hand_on_a_periodic_series():
    """Gaps all g = G - L = 450: h_H(u) = 1 for u in [g - H, g - 1], 0 below, so the alarm
    (T = 1) is on in the H - 1 stick outputs before every slip but the first (no age before
    the first slip's end)."""
    N, G, L, H = 20, 500, 50, 25
    slips, n = periodic(N, G, L)
    g, censored = slip_gaps(slips, n)
    assert set(g) == {G - L} and censored == 100
    assert slip_period(slips, n) == G
    s = renewal_score(n, slips, H)
    e0 = slips[0, 1]
    assert np.all(np.isnan(s[:e0]))
    u = np.arange(n) - e0
    seg = (u >= 0) & (u < G - L)
    np.testing.assert_array_equal(s[e0 + np.arange(G - L)], (np.arange(G - L) >= G - L - H).astype(float))
    assert np.all(np.isnan(s[slips[1, 0]:slips[1, 1]]))  # under way
    assert not seg[slips[1, 0]]
    ds = molchan(s, slips, H)
    stick = np.ones(n, bool)
    stick[:H] = False
    for a, b in slips:
        stick[a:b + 1] = False
    n_stick = stick.sum()
    tau1 = (H - 1) * (N - 1) / n_stick
    on0 = np.zeros(n, bool)
    on0[e0 + 1:] = True  # at T = 0 every scored output raises: on from e0 + 1 on
    tau0 = (on0 & stick).sum() / n_stick
    np.testing.assert_allclose(ds["tau"].values, [tau0, tau1], rtol=1e-14)
    np.testing.assert_allclose(ds["nu"].values, [1 / N, 1 / N], rtol=1e-14)
    x = np.array([0, tau1, tau0, 1.0])
    y = np.array([1, 1 / N, 1 / N, 0.0])
    expect = 1 - np.sum(np.diff(x) * (y[1:] + y[:-1]) / 2)
    a = area_skill(ds)
    assert a == pytest.approx(expect, abs=1e-14)
    assert a > 0.9  # near 1: only the first slip (no history) and H - 1 outputs per cycle lost


def test_renewal_leave_one_out_and_training_gaps():
    slips, n = periodic(N=6, G=400, L=40)
    H = 30
    s_in = renewal_score(n, slips, H)
    s_loo = renewal_score(n, slips, H, leave_one_out=True)
    s_tr = renewal_score(n, slips, H, gaps=np.full(10, 360))
    # identical gaps: leaving one out changes nothing but the at-risk counts' size
    np.testing.assert_array_equal(np.isnan(s_in), np.isnan(s_loo))
    ok = np.isfinite(s_in)
    np.testing.assert_allclose(s_in[ok & (np.arange(n) < slips[-1, 1])], s_loo[ok & (np.arange(n) < slips[-1, 1])])
    np.testing.assert_allclose(s_tr[ok & (np.arange(n) < slips[-1, 1])], s_in[ok & (np.arange(n) < slips[-1, 1])])
    with pytest.raises(ValueError, match="gaps"):
        renewal_score(n, slips, H, gaps=[0, 3])
    with pytest.raises(ValueError, match="two slips"):
        renewal_score(n, slips[:1], H)


def synthetic(rng, C, mu=1.0, H=10):
    """C cycles: a stick run of 150-250 outputs, a slip of 20; score iid N(0, 1) plus mu in
    the 10 outputs before each slip start (a precursor)."""
    lengths = rng.integers(150, 251, C)
    starts = np.cumsum(lengths + 20) - 20 + H
    slips = np.c_[starts, starts + 19]
    n = int(slips[-1, 1] + 1)
    score = rng.normal(size=n)
    for s in starts:
        score[s - 10:s] += mu
    return score, slips


def test_bootstrap_ci_covers_the_true_area_at_its_level():
    """200 replicates of 40 cycles (alarms of H = 1 output on a precursor); the truth is
    the area of one series of 6,000 cycles (its own sampling error ~ 0.003, a tenth of a
    replicate's). Coverage of the 90 % CI: binomial(200, 0.9) has sd 0.021; the test
    accepts 3 sd either side (false alarm probability 0.3 %). Measured: 0.875. (With
    H = 10 the same process has area 0.88 and the percentile CI covers 0.845: near
    area 1 the per-cycle influence is skewed and 40 cycles underestimate the spread by
    ~10 %; the module docstring of grandata.skill.bootstrap says so.)"""
    H = 1
    rng = np.random.default_rng(12345)
    big, big_sl = synthetic(rng, 6000, H=H)
    truth = area_skill(molchan(big, big_sl, H))
    assert 0.6 < truth < 0.9
    R, level = 200, 0.9
    covered = 0
    for r in range(R):
        sc, sl = synthetic(np.random.default_rng(r), 40, H=H)
        _, lo, hi = bootstrap_area(alarm_windows(sc, sl, H), n_boot=500, level=level, seed=r)
        covered += lo <= truth <= hi
    sd = np.sqrt(level * (1 - level) / R)
    lo_ok, hi_ok = binom.ppf(0.0015, R, level), binom.ppf(0.9985, R, level)
    assert abs((lo_ok / R) - (level - 3 * sd)) < 0.02  # the tolerance is the binomial's
    assert lo_ok <= covered <= hi_ok, covered / R


def test_renewal_scores_against_the_formula_written_out():
    """In-sample and leave-one-out hazards against h_H(u) computed by loops over gaps."""
    rng = np.random.default_rng(4)
    st = np.cumsum(rng.integers(30, 300, 25))
    slips = np.c_[st, st + rng.integers(1, 25, 25)]
    n = int(slips[-1, 1] + 150)
    H = 20
    g = [int(slips[i + 1, 0] - slips[i, 1]) for i in range(len(slips) - 1)]
    cens = n - 1 - int(slips[-1, 1])
    for loo in (False, True):
        s = renewal_score(n, slips, H, leave_one_out=loo)
        for t in range(n):
            ends = [i for i in range(len(slips)) if slips[i, 1] <= t]
            inside = any(a <= t < b for a, b in slips)
            if not ends or inside:
                assert np.isnan(s[t])
                continue
            i = ends[-1]
            u = t - int(slips[i, 1])
            gs = [x for j, x in enumerate(g) if not (loo and j == i)]
            ev = sum(u + 1 <= x <= u + H for x in gs)
            risk = sum(x >= u + 1 for x in gs) + (u + H <= cens)
            if risk == 0:
                assert np.isnan(s[t])
            else:
                assert s[t] == pytest.approx(ev / risk, abs=1e-15), (t, loo)
