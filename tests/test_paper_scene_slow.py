"""The paper scene against its calibration (issue 22; ``pytest -m slow``, ~30 min here).

``grandata/scenes/paper.toml`` is the reading ``CALIBRATION_READING`` of
``benchmarks/results/layer_calibration.md`` (chosen there as the closest to the authors' own
run). This runs it for 1e4 outputs with another seed than the table's run (a new
realisation of the layer: the preparation and the slips differ), live, v_x only, and checks
its interval-free observables against that row.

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

ROOT = Path(__file__).resolve().parents[1]
CALIBRATION_READING = "wall50"
#: the table's runs use the scene's seed; this one does not
SEED_OFFSET = 1000


def _table() -> dict:
    return json.loads((ROOT / "benchmarks" / "results" / "layer_calibration.json").read_text())


def _row() -> dict:
    rows = {r["reading"]: r for r in _table()["readings"]}
    return rows[CALIBRATION_READING]


def test_paper_scene_is_the_chosen_reading():
    table = _table()
    assert table["chosen"] == CALIBRATION_READING
    ran = _row()["scene"]
    scene = load_scene("paper").sim_dict()
    for t in ("geometry", "material", "loading"):
        assert scene[t] == pytest.approx(ran[t]), t
    for k in ("dt", "output_every", "seed", "transient", "compress_drag", "relax_ratio"):
        assert scene["protocol"][k] == ran["protocol"][k], k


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
    noise = row["noise_1e4"]
    for k in ("slips_per_1e4", "median_slip", *INTERVAL_FREE):
        lo, hi = noise[k]["lo"], noise[k]["hi"]
        assert math.isfinite(got[k]), (k, got)
        assert lo <= got[k] <= hi, (k, got[k], (lo, hi), row[k])
