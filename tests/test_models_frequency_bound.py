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
