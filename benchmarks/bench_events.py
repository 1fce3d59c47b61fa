"""Benchmark of grandata.events at paper scale (5e5 outputs).

Run: ``.venv/bin/python benchmarks/bench_events.py [--repeat 5]``.
Prints one side-by-side table and writes ``benchmarks/results/events.json``.

Cases
-----
* T_e scan, 200 thresholds, on a 5e5-sample NME (goal: < 2 s): grandata's numba scan
  against (a) a numpy-vectorized count per threshold in a Python loop (an independent
  implementation of the same rule, valid for NaN-free series) and (b) the pure-Python
  streaming detector (timed on 10 thresholds, scaled to 200).
* The single-threshold batch detector and the streaming detector, samples/s.
* The offline rule on 5e5 samples of v_x, against the plain-Python reference rule of
  tests/_events_helpers.py.
* The whole analysis (analyze) of a synthetic 5e5-output dataset with three NME keys.
Every peer's result is checked equal to grandata's before its time is reported.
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

import grandata.events as ev  # noqa: E402
from _events_helpers import ref_offline, synthetic_dataset  # noqa: E402

N = 500_000
K = 200
M = 25
BURN = 100


def nme_series(n: int, seed: int = 0) -> np.ndarray:
    """Stick-like noise (Student t, std ~0.03) with ~1,000 bursts of up to 100x."""
    rng = np.random.default_rng(seed)
    e = 0.02 * rng.standard_t(4, size=n)
    for b in rng.integers(0, n, size=n // 500):
        e[b : b + rng.integers(5, 80)] *= rng.uniform(2, 100)
    return e


def numpy_counts(abs_e: np.ndarray, T: float, m: int, burn_in: int) -> int:
    """Event count at T by numpy (NaN-free series): clusters of exceedances separated by
    runs of >= m + 1 below-threshold samples; a run of exceedances at the first sample
    after the burn-in cannot start an event."""
    a = abs_e[burn_in:]
    idx = np.flatnonzero(a >= T)
    if idx.size == 0:
        return 0
    if idx[0] == 0:  # leading exceedances have no below-threshold predecessor
        lead = np.flatnonzero(np.diff(idx) > 1)
        if lead.size == 0:
            return 0
        idx = idx[lead[0] + 1 :]
    return 1 + int(np.count_nonzero(np.diff(idx) - 1 >= m + 1))


def timeit(fn, repeat: int) -> tuple[float, list[float], object]:
    out = fn()  # warm-up (numba compile / caches)
    ts = []
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        ts.append(time.perf_counter() - t)
    return statistics.median(ts), ts, out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    R = args.repeat
    e = nme_series(N)
    abs_e = np.abs(e)
    grid = ev.threshold_grid(e, num=K, burn_in=BURN)
    rows: list[dict] = []

    # ---- T_e scan
    t_scan, ts_scan, sc = timeit(lambda: ev.scan_thresholds(e, grid, m=M, burn_in=BURN), R)
    t_np, ts_np, np_counts = timeit(lambda: np.array([numpy_counts(abs_e, T, M, BURN) for T in grid]), R)
    assert np.array_equal(np_counts, sc.counts), "numpy peer disagrees with the scan"
    sub = grid[:: K // 10]

    def stream():
        counts = []
        for T in sub:
            d = ev.StreamingDetector(T, m=M, burn_in=BURN, keep=False)
            upd = d.update
            for x in e:
                upd(x)
            counts.append(d.n_events + int(d.in_event))
        return counts

    t_st, ts_st, st_counts = timeit(stream, 1)
    assert st_counts == sc.counts[:: K // 10].tolist(), "streaming detector disagrees with the scan"
    t_st200 = t_st * K / len(sub)
    rows += [
        {"case": f"T_e scan, {K} thresholds, n={N:.0e}", "method": "grandata scan_thresholds (numba)", "median_s": t_scan, "runs_s": ts_scan},
        {"case": f"T_e scan, {K} thresholds, n={N:.0e}", "method": "numpy vectorized count, Python loop over T_e", "median_s": t_np, "runs_s": ts_np},
        {"case": f"T_e scan, {K} thresholds, n={N:.0e}", "method": f"pure-Python StreamingDetector (timed on {len(sub)} T_e, x{K // len(sub)})", "median_s": t_st200, "runs_s": [t_st]},
    ]

    # ---- single threshold, samples/s
    T1 = float(sc.Te_c)
    t_b, ts_b, _ = timeit(lambda: ev.online_events(e, T1, m=M, burn_in=BURN), R)
    rows.append({"case": "one threshold (T_e^c)", "method": "grandata online_events (numba)", "median_s": t_b, "runs_s": ts_b, "samples_per_s": N / t_b})
    rows.append({"case": "one threshold (T_e^c)", "method": "grandata StreamingDetector.update (Python)", "median_s": t_st / len(sub), "runs_s": [t_st / len(sub)], "samples_per_s": N * len(sub) / t_st})

    # ---- offline rule
    ds = synthetic_dataset(n=N, n_slips=300, seed=3)
    vx = ds["v_x"].values
    t_off, ts_off, off = timeit(lambda: ev.offline_slips(vx), R)
    t_ref, ts_ref, ref = timeit(lambda: ref_offline(vx), 1)
    assert list(zip(off["start"], off["end"], off["complete"])) == ref, "offline reference disagrees"
    rows.append({"case": f"offline slips, n={N:.0e} ({len(off)} slips)", "method": "grandata offline_slips (numba)", "median_s": t_off, "runs_s": ts_off})
    rows.append({"case": f"offline slips, n={N:.0e} ({len(off)} slips)", "method": "plain-Python reference rule", "median_s": t_ref, "runs_s": ts_ref})

    # ---- whole analysis
    keys = ["v_x", "f_plr", "w2b0"]
    t_an, ts_an, an = timeit(lambda: ev.analyze(ds, keys), max(1, R // 2))
    rows.append({"case": f"analyze, n={N:.0e}, 3 NME keys x {K} T_e", "method": "grandata analyze", "median_s": t_an, "runs_s": ts_an})

    # ---- table
    ref_by_case: dict[str, float] = {}
    for r in rows:
        ref_by_case.setdefault(r["case"], r["median_s"])
        r["ratio_vs_grandata"] = r["median_s"] / ref_by_case[r["case"]]
    w = max(len(r["method"]) for r in rows)
    print(f"grandata.events benchmark (median of {R} runs; {platform.processor() or platform.machine()}, {os.cpu_count()} cores)")
    case = None
    for r in rows:
        if r["case"] != case:
            case = r["case"]
            print(f"\n{case}")
        sps = f"  {r['samples_per_s']:.3g} samples/s" if "samples_per_s" in r else ""
        print(f"  {r['method']:<{w}}  {r['median_s']:9.4f} s  x{r['ratio_vs_grandata']:8.1f}{sps}")
    goal = t_scan < 2.0
    print(f"\nT_e scan goal (< 2 s for {K} thresholds on {N:.0e} samples): {'met' if goal else 'NOT met'} ({t_scan:.3f} s)")
    out = {
        "n": N, "thresholds": K, "m": M, "burn_in": BURN, "repeat": R,
        "python": platform.python_version(), "cpu_count": os.cpu_count(),
        "scan_goal_s": 2.0, "scan_goal_met": bool(goal), "rows": rows,
        "offline_slips": len(off), "analysis_Te_c": {k: float(v) for k, v in an.Te_c.items()},
    }
    res = ROOT / "benchmarks" / "results"
    res.mkdir(parents=True, exist_ok=True)
    (res / "events.json").write_text(json.dumps(out, indent=2))
    print(f"wrote {res / 'events.json'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
