"""``grandata ingest lammps``: dumps of a tiny real LAMMPS run -> a valid raw run.

Issue 2's "Done when" item: a dump pair produced by a tiny real LAMMPS run (a few dozen
atoms, a few hundred steps, run in the test) ingests and validates, with contact forces
equal to those LAMMPS printed.
"""
from __future__ import annotations

import numpy as np
import pytest

from grandata.io.lammps_dump import DumpError, ingest_lammps
from grandata.schema import validate
from grandata.sim.driver import prepare_state
from grandata.sim.layer import Layer
from _sim_helpers import tiny_scene


@pytest.fixture(scope="module")
def dumps(tmp_path_factory):
    """Run 300 steps of a 40-particle layer with text dumps every 10 steps."""
    d = tmp_path_factory.mktemp("dumps")
    scene = tiny_scene()
    state = prepare_state(scene, cache_dir=d / "cache")
    layer = Layer.from_restart(scene, state.restart, anchor0=state.meta["anchor0"])
    atoms, contacts = d / "atoms.dump", d / "contacts.dump"
    layer.lmp.commands_list([
        f"dump da all custom 10 {atoms} id type radius mass x y vx vy omegaz ix",
        f"dump dc all local 10 {contacts} c_pairs[1] c_pairs[2] c_contacts[1] c_contacts[2]",
        'dump_modify da format float %.17g',
        'dump_modify dc format float %.17g',
        f"dump dx all custom 10 {d / 'atoms_noimage.dump'} id type radius x y vx vy",
    ])
    layer.run(300, setup_=True)
    last = layer.frame(omega=True)
    layer.lmp.commands_list(["undump da", "undump dc", "undump dx"])
    yield {"scene": scene, "atoms": atoms, "contacts": contacts, "last": last, "dir": d,
           "anchor0": state.meta["anchor0"], "noimage": d / "atoms_noimage.dump"}
    layer.close()


def _printed_contacts(path):
    """Independent reader of the contacts dump: {step: {(i, j): (fn, ft)}} with i < j."""
    out, lines = {}, open(path).read().splitlines()
    k = 0
    while k < len(lines):
        assert lines[k] == "ITEM: TIMESTEP"
        step = int(lines[k + 1])
        n = int(lines[k + 3])
        rows = [ln.split() for ln in lines[k + 9:k + 9 + n]]
        table = {}
        for r in rows:
            i, j = int(float(r[0])) - 1, int(float(r[1])) - 1
            table[(min(i, j), max(i, j))] = (float(r[2]), float(r[3]))
        out[step] = table
        k += 9 + n
    return out


def test_dumps_ingest_validate_and_keep_lammps_forces(dumps, tmp_path):
    out = ingest_lammps(dumps["atoms"], dumps["contacts"], tmp_path / "run.nc",
                        scene=dumps["scene"], spring_x0=dumps["anchor0"])
    ds = validate(out)
    assert ds.sizes["time"] == 31  # steps 1000, 1010, ..., 1300
    printed = _printed_contacts(dumps["contacts"])
    dt = dumps["scene"].protocol.dt
    steps = np.rint(ds.time.values / dt).astype(int)
    assert list(steps) == sorted(printed)
    assert ds.attrs["output_every"] == 10
    for t, step in enumerate(steps):
        n = int(ds.n_contacts.values[t])
        i = ds.contact_i.values[t, :n]
        j = ds.contact_j.values[t, :n]
        got = {(a, b): (f, g) for a, b, f, g in zip(i.tolist(), j.tolist(),
                                                    ds.fn.values[t, :n].tolist(),
                                                    ds.ft.values[t, :n].tolist())}
        assert got == printed[step], f"step {step}"
    assert sum(len(v) for v in printed.values()) > 500


def test_last_dumped_frame_equals_the_numpy_extraction(dumps, tmp_path):
    out = ingest_lammps(dumps["atoms"], dumps["contacts"], tmp_path / "run.nc",
                        scene=dumps["scene"], spring_x0=dumps["anchor0"])
    ds = validate(out)
    last = dumps["last"]
    for name in ("x", "y", "vx", "vy", "omega"):
        np.testing.assert_array_equal(ds[name].values[-1], getattr(last, name), err_msg=name)
    assert ds.wall_x.values[-1] == pytest.approx(last.wall_x, abs=1e-12)
    assert ds.spring_x.values[-1] == pytest.approx(last.spring_x, abs=1e-12)
    n = int(ds.n_contacts.values[-1])
    order = np.lexsort((np.maximum(last.contact_i, last.contact_j),
                        np.minimum(last.contact_i, last.contact_j)))
    np.testing.assert_array_equal(ds.fn.values[-1, :n], last.fn[order])
    np.testing.assert_array_equal(ds.ft.values[-1, :n], last.ft[order])


def test_wall_is_unwrapped_by_continuity_without_image_flags(dumps, tmp_path):
    a = validate(ingest_lammps(dumps["atoms"], dumps["contacts"], tmp_path / "a.nc",
                               scene=dumps["scene"], spring_x0=dumps["anchor0"]))
    b = validate(ingest_lammps(dumps["noimage"], dumps["contacts"], tmp_path / "b.nc",
                               scene=dumps["scene"], spring_x0=dumps["anchor0"]))
    shift = a.wall_x.values - b.wall_x.values
    # same trajectory up to a constant (default %g precision: 6 digits). The constant is a
    # whole number of box widths *per wall particle*: continuity starts each particle from
    # its wrapped position at the first frame, where image flags may already be non-zero,
    # so the mean over n_top particles can differ by k L / n_top
    n_top = int((a.role.values == 2).sum())
    assert np.ptp(shift) < 1e-4
    step = 6.0 / n_top
    assert np.allclose(shift / step, np.round(shift / step), atol=1e-4)
    assert "omega" not in b and "ft" in b


def test_bad_dumps_are_refused_clearly(dumps, tmp_path):
    # no spring_x0: a valid run without a spring (its anchor is not in the dumps)
    nospring = validate(ingest_lammps(dumps["atoms"], dumps["contacts"], tmp_path / "x0.nc",
                                      scene=dumps["scene"]))
    assert "spring_x" not in nospring and "wall_vx" in nospring
    with pytest.raises(DumpError, match="spring.*no particle has role 2"):
        ingest_lammps(dumps["atoms"], dumps["contacts"], tmp_path / "x1.nc",
                      scene=dumps["scene"], spring_x0=0.0, types={1: 0, 2: 0, 3: 1, 4: 0})
    with pytest.raises(ValueError, match="dt"):
        ingest_lammps(dumps["atoms"], dumps["contacts"], tmp_path / "x.nc", spring_x0=0.0)
    # truncated atoms dump
    text = dumps["atoms"].read_text().splitlines()
    cut = tmp_path / "cut.dump"
    cut.write_text("\n".join(text[: len(text) // 2 + 3]) + "\n")
    with pytest.raises(DumpError, match="ends inside|step mismatch|has step"):
        ingest_lammps(cut, dumps["contacts"], tmp_path / "y.nc", scene=dumps["scene"],
                      spring_x0=0.0)
    # a negative (attractive) normal force is refused unless asked to clip it
    lines = dumps["contacts"].read_text().splitlines()
    k = lines.index("ITEM: ENTRIES c_pairs[1] c_pairs[2] c_contacts[1] c_contacts[2]") + 1
    row = lines[k].split()
    row[2] = "-0.5"
    lines[k] = " ".join(row)
    neg = tmp_path / "neg.dump"
    neg.write_text("\n".join(lines) + "\n")
    with pytest.raises(DumpError, match="negative normal force.*limit_damping"):
        ingest_lammps(dumps["atoms"], neg, tmp_path / "z.nc", scene=dumps["scene"],
                      spring_x0=0.0)
    ds = validate(ingest_lammps(dumps["atoms"], neg, tmp_path / "z.nc", scene=dumps["scene"],
                                spring_x0=0.0, clip_attractive=True))
    assert np.nanmin(ds.fn.values) >= 0
    with pytest.raises(DumpError, match="no role"):
        ingest_lammps(dumps["atoms"], dumps["contacts"], tmp_path / "w.nc",
                      scene=dumps["scene"], spring_x0=0.0, types={1: 0, 2: 0})


def test_ingest_cli(dumps, tmp_path, capsys):
    from grandata.cli import main

    out = tmp_path / "cli.nc"
    scene_toml = tmp_path / "tiny.toml"
    scene_toml.write_text("[geometry]\nn_particles = 40\nwidth = 6.0\n")
    rc = main(["ingest", "lammps", str(dumps["atoms"]), str(dumps["contacts"]), "-o", str(out),
               "--scene", str(scene_toml), "--spring-x0", repr(dumps["anchor0"]), "-q",
               "--contact-columns", "i=c_pairs[1],j=c_pairs[2],fn=c_contacts[1],ft=c_contacts[2]"])
    assert rc == 0, capsys.readouterr().err
    assert validate(out).sizes["time"] == 31
    rc = main(["ingest", "lammps", str(dumps["atoms"]), str(dumps["contacts"]), "-o",
               str(tmp_path / "e.nc"), "--spring-x0", "0"])
    assert rc == 1 and "dt" in capsys.readouterr().err
