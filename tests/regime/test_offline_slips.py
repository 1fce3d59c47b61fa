"""Offline slip rule (paper sec. II.C.1) on hand-built series with known answers."""
from __future__ import annotations

import numpy as np
import pytest
import xarray as xr

from _events_helpers import ref_offline
from grandata.events import offline_slips, slip_displacement

V_L, V_S = 2e-3, 2.5e-4


def spans(table):
    return [(int(s), int(e)) for s, e in zip(table["start"], table["end"])]


def test_simple_slip():
    # |v_x| rises through v_s (index 2 is the last sample < v_s) and crosses v_l at 5.
    # Stepping back from 5: 4 (1e-3) and 3 (5e-4) are >= v_s, 2 (1e-4) is < v_s -> start 2.
    # End: 8 is the first sample after the trigger with |v| < v_l whose next 3 samples
    # (9, 10, 11) average below v_l -> end 8.
    v = [0, 0, 1e-4, 5e-4, 1e-3, 3e-3, 5e-3, 3e-3, 1e-3, 1e-4, 0, 0, 0, 0]
    t = offline_slips(np.array(v), window=3)
    assert spans(t) == [(2, 8)]
    assert t["trigger"].tolist() == [5]
    assert t["complete"].tolist() == [True]
    assert t["start_clipped"].tolist() == [False]


def test_sign_is_ignored():
    # the rule works on |v_x|: the mirrored series gives the same slip
    v = -np.array([0, 0, 1e-4, 5e-4, 1e-3, 3e-3, 5e-3, 3e-3, 1e-3, 1e-4, 0, 0, 0, 0])
    assert spans(offline_slips(v, window=3)) == [(2, 8)]


def test_brief_drop_below_v_l_at_start_does_not_end_the_slip():
    # The wall crosses v_l at 3, drops to 1.5e-3 < v_l at 4, then speeds up again (5-7).
    # At 4 the mean of the next 3 samples is (4+5+4)/3 e-3 > v_l, so the slip goes on;
    # it ends at 8 (1e-4, followed by zeros). A rule looking only at |v| (or at the mean
    # of the *preceding* samples, as in the earlier paper) would have ended it at 4.
    v = [0, 0, 1e-4, 3e-3, 1.5e-3, 4e-3, 5e-3, 4e-3, 1e-4, 0, 0, 0, 0]
    t = offline_slips(np.array(v), window=3)
    assert spans(t) == [(2, 8)]
    assert t["complete"].all()


def test_slip_at_the_very_end_is_open():
    # Trigger at 6, start 5. The end rule at u needs u+1..u+3 to exist; from u = 7 on they
    # do not (n = 10), so the slip is open: end = n - 1 = 9, complete False -- even though
    # |v| at 8 is already below v_l.
    v = [0, 0, 0, 0, 0, 1e-4, 3e-3, 3e-3, 1e-3, 0]
    t = offline_slips(np.array(v), window=3)
    assert spans(t) == [(5, 9)]
    assert t["complete"].tolist() == [False]
    # a trigger at the very last sample: start at the previous quiet sample, open
    t = offline_slips(np.array([0, 0, 0, 3e-3]), window=3)
    assert spans(t) == [(2, 3)] and t["complete"].tolist() == [False]


def test_back_to_back_slips():
    # Slip 1: trigger 1, start 0 (|v| = 0 < v_s), ends at 3 (1e-3 < v_l, next 3 samples
    # average 5e-4). The wall does not calm below v_s before the next trigger at 7
    # (samples 4-6 are 5e-4 >= v_s): stepping back stops at the previous end, so slip 2
    # starts at 4 = previous end + 1 and is flagged start_clipped. It ends at 9.
    v = [0, 3e-3, 3e-3, 1e-3, 5e-4, 5e-4, 5e-4, 3e-3, 3e-3, 1e-4, 0, 0, 0]
    t = offline_slips(np.array(v), window=3)
    assert spans(t) == [(0, 3), (4, 9)]
    assert t["start_clipped"].tolist() == [False, True]
    # with a quiet sample (1e-4 < v_s) between them, slip 2 starts at that sample
    v2 = [0, 3e-3, 3e-3, 1e-3, 5e-4, 1e-4, 5e-4, 3e-3, 3e-3, 1e-4, 0, 0, 0]
    t2 = offline_slips(np.array(v2), window=3)
    assert spans(t2) == [(0, 3), (5, 9)]
    assert t2["start_clipped"].tolist() == [False, False]


def test_first_slip_without_a_quiet_sample_before_it():
    # the series starts mid-slip: no sample < v_s before the trigger at 0 -> start 0, clipped
    v = [3e-3, 3e-3, 1e-4, 0, 0, 0]
    t = offline_slips(np.array(v), window=3)
    assert spans(t) == [(0, 2)] and t["start_clipped"].tolist() == [True]


def test_paper_window_of_50():
    # 0-49 quiet (1e-4), 50 rising (5e-4), 51-70 slipping (5e-3), then 1e-3 (< v_l) on.
    # Trigger 51, start 49 (last sample < v_s). End: 71 is the first sample < v_l, and the
    # mean of 72..121 is 1e-3 < v_l -> end 71 (n = 200 leaves a full window).
    v = np.r_[np.full(50, 1e-4), 5e-4, np.full(20, 5e-3), np.full(129, 1e-3)]
    t = offline_slips(v)
    assert spans(t) == [(49, 71)]
    # a second burst 10 samples after the drop keeps the 50-sample mean above v_l:
    # 71-80 at 1e-3, 81-95 at 8e-3, then 1e-4. At 71 the mean of 72..121 is
    # (9*1e-3 + 15*8e-3 + 26*1e-4)/50 = 2.63e-3 > v_l, so the slip continues through the
    # burst and ends at 96, the first sample after it (mean of 97..146 = 1e-4).
    v = np.r_[np.full(50, 1e-4), 5e-4, np.full(20, 5e-3), np.full(10, 1e-3), np.full(15, 8e-3), np.full(104, 1e-4)]
    t = offline_slips(v)
    assert spans(t) == [(49, 96)]


def test_time_columns_from_dataarray():
    v = np.array([0, 0, 1e-4, 5e-4, 1e-3, 3e-3, 5e-3, 3e-3, 1e-3, 1e-4, 0, 0, 0, 0])
    da = xr.DataArray(v, dims="time", coords={"time": 0.2 * np.arange(v.size)})
    t = offline_slips(da, window=3)
    assert t["t_start"].tolist() == pytest.approx([0.4])
    assert t["t_end"].tolist() == pytest.approx([1.6])


def test_no_slip():
    t = offline_slips(np.full(100, 1e-4))
    assert len(t) == 0 and list(t.columns[:2]) == ["start", "end"]


@pytest.mark.parametrize("seed", range(12))
def test_random_series_against_reference(seed):
    # piecewise-constant random series with many threshold crossings, compared with the
    # plain-Python reference in _events_helpers (written from the paper's text)
    rng = np.random.default_rng(seed)
    levels = rng.choice([0.0, 1e-4, 5e-4, 1.5e-3, 3e-3, 8e-3], size=400, p=[0.2, 0.3, 0.2, 0.15, 0.1, 0.05])
    v = np.repeat(levels, rng.integers(1, 12, size=400)) * rng.choice([-1, 1], size=1)
    window = [0, 1, 5, 50][seed % 4]
    got = offline_slips(v, window=window)
    want = ref_offline(v, window=window)
    assert list(zip(got["start"], got["end"], got["complete"])) == want


def test_bad_input():
    with pytest.raises(ValueError, match="v_x.*NaN at sample 2"):
        offline_slips(np.array([0, 0, np.nan, 0]))
    with pytest.raises(ValueError, match="v_s"):
        offline_slips(np.zeros(5), v_l=1e-4, v_s=1e-3)
    with pytest.raises(ValueError, match="v_x.*1-D"):
        offline_slips(np.zeros((3, 3)))
    with pytest.raises(ValueError, match="window"):
        offline_slips(np.zeros(5), window=-1)
    with pytest.raises(ValueError, match="v_l"):
        offline_slips(np.zeros(5), v_l=0)


def test_displacement():
    v = np.array([0, 0, 1e-4, 5e-4, 1e-3, 3e-3, 5e-3, 3e-3, 1e-3, 1e-4, 0, 0, 0, 0])
    x = np.arange(v.size) * 0.5
    t = offline_slips(v, window=3)
    # start 2, end 8: x[8] - x[2] = 3.0
    assert slip_displacement(t, x).tolist() == [3.0]
