"""Analysis of sec. III: matching, scans, aftershocks, rates, T_e^m, t_a, classes, netCDF."""
from __future__ import annotations

import argparse

import numpy as np
import pandas as pd
import pytest
import xarray as xr

from _events_helpers import ref_offline, ref_online, synthetic_dataset
import grandata.events as ev
from grandata.cli import events as _cli


def table(*pairs, T=None):
    t = pd.DataFrame({"start": [p[0] for p in pairs], "end": [p[1] for p in pairs]}, dtype=np.int64)
    if T is not None:
        t.attrs["T_e"] = T
    return t


# ------------------------------------------------------------------------------ matching


def test_matching_touching_nested_disjoint():
    a = table((0, 5), (10, 20), (30, 40))
    b = table((5, 7), (12, 15), (41, 50))
    # (0,5)-(5,7) touch at sample 5: they share it -> matched
    # (12,15) is nested in (10,20) -> matched
    # (30,40)-(41,50) are adjacent but share no sample -> not matched
    assert ev.overlaps(a, b).tolist() == [True, True, False]
    assert ev.overlaps(b, a).tolist() == [True, True, False]
    assert ev.match_events(a, b).values.tolist() == [[0, 0], [1, 1]]
    # one long event containing two short ones matches both; the first is the earliest
    big = table((0, 100))
    small = table((10, 20), (30, 40))
    assert ev.match_events(big, small).values.tolist() == [[0, 0], [0, 1]]
    assert ev.first_overlap(big, small).tolist() == [0]
    assert ev.first_overlap(small, big).tolist() == [0, 0]
    # empty tables
    assert ev.overlaps(table(), a).tolist() == []
    assert ev.overlaps(a, table()).tolist() == [False, False, False]


def test_matching_rejects_bad_tables():
    with pytest.raises(ValueError, match="b: events must be sorted"):
        ev.overlaps(table((0, 5)), table((10, 20), (0, 5)))
    with pytest.raises(ValueError, match="a: events must be sorted.*overlap"):
        ev.overlaps(table((0, 5), (3, 8)), table((0, 1)))
    with pytest.raises(ValueError, match="'end' < 'start'"):
        ev.overlaps(table((5, 0)), table((0, 1)))
    with pytest.raises(ValueError, match="missing column 'end'"):
        ev.overlaps(pd.DataFrame({"start": [1]}), table((0, 1)))


def test_cross_detection():
    tabs = {"v_x": table((0, 5), (10, 20)), "f_plr": table((3, 4)), "w2b0": table((0, 1), (15, 16), (50, 60))}
    x = ev.cross_detection(tabs)
    assert x.loc["v_x", "f_plr"] == 0.5  # (0,5) found, (10,20) not
    assert x.loc["w2b0", "v_x"] == pytest.approx(2 / 3)
    assert x.loc["f_plr", "w2b0"] == 0.0


# ----------------------------------------------------------- the hand-built scan (m = 2)
#
# index: 0  1  2  3  4  5  6  7  8  9 10 11  12 13 14 15 16  17 18 19 20 21
# e    : 0  4  2  2  2  4  0  0  0  0  0  0 1.5  0  0  0  0 1.5  0  0  0  0
#
# T = 1: events [1, 8] (6, 7, 8 are the m + 1 below), [12, 15], [17, 20]   -> 3 events
# T = 3: 1 starts [1, 4] (2, 3, 4 are < 3), 5 starts again [5, 8]           -> 2 events
# so T_e^c = 1 on the grid (1, 3), and at T = 3 the main event splits into two: an
# "aftershock" [5, 8] that lies inside the T_e^c event [1, 8].
E = np.array([0, 4, 2, 2, 2, 4, 0, 0, 0, 0, 0, 0, 1.5, 0, 0, 0, 0, 1.5, 0, 0, 0, 0], float)
GRID = np.array([1.0, 3.0])
# slips: A = [0, 3] (starts 1 sample before the online detection, i.e. late warning),
#        B = [14, 16] (the online event [12, 15] starts 2 samples earlier: early warning)
SLIPS = table((0, 3), (14, 16))


def hand_scan():
    return ev.scan_thresholds(E, GRID, m=2, burn_in=0)


def test_scan_counts_and_Te_c():
    sc = hand_scan()
    assert sc.counts.tolist() == [3, 2]
    assert sc.Te_c == 1.0 and sc.k_c == 0
    assert sc.events_at(0)[["start", "end"]].values.tolist() == [[1, 8], [12, 15], [17, 20]]
    assert sc.events_at(1)[["start", "end"]].values.tolist() == [[1, 4], [5, 8]]
    assert sc.table()["Te_index"].tolist() == [0, 0, 0, 1, 1]
    # ties: the smallest threshold with the most events
    assert ev.critical_threshold(np.array([0.5, 1.0, 3.0]), np.array([3, 3, 2])) == (0, 0.5)


def test_aftershock_adjustment():
    sc = hand_scan()
    # T = 1 (= T_e^c): each event is its own group -> 3. T = 3: [1,4] and [5,8] both fall
    # in the T_e^c event [1,8] -> counted once -> 1.
    assert ev.aftershock_adjusted_counts(sc).tolist() == [3.0, 1.0]
    # below T_e^c the adjustment is undefined: NaN
    sc2 = ev.scan_thresholds(E, np.array([0.5, 1.0, 3.0]), m=2, burn_in=0)
    base = ev.online_events(E, 1.0, m=2, burn_in=0)
    adj = ev.aftershock_adjusted_counts(sc2, base)
    assert np.isnan(adj[0]) and adj[1:].tolist() == [3.0, 1.0]


def test_rates():
    r = ev.detection_rates(hand_scan(), SLIPS)
    # T = 1: A matched by [1,8], B by [12,15] -> r_tp = 1; [17,20] matches no slip -> r_fp = 1/3
    # T = 3: A matched by [1,4]; B by nothing -> r_tp = 1/2; [5,8] matches no slip -> r_fp = 1/2;
    #        adjusted: [1,4] and [5,8] form one group (inside [1,8]) that matches A -> 0/1
    assert r["r_tp"].tolist() == [1.0, 0.5]
    assert r["r_fp"].tolist() == pytest.approx([1 / 3, 1 / 2])
    assert r["r_fp_adj"].tolist() == pytest.approx([1 / 3, 0.0])
    assert r["count_adj"].tolist() == [3.0, 1.0]
    # no events at a threshold: r_fp is 0/0 -> NaN; no slips: r_tp NaN
    r2 = ev.detection_rates(ev.scan_thresholds(E, [1.0, 10.0], m=2, burn_in=0), table())
    assert np.isnan(r2["r_tp"]).all() and np.isnan(r2["r_fp"].iloc[1])


def test_Te_m_and_peak():
    sc = hand_scan()
    base = sc.critical_events()
    # [1,8] is still detected at T = 3 (its peak is 4); [12,15] and [17,20] only at T = 1
    assert ev.max_detection_threshold(base, sc).tolist() == [3.0, 1.0, 1.0]
    # slips: A is detected up to 3, B up to 1; an event matched nowhere -> NaN
    assert ev.max_detection_threshold(SLIPS, sc).tolist() == [3.0, 1.0]
    assert np.isnan(ev.max_detection_threshold(table((100, 200)), sc)).all()


def test_advance_notice_sign_convention():
    sc = hand_scan()
    ta = ev.advance_notice(sc, SLIPS)
    # t_a = t0_offline - t0_online. A: 0 - 1 = -1 (detected one sample late) at both T.
    # B: 14 - 12 = +2 at T = 1 (early warning); not detected at T = 3 -> NaN.
    assert ta[0].tolist() == [-1.0, -1.0]
    assert ta[1, 0] == 2.0 and np.isnan(ta[1, 1])
    assert ev.median_advance_notice(ta).tolist() == [0.5, -1.0]
    # r_a: slips detected with t_a > 0, over all slips
    assert ev.advance_ratio(ta).tolist() == [0.5, 0.0]
    # |v_x| at detection: v_x = 1e-4 * t, detection at 1 (A) and 12 (B)
    vx = ev.velocity_at_detection(sc, SLIPS, -1e-4 * np.arange(E.size))
    assert vx[:, 0] == pytest.approx([1e-4, 1.2e-3]) and np.isnan(vx[1, 1])


def test_classes():
    slips = table((10, 20))
    vx = table((12, 14), (40, 45))
    fplr = table((11, 13), (41, 44), (60, 62))
    w2 = table((9, 12), (39, 41), (61, 61), (80, 85))
    micro = ev.micro_slips(vx, slips)  # (40,45): a v_x event matching no slip
    local = ev.local_changes(w2, fplr)  # (80,85): a w2b0 event matching no f_plr event
    assert micro.values.tolist() == [[40, 45]]
    assert local.values.tolist() == [[80, 85]]
    # (9,12) overlaps the slip; (39,41) the micro-slip; (61,61) matches f_plr's (60,62),
    # so it is no local change, and no slip or micro-slip either -> other
    assert ev.classify_events(w2, slips, micro, local).tolist() == ["slip", "micro-slip", "other", "local change"]
    assert ev.classify_events(fplr, slips, micro, local).tolist() == ["slip", "micro-slip", "other"]


# ------------------------------------------------------------------ scan vs definition


def test_scan_against_definition():
    rng = np.random.default_rng(5)
    e = rng.standard_t(3, size=4000) * 0.3
    e[rng.random(e.size) < 0.01] = np.nan
    grid = np.geomspace(0.05, 5.0, 15)
    sc = ev.scan_thresholds(e, grid, m=25, burn_in=100)
    for k, T in enumerate(grid):
        want = ref_online(e, T, m=25, burn_in=100)
        got = sc.events_at(k)
        assert list(zip(got["start"], got["end"], got["complete"])) == want


def test_scan_equals_batch_at_every_threshold():
    # the scan filters the exceedances of one threshold to get the next one's; each of its
    # tables must equal the single-threshold detector's (itself checked against the
    # streaming detector and the definition in test_online_detector.py)
    rng = np.random.default_rng(11)
    e = rng.standard_t(3, size=100_000) * 0.3
    for b in rng.integers(0, e.size, size=300):
        e[b : b + 30] *= 10
    e[rng.random(e.size) < 0.003] = np.nan
    grid = ev.threshold_grid(e, num=60, burn_in=100)
    sc = ev.scan_thresholds(e, grid, m=25, burn_in=100)
    assert sc.counts.max() > 100
    for k, T in enumerate(grid):
        want = ev.online_events(e, T, m=25, burn_in=100)
        got = sc.events_at(k)
        np.testing.assert_array_equal(got[["start", "end", "complete"]].to_numpy(), want[["start", "end", "complete"]].to_numpy())


def test_threshold_grid():
    e = np.r_[np.full(100, 50.0), np.linspace(0.1, 2.0, 1000)]
    g = ev.threshold_grid(e, num=200, burn_in=100)
    assert g.size == 200 and (np.diff(g) > 0).all()
    assert g[-1] == pytest.approx(2.0) and g[0] == pytest.approx(np.quantile(np.linspace(0.1, 2, 1000), 0.25))
    with pytest.raises(ValueError, match="no finite"):
        ev.threshold_grid(np.full(10, np.nan))
    with pytest.raises(ValueError, match="strictly increasing"):
        ev.scan_thresholds(e, [1.0, 0.5])


# ------------------------------------------------------------------ the whole analysis


@pytest.fixture(scope="module")
def ds():
    return synthetic_dataset()


@pytest.fixture(scope="module")
def result(ds):
    return ev.analyze(ds)


def test_analyze_against_references(ds, result):
    # offline slips against the plain-Python rule
    want = ref_offline(ds["v_x"].values)
    assert list(zip(result.slips["start"], result.slips["end"], result.slips["complete"])) == want
    # counts at a few grid thresholds against the definition
    for k in ("v_x", "uc_w2b0"):
        sc = result.scans[k]
        e = ds[f"nme_{k}"].values
        for i in (0, sc.k_c, 150, 199):
            assert sc.counts[i] == len(ref_online(e, sc.thresholds[i], 25, 100))
    # displacement from wall_x, by hand
    sl = result.slips
    x = ds["wall_x"].values
    assert sl["displacement"].tolist() == pytest.approx((x[sl["end"]] - x[sl["start"]]).tolist())
    # the baseline events are the scan's events at T_e^c
    for k in result.keys:
        ev_k = result.events[k]
        sc = result.scans[k]
        assert ev_k[["start", "end"]].values.tolist() == sc.critical_events()[["start", "end"]].values.tolist()
        # the v_x classes are slip / micro-slip only, by definition
    assert set(result.events["v_x"]["class"]) <= {"slip", "micro-slip"}


def test_adjusted_counts_and_rates_brute_force(result):
    # sec. III.A-B by brute force on the synthetic run: for each T >= T_e^c, count the T_e^c
    # events overlapped by some event at T, and the false-positive groups, with Python loops
    sl = list(zip(result.slips["start"], result.slips["end"]))

    def hit(a, b):
        return a[0] <= b[1] and b[0] <= a[1]

    for k in ("v_x", "w2b0"):
        sc, r = result.scans[k], result.rates[k]
        base = list(zip(sc.critical_events()["start"], sc.critical_events()["end"]))
        assert np.array_equal(ev.aftershock_adjusted_counts(sc), r["count_adj"].to_numpy(), equal_nan=True)
        for i in range(sc.k_c, sc.thresholds.size, 7):
            evs = list(zip(sc.events_at(i)["start"], sc.events_at(i)["end"]))
            groups = {}
            for e in evs:
                owner = next((j for j, b in enumerate(base) if hit(e, b)), None)
                groups.setdefault(owner if owner is not None else ("orphan", e), []).append(e)
            assert r["count_adj"].iloc[i] == len(groups)
            false = sum(not any(hit(e, s) for e in g for s in sl) for g in groups.values())
            assert r["r_fp_adj"].iloc[i] == pytest.approx(false / len(groups))
            assert r["r_fp"].iloc[i] == pytest.approx(sum(not any(hit(e, s) for s in sl) for e in evs) / len(evs))
            assert r["r_tp"].iloc[i] == pytest.approx(sum(any(hit(e, s) for e in evs) for s in sl) / len(sl))


def test_te_c_found_per_path(ds, result):
    # the two paths live on different scales: their T_e^c differ by the NME scale (50x)
    assert result.Te_c["v_x", "uc"] / result.Te_c["v_x", "dlm"] == pytest.approx(50, rel=0.05)
    # the paper's thresholds apply to the discount path only
    with pytest.raises(ValueError, match="statsmodels path"):
        ev.analyze(ds, ["uc_v_x"], Te_c="paper")
    with pytest.raises(ValueError, match="unknown NME key"):
        ev.analyze(ds, ["v_x"], Te_c={"v_X": 0.1})
    r = ev.analyze(ds, ["v_x", "f_plr", "w2b0"], Te_c="paper")
    assert r.Te_c == {("v_x", "dlm"): 0.1, ("f_plr", "dlm"): 0.1, ("w2b0", "dlm"): 0.4}  # keyed by (measure, path)
    assert r.events["w2b0"].attrs["T_e"] == 0.4


def test_grids_per_path_and_edge_warning(ds):
    grids = {"dlm": {"start": 0.01, "stop": 3.0, "num": 40}, "uc_v_x": [1.0, 2.0, 4.0, 8.0]}
    r = ev.analyze(ds, ["v_x", "uc_v_x", "uc_f_plr"], T_e=grids)
    np.testing.assert_allclose(r.scans["v_x"].thresholds, np.geomspace(0.01, 3.0, 40))
    assert r.scans["uc_v_x"].thresholds.tolist() == [1.0, 2.0, 4.0, 8.0]
    assert r.scans["uc_f_plr"].thresholds.size == 200  # not listed: the auto grid
    # one discount-path grid forced on the statsmodels path: the unit-variance NME exceeds
    # every threshold of it so often that all events merge into one; the flat count's
    # first maximum is the grid's lowest value -> warned
    with pytest.warns(RuntimeWarning, match="nme_uc_v_x.*outside"):
        ev.analyze(ds, ["uc_v_x"], T_e=np.linspace(0.01, 0.5, 30))


def test_dataset_round_trip(ds, result, tmp_path):
    # schema 2.0: one group <path>/<measure> per key, names without the key (layout change)
    out = result.to_datatree(ds)
    for node in out.subtree:
        for name, var in node.to_dataset(inherit=False).variables.items():
            assert "units" in var.attrs and "long_name" in var.attrs, (node.path, name)
    assert {"nme", "count", "Te_c", "event_start", "scan_Te_index", "slip_ta"} <= set(out["uc/v_x"].ds.variables)
    path = tmp_path / "events.nc"
    out.to_netcdf(path)
    with xr.open_datatree(path) as back:
        back = back.load()
    again = ev.EventAnalysis.from_datatree(back)
    pd.testing.assert_frame_equal(again.summary(), result.summary())
    for k in result.keys:
        pd.testing.assert_frame_equal(again.rates[k], result.rates[k])
        pd.testing.assert_frame_equal(
            again.events[k].drop(columns=["t_start", "t_end"]), result.events[k].drop(columns=["t_start", "t_end"]),
            check_dtype=False,
        )
        np.testing.assert_array_equal(again.slip_ta[k], result.slip_ta[k])
    # re-analysing EVENTS.nc replaces the old analysis instead of clashing with it
    out2 = ev.analyze(back, ["v_x"]).to_datatree(back)
    assert "count" not in out2["uc/v_x"].ds and "count" in out2["dlm/v_x"].ds
    assert "nme" in out2["uc/v_x"].ds  # the NME outputs stay


def test_cli(ds, tmp_path, capsys):
    src = tmp_path / "nme.nc"
    ds.to_netcdf(src)
    dst = tmp_path / "events.nc"
    parser = argparse.ArgumentParser()
    _cli.add_arguments(parser)
    scene = tmp_path / "scene.toml"
    scene.write_text('[events]\nm = 20\nT_e = {start = 0.01, stop = 3.0, num = 50}\nkeys = ["v_x", "w2b0"]\n')
    rc = _cli.run(parser.parse_args([str(src), "-o", str(dst), "--scene", str(scene), "--burn-in", "50"]))
    assert rc == 0 and dst.exists()
    with xr.open_datatree(dst) as out:
        assert out.attrs["events_m"] == 20 and out.attrs["events_burn_in"] == 50
        assert out["dlm/v_x"].sizes["Te"] == 50 and "count" not in out["dlm/f_plr"].ds
        assert "grandata events" in out.attrs["history"]
        assert out.attrs["grandata_schema"] == "grandata-events 2.0"
    assert "offline slips" in capsys.readouterr().out
    # never the input, never silently over an existing file, clear errors
    assert _cli.run(parser.parse_args([str(src), "-o", str(src)])) == 1
    assert _cli.run(parser.parse_args([str(src), "-o", str(dst)])) == 1
    assert _cli.run(parser.parse_args([str(src), "-o", str(tmp_path / "x.nc"), "--keys", "nope"])) == 1
    err = capsys.readouterr().err
    assert "must not be the input" in err and "exists" in err and "nme_nope" in err


def test_m_and_window_in_periods_of_the_stick_oscillation():
    """m = "period", window = "periods": one and two periods of v_x's oscillation."""
    import math

    from grandata.events import EventParams
    from grandata.models import dominant_frequency

    t = np.arange(20_000)
    rng = np.random.default_rng(3)
    v_x = 2e-4 * np.sin(0.2 * t) + 2e-5 * rng.standard_normal(t.size)
    p = EventParams.from_mapping({"m": "period", "window": "periods"})
    assert p.needs_period
    r = p.resolve(v_x)
    period = 2 * math.pi / dominant_frequency(v_x).omega  # ~31.4 outputs
    assert abs(period - 2 * math.pi / 0.2) < 1.0
    assert (r.m, r.window) == (round(period), round(2 * period))
    assert not r.needs_period and r.resolve(v_x) is r
    assert EventParams().resolve(v_x) == EventParams()  # the paper's 25 / 50 stay
    with pytest.raises(ValueError, match=r'\[events\] m: must be an integer >= 0 or "period"'):
        EventParams.from_mapping({"m": "periods"})
    with pytest.raises(ValueError, match='window: must be an integer >= 0 or "periods"'):
        EventParams.from_mapping({"window": "period"})


def test_analyze_resolves_periods_and_records_the_numbers():
    from grandata.events import EventParams

    ds = synthetic_dataset()
    an = ev.analyze(ds, params=EventParams(m="period", window="periods"))
    want = EventParams(m="period", window="periods").resolve(ds["v_x"].values)
    assert int(an.params["m"]) == want.m and int(an.params["window"]) == want.window
    assert an.params["m"] != "period"
