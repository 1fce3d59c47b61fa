"""Tables of a SKILL dataset (what the report, the CLI and experiments/skill_run.py print)."""
from __future__ import annotations

from typing import Any
from collections.abc import Sequence

import numpy as np
import pandas as pd
import xarray as xr

__all__ = ["area_table", "points_table", "minus_null_table"]

LABEL = {"v_x": "v_x", "f_plr": "f_plr", "w2b0": "W2B0"}


def area_table(sk: xr.Dataset, horizons: Sequence[int] = (50, 100), attribution: str = "leader") -> pd.DataFrame:
    """The area-skill table of a SKILL dataset: one row per score (measure/path, then the
    references), columns ``H=<h>`` formatted ``a [lo, hi]``."""
    rows: dict[str, dict[str, Any]] = {}
    hs = [h for h in horizons if h in sk["horizon"].values]
    for m in sk["measure"].values:
        for p in sk["path"].values:
            r = {}
            for h in hs:
                s = sk.sel(measure=m, path=p, horizon=h)
                r[f"H={h}"] = _fmt(s["area_skill"], s["area_skill_low"], s["area_skill_high"])
            rows[f"{m} ({p})"] = r
    for sc in sk["score"].values:
        s0 = sk.sel(score=sc)
        rows[str(sc)] = {f"H={h}": _fmt(s0["null_area_skill"].sel(horizon=h), s0["null_area_skill_low"].sel(horizon=h),
                                        s0["null_area_skill_high"].sel(horizon=h)) for h in hs}
    return pd.DataFrame(rows).T.rename_axis("score")


def _fmt(a, lo, hi) -> str:
    a, lo, hi = float(a), float(lo), float(hi)
    return "n/a" if not np.isfinite(a) else f"{a:.2f} [{lo:.2f}, {hi:.2f}]"


def points_table(sk: xr.Dataset, attribution: str = "leader", end_rule: str = "paper") -> pd.DataFrame:
    """The matched-point table: per measure, path and operating point, T_e, the alarm
    fraction, r_tp, r_fp, the follower share, the advance notice (median [IQR]) and r_a;
    "not reached" where the curve never meets the target."""
    s = sk.sel(attribution=attribution, end_rule=end_rule)
    rows = []
    for m in sk["measure"].values:
        for p in sk["path"].values:
            for op in sk["operating_point"].values:
                q = s.sel(measure=m, path=p, operating_point=op)
                row: dict[str, Any] = {"measure (path), point": f"{LABEL.get(str(m), m)} ({p}), {op}"}
                if int(q["point_te_index"]) < 0:
                    row.update({"T_e": "not reached", "tau": "", "r_tp": "", "r_fp": "", "followers": "",
                                "t_a median [IQR]": "", "r_a": ""})
                else:
                    row.update({
                        "T_e": f"{float(q['point_T_e']):.3g}", "tau": _n(q["point_tau"]), "r_tp": _n(q["point_r_tp"]),
                        "r_fp": _n(q["point_r_fp"]), "followers": _n(q["point_follower_share"]),
                        "t_a median [IQR]": f"{_n(q['point_ta_median'], 0)} [{_n(q['point_ta_q25'], 0)}, "
                                            f"{_n(q['point_ta_q75'], 0)}]",
                        "r_a": _n(q["point_r_a"])})
                rows.append(row)
    return pd.DataFrame(rows).set_index("measure (path), point")


def minus_null_table(sk: xr.Dataset, horizons: Sequence[int] = (50, 100),
                     nulls: Sequence[str] = ("renewal", "renewal_loo")) -> pd.DataFrame:
    """Area skill of |NME| minus that of each null, with the paired CI."""
    hs = [h for h in horizons if h in sk["horizon"].values]
    rows: dict[str, dict[str, str]] = {}
    for m in sk["measure"].values:
        for p in sk["path"].values:
            r = {}
            for h in hs:
                for n in nulls:
                    q = sk.sel(measure=m, path=p, horizon=h, score=n)
                    d, lo, hi = (float(q[v]) for v in ("area_skill_minus_null", "area_skill_minus_null_low",
                                                      "area_skill_minus_null_high"))
                    r[f"H={h} - {n}"] = "n/a" if not np.isfinite(d) else f"{d:+.2f} [{lo:+.2f}, {hi:+.2f}]"
            rows[f"{LABEL.get(str(m), m)} ({p})"] = r
    return pd.DataFrame(rows).T.rename_axis("measure (path)")


def _n(x: Any, nd: int = 2) -> str:
    x = float(x)
    return "—" if not np.isfinite(x) else f"{x:.{nd}f}"
