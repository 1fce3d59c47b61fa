"""Write the notebooks of this folder from their cell sources, and execute them.

``python notebooks/make_notebooks.py`` writes the notebooks from the cells below;
``python notebooks/make_notebooks.py --execute`` also runs them (nbclient, the inline
backend) and saves their outputs in the files, figures included, so that a reader sees the
plots without running anything. Run it after editing a cell (a test checks that the
committed notebooks hold exactly these cells and one image per figure cell).

* ``paper_analysis.ipynb`` -- the paper's analysis on a short demo run;
* ``bring_your_own_data.ipynb`` -- a LAMMPS example grandata did not write (LAMMPS'
  ``examples/pour/in.pour.2d``, at small size), dumped, ingested and analysed.

The test suite executes both with nbmake; ``GRANDATA_NOTEBOOK_FRAMES`` sets how many frames
the paper notebook's run records.
"""
from __future__ import annotations

from pathlib import Path

import argparse

import nbformat as nbf

HERE = Path(__file__).resolve().parent

#: cell kinds: "md" (markdown), "code", "fig" (code that draws figures: tagged "figure",
#: and the tests require an image output from it)
PAPER_CELLS = [
("md", """# The paper's analysis, step by step

This notebook follows Bretz, Kondic & Kramar, *Stochastic methods for slip prediction in a
sheared granular system*, in the paper's order, with grandata's public API only:

1. a DEM run of the sheared layer (sec. II.A) and its raw netCDF dataset;
2. the measures $v_x$, $f_{plr}$, W2B0, $f_{bc}$ (sec. II.B), computed lazily;
3. the offline slips (sec. II.C.1);
4. the models and their normalized one-step errors (NME, sec. II.C.2–3);
5. online detection, the $T_e$ scan, matching, rates, advance notice (sec. III).

It runs on a small run (the demo scene, shortened) so that it executes in the test suite;
point `RUN` at your own run to analyse it."""),
("code", """import os
import tempfile
from pathlib import Path

import numpy as np
%matplotlib inline

import grandata
from grandata import measures, models, events
from grandata.pipeline import fingerprint
from grandata.report import figures
from grandata.schema import load_schema
from grandata.sim import load_scene

FRAMES = int(os.environ.get("GRANDATA_NOTEBOOK_FRAMES", "25000"))
# the cached run is keyed by everything it depends on (scene, frames, grandata and schema
# versions): a file left by an older grandata or another scene is never reused
KEY = fingerprint("notebook run", {**load_scene("demo").fingerprint_params(), "frames": FRAMES,
                                   "grandata": grandata.__version__,
                                   "schema": load_schema("raw")["version"]})
RUN = Path(os.environ.get("GRANDATA_NOTEBOOK_RUN",
                          Path(tempfile.gettempdir()) / f"grandata_notebook_{KEY}.nc"))"""),
("md", """## 1. The run (sec. II.A)

`grandata.sim.simulate` builds the LAMMPS set-up from a scene (here the packaged demo
scene: 400 disks, the paper's non-dimensional values), prepares or reuses the pre-sheared
state, and streams each output frame into a netCDF file of the raw schema."""),
("code", """if not RUN.exists():
    from grandata.sim import simulate
    simulate("demo", RUN, frames=FRAMES, progress=False)
run = grandata.open_run(RUN)          # lazy: dask chunks along time, sample-validated
run"""),
("fig", """figures.fig1a_snapshot(run, frame=0)"""),
("md", """## 2. Measures (sec. II.B)

`measures.compute` returns a lazy dataset: nothing is read or computed until `.load()`.
Pair measures ($f_{plr}$, W2B0, $f_{bc}$) use frames $t$ and $t+1$ and are NaN at the last frame."""),
("code", """lazy = measures.compute(run, names=["v_x", "wall_x", "f_plr", "w2b0", "f_bc"])
print(lazy.w2b0.data)   # a dask array: the graph, not the numbers
meas = lazy.load()
meas"""),
("md", """The building blocks work on single frames too: the PD0 diagram of a force network and
the exact W2 distance between consecutive diagrams."""),
("code", """def frame_network(k):
    fr = run.isel(time=k).load()
    n = int(fr.n_contacts)
    i, j, w = fr.contact_i.values[:n], fr.contact_j.values[:n], fr.fn.values[:n]
    system = fr.role.values == 0
    keep = system[i] & system[j]
    return i[keep], j[keep], w[keep]

d0 = measures.persistence_diagram(*frame_network(0))
d1 = measures.persistence_diagram(*frame_network(1))
print(len(d0), "points in PD0(0); W2 to PD0(1):", measures.wasserstein(d0, d1))
assert np.isclose(measures.wasserstein(d0, d1), meas.w2b0.values[0])"""),
("md", """## 3. Offline slips (sec. II.C.1)

$|v_x| > v_l = 2\\times10^{-3}$ flags a slip; its start is the last time before with
$|v_x| < v_s = 2.5\\times10^{-4}$; it ends when $|v_x|$ and its mean over the next 50 outputs
are both below $v_l$."""),
("code", """slips = events.offline_slips(meas.v_x)
slips"""),
("fig", """import matplotlib.pyplot as plt

fig, axes = plt.subplots(4, 1, figsize=(8, 7), sharex=True, layout="constrained")
for ax, name in zip(axes, ("v_x", "f_plr", "w2b0", "f_bc")):
    ax.plot(meas[name].values, lw=0.5)
    ax.set_ylabel(f"{name} ({meas[name].attrs.get('grandata_unit', '1')})")
for s in slips["start"]:
    for ax in axes:
        ax.axvline(s, color="red", lw=0.5, alpha=0.5)
axes[-1].set_xlabel("t (outputs)")
fig.suptitle("the measures; red: offline slip starts (sec. II.C.1)");"""),
("md", """## 4. Models and NME (sec. II.C.2–3)

The paper's three models as presets: $v_x$ (2 harmonics + level, $\\delta = 0.6$), $f_{plr}$
(2 harmonics + linear trend, $\\delta = 0.93$), W2B0 (2 harmonics + exponential level by an
EKF, $\\delta = 0.67$); the dominant frequency comes from the FFT of the first 10 % of the
signal. `run_dataset` runs both paths: the discount filter and statsmodels'
UnobservedComponents. It returns the NME tree (what `grandata models` writes to NME.nc): the
measures at its root and one group per model output, `nme["dlm/v_x"]`, `nme["uc/w2b0"]`, with
the series `nme`, `f`, `q` and the model's spec in the group's attributes."""),
("code", """for m in ("v_x", "f_plr", "w2b0"):
    print(m, models.preset(m))
nme = models.run_dataset(meas, {m: m for m in ("v_x", "f_plr", "w2b0")})
[g.path for g in nme.leaves]"""),
("fig", """stick = models.dataset.stick_from_offline_slips(nme.ds)
for m in ("v_x", "f_plr", "w2b0"):
    print(m, models.diagnostics(nme[f"dlm/{m}"]["nme"].values, stick, burn_in=100))
models.plot_diagnostics(nme["dlm/v_x"]["nme"].values, stick, burn_in=100, title="NME of v_x (DLM)")"""),
("md", """## 5. Online detection and the paper's analysis (sec. III)

An event starts when $|e_{t-1}| < T_e \\le |e_t|$ and ends once $|e|$ stayed below $T_e$ for
$m + 1 = 26$ outputs. `analyze` scans $T_e$ for every NME, finds its peak $T_e^c$, matches
the events with the offline slips and between measures, and computes the rates, $T_e^m$,
advance notices and classes."""),
("code", """an = events.analyze(nme)
an.summary()"""),
("code", """an.cross_detection("dlm")"""),
("code", """figs, skipped = figures.all_figures(an, run=run)
print("drawn:", list(figs))
print("skipped:", skipped)"""),
("fig", """from IPython.display import display

for stem in ("fig07_detection_counts", "fig09_rates", "fig12_advance_notice"):
    if stem in figs:          # a figure the run has no data for is skipped, with its reason
        display(figs[stem])
    else:
        print(stem, "skipped:", skipped[stem])"""),
("md", """## 6. Forecast skill: every threshold, against null models

$T_e^c$ is one operating point. `grandata.skill` judges each |NME| as a forecaster over every
threshold: an alarm raised when the score is $\ge T$ covers the next $H$ outputs; the
Molchan diagram plots the fraction of slips missed $\nu$ against the fraction of stick time
in alarm $\tau$; the area skill is $1 -$ the area under it (random alarms: 0.5). The
renewal null knows only the time since the last slip. An event credits only its first
slip (its leader); the matched-point table reads every quantity at equal $r_{fp}$, $r_{tp}$
or alarm fraction. (`grandata skill EVENTS.nc -o SKILL.nc` writes the same dataset.)"""),
("code", """from grandata import skill

sk = skill.skill_dataset(an, n_boot=500)
skill.area_table(sk, horizons=list(sk["horizon"].values))"""),
("code", """skill.points_table(sk, "leader", "paper")"""),
("fig", """from grandata.report import figures_skill

display(figures_skill.molchan_figure(sk, 50))
display(figures_skill.area_vs_horizon_figure(sk))"""),
("md", """The same analysis as a netCDF file, for other tools (schema 2.0: one group
`<path>/<measure>` per NME, holding its series and its tables):"""),
("code", """out = RUN.with_name(RUN.stem + "_events.nc")
if out.exists():
    out.unlink()
grandata.io.write_dataset(an.to_datatree(nme), out)
tree = grandata.open_events(out)
print(out.name, [g for g in tree.groups if g.count("/") == 2])"""),
("md", """## 7. Beyond the paper: a fused warning (`grandata predict`)

One score from all measures: a logistic regression on causal features (each |NME| and its
recent maximum, the measures' rolling variance, kurtosis and autocorrelation, the time since
the last slip, the spring force), for "a slip starts within $H$ outputs". Trained here on
this one run and scored on it, so its skill is **in-sample** (an upper bound): judge it on
runs it was not trained on, as `grandata predict train RUN_DIRS... -o MODEL.json` and
`grandata predict score MODEL.json RUN_DIR -o SCORE.nc` do (docs/science/prediction.md: on
held-out demo seeds it does not beat the renewal null). The model file is JSON data; the
same score runs live with `[live] fused_model`."""),
("code", """from grandata import predict

H = 50
model = predict.train([out], horizon=H)
fused = predict.score_dataset(model, out)["fused_score"].values
slips = an.slips[["start", "end"]].to_numpy()


def area(score):
    return round(float(skill.area_skill(skill.molchan(score, slips, H))), 3)


print("area skill at H = 50 -- fused warning (in-sample):", area(fused))
for m in ("v_x", "f_plr", "w2b0"):
    print(f"  |NME| of {m} (discount path):", area(np.abs(nme[f"dlm/{m}"]["nme"].values)))"""),
]


BYOD_CELLS = [
("md", """# Bring your own data: a LAMMPS example grandata did not write

grandata is not tied to its own simulation. Any 2D DEM run whose particles and contacts
LAMMPS can dump goes through the same measures and models. Here the run is one of LAMMPS'
own granular examples, `examples/pour/in.pour.2d` (granular disks poured into a container,
Hertzian contacts with history, container walls made by `fix wall/gran`), at small size:
300 disks in a box 30 wide instead of 1,000 in 100. After they settle, gravity is tilted
so that the pile slumps against the right wall: its force network reorganizes, which is
what the measures see.

There is **no top wall and no spring** here: grandata ingests the run anyway, computes
what the data allows ($f_{plr}$, W2B0, $f_{bc}$) and says what it leaves out and why
($v_x$ needs a top wall)."""),
("code", """import tempfile
import warnings
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
%matplotlib inline

import grandata
from grandata import events, measures, models
from grandata.io.lammps_dump import ingest_lammps
from grandata.sim.engine import new_instance   # LAMMPS' Python module, libmpi loaded first

WORK = Path(tempfile.mkdtemp(prefix="grandata_byod_"))
EVERY, FRAMES = 40, 600"""),
("md", """## 1. Run the LAMMPS example and dump it

The input below is `in.pour.2d` with three changes: a smaller box and fewer particles; a
tilted gravity once they have settled; and, for the recorded part, the two dumps grandata
reads -- the atoms (`dump custom`) and the contacts (`compute property/local` +
`compute pair/local` in a `dump local`), exactly as `grandata.io.lammps_dump` documents."""),
("code", """pour_2d = f\"\"\"
dimension       2
atom_style      sphere
boundary        f fm p
newton          off
comm_modify     vel yes
region          reg block 0 30 0 40 -0.5 0.5 units box
create_box      1 reg
neighbor        0.2 bin
neigh_modify    delay 0
pair_style      gran/hertz/history 4000.0 NULL 100.0 NULL 0.5 0
pair_coeff      * *
timestep        0.001
fix             1 all nve/sphere
fix             2 all gravity 1.0 spherical 0.0 -180.0
fix             xwalls all wall/gran hertz/history 4000.0 NULL 100.0 NULL 0 1 xplane 0 30
fix             ywalls all wall/gran hertz/history 4000.0 NULL 100.0 NULL 0 1 yplane 0 NULL
region          slab block 1.0 29.0 30 34.5 -0.5 0.5 units box
fix             ins all pour 300 1 4767548 vol 0.4 10 diam range 0.5 1.0 region slab
fix             3 all enforce2d
thermo_modify   lost error
run             20000
unfix           ins
# tilt gravity by 30 degrees: the pile slumps towards the right wall
unfix           2
fix             2 all gravity 1.0 vector 0.5 -0.866 0.0
compute         forces all pair/local force p4 cutoff radius
compute         pairs  all property/local patom1 patom2 cutoff radius
dump            atoms    all custom {EVERY} {WORK}/atoms.dump id type radius x y vx vy omegaz
dump            contacts all local  {EVERY} {WORK}/contacts.dump c_pairs[1] c_pairs[2] c_forces[1] c_forces[2]
dump_modify     atoms    format float %.17g
dump_modify     contacts format float %.17g
run             {EVERY * (FRAMES - 1)}
\"\"\"
lmp = new_instance()
try:
    lmp.commands_string(pour_2d)
    print(lmp.get_natoms(), "disks;", lmp.version())
finally:
    lmp.close()"""),
("md", """## 2. Ingest

One type of disk, all of them "system" particles (role 0): `types={1: 0}`. The container
walls are `fix wall/gran`, not particles, so the run has no wall particles at all; the
box is not periodic in x. `dt` is the example's time step; the time unit is LAMMPS' `lj`
time, so the paper's SI scales do not apply: we say so in the file's attributes.

The example's contact law has no `limit_damping`, so its damping can make a normal force
slightly attractive; grandata refuses such forces unless asked (`clip_attractive=True`
stores `max(fn, 0)`), because a negative force on a force-network edge has no meaning
for the measures."""),
("code", """run_path = WORK / "pour.nc"
ingest_lammps(WORK / "atoms.dump", WORK / "contacts.dump", run_path, types={1: 0},
              clip_attractive=True,
              attrs={"dt": 0.001, "source": "LAMMPS examples/pour/in.pour.2d (small, tilted)",
                     "grandata_unit_d": "1 1", "grandata_unit_m": "1 1",
                     "grandata_unit_tau_c": "1 1"})
run = grandata.open_run(run_path)
for note in grandata.schema.notes(run):
    print("note:", note)
run"""),
("fig", """from grandata.report import figures

figures.fig1a_snapshot(run, frame=0)"""),
("md", """## 3. Measures: what the data allows

The default measures are `v_x, wall_x, f_plr, w2b0, f_bc, n_contacts`; without a top wall
`v_x` and `wall_x` cannot be computed, and `compute` says so (a warning, and the attribute
`grandata_left_out`)."""),
("code", """with warnings.catch_warnings(record=True) as caught:
    warnings.simplefilter("always")
    meas = measures.compute(run).load()
for w in caught:
    print(type(w.message).__name__, ":", w.message)
for name in meas.data_vars:
    print(f"{name}: finite in {int(np.isfinite(meas[name].values).sum())} of {meas.sizes['time']} frames")
meas"""),
("fig", """fig, axes = plt.subplots(3, 1, figsize=(8, 6), sharex=True, layout="constrained")
for ax, name in zip(axes, ("f_plr", "w2b0", "f_bc")):
    ax.plot(meas.time.values, meas[name].values, lw=0.7)
    ax.set_ylabel(name)
axes[-1].set_xlabel("t (LAMMPS lj time)")
fig.suptitle("force-network measures of the slumping pile");"""),
("md", """## 4. Models and their normalized errors

The paper's presets for the measures present ($f_{plr}$: 2 harmonics + linear trend,
W2B0: 2 harmonics + exponential level), on both paths. Without $v_x$ there are no offline
slips to pick stick windows from, so the statsmodels fit uses its default window (a
warning says so)."""),
("code", """with warnings.catch_warnings(record=True) as caught:
    warnings.simplefilter("always")
    nme = models.run_dataset(meas)
for w in caught:
    print(type(w.message).__name__, ":", w.message)
[g.path for g in nme.leaves]"""),
("md", """## 5. Online events

The threshold detector and the $T_e$ scan need only the NME. What needs offline slips
(matching, rates, advance notice) is left out, and the warning names it.

$f_{plr}$ is NaN where the differential force network does not connect the left and the
right wall (a NaN is "does not percolate", never a silent 0): in this container that is
most frames, so its NME has too few values for a scan. W2B0 is defined in every frame
pair; we analyse its NME on both model paths."""),
("code", """with warnings.catch_warnings(record=True) as caught:
    warnings.simplefilter("always")
    an = events.analyze(nme, keys=["w2b0", "uc_w2b0"], burn_in=50)
for w in caught:
    print(type(w.message).__name__, ":", w.message)
an.summary()[["Te_c", "n_events"]]"""),
("fig", """fig, axes = plt.subplots(2, 1, figsize=(8, 5), layout="constrained")
for ax, key, group in zip(axes, ("w2b0", "uc_w2b0"), ("dlm/w2b0", "uc/w2b0")):
    e = np.abs(nme[group]["nme"].values)
    ax.semilogy(e, lw=0.6, color="k")
    ax.axhline(an.Te_c[key], color="red", lw=0.8, label=f"$T_e^c$ = {an.Te_c[key]:.3g}")
    for _, ev in an.events[key].iterrows():
        ax.axvspan(ev["start"], ev["end"], color="orange", alpha=0.3)
    ax.set_ylabel(f"|NME| of {key}")
    ax.legend(loc="upper right", fontsize="small")
axes[-1].set_xlabel("t (outputs)")
fig.suptitle("online events at $T_e^c$ (orange)");"""),
("md", """## 6. The report

The same report as `grandata report` (or the last stage of `grandata demo`) writes: the
figures and tables this run allows, and, for each one left out, the reason (no top wall,
so no $v_x$ and no offline slips)."""),
("code", """from grandata.io import open_run, write_dataset
from grandata.report.build import build_report

write_dataset(an.to_datatree(nme), WORK / "events.nc")
html = build_report(an, WORK / "report", run=open_run(run_path))
print(html.relative_to(WORK), f"{html.stat().st_size:,} bytes;", "no v_x (no top wall)" in html.read_text())"""),
("md", """## 7. Take it to OVITO, ASE or MDAnalysis

`grandata export` (or `grandata.io.export.export_run`) writes the run for the tools people
look at particles with; the contacts come along as a LAMMPS `dump local` that OVITO loads
as bonds."""),
("code", """from grandata.io.export import export_run

print([p.name for p in export_run(run_path, WORK / "pour.extxyz", "extxyz", frames="0:50")])
import matplotlib
assert "inline" in matplotlib.get_backend(), matplotlib.get_backend()  # figures shown inline"""),
]

NOTEBOOKS = {"paper_analysis.ipynb": PAPER_CELLS, "bring_your_own_data.ipynb": BYOD_CELLS}


def notebook(cells: list[tuple[str, str]]) -> nbf.NotebookNode:
    """A notebook of the given cells (figure cells tagged ``figure``)."""
    nb = nbf.v4.new_notebook()
    nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3",
                                 "language": "python"}
    for kind, src in cells:
        if kind == "md":
            nb.cells.append(nbf.v4.new_markdown_cell(src))
        else:
            cell = nbf.v4.new_code_cell(src)
            if kind == "fig":
                cell.metadata["tags"] = ["figure"]
            nb.cells.append(cell)
    return nb


def build(execute: bool = False, names: list[str] | None = None, timeout: int = 1800) -> None:
    """Write the notebooks; with ``execute``, run them and keep their outputs."""
    for name, cells in NOTEBOOKS.items():
        if names and name not in names:
            continue
        nb = notebook(cells)
        if execute:
            from nbclient import NotebookClient

            NotebookClient(nb, timeout=timeout, kernel_name="python3",
                           resources={"metadata": {"path": str(HERE)}}).execute()
            for cell in nb.cells:  # outputs are what a reader sees; timings are noise
                cell.metadata.pop("execution", None)
        nbf.write(nb, HERE / name)
        print(f"wrote {HERE / name}{' (executed)' if execute else ''}")


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--execute", action="store_true",
                    help="run the notebooks and save their outputs (figures included)")
    ap.add_argument("names", nargs="*", help="notebooks to write (default: all)")
    a = ap.parse_args()
    build(execute=a.execute, names=a.names or None)
