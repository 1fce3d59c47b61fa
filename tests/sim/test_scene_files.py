"""Scene files: parsing, validation with clear errors, derived values, pipeline tables."""
from __future__ import annotations

import math
from pathlib import Path

import pytest

from grandata.sim import Scene, SceneError, load_scene
from grandata.sim import contact

SCENES = Path(__file__).resolve().parents[2] / "grandata" / "scenes"


def test_shipped_scenes_load_with_the_papers_values():
    paper = load_scene(SCENES / "paper.toml")
    literal = load_scene(SCENES / "paper_wall50_out10.toml")
    demo = load_scene(SCENES / "demo.toml")
    assert paper.geometry.n_particles == 2500 and paper.geometry.width == 50.0
    assert paper.protocol.frames == 500_000
    # the calibrated paper scene reads two things the paper leaves open or states otherwise
    # (experiments/results/layer_calibration.md): one output every 4.5 tau_c, a top wall of 50 m
    assert (paper.protocol.output_every, paper.geometry.wall_mass) == (288, 50.0)
    assert paper.models["v_x"]["omega"] == "stick-line"
    assert (literal.protocol.output_every, literal.geometry.wall_mass) == (10, 50.0)
    for s in (paper, literal, demo):
        m, ld, pr = s.material, s.loading, s.protocol
        # the paper's non-dimensional values (sec. II.A), written by hand here
        assert (m.e_n, m.mu, m.mu_wall) == (0.5, 0.7, 2.0)
        assert m.k_t == pytest.approx(6 / 7 * m.k_n, rel=1e-15)
        assert ld.k_spring == pytest.approx(m.k_n / 400, rel=1e-15)
        assert (ld.pressure, ld.v_spring, pr.dt) == (0.02, 1.5e-3, 0.02)
        assert s.geometry.large_fraction == 0.25 and s.geometry.size_ratio == 1.25
        assert m.collision_time == pytest.approx(1.0, abs=1e-12)
    assert literal.protocol.output_every == demo.protocol.output_every == 10
    assert demo.n_total < paper.n_total
    # names of shipped scenes work too
    assert load_scene("demo").name == "demo"


def test_pipeline_tables_are_kept_raw():
    paper = load_scene(SCENES / "paper.toml")
    assert paper.measures == {"names": ["v_x", "f_plr", "w2b0", "f_bc"]}
    assert paper.models["w2b0"]["delta"] == 0.67
    assert paper.models["v_x"]["paths"] == ["dlm", "uc"]
    assert paper.events["v_l"] == 2e-3
    assert set(paper.extra) == {"measures", "models", "events"}
    bare = load_scene("[geometry]\nn_particles = 50\nwidth = 6.0\n")
    assert bare.measures is None and bare.models == {} and bare.extra == {}


def test_defaults_and_explicit_stiffness():
    s = load_scene("[material]\nk_n = 4.934802200544679\n")
    assert s.material.k_n == 4.934802200544679
    assert s.material.k_t == pytest.approx(6 / 7 * 4.934802200544679)
    # the literal pi^2/2 gives a longer collision (the paper's undamped formula)
    assert s.material.collision_time == pytest.approx(1.0268, abs=5e-4)
    s2 = load_scene('[material]\nk_n = "collision"\nk_t = 1.0\n')
    assert s2.material.k_t == 1.0
    assert s2.material.k_n == pytest.approx(contact.collision_stiffness(0.5))


@pytest.mark.parametrize("text, words", [
    ("[geometry]\nwidht = 3\n", ["[geometry]", "widht", "unknown"]),
    ("[geomtry]\n", ["unknown table", "geomtry"]),
    ("[geometry]\nn_particles = 1.5\n", ["n_particles", "integer"]),
    ("[geometry]\nwidth = 20.5\n", ["wall_spacing", "integer"]),
    ("[material]\nmu = -1\n", ["[material] mu", ">= 0"]),
    ("[material]\nk_n = \"soft\"\n", ["k_n", "collision"]),
    ("[material]\ne_n = 0.1\n", ["e_n", "critically damped"]),
    ("[loading]\npressure = 0\n", ["pressure", "> 0"]),
    ("[loading]\npressure_unit = \"Pa\"\n", ["pressure_unit", "k_n"]),
    ("[protocol]\noutput_every = 0\n", ["output_every", ">= 1"]),
    ("[store]\nvelocities = 1\n", ["velocities", "true or false"]),
    ("[protocol]\ndt = 0.25\n", ["dt = 0.25", "stability limit", "dt_max = 0.1933", "k_n"]),
    ("[models]\nv_x = 3\n", ["[models.v_x]", "table"]),
    ("[protocol\n", ["not valid TOML"]),
])
def test_bad_scenes_name_table_key_and_fault(text, words):
    with pytest.raises(SceneError) as err:
        load_scene(text)
    for w in words:
        assert w in str(err.value), (w, str(err.value))


def test_stability_limit_follows_the_stiffness():
    # k_n 10x stiffer: dt = 0.02 is still allowed (limit 0.061), 100x: refused
    s = Scene().replace(material={"k_n": 52.03})
    assert contact.stable_dt(s.material.k_n, s.material.k_t) == pytest.approx(0.0611, abs=1e-4)
    with pytest.raises(SceneError, match="stability limit"):
        Scene().replace(material={"k_n": 520.3})
    # omega_max from the formula written out by hand: tangential mode with rolling disks
    k_n = contact.collision_stiffness(0.5)
    omega = math.sqrt(3 * (6 / 7) * k_n / 0.5)
    assert contact.stable_dt(k_n, 6 / 7 * k_n) == pytest.approx(1 / omega, rel=1e-12)


def test_file_errors(tmp_path):
    with pytest.raises(FileNotFoundError, match="no such scene"):
        load_scene(tmp_path / "nope.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[geometry]\nn_particles = 'many'\n")
    with pytest.raises(SceneError, match=str(bad)):
        load_scene(bad)


def test_replace_revalidates_and_derived_stiffness_follows():
    s = Scene()
    s2 = s.replace(material={"k_n": 10.0})
    assert s2.material.k_t == pytest.approx(60 / 7) and s2.loading.k_spring == pytest.approx(0.025)
    s3 = s.replace(material={"k_n": 10.0, "k_t": 2.0}, loading={"k_spring": 0.5})
    assert (s3.material.k_t, s3.loading.k_spring) == (2.0, 0.5)
    with pytest.raises(SceneError):
        s.replace(geometry={"n_particles": 0})


def test_pressure_units_and_attrs():
    s = Scene().replace(geometry={"width": 20.0})
    assert s.normal_load == pytest.approx(0.02 * 20)
    sk = s.replace(loading={"pressure_unit": "k_n"})
    assert sk.force_per_length == pytest.approx(0.02 * sk.material.k_n)
    attrs = s.attrs()
    for key in ("k_n", "k_t", "mu", "mu_wall", "e_n", "dt", "output_every", "pressure",
                "v_spring", "k_spring", "box_width", "periodic_x"):
        assert key in attrs
    assert attrs["periodic_x"] == 1 and attrs["box_width"] == 20.0


def test_preparation_key_ignores_recording_settings_only():
    s = Scene()
    k = s.preparation_key("LAMMPS x")
    assert s.replace(protocol={"frames": 5}, store={"velocities": False}).preparation_key("LAMMPS x") == k
    assert s.replace(protocol={"output_every": 3}).preparation_key("LAMMPS x") == k
    assert s.replace(protocol={"seed": 2}).preparation_key("LAMMPS x") != k
    assert s.replace(loading={"preload": 0.1}).preparation_key("LAMMPS x") != k
    assert s.replace(protocol={"transient": 5.0}).preparation_key("LAMMPS x") != k
    assert s.preparation_key("LAMMPS y") != k


def test_round_trip_through_dict():
    paper = load_scene(SCENES / "paper.toml")
    again = Scene.from_dict(paper.to_dict())
    assert again.sim_dict() == paper.sim_dict()
    assert again.extra == paper.extra
