"""A granular system grandata did not simulate: no top wall, no spring. It ingests, and the
force-network measures come out; what needs a wall is left out and said so.

The test writes its own LAMMPS input -- 200 bidisperse disks dropped on a rough floor (a
fixed row of disks), periodic in x, under gravity tilted by 19 degrees -- and dumps it with
LAMMPS' own ``dump custom`` and ``dump local`` commands, exactly as grandata documents
(:mod:`grandata.io.lammps_dump`). The measures of the ingested run are compared with
references computed from the dump text by plain Python, networkx and gudhi/POT.
"""
from __future__ import annotations

import math
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

from grandata.io.lammps_dump import ingest_lammps
from _measures_helpers import gudhi_pd0, gudhi_w2, ref_dfn, ref_percolation

WIDTH, N_PILE, EVERY, FRAMES = 20.0, 200, 20, 25


def pile_input(d: Path, frames: int = FRAMES) -> list[str]:
    """LAMMPS commands: the pile, its settling, then the dumps (types 1, 2 disks, 3 floor)."""
    cmds = ["units lj", "dimension 2", "atom_style sphere", "boundary p f p",
            "atom_modify map array", "comm_modify vel yes",
            f"region box block 0 {WIDTH} -1 40 -0.5 0.5", "create_box 3 box"]
    for k in range(int(WIDTH)):  # rough floor: touching disks of diameter 1 at y = 0
        cmds.append(f"create_atoms 3 single {k + 0.5} 0.0 0.0")
    rng = np.random.default_rng(7)
    per_row = 14
    for p in range(N_PILE):
        row, col = divmod(p, per_row)
        kind = 2 if rng.random() < 0.25 else 1
        cmds.append(f"create_atoms {kind} single {0.7 + col * 1.4 + 0.1 * (row % 2)} "
                    f"{1.6 + 1.4 * row} 0.0")
    coeff = ("hooke 1000.0 0.5 tangential linear_history 857.0 0.5 0.5 damping "
             "coeff_restitution limit_damping")
    cmds += [
        "set type 1 diameter 1.0", "set type 2 diameter 1.25", "set type 3 diameter 1.0",
        "set type 1 mass 1.0", "set type 2 mass 1.5625", "set type 3 mass 1.0",
        "pair_style granular", f"pair_coeff * * {coeff}",
        "neighbor 0.3 bin", "neigh_modify delay 0 every 1 check yes exclude type 3 3",
        "group mobile type 1 2", "timestep 0.005",
        "fix integrate mobile nve/sphere disc", "fix 2d all enforce2d",
        "fix g mobile gravity 1.0 vector 0.35 -1.0 0.0",  # tilted: flows down-slope in +x
        "thermo_modify lost error",
        "run 3000",
        # grandata's documented dump commands (lammps_dump module docstring)
        "compute forces all pair/local force p4 cutoff radius",
        "compute pairs  all property/local patom1 patom2 cutoff radius",
        f"dump atoms    all custom {EVERY} {d / 'atoms.dump'} id type radius x y vx vy omegaz",
        f"dump contacts all local  {EVERY} {d / 'contacts.dump'} c_pairs[1] c_pairs[2] "
        f"c_forces[1] c_forces[2]",
        "dump_modify atoms    format float %.17g",
        "dump_modify contacts format float %.17g",
        f"run {EVERY * (frames - 1)}",
    ]
    return cmds


@pytest.fixture(scope="module")
def pile(tmp_path_factory) -> Path:
    from grandata.sim.engine import new_instance

    d = tmp_path_factory.mktemp("pile")
    lmp = new_instance()
    try:
        lmp.commands_list(pile_input(d))
    finally:
        lmp.close()
    return d


def _read_dumps(d: Path):
    """The dumps by plain Python: per frame x (by id), roles and {(i, j): fn}, ids from 0."""
    frames, contacts = [], []
    lines = (d / "atoms.dump").read_text().splitlines()
    k = 0
    while k < len(lines):
        n = int(lines[k + 3])
        cols = lines[k + 8].split()[2:]
        rows = sorted((list(map(float, ln.split())) for ln in lines[k + 9:k + 9 + n]),
                      key=lambda r: r[0])
        frames.append({c: np.array([r[i] for r in rows]) for i, c in enumerate(cols)})
        k += 9 + n
    lines = (d / "contacts.dump").read_text().splitlines()
    k = 0
    while k < len(lines):
        n = int(lines[k + 3])
        cs = {}
        for ln in lines[k + 9:k + 9 + n]:
            a, b, fn, _ = ln.split()
            i, j = sorted((int(a) - 1, int(b) - 1))
            cs[(i, j)] = float(fn)
        contacts.append(cs)
        k += 9 + n
    return frames, contacts


def test_pile_ingests_and_gives_the_force_network_measures(pile: Path, tmp_path: Path) -> None:
    import grandata
    from grandata import measures
    from grandata.schema import notes

    out = ingest_lammps(pile / "atoms.dump", pile / "contacts.dump", tmp_path / "pile.nc",
                        attrs={"dt": 0.005, "source": "LAMMPS pile test (tests/io/test_foreign_pile_without_walls.py)"})
    run = grandata.validate(out)
    assert run.sizes["time"] == FRAMES and run.sizes["particle"] == N_PILE + int(WIDTH)
    for v in ("wall_x", "wall_vx", "spring_x"):
        assert v not in run
    said = " ".join(notes(run))
    assert "no top wall" in said and "v_x" in said and "no spring" in said
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        m = measures.compute(run).load()
    left = [str(w.message) for w in caught if issubclass(w.category, measures.core.MeasureLeftOut)]
    assert left and "v_x: the run has no top wall" in left[0]
    assert set(m.data_vars) >= {"f_plr", "w2b0", "f_bc"} and "v_x" not in m
    assert "v_x" in m.attrs["grandata_left_out"]
    with pytest.raises(ValueError, match="v_x.*no top wall"):
        measures.compute(run, names=["v_x"])

    # references from the dump text
    frames, contacts = _read_dumps(pile)
    types = frames[0]["type"].astype(int)
    role = np.where(types == 3, 1, 0)
    sysm = role == 0
    r = frames[0]["radius"]

    def system_edges(cs):
        return {e: w for e, w in cs.items() if sysm[e[0]] and sysm[e[1]]}

    n_checked = 0
    for t in range(FRAMES - 1):
        fn0, fn1 = system_edges(contacts[t]), system_edges(contacts[t + 1])
        # f_bc: fn of the contacts of FN(t) absent from FN(t+1)
        assert m.f_bc.values[t] == pytest.approx(sum(w for e, w in fn0.items() if e not in fn1),
                                                  rel=1e-12, abs=1e-15)
        # W2B0 by gudhi (PD0) and POT (W2)
        assert m.w2b0.values[t] == pytest.approx(gudhi_w2(gudhi_pd0(fn0), gudhi_pd0(fn1)),
                                                  rel=1e-9, abs=1e-12)
        # f_plr: threshold sweep + networkx; periodic x cut at 0 (minimal image drops)
        x = np.mod(frames[t]["x"], WIDTH)
        dfn = {e: w for e, w in ref_dfn(fn0, fn1).items() if abs(x[e[0]] - x[e[1]]) <= WIDTH / 2}
        nodes = [p for p in range(sysm.size) if sysm[p]]
        want = ref_percolation(dfn, nodes, {p for p in nodes if x[p] < r[p]},
                               {p for p in nodes if x[p] > WIDTH - r[p]})
        got = m.f_plr.values[t]
        assert (math.isnan(want) and math.isnan(got)) or got == pytest.approx(want, rel=1e-12)
        n_checked += 1
    assert n_checked == FRAMES - 1
    assert np.isfinite(m.w2b0.values[:-1]).all() and (m.w2b0.values[:-1] > 0).any()
    assert np.isfinite(m.f_plr.values[:-1]).any(), "the pile's DFN never percolates"


def test_ingest_cli_accepts_a_run_without_wall_or_spring(pile: Path, tmp_path: Path) -> None:
    out = tmp_path / "pile.nc"
    cmd = [sys.executable, "-m", "grandata.cli", "ingest", "lammps", str(pile / "atoms.dump"),
           str(pile / "contacts.dump"), "-o", str(out), "--attr", "dt=0.005"]
    res = subprocess.run(cmd, capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    assert res.stdout.startswith(f"grandata ingest: wrote {out}: {FRAMES} frames")
    assert "note: no top wall" in res.stderr
    again = subprocess.run(cmd, capture_output=True, text=True)
    assert again.returncode == 1 and "exists" in again.stderr
    assert subprocess.run(cmd + ["--force", "-q"], capture_output=True).returncode == 0
    meas = subprocess.run([sys.executable, "-m", "grandata.cli", "measures", str(out), "-o",
                           str(tmp_path / "m.nc")], capture_output=True, text=True)
    assert meas.returncode == 0, meas.stderr
    assert "v_x" in meas.stderr and "no top wall" in meas.stderr  # what it left out, and why
    assert "f_plr" in meas.stdout


def test_report_of_a_run_without_top_wall(tmp_path: Path) -> None:
    """The bring-your-own case end to end: no top wall, so no v_x and no offline slip; the
    report says what it left out and exits 0 (it crashed with KeyError 'v_x', rc 70)."""
    from grandata.events.analysis import analyze_file
    from grandata.measures.stage import measure_file
    from grandata.models import model_file
    from grandata.sim.engine import new_instance

    lmp = new_instance()
    try:
        lmp.commands_list(pile_input(tmp_path, frames=300))
    finally:
        lmp.close()
    run = ingest_lammps(tmp_path / "atoms.dump", tmp_path / "contacts.dump", tmp_path / "p.nc",
                        attrs={"dt": 0.005})
    measure_file(run, tmp_path / "m.nc")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        model_file(tmp_path / "m.nc", tmp_path / "n.nc")
        analyze_file(tmp_path / "n.nc", tmp_path / "e.nc")
    res = subprocess.run([sys.executable, "-m", "grandata.cli", "report", str(tmp_path / "e.nc"),
                          "-o", str(tmp_path / "rep"), "--run", str(run)],
                         capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    html = (tmp_path / "rep" / "report.html").read_text()
    assert "no v_x (no top wall)" in html and "Model diagnostics (whole run)" in html
    assert "fig03_vx_samples not drawn" in html
    # the diagnostics ran on the NME after the burn-in of the whole run: 300 - 100 samples
    # (minus the last pair frame for the pair measures' NaN)
    assert "nme_w2b0" in html and "nme_uc_w2b0" in html
