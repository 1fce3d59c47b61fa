"""grandata.skill.molchan / area_skill against the definition of issue 23, written out
literally here (loops over thresholds and outputs), and on hand-made series."""
from __future__ import annotations

import numpy as np
import pytest

from grandata.skill import alarm_windows, area_skill, molchan, nu_on_tau_grid, pair_counts


def brute_molchan(score, slips, H):
    """The definition, literally: for every distinct finite score value T, for every
    output t, is some score[t'] >= T with t' in [t - H, t - 1]?"""
    n = len(score)
    in_slip = [any(s <= t <= e for s, e in slips) for t in range(n)]
    stick = [t for t in range(n) if t >= H and not in_slip[t]]
    starts = [s for s, _ in slips if s >= H]
    ths = sorted({float(v) for v in score if np.isfinite(v)})
    taus, nus = [], []
    for T in ths:
        def on(t, T=T):  # T bound now (B023): on() is called only in this iteration
            return any(np.isfinite(score[tp]) and score[tp] >= T for tp in range(t - H, t))
        taus.append(sum(on(t) for t in stick) / len(stick))
        nus.append(sum(not on(s) for s in starts) / len(starts))
    return np.array(ths), np.array(taus), np.array(nus)


def brute_area(taus, nus, ths):
    """1 - area under nu(tau): points ordered from the highest threshold down, (0, 1) and
    (1, 0) added, trapezoids."""
    order = np.argsort(ths)[::-1]
    x = [0.0] + list(taus[order]) + [1.0]
    y = [1.0] + list(nus[order]) + [0.0]
    area = 0.0
    for i in range(len(x) - 1):
        area += (x[i + 1] - x[i]) * (y[i] + y[i + 1]) / 2
    return 1 - area


def random_case(rng, n=300, n_slips=5, nan_frac=0.1, levels=6):
    score = rng.integers(0, levels, n).astype(float)  # few levels: many ties
    score[rng.random(n) < nan_frac] = np.nan
    starts = np.sort(rng.choice(np.arange(5, n - 10), n_slips, replace=False))
    slips = []
    last_end = -1
    for s in starts:
        if s <= last_end:
            continue
        e = min(s + int(rng.integers(0, 8)), n - 1)
        slips.append((int(s), int(e)))
        last_end = e
    return score, np.array(slips)


@pytest.mark.parametrize("seed", range(12))
def test_molchan_matches_the_brute_force_definition(seed):
    rng = np.random.default_rng(seed)
    score, slips = random_case(rng, levels=int(rng.integers(2, 30)))
    H = int(rng.integers(1, 40))
    ds = molchan(score, slips, H)
    th, tau, nu = brute_molchan(score, slips, H)
    np.testing.assert_array_equal(ds["threshold"].values, th)
    np.testing.assert_allclose(ds["tau"].values, tau, rtol=0, atol=1e-15)
    np.testing.assert_allclose(ds["nu"].values, nu, rtol=0, atol=1e-15)
    gain = np.where(tau > 0, (1 - nu) / np.where(tau > 0, tau, 1), np.nan)
    np.testing.assert_allclose(ds["gain"].values, gain, rtol=1e-14, equal_nan=True)
    a = area_skill(ds)
    assert a == pytest.approx(brute_area(tau, nu, th), abs=1e-12)
    # the Mann-Whitney identity behind the bootstrap
    w = alarm_windows(score, slips, H)
    assert float(pair_counts(w).area()) == pytest.approx(a, abs=1e-12)


def test_an_alarm_exactly_before_each_slip():
    """score 1 at s - 1 for every slip, 0 elsewhere: at T = 1 every slip is forecast
    (nu = 0) and the alarm covers, in the stick, exactly the outputs s' in (s-1, s-1+H]
    outside the slips."""
    n, H = 400, 10
    slips = np.array([[50, 70], [150, 155], [300, 330]])
    score = np.zeros(n)
    score[slips[:, 0] - 1] = 1.0
    ds = molchan(score, slips, H)
    at1 = ds.sel(threshold=1.0)
    assert float(at1["nu"]) == 0.0
    stick = np.ones(n, bool)
    stick[:H] = False
    for s, e in slips:
        stick[s:e + 1] = False
    on = np.zeros(n, bool)
    for s, _ in slips:
        on[s:s - 1 + H + 1] = True  # raised at s - 1, on for s .. s - 1 + H
    assert float(at1["tau"]) == pytest.approx((on & stick).sum() / stick.sum(), abs=1e-15)
    # the slip [150, 155] is 6 long < H: its alarm spills 4 outputs into the stick after it
    assert (on & stick).sum() == 4
    # at T = 0 every output raises an alarm: tau = 1, nu = 0
    assert float(ds.sel(threshold=0.0)["tau"]) == 1.0
    tau1 = float(at1["tau"])
    assert area_skill(ds) == pytest.approx(1 - tau1 / 2, abs=1e-15)


def test_random_alarms_score_one_half_within_their_ci():
    """Alarms independent of the slips: the 90 % CI holds 0.5 in most of 20 independent
    series. Binomial(20, 0.9): P(fewer than 14 covers) = 0.0024, so >= 14 is asked."""
    from scipy.stats import binom

    from grandata.skill import bootstrap_area

    covered = 0
    for seed in range(20):
        rng = np.random.default_rng(seed)
        n = 30_000
        base = np.arange(1000, n - 500, 1500)
        starts = base + rng.integers(-300, 300, size=base.size)
        slips = np.c_[starts, starts + 60]
        score = rng.normal(size=n)
        w = alarm_windows(score, slips, 50)
        a, lo, hi = bootstrap_area(w, n_boot=1000, level=0.9, seed=seed)
        assert a == pytest.approx(area_skill(molchan(score, slips, 50)), abs=1e-12)
        assert lo < a < hi
        covered += lo <= 0.5 <= hi
    assert binom.cdf(13, 20, 0.9) < 0.005
    assert covered >= 14, covered


def test_area_skill_end_points_and_nu_grid():
    n, H = 200, 5
    slips = np.array([[100, 110]])
    score = np.full(n, np.nan)
    score[95] = 2.0  # one alarm, covering 96..100: the slip start and 4 stick outputs
    ds = molchan(score, slips, H)
    assert ds.sizes["threshold"] == 1
    n_stick = n - H - 11
    assert float(ds["tau"][0]) == pytest.approx(4 / n_stick)
    assert float(ds["nu"][0]) == 0.0
    assert area_skill(ds) == pytest.approx(1 - (4 / n_stick) / 2)
    g = nu_on_tau_grid(ds, np.array([0.0, 2 / n_stick, 4 / n_stick, 1.0]))
    np.testing.assert_allclose(g, [1.0, 0.5, 0.0, 0.0])


@pytest.mark.parametrize(
    "score, slips, H, msg",
    [
        (np.ones((3, 3)), np.array([[1, 2]]), 1, "1-D"),
        (np.ones(10), np.array([[5, 3]]), 1, "not an interval"),
        (np.ones(10), np.array([[5, 12]]), 1, "not an interval"),
        (np.ones(10), np.array([1, 2, 3]), 1, r"\(n, 2\)"),
        (np.full(10, np.nan), np.array([[5, 6]]), 1, "no finite value"),
        (np.ones(10), np.array([[1, 2]]), 3, "no slip starts"),
        (np.ones(10), np.array([[5, 6]]), 10, "not shorter"),
        (np.ones(10), np.array([[5, 6]]), 0, "horizon"),
        (np.r_[np.ones(9), np.inf], np.array([[5, 6]]), 1, "infinite"),
    ],
)
def test_bad_input_is_one_clear_error(score, slips, H, msg):
    with pytest.raises(ValueError, match=msg):
        molchan(score, slips, H)
