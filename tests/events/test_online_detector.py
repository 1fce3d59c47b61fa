"""Online threshold rule (paper sec. III.A): hand-built cases, streaming == batch."""
from __future__ import annotations

import numpy as np
import pytest
import xarray as xr

from _events_helpers import ref_online
from grandata.events import StreamingDetector, online_events

nan = np.nan


def ev(e, T=1.0, m=2, burn_in=0):
    t = online_events(np.asarray(e, float), T, m=m, burn_in=burn_in)
    return [(int(s), int(x), bool(c)) for s, x, c in zip(t["start"], t["end"], t["complete"])]


def test_start_and_end():
    # |e_0| < T <= |e_1| -> start at 1; 2, 3, 4 are m + 1 = 3 samples below T -> end at 4
    assert ev([0, 2, 0, 0, 0, 0]) == [(1, 4, True)]
    # negative errors count by their magnitude
    assert ev([0, -2, 0, 0, 0, 0]) == [(1, 4, True)]
    # |e| == T is above (T <= |e|)
    assert ev([0, 1.0, 0, 0, 0, 0]) == [(1, 4, True)]


def test_m_rule():
    # a dip of only 2 < m + 1 samples below T (2, 3) does not end the event; the spike at
    # 4 resets the count, and 5, 6, 7 end it at 7
    assert ev([0, 2, 0, 0, 2, 0, 0, 0, 0]) == [(1, 7, True)]
    # exactly m + 1 = 3 samples below (2, 3, 4) end it at 4; the spike at 5 has a
    # below-threshold predecessor (4), so a new event starts right away
    assert ev([0, 2, 0, 0, 0, 2, 0, 0, 0]) == [(1, 4, True), (5, 8, True)]
    # m = 0: one sample below ends the event
    assert ev([0, 2, 0, 2, 0], m=0) == [(1, 2, True), (3, 4, True)]
    # m = 25 (paper): 26 below-threshold samples are needed
    e = np.r_[0, 2, np.zeros(25), 2, np.zeros(26)]
    assert ev(e, m=25) == [(1, 53, True)]


def test_first_sample_and_series_starting_above():
    # sample 0 has no predecessor: it cannot start an event; nor can sample 1, whose
    # predecessor is not below T. The series' first event needs a drop and a rise.
    assert ev([2, 2, 0, 0, 0]) == []
    assert ev([2, 2, 0, 2, 0, 0, 0]) == [(3, 6, True)]


def test_burn_in():
    # burn_in = 3: the spike at 1 is ignored; sample 3 (first after burn-in) cannot start
    # an event but arms the detector (0 < T); the spike at 4 starts one, ending at 7
    e = [0, 5, 0, 0, 5, 0, 0, 0, 0]
    assert ev(e, burn_in=3) == [(4, 7, True)]
    # burn_in = 4: sample 4 is the first one seen, it has no known predecessor -> nothing
    assert ev(e, burn_in=4) == []
    # burn-in longer than the series
    assert ev(e, burn_in=100) == []


def test_nan():
    # a NaN never starts an event
    assert ev([0, nan, 0, 0, 0]) == []
    # a sample right after a NaN cannot start one either (its predecessor is unknown)
    assert ev([0, nan, 5, 0, 0, 0]) == []
    # a NaN never counts as below threshold: inside an event it interrupts the run that
    # ends it. Without the NaN the event would end at 4; with it, 4, 5, 6 end it at 6.
    assert ev([0, 5, 0, 0, 0, 0, 0]) == [(1, 4, True)]
    assert ev([0, 5, 0, nan, 0, 0, 0, 0]) == [(1, 6, True)]
    # an event running into NaN at the end of the series stays open
    assert ev([0, 5, 0, nan]) == [(1, 3, False)]


def test_open_event_at_end_of_series():
    # the event starting at 2 has only one below-threshold sample before the series ends
    assert ev([0, 0, 5, 0]) == [(2, 3, False)]
    # an event starting at the very last sample
    assert ev([0, 0, 0, 5]) == [(3, 3, False)]


def test_time_columns():
    e = np.array([0, 2, 0, 0, 0, 0.0])
    da = xr.DataArray(e, dims="time", coords={"time": 10 + 0.5 * np.arange(6)})
    t = online_events(da, 1.0, m=2, burn_in=0)
    assert t["t_start"].tolist() == [10.5] and t["t_end"].tolist() == [12.0]


def test_bad_input():
    with pytest.raises(ValueError, match="T_e"):
        online_events(np.zeros(4), 0.0)
    with pytest.raises(ValueError, match="T_e"):
        online_events(np.zeros(4), np.nan)
    with pytest.raises(TypeError, match="m"):
        online_events(np.zeros(4), 1.0, m=2.5)
    with pytest.raises(ValueError, match="burn_in"):
        online_events(np.zeros(4), 1.0, burn_in=-1)
    with pytest.raises(ValueError, match="nme.*infinite"):
        online_events(np.array([0, np.inf]), 1.0)


def random_nme(n, seed):
    """Heavy-tailed errors with bursts and 1 % NaN (single NaNs and gaps)."""
    rng = np.random.default_rng(seed)
    e = rng.standard_t(3, size=n) * 0.5
    bursts = rng.integers(0, n, size=n // 500)
    for b in bursts:
        e[b : b + rng.integers(5, 60)] *= 8
    e[rng.random(n) < 0.005] = np.nan
    for g in rng.integers(0, n, size=n // 2000):
        e[g : g + rng.integers(1, 40)] = np.nan
    return e


@pytest.mark.parametrize(("T", "m", "burn_in"), [(1.2, 25, 100), (1.0, 25, 100), (2.0, 25, 0), (3.0, 25, 100), (1.5, 0, 10), (4.0, 7, 1000)])
def test_streaming_equals_batch_on_1e5_samples(T, m, burn_in):
    e = random_nme(100_000, seed=int(T * 10) + m)
    batch = online_events(e, T, m=m, burn_in=burn_in)
    assert len(batch) > 50  # the case is not trivial
    det = StreamingDetector(T, m=m, burn_in=burn_in)
    seen_start, seen_end = [], []
    for t, x in enumerate(e):
        r = det.update(x)
        if r == "start":
            seen_start.append(t)
        elif r == "end":
            seen_end.append(t)
    stream = det.finish()
    assert stream["start"].tolist() == batch["start"].tolist()
    assert stream["end"].tolist() == batch["end"].tolist()
    assert stream["complete"].tolist() == batch["complete"].tolist()
    # the detector reported each transition at the sample it happened
    assert seen_start == batch["start"].tolist()
    assert seen_end == batch.loc[batch["complete"], "end"].tolist()


@pytest.mark.parametrize("seed", range(4))
def test_batch_against_definition(seed):
    # the plain-Python reference checks the paper's conditions on slices
    e = random_nme(6000, seed)
    for T, m, burn_in in [(1.0, 25, 100), (2.5, 3, 0), (0.3, 10, 50)]:
        got = ev(e, T, m, burn_in)
        assert got == ref_online(e, T, m, burn_in), (T, m, burn_in)


def test_streaming_memory_is_constant():
    det = StreamingDetector(1.0, m=2, burn_in=0, keep=False)
    for x in [0, 2, 0, 0, 0] * 1000:
        det.update(x)
    assert det.n_events == 1000 and det.events == []
    # an event open when finish() is called is reported open and the detector goes on
    det = StreamingDetector(1.0, m=2, burn_in=0)
    for x in [0, 2, 0]:
        det.update(x)
    assert det.finish()[["start", "end", "complete"]].values.tolist() == [[1, 2, False]]
    assert det.update(0) is None  # t = 3: two samples below
    assert det.update(0) == "end"  # t = 4: three (m + 1) below -> the event ends at 4
    assert det.finish()["complete"].tolist() == [True]
