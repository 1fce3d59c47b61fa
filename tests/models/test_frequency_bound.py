"""dominant_frequency says so when no oscillation is resolved (peak on the period cap)."""
from __future__ import annotations

import numpy as np
import pytest

from grandata.models import dominant_frequency


def test_red_spectrum_warns_at_the_period_cap() -> None:
    # a random walk has power ~ 1/f^2: the largest allowed period wins the plain FFT rule
    y = np.cumsum(np.random.default_rng(3).normal(size=20_000))
    with pytest.warns(UserWarning, match="search bound"):
        r = dominant_frequency(y, max_period=200, search="power")
    assert r.period == pytest.approx(200, rel=0.05)
    assert "period cap" in r.method


def test_resolved_oscillation_does_not_warn() -> None:
    t = np.arange(20_000)
    y = np.sin(0.2476 * t) + 0.1 * np.random.default_rng(4).normal(size=t.size)
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        r = dominant_frequency(y)
    assert abs(r.omega - 0.2476) <= r.resolution


def test_auto_bound_follows_the_window_and_is_reported() -> None:
    from grandata.models.frequency import auto_segment

    assert auto_segment(5000) == 1024 and auto_segment(10_000) == 1024 and auto_segment(50_000) == 1024
    assert auto_segment(1000) == 250 and dominant_frequency(np.sin(0.5 * np.arange(20_000))).bound == 500 / 3  # window 2,000
    t = np.arange(100_000)
    y = np.sin(0.0251 * t) + 0.3 * np.random.default_rng(5).normal(size=t.size)
    r = dominant_frequency(y)  # window 10,000 samples: bound 341 samples (0.0184 rad/sample)
    assert r.bound == pytest.approx(1024 / 3)
    assert abs(r.omega - 0.0251) <= r.resolution and not r.at_bound
    assert r.prominence > 100 and r.q_factor > 2  # Q is resolution-limited at bin 4


def test_red_spectrum_with_a_bump_takes_the_bump_not_the_bound() -> None:
    """A random walk (power ~ 1/f^2) plus a weak oscillation: the robust search returns the
    oscillation (a local maximum), never the search bound, with its prominence."""
    import warnings

    rng = np.random.default_rng(8)
    t = np.arange(50_000)
    y = np.cumsum(rng.normal(size=t.size)) * 0.05 + np.sin(0.3 * t)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        r = dominant_frequency(y)
    assert abs(r.omega - 0.3) <= 2 * r.resolution and not r.at_bound
    assert 2 * np.pi / r.omega < r.bound


def test_white_noise_peak_is_not_prominent() -> None:
    r = dominant_frequency(np.random.default_rng(1).normal(size=50_000))
    assert r.prominence < 6  # the largest of ~500 noise maxima
