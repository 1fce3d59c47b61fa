"""grandata.models on long real runs (issue 12): the exponential level, the NME's scale, omega, model choice.

Run::

    .venv/bin/python experiments/models_long.py \\
        --measures demo=DEMO/measures.nc --measures paper=PAPER/measures.nc [--select paper] [--quick]

Each ``--measures LABEL=PATH`` is a measures file (``v_x``, ``f_plr``, ``w2b0``); the
default is the two paths above when they exist. A synthetic W2B0 of
:mod:`grandata.models.synthetic` (50,000 samples, oscillating at the paper's 0.5387
rad/sample) is added as the case where the paper's model is identifiable. Stick windows
are the complement of the offline slips of ``v_x`` (``grandata.events.offline_slips``;
the synthetic series' own truth). Writes ``experiments/results/models_long.md`` and
``models_long.json``; re-run it on a recalibrated scene to refresh them.

Sections:

1. ``omega="auto"`` on every measure: the frequency, the search bound it derived, whether
   the peak sits on it, the peak's prominence and Q.
2. The exponential level of W2B0, candidates (``experiments/_exp_candidates.py``, one
   source compiled by numba and run in 80-bit Python) beside the package's forms and the
   exact log-linear model, all with the paper's prior and W2B0's auto omega:
   re-initializations per 1e5 samples, the largest per-sample relative change of the NME
   under a 1e-12 relative perturbation of the input (random sign per sample, after a
   100-sample burn-in), the largest difference from the same equations in 80-bit
   arithmetic (whole run), the stick-regime |NME|, the AUC of |NME| for slip against
   stick samples, Ljung-Box Q/df and Shapiro-Wilk W over stick windows, and the cost.
3. Every re-initialization of the default and of the paper's form: sample, time, cause.
4. The NME's drift: first half against second half of each run, per prior (the paper's
   IG(2, 1e-3), ``"scale-free"``, ``"stick"``, the paper's prior with a variance discount
   0.99 / 0.999): T_e^c (the scan of each half), median and spread of the stick |NME|.
5. ``select_model`` over harmonics x trend x delta on the ``--select`` run.

"Relative change" of an NME sample is ``|a_t - b_t| / max(|b_t|, 1e-3 median|b|)`` (an
NME crossing zero has no relative precision; the floor is a thousandth of the run's
median |NME|).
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
from datetime import date
from pathlib import Path

import numpy as np
import xarray as xr

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))  # _scratch

from _exp_candidates import FORMS, run_candidate  # noqa: E402

from grandata.events import detection_rates, offline_slips, scan_thresholds  # noqa: E402
from grandata.models import diagnostics, preset, resolve, run, scale_free_variance, select_model  # noqa: E402
from grandata.models.discount import REINIT_CAUSES  # noqa: E402
from grandata.models.synthetic import stick_slip_series  # noqa: E402

from _scratch import scratch, shown  # noqa: E402

#: measures files used when no --measures is given (if they exist)
DEFAULTS = {"demo": str(scratch("models", "demo", "measures.nc")),
            "paper": str(scratch("paper_scene", "b905932", "measures.nc"))}
BURN_IN = 100
CLOCK = time.process_time
PRIORS = {
    "paper IG(2,1e-3)": {},
    "scale-free": {"prior": "scale-free"},
    "stick": {"prior": "stick"},
    "paper + variance discount 0.99": {"variance_discount": 0.99},
    "paper + variance discount 0.999": {"variance_discount": 0.999},
}


# ------------------------------------------------------------------------- helpers
def rel_change(a: np.ndarray, b: np.ndarray, skip: int = BURN_IN) -> float:
    """Largest ``|a_t - b_t| / max(|b_t|, 1e-3 median|b|)`` over t >= skip (NaN where both NaN)."""
    a = np.asarray(a, dtype=float)[skip:]
    b = np.asarray(b, dtype=float)[skip:]
    ok = np.isfinite(a) & np.isfinite(b)
    if np.any(np.isfinite(a) != np.isfinite(b)):
        return math.inf
    if not ok.any():
        return math.nan
    floor = 1e-3 * np.median(np.abs(b[ok]))
    return float(np.max(np.abs(a[ok] - b[ok]) / np.maximum(np.abs(b[ok]), floor)))


def perturbed(y: np.ndarray, rel: float = 1e-12, seed: int = 0) -> np.ndarray:
    return y * (1.0 + rel * np.random.default_rng(seed).choice([-1.0, 1.0], y.size))


def auc(abs_e: np.ndarray, slip: np.ndarray) -> float:
    from scipy.stats import mannwhitneyu

    ok = np.isfinite(abs_e)
    pos, neg = abs_e[ok & slip], abs_e[ok & ~slip]
    if pos.size == 0 or neg.size == 0:
        return math.nan
    return float(mannwhitneyu(pos, neg).statistic / (pos.size * neg.size))


def nme_quality(e: np.ndarray, stick: np.ndarray) -> dict:
    d = diagnostics(e, stick, lags=20, burn_in=50)
    a = np.abs(np.asarray(e, dtype=float))
    return {"stick_median_abs": float(np.nanmedian(a[stick])), "auc": auc(a, ~stick),
            "lb_ratio": d["lb_ratio"], "sw_W": d["sw_stat"]}


def load(label: str, path: str) -> dict:
    ds = xr.open_dataset(path)
    n = ds.sizes["time"]
    vx = ds["v_x"].values
    ok = np.isfinite(vx)
    slips = offline_slips(np.where(ok, vx, 0.0))
    slip = np.zeros(n, dtype=bool)
    for s, e in zip(slips["start"], slips["end"]):
        slip[int(s) : int(e) + 1] = True
    st = os.stat(path)
    info = {"label": label, "path": shown(path), "n": int(n), "bytes": st.st_size,
            "mtime": time.strftime("%Y-%m-%d %H:%M", time.localtime(st.st_mtime)),
            "fingerprint": str(ds.attrs.get("grandata_fingerprint", "")),
            "n_slips": int(len(slips)), "slip_fraction": float(slip.mean())}
    series = {m: ds[m].values.astype(float) for m in ("v_x", "f_plr", "w2b0") if m in ds}
    time_coord = ds["time"].values.astype(float)
    ds.close()
    return {"info": info, "series": series, "stick": ~slip, "time": time_coord, "slips": slips}


def synthetic() -> dict:
    s = stick_slip_series(50_000, "w2b0", seed=11)
    info = {"label": "synthetic", "path": "grandata.models.synthetic.stick_slip_series(50000, 'w2b0', seed=11)",
            "n": 50_000, "n_slips": int(len(s.slips)), "slip_fraction": float((~s.stick).mean())}
    return {"info": info, "series": {"w2b0": s.y}, "stick": s.stick, "time": np.arange(50_000) * 0.2}


# ---------------------------------------------------------------------- sections
def omega_section(run_: dict) -> dict:
    out = {}
    for m, y in run_["series"].items():
        for name, x, sp in ((m, y, preset(m if m in ("v_x", "f_plr") else "w2b0")),
                            ("log " + m, y, preset("w2b0_loglinear")) if m == "w2b0" else (None, None, None)):
            if name is None:
                continue
            with warnings.catch_warnings(record=True) as w:
                warnings.simplefilter("always")
                rs = resolve(x, sp)
            ex = rs.extra
            out[name] = {"omega": rs.omega, "period": 2 * math.pi / rs.omega, "bound": ex.get("omega_bound"),
                         "at_bound": bool(ex.get("omega_at_bound")), "prominence": ex.get("omega_prominence"),
                         "q": ex.get("omega_q"), "warned": any("search bound" in str(i.message) for i in w),
                         "method": rs.omega_method}
    return out


def _time_it(fn, repeat: int) -> float:
    ts = []
    for _ in range(repeat):
        t0 = CLOCK()
        fn()
        ts.append(CLOCK() - t0)
    return statistics.median(ts)


def candidates_section(run_: dict, repeat: int, quick: bool) -> dict:
    y = run_["series"]["w2b0"]
    stick = run_["stick"]
    n = y.size
    rs = resolve(y, preset("w2b0"))
    omega = rs.omega
    yp = perturbed(y)
    s2 = scale_free_variance(y)
    rows: dict[str, dict] = {}
    specs = [(f, f, (2.0, 1e-3)) for f in FORMS] + [("log_ukf, scale-free prior", "log_ukf", (2.0, 2.0 * s2))]
    order = ["paper", "paper_bounded", "log_ekf", "log_ukf", "log_ukf, scale-free prior", "truncated",
             "positive_unanchored", "positive"]
    specs.sort(key=lambda r: order.index(r[0]))
    for label, form, prior in specs:
        with np.errstate(all="ignore"):
            f, q, e, cause = run_candidate(y, form, omega, prior=prior)
            _, _, ep, causep = run_candidate(yp, form, omega, prior=prior)
            if quick:
                e80 = cause80 = None
            else:
                _, _, e80, cause80 = run_candidate(y, form, omega, prior=prior, dtype=np.longdouble)
        cost = _time_it(lambda form=form, prior=prior: run_candidate(y, form, omega, prior=prior), repeat) / n * 1e9
        counts = {REINIT_CAUSES[int(c)]: int((cause == c).sum()) for c in np.unique(cause[cause > 0])}
        row = {"form": form, "prior": list(prior), "reinit": int((cause > 0).sum()),
               "reinit_per_1e5": 1e5 * float((cause > 0).sum()) / n, "reinit_causes": counts,
               "reinit_same_when_perturbed": bool(np.array_equal(cause, causep)),
               "perturbation_max_rel_change": rel_change(ep, e),
               "long_double_max_rel_diff": None if e80 is None else rel_change(e, e80.astype(float), skip=0),
               "reinit_same_in_long_double": None if cause80 is None else bool(np.array_equal(cause, cause80)),
               "cost_ns_per_sample": cost, "finite_fraction": float(np.isfinite(e).mean())}
        row.update(nme_quality(e, stick))
        rows[label] = row
    # the package: its two forms equal the candidate kernel, and the log-linear model
    for _label, sp in (("package exponential='positive' (default)", preset("w2b0")),
                      ("package exponential='paper'", preset("w2b0", exponential="paper"))):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            a = run(y, sp.replace(omega=omega))
        form = sp.exponential
        rows[form]["package_vs_candidate_max_rel_diff"] = rel_change(a.nme.values, rows_e(y, form, omega), skip=0)
        rows[form]["package_cost_ns_per_sample"] = _time_it(lambda sp=sp: run(y, sp.replace(omega=omega)), repeat) / n * 1e9
    sp = preset("w2b0_loglinear", omega=omega)
    a = run(y, sp)
    b = run(yp, sp)
    row = {"form": "log-linear (exact, linear: log y, linear trend)", "prior": [2.0, 1e-3],
           "reinit": int(a.attrs["n_reinit"]), "reinit_per_1e5": 1e5 * a.attrs["n_reinit"] / n,
           "reinit_causes": {REINIT_CAUSES[int(k)]: int((a.reinit_cause.values == k).sum())
                             for k in np.unique(a.reinit_cause.values) if k > 0},
           "reinit_same_when_perturbed": bool(np.array_equal(a.reinit_cause.values, b.reinit_cause.values)),
           "perturbation_max_rel_change": rel_change(b.nme.values, a.nme.values),
           "long_double_max_rel_diff": None, "cost_ns_per_sample": _time_it(lambda: run(y, sp), repeat) / n * 1e9,
           "finite_fraction": float(np.isfinite(a.nme.values).mean())}
    row.update(nme_quality(a.nme.values, stick))
    rows["log-linear (preset w2b0_loglinear)"] = row
    return {"omega": omega, "omega_prominence": rs.extra.get("omega_prominence"),
            "turn_in_memory": omega / (1 - 0.67), "rows": rows}


def rows_e(y, form, omega):
    return run_candidate(y, form, omega)[2]


def reinit_section(run_: dict) -> dict:
    y = run_["series"]["w2b0"]
    t = run_["time"]
    out = {}
    for label, sp in (("positive (default)", preset("w2b0")), ("paper", preset("w2b0", exponential="paper"))):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            ds = run(y, sp)
        c = ds.reinit_cause.values
        idx = np.flatnonzero(c)
        out[label] = {"n": int(idx.size), "per_1e5": 1e5 * idx.size / y.size,
                      "by_cause": {REINIT_CAUSES[int(k)]: int((c == k).sum()) for k in np.unique(c[idx])},
                      "events": [{"sample": int(i), "time": float(t[i]), "cause": REINIT_CAUSES[int(c[i])]}
                                 for i in idx]}
    return out


def drift_section(run_: dict) -> dict:
    stick = run_["stick"]
    out = {}
    for m, y in run_["series"].items():
        base = preset(m if m in ("v_x", "f_plr") else "w2b0")
        n = y.size
        h = n // 2
        for pname, ch in PRIORS.items():
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                ds = run(y, base.replace(**ch))
            e = ds.nme.values
            row = {}
            for half, sl in (("first", slice(0, h)), ("second", slice(h, n))):
                eh = e[sl]
                st = stick[sl] & np.isfinite(eh)
                st[:BURN_IN] = False
                a = np.abs(eh[st])
                scan = scan_thresholds(eh, burn_in=BURN_IN)
                row[half] = {"Te_c": float(scan.Te_c), "events_at_Te_c": int(scan.counts[scan.k_c]),
                             "stick_median_abs": float(np.median(a)), "stick_std": float(np.std(eh[st])),
                             "stick_p95_abs": float(np.quantile(a, 0.95)), "S_end": float(ds.s.values[sl][-1])}
            row["Te_c_ratio"] = row["second"]["Te_c"] / row["first"]["Te_c"]
            row["stick_median_ratio"] = row["second"]["stick_median_abs"] / row["first"]["stick_median_abs"]
            row["auc"] = auc(np.abs(e), ~stick)
            # detection at the whole run's T_e^c against the offline slips (sec. III.B)
            scan = scan_thresholds(e, burn_in=BURN_IN)
            rates = detection_rates(scan, run_["slips"]).iloc[scan.k_c]
            row["whole"] = {"Te_c": float(scan.Te_c), "r_tp": float(rates["r_tp"]), "r_fp": float(rates["r_fp"]),
                            "events": int(rates["count"])}
            out[f"{m} | {pname}"] = row
    return out


def select_section(run_: dict, quick: bool) -> dict:
    stick = run_["stick"]
    out = {}
    deltas = (0.6, 0.67, 0.8, 0.93) if quick else (0.5, 0.6, 0.67, 0.8, 0.9, 0.93, 0.97)
    for m, y in run_["series"].items():
        base = preset(m if m in ("v_x", "f_plr") else "w2b0")
        t0 = time.time()
        table = select_model(y, base, stick, harmonics=(0, 1, 2, 3), deltas=deltas,
                             trends=("level", "linear", "exponential"), lags=20, burn_in=50)
        paper = table[(table.trend == base.trend) & (table.harmonics == base.harmonics)
                      & (np.isclose(table.delta, base.delta))]
        out[m] = {"omega": table.attrs["omega"], "n_models": len(table), "seconds": time.time() - t0,
                  "paper_model": {"trend": base.trend, "harmonics": base.harmonics, "delta": base.delta,
                                  "rank": int(paper["rank"].iloc[0]) if len(paper) else None},
                  "table": json.loads(table.to_json(orient="records"))}
    return out


# ---------------------------------------------------------------------- markdown
def _f(x, fmt=".3g"):
    if x is None:
        return "n/a"
    if isinstance(x, float) and not math.isfinite(x):
        return str(x)
    return format(x, fmt)


def write_md(res: dict, path: Path) -> None:  # noqa: C901, PLR0912 -- one table per section of the results
    L = ["# grandata.models on long runs (issue 12)", "",
         f"`python experiments/models_long.py {res['argv']}` on {res['date']} "
         f"({res['machine']['cpus']} CPUs shared with the team; costs are process CPU time, medians of "
         f"{res['repeat']}).", "", "## Runs used", "",
         "| label | file | samples | offline slips | slip fraction | file date | fingerprint |",
         "|---|---|---:|---:|---:|---|---|"]
    for r in res["runs"].values():
        i = r["info"]
        L.append(f"| {i['label']} | `{i['path']}` | {i['n']:,} | {i['n_slips']} | {i['slip_fraction']:.3f} | "
                 f"{i.get('mtime', '')} | {i.get('fingerprint', '')} |")
    if "paper" in res["runs"]:  # the label of the run of release b905932 in models_long.md
        L += ["", "The run labelled `paper` is the paper scene as it stood at release b905932 "
              "(before its calibration); models_long_calibrated.md has the calibrated scene's "
              "1e5-output run (experiments/paper_run.py).", ""]
    else:
        L += [""]
    # omega
    L += ["## omega = \"auto\"", "",
          "Bound: the longest period searched, derived from the calibration window (the first 10 %): a third of "
          "the robust search's segment. *at bound*: no local maximum of the median periodogram inside the range. "
          "*prominence*: the peak's power over the median power of the octave on either side (white noise: the "
          "largest maximum stands 2-5 times above it). Q = omega / FWHM (resolution-limited at low frequency).", "",
          "| run | measure | omega (rad/sample) | period | bound | at bound | prominence | Q | warned |",
          "|---|---|---:|---:|---:|---|---:|---:|---|"]
    for lab, r in res["runs"].items():
        for m, o in r.get("omega", {}).items():
            L.append(f"| {lab} | {m} | {o['omega']:.4f} | {o['period']:.0f} | {o['bound']:.0f} | "
                     f"{'yes' if o['at_bound'] else 'no'} | {_f(o['prominence'])} | {_f(o['q'])} | "
                     f"{'yes' if o['warned'] else 'no'} |")
    # candidates
    L += ["", "## The exponential level of W2B0: candidates", "",
          "All with the paper's prior IG(2, 1e-3), 2 harmonics at W2B0's auto omega, delta 0.67, the same guard. "
          "*pert.*: largest per-sample relative change of the NME under a 1e-12 relative perturbation of the input "
          "(after 100 samples); *80-bit*: largest relative difference from the same equations in long double over "
          "the whole run; *stick |NME|*: median over stick samples; *AUC*: |NME| separating slip from stick "
          "samples; LB: Ljung-Box Q/df, SW: Shapiro-Wilk W, over stick windows (50 samples after each slip "
          "dropped); cost: ns per sample, the candidate source compiled by numba (numpy array operations: "
          "comparable between candidates) and the package's hand-written kernel where it has the form.", ""]
    for lab, r in res["runs"].items():
        c = r.get("candidates")
        if not c:
            continue
        L += [f"### {lab} (omega {c['omega']:.4f} rad/sample, prominence {_f(c['omega_prominence'])}, "
              f"turn in memory {c['turn_in_memory']:.2f} rad)", "",
              "| candidate | re-inits /1e5 | causes | pert. | 80-bit | stick \\|NME\\| | AUC | LB | SW | cost ns "
              "(source) | cost ns (package) |", "|---|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|"]
        for name, row in c["rows"].items():
            causes = ", ".join(f"{k.split(' (')[0]}: {v}" for k, v in row["reinit_causes"].items()) or "-"
            pc = row.get("package_cost_ns_per_sample")
            src = "-" if name.startswith("log-linear") else f"{row['cost_ns_per_sample']:.0f}"
            pkg = f"{pc:.0f}" if pc is not None else ("-" if not name.startswith("log-linear")
                                                      else f"{row['cost_ns_per_sample']:.0f}")
            L.append(f"| {name} | {row['reinit_per_1e5']:.0f} | {causes} | {_f(row['perturbation_max_rel_change'], '.1e')} "
                     f"| {_f(row['long_double_max_rel_diff'], '.1e')} | {_f(row['stick_median_abs'])} | "
                     f"{_f(row['auc'])} | {_f(row['lb_ratio'])} | {_f(row['sw_W'])} | {src} | {pkg} |")
        pv = c["rows"]["positive"].get("package_vs_candidate_max_rel_diff")
        pp = c["rows"]["paper"].get("package_vs_candidate_max_rel_diff")
        L += ["", f"Package kernel against the candidate source: positive {_f(pv, '.1e')}, paper {_f(pp, '.1e')} "
              "(largest relative NME difference; two float64 implementations of the same equations).", ""]
    # reinit
    L += ["## Re-initializations (W2B0, the default and the paper's form)", ""]
    for lab, r in res["runs"].items():
        ri = r.get("reinit")
        if not ri:
            continue
        for form, d in ri.items():
            by = ", ".join(f"{k}: {v}" for k, v in d["by_cause"].items()) or "none"
            L.append(f"* **{lab}, {form}**: {d['n']} ({d['per_1e5']:.1f} per 1e5 outputs); {by}.")
            if d["events"]:
                ev = "; ".join(f"{e['sample']} (t = {e['time']:.1f}, {e['cause'].split(' (')[0]})"
                               for e in d["events"][:25])
                more = f" ... ({len(d['events']) - 25} more in the JSON)" if len(d["events"]) > 25 else ""
                L.append(f"  samples: {ev}{more}")
    # drift
    L += ["", "## The NME's scale: drift between the two halves of a run", "",
          "Each run's NME is cut in two halves; *T_e^c* is the peak of the event count of each half's own "
          "threshold scan (burn-in 100); stick |NME| the median over its stick samples; ratios are second half / "
          "first half (1 = no drift); AUC: |NME| separating slip from stick samples over the whole run; the last "
          "columns: the whole run's T_e^c and, there, the share of offline slips detected (r_tp) and of events "
          "matching no slip (r_fp).", ""]
    labels = [lab for lab, r in res["runs"].items() if r.get("drift")]
    for m in ("v_x", "f_plr", "w2b0"):
        L += [f"### {m}", "", "| prior | run | T_e^c 1st | T_e^c 2nd | ratio | stick \\|NME\\| 1st | 2nd | ratio | AUC "
              "| T_e^c run | r_tp | r_fp |", "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
        for pname in PRIORS:
            for lab in labels:
                row = res["runs"][lab]["drift"].get(f"{m} | {pname}")
                if row is None:
                    continue
                L.append(f"| {pname} | {lab} | {row['first']['Te_c']:.3g} | {row['second']['Te_c']:.3g} | "
                         f"{row['Te_c_ratio']:.2f} | {row['first']['stick_median_abs']:.3g} | "
                         f"{row['second']['stick_median_abs']:.3g} | {row['stick_median_ratio']:.2f} | "
                         f"{row['auc']:.3f} | {row['whole']['Te_c']:.3g} | {row['whole']['r_tp']:.2f} | "
                         f"{row['whole']['r_fp']:.2f} |")
        L.append("")
    if "summary" in res:
        L += ["### Which prior carries thresholds from one run to another", ""]
        L += res["summary"]
        L.append("")
    # selection
    for lab, r in res["runs"].items():
        sel = r.get("select")
        if not sel:
            continue
        L += [f"## Model choice on the {lab} run (`select_model`)", "",
              "Ranked by the sum of the ranks of the pooled Ljung-Box Q/df (lower is whiter) and the Shapiro-Wilk W "
              "(higher is more normal) of the NME over stick windows (50 samples after each slip dropped), as the "
              "paper chose its models; *turn*: omega/(1 - delta), the angle the fundamental turns within the filter's "
              "memory. Top 10 per measure, and the paper's model.", ""]
        for m, s in sel.items():
            p = s["paper_model"]
            L += [f"### {m} (omega {s['omega']:.4f} rad/sample; {s['n_models']} models, {s['seconds']:.0f} s); "
                  f"the paper's model ({p['trend']}, {p['harmonics']} harmonics, delta {p['delta']:g}) ranks "
                  f"{p['rank']}", "",
                  "| rank | trend | harmonics | delta | LB Q/df | SW W | std(NME) | re-inits | turn |",
                  "|---:|---|---:|---:|---:|---:|---:|---:|---:|"]
            for row in s["table"][:10]:
                L.append(f"| {row['rank']} | {row['trend']} | {row['harmonics']} | {row['delta']:g} | "
                         f"{_f(row['lb_ratio'])} | {_f(row['sw_stat'])} | {_f(row['nme_std'])} | {row['n_reinit']} | "
                         f"{_f(row['turn_in_memory'], '.2f')} |")
            L.append("")
    path.write_text("\n".join(L) + "\n")


def summarize_drift(res: dict) -> list[str]:
    """Numbers for the README advice: per prior, how far T_e^c and the stick NME move."""
    lines = []
    labels = [lab for lab, r in res["runs"].items() if r.get("drift")]
    for pname in PRIORS:
        rows = [res["runs"][lab]["drift"][f"{m} | {pname}"] for lab in labels for m in ("v_x", "f_plr", "w2b0")
                if f"{m} | {pname}" in res["runs"][lab]["drift"]]
        if not rows:
            continue
        parts = []
        for m in ("v_x", "f_plr", "w2b0"):
            te = [res["runs"][lab]["drift"][f"{m} | {pname}"][h]["Te_c"] for lab in labels
                  for h in ("first", "second") if f"{m} | {pname}" in res["runs"][lab]["drift"]]
            parts.append(f"{m} {min(te):.3g}-{max(te):.3g} (x{max(te) / min(te):.1f})")
        tr = [r["Te_c_ratio"] for r in rows]
        sr = [r["stick_median_ratio"] for r in rows]
        au = [r["auc"] for r in rows]
        tp = [r["whole"]["r_tp"] for r in rows]
        lines.append(f"* **{pname}**: T_e^c over the halves of {' and '.join(labels)}: " + "; ".join(parts)
                     + f". Second half / first half: T_e^c x{min(tr):.2f}-{max(tr):.2f}, stick |NME| "
                     f"x{min(sr):.2f}-{max(sr):.2f}. AUC {min(au):.2f}-{max(au):.2f}, r_tp at T_e^c "
                     f"{min(tp):.2f}-{max(tp):.2f}.")
    return lines


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--measures", action="append", default=None, metavar="LABEL=PATH")
    ap.add_argument("--select", default=None, help="label of the run for select_model (default: 'paper' or the last)")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--quick", action="store_true", help="no 80-bit runs, a smaller delta grid")
    ap.add_argument("--no-synthetic", action="store_true")
    ap.add_argument("--out", default=str(ROOT / "experiments" / "results" / "models_long"))
    args = ap.parse_args()
    pairs = args.measures or [f"{k}={v}" for k, v in DEFAULTS.items() if Path(v).exists()]
    if not pairs:
        ap.error("no measures file: pass --measures LABEL=PATH")
    runs = {}
    for p in pairs:
        lab, _, path = p.partition("=")
        if not path:
            ap.error(f"--measures wants LABEL=PATH, got {p!r}")
        runs[lab] = load(lab, path)
    if not args.no_synthetic:
        runs["synthetic"] = synthetic()
    select = args.select or ("paper" if "paper" in runs else [k for k in runs if k != "synthetic"][-1])
    res: dict = {"argv": " ".join(sys.argv[1:]), "date": str(date.today()), "repeat": args.repeat,
                 "machine": {"python": platform.python_version(), "cpus": os.cpu_count(),
                             "platform": platform.platform()}, "runs": {}}
    for lab, r in runs.items():
        t0 = time.time()
        out: dict = {"info": r["info"]}
        out["omega"] = omega_section(r)
        out["candidates"] = candidates_section(r, args.repeat, args.quick)
        print(f"[{lab}] candidates done ({time.time() - t0:.0f} s)", flush=True)
        out["reinit"] = reinit_section(r)
        if lab != "synthetic":
            out["drift"] = drift_section(r)
            print(f"[{lab}] drift done ({time.time() - t0:.0f} s)", flush=True)
        if lab == select:
            out["select"] = select_section(r, args.quick)
            print(f"[{lab}] select_model done ({time.time() - t0:.0f} s)", flush=True)
        res["runs"][lab] = out
    res["summary"] = summarize_drift(res)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.with_suffix(".json").write_text(json.dumps(res, indent=1, default=float))
    write_md(res, out.with_suffix(".md"))
    print(out.with_suffix(".md").read_text())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
