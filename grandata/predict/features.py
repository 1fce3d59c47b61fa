"""Causal features per output (issue 24): everything a warning may read at output t.

Every feature at output ``t`` is a function of the outputs ``0..t`` only (the past and the
present), so the same numbers can be computed live. :func:`feature_frame` builds them from
the series of a run folder (``events.nc``: the measures, the NMEs and the offline slips):

``log_abs_nme_<key>``
    :math:`\\log_{10}|NME_t|` of each NME key (``v_x``, ``f_plr``, ``w2b0``: the discount
    filter's path; the forward filter's one-step error at t uses the data up to t);
``log_max_nme_<key>``
    :math:`\\log_{10}\\max_{t-W_m < t' \\le t}|NME_{t'}|`, the recent maximum (``W_m = 50``);
``f_bc``
    the measure itself;
``log_var_<m>``, ``kurt_<m>``, ``acf1_<m>``
    rolling variance (log10), excess kurtosis and lag-1 autocorrelation of each measure
    over the trailing ``W_s = 100`` outputs (Rouet-Leduc et al. 2017);
``age``
    outputs since the end of the last slip *known* at t. The offline end rule reads the
    next ``window`` outputs (:func:`grandata.regime.offline_slips`), so a slip ending at
    e is known from ``e + window`` on; before the first known slip the age counts from the
    series start (a lower bound);
``hazard_<H>``
    the renewal hazard of a slip start within H at that age (a table estimated from the
    *training* runs' gaps, :func:`hazard_table`; added by the model, not here);
``spring_force``
    :math:`k_s(x_a(t) - x_w(t))`, anchor :math:`x_a = x_{a,0} + v_s t` from the run's
    attributes ``spring_anchor0``, ``v_spring``, ``k_spring`` and the measure ``wall_x``.

A NaN stays NaN (an NME in its burn-in, a window not yet full): the models impute it
(:mod:`grandata.predict.fused`). The label of output t is "a slip starts in (t, t + H]",
the outputs an alarm raised at t covers in :mod:`grandata.skill.molchan`.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import xarray as xr

from grandata import naming

__all__ = ["FeatureSpec", "RunData", "load_run", "run_data", "feature_frame", "known_age", "labels",
           "time_to_next", "hazard_table", "hazard_at"]

MEASURES = ("v_x", "f_plr", "w2b0", "f_bc")
NME_KEYS = ("v_x", "f_plr", "w2b0")
TINY = 1e-300
TINY_VAR = 1e-30  # floor of a rolling variance (a constant window: f_bc between contacts)


@dataclass(frozen=True)
class FeatureSpec:
    """Windows of the features (outputs)."""

    max_window: int = 50
    stat_window: int = 100
    nme_keys: tuple[str, ...] = NME_KEYS
    measures: tuple[str, ...] = MEASURES

    def to_dict(self) -> dict[str, Any]:
        return {"max_window": self.max_window, "stat_window": self.stat_window,
                "nme_keys": list(self.nme_keys), "measures": list(self.measures)}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> FeatureSpec:
        return cls(int(d["max_window"]), int(d["stat_window"]), tuple(d["nme_keys"]),
                   tuple(d["measures"]))


@dataclass
class RunData:
    """The series of one run folder that the features and the labels read."""

    path: Path
    measures: dict[str, np.ndarray]
    nme: dict[str, np.ndarray]          # every NME key of the file (dlm and uc paths)
    slips: np.ndarray                   # (n_slips, 2) closed [start, end]
    end_window: int                     # outputs the end rule reads after an end
    time: np.ndarray
    spring: np.ndarray | None           # spring force, None if the file lacks what gives it
    w2b0_events: pd.DataFrame | None = None
    f_plr_events: pd.DataFrame | None = None

    @property
    def n(self) -> int:
        return int(self.time.size)


def _events_table(tree: xr.DataTree, measure: str) -> pd.DataFrame | None:
    """The events at T_e^c of ``measure`` on the discount path (None if not analysed)."""
    k = (measure, naming.DEFAULT_PATH)
    if k not in naming.outputs(tree) or "event_start" not in naming.node(tree, k).ds:
        return None
    g = naming.node(tree, k)
    return pd.DataFrame({"start": g["event_start"].values.astype(np.int64),
                         "end": g["event_end"].values.astype(np.int64)})


def load_run(run_dir: str | Path) -> RunData:
    """Read ``events.nc`` of a run folder (or the file itself).

    Raises ValueError naming the file and the variable when something is missing.
    """
    p = Path(run_dir)
    f = p / "events.nc" if p.is_dir() else p
    if not f.exists():
        raise ValueError(f"{f}: no such events file (run the pipeline's events stage first)")
    from grandata.io import load_dataset  # time as stored (tau_c), not its CF datetime reading

    try:
        tree = naming.as_tree(load_dataset(f))  # schema 2.0; a 1.x file read as one
    except (OSError, ValueError) as exc:
        raise ValueError(f"{f}: not a readable netCDF file ({exc})") from None
    return run_data(tree, f)


def run_data(tree: xr.DataTree | xr.Dataset, source: str | Path = "events") -> RunData:
    """The series the features and labels read, from an events tree already in memory
    (what :func:`load_run` reads from a file; the report passes the tree it holds).

    Parameters
    ----------
    tree
        EVENTS.nc as a tree (schema 2.0; a 1.x Dataset is read as one).
    source
        The name errors give the data by (its file).

    Raises
    ------
    ValueError
        Naming ``source`` and the variable that is missing.
    """
    f = Path(source)
    tree = naming.as_tree(tree)
    ds = naming.root(tree)
    for v in (*MEASURES, "slip_start", "slip_end"):
        if v not in ds:
            raise ValueError(f"{f}: variable {v!r} missing")
    meas = {m: ds[m].values.astype(float) for m in MEASURES}
    nme = {naming.label(k): naming.node(tree, k)["nme"].values.astype(float)
           for k in naming.outputs(tree)}
    for k in NME_KEYS:
        if k not in nme:
            raise ValueError(f"{f}: NME '{naming.group(*naming.as_key(k))}/nme' missing")
    slips = np.stack([ds.slip_start.values, ds.slip_end.values], axis=1).astype(np.int64)
    t = ds["time"].values.astype(float)
    spring = None
    a = ds.attrs
    if "wall_x" in ds and all(k in a for k in ("spring_anchor0", "v_spring", "k_spring")):
        anchor = float(a["spring_anchor0"]) + float(a["v_spring"]) * t
        spring = float(a["k_spring"]) * (anchor - ds["wall_x"].values.astype(float))
    win = int(a.get("events_window", 50))
    return RunData(f, meas, nme, slips, win, t, spring, _events_table(tree, "w2b0"),
                   _events_table(tree, "f_plr"))


def known_age(n: int, slips: np.ndarray, end_window: int) -> np.ndarray:
    """Outputs since the end of the last slip known at t (known from ``end + end_window``
    on); before the first known slip, outputs since the series start."""
    t = np.arange(n)
    if not slips.size:  # no slip (a short run): every age counts from the series start
        return t.astype(float)
    ends = np.sort(slips[:, 1])
    known = ends + int(end_window)
    k = np.searchsorted(known, t, side="right") - 1
    return np.where(k >= 0, t - ends[np.maximum(k, 0)], t).astype(float)


def labels(n: int, slips: np.ndarray, horizon: int) -> np.ndarray:
    """1 where a slip starts in (t, t + H], else 0 (int8)."""
    starts = np.sort(slips[:, 0]) if slips.size else np.zeros(0, np.int64)
    t = np.arange(n)
    i = np.searchsorted(starts, t, side="right")  # first start > t
    nxt = np.where(i < starts.size, starts[np.minimum(i, max(starts.size - 1, 0))], np.iinfo(np.int64).max) \
        if starts.size else np.full(n, np.iinfo(np.int64).max)
    return (nxt - t <= int(horizon)).astype(np.int8)


def time_to_next(n: int, slips: np.ndarray) -> np.ndarray:
    """Outputs until the next slip start after t (NaN after the last start: censored)."""
    starts = np.sort(slips[:, 0]) if slips.size else np.zeros(0, np.int64)
    t = np.arange(n)
    i = np.searchsorted(starts, t, side="right")
    out = np.full(n, np.nan)
    ok = i < starts.size
    out[ok] = starts[i[ok]] - t[ok]
    return out


def hazard_table(gaps: np.ndarray, horizon: int) -> np.ndarray:
    """``h[u]`` = #{g : u < g <= u + H} / #{g : g > u} over the training gaps (NaN where
    no gap is at risk); the same hazard as :func:`grandata.skill.renewal_score`."""
    g = np.asarray(gaps, dtype=np.int64)
    if g.size == 0:
        raise ValueError("gaps: the renewal hazard needs at least one gap between slips")
    H = int(horizon)
    size = int(g.max()) + H + 2
    cnt = np.bincount(g, minlength=size + H + 2).astype(float)
    cum = np.concatenate([[0.0], np.cumsum(cnt)])
    u = np.arange(size)
    ev = cum[u + H + 1] - cum[u + 1]
    risk = g.size - cum[u + 1]
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(risk > 0, ev / np.where(risk > 0, risk, 1.0), np.nan)


def hazard_at(table: np.ndarray, age: np.ndarray) -> np.ndarray:
    """The hazard table read at (whole) ages; 0 beyond the longest training gap (no gap at
    risk there: an age longer than every training gap), NaN for a NaN age."""
    a = np.asarray(age, dtype=float)
    out = np.full(a.shape, np.nan)
    ok = np.isfinite(a)
    ai = a[ok].astype(np.int64)
    tab = np.where(np.isfinite(table), table, 0.0)
    out[ok] = np.where(ai < tab.size, tab[np.minimum(ai, tab.size - 1)], 0.0)
    return out


def _rolling_acf1(x: pd.Series, w: int) -> pd.Series:
    return x.rolling(w, min_periods=w).corr(x.shift(1))


def feature_frame(run: RunData, spec: FeatureSpec = FeatureSpec()) -> pd.DataFrame:
    """The causal features of every output of a run (one row per output, NaN where a
    window is not full or an NME is undefined)."""
    cols: dict[str, np.ndarray] = {}
    for k in spec.nme_keys:
        if k not in run.nme:
            raise ValueError(f"{run.path}: variable 'nme_{k}' missing")
        a = np.abs(run.nme[k])
        cols[f"log_abs_nme_{k}"] = np.log10(a + TINY)
        mx = pd.Series(a).rolling(spec.max_window, min_periods=1).max().to_numpy()
        cols[f"log_max_nme_{k}"] = np.log10(mx + TINY)
    cols["f_bc"] = run.measures["f_bc"].copy()
    w = spec.stat_window
    for m in spec.measures:
        s = pd.Series(run.measures[m])
        r = s.rolling(w, min_periods=w)
        cols[f"log_var_{m}"] = np.log10(np.maximum(r.var().to_numpy(), 0.0) + TINY_VAR)
        cols[f"kurt_{m}"] = r.kurt().to_numpy()
        cols[f"acf1_{m}"] = _rolling_acf1(s, w).to_numpy()
    cols["age"] = known_age(run.n, run.slips, run.end_window)
    if run.spring is not None:
        cols["spring_force"] = run.spring.copy()
    df = pd.DataFrame(cols)
    return df.replace([np.inf, -np.inf], np.nan)
