"""Calibration of the paper's layer against the authors' own run (issue 22).

Every *reading* is a full scene: the frozen base ``grandata/scenes/paper_wall50_out10.toml`` (the
50 m wall, a rigid row of unit masses) at one output every 100 steps, with a few keys
changed. Each reading is simulated on LAMMPS with the measures computed live (``v_x`` and
``wall_x`` only: the interval-free observables need ``v_x``), and its observables are
measured by :func:`grandata.regime.layer_observables` beside the authors' run
(``tests/data/authors_run``).

Usage (runs live in ``$GRANDATA_SCRATCH/layer``; every run resumes where it stopped)::

    nice -n 5 python experiments/calib_layer.py queue wall50 p_kn ... --target 10000
    python experiments/calib_layer.py table        # experiments/results/layer_calibration.*

``queue`` runs the readings one after the other, each up to ``--target`` outputs (of its
planned total, ``OUTPUTS``): it stops a run at the first checkpoint past the target and
moves on; a second ``queue`` with a larger target continues them (``simulate(resume=True)``).
"""
from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))  # _scratch
from _scratch import scratch as _scratch  # noqa: E402

BASE = ROOT / "grandata" / "scenes" / "paper_wall50_out10.toml"
#: planned outputs of every reading (a queue target stops earlier; a later one continues)
OUTPUTS = 30_000
_OUT100 = {"protocol": {"output_every": 100}}

#: name -> (what it reads differently, overrides of BASE)
READINGS: dict[str, tuple[str, dict[str, Any]]] = {
    "wall50": ("the 50 m wall (rigid row of 50 unit masses), p a force per length "
               "(m d/tau_c^2), gamma_t/gamma_n = 0.5, width 50, one output every 100 steps "
               "(2 tau_c)", _OUT100),
    "wall50_p_kn": ("wall50 with p read in units of k_n (force per length p k_n = 0.104, "
                    "5.2x the load), the spring pre-stretched to 0.2 p L",
                    {**_OUT100, "loading": {"pressure_unit": "k_n", "preload": 0.2}}),
    "wall50_gamma_t_0": ("wall50 without tangential damping (gamma_t = 0)",
                         {**_OUT100, "material": {"gamma_t_ratio": 0.0}}),
    "wall50_width75": ("wall50 in a box 75 d wide (~33 rows; each wall a row of 75 particles, the top one still 50 m in all)",
                       {**_OUT100, "geometry": {"width": 75.0}}),
    # reading 4 of issue 22: the wall's roughness and its mass again
    "wall50_spacing125": ("wall50 with rougher walls: wall particles 1.25 d apart (40 per "
                          "wall; gaps of 0.25 d between unit disks), the top wall still 50 m",
                          {**_OUT100, "geometry": {"wall_spacing": 1.25}}),
    "wall250": ("wall50 with a top wall of 250 m (5x heavier)",
                {**_OUT100, "geometry": {"wall_mass": 250.0}}),
}
# issue 22, the table at the shipped interval: at 288 steps the 512-output windows span
# 2.88x the time they span at 100 steps and resolve the layer's slow line (~330 tau_c).
# wall50_out288 is the shipped paper scene itself; its v_x is the paper-scale run's
# (``table --run wall50_out288=RUN.nc``), a run of 1e5 outputs of the same scene.
_OUT288 = {"protocol": {"output_every": 288}}
READINGS["wall50_out288"] = ("wall50 at 288 steps per output: the shipped paper scene, seed 1 "
                             "(the paper-scale run of experiments/paper_run.py)", _OUT288)
READINGS["wall50_gamma_t_0_out288"] = ("wall50_gamma_t_0 at 288 steps per output, seed 1",
                                       {**_OUT288, "material": {"gamma_t_ratio": 0.0}})
# is the slow line (~330 tau_c at 288 steps) the top wall swinging on the spring? A swing
# moves as 1 / sqrt(wall mass); the layer's own modes barely do (issue 22)
READINGS["wall25_out288"] = ("wall50 with a top wall of 25 m (half as heavy), 288 steps per "
                             "output, seed 1", {**_OUT288, "geometry": {"wall_mass": 25.0}})
# is the slow line a line of the layer (at 96 steps it is at 0.110 / 3 rad/output: bin 9 of
# 1536-output windows, the physical length of 512 at 288), periodic in outputs (bin 27), or
# a faster mode aliased at 288 steps (elsewhere)?
READINGS["wall50_out96"] = ("wall50 at 96 steps per output (a third of the shipped interval), "
                            "seed 1", {"protocol": {"output_every": 96}})
# the same readings on other seeds (is a row a property of the reading or of seed 1?);
# 1001: the seed of the slow check, on which wall50_gamma_t_0 locked into a pure tone
for _seed in (2, 3, 4, 1001):
    READINGS[f"wall50_seed{_seed}"] = (
        f"wall50 on seed {_seed}", {"protocol": {**_OUT100["protocol"], "seed": _seed}})
    READINGS[f"wall50_gamma_t_0_seed{_seed}"] = (
        f"wall50_gamma_t_0 on seed {_seed}",
        {"protocol": {**_OUT100["protocol"], "seed": _seed}, "material": {"gamma_t_ratio": 0.0}})


def scratch(*parts: str) -> Path:
    return _scratch("layer", *parts)


def scene_of(name: str):
    """The resolved scene of a reading, as it runs (live v_x and wall_x, 30 raw frames)."""
    from grandata.sim import load_scene

    _, over = READINGS[name]
    base = load_scene(str(BASE))
    tables = {k: dict(v) for k, v in over.items()}
    tables["protocol"] = {**tables.get("protocol", {}), "frames": OUTPUTS}
    tables["store"] = {"velocities": False, "rotations": False, "tangential_forces": False,
                       "chunk_frames": 500, "frames": "every", "every": 1000}
    return base.replace(name=f"paper-{name}", measures={"names": ["v_x", "wall_x"]},
                        models={}, **tables)


def _live(scene):
    from grandata.live import LiveConfig

    return LiveConfig(measures=["v_x", "wall_x"], models={}, store=scene.store, echo=False)


def run_path(name: str) -> Path:
    return scratch(name, "run.nc")


def frames_done(name: str, run: Path | None = None) -> int:
    """Outputs a reading's run (or ``run``) has done so far."""
    from grandata.live import LiveConfig

    return LiveConfig(measures=[], models={}).frames_done(run_path(name) if run is None else run)


def simulate_reading(name: str) -> None:
    """Run (or continue) one reading to its planned outputs; record its resolved scene."""
    from grandata.sim import simulate
    from grandata.sim.driver import checkpoint_dir

    scene = scene_of(name)
    run = run_path(name)
    run.parent.mkdir(parents=True, exist_ok=True)
    (run.parent / "scene.json").write_text(json.dumps(scene.to_dict(), indent=1, default=str))
    if run.exists():
        return
    resume = (checkpoint_dir(run) / "meta.json").exists()
    timings: dict[str, float] = {}
    t0 = time.perf_counter()
    simulate(scene, run, resume=resume, progress=False, timings=timings, live=_live(scene))
    log = run.parent / "timings.jsonl"
    with log.open("a") as fh:
        fh.write(json.dumps({"wall_s": time.perf_counter() - t0, **timings}) + "\n")


def queue(names: list[str], target: int) -> None:
    """Each reading up to ``target`` outputs, one LAMMPS process at a time."""
    for name in names:
        done = frames_done(name)
        if done >= min(target, OUTPUTS) or run_path(name).exists():
            print(f"{name}: {done} outputs, nothing to do", flush=True)
            continue
        print(f"{name}: from {done} to {target} outputs", flush=True)
        log = scratch(name, "sim.log")
        log.parent.mkdir(parents=True, exist_ok=True)
        with log.open("a") as fh:
            child = subprocess.Popen([sys.executable, __file__, "sim", name], stdout=fh,
                                     stderr=subprocess.STDOUT, start_new_session=True)
        while child.poll() is None:
            time.sleep(15)
            if target < OUTPUTS and frames_done(name) >= target:
                os.killpg(child.pid, signal.SIGTERM)  # the group this queue started
                child.wait()
                break
        print(f"{name}: stopped at {frames_done(name)} outputs (rc {child.returncode})",
              flush=True)


AUTHORS = ROOT / "tests" / "data" / "authors_run"
RESULTS = ROOT / "experiments" / "results"
PAPER_OMEGA = 0.2476
#: the rows of the table: (key, header, format)
ROWS = (("slips_per_1e4", "slips / 1e4 outputs", ".1f"), ("median_slip", "median slip", ".0f"),
        ("median_gap", "median gap", ".0f"), ("line_omega", "line (rad/output)", ".3f"),
        ("line_prominence", "prominence", ".1f"), ("line_share", "line share", ".2f"),
        ("periods_per_cycle", "periods / cycle", ".1f"), ("periods_per_slip", "periods / slip", ".2f"),
        ("line2_omega", "2nd line", ".3f"), ("line2_prominence", "2nd prominence", ".1f"))


def authors_row() -> dict[str, Any]:
    """The authors' run (their forecast of v_x and their slips): the target."""
    import numpy as np

    from grandata.regime import layer_observables, observable_noise

    v = np.load(AUTHORS / "vel_forecast.npz")["vel_forecast"].astype(np.float64)
    s = np.loadtxt(AUTHORS / "slip_times.csv", delimiter=",", skiprows=1, dtype=np.int64)
    return {"reading": "authors' run", **layer_observables(v, s),
            "noise_1e4": observable_noise(v, s, outputs=10_000)}


def measured_v_x(name: str, run: Path | None = None):
    """v_x of a reading's run (or of ``run``) as far as it got (finished: RUN.measures.nc;
    else the live state)."""
    from grandata.live import open_live
    from grandata.live.writer import live_paths

    run = run_path(name) if run is None else run
    m = live_paths(run)["measures"]
    if m.exists():
        import xarray as xr

        return xr.load_dataset(m)["v_x"].values
    return open_live(run)["v_x"].values


def external_scene(name: str, run: Path) -> dict[str, Any]:
    """The resolved scene of ``run`` (its ``scene.toml`` one folder up, as paper_run.py
    writes it), refused unless it simulates what the reading ``name`` does."""
    from grandata.sim import load_scene

    toml = run.parent.parent / "scene.toml"
    if not toml.exists():
        raise SystemExit(f"--run {name}={run}: no scene.toml beside its folder ({toml})")
    scene = load_scene(str(toml))
    ran, want = scene.sim_dict(), scene_of(name).sim_dict()
    for t in ("geometry", "material", "loading"):
        if ran[t] != want[t]:
            raise SystemExit(f"--run {name}={run}: its [{t}] {ran[t]} is not the reading's {want[t]}")
    for k in ("dt", "seed", "output_every", "transient", "compress_drag", "relax_ratio"):
        if ran["protocol"][k] != want["protocol"][k]:
            raise SystemExit(f"--run {name}={run}: protocol.{k} {ran['protocol'][k]!r} is not "
                             f"the reading's {want['protocol'][k]!r}")
    return scene.to_dict()


def reading_row(name: str, run: Path | None = None) -> dict[str, Any] | None:
    """A reading's observables, from the outputs simulated so far, and its resolved scene
    (``run``: another run of the same scene, e.g. the paper-scale run, instead of the
    reading's own)."""
    import numpy as np

    from grandata.regime import (layer_observables, observable_noise, offline_slips,
                                 stick_quantile, stick_windows)

    if run is not None:
        if frames_done(name, run) + run.exists() == 0:
            raise SystemExit(f"--run {name}={run}: no outputs there")
        scene = external_scene(name, run)
    elif not (scratch(name, "scene.json")).exists() or frames_done(name) + run_path(name).exists() == 0:
        return None
    else:
        scene = json.loads(scratch(name, "scene.json").read_text())  # the scene that ran
    vx = np.asarray(measured_v_x(name, run), dtype=np.float64)
    slips = offline_slips(vx)
    row = {"reading": name, "description": READINGS[name][0], "overrides": READINGS[name][1],
           **layer_observables(vx, slips),
           "stick_vx_p99": stick_quantile(vx, stick_windows(slips, vx.size), 0.99),
           "scene": scene}
    try:
        row["noise_1e4"] = observable_noise(vx, slips, outputs=10_000)
    except ValueError as exc:  # too few slips or segments for a bootstrap
        row["noise_1e4"] = {"error": str(exc)}
    return row


def distance(row: dict[str, Any], target: dict[str, Any]) -> float:
    """Sum of |log(row / target)| over the interval-free rows (NaN rows count as far, 10)."""
    import math

    from grandata.regime import INTERVAL_FREE

    d = 0.0
    for k in INTERVAL_FREE:
        a, b = row.get(k), target[k]
        d += abs(math.log(a / b)) if a and b and math.isfinite(a) and a > 0 else 10.0
    return d


#: what the table says, in words (measured 2026-12-18/19 and 24; the numbers are the table's)
FINDINGS = """
## What the readings show

Readings run: wall50 and wall50_p_kn (2026-12-19, 1e4 outputs; wall50 again to 3e4 on
2026-12-24), wall50_gamma_t_0 (3e4) and wall50_width75 (1e4), 2026-12-24, on seed 1; wall50
and wall50_gamma_t_0 on seeds 2 and 3 (3e4 each, 2026-12-24, rows `*_seed2`, `*_seed3`);
reading 4 of issue 22, rougher walls (`wall50_spacing125`) and a 250 m top wall (`wall250`),
1e4 outputs each on seed 1. At the shipped interval (288 steps per output, seed 1,
2026-12-24): the shipped scene itself (`wall50_out288`, the paper-scale run's v_x),
`wall50_gamma_t_0_out288` and `wall25_out288` (6e3 outputs each), and `wall50_out96` (96
steps per output, 1.7e4 outputs) to tell a line of the layer from an artefact of sampling.

* **Without tangential damping the layer is closer on every seed of the table, but not on
  every seed.** wall50_gamma_t_0 on seeds 1, 2, 3 (3e4 outputs each): distance 1.80 / 1.68 /
  2.09 against wall50's 3.96 / 4.10 / 2.48 on the same seeds; prominence 14.5 / 15.6 / 12.7
  (authors 17; wall50 7.9 / 5.5 / 9.8), periods per cycle 13.1 / 19.2 / 10.3 (23.7; wall50
  7.7 / 6.6 / 13.2), per slip 2.4 / 3.0 / 1.9 (4.3); seeds 1 and 2 meet the bar, seed 3 misses
  it on periods per cycle (10.3 < 11.9). On seed 1001 (the slow check, 1e4 outputs at 288
  steps) the same reading locked into a pure tone with chattering slips (below), and so it
  does at 100 steps on seeds 4 and 1001 (1e4 outputs each): 16 and 23 slips per 1e4 of
  median 71 and 15 outputs, median gap 1 (chatter), 2.7 and 3.1 periods per cycle, 0.110
  rad/output the most prominent line; distances 6.44 and 6.57. **Undamped, the layer has two
  states, and 2 of 5 seeds fall in the chattering one** (short slips, split); wall50's slips
  stayed long on all four of its seeds (median 110-238 outputs at 100 steps on 1, 2, 3; 107
  at 288 steps on 1001), though split by their ringing on seed 2 (median gap 1). A shipped scene that gives another layer
  for two seeds in five would hand that layer to whoever sweeps seeds: the paper scene
  stays wall50.
* **At the shipped interval the layer's strongest stick line is a slow one, which the
  100-step rows could not see and the authors' layer does not have.** wall50 at 288 steps
  (row `wall50_out288`: the shipped scene itself, seed 1, read from the paper-scale run of
  @N288@ outputs): the most prominent line is at 0.110 rad/output (16,450 steps, 329 tau_c),
  @P1@x its background with @S1@ of the stick power; the line the interval was chosen for
  is the second, at 0.245 rad/output (146 tau_c: the paper's 0.2476 within a bin), @P2@x,
  @S2@ of the power; cut into ten runs of 1e4 outputs, the slow line is the most prominent
  in 8 (the layer line in one, 0.123 in one). The authors' spectrum has one line (0.245, 17x, 31 %) and its
  harmonic (0.540, 11.8x) over a smooth red background: nothing below it. **The slow line is
  the layer's**: at 96 steps per output (row `wall50_out96`, 1.7e4 outputs) it sits at
  0.0368 = 0.110 / 3 rad/output (bin 3 of 512-output windows, bin 9 of 1536-output ones:
  the same physical frequency), not at 0.110 (where a line periodic in outputs would stay)
  nor elsewhere (where an aliased faster mode would go); with a top wall half as heavy
  (`wall25_out288`, 6e3 outputs) it stays at 0.110 with the second line at 0.233, where a
  swing on the spring would have moved 1.4x (to ~0.156, bins 12-13, where that spectrum is
  ~2,000x below the line's bin: 7e-7 and 1.3e-7 against 2.5e-4). At 100 steps it falls at 0.038 rad/output, bin 3 of the 512-output
  windows, below the line search's first candidate (bin 7): the 100-step rows measured the
  146-tau_c line; the slow check at 288 steps, which sees both, found the slow one (stop 29:
  line share 0.67 outside the 100-step row's noise). No chunk artefact either: v_x steps at
  the 500-output chunk boundaries (where LAMMPS runs its set-up) are the size of the others
  (median |dv_x| 2.3e-5 against 2.1e-5).
* **Judged at the shipped interval, wall50 stays, and it does not meet the bar.** Its
  interval-free rows (most prominent line): prominence @P1@ (authors 17), share @S1@
  (31 %), @PC1@ periods per cycle (23.7), @PS1@ per slip (4.3), distance @D288@. Counted
  with the second line (the layer line at 0.245), @PC2@ and @PS2@ periods: that line meets
  the bar (@P2@x >= 8.5; @PC2@ periods within 2x of 23.7) but is not the most prominent.
  The authors' layer has no line that could be our slow one (no line below 0.245), so
  neither line makes our spectrum theirs; the 146-tau_c line is the one whose cycle ratios
  are nearer theirs and the one every 100-step row measured on every seed, so the interval
  stays 288. Without tangential damping at 288 steps (seed 1, 6e3 outputs) slips come
  every 212 outputs with median gaps of 67 and the two lines are pure tones (0.098 x363,
  0.233 x331, over only 2 stick segments): distance 6.99, nearer the chattering state;
  the two-state finding above does not depend on the interval. What the layer lacks against
  the authors' is known now: their layer has no slow mode; what sets ours (329 tau_c,
  2.25x the layer line, not the wall's mass) is the next question (layer height, spring
  stiffness).
* **The slow check compares with the row at the shipped interval** (`wall50_out288`,
  `layer_calibration_shipped.json` `checked_against`), so the check and its row see the
  same spectrum. Run on seed 1001 (1e4 outputs, 22 min, 2026-12-24): 2 passed, the
  same figures as at stop 29 (the run is deterministic): 20 slips per 1e4, median slip 107,
  the slow line 14.4x with 67 % of the stick power, 7.2 periods per cycle and 1.9 per slip,
  each inside the row's 99.8 % interval for a 1e4-output run; its second line is the layer
  line at 0.245 (11.8x). Those intervals are wide (a 1e4-output run holds ~20 slips and ~9
  stick segments: line share 0.02-0.95), so the check catches a layer that is far off, not
  one that is near.
* **Reading 4 moves away.** Rougher walls (wall particles 1.25 d apart) make slips short and
  split (median slip 37 outputs, median gap 1, 0.65 stick periods per slip against the
  authors' 4.3), the line weak (5.5x, at 0.110); a 250 m top wall gives slips of 52 outputs
  (0.91 periods per slip), a weak line (5.0x, 3 % of the stick power): distances 5.80 and 5.62,
  both outside the authors' 1e4 noise on periods per slip (2.05-13.4). The 50 m wall with
  unit spacing stays.

* **Seeds move a reading as much as the readings differ.** wall50 over 3e4 outputs on
  seeds 1, 2, 3: prominence 7.9 / 5.5 / 9.8 (authors 17), periods per cycle 7.7 / 6.6 /
  13.2 (23.7), per slip 1.5 / 2.7 / 3.3 (4.3), distance 3.96 / 4.10 / 2.48; seed 3 meets the
  bar, seeds 1 and 2 do not; seed 2 chatters (median gap 1 output). What does not move is
  the line: **0.0859 rad/output at 100 steps on all three seeds** (the same Welch bin), so
  the paper scene ships wall50 at **288 steps per output** (100 x 0.2476 / 0.0859), not the
  225 of seed 1's first 1e4 outputs (where another line, 0.110, stood highest). A reading is
  closer than another only when it is so across seeds: on seed 1 wall50_gamma_t_0 (1.80)
  beats wall50 (3.96), but wall50's own seeds span 2.48-4.10.

* **Closest, and the one reading that meets the bar on seed 1: wall50_gamma_t_0
  (distance 1.80); not shipped, because it fails on another seed.** On 3e4 outputs its
  line is 14.5 times its background (authors 17, so above half) and it has 13.1 stick
  periods per slip cycle (authors 23.7, so within 2x). Without tangential damping (the
  paper gives a restitution coefficient, i.e. a normal dashpot, and a Cundall-Strack
  tangential spring, with no tangential dashpot) the layer's stick line is sharp: 20 % of
  the stick power in its main lobe (authors 31 %). Short of the authors: 2.4 stick periods
  per slip (4.3), and slips split by the ringing after a slip (12 of its 29 gaps between
  offline slips are one output). But the slow check of a shipped scene
  (`tests/sim/test_paper_scene_calibration_slow.py`: 1e4 outputs, seed 1001, at the 288
  steps per output that would put its line at the paper's 0.2476) found another layer: a
  pure tone at 0.110 rad/output (prominence 524, 95 % of the stick power), 37 slips per 1e4
  outputs of median 24.5 outputs with a median gap of 1 (chatter), 2.6 periods per cycle.
  Undamped, the layer's behaviour depends on its realisation: the reading needs more seeds
  before it can be shipped. `grandata/scenes/paper.toml` stays wall50 (at 225 steps it
  passed the same check on seed 1001, 2026-12-24, 47 min; now at 288 steps, above).
* **wall50 (gamma_t / gamma_n = 0.5, shipped) at 3e4 outputs is farther than its 1e4 run
  said** (distance 3.96; at 1e4: 3.27): the line 7.9x (1e4: 5.2x) at 0.086 rad/output
  (1e4: 0.110), 7.7 periods per cycle (12.7), 1.5 per slip (4.2): its first 1e4 outputs
  were not typical, which is the sampling noise of the last bullet. So tangential damping
  sets the line's Q (7.9x against 14.5x at the same frequency, on seed 1) and not whether
  slips split (12 of wall50's 32 gaps are one output, 12 of 29 without damping). At 3e4
  outputs its line would be at the paper's 0.2476 at 288 steps per output (shipped since,
  after seeds 2 and 3 gave the same line).
* **Width 75 d makes slips short and split (4 of 8 gaps one output; median slip 71 at 100
  steps) and the line higher (0.172) but weak (8.1x, 3 % of the power)**: 21 periods per
  cycle (authors 24) and 1.9 per slip (4.3); distance 4.10. The box stays 50 d wide.
* **p read in units of k_n (5.2x the load) moves everything away.** One slip episode in 1e4
  outputs (after 5,900 outputs of stick), split by its ringing into 7 offline slips of
  10-349 outputs; the stick line is weak (3.5x) and at 0.74 rad/output; 3.7 periods per
  cycle. The reading of p as a force per length stays.
* **Sampling noise.** With 8-16 slips and 8-13 stick segments per 1e4 outputs the
  interval-free rows of one 1e4-output run are wide (the authors' run, cut into 1e4-output
  runs: prominence 4-580, periods per cycle 16-66, 99.8 % bootstrap intervals above): a
  reading is judged on a run of 1e4 outputs only when it is far from the target, as
  wall50_p_kn and wall50_width75 are; wall50 moved from 3.27 to 3.96 between 1e4 and 3e4.
"""


def _filled(text: str, rows: dict[str, dict[str, Any]]) -> str:
    """FINDINGS with the figures of the shipped scene's row at the shipped interval
    (``@KEY@``) taken from the table itself, so the words follow the row as its run grows."""
    import math

    r = rows.get("wall50_out288")
    if r is None:
        return text
    per2 = r["line2_omega"] / (2 * math.pi)
    pct = lambda x: f"{100 * x:.0f} %"  # noqa: E731
    values = {"N288": f"{r['outputs']:,}", "P1": f"{r['line_prominence']:.1f}",
              "S1": pct(r["line_share"]), "P2": f"{r['line2_prominence']:.1f}",
              "S2": pct(r.get("line2_share", math.nan)), "PC1": f"{r['periods_per_cycle']:.1f}",
              "PS1": f"{r['periods_per_slip']:.2f}", "D288": f"{r['distance']:.2f}",
              "PC2": f"{r['median_cycle'] * per2:.1f}", "PS2": f"{r['median_slip'] * per2:.2f}"}
    for k, v in values.items():
        text = text.replace(f"@{k}@", v)
    return text


def write_table(runs: dict[str, Path] | None = None) -> None:
    """experiments/results/layer_calibration.md and .json from every reading run so far
    (``runs``: reading -> another run of its scene to read it from)."""
    import math

    runs = runs or {}
    target = authors_row()
    rows = [r for r in (reading_row(n, runs.get(n)) for n in READINGS) if r is not None]
    # a reading whose run is not in this scratch (another session's, deleted once its
    # numbers were written down) keeps its row of the committed table, as measured then
    ran = {r["reading"] for r in rows}
    table = RESULTS / "layer_calibration.json"
    if table.exists():
        rows += [r for r in json.loads(table.read_text())["readings"] if r["reading"] not in ran]
    for r in rows:
        r["distance"] = distance(r, target)
        r["meets_bar"] = bool(r["line_prominence"] >= target["line_prominence"] / 2 and
                              0.5 <= r["periods_per_cycle"] / target["periods_per_cycle"] <= 2)
        r["output_every_for_paper_omega"] = (
            r["scene"]["protocol"]["output_every"] * PAPER_OMEGA / r["line_omega"]
            if math.isfinite(r["line_omega"]) else math.nan)

    def fmt(x: Any, spec: str) -> str:
        return "—" if x is None or (isinstance(x, float) and not math.isfinite(x)) else format(x, spec)

    head = "| reading | outputs | " + " | ".join(h for _, h, _ in ROWS) + " | distance | bar |"
    lines = [head, "|" + "---|" * (len(ROWS) + 4)]
    for r in [target, *sorted(rows, key=lambda r: r["distance"])]:
        cells = " | ".join(fmt(r.get(k), f) for k, _, f in ROWS)  # 2nd line: rows since issue 22 (a)
        bold = "**" if r is target else ""
        lines.append(f"| {bold}{r['reading']}{bold} | {r['outputs']:,} | {cells} | "
                     f"{fmt(r.get('distance', 0.0), '.2f')} | "
                     f"{'target' if r is target else ('yes' if r['meets_bar'] else 'no')} |")
    noise = target["noise_1e4"]
    text = ["# The paper's layer calibrated against the authors' own run (issue 22)", "",
            "Produced by `experiments/calib_layer.py table` from the runs of `calib_layer.py "
            "queue` (every reading: the scene that ran, recorded when it started, is in "
            "`layer_calibration.json`). Observables of v_x by `grandata.regime."
            "layer_observables`: offline slips (paper's rule), median slip `end - start` and "
            "gap `next start - end` (outputs); the stick line: the bin of the Welch spectrum "
            "of 512-output Hann windows lying wholly between slips that stands highest above "
            "the running median (+-8 bins) of its log power, that ratio (prominence) and the "
            "power share of its main lobe; stick periods per slip cycle (median start-to-start "
            "x omega / 2 pi) and per slip (median slip x omega / 2 pi). The last four do not "
            "depend on the output interval; `distance` sums |log(reading / authors)| over "
            "them; `bar`: prominence >= half the authors' and periods per cycle within 2x.", "",
            *lines, "",
            "Sampling noise of a 1e4-output run (bootstrap over slip cycles and stick "
            "segments, `grandata.regime.observable_noise`; central 99.8 % interval), on the "
            "authors' run: " + "; ".join(
                f"{h} {fmt(noise[k]['lo'], f)}-{fmt(noise[k]['hi'], f)}"
                for k, h, f in ROWS if k in noise) + ".", ""]
    for r in rows:
        sc = r["scene"]
        text.append(
            f"* **{r['reading']}** — {r['description']}. Ran: wall mass "
            f"{sc['geometry']['wall_mass']:g} m, width {sc['geometry']['width']:g} d, "
            f"p = {sc['loading']['pressure']:g} ({sc['loading']['pressure_unit']}), "
            f"gamma_t/gamma_n {sc['material']['gamma_t_ratio']:g}, "
            f"{sc['protocol']['output_every']} steps of {sc['protocol']['dt']:g} tau_c per "
            f"output, seed {sc['protocol']['seed']}; p99 stick |v_x| "
            f"{fmt(r['stick_vx_p99'], '.2e')}; the line at the paper's 0.2476 needs "
            f"{fmt(r['output_every_for_paper_omega'], '.0f')} steps per output.")
    if SHIPPED.exists():
        sh = json.loads(SHIPPED.read_text())
        text += ["", f"**Shipped** as `{sh['file']}`: the reading `{sh['reading']}` at "
                 f"{sh['output_every']} steps per output (measured at "
                 f"{sh['measured_output_every']}), `omega = \"stick-line\"` in its models."]
    text += ["", _filled(FINDINGS.strip(), {r["reading"]: r for r in rows})]
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / "layer_calibration.md").write_text("\n".join(text) + "\n")
    closest = min(rows, key=lambda r: r["distance"])["reading"] if rows else None
    shipped = json.loads(SHIPPED.read_text())["reading"] if SHIPPED.exists() else None
    (RESULTS / "layer_calibration.json").write_text(
        json.dumps({"closest": closest, "shipped": shipped, "authors": target,
                    "readings": rows}, indent=1, default=str))


TEMPLATE = ROOT / "grandata" / "scenes" / "paper_wall1m_out100.toml"


def _set(text: str, table: str, key: str, value: Any) -> str:
    """``text`` (TOML) with ``key`` of ``[table]`` set to ``value`` (a changed value loses
    its comment; a key absent is added at the end of the table)."""
    import re

    lit = json.dumps(value) if isinstance(value, str) else repr(value)
    head = re.search(rf"^\[{re.escape(table)}\]\s*$", text, flags=re.M)
    if head is None:
        raise ValueError(f"{TEMPLATE}: no [{table}] table")
    nxt = re.search(r"^\[", text[head.end():], flags=re.M)
    end = head.end() + (nxt.start() if nxt else len(text) - head.end())
    body = text[head.end():end]
    pat = re.compile(rf"^({re.escape(key)}\s*=\s*)([^#\n]*?)(\s*#.*)?$", flags=re.M)
    found = pat.search(body)
    if found:
        import tomllib

        if tomllib.loads(f"x = {found.group(2)}")["x"] != value:  # changed: the header says why
            body = pat.sub(lambda m: f"{m.group(1)}{lit}", body, count=1)
    else:
        body = body.rstrip("\n") + f"\n{key} = {lit}\n\n"
    return text[:head.end()] + body + text[end:]


def scene_text(name: str, file_name: str, header: str, output_every: int | None = None) -> str:
    """The scene file of a reading (every simulation key as it ran; the paper's pipeline
    tables, omega = "stick-line"), with ``header`` as its leading comment; checked by
    loading it back against the scene that ran."""
    from grandata.sim import load_scene

    ran = json.loads(scratch(name, "scene.json").read_text())
    text = TEMPLATE.read_text()
    text = text[text.index("[scene]"):]
    # the template's notes on its own pressure reading: the header of each file says its own
    a = text.index("[loading]\n") + len("[loading]\n")
    text = text[:a] + text[text.index("pressure ="):]
    text = _set(text, "scene", "name", file_name)
    for table, keys in (("geometry", ("width", "wall_mass", "wall_spacing")),
                        ("material", ("gamma_t_ratio",)),
                        ("loading", ("pressure", "pressure_unit", "v_spring", "preload")),
                        ("protocol", ("dt", "output_every", "seed", "transient"))):
        for k in keys:
            text = _set(text, table, k, ran[table][k])
    if output_every is not None:
        text = _set(text, "protocol", "output_every", int(output_every))
    for m in ("v_x", "f_plr", "w2b0"):
        text = _set(text, f"models.{m}", "omega", "stick-line")
    text = "".join(f"# {ln}".rstrip() + "\n" for ln in header.splitlines()) + "\n" + text
    got = load_scene(text).sim_dict()
    for table in ("geometry", "material", "loading"):
        for k, v in ran[table].items():
            if got[table][k] != v and not (isinstance(v, float) and abs(got[table][k] - v) <= 1e-12 * abs(v)):
                raise AssertionError(f"{file_name}: [{table}] {k} = {got[table][k]}, the run had {v}")
    return text


SCENES = ROOT / "grandata" / "scenes"
SHIPPED = RESULTS / "layer_calibration_shipped.json"


def ship(name: str, output_every: int) -> None:
    """grandata/scenes/paper.toml = reading ``name`` at ``output_every`` steps per output;
    every other reading run so far as grandata/scenes/paper_<reading>.toml (as it ran)."""
    for other in READINGS:
        if other == name or not scratch(other, "scene.json").exists():
            continue
        text = scene_text(other, f"paper_{other}", (
            f"A reading of the paper's layer measured in experiments/results/layer_calibration.md\n"
            f"(issue 22): {READINGS[other][0]}.\nNot the paper scene (grandata/scenes/paper.toml); "
            f"kept so that the reading can be re-run.\nEvery simulation key is listed with its "
            f"value; see grandata.sim.scene for the meaning."))
        (SCENES / f"paper_{other}.toml").write_text(text)
    ran = json.loads(scratch(name, "scene.json").read_text())
    shipped = {"reading": name, "output_every": int(output_every),
               "measured_output_every": ran["protocol"]["output_every"]}
    # the slow check compares with a row of the shipped scene at its own interval, if any
    at = f"{name}_out{int(output_every)}"
    if at in READINGS:
        shipped["checked_against"] = at
    SHIPPED.write_text(json.dumps({**shipped, "file": "grandata/scenes/paper.toml"}, indent=1) + "\n")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("verb", choices=("queue", "sim", "table", "list", "ship"))
    ap.add_argument("readings", nargs="*")
    ap.add_argument("--target", type=int, default=OUTPUTS)
    ap.add_argument("--output-every", type=int, default=None,
                    help="ship: steps per output of the shipped paper scene")
    ap.add_argument("--run", action="append", default=[], metavar="READING=RUN.nc",
                    help="table: read this reading from another run of its scene")
    a = ap.parse_args(argv)
    runs = {}
    for item in a.run:
        name, _, path = item.partition("=")
        if name not in READINGS or not path:
            print(f"--run {item!r}: READING=RUN.nc with a known reading", file=sys.stderr)
            return 2
        runs[name] = Path(path)
    for n in a.readings:
        if n not in READINGS:
            print(f"unknown reading {n!r}; 'list' shows them", file=sys.stderr)
            return 2
    if a.verb == "list":
        for k, (d, o) in READINGS.items():
            print(f"{k:18s} {json.dumps(o)}  {d}")
    elif a.verb == "sim":
        for n in a.readings:
            simulate_reading(n)
    elif a.verb == "queue":
        queue(a.readings or list(READINGS), a.target)
    elif a.verb == "ship":
        if len(a.readings) != 1 or a.output_every is None:
            print("ship: one reading and --output-every", file=sys.stderr)
            return 2
        ship(a.readings[0], a.output_every)
    else:
        write_table(runs)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
