"""The held-out table of issue 24: fused warning, time to failure, local changes.

    python experiments/predict_run.py --train RUN1 RUN2 RUN3 RUN4 --test RUN5 RUN6 \
        --name predict_demo

Each RUN is a pipeline folder (``events.nc``: measures, NMEs of both paths, slips, events).
Everything is fitted on the --train runs only and scored on the --test runs only. Writes
experiments/results/NAME.md and NAME.json.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))  # _scratch
from _scratch import shown

from grandata.predict import design, feature_frame, fit_boosting, fit_logistic, hazard_table, load_run, training_gaps
from grandata.predict.evaluate import paired_difference, pooled_skill
from grandata.predict.features import hazard_at, time_to_next
from grandata.predict.openq import bootstrap_pr, event_rows, permutation_importance
from grandata.predict.ttf import fit_ttf, phase, renewal_ttf, stick_rows, true_age, ttf_table
from grandata.skill import renewal_score

RESULTS = Path(__file__).resolve().parent / "results"
RECALLS = (0.5, 0.8)


def _fmt(a) -> str:
    return f"{a[0]:.2f} [{a[1]:.2f}, {a[2]:.2f}]"


def fused_section(train, test, H, n_boot, seed):
    """Area skill (pooled over the test runs) of every score at horizon H."""
    gaps = training_gaps(train)
    haz = hazard_table(gaps, H)
    dtr, dte = design(train, H, haz), design(test, H, haz)
    feats = list(dtr.X.columns)
    slips_te = [r.slips for r in test]
    keys = sorted(k for k in train[0].nme if all(k in r.nme for r in train + test))
    scores: dict[str, list[np.ndarray]] = {}
    for k in keys:
        scores[f"|NME| {k}"] = [np.abs(r.nme[k]) for r in test]
    # the best single NME, chosen on the training runs
    tr_area = {k: pooled_skill([np.abs(r.nme[k]) for r in train], [r.slips for r in train], H,
                               n_boot=10, seed=seed)[0] for k in keys}
    best = max(tr_area, key=tr_area.get)
    scores["renewal (training gaps)"] = [renewal_score(r.n, r.slips, H, gaps=gaps) for r in test]
    # the same hazard at the causal age (a slip's end known `window` outputs later): the fused models' clock
    scores["renewal, causal age"] = dte.split(dte.X["hazard"].to_numpy())
    # renewal + best NME: two-feature logistic
    def two(runs, d):
        X = pd.DataFrame({"hazard": d.X["hazard"].to_numpy(),
                          "log_abs_nme": np.log10(np.concatenate([np.abs(r.nme[best]) for r in runs]) + 1e-300)})
        return X.replace([np.inf, -np.inf], np.nan)
    lm2 = fit_logistic(two(train, dtr), dtr.y)
    scores["renewal + best |NME| (logistic)"] = dte.split(lm2.score(two(test, dte)))
    t0 = time.perf_counter()
    lm = fit_logistic(dtr.X, dtr.y, feats)
    t_lr = time.perf_counter() - t0
    scores["fused: logistic"] = dte.split(lm.score(dte.X))
    t0 = time.perf_counter()
    gb = fit_boosting(dtr.X, dtr.y, seed=seed, features=feats)
    t_gb = time.perf_counter() - t0
    scores["fused: gradient boosting"] = dte.split(gb.predict_proba(dte.X[feats].to_numpy(float))[:, 1])
    res, samples = {}, {}
    for name, s in scores.items():
        a, lo, hi, smp = pooled_skill(s, slips_te, H, n_boot=n_boot, seed=seed)
        res[name] = [a, lo, hi]
        samples[name] = smp
    diffs = {}
    for f in ("fused: logistic", "fused: gradient boosting", "renewal + best |NME| (logistic)"):
        for ref, rname in (("renewal (training gaps)", "renewal"), (f"|NME| {best}", "best |NME|")):
            lo, hi = paired_difference(samples[f], samples[ref])
            diffs[f"{f} - {rname}"] = [res[f][0] - res[ref][0], lo, hi]
    lo, hi = paired_difference(samples[f"|NME| {best}"], samples["renewal (training gaps)"])
    diffs["best |NME| - renewal"] = [res[f"|NME| {best}"][0] - res["renewal (training gaps)"][0], lo, hi]
    lo, hi = paired_difference(samples["fused: gradient boosting"], samples["fused: logistic"])
    diffs["gradient boosting - logistic"] = [res["fused: gradient boosting"][0] - res["fused: logistic"][0], lo, hi]
    g = diffs["gradient boosting - logistic"]
    # gradient boosting only if it beats the logistic model (paired CI above 0): a tie keeps the simpler
    chosen = "fused: gradient boosting" if g[1] > 0 else "fused: logistic"
    coef = sorted(zip(lm.features, lm.coef), key=lambda x: -abs(x[1]))
    return {"horizon": H, "area": res, "differences": diffs, "best_nme_train": best,
            "train_area_single_nme": tr_area, "chosen": chosen,
            "logistic_coef_top": [[f, float(c)] for f, c in coef[:8]],
            "fit_seconds": {"logistic": t_lr, "boosting": t_gb},
            "n_train_rows": int(len(dtr.y)), "n_test_slips": int(sum(r.slips.shape[0] for r in test))}


def ttf_section(train, test, seed):
    """Time to the next slip start on the stick outputs: boosting vs the renewal null."""
    gaps = training_gaps(train)
    def rows(runs):
        X, y, ph, age = [], [], [], []
        for r in runs:
            m = stick_rows(r.n, r.slips)
            X.append(feature_frame(r)[m])
            y.append(time_to_next(r.n, r.slips)[m])
            ph.append(phase(r.n, r.slips)[m])
            age.append(true_age(r.n, r.slips)[m])
        return pd.concat(X, ignore_index=True), np.concatenate(y), np.concatenate(ph), np.concatenate(age)
    Xtr, ytr, _, _ = rows(train)
    Xte, yte, phte, agete = rows(test)
    m = fit_ttf(Xtr, ytr, seed=seed)
    preds = {"gradient boosting (features)": m.predict(Xte.to_numpy(float)),
             "renewal null E[g-u | g>u]": renewal_ttf(agete, gaps),
             "training mean": np.full(yte.size, float(np.mean(ytr)))}
    return ttf_table(yte, preds, phte)


def openq_section(train, test, H, n_boot, seed):
    """Which local changes become slips: logistic on the causal features at detection."""
    gaps = training_gaps(train)
    haz = hazard_table(gaps, H)
    def rows(runs, local_only=True):
        X, y = [], []
        for r in runs:
            ev = event_rows(r, H, local_only=local_only)
            f = feature_frame(r)
            f["hazard"] = hazard_at(haz, f["age"].to_numpy())
            X.append(f.iloc[ev["t0"].to_numpy()].reset_index(drop=True))
            y.append(ev["y"].to_numpy())
        return pd.concat(X, ignore_index=True), np.concatenate(y)
    Xtr, ytr = rows(train)
    Xte, yte = rows(test)
    _, yall = rows(test, local_only=False)
    out = {"n_train": int(ytr.size), "n_train_pos": int(ytr.sum()), "n_test": int(yte.size),
           "n_test_pos": int(yte.sum()), "every_w2b0_event_precision": float(yall.mean()),
           "n_test_all_w2b0": int(yall.size)}
    if np.unique(ytr).size < 2 or np.unique(yte).size < 2:
        out["note"] = "one class only: no classifier"
        return out, None
    lm = fit_logistic(Xtr, ytr, C=0.1)
    s = lm.score(Xte)
    out["logistic"] = bootstrap_pr(s, yte, RECALLS, n_boot=n_boot, seed=seed)
    out["hazard only"] = bootstrap_pr(Xte["hazard"].fillna(0).to_numpy(), yte, RECALLS, n_boot=n_boot, seed=seed)
    imp = permutation_importance(lm.score, Xte, yte, n_repeats=20, seed=seed)
    out["importance"] = imp.head(8).to_dict(orient="records")
    return out, imp


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--train", nargs="+", required=True)
    ap.add_argument("--test", nargs="+", required=True)
    ap.add_argument("--name", default="predict_demo")
    ap.add_argument("--horizons", default="50,100")
    ap.add_argument("--n-boot", type=int, default=1000)
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args(argv)
    overlap = {str(Path(p).resolve()) for p in a.train} & {str(Path(p).resolve()) for p in a.test}
    if overlap:
        print(f"predict_run: a run is both a training and a test run: {sorted(overlap)}", file=sys.stderr)
        return 1
    train = [load_run(p) for p in a.train]
    test = [load_run(p) for p in a.test]
    Hs = [int(h) for h in a.horizons.split(",")]
    out = {"train": [shown(p) for p in a.train], "test": [shown(p) for p in a.test],
           "slips": {shown(p): int(r.slips.shape[0]) for p, r in zip(a.train + a.test, train + test)},
           "fused": [], "openq": []}
    for H in Hs:
        print(f"fused H={H} ...", file=sys.stderr, flush=True)
        out["fused"].append(fused_section(train, test, H, a.n_boot, a.seed))
    print("ttf ...", file=sys.stderr, flush=True)
    tt = ttf_section(train, test, a.seed)
    out["ttf"] = tt.to_dict(orient="records")
    for H in sorted(set(Hs) | {200}):
        print(f"open question H={H} ...", file=sys.stderr, flush=True)
        o, _ = openq_section(train, test, H, a.n_boot, a.seed)
        o["horizon"] = H
        out["openq"].append(o)
    RESULTS.mkdir(exist_ok=True)
    (RESULTS / f"{a.name}.json").write_text(json.dumps(out, indent=1, default=float))
    (RESULTS / f"{a.name}.md").write_text(render(out, tt))
    print((RESULTS / f"{a.name}.md").read_text())
    return 0


def _md_table(df: pd.DataFrame) -> str:
    cols = ["model", "n", "r2", "mae"] + [c for c in df.columns if c.startswith("r2_")] + \
        [c for c in df.columns if c.startswith("mae_")]
    head = ["model", "n", "R^2", "MAE"] + [f"R^2 phase {c[3:]}" for c in cols[4:] if c.startswith("r2_")] + \
        [f"MAE phase {c[4:]}" for c in cols[4:] if c.startswith("mae_")]
    rows = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for _, r in df.iterrows():
        rows.append("| " + " | ".join(str(r[c]) if c in ("model", "n") else f"{r[c]:.3g}" for c in cols) + " |")
    return "\n".join(rows)


def render(out, tt) -> str:
    L = [f"# Held-out skill of the fused warning (issue 24): {Path(out['test'][0]).parent.name}", "",
         f"Training runs: {', '.join(Path(p).name for p in out['train'])}; held-out runs: "
         f"{', '.join(Path(p).name for p in out['test'])}. Slips per run: "
         + ", ".join(f"{Path(p).name} {n}" for p, n in out["slips"].items()) + ".",
         "Area skill pooled over the held-out runs, 90 % CI from a block bootstrap over their slip "
         "cycles (1000 resamples; paired for the differences). Generated by experiments/predict_run.py.", ""]
    names = list(out["fused"][0]["area"].keys())
    L.append("| area skill [90 % CI] | " + " | ".join(f"H = {f['horizon']}" for f in out["fused"]) + " |")
    L.append("|---|" + "---|" * len(out["fused"]))
    for n in names:
        L.append(f"| {n} | " + " | ".join(_fmt(f["area"][n]) for f in out["fused"]) + " |")
    L += ["", "| paired difference [90 % CI] | " + " | ".join(f"H = {f['horizon']}" for f in out["fused"]) + " |",
          "|---|" + "---|" * len(out["fused"])]
    for n in out["fused"][0]["differences"]:
        L.append(f"| {n} | " + " | ".join(f"{f['differences'][n][0]:+.2f} [{f['differences'][n][1]:+.2f}, "
                                           f"{f['differences'][n][2]:+.2f}]" for f in out["fused"]) + " |")
    for f in out["fused"]:
        L.append(f"\nH = {f['horizon']}: best single NME on the training runs: {f['best_nme_train']}; "
                 f"chosen fused model: {f['chosen']}; largest logistic coefficients (standardised): "
                 + ", ".join(f"{k} {c:+.2f}" for k, c in f["logistic_coef_top"][:5]) + ".")
    L += ["", "## Time to failure (outputs to the next slip start, held-out stick outputs)", "",
          _md_table(tt), ""]
    L += ["## Which local changes become slips (W2B0 events without an f_plr event)", ""]
    for o in out["openq"]:
        L.append(f"H = {o['horizon']}: {o['n_test']} held-out local changes ({o['n_test_pos']} followed by a slip "
                 f"start within H), {o['n_train']} training ({o['n_train_pos']}); every W2B0 event "
                 f"({o['n_test_all_w2b0']}): precision {o['every_w2b0_event_precision']:.2f} at recall 1.")
        for m in ("logistic", "hazard only"):
            if m in o:
                L.append(f"* {m}: " + "; ".join(f"{k} {_fmt(v)}" for k, v in o[m].items()))
        if "importance" in o:
            L.append("* permutation importance (drop of average precision): "
                     + ", ".join(f"{r['feature']} {r['importance']:+.3f}" for r in o["importance"][:5]))
        L.append("")
    return "\n".join(L) + "\n"


if __name__ == "__main__":
    sys.exit(main())
