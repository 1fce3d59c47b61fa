"""The streaming filter against the batch run (same numbers), and its O(1) footprint."""
from __future__ import annotations

import tracemalloc

import numpy as np
import pytest

from grandata.models import StreamingFilter, preset, resolve, run
from grandata.models.synthetic import stick_slip_series


@pytest.mark.parametrize("name", ["v_x", "f_plr", "w2b0", "w2b0_loglinear"])
def test_streaming_equals_batch_over_1e5_samples(name):
    kind = "w2b0" if name.startswith("w2b0") else name
    s = stick_slip_series(100_000, kind, seed=7)
    y = s.y.copy()
    y[[500, 40_000, 40_001]] = np.nan
    spec = preset(name, prior="scale-free") if name == "f_plr" else preset(name)
    batch = run(y, spec)
    sf = StreamingFilter(resolve(y, spec))
    out = np.array([tuple(sf.update(v)) for v in y])
    for j, v in enumerate(("f", "q", "nme", "s", "dof")):
        a, b = out[:, j], batch[v].values
        assert np.array_equal(np.isnan(a), np.isnan(b)), v
        ok = np.isfinite(b)
        assert np.max(np.abs(a[ok] - b[ok]) / np.maximum(np.abs(b[ok]), 1e-300)) <= 1e-12, v
    assert np.array_equal(out[:, 5].astype(np.int8), batch.reinit.values)
    assert sf.n_reinit == batch.attrs["n_reinit"]
    assert np.allclose(sf.m, batch.state_mean.values, rtol=1e-12, atol=0)


def test_streaming_with_explicit_omega_needs_no_calibration():
    sf = StreamingFilter(preset("v_x", omega=0.25))
    first = sf.update(1e-3)
    assert np.isnan(first.f) and np.isnan(first.nme)
    nxt = sf.update(1.01e-3)
    assert nxt.f == pytest.approx(1e-3)
    assert np.isfinite(nxt.nme) and nxt.reinit == 0


def test_streaming_calibration_resolves_like_batch():
    s = stick_slip_series(20_000, "v_x", seed=1)
    sf = StreamingFilter("v_x", calibration=s.y)
    assert sf.resolved.omega == run(s.y, "v_x").attrs["omega"]


def test_streaming_unresolved_spec_is_an_error():
    with pytest.raises(ValueError, match="omega='auto'"):
        StreamingFilter(preset("v_x"))
    with pytest.raises(ValueError, match="scale-free"):
        StreamingFilter(preset("v_x", omega=0.3, prior="scale-free"))
    sf = StreamingFilter(preset("v_x", omega=0.3))
    with pytest.raises(ValueError, match="inf"):
        sf.update(np.inf)
    with pytest.raises(TypeError):
        sf.update("x")


def test_streaming_memory_is_constant():
    sf = StreamingFilter(preset("f_plr", omega=0.54))
    rng = np.random.default_rng(0)
    for v in rng.standard_normal(2000):
        sf.update(v)
    tracemalloc.start()
    before = tracemalloc.take_snapshot()
    for v in rng.standard_normal(5_000):
        sf.update(v)
    after = tracemalloc.take_snapshot()
    tracemalloc.stop()
    grown = sum(st.size_diff for st in after.compare_to(before, "filename"))
    assert grown < 20_000  # bytes: nothing per sample is kept
