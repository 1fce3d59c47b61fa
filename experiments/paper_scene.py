"""Calibration of the paper scene (issue 11): one row per reading of the paper's sec. II.A.

Each *reading* is the paper scene (``grandata/scenes/paper.toml``: 2,500 disks, width 50)
with a few keys changed -- a way the text can be read where it leaves something open. Every
reading is simulated on LAMMPS, its measures computed, and the raw run's physical
observables measured (never the analysis' results):

* the dominant angular frequency of ``v_x``, ``f_plr`` and W2B0 in the stick windows
  (:func:`grandata.regime.stick_frequency`: Welch spectrum of linearly detrended,
  Hann-tapered segments lying wholly between offline slips), with the share of the power
  in the band that holds the paper's value;
* the offline slips (paper's rule, v_l = 2e-3, v_s = 2.5e-4, 50 outputs): count per 1e4
  outputs, median duration, median wall displacement;
* the 99th percentile of ``|v_x|`` in the stick windows, against v_l;
* the mean overlap of touching system particles (from positions, in d), which the paper
  says is "of the same order of magnitude" as the numerical value of p;
* the cost per output (wall seconds of the recording / outputs).

Run: ``nice .venv/bin/python experiments/paper_scene.py READING [READING ...]`` runs
those readings (``--list`` shows them; ``all`` runs every one not yet measured), then
``--table`` writes ``experiments/results/paper_scene.md`` and ``paper_scene.json`` from every
reading measured so far. Runs live in ``$GRANDATA_SCRATCH`` (default: ``grandata-scratch`` in
the system's temporary folder, outside the repository): the raw run (~160 KB per output while recording) is deleted once
its measures and observables are written; ``measures.nc`` (a few MB) is kept there. A
reading interrupted at any point resumes where it stopped (``simulate(resume=True)``).
"""
from __future__ import annotations

import argparse
import datetime as _dt
import json
import math
import os
import shutil
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))  # _scratch
from _scratch import scratch as _scratch  # noqa: E402
#: where the table and the per-reading JSON go (GRANDATA_CALIB_RESULTS overrides, e.g. to
#: run the calibration from a frozen checkout while the repository moves on)
RESULTS = Path(os.environ.get("GRANDATA_CALIB_RESULTS", ROOT / "experiments" / "results"))
OUT = RESULTS / "paper_scene"

from grandata.sim import load_scene, simulate  # noqa: E402

PAPER = {"v_x": 0.2476, "f_plr": 0.5401, "w2b0": 0.5387}
V_L, V_S, WINDOW = 2e-3, 2.5e-4, 50
#: band holding the paper's frequency, per measure
BAND = {"v_x": "0.15-0.35", "f_plr": "0.35-0.8", "w2b0": "0.35-0.8"}

#: compute the measures live (True) or from a fully stored run (False: ~16 GB per 1e5 outputs)
LIVE = os.environ.get("GRANDATA_CALIB_LIVE", "1") != "0"

_STORE = {"velocities": False, "rotations": False, "tangential_forces": False,
          "chunk_frames": 500}

#: name -> (what it reads differently, scene overrides, outputs recorded)
READINGS: dict[str, tuple[str, dict[str, Any], int]] = {
    "wall50_out10": ("the reading of release b905932: wall 50 m (rigid row of 50 unit masses), "
                "p force/length in m d/tau_c^2, delta t = 10 dt = 0.2 tau_c, gamma_t/gamma_n = 0.5",
                {}, 100_000),
    "out_100dt": ("one output every 100 steps (delta t = 2 tau_c): the paper's output is ten "
                  "of ours", {"protocol": {"output_every": 100}}, 20_000),
    "wall_1m": ("top wall of total mass 1 m instead of 50 m", {"geometry": {"wall_mass": 1.0}},
                50_000),
    "wall_1m_out_100dt": ("top wall of 1 m and one output every 100 steps (2 tau_c): the wall "
                          "swings on the spring with period 2 pi sqrt(M/k_s) = 55 tau_c = 28 "
                          "outputs", {"geometry": {"wall_mass": 1.0},
                                      "protocol": {"output_every": 100}}, 20_000),
    "k_s_per_particle_out_100dt": (
        "the spring k_n/400 on every top-wall particle (total k_s = 50 k_n/400) and one "
        "output every 100 steps: the same swing period as a 1 m wall",
        {"loading": {"k_spring": 50 * 5.2030233687139145 / 400},
         "protocol": {"output_every": 100}}, 20_000),
    "p_kn": ("p in units of k_n (force per length p k_n = 0.104, 5.2x the load); the spring "
             "starts pre-stretched to 0.2 p L (else ~1e5 tau_c of loading before a slip)",
             {"loading": {"pressure_unit": "k_n", "preload": 0.2}}, 50_000),
    "gamma_t_0": ("no tangential damping (gamma_t = 0; normal damping only)",
                  {"material": {"gamma_t_ratio": 0.0}}, 50_000),
    "narrow_25": ("box 25 d wide (2,500 disks in ~100 rows): half the normal load p L, so "
                  "half the friction drop per slip", {"geometry": {"width": 25.0}}, 50_000),
    "wide_200": ("box 200 d wide (2,500 disks in ~12 rows instead of ~50), spring pre-stretched "
                 "to 0.2 p L", {"geometry": {"width": 200.0}, "loading": {"preload": 0.2}}, 50_000),
    "wide_400": ("box 400 d wide (2,500 disks in ~6 rows), spring pre-stretched to 0.2 p L",
                 {"geometry": {"width": 400.0}, "loading": {"preload": 0.2}}, 50_000),
    "kn_literal": ("k_n = pi^2/2 literally (collision 1.026 tau_c)",
                   {"material": {"k_n": math.pi ** 2 / 2}}, 50_000),
}


def scratch() -> Path:
    return _scratch("paper_scene")


def scene_of(name: str, frames: int | None = None):
    _, over, n = READINGS[name]
    # the readings are overrides of the literal scene (the base they were measured on)
    base = load_scene(os.environ.get("GRANDATA_CALIB_BASE",
                                     str(ROOT / "grandata" / "scenes" / "paper_wall50_out10.toml")))
    tables = {k: dict(v) for k, v in over.items()}
    tables["store"] = {**_STORE, **tables.get("store", {})}
    tables["protocol"] = {**tables.get("protocol", {}), "frames": frames or n}
    return base.replace(name=f"paper-{name}", **tables)


def _mean_overlap(run: Path, n_frames: int = 20) -> dict[str, float]:
    """Mean overlap r_i + r_j - |x_i - x_j| of touching system-system pairs (d)."""
    import netCDF4

    src = run if run.exists() else None
    if src is None:
        return {"mean_overlap": math.nan, "mean_fn": math.nan}
    with netCDF4.Dataset(src) as nc:
        nc.set_auto_mask(False)
        nt = nc.dimensions["time"].size
        L = float(nc.getncattr("box_width"))
        role = nc["role"][:]
        rad = nc["radius"][:]
        ov, fns = [], []
        for t in np.linspace(0, nt - 1, n_frames).astype(int):
            nc_ = int(nc["n_contacts"][t])
            i = nc["contact_i"][t, :nc_].astype(np.int64)
            j = nc["contact_j"][t, :nc_].astype(np.int64)
            fn = np.asarray(nc["fn"][t, :nc_], dtype=float)
            x, y = nc["x"][t, :], nc["y"][t, :]
            sysp = (role[i] == 0) & (role[j] == 0)
            i, j, fn = i[sysp], j[sysp], fn[sysp]
            dx = x[i] - x[j]
            dx -= L * np.round(dx / L)
            d = np.hypot(dx, y[i] - y[j])
            ov.append(rad[i] + rad[j] - d)
            fns.append(fn)
    ov_all, fn_all = np.concatenate(ov), np.concatenate(fns)
    return {"mean_overlap": float(ov_all.mean()), "median_overlap": float(np.median(ov_all)),
            "mean_fn": float(fn_all.mean()), "contacts_per_frame": float(ov_all.size / n_frames)}


def observables(measures_path: Path, meta: dict[str, Any]) -> dict[str, Any]:
    """The calibration observables of one reading, from its measures file."""
    import xarray as xr

    from grandata.events import offline_slips
    from grandata.regime import (stick_frequency, stick_quantile, stick_spectrum,
                                        stick_windows)

    ds = xr.load_dataset(measures_path)
    vx = ds["v_x"].values
    n = vx.size
    slips = offline_slips(vx, V_L, V_S, WINDOW)
    wins = stick_windows(slips, n)
    dur = (slips["end"] - slips["start"] + 1).to_numpy() if len(slips) else np.empty(0)
    wx = ds["wall_x"].values if "wall_x" in ds else None
    disp = (wx[slips["end"].to_numpy()] - wx[slips["start"].to_numpy()]) if (
        wx is not None and len(slips)) else np.empty(0)
    lengths = wins[:, 1] - wins[:, 0]
    seg = 512 if (lengths >= 512).sum() >= 3 else 256
    freqs: dict[str, Any] = {}
    spectra: dict[str, Any] = {}
    for m in ("v_x", "f_plr", "w2b0"):
        if m not in ds:
            continue
        y = ds[m].values
        y = np.where(np.isfinite(y), y, np.nan)
        w = wins.copy()
        w[:, 1] = np.minimum(w[:, 1], n - 1)  # pair measures are NaN at the last frame
        freqs[m] = stick_frequency(y, w, segment=seg).as_dict()
        om, pw, _ = stick_spectrum(y, w, segment=seg)
        tot = np.nansum(pw[om >= 3 * 2 * np.pi / seg])
        spectra[m] = {"omega": om.round(6).tolist(),
                      "power": (pw / tot if tot > 0 else pw).tolist()}
    return {
        "outputs": int(n), "slips": int(len(slips)),
        "slips_per_1e4": 1e4 * len(slips) / n,
        "median_slip_duration": float(np.median(dur)) if dur.size else math.nan,
        "median_slip_displacement": float(np.median(disp)) if disp.size else math.nan,
        "large_slips_gt_1d": int((disp > 1.0).sum()) if disp.size else 0,
        "stick_vx_p99": stick_quantile(vx, wins, 0.99),
        "stick_fraction": float(lengths.sum() / n),
        "median_stick_length": float(np.median(lengths)) if lengths.size else math.nan,
        "segment": seg, "frequency": freqs, "spectra": spectra, **meta,
    }


def run_reading(name: str, keep: bool = False, frames: int | None = None) -> dict[str, Any]:  # noqa: PLR0915 -- simulate, measure, observe: one protocol
    from grandata import open_run
    from grandata.measures import evaluate

    desc, over, n = READINGS[name]
    scene = scene_of(name, frames)
    work = scratch() / name
    work.mkdir(parents=True, exist_ok=True)
    run = work / "run.nc"
    mpath = work / "measures.nc"
    state_path = work / "state.json"
    state = json.loads(state_path.read_text()) if state_path.exists() else {}
    if LIVE and not mpath.exists():
        # the raw run keeps 20 frames (for the overlap), not ~160 KB x every output
        scene = scene.replace(store={"frames": "every", "every": max(1, scene.protocol.frames // 20)})
    if "scene" not in state and not mpath.exists():
        # the scene that runs, recorded before it runs: a row's metadata comes from it,
        # never from today's base scene (issue 22: two rows recorded another scene)
        state["scene"] = scene.to_dict()
        state_path.write_text(json.dumps(state, indent=1, default=str))
    if not mpath.exists() and LIVE:
        # the measures are computed live, in the recorder's writer process, beside LAMMPS
        from grandata.live import LiveConfig, live_paths

        cfg = LiveConfig(measures=["v_x", "v_y", "wall_x", "f_plr", "w2b0"], models={},
                         store=scene.store, echo=False)
        timings = {}
        t0 = time.perf_counter()
        simulate(scene, run, resume=cfg.frames_done(run) > 0, progress=sys.stderr.isatty(),
                 timings=timings, live=cfg)
        state["simulate_s"] = time.perf_counter() - t0
        state["timings"] = timings
        state["measures_s"] = 0.0  # live, overlapped with the simulation
        state.update(_mean_overlap(run))
        state_path.write_text(json.dumps(state, indent=1))
        os.replace(live_paths(run)["measures"], mpath)
        shutil.rmtree(live_paths(run)["state"], ignore_errors=True)
        live_paths(run)["warnings"].unlink(missing_ok=True)
    if not mpath.exists():
        if not run.exists():
            timings: dict[str, float] = {}
            parts = run.with_name(run.name + ".parts")
            t0 = time.perf_counter()
            simulate(scene, run, resume=parts.exists(), progress=sys.stderr.isatty(),
                     timings=timings)
            state["simulate_s"] = time.perf_counter() - t0
            state["timings"] = timings
            state_path.write_text(json.dumps(state, indent=1))
        state.update(_mean_overlap(run))
        state_path.write_text(json.dumps(state, indent=1))
        t0 = time.perf_counter()
        ds = open_run(run)
        res = evaluate(ds, ["v_x", "wall_x", "f_plr", "w2b0"], progress=sys.stderr.isatty())
        tmp = mpath.with_name(mpath.name + ".tmp")
        res.to_netcdf(tmp)
        os.replace(tmp, mpath)
        ds.close()
        state["measures_s"] = time.perf_counter() - t0
        state_path.write_text(json.dumps(state, indent=1))
    if not keep:
        for p in (run, run.with_name(run.name + ".parts"), run.with_name(run.name + ".lammps")):
            if p.is_dir():
                shutil.rmtree(p)
            elif p.exists():
                p.unlink()
    tm = state.get("timings", {})
    if "scene" not in state:
        raise RuntimeError(f"{state_path}: no record of the scene that ran (measured before the "
                           f"scene was recorded); re-run the reading")
    ran = load_scene(state["scene"])
    frames_done = ran.protocol.frames
    meta = {
        "reading": name, "description": desc, "overrides": over,
        "output_every": ran.protocol.output_every, "dt": ran.protocol.dt,
        "wall_mass": ran.geometry.wall_mass, "width": ran.geometry.width,
        "force_per_length": ran.force_per_length, "k_n": ran.material.k_n,
        "gamma_t_ratio": ran.material.gamma_t_ratio, "scene": state["scene"],
        "mean_overlap": state.get("mean_overlap", math.nan),
        "median_overlap": state.get("median_overlap", math.nan),
        "mean_fn": state.get("mean_fn", math.nan),
        "contacts_per_frame": state.get("contacts_per_frame", math.nan),
        "record_ms_per_output": 1e3 * tm["record"] / frames_done if "record" in tm else math.nan,
        "measures_live": bool(state.get("measures_s", 1.0) == 0.0),
        "prepare_s": tm.get("prepare", math.nan),
        "measures_s": state.get("measures_s", math.nan),
        "measured": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
    }
    obs = observables(mpath, meta)
    OUT.mkdir(parents=True, exist_ok=True)
    (OUT / f"{name}.json").write_text(json.dumps(obs, indent=1, default=str))
    return obs


#: what the table says, in words (measured 2026-12-15; the numbers are the table's)
FINDINGS = """
## What the readings show

* **Two time scales set the stick regime, and the paper's numbers constrain them
  inconsistently.** After each slip the top wall swings on the spring. With the 50 m wall of
  release b905932 that swing has nearly the free period 2 pi sqrt(M / k_s) = 390 tau_c
  (~1,700 outputs at delta t = 0.2 tau_c) and it dominates the stick spectrum of v_x (67 % of
  its power below 0.05 rad/output, the peak at the search floor). The wall's contact mode is
  there too, as a line at 0.26-0.27 rad/output three times above the background -- the
  paper's v_x frequency, 0.2476 -- but it carries 4 % of the power, and f_plr and W2B0 show
  no line near 0.54.
* **Slip rate.** At the literal delta t = 10 dt = 0.2 tau_c the layer slips 1.4 times per 1e4
  outputs (70 per 5e5; the paper: "hundreds"), with slips ~1,700 outputs long; a narrower box
  (25 d, half the load) doubles that (2.0 per 1e4, slips ~700 outputs); without tangential
  damping it slips less (0.6). At delta t = 2 tau_c (one output every 100 steps) the same
  layer slips 12 times per 1e4 (600 per 5e5) with slips ~110 outputs long, and the wall's
  x position over 10,000 outputs looks like the paper's fig. 1b.
* **A light wall.** With a top wall of 1 m (the paper does not give its mass) and
  delta t = 2 tau_c the slips are short (median 38 outputs), 15.5 per 1e4, and the stick rings
  after each slip; f_plr and W2B0 then have a sharp line at 0.172 rad/output (59 and 10
  times the background) at 1.6 times the v_x line (0.110), as the paper's measures sit at
  2.2 times v_x's -- but 2-3 times below the paper's frequencies. The v_x line is weak (6
  times the background over these 2e4 outputs; 3 times, and at 0.086, over the first 1e4 in
  the slow test), so the stable observables of this reading are f_plr's line and how v_x's
  stick power spreads over the bands (87 % below 0.05 rad/output, 1 % in 0.15-0.35). This is the reading
  closest to the paper's stick-slip regime, and the one `grandata/scenes/paper.toml` uses.
* **Why the paper's frequencies cannot be reached.** Read as the spring swing, a
  25-output period needs a swinging mass M = k_s (25 delta t / 2 pi)^-2: 0.008 m at the
  literal delta t (less than a particle), 0.85 m at delta t = 2 tau_c; the 1 m wall swings
  with an effective ~4 m (the top particles move with it). Read as the wall's contact mode
  (the line we do see at 0.27), it would have to dominate the stick spectrum, which no
  reading measured makes it do. A stiffer spring (k_n / 400 on every wall particle) moves
  the swing to the right period but turns the layer into continuous stick-slip chatter
  (87 slips per 1e4 outputs, sticks of 44 outputs): the spring stiffness the paper gives is
  what makes stick-slip.
* **Overlap.** The mean overlap of touching particles is 0.005 d in every reading with p as
  a force per length (the paper: "of the same order of magnitude" as p = 0.02).
"""


#: the table's place since issue 22
NOTE = ("Superseded by `layer_calibration.md` (issue 22: the readings judged against the paper authors' own run). Here the reading `wall50_out10` is the literal scene, now `grandata/scenes/paper_wall50_out10.toml`; `gamma_t_0` and `narrow_25` ran at 10 steps per output (0.2 tau_c) with the 50 m wall, `k_s_per_particle_out_100dt` with the 50 m wall (`paper_scene.json` records the scenes that ran; two of its rows were corrected).")


def _fmt(x: float, spec: str = ".3g") -> str:
    return "—" if x is None or (isinstance(x, float) and not math.isfinite(x)) else format(x, spec)


def table() -> str:
    rows = []
    for p in sorted(OUT.glob("*.json")):
        rows.append(json.loads(p.read_text()))
    order = {k: i for i, k in enumerate(READINGS)}
    rows.sort(key=lambda r: order.get(r["reading"], 99))
    head = ("| reading | outputs | omega v_x (share 0.15-0.35) | omega f_plr (share 0.35-0.8) | "
            "omega W2B0 (share 0.35-0.8) | slips / 1e4 outputs | median slip duration | "
            "median slip size (d) | p99 stick \\|v_x\\| | mean overlap (d) | ms / output |")
    lines = [head, "|" + "---|" * 11]
    lines.append("| **paper** | 5e5 | **0.2476** | **0.5401** | **0.5387** | "
                 "\"hundreds\" in 5e5: >= 2 | short | — | < 2e-3 (v_l) | \"order of\" p = 0.02 | — |")
    for r in rows:
        f = r["frequency"]

        def cell(m: str, f: dict = f) -> str:
            if m not in f:
                return "—"
            floor = "≤ " if f[m].get("at_floor") else ""
            line = ""
            if "line_omega" in f[m]:
                line = f"; line {_fmt(f[m]['line_omega'], '.3f')} x{_fmt(f[m]['line_ratio'], '.1f')}"
            return (f"{floor}{_fmt(f[m]['omega'], '.4f')} "
                    f"({_fmt(f[m]['band_share'].get(BAND[m]), '.1%')}{line})")

        lines.append(
            f"| {r['reading']} | {r['outputs']:,} | {cell('v_x')} | {cell('f_plr')} | "
            f"{cell('w2b0')} | {_fmt(r['slips_per_1e4'], '.2f')} ({r['slips']}) | "
            f"{_fmt(r['median_slip_duration'], '.0f')} | {_fmt(r['median_slip_displacement'], '.3f')} | "
            f"{_fmt(r['stick_vx_p99'], '.2e')} | {_fmt(r['mean_overlap'], '.4f')} | "
            f"{_fmt(r['record_ms_per_output'], '.2f')} |")
    text = ["# The paper scene: calibration against the paper's layer (issue 11)", "",
            NOTE, "",
            "Produced by `experiments/paper_scene.py` (re-run it to refresh a row). "
            "Paper scale: 2,500 disks, width 50 unless the reading says otherwise. "
            "Frequencies in rad/output: the peak of the Welch spectrum over the segments "
            "(512 outputs, 256 when fewer than three sticks are that long) lying wholly "
            "between offline slips, each linearly detrended and Hann-tapered; in brackets the "
            "share of that spectrum's power in the band holding the paper's value; \"≤\" marks a "
            "peak at the lowest frequency searched (3 bins: a red spectrum, no oscillation "
            "resolved above it); \"line\" is the most prominent spectral line, the bin standing "
            "highest above its local background (running median over +-8 bins of the log "
            "power), with that ratio (x1: none; a few: a clear oscillation). Slips by "
            "the paper's offline rule on v_x. The overlap is measured from positions on 20 "
            "frames (touching system pairs).", "", *lines, ""]
    for r in rows:
        text.append(f"* **{r['reading']}** — {r['description']}. Overrides: "
                    f"`{json.dumps(r['overrides'])}`; measured {r['measured']}.")
    return "\n".join(text) + "\n"


def figure(path: Path) -> None:
    """Stick-window spectra of every reading measured, the paper's frequencies marked."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = [json.loads(p.read_text()) for p in sorted(OUT.glob("*.json"))]
    order = {k: i for i, k in enumerate(READINGS)}
    rows.sort(key=lambda r: order.get(r["reading"], 99))
    fig, axs = plt.subplots(1, 3, figsize=(13, 4), sharey=True)
    for ax, m in zip(axs, ("v_x", "f_plr", "w2b0")):
        for r in rows:
            sp = r.get("spectra", {}).get(m)
            if sp:
                om = np.asarray(sp["omega"])
                pw = np.asarray(sp["power"], dtype=float)
                sel = om >= 3 * 2 * np.pi / r["segment"]
                ax.semilogy(om[sel], pw[sel], lw=1, label=r["reading"])
        ax.axvline(PAPER[m], color="k", ls="--", lw=1)
        ax.set_title(f"{m}: stick-window spectrum (paper: {PAPER[m]})")
        ax.set_xlabel("omega (rad/output)")
        ax.set_xlim(0, 1.6)
    axs[0].set_ylabel("share of power per bin")
    axs[0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def traces(path: Path) -> None:
    """v_x and wall x over 2,000 and 10,000 outputs of every reading (the paper's figs. 1b, 2)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import xarray as xr

    rows = [json.loads(p.read_text()) for p in sorted(OUT.glob("*.json"))]
    order = {k: i for i, k in enumerate(READINGS)}
    rows.sort(key=lambda r: order.get(r["reading"], 99))
    rows = [r for r in rows if (scratch() / r["reading"] / "measures.nc").exists()]
    if not rows:
        return
    fig, axs = plt.subplots(len(rows), 3, figsize=(15, 2.2 * len(rows)), squeeze=False)
    for ax, r in zip(axs, rows):
        ds = xr.load_dataset(scratch() / r["reading"] / "measures.nc")
        vx, wx = ds["v_x"].values, ds["wall_x"].values
        n = min(10_000, vx.size)
        ax[0].plot(wx[:n] - wx[0], lw=0.8)
        ax[0].set_ylabel(r["reading"], fontsize=8)
        ax[1].plot(vx[:n], lw=0.4)
        ax[1].axhline(V_L, color="r", lw=0.6)
        ax[1].set_ylim(-0.004, 0.01)
        # 300 outputs of the longest stick, from its middle
        from grandata.events import offline_slips
        from grandata.regime import stick_windows

        w = stick_windows(offline_slips(vx, V_L, V_S, WINDOW), vx.size)
        a, b = w[np.argmax(w[:, 1] - w[:, 0])]
        mid = (a + b) // 2
        ax[2].plot(np.arange(mid, min(mid + 300, vx.size)), vx[mid:mid + 300], lw=0.8)
    axs[0, 0].set_title("wall x - x(0) (d), first 10,000 outputs")
    axs[0, 1].set_title("v_x (d/tau_c), first 10,000 outputs; red: v_l")
    axs[0, 2].set_title("v_x, 300 outputs in the middle of the longest stick")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("readings", nargs="*")
    ap.add_argument("--list", action="store_true")
    ap.add_argument("--table", action="store_true")
    ap.add_argument("--keep", action="store_true", help="keep the raw run")
    ap.add_argument("--frames", type=int, default=None, help="override the reading's outputs")
    a = ap.parse_args(argv)
    if a.list:
        for k, (d, _o, n) in READINGS.items():
            print(f"{k:12s} {n:>8,} outputs  {d}")
        return 0
    names = list(READINGS) if a.readings == ["all"] else a.readings
    for name in names:
        if name not in READINGS:
            print(f"unknown reading {name!r}; --list shows them", file=sys.stderr)
            return 2
        if a.readings == ["all"] and (OUT / f"{name}.json").exists():
            continue
        t0 = time.perf_counter()
        obs = run_reading(name, keep=a.keep, frames=a.frames)
        print(f"{name}: done in {time.perf_counter() - t0:.0f} s: "
              f"{json.dumps({k: obs[k] for k in ('slips', 'stick_vx_p99')})} "
              f"{ {m: round(v['omega'], 4) for m, v in obs['frequency'].items()} }", flush=True)
    if a.table or not names:
        RESULTS.mkdir(parents=True, exist_ok=True)
        (RESULTS / "paper_scene.md").write_text(table() + FINDINGS + "\n![stick-window spectra](paper_scene_spectra.png)\n\n![traces](paper_scene_traces.png)\n")
        figure(RESULTS / "paper_scene_spectra.png")
        traces(RESULTS / "paper_scene_traces.png")
        rows = [json.loads(p.read_text()) for p in sorted(OUT.glob("*.json"))]
        for r in rows:
            r.pop("spectra", None)
        (RESULTS / "paper_scene.json").write_text(json.dumps(rows, indent=1, default=str))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
