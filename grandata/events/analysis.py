r"""The paper's event analysis (sec. III): :func:`analyze` runs every step on an NME dataset.

The steps live in their own modules: :mod:`~grandata.events.scan` (threshold scans,
:math:`T_e^c`), :mod:`~grandata.events.matching` (overlaps), :mod:`~grandata.events.rates`
(counts, rates, advance notice), :mod:`~grandata.events.classes` (slip / micro-slip / local
change) and :mod:`~grandata.events.results` (:class:`EventAnalysis` and EVENTS.nc).
Sample indices are in units of the output interval :math:`\delta t`, as in the paper's
figures.
"""
from __future__ import annotations

import warnings
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import numpy as np
import pandas as pd
import xarray as xr

from grandata import naming
from grandata.naming import Key
from grandata.models.paths import get_path
from grandata.regime.offline import offline_slips
from grandata.regime.stick import StickWindows
from grandata.regime.tables import as_series, check_nonneg_int, check_positive

from .classes import classify_events, local_changes, micro_slips
from .matching import first_overlap
from .online import online_events
from .params import PAPER_TE_C, EventParams, grid_for
from .rates import (
    advance_notice,
    advance_ratio,
    detection_rates,
    event_peak,
    max_detection_threshold,
    median_advance_notice,
    nan_stats,
    velocity_at_detection,
)
from .results import EventAnalysis, KeyResults
from .scan import ThresholdScan, scan_thresholds

__all__ = ["analyze", "analyze_file"]


def _resolve_Te_c(
    Te_c: Any, keys: Sequence[Key], scans: Mapping[Key, ThresholdScan]
) -> tuple[dict[Key, float], dict[Key, str]]:
    out: dict[Key, float] = {}
    src: dict[Key, str] = {}
    given = {naming.as_key(k): v for k, v in Te_c.items()} if isinstance(Te_c, Mapping) else {}
    for k in keys:
        measure, path = k
        if isinstance(Te_c, str) and Te_c == "scan":
            out[k], src[k] = scans[k].Te_c, "scan"
        elif isinstance(Te_c, str) and Te_c == "paper":
            if not get_path(path).paper_thresholds:
                raise ValueError(
                    f"Te_c='paper': the paper's thresholds belong to its discount filter; they do not "
                    f"apply to {naming.nme_variable(*k)} ({get_path(path).label} path). Use 'scan' or give a value."
                )
            if measure not in PAPER_TE_C:
                raise ValueError(f"Te_c='paper': the paper gives no T_e^c for measure {measure!r}")
            out[k], src[k] = PAPER_TE_C[measure], "paper"
        elif isinstance(Te_c, Mapping):
            unknown = set(given) - set(keys)
            if unknown:
                raise ValueError(f"Te_c: unknown NME key(s) {sorted(map(naming.label, unknown))} "
                                 f"(analysed: {[naming.label(x) for x in keys]})")
            if k in given:
                out[k], src[k] = check_positive(given[k], f"Te_c[{naming.label(k)!r}]"), "given"
            else:
                out[k], src[k] = scans[k].Te_c, "scan"
        else:
            raise ValueError(f"Te_c: expected 'scan', 'paper' or a mapping key -> threshold, got {Te_c!r}")
    return out, src


def analyze(
    ds: xr.Dataset,
    keys: Iterable[str | Key] | None = None,
    *,
    params: EventParams | None = None,
    T_e: Any = None,
    Te_c: Any = None,
    v_l: float | None = None,
    v_s: float | None = None,
    window: int | None = None,
    m: int | None = None,
    burn_in: int | None = None,
) -> EventAnalysis:
    r"""The paper's whole event analysis of an NME dataset (secs. II.C.1 and III).

    Steps: offline slips from ``v_x`` (sec. II.C.1); for every NME (group
    ``<path>/<measure>``) a threshold scan (counts, :math:`T_e^c`, fig. 7a); aftershock-adjusted counts
    (fig. 7b); :math:`r_{tp}`, :math:`r_{fp}` and adjusted :math:`r_{fp}` (fig. 9);
    events at :math:`T_e^c` with their :math:`T_e^m` (figs. 10-11), wall displacement
    (fig. 11) and class (slip / micro-slip / local change, sec. III.A); advance notice,
    its median and :math:`r_a` (fig. 12); :math:`|v_x|` at detection (fig. 13).

    Parameters
    ----------
    ds
        The NME tree (schema 2.0: the measures at the root, a group ``<path>/<measure>``
        with ``nme`` per model output; :func:`grandata.io.open_nme`), or a flat Dataset
        (1.x names ``nme_M``, ``nme_uc_M``, e.g. :func:`grandata.models.dataset.run_flat`'s
        output; read through :func:`grandata.naming.to_tree`). ``v_x`` gives the offline slips; without
        it (a run without a top wall) there are none, with a warning naming what is left
        out. ``wall_x`` is used for displacements when present.
    keys
        NMEs to analyse, as ``(measure, path)`` pairs or their labels (``"v_x"``,
        ``"uc_w2b0"``); default all of the dataset's.
    T_e
        Threshold grid: None or ``"auto"`` for each key's :func:`threshold_grid` (the
        default, adapted to each NME's scale); an increasing array, or a table
        ``{start, stop, num[, spacing="geom"|"linear"]}`` (geometric by default: the scan
        cares about ratios), for all keys; or a mapping from a key (``"uc_v_x"``) or a path
        (``"dlm"``, ``"uc"``) to any of these (keys not listed use the auto grid). One
        grid for both paths is allowed but rarely right: the statsmodels NME has unit
        variance, the discount-path NME is far below 1 in the stick regime. A warning is
        raised when a key's count peaks at an end of its grid.
    Te_c
        Baseline threshold per key: ``"scan"`` (default: each key's peak, the
        paper's rule), ``"paper"`` (:data:`PAPER_TE_C`, discount path only; raises for the
        statsmodels path) or a mapping key -> value (missing keys use the scan).
        Micro-slips use the ``v_x`` key of the same path, local changes the ``w2b0`` and
        ``f_plr`` keys of the same path, each at its ``Te_c``.
    params
        All of the parameters at once (a scene's ``[events]`` table,
        :class:`grandata.events.EventParams`); the keyword arguments override it, and every
        one left None takes its value from it (default: the paper's, ``EventParams()``).
    v_l, v_s, window
        Offline rule (:func:`grandata.regime.offline_slips`). When ``ds`` holds the stick
        windows of the models stage (:class:`grandata.regime.StickWindows`), the rule must
        be the one that found them (one run, one rule): else a ValueError says so.
    m, burn_in
        Online rule (:func:`grandata.events.online_events`).

    Returns
    -------
    EventAnalysis
    """
    tree = _tree_of(ds)
    root = naming.root(tree)
    p = _resolved_params(root, params, T_e=T_e, Te_c=Te_c, v_l=v_l, v_s=v_s, window=window,
                         m=m, burn_in=burn_in)
    keys = _analysed_keys(tree, p, keys)
    _check_stored_windows(root, p)
    slips, wall_x, abs_vx = _offline_slips(root, p, _nme(tree, keys[0]))
    scans = _scans(tree, keys, p, abs_vx.size)
    Te_c_map, src = _resolve_Te_c(p.Te_c, keys, scans)
    base = _baseline_events(tree, keys, scans, Te_c_map, src, p)
    rates, slip_ta, slip_vx, slip_Te_m = _slip_results(keys, scans, slips, base, abs_vx)
    events = _classified_events(keys, scans, slips, base, Te_c_map, wall_x, p.burn_in)
    params = {**p.offline_rule, "m": p.m, "burn_in": p.burn_in, "Te_c_source": src}
    results = {k: KeyResults(k[0], k[1], scans[k], Te_c_map[k], rates[k], events[k], slip_ta[k],
                             slip_vx[k], slip_Te_m[k], src[k]) for k in keys}
    return EventAnalysis(slips, results, params, tree)


def _tree_of(ds: Any) -> xr.DataTree:
    """The NME tree of ``ds`` (a flat Dataset through :func:`grandata.naming.to_tree`)."""
    if not isinstance(ds, (xr.Dataset, xr.DataTree)):
        raise TypeError(f"ds: expected an NME tree (xarray.DataTree) or Dataset, got {type(ds).__name__}")
    return naming.as_tree(ds)


def _resolved_params(ds: Any, params: EventParams | None, **given: Any) -> EventParams:
    """The analysis' parameters: ``params`` (default the paper's) with the keywords given,
    checked, and a period-based ``m`` / ``window`` resolved on ``ds``'s ``v_x``."""
    if not isinstance(ds, xr.Dataset):
        raise TypeError(f"ds: expected an xarray.Dataset, got {type(ds).__name__}")
    for name in ("m", "burn_in", "window"):
        if given[name] is not None:
            check_nonneg_int(given[name], name)
    p = (params if params is not None else EventParams()).replace(**given)
    if p.needs_period:
        if "v_x" not in ds:
            raise ValueError('m = "period" / window = "periods" need v_x (its stick oscillation)')
        p = p.resolve(ds["v_x"].values)
    return p


def _analysed_keys(tree: xr.DataTree, p: EventParams, keys: Iterable[str | Key] | None) -> list[Key]:
    """The NMEs to analyse (given, the parameters', else every one), each present."""
    all_keys = naming.outputs(tree)
    if keys is None:
        keys = p.keys if p.keys is not None else all_keys
    keys = [naming.as_key(k) for k in keys]
    for k in keys:
        if k not in all_keys:
            raise ValueError(f"ds: missing NME '{naming.group(*k)}/nme' (variable "
                             f"'{naming.nme_variable(*k)}' of 1.x; have NME of "
                             f"{[naming.group(*o) for o in all_keys]})")
    if not keys:
        raise ValueError("ds: no NME (group <path>/<measure> with 'nme'; 1.x: nme_*) to analyse")
    return keys


def _nme(tree: xr.DataTree, k: Key) -> xr.DataArray:
    """The NME series of ``(measure, path)``."""
    return naming.node(tree, k)["nme"]


def _check_stored_windows(ds: xr.Dataset, p: EventParams) -> None:
    """One run, one offline rule: the stick windows the models stage stored must be this rule's."""
    stored = StickWindows.from_dataset(ds)
    if stored is not None and stored.window >= 0 and not stored.same_rule(p.v_l, p.v_s, p.window):
        raise ValueError(
            f"ds: its stick windows (stored by the models stage) were found by the offline rule "
            f"with {stored.rule}, but this analysis asks {p.offline_rule}; one run uses one rule "
            f"for the models, the events and the report: give the models the same [events] table")


def _offline_slips(ds: xr.Dataset, p: EventParams, like: xr.DataArray
                   ) -> tuple[pd.DataFrame, np.ndarray | None, np.ndarray]:
    """The offline slips of v_x (sec. II.C.1; none without v_x), the wall position and |v_x|."""
    if "v_x" in ds:
        v_x = ds["v_x"]
    else:
        # a run without a top wall: no offline slips; everything else is computed
        warnings.warn(
            "no v_x in the dataset (the run has no top wall): no offline slips. Left out: "
            "matching with slips, r_tp, advance notice, |v_x| at detection (empty or NaN); "
            "computed: the online events of every NME, the T_e scans, T_e^c, T_e^m and the "
            "local changes", UserWarning, stacklevel=3)
        v_x = xr.zeros_like(like).rename("v_x")
    slips = offline_slips(v_x, **p.offline_rule)
    wall_x = None
    if "wall_x" in ds:
        wall_x, _, _ = as_series(ds["wall_x"], "wall_x", allow_nan=False)
        slips["displacement"] = wall_x[slips["end"].to_numpy()] - wall_x[slips["start"].to_numpy()]
    abs_vx = np.abs(as_series(v_x, "v_x", allow_nan=False)[0])
    return slips, wall_x, abs_vx


def _scans(tree: xr.DataTree, keys: Sequence[Key], p: EventParams, n: int) -> dict[Key, ThresholdScan]:
    """The threshold scan of every key (a warning when its count peaks at an end of the grid)."""
    scans: dict[Key, ThresholdScan] = {}
    for k in keys:
        nme = _nme(tree, k)
        if nme.size != n:
            raise ValueError(f"{naming.nme_variable(*k)}: length {nme.size} differs from v_x's {n}")
        scans[k] = sc = scan_thresholds(nme, grid_for(p.T_e, naming.label(k)), m=p.m, burn_in=p.burn_in)
        K = sc.thresholds.size
        if K > 2 and sc.k_c in (0, K - 1):
            warnings.warn(
                f"{naming.nme_variable(*k)}: the event count peaks at the {'lowest' if sc.k_c == 0 else 'highest'} threshold "
                f"of the grid (T_e = {sc.Te_c:.4g}); T_e^c probably lies outside it. Use T_e='auto' or a "
                f"grid that covers this NME's scale (the two model paths live on different scales).",
                RuntimeWarning,
                stacklevel=3,
            )
    return scans


def _baseline_events(tree: xr.DataTree, keys: Sequence[Key], scans: Mapping[Key, ThresholdScan],
                     Te_c_map: Mapping[Key, float], src: Mapping[Key, str],
                     p: EventParams) -> dict[Key, pd.DataFrame]:
    """Baseline events per key at its Te_c (the scan's own peak, or a given value)."""
    base: dict[Key, pd.DataFrame] = {}
    for k in keys:
        if src[k] == "scan":
            base[k] = scans[k].critical_events()
        else:
            base[k] = online_events(_nme(tree, k), Te_c_map[k], m=p.m, burn_in=p.burn_in)
    return base


def _slip_results(keys: Sequence[Key], scans: Mapping[Key, ThresholdScan], slips: pd.DataFrame,
                  base: Mapping[Key, pd.DataFrame], abs_vx: np.ndarray
                  ) -> tuple[dict[Key, pd.DataFrame], dict[Key, np.ndarray], dict[Key, np.ndarray],
                             dict[Key, np.ndarray]]:
    """Rates against T_e (figs. 9, 12, 13) and the per-slip arrays (t_a, |v_x|, T_e^m) of every key."""
    rates: dict[Key, pd.DataFrame] = {}
    slip_ta: dict[Key, np.ndarray] = {}
    slip_vx: dict[Key, np.ndarray] = {}
    slip_Te_m: dict[Key, np.ndarray] = {}
    for k in keys:
        sc = scans[k]
        r = detection_rates(sc, slips, base[k])
        ta = advance_notice(sc, slips)
        vx = velocity_at_detection(sc, slips, abs_vx)
        r["ta_median"] = median_advance_notice(ta)
        r["r_a"] = advance_ratio(ta)
        st = nan_stats(vx)
        for name, arr in st.items():
            r[f"vx_{name}"] = arr
        rates[k], slip_ta[k], slip_vx[k] = r, ta, vx
        slip_Te_m[k] = max_detection_threshold(slips, sc)
    return rates, slip_ta, slip_vx, slip_Te_m


def _classified_events(keys: Sequence[Key], scans: Mapping[Key, ThresholdScan], slips: pd.DataFrame,
                       base: Mapping[Key, pd.DataFrame], Te_c_map: Mapping[Key, float],
                       wall_x: np.ndarray | None, burn_in: int) -> dict[Key, pd.DataFrame]:
    """The events at T_e^c of every key with their peak, T_e^m, displacement, slip and class
    (sec. III.A; micro-slips and local changes from the same path's keys)."""
    events: dict[Key, pd.DataFrame] = {}
    for k in keys:
        path = k[1]
        kv, kf, kw = ("v_x", path), ("f_plr", path), ("w2b0", path)
        micro = micro_slips(base[kv], slips) if kv in base else None
        local = local_changes(base[kw], base[kf]) if (kw in base and kf in base) else None
        ev = base[k].copy()
        ev["nme_peak"] = event_peak(scans[k].abs_e, ev, burn_in)
        ev["Te_m"] = max_detection_threshold(ev, scans[k])
        if wall_x is not None:
            ev["displacement"] = wall_x[ev["end"].to_numpy()] - wall_x[ev["start"].to_numpy()]
        ev["slip"] = first_overlap(ev, slips)
        ev["class"] = classify_events(ev, slips, micro, local)
        ev.attrs["T_e"] = Te_c_map[k]
        events[k] = ev
    return events


def analyze_file(src: Any, dst: Any, params: EventParams | None = None, *,
                 overwrite: bool = False, tag: Any = None) -> EventAnalysis:
    """The events stage on files: NME.nc -> EVENTS.nc (what ``grandata events`` runs).

    ``params`` are the analysis' parameters (a scene's ``[events]``); ``tag`` is applied to
    the tree (:meth:`EventAnalysis.to_datatree`, schema 2.0) just before it is written (atomically, never over the input). The input is
    validated in full first (:func:`grandata.io.load_dataset` with ``stage="nme"``): a
    measures file is refused saying that it is one.
    """
    from pathlib import Path

    from grandata.io import load_dataset, write_dataset

    src, dst = Path(src), Path(dst)
    from grandata.io.atomic import same_file

    if same_file(dst, src):  # the same file after resolving links, or a hard link
        raise ValueError(f"{dst}: the output must not be the input file")
    if dst.exists() and not overwrite:
        raise FileExistsError(f"{dst}: exists (use --force to replace it)")
    from grandata.io.atomic import output_lock

    ds = load_dataset(src, stage="nme")  # validated in full: an NME file (or an events file)
    with output_lock(dst):
        result = analyze(ds, params=params)
        out = result.to_datatree(ds)
        write_dataset(tag(out) if tag is not None else out, dst, overwrite=overwrite)
    return result
