"""Issue 21, item 5: ``ingest`` is as strict as ``validate``; item 6: bounded allocations.

Each test writes a pair of LAMMPS text dumps (``dump custom`` atoms, ``dump local``
contacts, the format LAMMPS writes: see tests/io/test_ingest_lammps_dumps.py for dumps of a real run)
holding one fault, runs ``grandata ingest lammps`` through the real CLI, and checks: exit 1,
one line naming the dump file, the variable and the fault, and nothing written.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest


from _io_helpers import cli

#: 4 disks in a row, touching: atom ids 1..4, type 1 (system particles)
ATOMS = [(1, 1, 0.5, 1.0, 0.5, 0.0, 0.0), (2, 1, 0.5, 1.98, 0.5, 0.0, 0.0),
         (3, 1, 0.5, 2.96, 0.5, 0.0, 0.0), (4, 1, 0.5, 3.94, 0.5, 0.0, 0.0)]
#: contacts i j fn ft
CONTACTS = [(1, 2, 0.02, 0.001), (2, 3, 0.02, 0.002), (3, 4, 0.02, 0.0)]


def atoms_text(frames: list[list[tuple]], steps: list[int], n: int | str | None = None) -> str:
    out = []
    for step, rows in zip(steps, frames):
        out += ["ITEM: TIMESTEP", str(step), "ITEM: NUMBER OF ATOMS",
                str(len(rows) if n is None else n),
                "ITEM: BOX BOUNDS pp ff pp", "0 10", "0 10", "-0.5 0.5",
                "ITEM: ATOMS id type radius x y vx vy"]
        out += [" ".join(repr(v) if isinstance(v, float) else str(v) for v in r) for r in rows]
    return "\n".join(out) + "\n"


def contacts_text(frames: list[list[tuple]], steps: list[int]) -> str:
    out = []
    for step, rows in zip(steps, frames):
        out += ["ITEM: TIMESTEP", str(step), "ITEM: NUMBER OF ENTRIES", str(len(rows)),
                "ITEM: BOX BOUNDS pp ff pp", "0 10", "0 10", "-0.5 0.5",
                "ITEM: ENTRIES c_pairs[1] c_pairs[2] c_forces[1] c_forces[2]"]
        out += [" ".join(repr(v) if isinstance(v, float) else str(v) for v in r) for r in rows]
    return "\n".join(out) + "\n"


def write_dumps(d: Path, atoms: list[list[tuple]] | None = None,
                contacts: list[list[tuple]] | None = None, *, n_atoms=None) -> tuple[Path, Path]:
    """Three snapshots (steps 0, 10, 20) of the row of disks; ``atoms``/``contacts`` replace them."""
    steps = [0, 10, 20]
    atoms = atoms or [list(ATOMS) for _ in steps]
    contacts = contacts or [list(CONTACTS) for _ in steps]
    a, c = d / "atoms.dump", d / "contacts.dump"
    a.write_text(atoms_text(atoms, steps, n_atoms))
    c.write_text(contacts_text(contacts, steps))
    return a, c




def ingest(d: Path, a: Path, c: Path) -> tuple[int, str, list[str]]:
    return cli("ingest", "lammps", a, c, "-o", d / "run.nc", "--attr", "dt=0.005", "-q")


def refused(d: Path, a: Path, c: Path, *words: str) -> str:
    rc, out, err = ingest(d, a, c)
    assert rc == 1, (rc, out, err)
    assert len(err) == 1 and err[0].startswith("grandata ingest: error: "), err
    for w in words:
        assert w in err[0], (w, err[0])
    assert sorted(p.name for p in d.iterdir()) == ["atoms.dump", "contacts.dump"], \
        "something was written"
    return err[0]


def with_atom(k: int, col: int, value) -> list[list[tuple]]:
    """The three snapshots with column ``col`` of atom row ``k`` of the second one set."""
    frames = [list(ATOMS) for _ in range(3)]
    row = list(frames[1][k])
    row[col] = value
    frames[1][k] = tuple(row)
    return frames


def test_the_clean_dumps_ingest_and_validate(tmp_path):
    """The reference case: the dumps without a fault give rc 0 and a valid run."""
    from grandata.schema import validate

    a, c = write_dumps(tmp_path)
    rc, out, err = ingest(tmp_path, a, c)
    assert rc == 0, err
    ds = validate(tmp_path / "run.nc")
    assert ds.sizes["time"] == 3 and ds.sizes["particle"] == 4
    assert ds.n_contacts.values.tolist() == [3, 3, 3]


@pytest.mark.parametrize("col, var, value", [(3, "'x'", float("nan")), (4, "'y'", float("inf")),
                                             (5, "'vx'", float("nan")),
                                             (6, "'vy'", float("-inf"))])
def test_item5_nonfinite_position_or_velocity_is_refused(tmp_path, col, var, value):
    a, c = write_dumps(tmp_path, atoms=with_atom(2, col, value))
    refused(tmp_path, a, c, str(a), var, "not finite", "step 10", "atom id 3")


@pytest.mark.parametrize("value", [-0.5, 0.0, float("nan")])
def test_item5_negative_or_zero_radius_is_refused(tmp_path, value):
    frames = [with_atom(1, 2, value)[1]] * 3  # a radius is per particle: in every snapshot
    a, c = write_dumps(tmp_path, atoms=frames)
    refused(tmp_path, a, c, str(a), "'radius'", "finite and > 0", "atom id 2")


def test_item5_contact_of_a_particle_with_itself_is_refused(tmp_path):
    frames = [list(CONTACTS) for _ in range(3)]
    frames[2][1] = (3, 3, 0.02, 0.0)
    a, c = write_dumps(tmp_path, contacts=frames)
    refused(tmp_path, a, c, str(c), "step 20", "atom id 3 with itself")


@pytest.mark.parametrize("dup", [(2, 3, 0.01, 0.0), (3, 2, 0.01, 0.0)])
def test_item5_duplicated_contact_is_refused(tmp_path, dup):
    """The same pair twice in a snapshot, in either order."""
    frames = [list(CONTACTS) for _ in range(3)]
    frames[1].append(dup)
    a, c = write_dumps(tmp_path, contacts=frames)
    refused(tmp_path, a, c, str(c), "step 10", "duplicated contact of atom ids 2 and 3")


@pytest.mark.parametrize("col, var", [(2, "'fn'"), (3, "'ft'")])
@pytest.mark.parametrize("value", [float("nan"), float("inf")])
def test_item5_nonfinite_contact_force_is_refused(tmp_path, col, var, value):
    frames = [list(CONTACTS) for _ in range(3)]
    row = list(frames[0][0])
    row[col] = value
    frames[0][0] = tuple(row)
    a, c = write_dumps(tmp_path, contacts=frames)
    refused(tmp_path, a, c, str(c), var, "not finite", "step 0", "atom ids 1 and 2")


def test_item5_a_run_the_schema_refuses_is_not_put_in_place(tmp_path, monkeypatch):
    """The writer validates what it wrote before the rename (every writing verb ends by
    validating): a fault that slips past the per-snapshot checks (here: the checks of the
    contacts turned off) still gives rc 1 and no run."""
    from grandata.io import dump_checks

    monkeypatch.setattr(dump_checks, "check_contacts", lambda *a, **k: None)
    frames = [list(CONTACTS) for _ in range(3)]
    frames[1][1] = (2, 2, 0.02, 0.0)
    a, c = write_dumps(tmp_path, contacts=frames)
    line = refused(tmp_path, a, c, str(tmp_path / "run.nc"), "not written", "itself")
    assert "contact_j" in line


# ----------------------------------------------------------------------------- item 6
@pytest.mark.parametrize("big", [10**15, 2**62, 9.0e18])
def test_item6_huge_atom_ids_are_read_without_a_table_of_that_size(tmp_path, big):
    """Atom ids up to 2**53 are ingested (the particle index is the rank of the id; no table
    of the largest id's size is allocated); above, one line."""
    frames = [list(ATOMS[:3]) + [(int(big),) + ATOMS[3][1:]] for _ in range(3)]
    cont = [list(CONTACTS[:2]) + [(3, int(big)) + CONTACTS[2][2:]] for _ in range(3)]
    a, c = write_dumps(tmp_path, atoms=frames, contacts=cont)
    if big <= 2**53:
        rc, out, err = ingest(tmp_path, a, c)
        assert rc == 0, err
        from grandata.schema import validate

        ds = validate(tmp_path / "run.nc")
        assert ds.sizes["particle"] == 4 and ds.n_contacts.values.tolist() == [3, 3, 3]
        assert ds.contact_j.values[0, :3].tolist() == [1, 2, 3]
    else:
        refused(tmp_path, a, c, str(a), "'id'", "not an integer in 0..2**53")


@pytest.mark.parametrize("n", ["1000000000000", "-3", "12abc"])
def test_item6_absurd_atom_count_is_refused_at_once(tmp_path, n):
    """A header declaring 1e12 atoms is refused before any row is read (before: a loop of
    1e12 reads); a negative or non-numeric count too, naming the file."""
    a, c = write_dumps(tmp_path, n_atoms=n)
    refused(tmp_path, a, c, str(a), "NUMBER OF ATOMS")


def test_item6_dump_counts_are_bounded_by_a_constant_of_the_module():
    from grandata.io import dump_checks

    assert dump_checks.MAX_ROWS * 8 <= 2 * 2**30  # one float64 column of the largest snapshot
    with pytest.raises(ValueError, match="outside"):
        dump_checks.count(str(dump_checks.MAX_ROWS + 1), "f", 0, "NUMBER OF ATOMS")
    assert dump_checks.count(" 12\n", "f", 0, "NUMBER OF ATOMS") == 12
    assert np.iinfo(np.int64).max > dump_checks.MAX_ID
