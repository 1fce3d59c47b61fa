"""``grandata simulate`` on 1 and 2 MPI ranks beside bare LAMMPS on the same ranks, and the
statistics of a 2-rank run against the run-to-run scatter of 1-rank runs.

Speed (ms per step, medians of interleaved repeats): for the paper's layer (2,600 atoms)
and a layer eight times as long (19,968 atoms: 19,200 disks, 384 d wide, as deep as the
paper's), each on 1 and 2 ranks (``mpiexec -n R`` of the lammps[mpi] wheel's MPICH):

* *bare*: the same LAMMPS input from the same prepared state, ``run`` of all the steps in
  one command, nothing extracted;
* *grandata*: :func:`grandata.sim.simulate` recording every 10th step (frames gathered to
  rank 0, assembled and written by its writer process).

Statistics: the demo scene (220 atoms, 50,000 frames = 10,000 tau_c) on 1 rank for several
seeds and on 2 ranks: the offline slip rate, the mean slip size and the stick-regime
frequency of v_x (:mod:`grandata.regime`).

    python benchmarks/bench_mpi.py [--quick] [--seeds 1,2,3,4] [--mpi-seeds 1,2]

Writes ``benchmarks/results/mpi.{json,md}``. The machine has 2 cores shared with other
agents: the load average is recorded beside every number.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"
sys.path.insert(0, str(Path(__file__).resolve().parent))
from _scratch import scratch  # noqa: E402

WORK = Path(os.environ.get("GRANDATA_BENCH_MPI") or scratch("mpi_bench"))
#: the speed scenes: (name, tables merged into the shipped scene, frames, repeats)
SPEED = [
    ("paper 2,600", "paper", {"protocol": {"transient": 0.0}}, 1000, 3),
    ("long 19,968", "paper", {"scene": {"name": "paper-long"},
                              "geometry": {"n_particles": 19200, "width": 384.0},
                              "protocol": {"transient": 0.0, "relax_ratio": 1e-2}}, 200, 2),
]


def _scene(base: str, tables: dict) -> dict:
    from grandata.sim import load_scene

    sc = load_scene(base)
    kw = {k: v for k, v in tables.items() if k != "scene"}
    if "scene" in tables:
        kw["name"] = tables["scene"]["name"]
    return json.loads(json.dumps(sc.replace(**kw).to_dict(), default=str))


# ------------------------------------------------------------------ in the MPI ranks
def worker(kind: str, scene_json: str, frames: int, out: str, cache: str) -> None:
    """One measurement on every rank of this ``mpiexec`` (rank 0 writes ``out``)."""
    from grandata.sim import load_scene, prepare_state, simulate
    from grandata.sim.parallel import layer_class, world

    ranks = world()
    scene = load_scene(json.loads(Path(scene_json).read_text()))
    t0 = time.perf_counter()
    state = prepare_state(scene, cache_dir=cache)
    res = {"kind": kind, "ranks": ranks.size, "atoms": scene.n_total, "frames": frames,
           "prepare_s": time.perf_counter() - t0, "prepare_cached": state.cached}
    oe = scene.protocol.output_every
    if kind == "bare":
        with layer_class().from_restart(scene, state.restart, anchor0=state.meta["anchor0"]) as layer:
            layer.run(oe, setup_=True)
            ranks.barrier()
            t0 = time.perf_counter()
            layer.run(frames * oe)
            ranks.barrier()
            res["seconds"] = time.perf_counter() - t0
    elif kind == "record":
        path = Path(out).with_suffix(".nc")
        if ranks.root:
            for p in (path, Path(str(path) + ".parts"), Path(str(path) + ".lammps")):
                subprocess.run(["rm", "-rf", str(p)], check=True)
        ranks.barrier()
        tm: dict = {}
        simulate(scene, path, frames=frames, cache_dir=cache, progress=False, timings=tm)
        res["seconds"] = tm.get("record", float("nan"))
        res["finalize_s"] = tm.get("finalize", float("nan"))
        if ranks.root:
            path.unlink()
    elif kind == "run":  # a whole run kept for the statistics
        path = Path(out).with_suffix(".nc")
        if ranks.root and not path.exists():
            subprocess.run(["rm", "-rf", str(path) + ".parts", str(path) + ".lammps"], check=True)
        ranks.barrier()
        if not path.exists():
            tm = {}
            simulate(scene, path, frames=frames, cache_dir=cache, progress=False, timings=tm)
            res["seconds"] = tm.get("record", float("nan"))
    res["steps"] = frames * oe
    res["ms_per_step"] = res.get("seconds", float("nan")) / res["steps"] * 1e3
    if ranks.root:
        Path(out).write_text(json.dumps(res))


# ------------------------------------------------------------------ orchestration
def _load() -> float:
    return round(os.getloadavg()[0], 2)


def measure(kind: str, ranks: int, scene: dict, frames: int, tag: str) -> dict:
    from grandata.sim.parallel import mpiexec

    WORK.mkdir(parents=True, exist_ok=True)
    sj = WORK / f"{tag}.scene.json"
    sj.write_text(json.dumps(scene))
    out = WORK / f"{tag}.{kind}.{ranks}.json"
    out.unlink(missing_ok=True)
    cmd = [sys.executable, __file__, "--worker", kind, str(sj), str(frames), str(out),
           str(WORK / "cache")]
    if ranks > 1:
        cmd = [mpiexec(), "-n", str(ranks)] + cmd
    load0 = _load()
    subprocess.run(cmd, check=True, cwd=ROOT, env={**os.environ, "PYTHONPATH": str(ROOT)})
    res = json.loads(out.read_text())
    res["load_before"], res["load_after"] = load0, _load()
    return res


def bench_speed(quick: bool) -> list[dict]:
    rows = []
    for name, base, tables, frames, reps in SPEED:
        scene = _scene(base, tables)
        if quick:
            frames, reps = max(20, frames // 10), 1
        tag = scene["scene"]["name"]
        # prepare the state once, on 2 ranks (the cache key does not depend on the ranks)
        prep = measure("bare", 2, scene, 1, tag)
        print(f"[{name}] prepared in {prep['prepare_s']:.0f} s on 2 ranks "
              f"(cached: {prep['prepare_cached']})", flush=True)
        runs: dict[tuple[str, int], list[dict]] = {}
        for _ in range(reps):  # interleaved: bare and grandata, 1 and 2 ranks, in turn
            for ranks in (1, 2):
                for kind in ("bare", "record"):
                    r = measure(kind, ranks, scene, frames, tag)
                    runs.setdefault((kind, ranks), []).append(r)
                    print(f"[{name}] {kind:>6} on {ranks} rank(s): {r['ms_per_step']:.3f} "
                          f"ms/step (load {r['load_before']:.1f})", flush=True)
        for ranks in (1, 2):
            bare = statistics.median(r["ms_per_step"] for r in runs[("bare", ranks)])
            rec = statistics.median(r["ms_per_step"] for r in runs[("record", ranks)])
            rows.append({"scene": name, "atoms": scene_atoms(scene), "ranks": ranks,
                         "frames": frames, "repeats": reps, "bare_ms_per_step": bare,
                         "grandata_ms_per_step": rec, "ratio": rec / bare,
                         "prepare_s": prep["prepare_s"],
                         "loads": [r["load_before"] for k in ("bare", "record")
                                   for r in runs[(k, ranks)]],
                         "raw": {k: [r["ms_per_step"] for r in runs[(k, ranks)]]
                                 for k in ("bare", "record")}})
    return rows


def scene_atoms(scene: dict) -> int:
    g = scene["geometry"]
    return int(g["n_particles"] + 2 * round(g["width"] / g["wall_spacing"]))


def stats_of(path: Path) -> dict:
    import numpy as np
    import xarray as xr

    from grandata.regime import StickWindows, offline_slips, slip_displacement, stick_frequency

    with xr.open_dataset(path) as ds:
        vx = ds["wall_vx"].values.astype(float)
        wall = ds["wall_x"].values.astype(float)
        dt_out = float(ds.attrs["dt"]) * float(ds.attrs["output_every"])
        ranks = int(ds.attrs.get("mpi_ranks", 1))
    slips = offline_slips(vx)
    done = slips[slips["complete"]]
    sw = StickWindows.from_v_x(vx)
    # segments of 1024 outputs: the demo's stick oscillation lies below the 512 segments'
    # lowest searched frequency (3 x 2 pi / 512 = 0.037 rad/output)
    sf = stick_frequency(vx, sw.windows, segment=1024)
    size = slip_displacement(done, wall)
    return {"ranks": ranks, "frames": int(vx.size), "slips": int(len(done)),
            "slip_rate_per_1000_tau": 1e3 * len(done) / (vx.size * dt_out),
            "slip_size_mean": float(np.mean(size)) if len(size) else float("nan"),
            "stick_fraction": float(sw.mask.mean()), "stick_omega_vx": sf.omega,
            "stick_omega_at_floor": bool(sf.at_floor), "stick_line_omega": sf.line_omega,
            "stick_line_ratio": sf.line_ratio,
            "vx_stick_std": float(np.std(vx[sw.mask]))}


def bench_stats(seeds: list[int], mpi_seeds: list[int], frames: int) -> list[dict]:
    out = []
    for ranks, ss in ((1, seeds), (2, mpi_seeds)):
        for seed in ss:
            scene = _scene("demo", {"protocol": {"seed": seed}})
            tag = f"demo-seed{seed}-r{ranks}"
            r = measure("run", ranks, scene, frames, tag)
            st = stats_of((WORK / f"{tag}.run.{ranks}.json").with_suffix(".nc"))
            st.update(seed=seed, record_s=r.get("seconds"), load=r["load_before"])
            print(f"[stats] seed {seed} on {ranks} rank(s): {st['slips']} slips, "
                  f"{st['slip_rate_per_1000_tau']:.2f} per 1000 tau_c, stick omega "
                  f"{st['stick_omega_vx']:.4f}", flush=True)
            out.append(st)
    return out


def table(speed: list[dict], stats: list[dict]) -> str:
    L = []
    if speed:
        L += ["| layer | atoms | MPI ranks | bare LAMMPS ms/step | grandata ms/step | "
              "grandata / bare | speed-up of 2 ranks (grandata) | load during (1 min) |",
              "| --- | ---: | ---: | ---: | ---: | ---: | ---: | --- |"]
        one = {r["scene"]: r for r in speed if r["ranks"] == 1}
        for r in speed:
            up = one[r["scene"]]["grandata_ms_per_step"] / r["grandata_ms_per_step"]
            L.append(f"| {r['scene']} | {r['atoms']} | {r['ranks']} | {r['bare_ms_per_step']:.3f} "
                     f"| {r['grandata_ms_per_step']:.3f} | {r['ratio']:.2f} | "
                     + ("-" if r["ranks"] == 1 else f"{up:.2f}")
                     + f" | {min(r['loads']):.1f}-{max(r['loads']):.1f} |")
        L.append("")
    if stats:
        L += ["| run | seed | slips | slips / 1000 tau_c | mean slip size (d) | stick share | "
              "v_x stick omega (rad/output, 1024-output segments) | its most prominent line "
              "(rad/output, height) | std of v_x in stick |",
              "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |"]
        for s in stats:
            L.append(f"| {s['ranks']} rank{'s' if s['ranks'] > 1 else ''} | {s['seed']} | "
                     f"{s['slips']} | {s['slip_rate_per_1000_tau']:.2f} | {s['slip_size_mean']:.2f} "
                     f"| {s['stick_fraction']:.3f} | "
                     f"{'≤ ' if s['stick_omega_at_floor'] else ''}{s['stick_omega_vx']:.4f} | "
                     f"{s['stick_line_omega']:.4f} ({s['stick_line_ratio']:.1f}) | "
                     f"{s['vx_stick_std']:.2e} |")
        one = [s for s in stats if s["ranks"] == 1]
        two = [s for s in stats if s["ranks"] == 2]
        if len(one) > 1 and two:
            L.append("")
            for key, label in (("slip_rate_per_1000_tau", "slip rate"),
                               ("slip_size_mean", "mean slip size"),
                               ("stick_fraction", "stick share"),
                               ("stick_omega_vx", "v_x stick omega"),
                               ("stick_line_omega", "v_x stick line"),
                               ("vx_stick_std", "std of v_x in stick")):
                v1 = [s[key] for s in one]
                lo, hi = min(v1), max(v1)
                m, sd = statistics.mean(v1), statistics.stdev(v1)
                inside = all(lo - 1e-12 <= s[key] <= hi + 1e-12 for s in two)
                z = [abs(s[key] - m) / sd if sd > 0 else 0.0 for s in two]
                v2 = [s[key] for s in two]
                pval = float("nan")
                if sd > 0 and len(v2) > 1:
                    from scipy.stats import ttest_ind

                    pval = float(ttest_ind(v1, v2, equal_var=False).pvalue)
                L.append(f"* {label}: 1 rank {m:.4g} ± {sd:.2g} (range {lo:.4g}-{hi:.4g}, "
                         f"{len(v1)} seeds); 2 ranks "
                         + ", ".join(f"{s[key]:.4g}" for s in two)
                         + f" -> {'inside the range' if inside else 'outside the range'}, "
                         f"|z| = {', '.join(f'{x:.1f}' for x in z)}"
                         + (f", Welch t-test p = {pval:.2f}" if pval == pval else ""))
    return "\n".join(L)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--quick", action="store_true")
    p.add_argument("--seeds", default="1,2,3,4")
    p.add_argument("--mpi-seeds", default="1,2")
    p.add_argument("--stats-frames", type=int, default=50000)
    p.add_argument("--no-speed", action="store_true")
    p.add_argument("--no-stats", action="store_true")
    p.add_argument("--no-save", action="store_true")
    p.add_argument("--keep-speed", action="store_true",
                   help="take the speed rows from the saved mpi.json (with --no-speed: redo "
                        "only the statistics, from the runs kept in the work folder)")
    p.add_argument("--worker", nargs=5, help=argparse.SUPPRESS)
    a = p.parse_args(argv)
    if a.worker:
        kind, sj, frames, out, cache = a.worker
        worker(kind, sj, int(frames), out, cache)
        return 0
    sys.path.insert(0, str(ROOT))
    load0 = _load()
    t0 = time.perf_counter()
    speed = [] if a.no_speed else bench_speed(a.quick)
    if a.keep_speed and not speed:
        speed = json.loads((RESULTS / "mpi.json").read_text())["speed"]
    seeds = [int(s) for s in a.seeds.split(",") if s]
    mseeds = [int(s) for s in a.mpi_seeds.split(",") if s]
    stats = [] if a.no_stats else bench_stats(seeds, mseeds,
                                              2000 if a.quick else a.stats_frames)
    text = table(speed, stats)
    text += (f"\n\nLoad average (1 min) of the machine: {load0:.1f} at the start, {_load():.1f} "
             f"at the end; {time.perf_counter() - t0:.0f} s in all.")
    print(text)
    if not a.no_save:
        rev = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT,
                             capture_output=True, text=True).stdout.strip()
        RESULTS.mkdir(parents=True, exist_ok=True)
        (RESULTS / "mpi.json").write_text(json.dumps({
            "benchmark": "mpi", "revision": rev, "date": time.strftime("%Y-%m-%d %H:%M:%S"),
            "machine": {"cpus": os.cpu_count(), "python": platform.python_version()},
            "speed": speed, "stats": stats}, indent=1))
        (RESULTS / "mpi.md").write_text(
            "# grandata simulate on MPI ranks\n\n"
            f"`python benchmarks/bench_mpi.py`, revision {rev}.\n\n" + text + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
