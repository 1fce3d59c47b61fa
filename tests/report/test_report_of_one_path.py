"""A report of an analysis that holds only the statsmodels path (no discount-path key):
every section shows what the file has (found by the layout review: the skill section asked
for the discount path unconditionally, an internal error, exit 70)."""
from __future__ import annotations

from conftest import DEMO_SCENE

from _fuzz_helpers import run_verb


def test_report_of_a_uc_only_analysis(short_demo, tmp_path) -> None:
    # v_l = 5e-4 gives slips in these 3,000 outputs (none at the paper's 2e-3), so the skill
    # section is computed; the scene gives the models' stick windows and the events one rule
    scene = tmp_path / "scene.toml"
    text = DEMO_SCENE.read_text()
    assert "\nv_l = 2e-3\n" in text
    scene.write_text(text.replace("\nv_l = 2e-3\n", "\nv_l = 5e-4\n"))
    nme, events, rep = tmp_path / "n.nc", tmp_path / "e.nc", tmp_path / "rep"
    for argv in (["models", str(short_demo / "measures.nc"), "--scene", str(scene),
                  "--only", "v_x", "--paths", "uc", "-o", str(nme)],
                 ["events", str(nme), "--scene", str(scene), "-o", str(events)],
                 ["report", str(events), "-o", str(rep)]):
        rc, _, err = run_verb(argv)
        assert rc == 0, (argv, rc, err)
    html = (rep / "report.html").read_text()
    assert "Forecast skill" in html and "not computed" not in html.split("Forecast skill")[1][:2000]
    assert "skill_operating_curves_uc" in html and "skill_operating_curves_dlm" not in html
