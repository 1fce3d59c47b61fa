"""The result of the event analysis: :class:`EventAnalysis`, its tables and its netCDF form.

The results are keyed by ``(measure, path)``; EVENTS.nc (schema 2.0) gives each pair a group
``<path>/<measure>`` (see :mod:`grandata.naming`). :meth:`EventAnalysis.sel` selects by label
(``an.sel(path="uc", measure="w2b0")``), :meth:`EventAnalysis.to_datatree` writes the tree
and :meth:`EventAnalysis.from_datatree` reads a file back (schema 1.x too).
"""
from __future__ import annotations

from dataclasses import dataclass
from collections.abc import Mapping
from typing import Any

import numpy as np
import pandas as pd
import xarray as xr

from grandata import naming
from grandata import units as _units
from grandata.naming import Key, Path
from grandata.regime.tables import make_table

from .classes import CLASSES
from .matching import cross_detection, overlaps
from .scan import ThresholdScan

__all__ = ["EventAnalysis", "KeyResults", "ByKey", "strip_events"]


class ByKey(dict):
    """A dict keyed by ``(measure, path)`` that also finds a key by its label
    (``d["uc_v_x"] is d["v_x", "uc"]``), as 1.x code and notebooks wrote it."""

    def __getitem__(self, k: Any) -> Any:
        return super().__getitem__(naming.as_key(k) if isinstance(k, str) else k)

    def __contains__(self, k: object) -> bool:
        return super().__contains__(naming.as_key(k) if isinstance(k, str) else k)

    def get(self, k: Any, default: Any = None) -> Any:
        return self[k] if k in self else default


@dataclass(frozen=True, eq=False)
class KeyResults:
    """The analysis of one NME (one measure on one model path): see :meth:`EventAnalysis.sel`.

    Attributes: ``measure``, ``path``, the ``scan``, ``Te_c`` (and ``Te_c_source``:
    ``"scan"``, ``"paper"``, ``"given"`` or ``"file"``), the ``rates`` against T_e, the
    ``events`` at T_e^c and the per-slip arrays ``slip_ta``, ``slip_vx``, ``slip_Te_m``;
    :attr:`key` is ``(measure, path)``.
    """

    measure: str
    path: Path
    scan: ThresholdScan
    Te_c: float
    rates: pd.DataFrame
    events: pd.DataFrame
    slip_ta: np.ndarray
    slip_vx: np.ndarray
    slip_Te_m: np.ndarray
    Te_c_source: str = "scan"

    @property
    def key(self) -> Key:
        """``(measure, path)``."""
        return (self.measure, self.path)


def _per_key(attr: str, doc: str) -> property:
    """A read-only view of one attribute of every :class:`KeyResults` of an analysis, as a
    :class:`ByKey` dict."""
    def get(self: EventAnalysis) -> ByKey:
        return ByKey({k: getattr(r, attr) for k, r in self.results.items()})

    return property(get, doc=doc)


@dataclass(eq=False, repr=False)
class EventAnalysis:
    """Everything :func:`analyze` computes, as tidy tables; :meth:`to_datatree` for netCDF.

    One :class:`KeyResults` per analysed NME, keyed by ``(measure, path)``
    (:attr:`results`; :meth:`sel` by label). The views :attr:`scans`, :attr:`Te_c`,
    :attr:`rates`, :attr:`events`, :attr:`slip_ta`, :attr:`slip_vx`, :attr:`slip_Te_m`
    give one attribute of every key, keyed the same way (a key's label, ``"uc_v_x"``, finds
    it too).

    Attributes
    ----------
    slips
        Offline slips (with ``displacement`` when ``wall_x`` was available).
    results
        Per ``(measure, path)``: its :class:`KeyResults` (scan; T_e^c, the threshold
        defining that key's baseline events and classes, found by the scan unless given;
        rates, a table indexed by threshold with ``count``, ``count_adj``, ``r_tp``,
        ``r_fp``, ``r_fp_adj``, ``ta_median``, ``r_a``, ``vx_median``, ``vx_std``,
        ``vx_q25``, ``vx_q75``; events at ``Te_c`` with ``nme_peak``, ``Te_m``,
        ``displacement``, ``slip`` (row of the first matching slip, -1 if none) and
        ``class``; arrays (n_slips, K) of advance notice and |v_x| at detection; T_e^m of
        each slip).
    params
        Parameters of the analysis (``Te_c_source`` per key).
    source
        The dataset analysed (None when rebuilt without it).
    """

    slips: pd.DataFrame
    results: dict[Key, KeyResults]
    params: dict[str, Any]
    source: xr.Dataset | None = None

    def __repr__(self) -> str:
        parts = [f"{naming.label(k)}: T_e^c={r.Te_c:.4g}, {len(r.events)} events"
                 for k, r in self.results.items()]
        return f"EventAnalysis({len(self.slips)} offline slips; " + "; ".join(parts) + ")"

    @property
    def keys(self) -> list[Key]:
        """Analysed NMEs, as ``(measure, path)`` pairs."""
        return list(self.results)

    # one attribute of every key's KeyResults, keyed the same way (the 1.x dicts' names)
    scans = _per_key("scan", "Per key: the threshold scan.")
    Te_c = _per_key("Te_c", "Per key: T_e^c.")
    rates = _per_key("rates", "Per key: the rates against T_e.")
    events = _per_key("events", "Per key: the events at T_e^c.")
    slip_ta = _per_key("slip_ta", "Per key: the advance notice of each slip at each threshold.")
    slip_vx = _per_key("slip_vx", "Per key: |v_x| at the detection of each slip at each threshold.")
    slip_Te_m = _per_key("slip_Te_m", "Per key: T_e^m of each slip.")

    def sel(self, measure: str, path: Path = naming.DEFAULT_PATH) -> KeyResults:
        """Everything about one measure on one model path, selected by label.

        ``an.sel(measure="w2b0", path="uc")`` gives the scan, :math:`T_e^c`, the rates, the
        events at :math:`T_e^c` and the per-slip arrays of that NME (a KeyError names the
        keys analysed if it is not one of them).
        """
        return self.results[self.key(measure, path)]

    def key(self, measure: str, path: Path = naming.DEFAULT_PATH) -> Key:
        """``(measure, path)``, checking it was analysed (KeyError naming those that were)."""
        k = (measure, path)
        if k not in self.results:
            raise KeyError(f"no NME for measure {measure!r} on path {path!r} (have: "
                           f"{[naming.label(x) for x in self.keys]})")
        return k

    def cross_detection(self, path: Path = naming.DEFAULT_PATH) -> pd.DataFrame:
        """:func:`cross_detection` between the measures of one path, each at its ``Te_c``."""
        return cross_detection({m: r.events for (m, p), r in self.results.items() if p == path})

    def summary(self) -> pd.DataFrame:
        """Headline numbers per key (indexed by its label, ``"uc_v_x"``, with its ``measure``
        and ``path``): T_e^c, events at T_e^c, r_tp, r_fp, r_fp_adj, median t_a and r_a at
        T_e^c, and the share of its events detected by no other measure of the same path."""
        rows = []
        for (measure, path), kr in self.results.items():
            r = kr.rates
            kc = int(np.searchsorted(kr.scan.thresholds, kr.Te_c))
            kc = min(kc, len(r) - 1)
            others = [o for (m, p), o in self.results.items() if p == path and m != measure]
            ev = kr.events
            only = np.ones(len(ev), bool)
            for o in others:
                only &= ~overlaps(ev, o.events)
            rows.append(
                {
                    "key": naming.key(measure, path),
                    "measure": measure,
                    "path": path,
                    "Te_c": kr.Te_c,
                    "n_events": len(ev),
                    "n_slips": len(self.slips),
                    "r_tp": r["r_tp"].iloc[kc],
                    "r_fp": r["r_fp"].iloc[kc],
                    "r_fp_adj": r["r_fp_adj"].iloc[kc],
                    "ta_median": r["ta_median"].iloc[kc],
                    "r_a": r["r_a"].iloc[kc],
                    "only_this_measure": float(only.mean()) if len(ev) and others else np.nan,
                }
            )
        return pd.DataFrame(rows).set_index("key")

    # ---------------------------------------------------------------- netCDF round trip
    def to_datatree(self, base: Any = None) -> xr.DataTree:
        """The analysis as the EVENTS.nc tree (schema 2.0), on ``base`` (the NME tree, or a
        flat NME Dataset, read through :func:`grandata.naming.as_tree`).

        Layout (every variable has ``units`` and ``long_name``):

        * root: ``base``'s root (measures, ``time``, stick windows), the offline slips (dim
          ``event_slip``: ``slip_start``, ``slip_end``, ``slip_trigger``, ``slip_t_start``,
          ``slip_t_end``, ``slip_complete``, ``slip_start_clipped``, ``slip_displacement``)
          and the parameters (attributes ``events_v_l``, ``events_v_s``, ``events_window``,
          ``events_m``, ``events_burn_in``), tagged ``grandata-events 2.0``;
        * one group ``<path>/<measure>`` per analysed key (attributes ``measure``,
          ``path``): its NME outputs (``nme``, ``f``, ``q`` ...), dim ``Te`` (coordinate:
          the scan's thresholds) ``count``, ``count_adj``, ``r_tp``, ``r_fp``,
          ``r_fp_adj``, ``ta_median``, ``r_a``, ``vx_median``, ``vx_std``, ``vx_q25``,
          ``vx_q75``; scalar ``Te_c``; dims (``event_slip``, ``Te``) ``slip_ta``,
          ``slip_vx``; dim ``event_slip`` ``slip_Te_m``; dim ``event`` (events at
          ``Te_c``) ``event_start``, ``_end``, ``_t_start``, ``_t_end``, ``_complete``,
          ``_nme_peak``, ``_Te_m``, ``_displacement``, ``_slip_index``, ``_class`` (int8
          flags, CF ``flag_meanings``); dim ``event_scan`` (all events of the scan)
          ``scan_Te_index``, ``scan_start``, ``scan_end``, ``scan_complete``.

        The 1.x names were these with the key in front (``uc_v_x_r_tp``) on dims
        ``Te_<key>`` ...; ``<key>_event_slip`` is ``event_slip_index`` (``event_slip`` is
        the dim of the slips).
        """
        tree = strip_events(naming.as_tree(base) if base is not None else xr.DataTree())
        rootds = naming.root(tree)
        tu = _units.unit_of(rootds["time"]) if "time" in rootds.coords else None
        tu = tu or "1"
        p = self.params
        method_off = (
            f"offline rule of paper sec. II.C.1 on |v_x|: v_l={p['v_l']}, v_s={p['v_s']}, window={p['window']}"
        )
        _add_slips(rootds, self.slips, method_off, tu)
        rootds.attrs.update({"events_v_l": p["v_l"], "events_v_s": p["v_s"], "events_window": p["window"],
                             "events_m": p["m"], "events_burn_in": p["burn_in"],
                             "grandata_schema": naming.EVENTS_SCHEMA})
        nodes = {"/": rootds}
        for n in tree.subtree:
            if n is not tree and n.has_data:
                nodes[n.relative_to(tree)] = n.to_dataset(inherit=False)
        for (measure, path), kr in self.results.items():
            sc, where = kr.scan, naming.group(measure, path)
            g = nodes.get(where, xr.Dataset(attrs={"measure": measure, "path": path}))
            g = g.assign_coords(Te=xr.Variable(("Te",), sc.thresholds, {
                "units": "1", "long_name": f"NME threshold T_e of group {where}"}))
            common = {"m": sc.m, "burn_in": sc.burn_in}
            _add_rates(g, kr, common)
            _add_events(g, kr.events, tu, common)
            _add_scan(g, sc)
            nodes[where] = g
        out = xr.DataTree.from_dict(nodes)
        return out

    @classmethod
    def from_dataset(cls, ds: Any) -> EventAnalysis:
        """Rebuild the analysis from EVENTS.nc: a 2.0 tree, or a flat 1.x Dataset (read
        through :func:`grandata.naming.to_tree`); see :meth:`from_datatree`."""
        return cls.from_datatree(ds)

    @classmethod
    def from_datatree(cls, tree: Any) -> EventAnalysis:
        """Rebuild the analysis from the tree :meth:`to_datatree` writes (EVENTS.nc).

        A flat 1.x Dataset is read through :func:`grandata.naming.to_tree`. The scans are
        rebuilt from the stored events and the NME series, so figures and tables can be
        made from the file alone.
        """
        from grandata.schema import SchemaError

        src = tree.encoding.get("source")
        tree = naming.as_tree(tree)
        if "slip_start" not in tree.ds or "events_v_l" not in tree.attrs:
            raise SchemaError("not an events file (no 'slip_start' variable / 'events_v_l' "
                              "attribute at its root); grandata events NME.nc -o EVENTS.nc writes one",
                              file=src or "ds")
        try:
            _check_tables(tree)
            return cls._read(tree)
        except (KeyError, ValueError, IndexError, TypeError) as exc:
            if isinstance(exc, SchemaError):
                raise
            what = (f"missing variable or attribute {exc.args[0]!r}" if isinstance(exc, KeyError)
                    else " ".join(str(exc).split()))
            raise SchemaError(f"not a complete events file: {what}", file=src or "ds") from None

    @classmethod
    def _read(cls, tree: xr.DataTree) -> EventAnalysis:
        ds = naming.root(tree)
        time = ds["time"].values if "time" in ds.coords else None
        sl = make_table(ds["slip_start"].values, ds["slip_end"].values, time, extra={
            "trigger": ds["slip_trigger"].values.astype(np.int64),
            "start_clipped": ds["slip_start_clipped"].values.astype(bool),
            "complete": ds["slip_complete"].values.astype(bool),
        })
        if "slip_displacement" in ds:
            sl["displacement"] = ds["slip_displacement"].values
        a = ds.attrs
        params = {"v_l": float(a["events_v_l"]), "v_s": float(a["events_v_s"]), "window": int(a["events_window"]),
                  "m": int(a["events_m"]), "burn_in": int(a["events_burn_in"]), "Te_c_source": {}}
        results: dict[Key, KeyResults] = {}
        for k in naming.analysed(tree):
            g = naming.node(tree, k).to_dataset(inherit=False)
            results[k] = _read_key(g, k, time, ds.sizes.get("time", 0), params)
            params["Te_c_source"][k] = "file"
        return cls(sl, results, params, tree)

def _add_rates(g: xr.Dataset, kr: KeyResults, common: Mapping[str, Any]) -> None:
    """A key's rates against T_e (dim ``Te``), its T_e^c and its per-slip arrays, into its group."""
    te = "Te"
    var = _var
    r = kr.rates
    specs = [
        ("count", "1", "number of events detected at T_e", "online detector of paper sec. III.A"),
        ("count_adj", "1", "aftershock-adjusted number of events", "events inside one T_e^c event counted once (sec. III.A); NaN for T_e < T_e^c"),
        ("r_tp", "1", "true positive rate r_tp", "slips matched by an event / all slips (sec. III.B)"),
        ("r_fp", "1", "false positive rate r_fp", "events matching no slip / all events (sec. III.B)"),
        ("r_fp_adj", "1", "aftershock-adjusted false positive rate", "groups of events in one T_e^c event; a group matching no slip is false (sec. III.B)"),
        ("ta_median", "1", "median advance notice <t_a> in output intervals", "median over detected slips of t0_offline - t0_online (sec. III.C)"),
        ("r_a", "1", "share of slips detected in advance r_a", "slips with t_a > 0 / all slips (sec. III.C)"),
        ("vx_median", "d/tau_c", "median |v_x| at detection", "median over detected slips of |v_x| at the online start (sec. III.C)"),
        ("vx_std", "d/tau_c", "standard deviation of |v_x| at detection", "over detected slips"),
        ("vx_q25", "d/tau_c", "first quartile of |v_x| at detection", "over detected slips"),
        ("vx_q75", "d/tau_c", "third quartile of |v_x| at detection", "over detected slips"),
    ]
    for col, units, ln, meth in specs:
        data = r[col].to_numpy()
        g[col] = var((te,), data.astype(np.int64) if col == "count" else data.astype(float), units, ln, method=meth, **common)
    g["Te_c"] = var((), float(kr.Te_c), "1", "critical threshold T_e^c",
                          method="grid value with the most events (smallest if tied)" if kr.Te_c_source == "scan" else f"given ({kr.Te_c_source})",
                          **common)
    g["slip_ta"] = var(("event_slip", te), kr.slip_ta, "1", "advance notice t_a in output intervals",
                             method="t0_offline - t0_online; > 0 is an early warning; NaN if not detected", **common)
    g["slip_vx"] = var(("event_slip", te), kr.slip_vx, "d/tau_c", "|v_x| at the online detection of the slip", **common)
    g["slip_Te_m"] = var(("event_slip",), kr.slip_Te_m, "1", "T_e^m of the slip", method="largest grid T_e at which an event matches it", **common)


_RATE_COLUMNS = ("count", "count_adj", "r_tp", "r_fp", "r_fp_adj", "ta_median", "r_a", "vx_median",
                 "vx_std", "vx_q25", "vx_q75")


def _read_key(g: xr.Dataset, k: Key, time: Any, n: int, params: Mapping[str, Any]) -> KeyResults:
    """One key's results from its group of an events tree."""
    th = g["Te"].values
    counts = np.bincount(g["scan_Te_index"].values, minlength=th.size)
    ptr = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
    abs_e = np.abs(g["nme"].values.astype(float)) if "nme" in g else np.full(n, np.nan)
    scan = ThresholdScan(th, ptr, g["scan_start"].values.astype(np.int64), g["scan_end"].values.astype(np.int64),
                         g["scan_complete"].values.astype(bool), abs_e, time, params["m"], params["burn_in"])
    Te_c = float(g["Te_c"].values)
    rates = pd.DataFrame({c: g[c].values for c in _RATE_COLUMNS}, index=pd.Index(th, name="T_e"))
    extra = {"complete": g["event_complete"].values.astype(bool), "nme_peak": g["event_nme_peak"].values,
             "Te_m": g["event_Te_m"].values}
    if "event_displacement" in g:
        extra["displacement"] = g["event_displacement"].values
    extra["slip"] = g["event_slip_index"].values.astype(np.int64)
    extra["class"] = np.array([CLASSES[c] for c in g["event_class"].values], dtype=object)
    ev = make_table(g["event_start"].values, g["event_end"].values, time, extra=extra)
    ev.attrs["T_e"] = Te_c
    return KeyResults(k[0], k[1], scan, Te_c, rates, ev, g["slip_ta"].values, g["slip_vx"].values,
                      g["slip_Te_m"].values, "file")


def _check_tables(tree: xr.DataTree) -> None:
    """Raise ValueError where the event tables of an events file do not hold together:
    sample indices outside the series or an interval ending before it starts, events of one
    detector (one table, or one threshold of a scan) out of order or overlapping (a detector
    is in one event at a time: the next starts after the last ended; issue 21, item 10), a
    threshold index outside the scan, a class code that is not one. Faults name the group
    and the variable."""
    root = naming.root(tree)
    n = root.sizes.get("time", 0)
    _check_intervals(root, n, "slip_start", "slip_end", None, "")
    for k in naming.analysed(tree):
        where = naming.group(*k)
        g = naming.node(tree, k).to_dataset(inherit=False)
        _check_intervals(g, n, "event_start", "event_end", None, where)
        _check_intervals(g, n, "scan_start", "scan_end", "scan_Te_index", where)
        idx = np.asarray(g["scan_Te_index"].values)
        nth = g.sizes["Te"]
        if idx.dtype.kind not in "iu" or (idx.size and (idx.min() < 0 or idx.max() >= nth)):
            raise ValueError(f"variable '{where}/scan_Te_index': threshold indices must lie in "
                             f"0..{nth - 1}")
        cls_ = np.asarray(g["event_class"].values)
        if cls_.size and (cls_.dtype.kind not in "iu" or not np.isin(cls_, np.arange(len(CLASSES))).all()):
            raise ValueError(f"variable '{where}/event_class': codes must be among 0..{len(CLASSES) - 1}")


def _check_intervals(ds: xr.Dataset, n: int, a: str, b: str, group: str | None, where: str) -> None:
    """Intervals ``a``..``b`` of one detector (per ``group`` value) inside ``n`` samples,
    in time order and disjoint (see :func:`_check_tables`)."""
    s, e = np.asarray(ds[a].values), np.asarray(ds[b].values)
    a, b = (f"{where}/{a}", f"{where}/{b}") if where else (a, b)
    if s.dtype.kind not in "iu" or e.dtype.kind not in "iu":
        raise ValueError(f"variable {a!r} / {b!r}: sample indices must be integers, got "
                         f"{s.dtype} / {e.dtype}")
    bad = (s < 0) | (e >= n) | (e < s)
    if bad.any():
        k = int(np.flatnonzero(bad)[0])
        raise ValueError(f"variable {a!r} / {b!r}: interval {s[k]}..{e[k]} (entry {k}) is "
                         f"not inside the {n} samples")
    g = np.zeros(s.shape, np.int64) if group is None else np.asarray(ds[group].values)
    if g.shape != s.shape or g.dtype.kind not in "iu":
        raise ValueError(f"variable {group!r}: one integer per entry of {a!r} expected")
    same = g[1:] == g[:-1]
    bad = (g[1:] < g[:-1]) | (same & (s[1:] <= e[:-1]))
    if bad.any():
        k = int(np.flatnonzero(bad)[0]) + 1
        what = "overlaps" if s[k] >= s[k - 1] and same[k - 1] else "comes before"
        raise ValueError(f"variable {a!r} / {b!r}: event {s[k]}..{e[k]} (entry {k}) {what} "
                         f"the previous one {s[k - 1]}..{e[k - 1]} of the same detector"
                         f"{'' if group is None else ' and threshold'}: events of one "
                         f"detector are in time order and disjoint")


def _var(dims: Any, data: Any, units: str, long_name: str, **attrs: Any) -> xr.Variable:
    """A variable with CF units (units in the paper's scales, "d/tau_c", become "1" +
    grandata_unit) and a long name."""
    return xr.Variable(dims, data, {**_units.attrs_for(units), "long_name": long_name, **attrs})


def _add_slips(g: xr.Dataset, sl: pd.DataFrame, method_off: str, tu: str) -> None:
    """The offline slips (dim ``event_slip``)."""
    var = _var
    d = ("event_slip",)
    g["slip_start"] = var(d, sl["start"].to_numpy(np.int64), "1", "first sample of the offline slip", method=method_off)
    g["slip_end"] = var(d, sl["end"].to_numpy(np.int64), "1", "last sample of the offline slip (inclusive)", method=method_off)
    g["slip_trigger"] = var(d, sl["trigger"].to_numpy(np.int64), "1", "first sample with |v_x| > v_l")
    if "t_start" in sl:
        g["slip_t_start"] = var(d, sl["t_start"].to_numpy(), tu, "time of the slip start")
        g["slip_t_end"] = var(d, sl["t_end"].to_numpy(), tu, "time of the slip end")
    g["slip_complete"] = var(d, sl["complete"].to_numpy().astype(np.int8), "1", "slip ended before the series did (1) or is open (0)")
    g["slip_start_clipped"] = var(
        d, sl["start_clipped"].to_numpy().astype(np.int8), "1", "no |v_x| < v_s before the trigger since the previous slip (1)"
    )
    if "displacement" in sl:
        g["slip_displacement"] = var(d, sl["displacement"].to_numpy(float), "d", "top-wall displacement during the slip",
                                      method="wall_x[end] - wall_x[start]")


_FLAG_MEANINGS = " ".join(c.replace(" ", "_").replace("-", "_") for c in CLASSES)


def _add_events(g: xr.Dataset, ev: pd.DataFrame, tu: str, common: Mapping[str, Any]) -> None:
    """A key's events at T_e^c (dim ``event``), into its group."""
    var = _var
    ev_dim = "event"
    flag_meanings = _FLAG_MEANINGS
    ed = (ev_dim,)
    g["event_start"] = var(ed, ev["start"].to_numpy(np.int64), "1", "first sample of the event at T_e^c", **common)
    g["event_end"] = var(ed, ev["end"].to_numpy(np.int64), "1", "last sample of the event at T_e^c (inclusive)", **common)
    if "t_start" in ev:
        g["event_t_start"] = var(ed, ev["t_start"].to_numpy(), tu, "time of the event start")
        g["event_t_end"] = var(ed, ev["t_end"].to_numpy(), tu, "time of the event end")
    g["event_complete"] = var(ed, ev["complete"].to_numpy().astype(np.int8), "1", "event ended before the series did (1)")
    g["event_nme_peak"] = var(ed, ev["nme_peak"].to_numpy(float), "1", "largest |NME| during the event")
    g["event_Te_m"] = var(ed, ev["Te_m"].to_numpy(float), "1", "T_e^m: largest grid T_e at which the event is detected")
    if "displacement" in ev:
        g["event_displacement"] = var(ed, ev["displacement"].to_numpy(float), "d", "top-wall displacement during the event")
    g["event_slip_index"] = var(ed, ev["slip"].to_numpy(np.int64), "1", "index of the first matching offline slip, -1 if none")
    codes = np.array([CLASSES.index(c) for c in ev["class"]], dtype=np.int8)
    g["event_class"] = var(ed, codes, "1", "event class", flag_values=np.arange(len(CLASSES), dtype=np.int8),
                                 flag_meanings=flag_meanings, method="sec. III.A: slip, micro-slip, local change, other")


def _add_scan(g: xr.Dataset, sc: ThresholdScan) -> None:
    """All events of a key's threshold scan (dim ``event_scan``), into its group."""
    var = _var
    te = "Te"
    scan_dim = "event_scan"
    sd = (scan_dim,)
    g["scan_Te_index"] = var(sd, sc.te_index.astype(np.int32), "1", f"index along {te} of the event's threshold")
    g["scan_start"] = var(sd, sc.start, "1", "first sample of the event")
    g["scan_end"] = var(sd, sc.end, "1", "last sample of the event (inclusive)")
    g["scan_complete"] = var(sd, sc.complete.astype(np.int8), "1", "event ended before the series did (1)")


def strip_events(tree: Any) -> Any:
    """``tree`` (an events or NME tree; a flat Dataset is read as one) without what an
    analysis added: the slips and ``events_*`` attributes of the root, the results of each
    group (so that EVENTS.nc can be analysed again, e.g. with other parameters). The NME
    outputs stay."""
    tree = naming.as_tree(tree)
    rootds = naming.root(tree)
    rootds = rootds.drop_dims([d for d in ("event_slip",) if d in rootds.dims])
    rootds.attrs = {a: v for a, v in rootds.attrs.items() if not a.startswith("events_")}
    if "grandata_schema" in rootds.attrs:
        rootds.attrs["grandata_schema"] = naming.NME_SCHEMA
    nodes = {"/": rootds}
    for n in tree.subtree:
        if n is tree or not n.has_data:
            continue
        g = n.to_dataset(inherit=False)
        nodes[n.relative_to(tree)] = g.drop_dims([d for d in ("Te", "event", "event_scan", "event_slip")
                                                  if d in g.dims]).drop_vars("Te_c", errors="ignore")
    out = xr.DataTree.from_dict(nodes)
    out.encoding = dict(tree.encoding)
    return out
