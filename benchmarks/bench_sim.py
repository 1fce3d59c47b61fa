"""Benchmarks and physics checks of grandata.sim (issue 3), side by side with the peers.

Run: ``nice .venv/bin/python benchmarks/bench_sim.py`` (about 15 minutes on the 2-core
machine; ``--only speed,dt`` runs some sections). Writes ``benchmarks/results/sim.json``,
``benchmarks/results/sim.md`` and ``benchmarks/results/sim_demo_wall_x.png``.

Sections
--------
physics   binary collisions (contact time, restitution), resting stack (p L balance),
          Coulomb limit over a sheared run
speed     ms/step and ns/particle-step of the demo and paper scenes: a bare LAMMPS run of
          the same input (one ``run N``, no extraction) vs grandata's recording (numpy
          extraction + checks + netCDF writing) vs LAMMPS text dumps (``dump custom`` +
          ``dump local`` every 10 steps, the peer way of getting the data out); same
          process, interleaved repeats, medians
dt        error against cost for the time step (same initial state, same window)
memory    peak RSS of ``simulate`` for 2,000 and 20,000 frames (subprocesses)
resume    SIGKILL mid-way, validate the parts, --resume, compare bit for bit
demo      ``grandata simulate grandata/scenes/demo.toml`` from an empty cache and from a
          warm one; slip count by the offline rule; the wall-x figure
pressure  the two readings of the paper's p (the paper's open question; docs/design.md), demo size
"""
from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))
RESULTS = ROOT / "benchmarks" / "results"
PY = sys.executable

from grandata.sim import load_scene, simulate  # noqa: E402
from grandata.sim.driver import prepare_state  # noqa: E402
from grandata.sim.layer import Layer  # noqa: E402


def _rm(path: Path) -> None:
    for p in (path, path.with_name(path.name + ".parts"), path.with_name(path.name + ".lammps")):
        if p.is_dir():
            shutil.rmtree(p)
        elif p.exists():
            p.unlink()


def _offline(vx):
    from grandata.events import offline_slips

    return offline_slips(np.asarray(vx))


# ---------------------------------------------------------------------------- physics
def bench_physics(work: Path) -> dict:
    from _sim_helpers import collide, layer_roles, resting_stack_wall_forces

    out: dict = {"collisions": []}
    for label, r1, r2, wall, expect in (("small-small", 0.5, 0.5, False, 1.0),
                                        ("small-large", 0.5, 0.625, False,
                                         math.sqrt((1.5625 / 2.5625) / 0.5)),
                                        ("large-large", 0.625, 0.625, False, math.sqrt(1.5625)),
                                        ("small-wall", 0.5, 0.5, True, math.sqrt(2.0))):
        for dt in (0.001, 0.02):
            r = collide(r1, r2, dt=dt, wall=wall)
            out["collisions"].append({"pair": label, "dt": dt, "duration": r["duration"],
                                      "expected_duration": expect,
                                      "restitution": r["restitution"], "min_fn": r["min_fn"]})
    lit = collide(0.5, 0.5, dt=0.001, k_n=math.pi ** 2 / 2)
    out["literal_pi2_over_2"] = {"duration": lit["duration"], "restitution": lit["restitution"]}
    # resting stack
    top, bottom = resting_stack_wall_forces(n_particles=60, width=8.0)
    pl = 0.02 * 8.0
    out["stack"] = {"pL": pl, "top": top, "bottom": -bottom,
                    "top_rel_error": top / pl - 1, "bottom_rel_error": -bottom / pl - 1}
    # Coulomb over a sheared demo-size run
    demo = load_scene("demo")
    st = prepare_state(demo, cache_dir=work / "cache")
    worst, n = 0.0, 0
    with Layer.from_restart(demo, st.restart, anchor0=st.meta["anchor0"]) as layer:
        role = layer_roles(layer)
        for f in range(2000):
            layer.run(10, setup_=(f == 0))
            fr = layer.frame()
            wall = (role[fr.contact_i] > 0) | (role[fr.contact_j] > 0)
            mu = np.where(wall, demo.material.mu_wall, demo.material.mu)
            ok = fr.fn > 0
            if ok.any():
                worst = max(worst, float(np.max(fr.ft[ok] / (mu[ok] * fr.fn[ok]))))
            if np.any(fr.ft[~ok] > 0):
                worst = math.inf
            n += fr.fn.size
    out["coulomb"] = {"contacts_checked": n, "max_ft_over_mu_fn": worst}
    return out


# ---------------------------------------------------------------------------- speed
def _bare(scene, state, frames):
    oe = scene.protocol.output_every
    with Layer.from_restart(scene, state.restart, anchor0=state.meta["anchor0"]) as layer:
        layer.run(oe, setup_=True)
        t0, c0 = time.perf_counter(), time.process_time()
        layer.run(frames * oe)
        return time.perf_counter() - t0, time.process_time() - c0


def _floor(scene, state, frames, copy: bool):
    """The recording's LAMMPS-thread work alone: ``run oe`` per frame (+ the copies out)."""
    oe = scene.protocol.output_every
    with Layer.from_restart(scene, state.restart, anchor0=state.meta["anchor0"]) as layer:
        lay = layer.slot_layout(omega=scene.store.rotations)
        buf = np.zeros(lay.nbytes * 64, dtype=np.uint8)
        slots = [lay.views(buf, k) for k in range(64)]
        layer.run(oe, setup_=True)
        t0 = time.perf_counter()
        for f in range(frames):
            layer.run(oe)
            if copy:
                layer.snapshot_into(slots[f % 64])
        return time.perf_counter() - t0


def _dumps(scene, state, frames, tmp: Path):
    oe = scene.protocol.output_every
    with Layer.from_restart(scene, state.restart, anchor0=state.meta["anchor0"]) as layer:
        layer.lmp.commands_list([
            f"dump da all custom {oe} {tmp / 'a.dump'} id type radius x y vx vy omegaz",
            f"dump dc all local {oe} {tmp / 'c.dump'} c_pairs[1] c_pairs[2] c_contacts[1] "
            "c_contacts[2]"])
        layer.run(oe, setup_=True)
        t0, c0 = time.perf_counter(), time.process_time()
        layer.run(frames * oe)
        dt = time.perf_counter() - t0, time.process_time() - c0
    for p in tmp.glob("*.dump"):
        p.unlink()
    return dt


def _recorded(scene, frames, cache: Path, tmp: Path, recorder: str = "process"):
    out = tmp / "rec.nc"
    _rm(out)
    tm: dict = {}
    simulate(scene, out, frames=frames, cache_dir=cache, progress=False, timings=tm,
             recorder=recorder)
    _rm(out)
    return tm["record"], tm["finalize"], tm["record_cpu"]


def bench_speed(work: Path, quick: bool) -> dict:
    out = {}
    plan = [("demo", 2000 if quick else 4000, 5), ("paper", 150 if quick else 1000, 3)]
    if not quick:  # the ratio against the system size, between the demo and the paper
        plan[1:1] = [("demo-like 400/20", 3000, 3), ("demo-like 900/30", 2000, 3)]
    for name, frames, reps in plan:
        if name.startswith("demo-like"):
            n, w = (int(v) for v in name.split()[1].split("/"))
            scene = load_scene("demo").replace(name=f"demo{n}", geometry={"n_particles": n,
                                                                          "width": float(w)},
                                               protocol={"transient": 0.0})
        else:
            scene = load_scene(name)
        if name == "paper":
            scene = scene.replace(protocol={"transient": 0.0})
        t0 = time.perf_counter()
        state = prepare_state(scene, cache_dir=work / "cache")
        prep = time.perf_counter() - t0
        n_steps = frames * scene.protocol.output_every
        rows = {"bare": [], "recorded": [], "finalize": [], "dumps": [], "bare_cpu": [],
                "recorded_cpu": [], "dumps_cpu": [], "thread": [], "thread_cpu": [],
                "runs": [], "copies": []}
        for _ in range(reps):
            w, c = _bare(scene, state, frames)
            rows["bare"].append(w)
            rows["bare_cpu"].append(c)
            w, fin, c = _recorded(scene, frames, work / "cache", work)
            rows["recorded"].append(w)
            rows["finalize"].append(fin)
            rows["recorded_cpu"].append(c)
            rows["runs"].append(_floor(scene, state, frames, copy=False))
            rows["copies"].append(_floor(scene, state, frames, copy=True))
            w, _, c = _recorded(scene, frames, work / "cache", work, recorder="thread")
            rows["thread"].append(w)
            rows["thread_cpu"].append(c)
            w, c = _dumps(scene, state, frames, work)
            rows["dumps"].append(w)
            rows["dumps_cpu"].append(c)
        med = {k: statistics.median(v) for k, v in rows.items()}
        n_atoms = scene.n_total
        out[name] = {
            "atoms": n_atoms, "frames": frames, "steps": n_steps, "repeats": reps,
            "prepare_s": prep, "prepare_cached": state.cached,
            "ms_per_step": {k: med[k] / n_steps * 1e3
                            for k in ("bare", "recorded", "thread", "dumps")},
            "ns_per_particle_step": {k: med[k] / n_steps / n_atoms * 1e9
                                     for k in ("bare", "recorded", "thread", "dumps")},
            "ratio_recorded_vs_bare": med["recorded"] / med["bare"],
            "ratio_thread_vs_bare": med["thread"] / med["bare"],
            "ratio_runs_vs_bare": med["runs"] / med["bare"],
            "ratio_copies_vs_bare": med["copies"] / med["bare"],
            "ratios_per_repeat": [r / b for r, b in zip(rows["recorded"], rows["bare"])],
            "ratio_dumps_vs_bare": med["dumps"] / med["bare"],
            "cpu_ratio_recorded_vs_bare": med["recorded_cpu"] / med["bare_cpu"],
            "finalize_s": med["finalize"], "raw": rows,
        }
        print(f"[speed] {name}: {json.dumps(out[name]['ms_per_step'])} ratio "
              f"{out[name]['ratio_recorded_vs_bare']:.2f}", flush=True)
    return out


# ---------------------------------------------------------------------------- dt
def bench_dt(work: Path, quick: bool) -> dict:
    base = load_scene("demo")
    st = prepare_state(base, cache_dir=work / "cache")
    a0, step0 = st.meta["anchor0"], st.meta["step"]
    dts = [0.005, 0.01, 0.02, 0.04, 0.05, 0.1]
    delta_t = 0.2
    t_short, t_long = 100.0, (1000.0 if quick else 4000.0)
    results = {}
    series = {}
    for dt in dts:
        oe = int(round(delta_t / dt))
        scene = base.replace(protocol={"dt": dt, "output_every": oe})
        anchor = a0 + base.loading.v_spring * step0 * (base.protocol.dt - dt)
        nfr = int(round(t_long / delta_t))
        wx = np.empty(nfr)
        vx = np.empty(nfr)
        fn_snap = {}
        t0 = time.perf_counter()
        with Layer.from_restart(scene, st.restart, anchor0=anchor) as layer:
            for f in range(nfr):
                layer.run(oe, setup_=(f == 0))
                if f in (99, 499):  # 20 and 100 tau_c
                    fr = layer.frame()
                    key = np.minimum(fr.contact_i, fr.contact_j) * 100000 + np.maximum(
                        fr.contact_i, fr.contact_j)
                    fn_snap[f] = dict(zip(key.tolist(), fr.fn.tolist()))
                    wx[f], vx[f] = fr.wall_x, fr.wall_vx
                else:
                    wx[f], _ = layer.wall_position()
                    v = layer._atom_view("v")[: layer.nlocal]
                    ids = layer._atom_view("id")[: layer.nlocal]
                    vx[f] = float(v[ids - 1 >= layer.top.start, 0].mean())
        wall = time.perf_counter() - t0
        series[dt] = (wx, vx, fn_snap)
        ev = _offline(vx)
        sizes = wx[ev["end"].values] - wx[ev["start"].values] if len(ev) else np.array([])
        results[dt] = {"output_every": oe, "frames": nfr, "wall_s": wall,
                       "ms_per_frame": wall / nfr * 1e3, "slips": int(len(ev)),
                       "slips_gt_1d": int(np.sum(sizes > 1.0)),
                       "mean_size_gt_1d": float(np.mean(sizes[sizes > 1.0])) if np.any(sizes > 1.0) else None,
                       "total_displacement": float(wx[-1] - wx[0])}
        print(f"[dt] {dt}: {results[dt]}", flush=True)
    ref_wx, _, ref_fn = series[dts[0]]
    n_short = int(round(t_short / delta_t))
    for dt in dts:
        wx, _, fn = series[dt]
        r = results[dt]
        r["wall_x_err_20tau"] = float(np.max(np.abs(wx[:100] - ref_wx[:100])))
        r["wall_x_err_100tau"] = float(np.max(np.abs(wx[:n_short] - ref_wx[:n_short])))
        for f, label in ((99, "20tau"), (499, "100tau")):
            common = sorted(set(fn[f]) & set(ref_fn[f]))
            a = np.array([fn[f][k] for k in common])
            b = np.array([ref_fn[f][k] for k in common])
            r[f"fn_rel_l2_{label}"] = float(np.linalg.norm(a - b) / np.linalg.norm(b))
            r[f"contacts_changed_{label}"] = int(len(set(fn[f]) ^ set(ref_fn[f])))
    return {str(k): v for k, v in results.items()}


# ---------------------------------------------------------------------------- memory
_MEM_SNIPPET = """
import resource, sys, threading, time
sys.path.insert(0, {root!r})
import psutil
from grandata.sim import load_scene, simulate
proc = psutil.Process()
peaks = {{"parent": 0.0, "writer": 0.0, "sum": 0.0}}
def sample():
    while True:
        r = proc.memory_info().rss / 2 ** 20
        w = 0.0
        for k in proc.children(recursive=True):
            try:
                w += k.memory_info().rss / 2 ** 20
            except psutil.Error:
                pass
        peaks["parent"] = max(peaks["parent"], r)
        peaks["writer"] = max(peaks["writer"], w)
        peaks["sum"] = max(peaks["sum"], r + w)
        time.sleep(0.05)
threading.Thread(target=sample, daemon=True).start()
sc = load_scene("demo").replace(store={{"velocities": True, "tangential_forces": True}})
simulate(sc, {out!r}, frames={frames}, cache_dir={cache!r}, progress=False)
time.sleep(0.1)
print(peaks["parent"], peaks["writer"], peaks["sum"],
      resource.getrusage(resource.RUSAGE_SELF).ru_maxrss,
      resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss)
"""


def bench_memory(work: Path, quick: bool) -> dict:
    out = {}
    frames_list = (2000, 20000) if not quick else (500, 5000)
    for frames in frames_list:
        dest = work / f"mem{frames}.nc"
        _rm(dest)
        t0 = time.perf_counter()
        res = subprocess.run([PY, "-c", _MEM_SNIPPET.format(root=str(ROOT), out=str(dest),
                                                            frames=frames,
                                                            cache=str(work / "cache"))],
                             capture_output=True, text=True, check=True)
        parent, writer, both, maxrss, maxrss_kids = res.stdout.split()[-5:]
        out[str(frames)] = {"peak_rss_MiB": int(maxrss) / 1024,
                            "peak_rss_writer_MiB": int(maxrss_kids) / 1024,
                            "peak_rss_sampled_parent_MiB": float(parent),
                            "peak_rss_sampled_writer_MiB": float(writer),
                            "peak_rss_sampled_sum_MiB": float(both),
                            "wall_s": time.perf_counter() - t0,
                            "file_MiB": dest.stat().st_size / 2 ** 20}
        _rm(dest)
        print(f"[memory] {frames}: {out[str(frames)]}", flush=True)
    a, b = (out[str(f)] for f in frames_list)
    out["ratio"] = b["peak_rss_MiB"] / a["peak_rss_MiB"]
    out["ratio_writer"] = b["peak_rss_writer_MiB"] / a["peak_rss_writer_MiB"]
    out["ratio_sum"] = b["peak_rss_sampled_sum_MiB"] / a["peak_rss_sampled_sum_MiB"]
    return out


# ---------------------------------------------------------------------------- resume
def bench_resume(work: Path, quick: bool) -> dict:
    from grandata.io import open_run
    from grandata.schema import validate

    frames = 2000 if quick else 5000
    scene_path = ROOT / "grandata" / "scenes" / "demo.toml"
    cache = work / "cache"
    ref_path, kill_path = work / "ref.nc", work / "killed.nc"
    _rm(ref_path)
    _rm(kill_path)
    simulate(scene_path, ref_path, frames=frames, cache_dir=cache, progress=False)
    proc = subprocess.Popen([PY, "-m", "grandata.cli", "simulate", str(scene_path), "-o",
                             str(kill_path), "--frames", str(frames), "--cache-dir", str(cache),
                             "-q"], cwd=ROOT)
    parts = kill_path.with_name(kill_path.name + ".parts")
    cf = load_scene(scene_path).store.chunk_frames
    target = max(1, frames // cf // 2)  # kill about half-way
    while proc.poll() is None:
        if parts.exists() and len(list(parts.glob("part-*.nc"))) >= target:
            break
        time.sleep(0.02)
    if proc.poll() is not None:
        raise RuntimeError("the run finished before it could be killed; raise --frames")
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    partial = validate(open_run(kill_path))
    n_partial = int(partial.sizes["time"])
    t0 = time.perf_counter()
    simulate(scene_path, kill_path, frames=frames, resume=True, cache_dir=cache, progress=False)
    t_resume = time.perf_counter() - t0
    a, b = open_run(ref_path), open_run(kill_path)
    equal = {}
    for name in a.data_vars:
        if "time" in a[name].dims:
            equal[name] = bool(np.array_equal(a[name].values, b[name].values, equal_nan=True))
    equal["time"] = bool(np.array_equal(a.time.values, b.time.values))
    out = {"frames": frames, "killed_with_signal": -proc.returncode, "frames_at_kill": n_partial,
           "partial_valid": True, "resume_s": t_resume, "bitwise_equal": equal,
           "all_equal": all(equal.values())}
    _rm(ref_path)
    _rm(kill_path)
    print(f"[resume] {out}", flush=True)
    return out


# ---------------------------------------------------------------------------- demo
def bench_demo(work: Path) -> dict:
    from grandata.io import open_run
    from grandata.schema import validate
    from grandata.sim.figures import plot_wall_x

    scene_path = ROOT / "grandata" / "scenes" / "demo.toml"
    fresh = work / "fresh-cache"
    shutil.rmtree(fresh, ignore_errors=True)
    out = {}
    for label in ("empty cache", "warm cache"):
        dest = work / "demo.nc"
        _rm(dest)
        t0 = time.perf_counter()
        subprocess.run([PY, "-m", "grandata.cli", "simulate", str(scene_path), "-o", str(dest),
                        "--cache-dir", str(fresh), "-q"], cwd=ROOT, check=True)
        out[label] = {"wall_s": time.perf_counter() - t0}
        print(f"[demo] {label}: {out[label]}", flush=True)
    meta = json.loads(next((fresh / "states").glob("*.json")).read_text())
    out["prepare"] = meta["timings"]
    # the same run through the Python API, to split its cost (state cached)
    split = work / "demo_split.nc"
    _rm(split)
    tm: dict = {}
    simulate(scene_path, split, cache_dir=fresh, progress=False, timings=tm)
    out["split"] = tm
    _rm(split)
    ds = validate(open_run(work / "demo.nc"))
    ev = _offline(ds.wall_vx.values)
    wx = ds.wall_x.values
    sizes = wx[ev["end"].values] - wx[ev["start"].values]
    out.update({"frames": int(ds.sizes["time"]), "slips": int(len(ev)),
                "slips_gt_1d": int(np.sum(sizes > 1.0)),
                "slip_sizes_d": [round(float(s), 3) for s in sizes],
                "file_MiB": (work / "demo.nc").stat().st_size / 2 ** 20,
                "stick_vx_p99": float(np.percentile(np.abs(ds.wall_vx.values[
                    np.abs(ds.wall_vx.values) < 2e-3]), 99))})
    RESULTS.mkdir(parents=True, exist_ok=True)
    plot_wall_x(ds, ev, path=RESULTS / "sim_demo_wall_x.png")
    print(f"[demo] {out}", flush=True)
    _rm(work / "demo.nc")
    return out


# ---------------------------------------------------------------------------- pressure
def bench_pressure(work: Path, quick: bool) -> dict:
    """Both readings of p at the scale first measured (400 disks, width 20), same protocol.

    Counts the slips, the large ones (> 1 d), and the events triggered within 400 tau_c
    (2,000 frames) after a large slip ends: with stick-regime oscillations below v_l (the
    paper's description) there are few of those.
    """
    out = {}
    frames = 15000 if quick else 60000
    for unit in ("m d/tau_c^2", "k_n"):
        scene = load_scene("demo").replace(geometry={"n_particles": 400, "width": 20.0},
                                           loading={"pressure_unit": unit})
        st = prepare_state(scene, cache_dir=work / "cache")
        vx, wx = np.empty(frames), np.empty(frames)
        t0 = time.perf_counter()
        with Layer.from_restart(scene, st.restart, anchor0=st.meta["anchor0"]) as layer:
            for f in range(frames):
                layer.run(10, setup_=(f == 0))
                fr = layer.frame()
                vx[f], wx[f] = fr.wall_vx, fr.wall_x
        ev = _offline(vx)
        start, end, trig = (ev[c].to_numpy() for c in ("start", "end", "trigger"))
        sizes = wx[end] - wx[start] if len(ev) else np.array([])
        large_end = end[sizes > 1.0]
        after = [int(t) for t in trig
                 if np.any((t > large_end) & (t <= large_end + 2000))]
        stick = np.ones(frames, bool)
        for a, b in zip(start, end):
            stick[a:b + 1] = False
        out[unit] = {"normal_load": scene.normal_load, "frames": frames,
                     "tau_c": frames * 0.2, "slips": int(len(ev)),
                     "slips_gt_1d": int(np.sum(sizes > 1.0)),
                     "events_within_400tau_after_large_slip": len(after),
                     "stick_vx_p99": float(np.percentile(np.abs(vx[stick]), 99)) if stick.any() else None,
                     "wall_s": time.perf_counter() - t0}
        print(f"[pressure] {unit}: {out[unit]}", flush=True)
    return out


# ---------------------------------------------------------------------------- report
def _md(res: dict) -> str:
    L = ["# grandata.sim: benchmarks and physics checks", "",
         f"Machine: 2 cores shared with the team (load average at start "
         f"{res['meta']['loadavg'][0]:.1f}); LAMMPS {res['meta']['lammps']}; "
         f"run under `nice`. Produced by `benchmarks/bench_sim.py` "
         f"({res['meta']['date']}); medians of interleaved repeats.", ""]
    dates = res.get("section_dates", {})
    if len(set(dates.values())) > 1:
        L += ["Sections measured at different times (`--keep`): " + "; ".join(
            f"{k} {v}" for k, v in dates.items()) + ".", ""]
    if "physics" in res:
        p = res["physics"]
        L += ["## Contact model (binary collisions through grandata's LAMMPS set-up)", "",
              "| pair | dt | contact time (tau_c) | expected | restitution | min fn |",
              "|---|---|---|---|---|---|"]
        for c in p["collisions"]:
            L.append(f"| {c['pair']} | {c['dt']} | {c['duration']:.3f} | "
                     f"{c['expected_duration']:.3f} | {c['restitution']:.4f} | {c['min_fn']:.1e} |")
        lit = p["literal_pi2_over_2"]
        L += ["", f"With the paper's literal k_n = pi^2/2 (and restitution calibrated to 0.5) the "
              f"small-small collision lasts {lit['duration']:.3f} tau_c (restitution "
              f"{lit['restitution']:.3f}): outside 1.00 +- 0.02, hence grandata's default k_n = "
              f"5.2030 (unit collision time, see grandata/sim/contact.py).", "",
              f"Resting stack (60 disks, width 8, no spring): vertical contact force on the top "
              f"wall {p['stack']['top']:.6f} vs p L = {p['stack']['pL']:.6f} "
              f"({100 * p['stack']['top_rel_error']:+.3f} %), on the bottom wall "
              f"{p['stack']['bottom']:.6f} ({100 * p['stack']['bottom_rel_error']:+.3f} %).", "",
              f"Coulomb limit: max ft / (mu fn) = {p['coulomb']['max_ft_over_mu_fn']:.12f} over "
              f"{p['coulomb']['contacts_checked']:,} stored contacts (demo scene, 2,000 frames).", ""]
    if "speed" in res:
        L += ["## Speed: recording vs bare LAMMPS vs text dumps (same process, same input)", "",
              "| scene | atoms | bare LAMMPS ms/step | grandata (numpy + netCDF) ms/step | "
              "ns/particle-step bare / grandata | **ratio grandata/bare** (wall) | ratio per "
              "repeat | ratio (CPU, both processes) | writer thread instead: ratio | LAMMPS "
              "thread alone: `run` per frame / + copies | text dumps/bare | finalize (s) |",
              "|---|---|---|---|---|---|---|---|---|---|---|---|"]
        for name, s in res["speed"].items():
            m, n = s["ms_per_step"], s["ns_per_particle_step"]
            per = " / ".join(f"{r:.2f}" for r in s.get("ratios_per_repeat", []))
            L.append(f"| {name} | {s['atoms']} | {m['bare']:.4f} | {m['recorded']:.4f} | "
                     f"{n['bare']:.0f} / {n['recorded']:.0f} | "
                     f"**{s['ratio_recorded_vs_bare']:.2f}** | {per} | "
                     f"{s['cpu_ratio_recorded_vs_bare']:.2f} | {s['ratio_thread_vs_bare']:.2f} | "
                     f"{s['ratio_runs_vs_bare']:.2f} / {s['ratio_copies_vs_bare']:.2f} | "
                     f"{s['ratio_dumps_vs_bare']:.2f} | {s['finalize_s']:.1f} |")
        L += ["", "Every column comes from the same run of this benchmark, the variants "
              "interleaved repeat by repeat; ratios are of medians. grandata = `simulate()`'s "
              "recording (the default `recorder=\"process\"`): LAMMPS runs `output_every` steps "
              "per `run` command, the recording thread copies positions, velocities, image flags "
              "and the contacts (`compute pair/local` forces, `compute property/local` ids) "
              "straight into a slot of a shared-memory ring, and a writer process assembles, "
              "checks and writes the frames (part files) on the other core "
              "(grandata/sim/recorder.py). CPU ratio = CPU time of both processes over the bare "
              "run's. *Writer thread instead* = `recorder=\"thread\"`, the same work in a thread "
              "of the recording process (its numpy calls hold the GIL the LAMMPS thread needs "
              "between runs). *LAMMPS thread alone* = the recording loop without any writer: one "
              "`run` command per frame, then also the copies into the ring: the floor of this "
              "design (the local computes are LAMMPS' own cost: `pair/local` calls "
              "`pair->single()` per contact, `property/local` builds an occasional neighbour "
              "list). `finalize` = the writer's merge of its parts into the compressed RUN.nc, "
              "at the end (not in the ratio). Text dumps = the same frames written by LAMMPS "
              "itself as `dump custom` + `dump local` text files, the peer way of getting them "
              "out.", ""]
    if "dt" in res:
        L += ["## Time step: error against cost (demo scene, same initial state)", "",
              "Every run starts from the same prepared state (made at dt = 0.02) and outputs "
              "every 0.2 tau_c. Errors are against dt = 0.005: top-wall x (max over the first "
              "20 and 100 tau_c), relative L2 difference of fn over the contacts common to both "
              "at 20 and 100 tau_c (and how many contacts differ); slip statistics over the "
              "whole window.", "",
              "| dt | steps/frame | ms per frame | wall x err 20 tau | wall x err 100 tau | fn rel. "
              "err 20 tau | fn rel. err 100 tau | contacts differing 20 / 100 tau | slips | "
              "slips > 1 d | mean size > 1 d | displacement (d) |",
              "|---|---|---|---|---|---|---|---|---|---|---|---|"]
        for dt, r in res["dt"].items():
            ms = r["mean_size_gt_1d"]
            L.append(f"| {dt} | {r['output_every']} | {r['ms_per_frame']:.3f} | "
                     f"{r['wall_x_err_20tau']:.1e} | {r['wall_x_err_100tau']:.1e} | "
                     f"{r['fn_rel_l2_20tau']:.1e} | {r['fn_rel_l2_100tau']:.1e} | "
                     f"{r['contacts_changed_20tau']} / {r['contacts_changed_100tau']} | "
                     f"{r['slips']} | {r['slips_gt_1d']} | {'-' if ms is None else f'{ms:.2f}'} | "
                     f"{r['total_displacement']:.2f} |")
        L.append("")
    if "memory" in res:
        m = res["memory"]
        keys = [k for k in m if not k.startswith("ratio")]
        L += ["## Memory", "", "| frames | peak RSS, recording process (MiB) | peak RSS, writer "
              "process (MiB) | peak of their sum, sampled every 50 ms (MiB) | wall (s) | file "
              "(MiB) |", "|---|---|---|---|---|---|"]
        for k in keys:
            L.append(f"| {int(k):,} | {m[k]['peak_rss_MiB']:.0f} | "
                     f"{m[k].get('peak_rss_writer_MiB', float('nan')):.0f} | "
                     f"{m[k].get('peak_rss_sampled_sum_MiB', float('nan')):.0f} | "
                     f"{m[k]['wall_s']:.1f} | {m[k]['file_MiB']:.1f} |")
        L += ["", f"Demo scene storing vx, vy, ft. Peak RSS ratio {keys[1]} / {keys[0]} frames: "
              f"recording process **{m['ratio']:.3f}**, writer process "
              f"**{m.get('ratio_writer', float('nan')):.3f}**, sum "
              f"{m.get('ratio_sum', float('nan')):.3f} (target: within 10 %). Peaks are the "
              f"kernel's maxrss of each process (the sum double-counts the shared-memory ring, "
              f"at most 64 MiB). The ring holds at most two chunks of frames, the writer one "
              f"chunk; RunWriter.close() merges the parts with a 4 MiB HDF5 chunk cache per "
              f"variable (before that fix the merge grew to 598 MiB at 20,000 frames).", ""]
    if "resume" in res:
        r = res["resume"]
        L += ["## Kill and resume", "",
              f"`grandata simulate demo --frames {r['frames']}` killed with signal "
              f"{r['killed_with_signal']} (SIGKILL) at {r['frames_at_kill']} frames on disk; "
              f"the parts opened and validated; `--resume` completed it in {r['resume_s']:.1f} s. "
              f"Every frame variable equal bit for bit to an uninterrupted run: "
              f"**{r['all_equal']}** ({', '.join(k for k, v in r['bitwise_equal'].items() if v)}).",
              ""]
    if "demo" in res:
        d = res["demo"]
        L += ["## The demo", "",
              f"`grandata simulate grandata/scenes/demo.toml -o demo.nc`: "
              f"**{d['empty cache']['wall_s']:.0f} s** from an empty cache (preparing the state: "
              f"compression + relaxation {d['prepare']['compress_relax_s']:.1f} s, transient "
              f"{d['prepare']['transient_s']:.1f} s), **{d['warm cache']['wall_s']:.0f} s** with "
              f"the state cached; {d['frames']:,} frames, {d['file_MiB']:.0f} MiB."
              + (f" Split of a cached run: recording {d['split']['record']:.1f} s, the writer's "
                 f"final merge {d['split']['finalize']:.1f} s, the rest (Python start-up, "
                 f"imports, LAMMPS start) the difference." if "split" in d else ""), "",
              f"Slips by the offline rule (|v_x| > 2e-3, v_s = 2.5e-4, 50-output end window): "
              f"**{d['slips']}**, {d['slips_gt_1d']} of them larger than 1 d; sizes (d): "
              f"{d['slip_sizes_d']}. 99th percentile of |v_x| below v_l: {d['stick_vx_p99']:.1e}.",
              "", "![top wall x, slips marked](sim_demo_wall_x.png)", ""]
    if "pressure" in res:
        L += ["## Pressure reading (the paper's open question)", "",
              "400 disks, width 20 (the scale first measured), the demo's protocol (preload 0.2, "
              "3,000 tau_c transient), the two readings of p = 0.02:", "",
              "| reading | normal load p L | window (tau_c) | slips | slips > 1 d | events within "
              "400 tau_c after a large slip | 99th pct of \\|v_x\\| in stick |",
              "|---|---|---|---|---|---|---|"]
        for unit, r in res["pressure"].items():
            p99 = r.get("stick_vx_p99")
            L.append(f"| {unit} | {r['normal_load']:.3f} | {r.get('tau_c', 0):,.0f} | {r['slips']} | "
                     f"{r['slips_gt_1d']} | {r.get('events_within_400tau_after_large_slip', '-')} | "
                     f"{'-' if p99 is None else f'{p99:.1e}'} |")
        L.append("")
    L += _NOTES.splitlines()
    return "\n".join(L) + "\n"


_NOTES = """## Notes

**Contact model.** The normal force is LAMMPS' `hooke` spring-dashpot with `limit_damping`
(it never pulls, so the stored `fn` is a magnitude >= 0 by construction); the damping ratio
is calibrated so that the restitution of a binary collision *with* that clipping is exactly
`e_n` (LAMMPS is given `coeff_restitution 0.4363` for `e_n = 0.5`), and `k_n` so that the
small-small collision lasts exactly 1 tau_c (the paper's unit of time): `k_n = 5.2030`
instead of the paper's undamped `pi^2/2 = 4.9348`. `k_t = 6/7 k_n`, `k_s = k_n/400` follow.
A scene may give `k_n` as a number to use another value.

**Stability limit.** grandata refuses `omega_max dt > 1` with `omega_max = max(sqrt(k_n/m_eff),
sqrt(3 k_t/m_eff))`, `m_eff = m/2` (the tangential mode of rolling disks is the stiffest):
dt_max = 0.193 tau_c for the paper's stiffness, 0.061 for k_n 10x stiffer (allowed at
dt = 0.02, and it runs), 0.019 for 100x (refused before running, naming the limit).
velocity-Verlet is unstable at `omega dt >= 2`.

**Default dt.** The dt table compares trajectories from one state: the errors against
dt = 0.005 grow with dt (first order, as the tangential history and the damping are
integrated to first order): over 100 tau_c the wall position differs by ~2e-5 d and the
normal forces by ~1e-3 (relative) at dt = 0.02, 3-5x more at dt = 0.1, with contacts
starting to differ from dt = 0.05. Slip counts over the 4,000 tau_c window scatter between
all time steps (3-11 slips even between 0.005 and 0.01): the dynamics is chaotic, so slip
statistics converge only over many slips, not per trajectory. dt = 0.02 (the paper's value,
50 steps per collision) keeps force errors at 0.1 % for 1/3 of the cost of dt = 0.005;
dt = 0.04 would be about as accurate for 40 % less time and remains a sound choice for
exploratory runs, but the default stays with the paper so that runs compare with it.

**Prepared state.** `simulate` first needs the compressed, relaxed, pre-sheared state of the
scene; it is saved as a LAMMPS restart file in the user cache (`$GRANDATA_CACHE`, else
`$XDG_CACHE_HOME/grandata`, else `~/.cache/grandata`, subfolder `states/`), named
`<scene>-<key>.restart` with a JSON beside it (how it was made, what it cost). The key
hashes geometry, material, loading, dt, seed, the preparation protocol (drag, relaxation
criterion, transient) and the LAMMPS version: any other scene or engine gets its own state;
the number of frames, `output_every` and what is stored do not matter. Removing the folder
is always safe (`--no-cache` refreshes a state). Runs always start from the restart file,
so a cached and a fresh preparation give bit-identical runs (tested).

**Resume, bit for bit.** LAMMPS' own documentation says granular restarts are not exact:
during a run the damping uses half-step velocities, but the set-up after `read_restart`
evaluates forces with full-step velocities (and rebuilds neighbour lists), so the first
force after a restart differs in the last bits and the chaotic dynamics amplifies it (a
plain restart of the tiny test scene differs from the very next frame and by 1e-2 d after
2,000 steps: `tests/sim/test_simulate.py::test_plain_lammps_restart_is_not_bitwise`). grandata
therefore runs LAMMPS' set-up phase in the uninterrupted run too, at every checkpoint
(every `chunk_frames` frames: `run N pre yes`, a few ms), and resumes only from
checkpoints: both runs then execute the same operations in the same order, and every
frame variable is equal bit for bit (tiny scene in the tests, demo scene above). The
checkpoints live beside the output in `RUN.nc.lammps/` until the run is complete.

**Failures.** dt above the limit is refused when the scene is read; LAMMPS errors (lost
atoms), non-finite positions/velocities/forces and a particle moving more than 0.1 d per
step stop the run with the step named; the frames before it are kept in `RUN.nc.parts/`
(they open and validate) and `--resume` continues after a fix (tests inject each fault).
"""


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", default="physics,speed,dt,memory,resume,demo,pressure")
    ap.add_argument("--quick", action="store_true", help="smaller sizes (a smoke test)")
    ap.add_argument("--keep", action="store_true", help="merge into the existing sim.json")
    ap.add_argument("--md-only", action="store_true",
                    help="only rewrite sim.md from the existing sim.json")
    args = ap.parse_args()
    if args.md_only:
        (RESULTS / "sim.md").write_text(_md(json.loads((RESULTS / "sim.json").read_text())))
        return 0
    sections = [s.strip() for s in args.only.split(",") if s.strip()]
    from grandata.sim.engine import lammps_version

    res: dict = {}
    jpath = RESULTS / "sim.json"
    if args.keep and jpath.exists():
        res = json.loads(jpath.read_text())
    res["meta"] = {"date": time.strftime("%Y-%m-%d %H:%M"), "loadavg": os.getloadavg(),
                   "lammps": lammps_version(), "quick": args.quick}
    with tempfile.TemporaryDirectory(prefix="bench-sim-") as tmp:
        work = Path(tmp)
        for sec in sections:
            t0 = time.perf_counter()
            if sec == "physics":
                res["physics"] = bench_physics(work)
            elif sec == "speed":
                res["speed"] = bench_speed(work, args.quick)
            elif sec == "dt":
                res["dt"] = bench_dt(work, args.quick)
            elif sec == "memory":
                res["memory"] = bench_memory(work, args.quick)
            elif sec == "resume":
                res["resume"] = bench_resume(work, args.quick)
            elif sec == "demo":
                res["demo"] = bench_demo(work)
            elif sec == "pressure":
                res["pressure"] = bench_pressure(work, args.quick)
            else:
                raise SystemExit(f"unknown section {sec!r}")
            print(f"== {sec} done in {time.perf_counter() - t0:.0f} s", flush=True)
            res.setdefault("section_dates", {})[sec] = time.strftime("%Y-%m-%d %H:%M")
            RESULTS.mkdir(parents=True, exist_ok=True)
            jpath.write_text(json.dumps(res, indent=1, default=float))
            (RESULTS / "sim.md").write_text(_md(res))
    print((RESULTS / "sim.md").read_text())
    return 0


if __name__ == "__main__":
    sys.exit(main())
