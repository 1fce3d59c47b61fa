"""SKILL.nc: the forecast skill of every NME of an events file, in labelled dims.

:func:`skill_dataset` turns an events dataset (EVENTS.nc) into one Dataset:

* dims ``measure``, ``path`` (the NME keys, as labels: never parsed from variable names by a
  reader), ``horizon`` (H in outputs: 25, 50, 100, 200 and the scene's own stick-slip
  period, the median interval between slip starts), ``score`` (the reference scores:
  ``renewal`` in-sample hazard, ``renewal_loo`` its leave-one-gap-out version, ``abs_v_x`` = |v_x| itself, ``random`` iid alarms), ``tau``
  (a grid of alarm fractions for the Molchan curves), ``te_index`` (the T_e scan),
  ``attribution`` (``leader``, ``paper``), ``end_rule`` (``paper``: t_1; ``authors``: last
  exceedance + 1) and ``operating_point``;
* ``area_skill`` (+ ``_low``/``_high``: the block-bootstrap CI) per measure, path and
  horizon, ``null_area_skill`` per score and horizon; ``molchan_nu`` / ``null_molchan_nu``
  on the tau grid; the operating curves (``r_tp``, ``r_fp``, ``r_fp_authors``,
  ``ta_median``, ``ta_q25``, ``ta_q75``, ``r_a``, ``follower_share``; ``alarm_fraction``:
  the Molchan tau of |NME| at T_e for the reference horizon) and the same quantities at the
  matched operating points (``point_*``).

The score of a measure is |NME| of that measure and path as stored (NaN: no alarm).
"""
from __future__ import annotations

from typing import Any
from collections.abc import Sequence

import numpy as np
import xarray as xr

from grandata import naming
from grandata.events.results import EventAnalysis

from .bootstrap import bootstrap_area
from .curves import ATTRIBUTIONS, END_RULES, OPERATING_POINTS, matched_points, operating_curves
from .molchan import alarm_windows, molchan_of, nu_on_tau_grid
from .nulls import random_score, renewal_score, slip_period

__all__ = ["SKILL_VERSION", "DEFAULT_HORIZONS", "NULLS", "skill_dataset", "skill_file", "check_skill"]

SKILL_VERSION = "1.0"
#: the fixed horizons (outputs); the scene's period is added to them
DEFAULT_HORIZONS = (25, 50, 100, 200)
NULLS = ("renewal", "renewal_loo", "abs_v_x", "random")
_CURVE_VARS = {
    "r_tp": ("true positive rate r_tp", "credited slips / all slips"),
    "r_fp": ("false positive rate r_fp (paper)", "events matching no slip / events"),
    "r_fp_authors": ("false positive rate of the authors' code", "1 - slips matched / events"),
    "ta_median": ("median advance notice of the credited slips", "t0_offline - t0_online, output intervals"),
    "ta_q25": ("first quartile of the advance notice", "over credited slips"),
    "ta_q75": ("third quartile of the advance notice", "over credited slips"),
    "r_a": ("share of slips credited in advance r_a", "credited slips with t_a > 0 / all slips"),
    "follower_share": ("share of the overlapped slips that are followers",
                       "slips overlapped only by events whose first slip is earlier / slips overlapped"),
}


def _var(dims, data, long_name, units="1", **attrs) -> xr.Variable:
    return xr.Variable(dims, data, {"units": units, "long_name": long_name, **attrs})


def _area(score, slips, h, n_boot, level, seed):
    """(windows, (area, low, high), resampled areas) or (None, NaN, None) when the score
    cannot be judged (no finite value, no slip after H)."""
    try:
        w = alarm_windows(score, slips, h)
    except ValueError:
        return None, (np.nan, np.nan, np.nan), None
    a, lo, hi, samples = bootstrap_area(w, n_boot=n_boot, level=level, seed=seed, return_samples=True)
    return w, (a, lo, hi), samples


def skill_dataset(
    events: xr.Dataset | EventAnalysis,
    *,
    horizons: Sequence[int] = DEFAULT_HORIZONS,
    period: bool = True,
    n_boot: int = 1000,
    level: float = 0.9,
    seed: int = 0,
    tau_target: float = 0.1,
    tau_horizon: int = 50,
    r_fp_target: float = 0.5,
    r_tp_target: float = 0.95,
    r_fp_definition: str = "paper",
    n_tau: int = 201,
) -> xr.Dataset:
    """Forecast skill of every NME of an events dataset (see the module docstring).

    Parameters
    ----------
    events
        EVENTS.nc as a tree (schema 2.0; a 1.x Dataset is read as one) or an
        :class:`~grandata.events.EventAnalysis` made from one.
    horizons
        Alarm horizons H in outputs.
    period
        Also use the scene's own period (median interval between slip starts) as a horizon.
    n_boot, level, seed
        Block bootstrap over slip cycles (:func:`grandata.skill.bootstrap_area`).
    tau_target, tau_horizon
        The matched alarm-fraction point: the smallest T_e whose Molchan tau at
        ``tau_horizon`` is <= ``tau_target``.
    r_fp_target, r_tp_target
        The other matched points (r_fp <= target; r_tp >= target).
    r_fp_definition
        Which r_fp the r_fp point reads: ``"paper"`` (events matching no slip / events) or
        ``"authors"`` (1 - slips matched / events, the authors' code).
    n_tau
        Points of the tau grid of the stored Molchan curves.
    """
    if r_fp_definition not in ("paper", "authors"):
        raise ValueError(f"r_fp_definition: 'paper' or 'authors', got {r_fp_definition!r}")
    ea = events if isinstance(events, EventAnalysis) else EventAnalysis.from_datatree(events)
    if ea.source is None:
        raise ValueError("events: the analysis has no source dataset (NME values); pass EVENTS.nc")
    tree = naming.as_tree(ea.source)
    ds = naming.root(tree)
    n = int(ds.sizes["time"])
    slips_t = ea.slips
    slips = slips_t[["start", "end"]].to_numpy(np.int64)
    if len(slips) == 0:
        raise ValueError("events: the run has no offline slip; there is nothing to forecast (forecast skill undefined)")
    hs, per = _horizons(horizons, period, slips, n)
    pairs = ea.keys  # (measure, path)
    measures = list(dict.fromkeys(m for m, _ in pairs))
    paths = [p for p in naming.PATHS if any(pp == p for _, pp in pairs)]
    tau_grid = np.linspace(0.0, 1.0, n_tau)
    boot_opts = dict(n_boot=n_boot, level=level, seed=seed)
    targets = dict(r_fp_target=r_fp_target, r_tp_target=r_tp_target, tau_target=tau_target,
                   r_fp_column="r_fp" if r_fp_definition == "paper" else "r_fp_authors")
    sk = _MeasureSkill(ea, measures, paths, hs, n_tau)
    for k, (meas, path) in zip(ea.keys, pairs):
        i, j = measures.index(meas), paths.index(path)
        var = f"{naming.group(meas, path)}/nme"
        score = np.abs(np.asarray(naming.node(tree, k)["nme"].values, float))
        if not np.isfinite(score).any():
            raise ValueError(f"variable {var!r}: no finite value; its forecast skill is undefined (drop the key)")
        sk.areas(i, j, score, slips, tau_grid, boot_opts)
        sk.curves_of(i, j, k, score, slips, slips_t, tau_horizon, targets)
    null_area, null_nu, null_samples = _null_skill(ds, n, slips, hs, tau_grid, boot_opts)
    delta = _paired_delta(sk.samples, null_samples, sk.area, null_area, level)
    boot = (f"block bootstrap over slip cycles (stick run + slip), {n_boot} resamples, "
            f"percentile interval at level {level}, seed {seed}")
    out = xr.Dataset(coords=_coords(measures, paths, hs, per, tau_grid, sk.Te.shape[-1],
                                    r_fp_definition, r_fp_target, r_tp_target, tau_target,
                                    tau_horizon))
    _area_vars(out, sk, null_area, null_nu, delta, boot)
    _curve_vars(out, sk, tau_horizon)
    out.attrs.update(_attrs(len(slips), n, per, level, n_boot, seed, tau_target, tau_horizon,
                            r_fp_definition))
    return out


def _attrs(n_slips: int, n: int, per: int | None, level: float, n_boot: int, seed: int,
           tau_target: float, tau_horizon: int, r_fp_definition: str) -> dict[str, Any]:
    """The global attributes of SKILL.nc."""
    return {
        "grandata_skill": SKILL_VERSION,
        "title": "forecast skill of the slip warnings (Molchan diagrams, operating curves)",
        "Conventions": "CF-1.8",
        "skill_definition": ("alarm at t on iff score[t'] >= T for some t' in [t-H, t-1]; tau over stick "
                             "outputs t >= H outside every slip's closed [start, end]; nu over slips "
                             "starting at s >= H; area skill = 1 - area under nu(tau) with (0,1), (1,0)"),
        "skill_score": "|NME| of the measure and path, as stored (NaN raises no alarm)",
        "skill_renewal": "in-sample (the run's own slips; renewal_loo leaves the forecast gap out); no training seeds",
        "skill_n_slips": int(n_slips),
        "skill_n_outputs": n,
        "skill_period": -1 if per is None else int(per),
        "skill_level": float(level),
        "skill_n_boot": int(n_boot),
        "skill_seed": int(seed),
        "skill_tau_target": float(tau_target),
        "skill_tau_horizon": int(tau_horizon),
        "skill_default_attribution": "leader",
        "skill_default_end_rule": "paper",
        "skill_r_fp_definition": r_fp_definition,
    }


def _horizons(horizons: Sequence[int], period: bool, slips: np.ndarray,
              n: int) -> tuple[list[int], int | None]:
    """The horizons (outputs), with the scene's period added when asked, and that period."""
    hs = [int(h) for h in horizons]
    per = None
    if period and len(slips) >= 2:
        per = slip_period(slips, n)
        if per not in hs and per < n:
            hs.append(per)
    if not hs:
        raise ValueError("horizons: give at least one horizon")
    return hs, per


class _MeasureSkill:
    """The arrays of the measures' skill, filled one (measure, path) at a time."""

    def __init__(self, ea: EventAnalysis, measures: list[str], paths: list[str],
                 hs: list[int], n_tau: int) -> None:
        self.ea, self.hs = ea, hs
        M, P, Hn = len(measures), len(paths), len(hs)
        self.area = np.full((M, P, Hn, 3), np.nan)
        self.nu_grid = np.full((M, P, Hn, n_tau), np.nan)
        K = max(ea.scans[k].thresholds.size for k in ea.keys)
        A, E = len(ATTRIBUTIONS), len(END_RULES)
        self.Te = np.full((M, P, K), np.nan)
        self.count = np.full((M, P, E, K), -1, np.int64)
        self.alarm = np.full((M, P, K), np.nan)
        self.curves = {c: np.full((M, P, A, E, K), np.nan) for c in _CURVE_VARS}
        n_op = len(OPERATING_POINTS)
        self.pt_idx = np.full((M, P, A, E, n_op), -1, np.int64)
        self.pts = {c: np.full((M, P, A, E, n_op), np.nan) for c in ("T_e", "tau", *_CURVE_VARS)}
        self.Te_c = np.full((M, P), np.nan)
        self.samples: dict[tuple, Any] = {}

    def areas(self, i: int, j: int, score: np.ndarray, slips: np.ndarray,
              tau_grid: np.ndarray, boot_opts: dict[str, Any]) -> None:
        """Area skill (with its CI) and Molchan curve of one score at every horizon."""
        for h_i, h in enumerate(self.hs):
            w, (a, lo, hi), smp = _area(score, slips, h, boot_opts["n_boot"],
                                        boot_opts["level"], boot_opts["seed"])
            self.area[i, j, h_i] = (a, lo, hi)
            self.samples[(i, j, h_i)] = smp
            if w is not None:
                self.nu_grid[i, j, h_i] = nu_on_tau_grid(molchan_of(w), tau_grid)

    def curves_of(self, i: int, j: int, k: tuple[str, str], score: np.ndarray, slips: np.ndarray,
                  slips_t: Any, tau_horizon: int, targets: dict[str, Any]) -> None:
        """The T_e scan of key ``k``: alarm fraction, operating curves, matched points."""
        sc = self.ea.scans[k]
        kk = sc.thresholds.size
        self.Te[i, j, :kk] = sc.thresholds
        self.Te_c[i, j] = self.ea.Te_c[k]
        k_c = int(np.searchsorted(sc.thresholds, self.ea.Te_c[k]))
        k_c = min(k_c, kk - 1)
        alarm = self.alarm
        try:
            w = alarm_windows(score, slips, tau_horizon)
            ms = np.sort(w.m_stick)
            alarm[i, j, :kk] = (ms.size - np.searchsorted(ms, sc.thresholds, side="left")) / ms.size
        except ValueError:
            pass
        for e_i, rule in enumerate(END_RULES):
            for a_i, attr in enumerate(ATTRIBUTIONS):
                cv = operating_curves(sc, slips_t, attribution=attr, end_rule=rule)
                self.count[i, j, e_i, :kk] = cv["count"].to_numpy()
                for c in _CURVE_VARS:
                    self.curves[c][i, j, a_i, e_i, :kk] = cv[c].to_numpy()
                idx = matched_points(cv, k_c, alarm[i, j, :kk], **targets)
                self.pt_idx[i, j, a_i, e_i] = idx
                ok = idx >= 0
                pts = self.pts
                pts["T_e"][i, j, a_i, e_i, ok] = sc.thresholds[idx[ok]]
                pts["tau"][i, j, a_i, e_i, ok] = alarm[i, j, idx[ok]]
                for c in _CURVE_VARS:
                    pts[c][i, j, a_i, e_i, ok] = cv[c].to_numpy()[idx[ok]]


def _null_skill(ds: xr.Dataset, n: int, slips: np.ndarray, hs: list[int],
                tau_grid: np.ndarray, boot_opts: dict[str, Any]
                ) -> tuple[np.ndarray, np.ndarray, dict[tuple, Any]]:
    """Area skill and Molchan curve of the reference scores (:data:`NULLS`)."""
    Hn, n_boot, level, seed = len(hs), boot_opts["n_boot"], boot_opts["level"], boot_opts["seed"]
    null_area = np.full((len(NULLS), Hn, 3), np.nan)
    null_nu = np.full((len(NULLS), Hn, tau_grid.size), np.nan)
    null_samples: dict[tuple, Any] = {}
    for h_i, h in enumerate(hs):
        for s_i, name in enumerate(NULLS):
            if name in ("renewal", "renewal_loo"):
                if len(slips) < (2 if name == "renewal" else 3):
                    continue
                score = renewal_score(n, slips, h, leave_one_out=name == "renewal_loo")
            elif name == "abs_v_x":
                if "v_x" not in ds:
                    continue
                score = np.abs(np.asarray(ds["v_x"].values, float))
            else:
                score = random_score(n, seed)
            w, res, smp = _area(score, slips, h, n_boot, level, seed)
            null_area[s_i, h_i] = res
            null_samples[(s_i, h_i)] = smp
            if w is not None:
                null_nu[s_i, h_i] = nu_on_tau_grid(molchan_of(w), tau_grid)
    return null_area, null_nu, null_samples


def _paired_delta(samples: dict[tuple, Any], null_samples: dict[tuple, Any], area: np.ndarray,
                  null_area: np.ndarray, level: float) -> np.ndarray:
    """Paired differences measure - reference (same cycles, same seed: same multiplicities)."""
    delta = np.full((*area.shape[:3], len(NULLS), 3), np.nan)
    q = [(1 - level) / 2, (1 + level) / 2]
    for (i, j, h_i), smp in samples.items():
        for s_i in range(len(NULLS)):
            ref = null_samples.get((s_i, h_i))
            if smp is None or ref is None:
                continue
            d = smp - ref
            d = d[np.isfinite(d)]
            delta[i, j, h_i, s_i] = (area[i, j, h_i, 0] - null_area[s_i, h_i, 0], *np.quantile(d, q))
    return delta


def _coords(measures: list[str], paths: list[str], hs: list[int], per: int | None,
            tau_grid: np.ndarray, K: int, r_fp_definition: str, r_fp_target: float,
            r_tp_target: float, tau_target: float, tau_horizon: int) -> dict[str, xr.Variable]:
    """The coordinates of SKILL.nc."""
    return {
        "measure": _var(("measure",), np.array(measures, dtype=object), "measure (NME of its model)"),
        "path": _var(("path",), np.array(paths, dtype=object), "model path: dlm (discount filter), uc (statsmodels)"),
        "horizon": _var(("horizon",), np.array(hs, np.int64), "alarm horizon H: outputs an alarm stays on",
                        comment="the last one is the scene's stick-slip period" if per is not None and per == hs[-1] else ""),
        "score": _var(("score",), np.array(NULLS, dtype=object), "reference score",
                      comment="renewal: in-sample empirical hazard of a slip start within H vs outputs since "
                              "the previous slip's end; renewal_loo: the same, each gap forecast by the "
                              "hazard of the other gaps; abs_v_x: |v_x|; random: iid uniform"),
        "tau": _var(("tau",), tau_grid, "fraction of stick outputs with the alarm on"),
        "te_index": _var(("te_index",), np.arange(K, dtype=np.int64), "index along the T_e scan"),
        "attribution": _var(("attribution",), np.array(ATTRIBUTIONS, dtype=object), "how an event credits slips",
                            comment="leader: only its first slip; paper: every slip it overlaps"),
        "end_rule": _var(("end_rule",), np.array(END_RULES, dtype=object), "end of an online event",
                         comment="paper: t_1 (m + 1 samples below T_e); authors: last exceedance + 1"),
        "operating_point": _var(("operating_point",), np.array(OPERATING_POINTS, dtype=object), "operating point",
                                comment=f"Te_c: count peak; r_fp_0.5: smallest T_e with r_fp ({r_fp_definition}) <= {r_fp_target}; "
                                        f"r_tp_0.95: largest T_e with r_tp >= {r_tp_target}; tau: smallest T_e with "
                                        f"alarm_fraction <= {tau_target} (H = {tau_horizon})"),
    }


def _area_vars(out: xr.Dataset, sk: _MeasureSkill, null_area: np.ndarray, null_nu: np.ndarray,
               delta: np.ndarray, boot: str) -> None:
    """The area skills (measures and references), their CIs and the Molchan curves."""
    area, nu_grid = sk.area, sk.nu_grid
    mph = ("measure", "path", "horizon")
    out["area_skill"] = _var(mph, area[..., 0], "area skill of |NME| (1 - area under the Molchan curve)",
                             method="grandata.skill.area_skill of grandata.skill.molchan(|nme|, slips, H)")
    out["area_skill_low"] = _var(mph, area[..., 1], "lower end of the area skill's confidence interval", method=boot)
    out["area_skill_high"] = _var(mph, area[..., 2], "upper end of the area skill's confidence interval", method=boot)
    out["molchan_nu"] = _var((*mph, "tau"), nu_grid, "miss rate nu of |NME| at the alarm fraction tau")
    sh = ("score", "horizon")
    out["null_area_skill"] = _var(sh, null_area[..., 0], "area skill of the reference score")
    out["null_area_skill_low"] = _var(sh, null_area[..., 1], "lower end of its confidence interval", method=boot)
    out["null_area_skill_high"] = _var(sh, null_area[..., 2], "upper end of its confidence interval", method=boot)
    dd = (*mph, "score")
    out["area_skill_minus_null"] = _var(dd, delta[..., 0], "area skill of |NME| minus that of the reference score")
    out["area_skill_minus_null_low"] = _var(dd, delta[..., 1], "lower end of the paired CI of the difference",
                                            method="paired " + boot)
    out["area_skill_minus_null_high"] = _var(dd, delta[..., 2], "upper end of the paired CI of the difference",
                                             method="paired " + boot)
    out["null_molchan_nu"] = _var((*sh, "tau"), null_nu, "miss rate nu of the reference score at tau")


def _curve_vars(out: xr.Dataset, sk: _MeasureSkill, tau_horizon: int) -> None:
    """The T_e scan, the operating curves and the matched operating points."""
    Te, Te_c, count, alarm, curves, pt_idx, pts = (sk.Te, sk.Te_c, sk.count, sk.alarm, sk.curves,
                                                   sk.pt_idx, sk.pts)
    mp, mpa = ("measure", "path"), ("measure", "path", "attribution", "end_rule")
    out["T_e"] = _var((*mp, "te_index"), Te, "NME threshold T_e of the scan")
    out["Te_c"] = _var(mp, Te_c, "critical threshold T_e^c (count peak)")
    out["count"] = _var(("measure", "path", "end_rule", "te_index"), count, "events detected at T_e", _FillValue=-1)
    out["alarm_fraction"] = _var((*mp, "te_index"), alarm, "Molchan tau of |NME| at threshold T_e",
                                 horizon=tau_horizon)
    for c, (ln, meth) in _CURVE_VARS.items():
        out[c] = _var((*mpa, "te_index"), curves[c], ln, method=meth)
    out["point_te_index"] = _var((*mpa, "operating_point"), pt_idx, "T_e grid index of the operating point",
                                 comment="-1: the curve never reaches the target")
    out["point_T_e"] = _var((*mpa, "operating_point"), pts["T_e"], "T_e at the operating point")
    out["point_tau"] = _var((*mpa, "operating_point"), pts["tau"], "alarm fraction at the operating point",
                            horizon=tau_horizon)
    for c, (ln, meth) in _CURVE_VARS.items():
        out[f"point_{c}"] = _var((*mpa, "operating_point"), pts[c], f"{ln} at the operating point", method=meth)


def check_skill(ds: xr.Dataset, file: str | None = None) -> xr.Dataset:
    """Raise :class:`grandata.schema.SchemaError` unless ``ds`` is a complete SKILL.nc:
    its dims and variables present, CF ``units`` and ``long_name`` on every variable,
    areas and rates in [0, 1], every CI around its estimate."""
    from grandata.schema import SchemaError

    file = file or ds.encoding.get("source")
    if "grandata_skill" not in ds.attrs:
        raise SchemaError("not a skill file (no 'grandata_skill' attribute); grandata skill EVENTS.nc -o SKILL.nc writes one", file=file)
    need = ["area_skill", "area_skill_low", "area_skill_high", "null_area_skill", "molchan_nu",
            "null_molchan_nu", "T_e", "alarm_fraction", *(_CURVE_VARS), "point_T_e"]
    for v in need:
        if v not in ds:
            raise SchemaError("missing variable", file=file, variable=v)
    for d in ("measure", "path", "horizon", "score", "tau", "attribution", "end_rule", "operating_point"):
        if d not in ds.dims:
            raise SchemaError(f"missing dimension {d!r}", file=file)
    for v in ds.variables:
        for a in ("units", "long_name"):
            if a not in ds[v].attrs:
                raise SchemaError(f"no {a!r} attribute", file=file, variable=str(v))
    unit = ["area_skill", "area_skill_low", "area_skill_high", "null_area_skill", "molchan_nu",
            "alarm_fraction", "r_tp", "r_fp", "follower_share", "r_a"]
    for v in unit:
        x = np.asarray(ds[v].values, float)
        if np.any((x < -1e-12) | (x > 1 + 1e-12)):
            raise SchemaError("values outside [0, 1]", file=file, variable=v)
    a, lo, hi = (np.asarray(ds[v].values, float) for v in ("area_skill", "area_skill_low", "area_skill_high"))
    ok = np.isfinite(a)
    if np.any(np.isfinite(lo[ok]) & (lo[ok] > hi[ok])) or np.any(~np.isfinite(lo[ok])):
        raise SchemaError("confidence interval missing or reversed", file=file, variable="area_skill_low")
    return ds


def skill_file(src: Any, dst: Any, *, overwrite: bool = False, tag: Any = None, **kw: Any) -> xr.Dataset:
    """EVENTS.nc -> SKILL.nc (what ``grandata skill`` runs): the input validated as an
    events file (:func:`grandata.io.load_dataset` with ``stage="events"``), the output
    written atomically, never over the input. ``kw`` go to :func:`skill_dataset`."""
    from pathlib import Path

    from grandata.io import load_dataset, write_dataset
    from grandata.io.atomic import output_lock

    src, dst = Path(src), Path(dst)
    if dst.exists() and src.exists() and dst.resolve() == src.resolve():
        raise ValueError(f"{dst}: the output must not be the input file")
    if dst.exists() and not overwrite:
        raise FileExistsError(f"{dst}: exists (use --force to replace it)")
    ds = load_dataset(src, stage="events")
    with output_lock(dst):
        try:
            out = skill_dataset(ds, **kw)
        except ValueError as exc:
            raise ValueError(f"{src}: {exc}") from None
        out.attrs["source"] = str(src)
        check_skill(out, str(dst))
        write_dataset(tag(out) if tag is not None else out, dst, overwrite=overwrite)
    return out
