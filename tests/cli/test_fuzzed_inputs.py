"""Fuzz: random mutations of a small valid run, measures, NME and events file, fed to every
verb that reads them (issue 16), and of the LAMMPS text dumps fed to ``ingest`` (issue 21,
item 5: a run ``ingest`` writes with rc 0 is one ``validate`` accepts, and ``export`` reads
it back).

Every outcome must be exit 0 with an output ``grandata validate`` accepts, or exit 1 with a
one-line message naming a file; never a traceback, a bug (exit 70), or exit 0 with an output
that ``validate`` rejects (see ``_fuzz_helpers``). The default suite runs a fixed seed and
a bounded number of cases (60: 45 files and 15 dump pairs, about a minute); ``pytest -m
slow`` runs 4 x 150, the statsmodels path and the report included.
"""
from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

from _fuzz_helpers import check, mutate, mutate_dumps, run_verb, write_dumps

#: verb -> (input stage, extra arguments, output name or None)
VERBS = {
    "measures": ("run", ["--only", "v_x,f_plr,w2b0,f_bc"], "m.nc"),
    "export": ("run", ["--to", "extxyz"], "x.xyz"),
    "validate": (None, [], None),
    "models": ("measures", ["--paths", "dlm"], "n.nc"),
    "models_uc": ("measures", ["--only", "v_x", "--paths", "uc"], "n.nc"),
    "events": ("nme", [], "e.nc"),
    "events_again": ("events", [], "e.nc"),
    "report": ("events", [], "rep"),
    "ingest": ("dumps", [], "r.nc"),
}


@pytest.fixture(scope="module")
def base(small_flow, tmp_path_factory) -> dict[str, Path]:
    """The small valid flow of conftest (600 frames of the demo scene, real LAMMPS), and
    its first 20 frames as the LAMMPS text dumps ``ingest`` reads."""
    out = dict(small_flow)
    out["dumps"] = write_dumps(small_flow["run"], tmp_path_factory.mktemp("dumps"))
    return out


def _dump_case(base, tmp: Path, k: int, rng) -> tuple[str, list[str], list[Path], Path] | None:
    what, d = mutate_dumps(base["dumps"], tmp / f"case{k:03d}_dumps", rng)
    output = tmp / f"case{k:03d}_r.nc"
    argv = ["ingest", "lammps", str(d["atoms"]), str(d["contacts"]), "-o", str(output),
            "--attr", f"dt={base['dumps']['dt']!r}", "-q"]
    return what, argv, [d["atoms"], d["contacts"], output], output


def test_the_dumps_of_the_fuzz_ingest_as_they_are(base, tmp_path) -> None:
    """The reference of the dump cases: unmutated, they ingest into a valid run equal to
    the run they were written from (positions, contacts and forces, to the bit)."""
    import xarray as xr

    d, out = base["dumps"], tmp_path / "r.nc"
    rc, _, err = run_verb(["ingest", "lammps", str(d["atoms"]), str(d["contacts"]), "-o",
                           str(out), "--attr", f"dt={d['dt']!r}", "-q"])
    assert rc == 0, err
    assert run_verb(["validate", str(out), "-q"])[0] == 0
    a = xr.open_dataset(base["run"], mask_and_scale=False).isel(time=slice(0, 20))
    b = xr.open_dataset(out, mask_and_scale=False)
    for v in ("y", "contact_i", "contact_j", "fn", "ft", "radius", "mass", "role", "n_contacts"):
        if v in a:
            np.testing.assert_array_equal(a[v].values, b[v].values, err_msg=v)
    # the wall velocity is the mean of its particles' equal velocities: n roundings of eps
    n_top = int((a.role.values == 2).sum())
    np.testing.assert_allclose(b.wall_vx.values, a.wall_vx.values, rtol=n_top * np.finfo(float).eps)
    np.testing.assert_allclose(a.x.values, b.x.values, rtol=0, atol=1e-12 * float(a.attrs["box_width"]))


def _plan(rng: np.random.Generator, n: int, weights: dict[str, float]) -> list[tuple[str, str]]:
    """``n`` (verb, input stage) pairs drawn with ``weights``; validate takes any stage."""
    verbs = list(weights)
    p = np.array([weights[v] for v in verbs], dtype=float)
    out = []
    for v in rng.choice(verbs, size=n, p=p / p.sum()):
        stage = VERBS[v][0] or ["run", "measures", "nme", "events"][int(rng.integers(4))]
        out.append((str(v), stage))
    return out


def _fuzz(base: dict[str, Path], tmp: Path, seed: int, n: int, weights: dict[str, float]):
    rng = np.random.default_rng(seed)
    problems, seen = [], {}
    for k, (verb, stage) in enumerate(_plan(rng, n, weights)):
        name = verb.split("_")[0]
        if stage == "dumps":
            what, argv, files, output = _dump_case(base, tmp, k, rng)
            src = files[0].parent
        else:
            src = tmp / f"case{k:03d}_{stage}.nc"
            what = mutate(base[stage], src, rng)
            if what is None:
                continue
            _, extra, out_name = VERBS[verb]
            output = tmp / f"case{k:03d}_{out_name}" if out_name else None
            argv = [name, str(src)] + (["-o", str(output)] if output else []) + extra
            argv += ["-q"] if name != "validate" else []
            files = [src] + ([output] if output else [])
        rc, out, err = run_verb(argv)
        case = f"{' '.join(argv)}  [{what}]"
        o = check(case, name, rc, out, err, output, files)
        seen[rc] = seen.get(rc, 0) + 1
        if o.problem:
            problems.append(f"{o.case}: {o.problem}")
        elif name == "ingest" and rc == 0:  # what ingest wrote, read by export
            xyz = tmp / f"case{k:03d}_x.xyz"
            argv = ["export", str(output), "--to", "extxyz", "-o", str(xyz), "-q"]
            rc2, out2, err2 = run_verb(argv)
            o = check(f"{' '.join(argv)}  [{what}]", "export", rc2, out2, err2, xyz, [output, xyz])
            if o.problem or rc2 != 0:
                problems.append(f"{o.case}: {o.problem or f'exit {rc2}: {err2}'}")
            xyz.unlink(missing_ok=True)
        for p in (src, output):
            if p is not None and p.is_dir():
                shutil.rmtree(p)
            elif p is not None and p.exists():
                p.unlink()
    return problems, seen


def test_fuzz_every_verb_answers_rc0_valid_or_rc1_one_line(base, tmp_path) -> None:
    weights = {"measures": 3, "export": 1, "validate": 3, "models": 3, "models_uc": 0.5,
               "events": 3, "events_again": 1, "report": 0.5}
    problems, seen = _fuzz(base, tmp_path, seed=16, n=45, weights=weights)
    print(f"fuzz outcomes (exit code: cases): {seen}")
    assert not problems, "\n".join(problems)
    # the mutations do reach both outcomes
    assert seen.get(0, 0) >= 4 and seen.get(1, 0) >= 15, seen


def test_fuzz_ingest_of_mutated_lammps_dumps(base, tmp_path) -> None:
    """Issue 21: 15 mutated dump pairs through ``ingest`` (and ``export`` of what it
    wrote): rc 0 with a run ``validate`` accepts, or rc 1 naming a dump."""
    problems, seen = _fuzz(base, tmp_path, seed=21, n=15, weights={"ingest": 1.0})
    print(f"fuzz outcomes (exit code: cases): {seen}")
    assert not problems, "\n".join(problems)
    assert seen.get(1, 0) >= 5, seen


@pytest.mark.slow
@pytest.mark.parametrize("seed", [1, 2, 3, 4])
def test_fuzz_long(base, tmp_path, seed) -> None:
    weights = {v: 1.0 for v in VERBS}
    problems, seen = _fuzz(base, tmp_path, seed=seed, n=150, weights=weights)
    print(f"fuzz outcomes (exit code: cases): {seen}")
    assert not problems, "\n".join(problems)


def _damaged_attributes(tmp_path: Path) -> Path:
    """A netCDF file whose header opens but whose (dense) attribute storage is corrupted:
    8 bytes flipped, the first seed that gives it (about 1 in 3 do)."""
    import netCDF4
    import xarray as xr

    src = tmp_path / "attrs.nc"
    xr.Dataset({n: (("time",), np.arange(50.0), {"units": "1"}) for n in "abc"},
               attrs={f"attr_{i}": "x" * 200 for i in range(40)}).to_netcdf(src, engine="netcdf4")
    data0, dst = src.read_bytes(), tmp_path / "damaged.nc"
    for seed in range(200):
        data = bytearray(data0)
        for k in np.random.default_rng(seed).integers(len(data) // 4, len(data), size=8):
            data[int(k)] ^= 0xFF
        dst.write_bytes(bytes(data))
        try:
            nc = netCDF4.Dataset(dst)
        except OSError:
            continue
        try:
            nc.__dict__  # noqa: B018
        except (AttributeError, RuntimeError):
            return dst
        finally:
            nc.close()
    pytest.skip("no seed of 200 damaged this HDF5 version's attribute storage")


def test_slow_fuzz_finding_a_damaged_attribute_is_a_one_line_error(tmp_path) -> None:
    """The slow fuzz's finding (issue 21, items 6/10; seed 2, case 77 of ``test_fuzz_long``):
    ``validate`` on a file whose attributes netCDF4 cannot read was an internal error (exit 70,
    AttributeError / RuntimeError from the SKILL.nc sniff, which ran before the header check).
    Now the header check reads every attribute first: exit 1, one line naming the file."""
    bad = _damaged_attributes(tmp_path)
    for argv in (["validate", str(bad)], ["events", str(bad), "-o", str(tmp_path / "e.nc")]):
        rc, _, err = run_verb(argv)
        assert rc == 1 and len(err) == 1, (argv, rc, err)
        assert "damaged.nc" in err[0] and "not a readable netCDF file" in err[0], err
