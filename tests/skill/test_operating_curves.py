"""Operating curves of grandata.skill: the leader attribution and the authors' end rule on a
hand-made case, the paper rule against grandata.events' own rates, and the CLI end to end."""
from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from grandata.events import advance_notice, detection_rates, scan_thresholds
from grandata.skill import authors_end, matched_points, operating_curves

M = 5


def hand_case():
    """|e| = 1 at 100..120 (one event: paper end 120 + M + 1 = 126, authors' end 121),
    at 205..207 (end 213) and at 250..252 (end 258, no slip). Slips: A = [105, 115]
    (t_a = +5), B = [124, 140] (overlapped only by the first event under the paper's end:
    a follower), C = [200, 220] (t_a = -5), D = [300, 310] (missed)."""
    e = np.zeros(400)
    e[100:121] = 1.0
    e[205:208] = 1.0
    e[250:253] = 1.0
    slips = pd.DataFrame({"start": [105, 124, 200, 300], "end": [115, 140, 220, 310]})
    scan = scan_thresholds(e, T_e=np.array([0.5, 2.0]), m=M, burn_in=0)
    return e, slips, scan


def test_the_scan_is_what_the_hand_case_says():
    _, _, scan = hand_case()
    ev = scan.events_at(0)
    assert ev[["start", "end"]].values.tolist() == [[100, 126], [205, 213], [250, 258]]
    assert scan.counts.tolist() == [3, 0]
    assert authors_end(scan).end.tolist() == [121, 208, 253]


def test_leader_and_follower_by_hand():
    _, slips, scan = hand_case()
    cv = operating_curves(scan, slips, attribution="leader", end_rule="paper").iloc[0]
    assert cv["r_tp"] == 2 / 4  # A and C; B is a follower of A's event
    assert cv["follower_share"] == 1 / 3 and cv["n_followers"] == 1
    assert cv["r_fp"] == 1 / 3  # the event at 250
    assert cv["r_fp_authors"] == 1 - 2 / 3
    assert cv["ta_median"] == 0.0  # t_a = +5 (A), -5 (C)
    assert (cv["ta_q25"], cv["ta_q75"]) == (-2.5, 2.5)
    assert cv["r_a"] == 1 / 4
    pp = operating_curves(scan, slips, attribution="paper", end_rule="paper").iloc[0]
    assert pp["r_tp"] == 3 / 4
    assert pp["follower_share"] == 1 / 3
    assert pp["r_fp_authors"] == 0.0
    assert pp["ta_median"] == 5.0  # +5, +24 (B from the event at 100), -5
    assert pp["r_a"] == 2 / 4
    au = operating_curves(scan, slips, attribution="paper", end_rule="authors").iloc[0]
    assert au["r_tp"] == 2 / 4 and au["follower_share"] == 0.0  # the event ends at 121 < 124
    empty = operating_curves(scan, slips).iloc[1]
    assert empty["r_tp"] == 0 and np.isnan(empty["r_fp"]) and np.isnan(empty["ta_median"])


def test_paper_attribution_agrees_with_the_events_stage():
    """attribution='paper' is the paper's rule as grandata.events computes it."""
    rng = np.random.default_rng(3)
    e = np.abs(rng.standard_t(3, size=6000))
    starts = np.arange(300, 5800, 400) + rng.integers(-50, 50, 14)
    slips = pd.DataFrame({"start": starts, "end": starts + rng.integers(5, 120, 14)})
    scan = scan_thresholds(e, m=M, burn_in=50)
    cv = operating_curves(scan, slips, attribution="paper")
    ref = detection_rates(scan, slips)
    np.testing.assert_allclose(cv["r_tp"], ref["r_tp"])
    np.testing.assert_allclose(cv["r_fp"], ref["r_fp"], equal_nan=True)
    ta = advance_notice(scan, slips)
    with np.errstate(all="ignore"):
        med = np.array([np.median(c[np.isfinite(c)]) if np.isfinite(c).any() else np.nan for c in ta.T])
    np.testing.assert_allclose(cv["ta_median"], med, equal_nan=True)
    lead = operating_curves(scan, slips, attribution="leader")
    assert np.all(lead["r_tp"] <= cv["r_tp"] + 1e-15)
    assert np.all((lead["n_credited"] + lead["n_followers"]) == cv["n_credited"])


def test_matched_points():
    cv = pd.DataFrame({"r_tp": [1.0, 0.97, 0.95, 0.8, 0.5], "r_fp": [0.9, 0.7, 0.55, 0.5, 0.2]})
    tau = np.array([0.5, 0.3, 0.12, 0.1, 0.01])
    np.testing.assert_array_equal(matched_points(cv, 1, tau), [1, 3, 2, 3])
    np.testing.assert_array_equal(matched_points(cv, 0, tau, r_tp_target=1.5, tau_target=0.0), [0, 3, -1, -1])


def test_grandata_skill_on_an_events_file(tmp_path):
    """The CLI on a real events file: writes SKILL.nc that validates, with labelled dims,
    refuses to overwrite, and fails in one line on a file of another stage."""
    import xarray as xr

    from _events_helpers import synthetic_dataset
    from grandata.cli import main
    from grandata.skill import check_skill

    nme = tmp_path / "nme.nc"
    synthetic_dataset(n=6000, n_slips=6).to_netcdf(nme)
    ev = tmp_path / "events.nc"
    assert main(["events", str(nme), "-o", str(ev), "-q"]) == 0
    out = tmp_path / "skill.nc"
    assert main(["skill", str(ev), "-o", str(out), "-q", "--n-boot", "100", "--horizons", "10,20"]) == 0
    sk = xr.open_dataset(out)
    check_skill(sk)
    for d in ("measure", "path", "horizon", "score", "attribution", "end_rule", "operating_point"):
        assert d in sk.dims
    assert set(sk["score"].values) == {"renewal", "renewal_loo", "abs_v_x", "random"}
    a = sk["area_skill"].values
    assert np.all((a >= 0) & (a <= 1) | np.isnan(a))
    assert main(["validate", str(out), "-q"]) == 0
    assert main(["skill", str(ev), "-o", str(out), "-q"]) == 1  # exists
    assert main(["skill", str(nme), "-o", str(tmp_path / "x.nc"), "-q"]) == 1  # not an events file


def test_check_skill_names_the_fault(tmp_path):
    """A SKILL file with a broken variable is refused, naming it; so is a file that is not one."""
    import xarray as xr

    from _events_helpers import synthetic_dataset
    import grandata.events as ev
    from grandata.schema import SchemaError
    from grandata.skill import check_skill, skill_dataset

    ds = synthetic_dataset(n=6000, n_slips=6)
    sk = skill_dataset(ev.analyze(ds, ["v_x", "f_plr"]).to_datatree(ds), n_boot=50, horizons=(10,))
    check_skill(sk)
    bad = sk.copy()
    bad["area_skill_low"] = sk["area_skill_low"].copy(data=sk["area_skill_high"].values)
    bad["area_skill_high"] = sk["area_skill_high"].copy(data=sk["area_skill_low"].values)
    with pytest.raises(SchemaError, match="confidence interval"):
        check_skill(bad)
    bad = sk.copy()
    del bad["r_tp"].attrs["units"]
    with pytest.raises(SchemaError, match="units"):
        check_skill(bad)
    bad = sk.copy()
    bad["r_fp"] = sk["r_fp"].copy(data=sk["r_fp"].values * 3 + 0.5)
    with pytest.raises(SchemaError, match="outside"):
        check_skill(bad)
    with pytest.raises(SchemaError, match="not a skill file"):
        check_skill(xr.Dataset())


def test_report_headline_rows_and_r_fp_definition():
    """The headline table gains the matched-point rows; the authors' r_fp moves the
    r_fp = 0.5 point to the grid index the authors' curve says."""
    from _events_helpers import synthetic_dataset
    import grandata.events as ev
    from grandata.report.build import headline_table
    from grandata.skill import skill_dataset

    ds = synthetic_dataset(n=6000, n_slips=6)
    an = ev.analyze(ds, ["v_x", "f_plr", "uc_v_x"])
    sk = skill_dataset(an, n_boot=50, horizons=(10, 20))
    head = headline_table(an, ds, sk)
    rows = [r for r in head.index if "leader-credited" in r]
    assert len(rows) == 4 and any("follower share" in r for r in head.index)
    assert "area skill" in head.index[-1] or any("area skill" in r for r in head.index)
    sa = skill_dataset(an, n_boot=50, horizons=(10,), r_fp_definition="authors")
    for m, p in (("v_x", "dlm"), ("f_plr", "dlm"), ("v_x", "uc")):
        q = sa.sel(measure=m, path=p, attribution="leader", end_rule="paper")
        k = int(q["point_te_index"].sel(operating_point="r_fp_0.5"))
        r = q["r_fp_authors"].values
        expect = int(np.flatnonzero(r <= 0.5)[0]) if (r <= 0.5).any() else -1
        assert k == expect
    with pytest.raises(ValueError, match="r_fp_definition"):
        skill_dataset(an, r_fp_definition="x")
