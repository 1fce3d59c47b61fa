"""The layer's interval-free observables and ``omega = "stick-line"`` (issue 22).

Two references, neither of them this code's output: a synthetic stick-slip series built with
a known line and known slips (hand-computed counts, durations and cycles), and the paper
authors' own run (``tests/data/authors_run``: their forecast of v_x and their 486 slips),
whose observables were measured by an independent implementation (issue 22's table:
16.2 slips per 1e4 outputs, median slip 111, median gap 490, line 0.245 rad/output ~18x
its background, ~24 stick periods per cycle, ~4.3 per slip).
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import xarray as xr

from grandata.models import ModelSpec, run_dataset
from grandata.models.frequency import stick_line_frequency
from grandata.regime import layer_observables, observable_noise, stick_windows

DATA = Path(__file__).resolve().parents[1] / "data" / "authors_run"
RES = 2 * math.pi / 512  # the resolution of the 512-output segments


@pytest.fixture(scope="module")
def authors() -> tuple[np.ndarray, np.ndarray]:
    v = np.load(DATA / "vel_forecast.npz")["vel_forecast"].astype(np.float64)
    s = np.loadtxt(DATA / "slip_times.csv", delimiter=",", skiprows=1, dtype=np.int64)
    return v, s


def synthetic(n: int = 40_000, omega0: float = 40 * RES, seed: int = 3):
    """Stick-slip v_x: slips of 100 outputs at 5e-3 every 600 outputs (first at 300), and in
    the sticks a decaying line at ``omega0`` on red and white noise below v_s."""
    rng = np.random.default_rng(seed)
    v = np.zeros(n)
    starts = np.arange(300, n - 700, 600)
    t = np.arange(n)
    for s in starts:
        v[s + 1: s + 100] = 5e-3  # |v| > v_l from s+1 to s+99; below v_s at s and s+100
    stick = np.ones(n, bool)
    for s in starts:
        stick[s: s + 101] = False
    red = np.cumsum(rng.normal(0, 2e-6, n))
    red -= np.convolve(red, np.ones(201) / 201, mode="same")
    line = 1.2e-4 * np.sin(omega0 * t + 0.3)
    v[stick] = (line + 3e-5 * rng.normal(size=n) + red)[stick]
    return v, starts, omega0


def test_synthetic_observables_are_the_built_ones() -> None:
    v, starts, omega0 = synthetic()
    o = layer_observables(v)
    # the offline rule starts each slip at s (|v| < v_s there) and ends it at s + 100
    assert o["slips"] == starts.size
    assert o["median_slip"] == 100
    assert o["median_cycle"] == 600
    assert o["median_gap"] == 500
    assert abs(o["line_omega"] - omega0) <= RES + 1e-12
    assert o["line_prominence"] > 10
    assert o["periods_per_cycle"] == pytest.approx(600 * o["line_omega"] / (2 * math.pi))
    assert o["periods_per_slip"] == pytest.approx(100 * o["line_omega"] / (2 * math.pi))


def test_stick_line_frequency_recovers_the_synthetic_line() -> None:
    v, _, omega0 = synthetic(n=100_000, omega0=0.31)
    est = stick_line_frequency(v, v)  # first 10 %: 1e4 samples, 16 sticks of 499
    assert abs(est.omega - 0.31) <= est.resolution
    assert est.prominence > 5
    assert "stick line of the first 10000 samples" in est.method


def test_stick_line_without_segments_says_so() -> None:
    v = np.zeros(2000)
    v[50:1950:100] = 5e-3  # a slip every 100 outputs: no stick of 128
    with pytest.raises(ValueError, match="no stick window of the calibration window"):
        stick_line_frequency(v, v, fraction=1.0)
    with pytest.raises(ValueError, match="pass v_x"):
        stick_line_frequency(v)


def test_authors_run_observables(authors) -> None:
    v, s = authors
    o = layer_observables(v, s)
    assert o["slips"] == 486 and o["slips_per_1e4"] == pytest.approx(16.2, abs=0.05)
    assert o["median_slip"] == pytest.approx(111, abs=1)
    assert o["median_gap"] == pytest.approx(490, abs=1)
    assert abs(o["line_omega"] - 0.245) <= RES
    assert 12 < o["line_prominence"] < 24  # "~18x" by the independent implementation
    assert o["periods_per_cycle"] == pytest.approx(24, abs=1)
    assert o["periods_per_slip"] == pytest.approx(4.3, abs=0.2)


def test_authors_run_stick_line_omega(authors) -> None:
    """The paper's omega from the first 10 % of the authors' run, with their slips."""
    v, s = authors
    wins = stick_windows(pd.DataFrame({"start": s[:, 0], "end": s[:, 1]}), v.size)
    est = stick_line_frequency(v, stick=wins)
    assert est.resolution == pytest.approx(RES)
    # within one bin of the whole run's line (0.245 = bin 20 of 512; this window: bin 21),
    # and of the paper's 0.2476
    assert abs(round(est.omega / RES) - round(0.245 / RES)) <= 1
    assert abs(est.omega - 0.2476) <= RES
    # the literal estimate of the same window is far off (the issue: 0.008-0.039)
    rs = ModelSpec(trend="level", harmonics=2, omega="stick-line", delta=0.6,
                   name="fc").resolve(v, stick=wins)
    assert rs.omega == est.omega
    assert rs.extra["omega_literal"] < 0.05
    assert rs.extra["omega_prominence"] == pytest.approx(est.prominence)
    assert rs.to_attrs()["omega_literal_method"].startswith("FFT of the first 30000")


def test_stick_line_spec_needs_windows_for_other_measures(authors) -> None:
    v, _ = authors
    with pytest.raises(ValueError, match="needs the stick windows"):
        ModelSpec(trend="linear", harmonics=2, omega="stick-line", delta=0.9,
                  name="f_plr").resolve(v)
    with pytest.raises(ValueError, match="stick-line"):
        ModelSpec(omega="stick-lines")


def test_run_dataset_uses_v_x_stick_windows_for_every_measure() -> None:
    v, _, omega0 = synthetic(n=60_000, omega0=0.4)
    rng = np.random.default_rng(1)
    # a second measure sharing the line, with its own scale and no slips of its own
    f = 3.0 + 0.2 * np.sin(0.4 * np.arange(v.size)) + 0.05 * rng.normal(size=v.size)
    ds = xr.Dataset({"v_x": ("time", v), "f_plr": ("time", f)})
    specs = {"v_x": {"trend": "level", "harmonics": 2, "omega": "stick-line", "delta": 0.6},
             "f_plr": {"trend": "linear", "harmonics": 2, "omega": "stick-line", "delta": 0.93}}
    out = run_dataset(ds, specs, paths=["dlm", "uc"])
    for m in ("v_x", "f_plr"):
        for g in (f"dlm/{m}", f"uc/{m}"):
            a = out[g].attrs  # the model's spec and fit: the group's attributes
            assert abs(a["omega"] - 0.4) <= 2 * math.pi / 512, g
            assert a["omega_prominence"] > 5 and math.isfinite(a["omega_literal"]), g
    assert "stick_start" in out.ds


def test_observable_noise_covers_a_subrun(authors) -> None:
    """The bootstrap's 1e4-output interval holds the authors' own 1e4-output blocks."""
    v, s = authors
    noise = observable_noise(v, s, outputs=30_000, n_boot=300, coverage=0.99)
    inside = 0
    for b in range(10):
        a, e = 30_000 * b, 30_000 * (b + 1)
        sub = s[(s[:, 0] >= a) & (s[:, 1] < e)] - a
        o = layer_observables(v[a:e], sub)
        inside += noise["median_slip"]["lo"] <= o["median_slip"] <= noise["median_slip"]["hi"]
    assert inside >= 8


def test_live_analysis_resolves_the_stick_line_on_its_calibration_window() -> None:
    """The live path finds the stick windows from v_x's slips inside its calibration window."""
    from grandata.live import LiveAnalysis

    v, _, omega0 = synthetic(n=60_000, omega0=0.35)
    spec = {"trend": "level", "harmonics": 2, "omega": "stick-line", "delta": 0.6}
    la = LiveAnalysis(["v_x"], {"v_x": spec}, radius=np.full(4, 0.5), role=np.zeros(4, int),
                      box_width=10.0, n_frames=v.size, thresholds={"v_x": 1.0})
    L = la.calibration
    la.frames_seen = L  # the calibration window's values known, as the stream delivers them
    la._take([("v_x", i, float(v[i])) for i in range(L)], L - 1)
    rs = la.resolved["v_x"]
    assert abs(rs.omega - omega0) <= rs.omega_resolution
    assert rs.extra["omega_literal"] != rs.omega and rs.extra["omega_prominence"] > 5


def test_stick_lines_finds_two_tones_at_their_hand_computed_prominence() -> None:
    """Two bin-centred tones in white noise: both lines, strongest first, at the prominence
    a Hann periodogram gives by hand, A^2 N / (6 sigma^2) (tone power (A N / 4)^2 over the
    noise's sigma^2 sum w^2 = sigma^2 3 N / 8); the skirt of the strong tone is no line."""
    from grandata.regime import stick_lines

    n, sigma = 512 * 80, 3e-5
    t = np.arange(n)
    rng = np.random.default_rng(11)
    amps = {9: 3e-4, 20: 1e-4}
    y = sum(a * np.sin(k * RES * t + 0.4) for k, a in amps.items()) + sigma * rng.normal(size=n)
    lines = stick_lines(y, np.array([[0, n]]), n=3)
    assert [round(ln.omega / RES) for ln in lines[:2]] == [9, 20]
    for ln, a in zip(lines, amps.values()):
        expected = a ** 2 * 512 / (6 * sigma ** 2)
        # the background is the median of 17 log-averages of 80 chi-square(2) periodograms:
        # its relative sd is ~ sqrt(2 / 160) * 1.25 / sqrt(17) = 3.4 %; 25 % is 7 sd
        assert ln.prominence == pytest.approx(expected, rel=0.25)
        assert ln.n_segments == 80
    # a third line, if any, is noise: far below the tones
    assert all(ln.prominence < 10 for ln in lines[2:])
    # layer_observables reports the second line beside the first
    o = layer_observables(y, np.empty((0, 2), np.int64))
    assert round(o["line_omega"] / RES) == 9 and round(o["line2_omega"] / RES) == 20
