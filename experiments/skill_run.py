"""Forecast-skill tables of a run folder (issue 23): what the README quotes.

Run: ``.venv/bin/python experiments/skill_run.py RUN_DIR [--name skill_demo]``, where
RUN_DIR holds ``events.nc`` (``grandata demo`` / ``grandata events``). It writes
``RUN_DIR/skill.nc`` (``grandata skill``'s file) and ``experiments/results/<name>.md`` and
``<name>.json``:

* the area skill (H = 50, 100, and every horizon in the JSON) of |NME| of v_x, f_plr, W2B0
  on both model paths beside the reference scores (in-sample and leave-one-out renewal
  hazard, |v_x|, random alarms), with the 90 % block-bootstrap CIs;
* the matched-point table (T_e^c, r_fp = 0.5, r_tp = 0.95, alarm fraction tau = 0.1 at
  H = 50) under the leader attribution and the paper's end rule, and the paper's own rule
  beside it;
* the follower share at T_e^c, under both end rules.

The same script evaluates the paper-scale run: ``skill_run.py PAPER_RUN --name skill_paper``.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))  # _scratch
from _scratch import shown
import xarray as xr

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from grandata.skill import skill_file  # noqa: E402
from grandata.skill.tables import area_table  # noqa: E402

NAMES = {"v_x": "v_x", "f_plr": "f_plr", "w2b0": "W2B0"}


def _f(x, nd=2):
    x = float(x)
    return "—" if not np.isfinite(x) else f"{x:.{nd}f}"


def point_table(sk: xr.Dataset, attribution: str, end_rule: str) -> str:
    s = sk.sel(attribution=attribution, end_rule=end_rule)
    lines = ["| measure (path) | point | T_e | tau (H=50) | r_tp | r_fp | follower share | t_a median [IQR] | r_a |",
             "|---|---|---:|---:|---:|---:|---:|---:|---:|"]
    for m in sk["measure"].values:
        for p in sk["path"].values:
            for op in sk["operating_point"].values:
                q = s.sel(measure=m, path=p, operating_point=op)
                if int(q["point_te_index"]) < 0:
                    lines.append(f"| {NAMES.get(m, m)} ({p}) | {op} | not reached | | | | | | |")
                    continue
                ta = (f"{_f(q['point_ta_median'], 0)} [{_f(q['point_ta_q25'], 0)}, {_f(q['point_ta_q75'], 0)}]")
                lines.append(f"| {NAMES.get(m, m)} ({p}) | {op} | {float(q['point_T_e']):.3g} | {_f(q['point_tau'])} | "
                             f"{_f(q['point_r_tp'])} | {_f(q['point_r_fp'])} | {_f(q['point_follower_share'])} | {ta} | "
                             f"{_f(q['point_r_a'])} |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("run", type=Path, help="run folder with events.nc")
    ap.add_argument("--name", default="skill_demo", help="results name (experiments/results/NAME.md/.json)")
    ap.add_argument("--results", default=str(ROOT / "experiments" / "results"),
                    help="folder of the results (default experiments/results; a trial run elsewhere)")
    ap.add_argument("--n-boot", type=int, default=2000)
    ap.add_argument("--title", default=None, help="what the run is (default: its folder's name)")
    args = ap.parse_args(argv)
    ev = args.run / "events.nc"
    dst = args.run / "skill.nc"
    sk = skill_file(ev, dst, overwrite=True, n_boot=args.n_boot)
    hs = [h for h in (50, 100) if h in sk["horizon"].values]
    tab = area_table(sk, horizons=hs)
    md_area = "| score | " + " | ".join(tab.columns) + " |\n|---|" + "---:|" * len(tab.columns) + "\n"
    md_area += "\n".join(f"| {i} | " + " | ".join(tab.loc[i]) + " |" for i in tab.index)
    full = area_table(sk, horizons=list(sk["horizon"].values))
    res = {
        "run": shown(args.run), "n_outputs": int(sk.attrs["skill_n_outputs"]), "n_slips": int(sk.attrs["skill_n_slips"]),
        "period": int(sk.attrs["skill_period"]), "level": float(sk.attrs["skill_level"]),
        "n_boot": int(sk.attrs["skill_n_boot"]),
        "area_skill": {str(m): {str(p): {int(h): [float(sk["area_skill"].sel(measure=m, path=p, horizon=h)),
                                                   float(sk["area_skill_low"].sel(measure=m, path=p, horizon=h)),
                                                   float(sk["area_skill_high"].sel(measure=m, path=p, horizon=h))]
                                         for h in sk["horizon"].values} for p in sk["path"].values}
                       for m in sk["measure"].values},
        "null_area_skill": {str(s): {int(h): [float(sk["null_area_skill"].sel(score=s, horizon=h)),
                                              float(sk["null_area_skill_low"].sel(score=s, horizon=h)),
                                              float(sk["null_area_skill_high"].sel(score=s, horizon=h))]
                                     for h in sk["horizon"].values} for s in sk["score"].values},
        "points": {},
        "follower_share_at_Te_c": {},
    }
    for a in sk["attribution"].values:
        for e in sk["end_rule"].values:
            s = sk.sel(attribution=a, end_rule=e)
            res["points"][f"{a}/{e}"] = {
                f"{m}/{p}/{op}": {v: float(s[f"point_{v}"].sel(measure=m, path=p, operating_point=op))
                                  for v in ("T_e", "tau", "r_tp", "r_fp", "r_fp_authors", "ta_median", "ta_q25",
                                            "ta_q75", "r_a", "follower_share")}
                for m in sk["measure"].values for p in sk["path"].values for op in sk["operating_point"].values}
    for e in sk["end_rule"].values:
        s = sk.sel(attribution="leader", end_rule=e, operating_point="Te_c")
        res["follower_share_at_Te_c"][str(e)] = {f"{m}/{p}": float(s["point_follower_share"].sel(measure=m, path=p))
                                                 for m in sk["measure"].values for p in sk["path"].values}
    res["minus_null"] = {f"{m}/{p}/{int(h)}/{r}": [float(sk[v].sel(measure=m, path=p, horizon=h, score=r))
                                                 for v in ("area_skill_minus_null", "area_skill_minus_null_low",
                                                           "area_skill_minus_null_high")]
                         for m in sk["measure"].values for p in sk["path"].values for h in sk["horizon"].values
                         for r in sk["score"].values}
    dl = ["| measure (path) | " + " | ".join(f"H={h}: - {r}" for h in hs for r in ("renewal", "renewal_loo")) + " |",
          "|---|" + "---:|" * (2 * len(hs))]
    for m in sk["measure"].values:
        for p in sk["path"].values:
            cells = []
            for h in hs:
                for r in ("renewal", "renewal_loo"):
                    d, lo, hi = res["minus_null"][f"{m}/{p}/{h}/{r}"]
                    cells.append(f"{d:+.2f} [{lo:+.2f}, {hi:+.2f}]")
            dl.append(f"| {NAMES.get(m, m)} ({p}) | " + " | ".join(cells) + " |")
    fs = res["follower_share_at_Te_c"]
    fs_lines = ["| measure (path) | paper end rule (t_1) | authors' end rule (last exceedance + 1) |", "|---|---:|---:|"]
    fs_lines += [f"| {NAMES.get(k.split('/')[0], k.split('/')[0])} ({k.split('/')[1]}) | {_f(fs['paper'][k])} | "
                 f"{_f(fs['authors'][k])} |" for k in fs["paper"]]
    md = f"""# Forecast skill of {args.title or args.run.name} (issue 23)

`.venv/bin/python experiments/skill_run.py {shown(args.run)} --name {args.name}`: {res['n_outputs']:,} outputs,
{res['n_slips']} offline slips, stick-slip period (median interval between slip starts) {res['period']} outputs.
Score of a measure = |NME| of that measure and path. Definitions: `grandata.skill.molchan` (an alarm raised at t'
when the score is >= T covers the next H outputs; tau = fraction of stick outputs in alarm, nu = fraction of slips
missed; area skill = 1 - area under nu(tau), random alarms 0.5). CIs: {int(res['level'] * 100)} % percentile
intervals of a block bootstrap over slip cycles ({res['n_boot']} resamples; with few slip cycles, as the demo's 18, they are slightly
optimistic, see grandata/skill/bootstrap.py). Reference scores: `renewal` = the in-sample empirical hazard of a
slip start within H, given the outputs since the previous slip's end (it sees the gaps it forecasts: an upper
bound); `renewal_loo` = the same with each gap forecast from the other gaps (cross-validated); `abs_v_x` = |v_x|;
`random` = iid alarms.

## Area skill

{md_area}

Does a measure beat the renewal null? Area skill of |NME| minus that of the null, with the paired
{int(res['level'] * 100)} % CI (the same cycle resamples for both scores): a measure beats the null where the
whole interval is above 0.

{chr(10).join(dl)}

All horizons (the last is the stick-slip period):

{full.to_markdown() if hasattr(full, 'to_markdown') and _has_tabulate() else full.to_string()}

## Matched operating points (leader attribution, paper end rule t_1)

An event credits only its first slip (its leader); r_fp = events matching no slip / events (paper). Points:
`Te_c` the count peak; `r_fp_0.5` the smallest T_e with r_fp <= 0.5; `r_tp_0.95` the largest T_e with
r_tp >= 0.95; `tau` the smallest T_e whose alarm fraction (Molchan tau of |NME| at H = 50) is <= 0.1.
t_a in output intervals, > 0 = before the offline start.

{point_table(sk, 'leader', 'paper')}

## The same points under the paper's rule (every overlapped slip credited)

{point_table(sk, 'paper', 'paper')}

## Follower share at T_e^c

Slips overlapped only by an event that began at an earlier slip, over the slips overlapped by some event:

{chr(10).join(fs_lines)}
"""
    out = Path(args.results)
    out.mkdir(parents=True, exist_ok=True)
    from grandata.report.figures_skill import area_vs_horizon_figure, molchan_figure

    molchan_figure(sk, 50).savefig(out / f"{args.name}_molchan_H50.png", dpi=90)
    area_vs_horizon_figure(sk).savefig(out / f"{args.name}_area_vs_horizon.png", dpi=90)
    md += (f"\n## Figures\n\n![Molchan diagram, H = 50]({args.name}_molchan_H50.png)\n\n"
           f"![Area skill against the horizon]({args.name}_area_vs_horizon.png)\n")
    (out / f"{args.name}.md").write_text(md)
    (out / f"{args.name}.json").write_text(json.dumps(res, indent=1) + "\n")
    print(md)
    return 0


def _has_tabulate() -> bool:
    try:
        import tabulate  # noqa: F401
    except ImportError:
        return False
    return True


if __name__ == "__main__":
    raise SystemExit(main())
