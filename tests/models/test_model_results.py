"""One entry point for both model paths (filter -> ModelResults) and the stick windows artifact."""
from __future__ import annotations

import numpy as np
import pytest

from grandata.models import ModelResults, filter, preset, run, run_uc
from grandata.models.synthetic import synthetic_measures
from grandata.regime import StickWindows, offline_slips


@pytest.fixture(scope="module")
def measures():
    return synthetic_measures(6000, seed=5)


def test_both_paths_give_the_same_variables(measures):
    stick = StickWindows.from_v_x(measures.v_x)
    dlm = filter(measures.v_x, "v_x", path="dlm")
    uc = filter(measures.v_x, "v_x", path="uc", stick=stick, max_fit_samples=1500)
    assert isinstance(dlm, ModelResults) and isinstance(uc, ModelResults)
    for r in (dlm, uc):
        assert {"f", "q", "nme"} <= set(r.to_dataset().data_vars)
        assert r.nme.dims == ("time",) and r.nme.size == measures.sizes["time"]
    # the numbers are the paths' own, untouched
    np.testing.assert_array_equal(dlm.nme.values, run(measures.v_x, preset("v_x")).nme.values)
    ref = run_uc(measures.v_x, "v_x", stick.mask, max_fit_samples=1500)
    np.testing.assert_array_equal(uc.nme.values, ref.nme_uc.values)
    np.testing.assert_array_equal(uc.f.values, ref.f_uc.values)
    # NME.nc names come from grandata.naming
    assert set(uc.variables()) == {"nme_uc_v_x", "f_uc_v_x", "q_uc_v_x"}
    assert {"nme_v_x", "f_v_x", "q_v_x", "s_v_x", "reinit_v_x", "reinit_cause_v_x"} == set(dlm.variables())
    with pytest.raises(ValueError, match="path"):
        filter(measures.v_x, "v_x", path="kalman")


def test_diagnostics_on_the_stick_windows(measures):
    from grandata.models import diagnostics

    stick = StickWindows.from_v_x(measures.v_x)
    r = filter(measures.v_x, "v_x")
    d = r.diagnostics(stick, burn_in=100)
    assert d == diagnostics(r.nme.values, stick.mask, burn_in=100)
    fig = r.plot_diagnostics(stick)
    assert fig.axes and fig.get_suptitle() == "nme_v_x"


def test_stick_windows_are_the_complement_of_the_slips(measures):
    v = measures.v_x.values
    slips = offline_slips(v)
    sw = StickWindows.from_v_x(v)
    inside = np.zeros(v.size, bool)
    for s, e in zip(slips["start"], slips["end"]):  # brute force, inclusive slips
        inside[s:e + 1] = True
    assert len(slips) > 1
    np.testing.assert_array_equal(sw.mask, ~inside)
    # stored and read back; a mask round-trips too
    back = StickWindows.from_dataset(sw.add_to(measures))
    np.testing.assert_array_equal(back.windows, sw.windows)
    assert back.same_rule(2e-3, 2.5e-4, 50) and not back.same_rule(3e-3, 2.5e-4, 50)
    np.testing.assert_array_equal(StickWindows.from_mask(~inside).mask, ~inside)


def test_one_run_one_offline_rule(measures):
    from grandata.events import analyze
    from grandata.models import run_dataset

    nme = run_dataset(measures.drop_vars("stick"), {"v_x": "v_x"}, paths=["uc"],
                      uc_max_fit_samples=800)
    assert "stick_start" in nme.ds
    analyze(nme)  # the paper's rule: the one the windows were found with
    with pytest.raises(ValueError, match="one rule"):
        analyze(nme, v_l=3e-3)
