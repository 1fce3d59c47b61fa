"""Benchmark of the exact W2 distance between consecutive PD0 diagrams against its peers.

Run: ``.venv/bin/python benchmarks/bench_wasserstein.py [--run RUN.nc]
[--start S] [--pairs N] [--quick]``

Compares, on the same consecutive pairs (PD0(t), PD0(t+1)) (best of 3 runs per pair for
grandata and POT, one run for scipy):

* grandata: :func:`grandata.measures.optimal_transport.wasserstein` (exact: certified sparse
  shortest augmenting paths), and :func:`~grandata.measures.optimal_transport.wasserstein_consecutive`
  over the whole sequence;
* POT through ``gudhi.wasserstein.wasserstein_distance(order=2, internal_p=inf)`` on
  (death, birth)-flipped diagrams (POT/gudhi assume points above the diagonal);
* ``scipy.optimize.linear_sum_assignment`` on the standard augmented ``(n + m)``-square
  cost matrix.

Prints one table (medians over pairs, per-pair milliseconds), the ratios POT/grandata and
scipy/grandata, the maximum relative error of grandata against POT and scipy over the
benchmarked pairs, and the extrapolation to a 5e5-frame run on 2 cores; writes
``benchmarks/results/wasserstein.json`` and ``wasserstein.md``.

Frames: without ``--run``, synthetic force networks of the paper's size (2,500 disks on a
jittered triangular lattice, Delaunay contacts pruned to 4,400, exponential forces of
mean 1; PD0 by a union-find checked against gudhi in the tests, ~700 finite points) in
three regimes: quiet (forces times ``exp(N(0, 0.002))``, no contact change), active
(2 %, 3 contacts broken and 3 made per frame) and very different (20 %, 40 and 40).
Calibration on the demo run (400 system disks): per point, consecutive real PD0s differ
by ~4e-4 of the mean force in stick phases and by ~0.03-0.06 at the largest slips, i.e.
stick frames are quieter than "quiet" and the largest slips resemble "active"; "very
different" is beyond anything seen between consecutive real frames (an adversarial case).
With ``--run RUN.nc`` (a grandata raw run), the PD0 of frames ``start .. start + pairs``
of that run (``grandata.measures.force_network`` + ``grandata.measures.persistence_diagram``)
are benchmarked too (``--no-synthetic``: only them).
"""

from __future__ import annotations

import argparse
import datetime as _dt
import json
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from grandata.measures import _w2_sparse  # noqa: E402
from grandata.measures._w2_synthetic import diagram_sequence  # noqa: E402
from grandata.measures.optimal_transport import (  # noqa: E402
    _wasserstein_power_dense,
    wasserstein,
    wasserstein_consecutive,
)

RESULTS = ROOT / "benchmarks" / "results"
N_RUN = 500_000
CORES = 2
REPEATS = 3  # grandata and POT: best of 3 per pair (scipy: 1), then medians over pairs

SYNTHETIC = [
    # name, noise, broken, made
    ("synthetic quiet (0.2 %, no contact change)", 0.002, 0, 0),
    ("synthetic active (2 %, 3+3 contacts)", 0.02, 3, 3),
    ("synthetic very different (20 %, 40+40 contacts)", 0.20, 40, 40),
]


def run_diagrams(path: str, start: int, n_frames: int) -> list[np.ndarray]:
    """PD0 of frames ``start .. start + n_frames - 1`` of a raw run file."""
    import xarray as xr

    import grandata.measures as M

    ds = xr.open_dataset(path)
    stop = min(start + n_frames, ds.sizes["time"])
    role = ds["role"].values
    sl = slice(start, stop)
    ci = ds["contact_i"][sl].values
    cj = ds["contact_j"][sl].values
    fn = ds["fn"][sl].values
    nc = ds["n_contacts"][sl].values
    out = []
    for t in range(stop - start):
        i, j, w = M.force_network(ci[t], cj[t], fn[t], role, int(nc[t]))
        out.append(M.persistence_diagram(i, j, w))
    ds.close()
    return out


def pot_w2(a: np.ndarray, b: np.ndarray) -> float:
    import gudhi.wasserstein as gw

    return float(gw.wasserstein_distance(a[:, ::-1], b[:, ::-1], order=2, internal_p=np.inf))


def scipy_w2(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.sqrt(_wasserstein_power_dense(a, b, 2.0, np.inf)))


def bench_sequence(name: str, dgms: list[np.ndarray], with_scipy: bool) -> dict:
    """Time every method once per consecutive pair; errors against POT and scipy."""
    pairs = list(zip(dgms[:-1], dgms[1:]))
    # warm-up (numba compilation is cached on disk, but the first call loads it)
    wasserstein(*pairs[0])
    pot_w2(*pairs[0])
    t_ours, t_pot, t_sp = [], [], []
    w_ours, w_pot, w_sp = [], [], []
    for a, b in pairs:
        best_o = best_p = np.inf
        for _ in range(REPEATS):
            t0 = time.perf_counter()
            wo = wasserstein(a, b)
            t1 = time.perf_counter()
            wp = pot_w2(a, b)
            t2 = time.perf_counter()
            best_o = min(best_o, t1 - t0)
            best_p = min(best_p, t2 - t1)
        w_ours.append(wo)
        w_pot.append(wp)
        t_ours.append(best_o)
        t_pot.append(best_p)
        if with_scipy:
            t2 = time.perf_counter()
            w_sp.append(scipy_w2(a, b))
            t_sp.append(time.perf_counter() - t2)
    t_cons = np.inf
    for _ in range(REPEATS):
        t0 = time.perf_counter()
        w_cons = wasserstein_consecutive(dgms)
        t_cons = min(t_cons, (time.perf_counter() - t0) / len(pairs))
    w_ours = np.array(w_ours)
    w_pot = np.array(w_pot)
    rel = np.abs(w_ours - w_pot) / np.maximum(np.abs(w_pot), 1e-300)
    res = {
        "name": name,
        "pairs": len(pairs),
        "points_mean": float(np.mean([len(d) for d in dgms])),
        "points_min": int(min(len(d) for d in dgms)),
        "points_max": int(max(len(d) for d in dgms)),
        "w2_median": float(np.median(w_pot)),
        "ours_ms_median": 1e3 * float(np.median(t_ours)),
        "ours_ms_p90": 1e3 * float(np.percentile(t_ours, 90)),
        "ours_ms_mean": 1e3 * float(np.mean(t_ours)),
        "ours_consecutive_ms_per_pair": 1e3 * t_cons,
        "pot_ms_median": 1e3 * float(np.median(t_pot)),
        "pot_ms_p90": 1e3 * float(np.percentile(t_pot, 90)),
        "pot_ms_mean": 1e3 * float(np.mean(t_pot)),
        "max_rel_err_vs_pot": float(rel.max()),
        "consecutive_equals_pairwise": bool(np.array_equal(w_cons, w_ours)),
    }
    res["ratio_pot_over_ours"] = res["pot_ms_median"] / res["ours_ms_median"]
    if with_scipy:
        w_sp = np.array(w_sp)
        res["scipy_ms_median"] = 1e3 * float(np.median(t_sp))
        res["ratio_scipy_over_ours"] = res["scipy_ms_median"] / res["ours_ms_median"]
        res["max_rel_err_vs_scipy"] = float(
            (np.abs(w_ours - w_sp) / np.maximum(np.abs(w_sp), 1e-300)).max()
        )
    # work of the sparse solver on these pairs (not timed)
    st = []
    for a, b in pairs:
        s: dict = {}
        if len(a) and len(b):
            _w2_sparse.wasserstein_power_sparse(a, b, 2.0, np.inf, stats=s)
            st.append([s["rounds"], s["violations"], s["paths"], s["edges"]])
    if st:
        st_arr = np.array(st, dtype=float)
        res["solver"] = {
            "rounds_mean": float(st_arr[:, 0].mean()),
            "rounds_max": int(st_arr[:, 0].max()),
            "added_pairs_mean": float(st_arr[:, 1].mean()),
            "augmenting_paths_mean": float(st_arr[:, 2].mean()),
            "edges_mean": float(st_arr[:, 3].mean()),
        }
    hours = {}
    for key, col in [("ours", "ours_ms_median"), ("ours_mean", "ours_ms_mean"),
                     ("ours_consecutive", "ours_consecutive_ms_per_pair"),
                     ("pot", "pot_ms_median"), ("pot_mean", "pot_ms_mean"),
                     ("scipy", "scipy_ms_median")]:
        if col in res:
            hours[key] = res[col] * 1e-3 * N_RUN / CORES / 3600.0
    res["hours_5e5_frames_2_cores"] = hours
    return res


def table(results: list[dict]) -> str:
    lines = [
        "| pairs | points | grandata ms | grandata mean ms | grandata consecutive ms "
        "| POT ms | scipy ms | POT/grandata | scipy/grandata | max rel. err vs POT | vs scipy |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for r in results:
        sp = f"{r['scipy_ms_median']:.2f}" if "scipy_ms_median" in r else "-"
        rsp = f"{r['ratio_scipy_over_ours']:.0f}x" if "ratio_scipy_over_ours" in r else "-"
        esp = f"{r['max_rel_err_vs_scipy']:.1e}" if "max_rel_err_vs_scipy" in r else "-"
        lines.append(
            f"| {r['name']} ({r['pairs']}) | {r['points_mean']:.0f} | {r['ours_ms_median']:.3f} "
            f"| {r['ours_ms_mean']:.3f} | {r['ours_consecutive_ms_per_pair']:.3f} "
            f"| {r['pot_ms_median']:.2f} | {sp} "
            f"| {r['ratio_pot_over_ours']:.1f}x | {rsp} | {r['max_rel_err_vs_pot']:.1e} | {esp} |"
        )
    lines.append("")
    lines.append(f"whole run, {N_RUN:.0e} frames on {CORES} cores (W2B0 only, from the medians; "
                 "a real run mixes quiet stick frames with a minority of active slip frames):")
    for r in results:
        h = r["hours_5e5_frames_2_cores"]
        parts = [f"grandata {h['ours']:.2f} h (mean-based {h['ours_mean']:.2f} h)",
                 f"POT {h['pot']:.2f} h"]
        if "scipy" in h:
            parts.append(f"scipy {h['scipy']:.2f} h")
        lines.append(f"- {r['name']}: " + ", ".join(parts))
    lines.append("")
    lines.append("sparse solver work per pair (mean): rounds / pairs added by certificates / "
                 "augmenting paths / candidate edges")
    for r in results:
        if "solver" in r:
            s = r["solver"]
            lines.append(f"- {r['name']}: {s['rounds_mean']:.2f} (max {s['rounds_max']}) / "
                         f"{s['added_pairs_mean']:.1f} / {s['augmenting_paths_mean']:.0f} / "
                         f"{s['edges_mean']:.0f}")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--run", help="raw run netCDF (grandata-raw): benchmark on its frames")
    ap.add_argument("--start", type=int, default=0, help="first frame of --run (default 0)")
    ap.add_argument("--pairs", type=int, default=40, help="consecutive pairs per sequence")
    ap.add_argument("--n-side", type=int, default=50, help="synthetic layer: n_side^2 disks")
    ap.add_argument("--seed", type=int, default=2026)
    ap.add_argument("--no-scipy", action="store_true", help="skip the (slow) scipy peer")
    ap.add_argument("--no-synthetic", action="store_true", help="only the --run frames")
    ap.add_argument("--quick", action="store_true", help="8 pairs, for a smoke test")
    ap.add_argument("--out-dir", default=str(RESULTS))
    args = ap.parse_args(argv)
    n_pairs = 8 if args.quick else args.pairs

    sequences: list[tuple[str, list[np.ndarray]]] = []
    if not args.no_synthetic:
        for k, (name, noise, nb, nm) in enumerate(SYNTHETIC):
            d = diagram_sequence(n_pairs + 1, n_side=args.n_side, noise=noise, n_break=nb,
                                 n_make=nm, rng=args.seed + k)
            sequences.append((name, d))
    if args.run:
        d = run_diagrams(args.run, args.start, n_pairs + 1)
        sequences.append((f"run {Path(args.run).name} frames {args.start}-"
                          f"{args.start + len(d) - 1}", d))

    results = []
    for name, d in sequences:
        print(f"... {name}: {len(d) - 1} pairs, ~{np.mean([len(x) for x in d]):.0f} points",
              flush=True)
        results.append(bench_sequence(name, d, with_scipy=not args.no_scipy))

    text = table(results)
    print()
    print(text)
    out = Path(args.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    meta = {
        "benchmark": "W2B0: exact order-2 Wasserstein, L-inf ground metric, consecutive PD0 pairs",
        "date": _dt.datetime.now().isoformat(timespec="seconds"),
        "machine": {"python": platform.python_version(), "platform": platform.platform(),
                    "processor": platform.processor()},
        "command": " ".join(["python", "benchmarks/bench_wasserstein.py", *sys.argv[1:]]),
        "timing": f"best of {REPEATS} runs per pair for grandata and POT, one for scipy; "
                  "medians (and means) over pairs; noisy shared machine",
        "load_average_1_5_15_min_at_end": list(os.getloadavg()),
        "extrapolation": f"{N_RUN} frames on {CORES} cores",
        "results": results,
    }
    (out / "wasserstein.json").write_text(json.dumps(meta, indent=2) + "\n")
    src = f"synthetic n_side={args.n_side}" + (f" and --run {args.run}" if args.run else "")
    md = (f"# W2B0 benchmark (exact W2, L-inf ground metric)\n\n"
          f"`python benchmarks/bench_wasserstein.py {' '.join(sys.argv[1:])}` — {src}; "
          f"per-pair ms, best of {REPEATS} per pair (scipy: 1), medians over pairs; "
          f"{meta['date']}; load average at the end "
          f"{', '.join(f'{x:.1f}' for x in meta['load_average_1_5_15_min_at_end'])} "
          f"on 2 cores (other jobs running: absolute times are inflated, ratios less so)."
          f"\n\n{text}\n")
    (out / "wasserstein.md").write_text(md)
    print(f"\nwrote {out / 'wasserstein.json'} and {out / 'wasserstein.md'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
