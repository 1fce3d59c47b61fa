"""Long checks of grandata.sim (``pytest -m slow``): the demo's slips, the paper scene runs."""
from __future__ import annotations

import numpy as np
import pytest

from grandata.events import offline_slips
from grandata.schema import validate
from grandata.sim import load_scene, simulate

pytestmark = pytest.mark.slow


def test_demo_scene_shows_at_least_eight_slips(tmp_path):
    """The issue's "Done when": the demo run shows >= 8 slips by the offline rule."""
    tm: dict = {}
    out = simulate("demo", tmp_path / "demo.nc", cache_dir=tmp_path / "cache", progress=False,
                   timings=tm)
    ds = validate(out)
    assert ds.sizes["time"] == load_scene("demo").protocol.frames
    slips = offline_slips(ds.wall_vx.values)
    assert len(slips) >= 8
    sizes = ds.wall_x.values[slips.end.values] - ds.wall_x.values[slips.start.values]
    assert np.sum(sizes > 1.0) >= 2
    assert tm["prepare"] + tm["record"] + tm["finalize"] < 240


def test_paper_scene_records_valid_frames(tmp_path):
    scene = load_scene("paper").replace(protocol={"transient": 0.0, "frames": 200})
    ds = validate(simulate(scene, tmp_path / "paper.nc", cache_dir=tmp_path / "cache",
                           progress=False))
    assert ds.sizes["particle"] == 2600 and ds.sizes["time"] == 200
    assert int(ds.n_contacts.max()) < ds.sizes["contact"]
