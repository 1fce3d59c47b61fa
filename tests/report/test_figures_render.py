"""Every paper figure renders (Agg) on a small synthetic dataset and never touches pyplot."""
from __future__ import annotations

import io

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import pytest
from matplotlib.figure import Figure

from _events_helpers import TE_C, synthetic_dataset, tiny_run
import grandata.events as ev
from grandata.report import figures as F




@pytest.fixture(scope="module")
def analysis():
    return ev.analyze(synthetic_dataset(n=3000, n_slips=3, seed=1), Te_c=TE_C)




def render(fig):
    assert isinstance(fig, Figure) and fig.axes
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=40)
    assert buf.getvalue()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.filterwarnings("error")
def test_all_figures_render_without_pyplot(analysis):
    before = plt.get_fignums()
    figs, skipped = F.all_figures(analysis, run=tiny_run())
    expected = {
        "fig01a_snapshot", "fig01b_wall_position", "fig02_measures", "fig03_vx_samples", "fig04_fplr_samples",
        "fig05_w2b0_samples", "fig06_detection_examples", "fig07_detection_counts", "fig08_local_change",
        "fig09_rates", "fig10_Te_m_scatter", "fig11_displacement", "fig12_advance_notice",
        "fig13_velocity_at_detection",
    }
    assert skipped == {} and set(figs) == expected
    for fig in figs.values():
        render(fig)
    assert plt.get_fignums() == before  # nothing registered with pyplot, nothing to show


def test_snapshot_colours_by_contact_force():
    fig = F.fig1a_snapshot(tiny_run())
    coll = fig.axes[0].collections[0]
    # particle 0 carries contacts of force 1 + 2 + 3 (with the wall disk 4) = 6, particle 3 carries 0.5 + 1.5
    assert coll.get_array().tolist() == [6.0, 4.5, 3.5, 2.0]
    with pytest.raises(ValueError, match="frame"):
        F.fig1a_snapshot(tiny_run(), frame=3)


def test_figures_from_events_dataset_and_uc_path(analysis):
    ds = analysis.to_datatree(analysis.source)  # the EVENTS tree (schema 2.0)
    render(F.fig7_detection_counts(ds, path="uc"))
    render(F.fig6_detection_examples(ds, path="uc"))
    assert isinstance(F.fig6_detection_examples(ds, thresholds="paper"), Figure)  # built, not drawn
    with pytest.raises(ValueError, match="discount filter"):
        F.fig6_detection_examples(ds, thresholds="paper", path="uc")


@pytest.mark.filterwarnings("error")
def test_no_slips(analysis):
    # a quiet run (no offline slip): figures that need slips are skipped, the others draw
    ds = analysis.source.copy()
    ds["v_x"] = ds["v_x"].clip(max=1e-3)
    quiet = ev.analyze(ds, Te_c=TE_C)
    assert len(quiet.slips) == 0
    for fig in (F.fig3_vx_samples, F.fig4_fplr_samples, F.fig5_w2b0_samples):
        with pytest.raises(ValueError, match="no offline slip"):
            fig(quiet)
    render(F.fig1b_wall_position(quiet))
    render(F.fig6_detection_examples(quiet))  # the micro-slip column only


def test_missing_inputs_are_reported(analysis):
    only_vx = ev.analyze(analysis.source, ["v_x"])
    figs, skipped = F.all_figures(only_vx)
    assert "fig08_local_change" in skipped and "W2B0" in skipped["fig08_local_change"]
    assert "fig10_Te_m_scatter" in skipped
    with pytest.raises(TypeError, match="source"):
        F.fig7_detection_counts(42)
