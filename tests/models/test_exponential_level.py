"""The exponential level of W2B0 (paper eqs. 10a-b): well-posedness, re-initialization rules.

Every comparison is with :func:`_models_helpers.numpy_exponential`, an independent numpy
implementation of the same equations that also runs in 80-bit arithmetic
(``np.longdouble``). The fast tests use synthetic W2B0 of :mod:`grandata.models.synthetic`;
the slow ones the demo run and the paper-scale run when their measures files exist
(``GRANDATA_DEMO_MEASURES``, ``GRANDATA_PAPER_MEASURES``; default paths under
``$GRANDATA_SCRATCH``, where the benchmarks keep their runs: benchmarks/_scratch.py).
"""
from __future__ import annotations

import os
import warnings
from pathlib import Path

import numpy as np
import pytest

from grandata.models import ModelSpec, StreamingFilter, preset, resolve, run
from grandata.models.synthetic import stick_slip_series

from _models_helpers import numpy_exponential

BURN_IN = 100


def nme_change(a: np.ndarray, b: np.ndarray, skip: int = BURN_IN) -> float:
    """Largest per-sample relative change of the NME after ``skip`` samples.

    ``|a_t - b_t| / max(|b_t|, 1e-3 median|b|)``: relative to the sample's own NME, floored
    at a thousandth of the run's median |NME| (an NME crossing zero has no relative
    precision). NaN patterns must agree.
    """
    a = np.asarray(a, dtype=float)[skip:]
    b = np.asarray(b, dtype=float)[skip:]
    assert np.array_equal(np.isnan(a), np.isnan(b)), "NaN patterns differ"
    ok = np.isfinite(b)
    floor = 1e-3 * np.median(np.abs(b[ok]))
    return float(np.max(np.abs(a[ok] - b[ok]) / np.maximum(np.abs(b[ok]), floor)))


def perturbed(y: np.ndarray, seed: int = 0, rel: float = 1e-12) -> np.ndarray:
    """``y (1 + rel s_t)`` with a random sign ``s_t`` per sample."""
    return y * (1.0 + rel * np.random.default_rng(seed).choice([-1.0, 1.0], y.size))


@pytest.fixture(scope="module")
def w2b0():
    return stick_slip_series(20_000, "w2b0", seed=3).y


def _reference(y, spec: ModelSpec, omega: float, **kw):
    return numpy_exponential(y, omega, spec.harmonics, spec.delta, 2.0, 1e-3, mu_var_max=spec.mu_var_max,
                             level_floor=spec.level_floor, level_anchor=spec.level_anchor, **kw)


#: how far two float64 evaluations of the same equations may lie apart, in units of one
#: evaluation's own round-off (measured against 80-bit arithmetic): 2 by the triangle
#: inequality (each lies within its round-off of the exact result), times 10 for the spread
#: of the largest of 20,000 per-sample errors between two rounding sequences (the ratio
#: measured over the series below and seeds 1, 2, 4, 5, both omegas: 0.3 to 5.5)
ROUNDING_SAFETY = 20.0


def rounding_tolerance(float64: np.ndarray, exact: np.ndarray) -> float:
    """The tolerance of a float64 comparison, from the computation itself.

    ``nme_change(float64, exact)`` is the round-off of one float64 evaluation of the filter:
    float64's eps times the condition of the whole recursion, measured (the same equations
    in 80-bit arithmetic give ``exact``). It is 1e-11 at the paper's omega and 1e-7 at
    omega 0.03, where the harmonics cannot tell the level apart; a fixed tolerance holds on
    one CPU and not on another. Floored at 64 eps (a perfectly conditioned series).
    """
    return ROUNDING_SAFETY * max(nme_change(float64, exact, skip=0), 64 * np.finfo(float).eps)


def _extended_precision() -> bool:
    return np.finfo(np.longdouble).eps < np.finfo(np.float64).eps


# the paper's omega (identifiable) and a slow one that the harmonics cannot tell from the level
@pytest.mark.parametrize("omega", [0.5387, 0.03])
def test_positive_form_equals_numpy_reference_and_long_double(w2b0, omega):
    """The kernel equals the independent numpy reference to within the round-off of a float64
    evaluation of these equations (measured against the reference run in 80-bit arithmetic,
    :func:`rounding_tolerance`: issue 21, a tolerance derived from the computation, not from
    one machine's value), and agrees with the 80-bit run over the whole run (< 1e-6, the
    well-posedness bound of issue 12)."""
    if not _extended_precision():
        pytest.skip("np.longdouble is float64 on this platform: no 80-bit reference")
    spec = preset("w2b0", omega=omega)
    assert spec.exponential == "positive"
    ds = run(w2b0, spec)
    f, q, e, cause, _ = _reference(w2b0, spec, omega)
    f80, _, e80, cause80, _ = _reference(w2b0, spec, omega, dtype=np.longdouble)
    assert np.array_equal(ds.reinit_cause.values, cause)
    assert np.array_equal(cause80, cause)
    tol = rounding_tolerance(e, e80.astype(float))
    assert nme_change(ds.nme.values, e, skip=0) < tol, tol
    # the kernel's own round-off is of the same order as the reference's
    assert nme_change(ds.nme.values, e80.astype(float), skip=0) < tol, tol
    f80 = f80.astype(float)
    tol_f = ROUNDING_SAFETY * max(np.nanmax(np.abs(f - f80) / np.abs(f80)), 64 * np.finfo(float).eps)
    assert np.nanmax(np.abs(ds.f.values - f) / np.abs(f)) < tol_f, tol_f
    # the same equations in 80-bit arithmetic: the float64 run agrees over the whole run
    assert nme_change(ds.nme.values, e80.astype(float), skip=0) < 1e-6


@pytest.mark.parametrize("omega", [0.5387, 0.03])
def test_positive_form_is_insensitive_to_a_1e_12_perturbation(w2b0, omega):
    spec = preset("w2b0", omega=omega)
    a = run(w2b0, spec)
    b = run(perturbed(w2b0), spec)
    assert nme_change(b.nme.values, a.nme.values) < 1e-6
    assert np.array_equal(a.reinit_cause.values, b.reinit_cause.values)


def test_the_perturbation_test_can_fail_the_paper_form_and_the_unanchored_level():
    """Where the harmonics cannot tell the level apart (omega 0.03 at delta 0.67: 0.09 rad in
    the filter's memory), the paper's EKF and the positive form without its anchor are
    chaotic: the same 1e-12 perturbation moves their NME by far more than 1e-6."""
    y = stick_slip_series(20_000, "w2b0", seed=3).y
    for changes in ({"exponential": "paper"}, {"level_anchor": np.inf}):
        spec = preset("w2b0", omega=0.03, **changes)
        with pytest.warns(UserWarning, match="cannot be told apart"):
            a = run(y, spec)
        b = run(perturbed(y), spec)
        assert nme_change(b.nme.values, a.nme.values) > 1e-3, changes


def test_positive_level_stays_positive_and_streaming_equals_batch(w2b0):
    spec = resolve(w2b0, preset("w2b0", omega=0.03))
    ds = run(w2b0, spec)
    sf = StreamingFilter(spec)
    levels = []
    nme = []
    for v in w2b0[:5000]:
        out = sf.update(v)
        nme.append(out.nme)
        levels.append(sf.m[-1])
    assert np.min(levels[1:]) > 0
    assert np.array_equal(np.asarray(nme), ds.nme.values[:5000], equal_nan=True)


def test_level_lost_reinitializes_exactly_where_the_rule_says():
    """W2B0 is 0 when two consecutive diagrams are equal: a stretch of exact zeros drives the
    positive level down geometrically until it is below level_floor times the last
    positive sample. The kernel restarts exactly at the samples where the independent
    implementation's forecast level crosses that floor, and nowhere else."""
    rng = np.random.default_rng(2)
    t = np.arange(3000)
    y = 0.05 * np.exp(-3e-4 * t) * (1 + 0.15 * np.sin(0.54 * t) + 0.03 * rng.standard_normal(t.size))
    y[1200:1500] = 0.0
    spec = preset("w2b0", omega=0.54)
    ds = run(y, spec)
    _, _, _, cause, lev = _reference(y, spec, 0.54)
    got = np.flatnonzero(ds.reinit_cause.values)
    assert got.size >= 1 and np.all(ds.reinit_cause.values[got] == 4)
    assert np.array_equal(got, np.flatnonzero(cause))
    assert 1200 < got[0] < 1500
    # the rule's quantity (forecast level / last positive sample) is below the floor at
    # every restart and above it everywhere else
    assert np.all(lev[got] < spec.level_floor)
    others = np.setdiff1d(np.flatnonzero(np.isfinite(lev)), got)
    assert np.all(lev[others] >= spec.level_floor)
    # and it got there geometrically: the decisive crossing the rule needs
    assert lev[got[0] - 1] < 1e3 * spec.level_floor
    assert ds.attrs["reinit_summary"].startswith("exponential level lost")


def test_a_gap_reinitializes_where_the_covariance_grows_past_the_bound():
    """A run of missing samples is the other true divergence: R grows like delta^-k with no
    data. The restart comes where the independent implementation's covariance crosses
    cov_cap, about log(cov_cap) / log(1/delta) samples into the gap."""
    y = stick_slip_series(6000, "w2b0", seed=1, stick_length=(6000, 6001)).y
    y[3000:3100] = np.nan
    spec = preset("w2b0", omega=0.5387)
    ds = run(y, spec)
    _, _, _, cause, _ = _reference(y, spec, 0.5387)
    got = np.flatnonzero(ds.reinit_cause.values)
    assert np.array_equal(got, np.flatnonzero(cause))
    assert got.size == 1 and ds.reinit_cause.values[got[0]] == 2
    k = got[0] - 3000
    expect = np.log(spec.cov_cap) / np.log(1 / spec.delta)
    assert abs(k - expect) < 10, (k, expect)
    # a shorter gap does not trigger it
    y2 = stick_slip_series(6000, "w2b0", seed=1, stick_length=(6000, 6001)).y
    y2[3000:3040] = np.nan
    assert run(y2, spec).attrs["n_reinit"] == 0


def test_reinit_cause_written_down_in_the_dataset():
    from grandata.models import run_dataset
    from grandata.models.synthetic import synthetic_measures

    ds = synthetic_measures(4000, seed=0)
    ds["w2b0"].values[2000:2080] = np.nan
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        out = run_dataset(ds, {"w2b0": preset("w2b0", omega=0.5387)}, paths=["dlm"])
    g = out["dlm/w2b0"]
    c = g["reinit_cause"]
    fit = {**g.attrs, **g["reinit"].attrs}  # the fit's attributes: the group's, or the variable's
    assert c.attrs["flag_meanings"].split()[2] == "covariance_bound"
    assert int((c.values > 0).sum()) == fit["n_reinit"] >= 1
    assert "prior variance above cov_cap" in fit["reinit_summary"]


def _measures(env: str, default: str) -> Path:
    import tempfile

    root = os.environ.get("GRANDATA_SCRATCH") or os.path.join(tempfile.gettempdir(), "grandata-scratch")
    p = Path(os.environ.get(env) or Path(root) / default)
    if not p.exists():
        pytest.skip(f"{p} not found (set {env})")
    return p


@pytest.mark.slow
@pytest.mark.parametrize("which", ["demo", "paper"])
def test_real_w2b0_well_posed(which):
    """The Done-when of issue 12 on real runs: the whole-run W2B0 NME of the default model
    moves by < 1e-6 relative under a 1e-12 perturbation and agrees with the 80-bit run."""
    import xarray as xr

    path = (_measures("GRANDATA_DEMO_MEASURES", "models/demo/measures.nc") if which == "demo"
            else _measures("GRANDATA_PAPER_MEASURES", "paper_scene/b905932/measures.nc"))
    y = xr.open_dataset(path)["w2b0"].values
    spec = resolve(y, preset("w2b0"))
    a = run(y, spec)
    b = run(perturbed(y), spec)
    assert nme_change(b.nme.values, a.nme.values) < 1e-6
    _, _, e80, cause80, _ = _reference(y, spec.spec, spec.omega, dtype=np.longdouble)
    assert np.array_equal(cause80, a.reinit_cause.values)
    assert nme_change(a.nme.values, e80.astype(float), skip=0) < 1e-6
