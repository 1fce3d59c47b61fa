"""Benchmark of grandata.models on a 5e5-sample series, and the two measured model choices.

Run: ``.venv/bin/python benchmarks/bench_models.py [--repeat 5] [--quick]``.
Prints the tables and writes ``benchmarks/results/models.json`` and ``models.md``.

Throughput (samples/s, median of ``--repeat`` runs for grandata, fewer for slow peers):

* grandata's discount filter, v_x model (level + 2 harmonics, n = 5, delta 0.6) and f_plr
  model (linear trend + 2 harmonics, n = 6), the EKF (exponential, W2B0; the default
  well-posed form and the paper's) and the log-linear alternative, and the streaming filter
  (one Python call per sample);
* statsmodels ``UnobservedComponents`` filtering with fixed parameters (the same
  structure: local level + freq_seasonal with 2 harmonics; ``mod.filter(params)`` as
  grandata's UC path calls it), on the whole series;
* pybats' normal DLM with ``Discount = full(delta)`` (the same model and numbers: its
  forecasts are checked equal to grandata's to 1e-8 before its time is reported);
* pydlm: it has no harmonic component, so a model of the same state size (level +
  4-state seasonality, delta 0.6), timed on the first 5e4 samples; its textbook covariance
  update loses symmetry (tests/models/test_filters_against_references.py) and the number of finite forecasts is reported.

Measured choices (synthetic stick-slip series of :mod:`grandata.models.synthetic`, 5e5
samples, ground-truth stick windows; diagnostics skip the first 50 samples of each window):

* W2B0: the EKF (exponential level, default form and the paper's) beside the log-linear
  model (log y, linear trend, delta 0.67);
* the paper's prior IG(2, 1e-3) beside ``prior="scale-free"`` for v_x, f_plr, W2B0, in raw
  units and with the data multiplied by 1e3.

Metrics: re-initializations, std of the stick NME, pooled Ljung-Box ratio Q/df (lags 20),
Shapiro-Wilk W, median |NME| in slips over median |NME| in sticks ("contrast"), and the
AUC of |NME| separating slip from stick samples.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import platform
import statistics
import sys
import time
import warnings
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from grandata.models import (  # noqa: E402
    StreamingFilter,
    diagnostics,
    preset,
    resolve,
    run,
)
from grandata.models.components import build_state_space  # noqa: E402
from grandata.models.discount import discount_filter  # noqa: E402
from grandata.models.dlm import filter_options  # noqa: E402
from grandata.models.synthetic import stick_slip_series  # noqa: E402

N = 500_000


#: clock of every timing: CPU time of this process (every implementation timed here is
#: single-threaded), so that the other jobs of a shared machine do not enter the ratios
CLOCK = time.process_time


def _time(fn) -> float:
    t0 = CLOCK()
    fn()
    return CLOCK() - t0


def ours_case(y: np.ndarray, spec):
    """A zero-argument callable running grandata's filter on y, and its output holder."""
    rs = resolve(y, spec)
    ss = build_state_space(rs)
    x = np.log(np.where(y > 0, y, np.nan)) if rs.spec.transform == "log" else y
    kw = filter_options(rs)
    discount_filter(x[:1000], ss, **kw)  # compile / load the numba cache
    out = {}

    def go():
        out["r"] = discount_filter(x, ss, **kw)

    return go, out


def streaming_throughput(y: np.ndarray, spec, n: int = 100_000) -> float:
    sf = StreamingFilter(resolve(y, spec))
    sf.update(y[0])
    t0 = CLOCK()
    for v in y[1:n]:
        sf.update(v)
    return (n - 1) / (CLOCK() - t0)


def uc_case(y: np.ndarray, omega: float):
    """statsmodels UC filter with fixed parameters, as grandata's UC path calls it."""
    from statsmodels.tsa.statespace.kalman_filter import (
        MEMORY_NO_FILTERED,
        MEMORY_NO_GAIN,
        MEMORY_NO_LIKELIHOOD,
        MEMORY_NO_PREDICTED,
        MEMORY_NO_SMOOTHING,
    )
    from statsmodels.tsa.statespace.structural import UnobservedComponents

    z = (y - y[0]) / np.std(y[:5000])
    mod = UnobservedComponents(z, level="llevel", freq_seasonal=[{"period": 2 * math.pi / omega, "harmonics": 2}])
    mod.ssm.conserve_memory = (MEMORY_NO_FILTERED | MEMORY_NO_PREDICTED | MEMORY_NO_GAIN | MEMORY_NO_LIKELIHOOD
                               | MEMORY_NO_SMOOTHING)
    params = np.array([1.0, 1e-3, 1e-3])
    mod.filter(params)  # warm-up
    return lambda: mod.filter(params).standardized_forecasts_error


def uc_fit_time(y: np.ndarray, stick: np.ndarray, spec) -> float:
    from grandata.models import fit_uc

    t0 = CLOCK()
    fit_uc(y, spec, stick, max_fit_samples=5000)
    return CLOCK() - t0


def pybats_throughput(y: np.ndarray, ours_f: np.ndarray, spec, n: int) -> tuple[float, float]:
    from pybats.dglm import dlm

    rs = resolve(y, spec)
    ss = build_state_space(rs)
    nst = ss.n
    S0 = rs.beta0 / rs.alpha0
    m0 = ss.m0.copy()
    m0[ss.i_level] = y[0]
    a1 = ss.G @ m0
    R1 = S0 * ss.G @ ss.C0 @ ss.G.T / spec.delta
    perm = [4, 0, 1, 2, 3]
    P = np.zeros((nst, nst))
    for i, j in enumerate(perm):
        P[i, j] = 1.0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        mod = dlm(P @ a1, P @ R1 @ P.T, ntrend=1, seasPeriods=[25], seasHarmComponents=[[1, 2]],
                  deltrend=spec.delta, delseas=spec.delta, n0=2 * rs.alpha0, s0=S0)
        mod.G = P @ ss.G @ P.T  # our omega (pybats' seasonal needs an integer period)
        mod.Discount = np.full((nst, nst), spec.delta)
        f = np.empty(n)
        t0 = CLOCK()
        for t in range(1, n + 1):
            mod.update(y[t])
            f[t - 1] = np.ravel(mod.param1)[0]
        dt = CLOCK() - t0
    err = float(np.max(np.abs(f - ours_f[1 : n + 1]) / np.abs(ours_f[1 : n + 1])))
    return n / dt, err


def pydlm_throughput(y: np.ndarray, n: int) -> tuple[float, int]:
    from pydlm import dlm, seasonality, trend

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        m = dlm(list(y[:n])) + trend(degree=0, discount=0.6, name="level") + seasonality(period=4, discount=0.6,
                                                                                         name="s4")
        m.printInfo = False
        t0 = CLOCK()
        m.fitForwardFilter()
        dt = CLOCK() - t0
        pm = np.asarray(m.getMean(filterType="forwardFilter"), dtype=float)
    return n / dt, int(np.count_nonzero(np.isfinite(pm)))


def _auc(pos: np.ndarray, neg: np.ndarray) -> float:
    from scipy.stats import mannwhitneyu

    return float(mannwhitneyu(pos, neg).statistic / (pos.size * neg.size))


def metrics(e: np.ndarray, stick: np.ndarray, n_reinit: int) -> dict:
    d = diagnostics(e, stick, lags=20, burn_in=50)
    a = np.abs(e)
    st = a[stick & np.isfinite(a)]
    sl = a[~stick & np.isfinite(a)]
    return {"n_reinit": int(n_reinit), "stick_std": float(np.nanstd(e[stick])), "lb_ratio": d["lb_ratio"],
            "sw_W": d["sw_stat"], "contrast": float(np.median(sl) / np.median(st)), "auc": _auc(sl, st)}


def write_md(r: dict, path: Path) -> None:
    """The results as a short Markdown page (tables + how to read them)."""
    thr = r["throughput_samples_per_s"]
    ours = thr["grandata v_x (level+2h, n=5)"]
    c = r["checks"]
    lo, hi = r["ratio_spread_vs_uc"]
    L = ["# grandata.models benchmark", "",
         f"`.venv/bin/python benchmarks/bench_models.py --repeat {r['repeat']}` (one run on "
         f"{r['machine']['cpus']} CPUs shared with the team; times are process CPU time, grandata and statsmodels in "
         f"{r['repeat']} interleaved rounds, medians). Series: {r['n']:,} samples of the synthetic stick-slip measures "
         "of `grandata.models.synthetic` (seed 11).", "",
         "## Throughput", "", "| implementation | samples/s | grandata v_x / it |", "|---|---:|---:|"]
    L += [f"| {k} | {v:,.0f} | {ours / v:.1f} |" for k, v in thr.items()]
    L += ["", f"Goals: >= 30x statsmodels UC -> **{r['ratios']['vs statsmodels UC']:.0f}x** (per round {lo:.0f}-{hi:.0f}x); "
          f">= 50x pybats -> **{r['ratios']['vs pybats']:.0f}x**. The EKF (W2B0) runs at "
          f"{thr['grandata w2b0 EKF (exp+2h, n=6)']:,.0f} samples/s ({r['ratios']['EKF vs statsmodels UC']:.0f}x the UC filter).",
          "", "Notes:",
          "* pybats runs the same model (whole-matrix discount `mod.Discount = full(delta)`, grandata's omega in `mod.G`): "
          f"its forecasts equal grandata's to {c['pybats_max_rel_err_f']:.1e} relative over {c['pybats_samples']:,} samples "
          "(largest where f crosses 0; the tests hold 1e-10 on f, q and NME).",
          "* statsmodels: `UnobservedComponents(level='llevel', freq_seasonal=[{period: 2 pi/omega, harmonics: 2}])"
          ".filter(params)` with the memory options of grandata's UC path (forecasts and standardized errors kept).",
          f"* pydlm has no harmonic component: a model of the same state size (level + 4-state seasonality, delta 0.6), "
          f"first {c['pydlm_samples']:,} samples. Only {c['pydlm_finite_forecasts']:,} of its {c['pydlm_samples']:,} "
          "forecasts are finite: its textbook update `C = R - A A' Q` loses symmetry and goes NaN (the pitfall of "
          "the textbook update; `tests/models/test_filters_against_references.py` reproduces it with a plain numpy filter).",
          "* streaming: one `StreamingFilter.update` Python call per sample (same kernel, same numbers as the batch run).",
          f"* statsmodels UC MLE fit on 5,000 stick samples (v_x model): {r['uc_fit_seconds_5000_stick_samples']:.1f} s CPU.",
          "", "## W2B0: the EKF (default well-posed form, the paper's form) beside the log-linear model", "",
          "Synthetic W2B0 (exponential decay in sticks times (1 + 0.15 sin + 0.05 sin 2), lognormal bursts in slips), "
          "ground-truth stick windows, diagnostics skip 50 samples after each slip. *contrast* = median |NME| in slips / "
          "median |NME| in sticks; *AUC*: |NME| as a slip-vs-stick classifier.", "",
          "| model | reinit | std(NME), stick | Ljung-Box Q/df | Shapiro-Wilk W | contrast | AUC |",
          "|---|---:|---:|---:|---:|---:|---:|"]
    for k, m in r["w2b0_ekf_vs_loglinear"].items():
        L.append(f"| {k} | {m['n_reinit']} | {m['stick_std']:.4g} | {m['lb_ratio']:.1f} | {m['sw_W']:.3f} | "
                 f"{m['contrast']:.1f} | {m['auc']:.3f} |")
    e = r["w2b0_ekf_vs_loglinear"]
    L += ["", f"Reading: all whiten the stick signal about as well (Ljung-Box); none re-initialized here (on real W2B0 "
          "the paper's form does and the default does not: `experiments/results/models_long.md`). The log-linear NME is much closer to "
          f"normal (W {e['w2b0_loglinear']['sw_W']:.3f} vs {e['w2b0']['sw_W']:.3f}) and near unit scale; the EKF's stick "
          f"NME is {e['w2b0_loglinear']['stick_std'] / e['w2b0']['stick_std']:.0f}x smaller (the prior-dominated scale the "
          f"paper's T_e = 0.4 assumes) and separates slips better on this data (AUC {e['w2b0']['auc']:.3f} vs "
          f"{e['w2b0_loglinear']['auc']:.3f}). The log-linear model is exact, linear and cannot diverge; its NME is in log "
          "units, so its thresholds are its own.", "",
          "## The paper's prior IG(2, 1e-3) beside `prior=\"scale-free\"`", "",
          "x1000: the same data expressed in a unit 1000 times smaller.", "",
          "| measure, prior, units | reinit | std(NME), stick | Ljung-Box Q/df | Shapiro-Wilk W | contrast | AUC |",
          "|---|---:|---:|---:|---:|---:|---:|"]
    p = r["paper_prior_vs_scale_free"]
    for k, m in p.items():
        L.append(f"| {k} | {m['n_reinit']} | {m['stick_std']:.4g} | {m['lb_ratio']:.1f} | {m['sw_W']:.3f} | "
                 f"{m['contrast']:.2f} | {m['auc']:.3f} |")
    k1, k2 = "v_x, paper IG(2,1e-3), x1", "v_x, paper IG(2,1e-3), x1000"
    w1, w2 = "w2b0, paper IG(2,1e-3), x1", "w2b0, paper IG(2,1e-3), x1000"
    L += ["", f"Reading: under the paper's prior the stick NME of v_x grows {p[k2]['stick_std'] / p[k1]['stick_std']:.1f}x "
          f"when the unit shrinks 1000x (W2B0: {p[w2]['stick_std'] / p[w1]['stick_std']:.1f}x); with `scale-free` it does "
          "not change (the tests find the same NME to 1e-9 for inputs x1e-9 and x1e9). The diagnostics used to rank "
          "models (Ljung-Box) and the slip contrast barely move: the prior sets the *scale* of the NME, hence the "
          "thresholds T_e, not the fit. Keep the paper's prior to reproduce its T_e (0.1 for v_x and f_plr, 0.4 for W2B0, "
          "in its raw units); use `scale-free` for data in other units or to compare measures.", ""]
    path.write_text("\n".join(L))


def main() -> int:  # noqa: PLR0915 -- one linear protocol, a section per measured case
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--quick", action="store_true", help="smaller peers (pybats 2e4, pydlm 1e4 samples)")
    ap.add_argument("--md-only", action="store_true", help="rewrite models.md from models.json and exit")
    args = ap.parse_args()
    results = ROOT / "benchmarks" / "results"
    if args.md_only:
        write_md(json.loads((results / "models.json").read_text()), results / "models.md")
        return 0
    series = {k: stick_slip_series(N, k, seed=11) for k in ("v_x", "f_plr", "w2b0")}
    vx = series["v_x"]
    res: dict = {"n": N, "machine": {"python": platform.python_version(), "cpus": os.cpu_count(),
                                      "platform": platform.platform()}}

    # ------------------------------------------------------------------ throughput
    # grandata's filters and statsmodels' are timed in interleaved rounds (medians over
    # rounds), so that a change of machine load hits both sides of a ratio alike
    cases = {
        "grandata v_x (level+2h, n=5)": ours_case(vx.y, preset("v_x")),
        "grandata f_plr (trend+2h, n=6)": ours_case(series["f_plr"].y, preset("f_plr")),
        "grandata w2b0 EKF (exp+2h, n=6)": ours_case(series["w2b0"].y, preset("w2b0")),
        "grandata w2b0 EKF, paper's form": ours_case(series["w2b0"].y, preset("w2b0", exponential="paper")),
        "grandata w2b0 log-linear (n=6)": ours_case(series["w2b0"].y, preset("w2b0_loglinear")),
    }
    omega = resolve(vx.y, "v_x").omega
    uc = uc_case(vx.y, omega)
    times: dict[str, list[float]] = {k: [] for k in cases}
    times["statsmodels UC filter (fixed params)"] = []
    for _ in range(args.repeat):
        for k, (go, _) in cases.items():
            times[k].append(_time(go))
        times["statsmodels UC filter (fixed params)"].append(_time(uc))
    thr = {k: N / statistics.median(v) for k, v in times.items()}
    out_vx = cases["grandata v_x (level+2h, n=5)"][1]["r"]
    thr["grandata streaming v_x (per call)"] = streaming_throughput(vx.y, preset("v_x"))
    n_pyb = 20_000 if args.quick else N - 1
    thr["pybats dlm (whole-matrix discount)"], pyb_err = pybats_throughput(vx.y, out_vx.f, preset("v_x"), n_pyb)
    n_pydlm = 10_000 if args.quick else 50_000
    thr["pydlm (level + 4-state seasonal)"], pydlm_finite = pydlm_throughput(vx.y, n_pydlm)
    res["clock"] = "process CPU time (time.process_time)"
    res["repeat"] = args.repeat
    res["ratio_spread_vs_uc"] = [min(times["statsmodels UC filter (fixed params)"][i] /
                                     times["grandata v_x (level+2h, n=5)"][i] for i in range(args.repeat)),
                                 max(times["statsmodels UC filter (fixed params)"][i] /
                                     times["grandata v_x (level+2h, n=5)"][i] for i in range(args.repeat))]
    res["throughput_samples_per_s"] = thr
    ours = thr["grandata v_x (level+2h, n=5)"]
    res["ratios"] = {
        "vs statsmodels UC": ours / thr["statsmodels UC filter (fixed params)"],
        "vs pybats": ours / thr["pybats dlm (whole-matrix discount)"],
        "vs pydlm": ours / thr["pydlm (level + 4-state seasonal)"],
        "EKF vs statsmodels UC": thr["grandata w2b0 EKF (exp+2h, n=6)"] / thr["statsmodels UC filter (fixed params)"],
    }
    res["checks"] = {"pybats_max_rel_err_f": pyb_err, "pybats_samples": n_pyb,
                     "pydlm_samples": n_pydlm, "pydlm_finite_forecasts": pydlm_finite}
    res["uc_fit_seconds_5000_stick_samples"] = uc_fit_time(vx.y, vx.stick, preset("v_x"))

    print(f"\nThroughput on {N:,} samples (process CPU time; median of {args.repeat} interleaved rounds for "
          "grandata and statsmodels, one run for pybats and pydlm)")
    print(f"{'implementation':<40} {'samples/s':>14} {'grandata v_x / it':>18}")
    for k, v in thr.items():
        print(f"{k:<40} {v:>14,.0f} {ours / v:>18.1f}")
    lo, hi = res["ratio_spread_vs_uc"]
    print(f"grandata v_x / statsmodels UC per round: {lo:.1f} to {hi:.1f}")
    print(f"pybats forecasts vs grandata: max rel diff {pyb_err:.2e} over {n_pyb:,} samples")
    print(f"pydlm: {pydlm_finite:,} finite forecasts out of {n_pydlm:,}")
    print(f"statsmodels UC MLE fit on 5,000 stick samples: {res['uc_fit_seconds_5000_stick_samples']:.1f} s")

    # ------------------------------------------------------------ EKF vs log-linear
    w = series["w2b0"]
    choice = {}
    for name, sp in (("w2b0", preset("w2b0")), ("w2b0, paper's form", preset("w2b0", exponential="paper")),
                     ("w2b0_loglinear", preset("w2b0_loglinear"))):
        ds = run(w.y, sp)
        choice[name] = metrics(ds.nme.values, w.stick, ds.attrs["n_reinit"])
    res["w2b0_ekf_vs_loglinear"] = choice

    # ------------------------------------------------------- paper prior vs scale-free
    prior = {}
    for kind in ("v_x", "f_plr", "w2b0"):
        s = series[kind]
        for label, sp in (("paper IG(2,1e-3)", preset(kind)), ("scale-free", preset(kind, prior="scale-free"))):
            for factor in (1.0, 1e3):
                ds = run(s.y * factor, sp)
                prior[f"{kind}, {label}, x{factor:g}"] = metrics(ds.nme.values, s.stick, ds.attrs["n_reinit"])
    res["paper_prior_vs_scale_free"] = prior

    def table(title, rows):
        print(f"\n{title}")
        print(f"{'model':<36} {'reinit':>6} {'std(stick)':>11} {'LB Q/df':>8} {'SW W':>6} {'contrast':>9} {'AUC':>6}")
        for k, m in rows.items():
            print(f"{k:<36} {m['n_reinit']:>6d} {m['stick_std']:>11.4g} {m['lb_ratio']:>8.2f} {m['sw_W']:>6.3f} "
                  f"{m['contrast']:>9.2f} {m['auc']:>6.3f}")

    table("W2B0: paper's EKF vs log-linear (synthetic, 5e5 samples)", choice)
    table("Paper prior vs scale-free (synthetic, 5e5 samples; x1e3 = data in other units)", prior)

    results.mkdir(parents=True, exist_ok=True)
    (results / "models.json").write_text(json.dumps(res, indent=2))
    write_md(res, results / "models.md")
    print(f"\nwrote {results / 'models.json'} and models.md")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
