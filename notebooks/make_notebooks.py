"""Write the notebooks of this folder from their cell sources (run after editing a cell).

The notebooks are executed by the test suite (``pytest`` runs them with nbmake) on a tiny
run, so they never rot; ``GRANDATA_NOTEBOOK_FRAMES`` sets how many frames that run records.
"""
from __future__ import annotations

from pathlib import Path

import nbformat as nbf

HERE = Path(__file__).resolve().parent

CELLS = [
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
import matplotlib
matplotlib.use("Agg")  # figures are returned, and displayed by the notebook front end

import grandata
from grandata import measures, models, events
from grandata.report import figures

FRAMES = int(os.environ.get("GRANDATA_NOTEBOOK_FRAMES", "25000"))
RUN = Path(os.environ.get("GRANDATA_NOTEBOOK_RUN",
                          Path(tempfile.gettempdir()) / f"grandata_notebook_{FRAMES}.nc"))"""),
("md", """## 1. The run (sec. II.A)

`grandata.sim.simulate` builds the LAMMPS set-up from a scene (here the packaged demo
scene: 400 disks, the paper's non-dimensional values), prepares or reuses the pre-sheared
state, and streams each output frame into a netCDF file of the raw schema."""),
("code", """if not RUN.exists():
    from grandata.sim import simulate
    simulate("demo", RUN, frames=FRAMES, progress=False)
run = grandata.open_run(RUN)          # lazy: dask chunks along time, sample-validated
run"""),
("code", """figures.fig1a_snapshot(run, frame=0)"""),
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
("md", """## 4. Models and NME (sec. II.C.2–3)

The paper's three models as presets: $v_x$ (2 harmonics + level, $\\delta = 0.6$), $f_{plr}$
(2 harmonics + linear trend, $\\delta = 0.93$), W2B0 (2 harmonics + exponential level by an
EKF, $\\delta = 0.67$); the dominant frequency comes from the FFT of the first 10 % of the
signal. `run_dataset` runs both paths: the discount filter and statsmodels'
UnobservedComponents."""),
("code", """for m in ("v_x", "f_plr", "w2b0"):
    print(m, models.preset(m))
nme = models.run_dataset(meas, {m: m for m in ("v_x", "f_plr", "w2b0")})
[v for v in nme.data_vars if v.startswith("nme_")]"""),
("code", """stick = models.dataset.stick_from_offline_slips(nme)
for v in ("nme_v_x", "nme_f_plr", "nme_w2b0"):
    print(v, models.diagnostics(nme[v].values, stick, burn_in=100))
models.plot_diagnostics(nme.nme_v_x.values, stick, burn_in=100, title="NME of v_x (DLM)")"""),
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
("code", """from IPython.display import display

for stem in ("fig07_detection_counts", "fig09_rates", "fig12_advance_notice"):
    if stem in figs:          # a figure the run has no data for is skipped, with its reason
        display(figs[stem])
    else:
        print(stem, "skipped:", skipped[stem])"""),
("md", """The same analysis as a netCDF file (an `event_*` dimension per table), for other tools:"""),
("code", """out = RUN.with_name(RUN.stem + "_events.nc")
if out.exists():
    out.unlink()
grandata.io.write_dataset(an.to_dataset(nme), out)
grandata.validate(out)
print(out)"""),
]


def build() -> None:
    nb = nbf.v4.new_notebook()
    nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3",
                                 "language": "python"}
    for kind, src in CELLS:
        nb.cells.append(nbf.v4.new_markdown_cell(src) if kind == "md"
                        else nbf.v4.new_code_cell(src))
    nbf.write(nb, HERE / "paper_analysis.ipynb")


if __name__ == "__main__":
    build()
