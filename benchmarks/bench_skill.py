"""Benchmark of grandata.skill at paper scale (5e5 outputs).

Run: ``.venv/bin/python benchmarks/bench_skill.py [--repeat 3]``.
Prints a side-by-side table and writes ``benchmarks/results/skill.json`` and ``skill.md``.

Cases
-----
* ``molchan`` on a 5e5-output score with NaN and ties (~5e5 distinct thresholds), H = 50,
  300 slips: grandata's sort-based sweep (one numba pass for the window maxima, then sorts)
  against the naive definition vectorized per threshold (a cumulative-sum window test of
  ``score >= T`` for each T, a Python loop over thresholds), timed on 200 thresholds and
  scaled to all of them. The peer's tau and nu are checked equal to grandata's on those
  thresholds before its time is reported.
* ``bootstrap_area`` (1,000 resamples over 300 slip cycles).
* ``skill_dataset`` of a 5e5-output events file (3 measures x 2 paths, 5 horizons, the
  nulls, operating curves under both attributions and end rules): what ``grandata skill``
  computes, in-process, reading the events file.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))

import grandata.skill as sk  # noqa: E402

N = 500_000
H = 50


def case(n: int = N, seed: int = 0):
    rng = np.random.default_rng(seed)
    score = np.round(np.abs(rng.standard_t(4, size=n)), 4)  # ties
    score[rng.random(n) < 0.01] = np.nan
    starts = np.sort(rng.choice(np.arange(1000, n - 1000, 1500), 300, replace=False))
    slips = np.c_[starts, starts + rng.integers(5, 200, starts.size)]
    return score, slips


def naive(score, slips, H, thresholds):
    """The definition per threshold: alarm on at t iff some score[t'] >= T, t' in [t-H, t-1]."""
    n = score.size
    stick = np.ones(n, bool)
    stick[:H] = False
    for s, e in slips:
        stick[s:e + 1] = False
    starts = slips[slips[:, 0] >= H, 0]
    tau, nu = [], []
    for T in thresholds:
        raised = np.nan_to_num(score, nan=-np.inf) >= T
        cs = np.concatenate([[0], np.cumsum(raised)])
        t = np.arange(n)
        on = np.zeros(n, bool)
        on[H:] = (cs[t[H:]] - cs[t[H:] - H]) > 0
        tau.append(on[stick].mean())
        nu.append(1 - on[starts].mean())
    return np.array(tau), np.array(nu)


def timeit(fn, repeat):
    ts = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        ts.append(time.perf_counter() - t0)
    return statistics.median(ts), out


def events_file(tmp: Path) -> Path:
    import grandata.events as ev
    from _events_helpers import synthetic_dataset

    ds = synthetic_dataset(n=N, n_slips=300)
    res = ev.analyze(ds, ["v_x", "f_plr", "w2b0", "uc_v_x", "uc_f_plr", "uc_w2b0"])
    path = tmp / "events_5e5.nc"
    res.to_datatree(ds).to_netcdf(path)  # schema 2.0: a group per NME
    return path


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--tmp", type=Path, default=Path(os.environ.get("TMPDIR", "/tmp")) / "bench_skill")
    args = ap.parse_args()
    score, slips = case()
    sk.molchan(score[:5000], slips[:2], H)  # compile
    t_m, ds = timeit(lambda: sk.molchan(score, slips, H), args.repeat)
    K = ds.sizes["threshold"]
    sub = np.linspace(0, K - 1, 200).astype(int)
    t_n, (tau, nu) = timeit(lambda: naive(score, slips, H, ds["threshold"].values[sub]), 1)
    assert np.array_equal(tau, ds["tau"].values[sub]) and np.array_equal(nu, ds["nu"].values[sub]), "peer differs"
    t_naive_all = t_n * K / sub.size
    w = sk.alarm_windows(score, slips, H)
    t_b, _ = timeit(lambda: sk.bootstrap_area(w, n_boot=1000), args.repeat)
    args.tmp.mkdir(parents=True, exist_ok=True)
    path = events_file(args.tmp)
    import xarray as xr

    def whole():
        with xr.open_dataset(path) as evds:
            return sk.skill_dataset(evds.load())

    t_s, out = timeit(whole, args.repeat)
    # the verb itself (reads and validates the events file, writes SKILL.nc): wall and CPU time
    import resource
    import subprocess

    exe = Path(sys.executable).with_name("grandata")
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run([str(exe), "skill", str(path), "-o", str(args.tmp / "skill_5e5.nc"), "--force", "-q"], check=True,
                   stdout=subprocess.DEVNULL)
    t_cli = time.perf_counter() - t0
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu_cli = (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)
    res = {
        "n_outputs": N, "horizon": H, "n_slips": int(len(slips)), "n_thresholds": int(K),
        "molchan_s": t_m, "naive_200_thresholds_s": t_n, "naive_all_thresholds_s_scaled": t_naive_all,
        "naive_over_grandata": t_naive_all / t_m, "bootstrap_1000_s": t_b,
        "skill_dataset_s": t_s, "cli_wall_s": t_cli, "cli_cpu_s": cpu_cli, "skill_dataset_horizons": [int(h) for h in out["horizon"].values],
        "repeat": args.repeat, "machine": platform.platform(), "cpus": os.cpu_count(),
        "load_average": os.getloadavg()[0],
    }
    rows = [
        ("molchan, n = 5e5, H = 50", "**grandata `molchan` (numba window max + sorts)**", f"**{t_m:.3f} s**", "1.0"),
        ("", f"naive definition per threshold (numpy, 200 of {K} T timed, scaled)", f"{t_naive_all:.0f} s",
         f"{t_naive_all / t_m:.0f}x slower"),
        ("bootstrap, 1,000 resamples, 300 cycles", "grandata `bootstrap_area` (pair-count quadratic forms)", f"{t_b:.3f} s", "—"),
        ("`grandata skill` work on a 5e5-output events file", "grandata `skill_dataset` (6 NME x 5 H, nulls, curves)",
         f"{t_s:.1f} s", "—"),
        ("`grandata skill EVENTS.nc -o SKILL.nc`, 5e5 outputs", "the verb (read + validate, compute, write)",
         f"{t_cli:.1f} s wall, {cpu_cli:.1f} s CPU", "—"),
    ]
    table = "| case | method | median | vs grandata |\n|---|---|---:|---:|\n" + "\n".join(
        f"| {a} | {b} | {c} | {d} |" for a, b, c, d in rows)
    print(table)
    out_dir = ROOT / "benchmarks" / "results"
    (out_dir / "skill.json").write_text(json.dumps(res, indent=2) + "\n")
    md = (f"# grandata.skill benchmark\n\n`.venv/bin/python benchmarks/bench_skill.py --repeat {args.repeat}` "
          f"— medians on the shared 2-core machine (load average {res['load_average']:.1f}). Raw numbers: "
          f"`benchmarks/results/skill.json`. The peer's tau and nu are checked equal to grandata's first.\n\n"
          f"Score: 5e5 outputs of |Student t| rounded to 1e-4 (ties), 1 % NaN, {K} distinct thresholds; "
          f"300 slips.\n\n{table}\n\n**Goal (issue 23): `grandata skill` on 5e5 outputs in seconds — "
          f"{t_cli:.1f} s wall, {cpu_cli:.1f} s of CPU** for the verb (the wall time is the CPU time times the load of the shared machine), "
          f"{t_s:.1f} s for the whole SKILL dataset (6 NME keys x {len(res['skill_dataset_horizons'])} horizons "
          f"with 1,000-resample CIs, 4 reference scores, operating curves under 2 attributions x 2 end rules).\n")
    (out_dir / "skill.md").write_text(md)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
