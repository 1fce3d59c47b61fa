"""The held-out table of issue 24: fused warning, time to failure, local changes.

    python experiments/predict_run.py --train RUN1 RUN2 RUN3 RUN4 --test RUN5 RUN6 \
        --name predict_demo

Each RUN is a pipeline folder (``events.nc``: measures, NMEs of both paths, slips, events;
``run.nc``: the raw frames, read at each local change's outputs t0 - 1 and t0 for its geometry,
grandata.predict.geometry). ``--render`` writes NAME.md again from NAME.json (and the findings
written by hand in NAME.notes.md).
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
from grandata.predict.geometry import change_geometry
from grandata.predict.openq import average_precision, bootstrap_pr, event_rows, permutation_importance
from grandata.predict.ttf import fit_ttf, phase, renewal_ttf, stick_rows, true_age, ttf_table
from grandata.skill import renewal_score

RESULTS = Path(__file__).resolve().parent / "results"
RECALLS = (0.5, 0.8)
PER_RUN_H = 500  # the per-run geometry table's horizon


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


#: geometry features read as log10 (force magnitudes, heavy-tailed)
GEO_LOG = ("geo_max_change", "geo_total_change")
_GEO_CACHE: dict[str, pd.DataFrame] = {}


def geometry_rows(r, t0: np.ndarray) -> pd.DataFrame:
    """The geometry features (grandata.predict.geometry) of the changes at t0 of a run, read
    from the raw frames t0 - 1 and t0 of its run.nc (cached per run: t0 is the same at every
    H); a frame the run did not keep raises (MissingFrameError), it is never a NaN."""
    key = str(r.path)
    if key not in _GEO_CACHE:
        ev = event_rows(r, 1)
        g = change_geometry(Path(r.path).parent / "run.nc", ev["t0"].to_numpy(), r.time)
        for c in GEO_LOG:
            g[c] = np.log10(g[c] + 1e-300)
        _GEO_CACHE[key] = g.rename(columns={c: f"log_{c}" for c in GEO_LOG})
    return _GEO_CACHE[key].loc[t0].reset_index(drop=True)


def _openq_rows(runs, H, haz, local_only=True, geometry=True):
    X, y = [], []
    for r in runs:
        ev = event_rows(r, H, local_only=local_only)
        f = feature_frame(r)
        f["hazard"] = hazard_at(haz, f["age"].to_numpy())
        x = f.iloc[ev["t0"].to_numpy()].reset_index(drop=True)
        if geometry:
            x = pd.concat([x, geometry_rows(r, ev["t0"].to_numpy())], axis=1)
        X.append(x)
        y.append(ev["y"].to_numpy())
    return pd.concat(X, ignore_index=True), np.concatenate(y)


def _paired_ap(s1, s0, y, n_boot, seed, level=0.9):
    """AP(s1) - AP(s0) on the same event resamples: point and percentile CI."""
    rng = np.random.default_rng(seed)
    d = []
    for _ in range(int(n_boot)):
        i = rng.integers(0, y.size, y.size)
        d.append(average_precision(s1[i], y[i]) - average_precision(s0[i], y[i]))
    d = np.asarray(d, float)
    d = d[np.isfinite(d)]
    lo, hi = np.quantile(d, [(1 - level) / 2, (1 + level) / 2]) if d.size else (np.nan, np.nan)
    return [average_precision(s1, y) - average_precision(s0, y), float(lo), float(hi)]


def _geometry_summary(X, y):
    """Median of each geometry feature over the local changes that became slips and the others."""
    cols = [c for c in X.columns if c.startswith(("geo_", "log_geo_"))]
    pos, neg = X[y == 1], X[y == 0]
    return {c: [float(pos[c].median()), float(neg[c].median())] for c in cols}


PER_RUN_COLS = ("geo_size", "geo_rg", "geo_wall_frac", "log_geo_max_change")


def per_run_geometry(runs, H) -> list[dict]:
    """Per run: its local changes, those followed by a slip within H, and the median of a few
    geometry features over both groups (does a difference hold within runs, or only between?)."""
    out = []
    for r in runs:
        ev = event_rows(r, H)
        g = geometry_rows(r, ev["t0"].to_numpy())
        y = ev["y"].to_numpy() == 1
        out.append({"run": Path(r.path).parent.name, "n": int(y.size), "n_pos": int(y.sum()),
                    **{c: [float(g[c][y].median()) if y.any() else float("nan"),
                           float(g[c][~y].median())] for c in PER_RUN_COLS}})
    return out


def openq_section(train, test, H, n_boot, seed):
    """Which local changes become slips: logistic on the causal features at detection, then
    with the geometry of the change (grandata.predict.geometry) beside them."""
    haz = hazard_table(training_gaps(train), H)
    Xtr, ytr = _openq_rows(train, H, haz)
    Xte, yte = _openq_rows(test, H, haz)
    _, yall = _openq_rows(test, H, haz, local_only=False, geometry=False)
    geo = [c for c in Xtr.columns if c.startswith(("geo_", "log_geo_"))]
    base = [c for c in Xtr.columns if c not in geo]
    out = {"n_train": int(ytr.size), "n_train_pos": int(ytr.sum()), "n_test": int(yte.size),
           "n_test_pos": int(yte.sum()), "every_w2b0_event_precision": float(yall.mean()),
           "n_test_all_w2b0": int(yall.size), "geometry_features": geo,
           "geometry_median_pos_neg_test": _geometry_summary(Xte, yte)}
    if np.unique(ytr).size < 2 or np.unique(yte).size < 2:
        out["note"] = "one class only: no classifier"
        return out, None
    models = {"logistic": base, "logistic + geometry": base + geo, "geometry only": geo}
    scores = {}
    for name, cols in models.items():
        lm = fit_logistic(Xtr[cols], ytr, C=0.1)
        scores[name] = lm.score(Xte[cols])
        out[name] = bootstrap_pr(scores[name], yte, RECALLS, n_boot=n_boot, seed=seed)
        if name != "geometry only":
            imp = permutation_importance(lm.score, Xte[cols], yte, n_repeats=20, seed=seed)
            key = "importance" if name == "logistic" else "importance_with_geometry"
            out[key] = imp.head(8).to_dict(orient="records")
            if name == "logistic + geometry":
                out["importance_geometry"] = imp[imp["feature"].isin(geo)].to_dict(orient="records")
    out["hazard only"] = bootstrap_pr(Xte["hazard"].fillna(0).to_numpy(), yte, RECALLS, n_boot=n_boot, seed=seed)
    out["ap_difference_geometry"] = _paired_ap(scores["logistic + geometry"], scores["logistic"], yte, n_boot, seed)
    return out, None


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--train", nargs="+")
    ap.add_argument("--test", nargs="+")
    ap.add_argument("--render", action="store_true",
                    help="only write results/NAME.md again from results/NAME.json")
    ap.add_argument("--name", default="predict_demo")
    ap.add_argument("--horizons", default="50,100")
    ap.add_argument("--openq-horizons", default="50,100,200,500,1000",
                    help="horizons of the open-question section (positives grow with H)")
    ap.add_argument("--n-boot", type=int, default=1000)
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args(argv)
    if a.render:
        out = json.loads((RESULTS / f"{a.name}.json").read_text())
        (RESULTS / f"{a.name}.md").write_text(render(out, pd.DataFrame(out["ttf"]), _notes(a.name)))
        return 0
    if not (a.train and a.test):
        ap.error("--train and --test are required (or --render)")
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
    for H in sorted({int(h) for h in a.openq_horizons.split(",")}):
        print(f"open question H={H} ...", file=sys.stderr, flush=True)
        o, _ = openq_section(train, test, H, a.n_boot, a.seed)
        o["horizon"] = H
        out["openq"].append(o)
    out["per_run_geometry"] = {"horizon": PER_RUN_H, "runs": per_run_geometry(train + test, PER_RUN_H)}
    RESULTS.mkdir(exist_ok=True)
    (RESULTS / f"{a.name}.json").write_text(json.dumps(out, indent=1, default=float))
    (RESULTS / f"{a.name}.md").write_text(render(out, tt, _notes(a.name)))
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


def _notes(name: str) -> str | None:
    """The findings written by hand for a table (results/NAME.notes.md), if any: copied into
    the md under "Findings" (the numbers above them are the script's)."""
    p = RESULTS / f"{name}.notes.md"
    return p.read_text().strip() if p.exists() else None


def render(out, tt, notes: str | None = None) -> str:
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
    L += _render_openq(out["openq"])
    L += _render_per_run(out["per_run_geometry"])
    if notes:
        L += ["## Findings (written by hand in results/NAME.notes.md; the numbers above are the script's)", "", notes, ""]
    return "\n".join(L) + "\n"


OPENQ_INTRO = (
    "Each local change is scored at its detection time t0 (the W2B0 event's start) by three "
    "logistic models (C = 0.1, fitted on the training runs' local changes): *logistic* on the "
    "causal features of `feature_frame` plus the renewal hazard (the table before the geometry "
    "was added), *logistic + geometry* on those and the geometry of the change between the raw "
    "frames t0 - 1 and t0 (`grandata.predict.geometry`: the particles whose contact forces "
    "changed by at least half the largest change, their number `geo_size`, the largest and "
    "total force change `log_geo_max_change`, `log_geo_total_change`, contacts made / broken, "
    "their radius of gyration `geo_rg` (d, periodic in x), the distance of their centroid to "
    "the nearer wall `geo_wall_dist` (d) and as a fraction of the layer height "
    "`geo_wall_frac`), and *geometry only*. 90 % CIs from resampling the held-out events "
    "(1000 resamples); the AP difference is paired (same resamples).")


def _render_per_run(pr) -> list[str]:
    L = [f"### Geometry per run (H = {pr['horizon']}): median over the local changes followed by a "
         "slip within H / the others", "",
         "| run | local changes (slip within H) | " + " | ".join(PER_RUN_COLS) + " |",
         "|---|---|" + "---|" * len(PER_RUN_COLS)]
    for r in pr["runs"]:
        L.append(f"| {r['run']} | {r['n']} ({r['n_pos']}) | "
                 + " | ".join(f"{r[c][0]:.3g} / {r[c][1]:.3g}" for c in PER_RUN_COLS) + " |")
    return L + [""]


def _geometry_verdict(openq) -> str:
    """One sentence, from the numbers: what adding the geometry did to the held-out AP."""
    parts, up = [], []
    for o in openq:
        d = o.get("ap_difference_geometry")
        if d is None:
            continue
        parts.append(f"{d[0]:+.3f} [{d[1]:+.3f}, {d[2]:+.3f}] at H = {o['horizon']} "
                     f"({o['n_test_pos']} positives)")
        if d[1] > 0:
            up.append(str(o["horizon"]))
    which = (f"the CI is above 0 at H = {', '.join(up)} only" if up
             else "no CI is above 0: no measurable gain")
    return ("**What the geometry changed:** AP(logistic + geometry) - AP(logistic), paired: "
            + "; ".join(parts) + f"; {which}.")


def _render_openq(openq) -> list[str]:
    L = ["## Which local changes become slips (W2B0 events without an f_plr event)", "",
         OPENQ_INTRO, "",
         "| H | held-out local changes (slip within H) | training (slip within H) | base rate | "
         "AP logistic | AP logistic + geometry | AP geometry only | AP + geometry - AP logistic |",
         "|---|---|---|---|---|---|---|---|"]
    for o in openq:
        ap = [(_fmt(o[m]["average_precision"]) if m in o else "-")
              for m in ("logistic", "logistic + geometry", "geometry only")]
        d = o.get("ap_difference_geometry")
        L.append(f"| {o['horizon']} | {o['n_test']} ({o['n_test_pos']}) | {o['n_train']} ({o['n_train_pos']}) | "
                 f"{o['n_test_pos'] / max(o['n_test'], 1):.3f} | " + " | ".join(ap) + " | "
                 + (f"{d[0]:+.3f} [{d[1]:+.3f}, {d[2]:+.3f}]" if d else "-") + " |")
    L += ["", _geometry_verdict(openq), ""]
    for o in openq:
        L.append(f"H = {o['horizon']}: {o['n_test']} held-out local changes ({o['n_test_pos']} followed by a slip "
                 f"start within H), {o['n_train']} training ({o['n_train_pos']}); every W2B0 event "
                 f"({o['n_test_all_w2b0']}): precision {o['every_w2b0_event_precision']:.2f} at recall 1.")
        for m in ("logistic", "logistic + geometry", "geometry only", "hazard only"):
            if m in o:
                L.append(f"* {m}: " + "; ".join(f"{k} {_fmt(v)}" for k, v in o[m].items()))
        for key, what in (("importance", "logistic"), ("importance_with_geometry", "logistic + geometry"),
                          ("importance_geometry", "logistic + geometry, its geometry features")):
            if key in o:
                L.append(f"* permutation importance, {what} (drop of average precision): "
                         + ", ".join(f"{r['feature']} {r['importance']:+.3f}" for r in o[key][:8]))
        med = o.get("geometry_median_pos_neg_test", {})
        if med:
            L.append("* geometry, median over the held-out local changes followed by a slip / the others: "
                     + ", ".join(f"{k} {v[0]:.3g} / {v[1]:.3g}" for k, v in med.items()))
        L.append("")
    return L


if __name__ == "__main__":
    sys.exit(main())
