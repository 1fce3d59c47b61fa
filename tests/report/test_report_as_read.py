"""The report's figures and tables as a reader sees them (issue 15's list).

* fig. 1a: the caption says log scale, and the colour bar is logarithmic;
* figs. 3b and 5: no two tick labels of an inset overlap (measured on the drawn figure);
* figs. 1b and 2 say that they show the first 10,000 outputs;
* tables: human headers (no raw keys such as ``lb_stat``), the index name in the header row
  (no stray row of its own), no citation of DESIGN.md (the package does not ship it);
* all of it checked in the page headless Chromium renders.
"""
from __future__ import annotations

import itertools
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import numpy as np
import pandas as pd
import pytest
from matplotlib.colors import LogNorm

import grandata.events as ev
from _events_helpers import TE_C, synthetic_dataset, tiny_run
from grandata.report import figures as F
from grandata.report.browser import check_report, find_chromium, page_facts
from grandata.report.html import _table_html


@pytest.fixture(scope="module")
def analysis():
    # slips at 5-digit sample indices with the next slip close by (insets drawn): the case
    # whose inset labels ran together ("1138011400...") before
    return ev.analyze(synthetic_dataset(n=30000, n_slips=14, seed=3), Te_c=TE_C)


def test_fig1a_colour_bar_is_logarithmic() -> None:
    fig = F.fig1a_snapshot(tiny_run(), frame=0)
    colls = [c for ax in fig.axes for c in ax.collections if c.get_array() is not None]
    assert colls and isinstance(colls[0].norm, LogNorm)
    cbar_ax = fig.axes[-1]
    assert cbar_ax.get_yscale() == "log"
    assert "log" in cbar_ax.get_ylabel()


def _overlaps(labels, gap: float = 3.0) -> list[tuple[str, str]]:
    """Pairs of tick labels closer than ``gap`` pixels (touching labels read as one number:
    "1138011400" was the old fig. 3b)."""
    boxes = [(t.get_text(), t.get_window_extent().expanded(1.0, 1.0).padded(gap / 2))
             for t in labels if t.get_visible() and t.get_text()]
    return [(a, b) for (a, ba), (b, bb) in itertools.combinations(boxes, 2) if ba.overlaps(bb)]


@pytest.mark.parametrize("make", [F.fig3_vx_samples, F.fig5_w2b0_samples,
                                  F.fig6_detection_examples])
def test_inset_tick_labels_do_not_overlap(analysis, make) -> None:
    fig = make(analysis)
    fig.set_dpi(110)  # the report's dpi
    fig.canvas.draw()
    insets = [c for ax in fig.axes for c in ax.child_axes]
    assert insets, "no inset drawn"
    bad = []
    for ins in insets:
        for axis in (ins.xaxis, ins.yaxis):
            bad += _overlaps(axis.get_ticklabels())
    assert bad == [], bad


def test_figs_1b_and_2_say_they_show_the_first_outputs(analysis) -> None:
    t1 = F.fig1b_wall_position(analysis, n=1000).axes[0].get_title()
    assert "first 1,000 of 30,000 outputs" in t1
    t2 = F.fig2_measures(analysis, n=1000)._suptitle.get_text()
    assert "first 1,000 of 30,000 outputs" in t2
    assert "all 30,000 outputs" in F.fig1b_wall_position(analysis, n=50_000).axes[0].get_title()


def test_tables_have_human_headers_and_one_header_row() -> None:
    df = pd.DataFrame({"lb_stat": [1.0], "sw_pvalue": [0.5], "r_fp_adj": [0.1]},
                      index=pd.Index(["nme_v_x"], name="NME"))
    facts = page_facts(_table_html("Diagnostics", df))
    (table,) = facts["tables"]
    assert table["header_rows"] == 1
    assert table["headers"] == ["NME", "Ljung-Box Q", "Shapiro-Wilk p", "adjusted r_fp"]


@pytest.mark.skipif(find_chromium() is None,
                    reason="chromium not installed (Debian package; .ci/run installs it)")
def test_the_rendered_report(short_demo: Path, tmp_path: Path) -> None:
    html = short_demo / "report" / "report.html"
    res = check_report(html, tmp_path / "shot.png")
    assert res["loaded"] == res["total"] >= 10, res
    caps = {c.split(":")[0]: c for c in res["captions"]}
    assert "log colour scale" in caps["Fig. 1a"]
    assert "first 10,000 outputs" in caps["Fig. 1b"]
    assert "first 10,000 outputs" in caps["Fig. 2"]
    assert "DESIGN.md" not in res["dom"]
    raw = {"lb_stat", "lb_pvalue", "sw_stat", "sw_pvalue", "ta_median", "r_fp_adj", "n_events"}
    assert res["tables"], "no table rendered"
    for t in res["tables"]:
        assert t["header_rows"] == 1, t
        assert not raw & set(t["headers"]), t
    assert any("Ljung-Box Q" in t["headers"] for t in res["tables"])
    assert np.all([h.strip() for t in res["tables"] for h in t["headers"][1:]])
