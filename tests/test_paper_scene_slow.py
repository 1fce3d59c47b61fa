"""The paper scene against its calibration (issue 11; ``pytest -m slow``, ~15 min here).

``grandata/scenes/paper.toml`` is the reading ``CALIBRATION_READING`` of
``benchmarks/results/paper_scene.md``. This runs it for 1e4 outputs (live measures, no raw
store) and checks the raw run's stick-regime observables against that row of the table:
f_plr's spectral line and v_x's spectral bands in the stick windows, the 99th percentile of the stick
|v_x| (below v_l, and of the table's size), and that the layer slips.
"""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from grandata.live import LiveConfig, live_paths
from grandata.regime import offline_slips
from grandata.regime.windows import stick_frequency, stick_quantile, stick_windows
from grandata.sim import load_scene, simulate

pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[1]
CALIBRATION_READING = "wall_1m_out_100dt"


def _row() -> dict:
    return json.loads((ROOT / "benchmarks" / "results" / "paper_scene" /
                       f"{CALIBRATION_READING}.json").read_text())


def test_paper_scene_is_its_calibration_reading():
    scene = load_scene("paper")
    row = _row()
    assert scene.geometry.wall_mass == row["wall_mass"]
    assert scene.protocol.output_every == row["output_every"]
    assert scene.geometry.width == row["width"]
    assert scene.force_per_length == pytest.approx(row["force_per_length"])
    assert scene.material.gamma_t_ratio == row["gamma_t_ratio"]


def test_paper_scene_stick_regime_matches_its_calibration(tmp_path):
    row = _row()
    scene = load_scene("paper").replace(store={"frames": "every", "every": 5000})
    cfg = LiveConfig(measures=["v_x", "wall_x", "f_plr"], models={}, store=scene.store,
                     echo=False)
    out = tmp_path / "paper.nc"
    simulate(scene, out, frames=10_000, progress=False, live=cfg)
    ds = xr.load_dataset(live_paths(out)["measures"])
    vx = ds["v_x"].values
    slips = offline_slips(vx)
    assert len(slips) >= 3  # the table: 15.5 per 1e4 outputs
    w = stick_windows(slips, vx.size)
    w[:, 1] = np.minimum(w[:, 1], vx.size - 1)
    p99 = stick_quantile(vx, w, 0.99)
    assert p99 < 2e-3
    assert 0.5 * row["stick_vx_p99"] < p99 < 2 * row["stick_vx_p99"]
    # the table's segments (512 outputs); what is stable from one stretch of the run to the
    # next (measured): f_plr's sharp line (59 times the background) and how v_x's stick power
    # is spread over the bands. v_x's own secondary line is weak (6 times the background in
    # the table's 2e4 outputs, 3 times in the first 1e4, at 0.110 and 0.086 rad/output): it is
    # not checked.
    f = stick_frequency(ds["f_plr"].values, w, segment=row["segment"])
    want = row["frequency"]["f_plr"]
    assert abs(f.line_omega - want["line_omega"]) <= 2 * f.resolution, (f, want)
    assert f.line_ratio > 10, f
    f = stick_frequency(vx, w, segment=row["segment"])
    want = row["frequency"]["v_x"]["band_share"]
    for band, share in want.items():
        assert abs(f.band_share[band] - share) < 0.1, (band, f.band_share, want)
    # and no stick oscillation of v_x near the paper's 0.2476 rad/output (the table's finding)
    assert f.band_share["0.15-0.35"] < 0.05, f.band_share
