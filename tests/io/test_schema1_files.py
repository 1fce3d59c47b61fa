"""Files of schema 1.x (flat names) are still read, through :func:`grandata.naming.to_tree`.

``tests/data/schema1/nme.nc`` and ``events.nc`` were written by grandata at main before the
2.0 layout (``grandata models measures.nc -o nme.nc --only v_x,w2b0`` on 660 frames of the
demo run, 11000..11660; the events file from an NME of ``w2b0`` on the ``uc`` path only,
``grandata events --burn-in 50 -m 10``, to keep it small). The numbers below were printed by
main's own readers (``grandata.io.load_dataset`` and ``EventAnalysis.from_dataset``) on
these files and are compared here with what the 2.0 readers give.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from grandata import naming
from grandata.events import EventAnalysis
from grandata.io import open_events, open_nme

DATA = Path(__file__).resolve().parents[1] / "data" / "schema1"


def test_a_1x_nme_file_reads_as_the_2_0_tree() -> None:
    t = open_nme(DATA / "nme.nc")
    assert t.attrs["grandata_schema"] == "grandata-nme 2.0"
    assert naming.outputs(t) == [("v_x", "dlm"), ("v_x", "uc"), ("w2b0", "dlm"), ("w2b0", "uc")]
    # main: ds["nme_v_x"].values[[100, 300, 659]] and the others, as printed by main
    want = {("dlm/v_x", "nme"): [-0.00016903883707305222, -0.0057947192511086446, -0.006315946715716685],
            ("dlm/v_x", "f"): [0.0005868603417859108, 0.0032748494394009846, 0.0002729893381471759],
            ("uc/v_x", "nme"): [0.36639678358757954, -2.262869132128724, -1.678417882750641],
            ("uc/w2b0", "f"): [-6.307828540140058, -6.493868852818354, -6.427168782779175],
            ("dlm/w2b0", "q"): [0.0001438539361679003, 4.9059237845961045e-05, 2.255257651065483e-05],
            ("dlm/w2b0", "reinit"): [0, 0, 0]}
    for (g, q), v in want.items():
        assert t[g][q].values[[100, 300, 659]].tolist() == v, (g, q)
    # each output keeps its own units (per-measure units without one variable per name)
    assert t["dlm/v_x"]["f"].attrs["grandata_unit"] == "d tau_c-1"
    assert t["dlm/w2b0"]["q"].attrs["grandata_unit"] == "m2 d2 tau_c-4"
    # the model's attributes moved from every variable to the group
    assert t["dlm/v_x"].attrs["omega"] == 0.28559933214452665 and "omega" not in t["dlm/v_x"]["nme"].attrs
    assert t["dlm/w2b0"].attrs["omega"] == 0.8567979964335799
    assert t["uc/w2b0"].attrs["path"] == "uc" and t["uc/w2b0"].attrs["measure"] == "w2b0"
    assert t["stick_start"].values.tolist() == [313, 609] and t["stick_end"].values.tolist() == [519, 660]


def test_a_1x_events_file_reads_as_the_2_0_tree() -> None:
    t = open_events(DATA / "events.nc")
    assert t.attrs["grandata_schema"] == "grandata-events 2.0" and "events_keys" not in t.attrs
    an = EventAnalysis.from_datatree(t)
    assert an.keys == [("w2b0", "uc")]
    k = an.keys[0]
    # main: EventAnalysis.from_dataset(load_dataset(...)), as printed by main
    assert an.Te_c[k] == 1.0628739063554602
    assert an.slips[["start", "end"]].values.tolist() == [[0, 67], [68, 312], [519, 608]]
    assert an.events[k][["start", "end", "slip", "class"]].values.tolist() == [
        [51, 71, 0, "slip"], [103, 152, 1, "slip"], [157, 191, 1, "slip"], [194, 205, 1, "slip"],
        [209, 230, 1, "slip"], [270, 306, 1, "slip"], [329, 361, -1, "other"], [399, 414, -1, "other"],
        [433, 448, -1, "other"], [453, 476, -1, "other"], [479, 509, -1, "other"], [511, 585, 2, "slip"],
        [590, 608, 2, "slip"], [619, 634, -1, "other"], [656, 659, -1, "other"]]
    r = an.rates[k]
    assert r.index[[0, 50, 199]].tolist() == [0.2004323467161802, 0.5116796102620745, 8.355037530454128]
    assert r["count"].iloc[[0, 50, 199]].tolist() == [1, 6, 1]
    assert r["r_fp"].iloc[[0, 50, 199]].tolist() == [0.0, 0.5, 0.0]
    assert an.scans[k].counts[[0, 50, 199]].tolist() == [1, 6, 1]
    assert an.slip_ta[k][:, 60].tolist() == [-55.0, 13.0, 94.0]
    s = an.summary().loc["uc_w2b0"]
    assert (s["n_events"], s["n_slips"], s["r_tp"], s["ta_median"]) == (15, 3, 1.0, 8.0)
    assert s["r_fp"] == 0.4666666666666667 and s["r_a"] == 0.6666666666666666
    assert (an.params["v_l"], an.params["m"], an.params["burn_in"]) == (0.002, 10, 50)
    # the 1.x names went into the group, without the key
    g = t["uc/w2b0"]
    assert {"nme", "f", "q", "count", "Te_c", "event_start", "event_slip_index", "scan_Te_index",
            "slip_ta"} <= set(g.ds.variables)
    assert g.sizes["Te"] == 200 and g.sizes["event"] == 15


def test_a_1x_events_file_is_valid_and_reanalysed_into_2_0(tmp_path) -> None:
    from grandata.cli import main
    from grandata.events.analysis import analyze_file

    assert main(["validate", str(DATA / "events.nc"), "-q"]) == 0
    assert main(["validate", str(DATA / "nme.nc"), "-q"]) == 0
    an = analyze_file(DATA / "nme.nc", tmp_path / "events.nc")
    assert main(["validate", str(tmp_path / "events.nc"), "-q"]) == 0
    back = EventAnalysis.from_datatree(open_events(tmp_path / "events.nc"))
    assert back.keys == an.keys == naming.outputs(open_nme(DATA / "nme.nc"))
    for k in an.keys:
        assert back.Te_c[k] == an.Te_c[k]
        np.testing.assert_array_equal(back.rates[k].to_numpy(), an.rates[k].to_numpy())


@pytest.mark.parametrize("what", ["nme", "events"])
def test_the_committed_files_are_small(what) -> None:
    assert (DATA / f"{what}.nc").stat().st_size < 300_000
