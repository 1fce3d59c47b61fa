"""The paper scene against its calibration (issue 22; ``pytest -m slow``, ~45 min here).

``grandata/scenes/paper.toml`` is the reading ``CALIBRATION_READING`` of
``experiments/results/layer_calibration.md`` at the output interval of
``layer_calibration_shipped.json``, and the table holds a row of that very scene at that
interval (its ``checked_against``: the paper-scale run, 1e5 outputs). This runs the scene
for 1e4 outputs with another seed than the table's run (a new realisation of the layer: the
preparation and the slips differ), live, v_x only, and checks its observables against that
row: the interval-free ones as they are, the slip rate and the median slip scaled by the
ratio of the output intervals (1 when the row is at the shipped interval; slips per output
grow with it, slips in outputs shrink).

The row is at the shipped interval because the "interval-free" observables are so only for
lines well inside the 512-output windows: at 100 steps per output the layer's slow line
(~330 tau_c) falls in the windows' lowest bins, which the line search skips, and at 288 it
is the most prominent line (``layer_calibration.md``).

Tolerances: the sampling noise of a 1e4-output run, from the table's run itself -- the
central 99.8 % interval of a bootstrap over its slip cycles and stick segments
(:func:`grandata.regime.observable_noise`, stored per row as ``noise_1e4``). A 1e4-output run of the same layer falls outside it with probability
0.2 % per observable (assuming the slips and segments independent); nothing is tuned to
this test's run.
"""
from __future__ import annotations

import json
import math
from pathlib import Path

import pytest
import xarray as xr

from grandata.live import LiveConfig, live_paths
from grandata.regime import INTERVAL_FREE, layer_observables
from grandata.sim import load_scene, simulate

pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[2]
CALIBRATION_READING = "wall50"
#: the table's runs use the scene's seed; this one does not
SEED_OFFSET = 1000


def _table() -> dict:
    return json.loads((ROOT / "experiments" / "results" / "layer_calibration.json").read_text())


def _rows() -> dict:
    return {r["reading"]: r for r in _table()["readings"]}


def _row() -> dict:
    """The table's row the check compares with: the shipped scene at the shipped interval."""
    shipped = _shipped()
    return _rows()[shipped.get("checked_against", shipped["reading"])]


def _shipped() -> dict:
    return json.loads((ROOT / "experiments" / "results" /
                       "layer_calibration_shipped.json").read_text())


def test_paper_scene_is_the_chosen_reading():
    shipped = _shipped()
    assert shipped["reading"] == CALIBRATION_READING
    measured = _rows()[CALIBRATION_READING]["scene"]
    assert measured["protocol"]["output_every"] == shipped["measured_output_every"]
    checked = _row()["scene"]
    assert checked["protocol"]["output_every"] == shipped["output_every"]
    scene = load_scene("paper").sim_dict()
    for ran in (measured, checked):
        for t in ("geometry", "material", "loading"):
            assert scene[t] == pytest.approx(ran[t]), t
        for k in ("dt", "seed", "transient", "compress_drag", "relax_ratio"):
            assert scene["protocol"][k] == ran["protocol"][k], k
    assert scene["protocol"]["output_every"] == shipped["output_every"]


def test_paper_scene_interval_free_rows_match_the_table(tmp_path):
    row = _row()
    base = load_scene("paper")
    scene = base.replace(protocol={"seed": base.protocol.seed + SEED_OFFSET},
                         store={"frames": "every", "every": 5000})
    cfg = LiveConfig(measures=["v_x"], models={}, store=scene.store, echo=False)
    out = tmp_path / "paper.nc"
    simulate(scene, out, frames=10_000, progress=False, live=cfg)
    vx = xr.load_dataset(live_paths(out)["measures"])["v_x"].values
    got = layer_observables(vx)
    print(f"paper scene, seed {scene.protocol.seed}, 1e4 outputs: {got}")  # -s shows it
    noise = row["noise_1e4"]
    shipped = _shipped()
    ratio = shipped["output_every"] / row["scene"]["protocol"]["output_every"]
    scale = {"slips_per_1e4": ratio, "median_slip": 1 / ratio}
    for k in ("slips_per_1e4", "median_slip", *INTERVAL_FREE):
        lo, hi = noise[k]["lo"] * scale.get(k, 1.0), noise[k]["hi"] * scale.get(k, 1.0)
        assert math.isfinite(got[k]), (k, got)
        assert lo <= got[k] <= hi, (k, got[k], (lo, hi), row[k])
