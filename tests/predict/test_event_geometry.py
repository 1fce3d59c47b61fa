"""grandata.predict.geometry: size and place of a change of the force network, by hand.

The runs are real raw netCDF files written by :class:`grandata.io.RunWriter`: 6 system disks,
2 bottom-wall particles at y = 0 and 2 top-wall particles at y = 10 (layer height 10), box
width 10, periodic in x. The particles do not move; only the contacts change, so every
feature is computed here by hand from the contact lists below.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from grandata.io import RunWriter, open_run
from grandata.predict.geometry import (GEOMETRY_FEATURES, MissingFrameError, change_geometry,
                                       read_frame_pair)

L = 10.0
ROLE = np.array([0, 0, 0, 0, 0, 0, 1, 1, 2, 2], dtype=np.int8)
X = np.array([0.5, 9.5, 3.0, 4.0, 5.0, 6.0, 2.0, 7.0, 2.0, 7.0])
Y = np.array([2.0, 3.0, 3.0, 3.0, 8.0, 9.0, 0.0, 0.0, 10.0, 10.0])
ATTRS = dict(k_n=np.pi**2 / 2, k_t=6 / 7 * np.pi**2 / 2, mu=0.7, mu_wall=2.0, e_n=0.5, dt=0.02,
             output_every=10, pressure=0.02, v_spring=1.5e-3, k_spring=np.pi**2 / 800,
             box_width=L, periodic_x=1, source="hand-made test fixture", history="")

# contacts {(i, j): fn} of the frames, one per output (times 0.2 k)
A = {(0, 1): 1.0, (1, 2): 0.2, (2, 3): 0.4, (0, 6): 5.0}
# A -> B: (0, 1) +2.0, (1, 2) +0.4, (2, 3) broken (0.4), (4, 5) made (0.3); the wall contact
# (0, 6) changes by 4.0 but is no edge of FN (walls excluded), so it counts for nothing.
# c = (2.0, 2.4, 0.8, 0.4, 0.3, 0.3): max 2.4, S (c >= 1.2) = {0, 1}, across x = 0
B = {(0, 1): 3.0, (1, 2): 0.6, (4, 5): 0.3, (0, 6): 1.0}
# B -> C: only (4, 5), +2.0: S = {4, 5} near the top wall
C = {(0, 1): 3.0, (1, 2): 0.6, (4, 5): 2.3, (0, 6): 1.0}
FRAMES = [A, B, C, C]  # C -> C: nothing changed


def _write(path: Path, frames: list[dict], times: list[float], periodic: int = 1) -> Path:
    attrs = dict(ATTRS, periodic_x=periodic)
    with RunWriter(path, radius=np.full(10, 0.5), mass=np.ones(10), role=ROLE, attrs=attrs,
                   max_contacts=6, optional=(), chunk_frames=2) as w:
        for t, con in zip(times, frames):
            ij = np.array(list(con.keys()))
            w.append(time=t, x=X, y=Y, contact_i=ij[:, 0], contact_j=ij[:, 1],
                     fn=np.array(list(con.values())), wall_x=4.5, wall_y=10.0, wall_vx=0.0,
                     wall_vy=0.0, spring_x=4.5)
    return path


def _times(n: int) -> np.ndarray:
    return 0.2 * np.arange(n)


@pytest.fixture
def run(tmp_path: Path) -> Path:
    return _write(tmp_path / "RUN.nc", FRAMES, list(_times(4)))


def test_change_across_the_periodic_boundary(run: Path) -> None:
    g = change_geometry(run, [1], _times(4)).loc[1]
    assert g["geo_size"] == 2
    assert g["geo_max_change"] == pytest.approx(2.4)
    assert g["geo_total_change"] == pytest.approx(2.0 + 0.4 + 0.4 + 0.3)
    assert (g["geo_made"], g["geo_broken"]) == (1, 1)
    # weights 2.0 (x 0.5, y 2) and 2.4 (x 9.5 = -0.5, y 3), unwrapped across x = 0
    w = np.array([2.0, 2.4])
    xu, yy = np.array([0.5, -0.5]), np.array([2.0, 3.0])
    xc, yc = np.sum(w * xu) / w.sum(), np.sum(w * yy) / w.sum()
    rg = np.sqrt(np.sum(w * ((xu - xc) ** 2 + (yy - yc) ** 2)) / w.sum())
    assert rg == pytest.approx(np.sqrt(2 * (2.0 * 2.4) / 4.4**2))  # 0.704, not the 4.5 d read flat
    assert g["geo_rg"] == pytest.approx(rg)
    assert g["geo_wall_dist"] == pytest.approx(yc)       # 2.545 above the bottom wall
    assert g["geo_wall_frac"] == pytest.approx(yc / 10.0)


def test_change_near_the_top_wall_and_no_change(run: Path) -> None:
    g = change_geometry(run, [2, 3], _times(4))
    top = g.loc[2]
    assert (top["geo_size"], top["geo_made"], top["geo_broken"]) == (2, 0, 0)
    assert top["geo_max_change"] == pytest.approx(2.0)
    assert top["geo_rg"] == pytest.approx(np.sqrt(0.5))  # (5, 8) and (6, 9), equal weights
    assert top["geo_wall_dist"] == pytest.approx(1.5)   # centroid y 8.5, top wall at 10
    assert top["geo_wall_frac"] == pytest.approx(0.15)
    still = g.loc[3]
    assert (still["geo_size"], still["geo_max_change"], still["geo_total_change"]) == (0, 0, 0)
    assert np.isnan(still[["geo_rg", "geo_wall_dist", "geo_wall_frac"]].to_numpy(float)).all()
    assert list(g.columns) == list(GEOMETRY_FEATURES)


def test_fraction_sets_the_particles_kept(run: Path) -> None:
    # phi = 0.3: c >= 0.72 keeps particle 2 (0.8) too, not 3 (0.4)
    g = change_geometry(run, [1], _times(4), fraction=0.3).loc[1]
    assert g["geo_size"] == 3
    with pytest.raises(ValueError, match="fraction"):
        change_geometry(run, [1], _times(4), fraction=0.0)


def test_not_periodic_reads_the_box_flat(tmp_path: Path) -> None:
    flat = _write(tmp_path / "FLAT.nc", FRAMES, list(_times(4)), periodic=0)
    g = change_geometry(flat, [1], _times(4)).loc[1]
    w, xx, yy = np.array([2.0, 2.4]), np.array([0.5, 9.5]), np.array([2.0, 3.0])
    xc, yc = np.sum(w * xx) / w.sum(), np.sum(w * yy) / w.sum()
    assert g["geo_rg"] == pytest.approx(np.sqrt(np.sum(w * ((xx - xc) ** 2 + (yy - yc) ** 2)) / w.sum()))
    assert g["geo_rg"] > 4


def test_frames_found_by_time_in_a_run_that_keeps_some(tmp_path: Path) -> None:
    # the file keeps outputs 0, 1, 3, 4 of the series (output 2, time 0.4, not kept)
    some = _write(tmp_path / "SOME.nc", [A, B, B, C], [0.0, 0.2, 0.6, 0.8])
    series = _times(5)
    g = change_geometry(some, [1, 4], series)
    assert g.loc[1, "geo_size"] == 2 and g.loc[1, "geo_max_change"] == pytest.approx(2.4)
    assert g.loc[4, "geo_wall_dist"] == pytest.approx(1.5)  # file frames 2, 3 = outputs 3, 4
    with pytest.raises(MissingFrameError, match=r"output 2 \(time 0.4 tau_c\).*t0 = 3"):
        change_geometry(some, [1, 3], series)
    with pytest.raises(MissingFrameError, match=r"output -1 \(before the series start\)"):
        change_geometry(some, [0], series)
    kept = change_geometry(some, [0, 1, 2, 3, 4], series, missing="drop")
    assert list(kept.index) == [1, 4]
    assert kept.attrs["dropped"] == [0, 2, 3]
    assert not kept.isna().any().any()  # a missing frame never becomes a NaN row
    with pytest.raises(ValueError, match="not an output"):
        change_geometry(some, [5], series)


def test_one_pair_from_an_open_run(run: Path) -> None:
    pair = read_frame_pair(open_run(run), 2, _times(4))
    assert pair.box_width == L and pair.periodic
    assert pair.cur["n_contacts"] == 4 and pair.prev["n_contacts"] == 4
