"""The result of the event analysis: :class:`EventAnalysis`, its tables and its netCDF form.

EVENTS.nc spells the structure of the results in variable names (one key per measure and
model path, see :mod:`grandata.naming`); :meth:`EventAnalysis.sel` selects by label
(``an.sel(path="uc", measure="w2b0")``) and :meth:`EventAnalysis.from_dataset` reads a file
back.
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


@dataclass(eq=False, repr=False)
class EventAnalysis:
    """Everything :func:`analyze` computes, as tidy tables; :meth:`to_dataset` for netCDF.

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

    def _view(self, attr: str) -> ByKey:
        return ByKey({k: getattr(r, attr) for k, r in self.results.items()})

    @property
    def scans(self) -> ByKey:
        """Per key: the threshold scan."""
        return self._view("scan")

    @property
    def Te_c(self) -> ByKey:
        """Per key: T_e^c."""
        return self._view("Te_c")

    @property
    def rates(self) -> ByKey:
        """Per key: the rates against T_e."""
        return self._view("rates")

    @property
    def events(self) -> ByKey:
        """Per key: the events at T_e^c."""
        return self._view("events")

    @property
    def slip_ta(self) -> ByKey:
        """Per key: the advance notice of each slip at each threshold."""
        return self._view("slip_ta")

    @property
    def slip_vx(self) -> ByKey:
        """Per key: |v_x| at the detection of each slip at each threshold."""
        return self._view("slip_vx")

    @property
    def slip_Te_m(self) -> ByKey:
        """Per key: T_e^m of each slip."""
        return self._view("slip_Te_m")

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
    def to_dataset(self, base: xr.Dataset | None = None) -> xr.Dataset:
        """The analysis as an xarray Dataset (merged into ``base``, e.g. the NME dataset).

        Layout (every variable has ``units`` and ``long_name``):

        * dim ``event_slip``: ``slip_start``, ``slip_end``, ``slip_trigger``,
          ``slip_t_start``, ``slip_t_end``, ``slip_complete``, ``slip_start_clipped``,
          ``slip_displacement``;
        * per key K, dim ``Te_K`` (coordinate: the scan's thresholds): ``K_count``,
          ``K_count_adj``, ``K_r_tp``, ``K_r_fp``, ``K_r_fp_adj``, ``K_ta_median``,
          ``K_r_a``, ``K_vx_median``, ``K_vx_std``, ``K_vx_q25``, ``K_vx_q75``; scalar
          ``K_Te_c``;
        * per key, dims (``event_slip``, ``Te_K``): ``K_slip_ta``, ``K_slip_vx``; dim
          ``event_slip``: ``K_slip_Te_m``;
        * per key, dim ``event_K`` (events at ``Te_c``): ``K_event_start``, ``_end``,
          ``_t_start``, ``_t_end``, ``_complete``, ``_nme_peak``, ``_Te_m``,
          ``_displacement``, ``_slip``, ``_class`` (int8 flags, CF ``flag_meanings``);
        * per key, dim ``event_scan_K`` (all events of the scan): ``K_scan_Te_index``,
          ``K_scan_start``, ``K_scan_end``, ``K_scan_complete``.
        """
        ds = xr.Dataset() if base is None else strip_events(base)
        time_units = None
        if base is not None and "time" in base.coords:
            time_units = _units.unit_of(base["time"])
        tu = time_units or "1"
        p = self.params
        method_off = (
            f"offline rule of paper sec. II.C.1 on |v_x|: v_l={p['v_l']}, v_s={p['v_s']}, window={p['window']}"
        )
        _add_slips(ds, self.slips, method_off, tu)
        for (measure, path), kr in self.results.items():
            k, sc = naming.key(measure, path), kr.scan
            te = naming.te_dim(k)
            common = {"measure": measure, "path": path, "nme_variable": naming.nme_of_key(k), "m": sc.m,
                      "burn_in": sc.burn_in}
            ds = ds.assign_coords({te: xr.Variable((te,), sc.thresholds, {"units": "1", "long_name": f"NME threshold T_e for {naming.nme_of_key(k)}"})})
            _add_rates(ds, k, kr, common)
            _add_events(ds, k, kr.events, tu, common)
            _add_scan(ds, k, sc)
        ds.attrs["events_v_l"] = p["v_l"]
        ds.attrs["events_v_s"] = p["v_s"]
        ds.attrs["events_window"] = p["window"]
        ds.attrs["events_m"] = p["m"]
        ds.attrs["events_burn_in"] = p["burn_in"]
        ds.attrs["events_keys"] = " ".join(naming.label(k) for k in self.keys)
        return ds

    @classmethod
    def from_dataset(cls, ds: xr.Dataset) -> EventAnalysis:
        """Rebuild the analysis from a dataset written by :meth:`to_dataset` (EVENTS.nc).

        The scans are rebuilt from the stored events and the NME variables, so figures
        and tables can be made from the file alone.
        """
        from grandata.schema import SchemaError

        src = ds.encoding.get("source")
        if "slip_start" not in ds or "events_keys" not in ds.attrs:
            raise SchemaError("not an events dataset (no 'slip_start' variable / 'events_keys' "
                              "attribute); grandata events NME.nc -o EVENTS.nc writes one",
                              file=src or "ds")
        try:
            _check_tables(ds)
            return cls._read(ds)
        except (KeyError, ValueError, IndexError, TypeError) as exc:
            if isinstance(exc, SchemaError):
                raise
            what = (f"missing variable or attribute {exc.args[0]!r}" if isinstance(exc, KeyError)
                    else " ".join(str(exc).split()))
            raise SchemaError(f"not a complete events file: {what}", file=src or "ds") from None

    @classmethod
    def _read(cls, ds: xr.Dataset) -> EventAnalysis:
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
        for k in str(a["events_keys"]).split():
            th = ds[naming.te_dim(k)].values
            counts = np.bincount(ds[naming.scan_variable(k, "Te_index")].values, minlength=th.size)
            ptr = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
            abs_e = np.abs(ds[naming.nme_of_key(k)].values.astype(float)) if naming.nme_of_key(k) in ds else np.full(ds.sizes.get("time", 0), np.nan)
            scan = ThresholdScan(th, ptr, ds[naming.scan_variable(k, "start")].values.astype(np.int64), ds[naming.scan_variable(k, "end")].values.astype(np.int64),
                                     ds[naming.scan_variable(k, "complete")].values.astype(bool), abs_e, time, params["m"], params["burn_in"])
            Te_c = float(ds[naming.result_variable(k, "Te_c")].values)
            params["Te_c_source"][naming.split_key(k)] = "file"
            cols = ["count", "count_adj", "r_tp", "r_fp", "r_fp_adj", "ta_median", "r_a", "vx_median", "vx_std", "vx_q25", "vx_q75"]
            rates = pd.DataFrame({c: ds[naming.result_variable(k, c)].values for c in cols}, index=pd.Index(th, name="T_e"))
            extra = {
                "complete": ds[naming.event_variable(k, "complete")].values.astype(bool),
                "nme_peak": ds[naming.event_variable(k, "nme_peak")].values,
                "Te_m": ds[naming.event_variable(k, "Te_m")].values,
            }
            if naming.event_variable(k, "displacement") in ds:
                extra["displacement"] = ds[naming.event_variable(k, "displacement")].values
            extra["slip"] = ds[naming.event_variable(k, "slip")].values.astype(np.int64)
            extra["class"] = np.array([CLASSES[c] for c in ds[naming.event_variable(k, "class")].values], dtype=object)
            ev = make_table(ds[naming.event_variable(k, "start")].values, ds[naming.event_variable(k, "end")].values, time, extra=extra)
            ev.attrs["T_e"] = Te_c
            measure, path = naming.split_key(k)
            results[(measure, path)] = KeyResults(
                measure, path, scan, Te_c, rates, ev, ds[naming.result_variable(k, "slip_ta")].values,
                ds[naming.result_variable(k, "slip_vx")].values,
                ds[naming.result_variable(k, "slip_Te_m")].values, "file")
        return cls(sl, results, params, ds)


def _add_rates(ds: xr.Dataset, k: str, kr: KeyResults, common: Mapping[str, Any]) -> None:
    """Key ``k``'s rates against T_e (dim ``Te_K``), its T_e^c and its per-slip arrays."""
    te = naming.te_dim(k)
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
        ds[naming.result_variable(k, col)] = var((te,), data.astype(np.int64) if col == "count" else data.astype(float), units, ln, method=meth, **common)
    ds[naming.result_variable(k, "Te_c")] = var((), float(kr.Te_c), "1", "critical threshold T_e^c",
                          method="grid value with the most events (smallest if tied)" if kr.Te_c_source == "scan" else f"given ({kr.Te_c_source})",
                          **common)
    ds[naming.result_variable(k, "slip_ta")] = var(("event_slip", te), kr.slip_ta, "1", "advance notice t_a in output intervals",
                             method="t0_offline - t0_online; > 0 is an early warning; NaN if not detected", **common)
    ds[naming.result_variable(k, "slip_vx")] = var(("event_slip", te), kr.slip_vx, "d/tau_c", "|v_x| at the online detection of the slip", **common)
    ds[naming.result_variable(k, "slip_Te_m")] = var(("event_slip",), kr.slip_Te_m, "1", "T_e^m of the slip", method="largest grid T_e at which an event matches it", **common)


def _check_tables(ds: xr.Dataset) -> None:
    """Raise ValueError where the event tables of an events file do not hold together:
    sample indices outside the series or an interval ending before it starts, events of one
    detector (one table, or one threshold of a scan) out of order or overlapping (a detector
    is in one event at a time: the next starts after the last ended; issue 21, item 10), a
    threshold index outside the scan, a class code that is not one."""
    n = ds.sizes.get("time", 0)

    def interval(a: str, b: str, group: str | None = None) -> None:
        s, e = np.asarray(ds[a].values), np.asarray(ds[b].values)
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

    interval("slip_start", "slip_end")
    for k in str(ds.attrs["events_keys"]).split():
        interval(naming.event_variable(k, "start"), naming.event_variable(k, "end"))
        interval(naming.scan_variable(k, "start"), naming.scan_variable(k, "end"), naming.scan_variable(k, "Te_index"))
        idx = np.asarray(ds[naming.scan_variable(k, "Te_index")].values)
        nth = ds.sizes[naming.te_dim(k)]
        if idx.dtype.kind not in "iu" or (idx.size and (idx.min() < 0 or idx.max() >= nth)):
            raise ValueError(f"variable '{naming.scan_variable(k, 'Te_index')}': threshold indices must lie in "
                             f"0..{nth - 1}")
        cls_ = np.asarray(ds[naming.event_variable(k, "class")].values)
        if cls_.size and (cls_.dtype.kind not in "iu" or not np.isin(cls_, np.arange(len(CLASSES))).all()):
            raise ValueError(f"variable '{naming.event_variable(k, 'class')}': codes must be among 0..{len(CLASSES) - 1}")


def _var(dims: Any, data: Any, units: str, long_name: str, **attrs: Any) -> xr.Variable:
    """A variable with CF units (units in the paper's scales, "d/tau_c", become "1" +
    grandata_unit) and a long name."""
    return xr.Variable(dims, data, {**_units.attrs_for(units), "long_name": long_name, **attrs})


def _add_slips(ds: xr.Dataset, sl: pd.DataFrame, method_off: str, tu: str) -> None:
    """The offline slips (dim ``event_slip``)."""
    var = _var
    d = ("event_slip",)
    ds["slip_start"] = var(d, sl["start"].to_numpy(np.int64), "1", "first sample of the offline slip", method=method_off)
    ds["slip_end"] = var(d, sl["end"].to_numpy(np.int64), "1", "last sample of the offline slip (inclusive)", method=method_off)
    ds["slip_trigger"] = var(d, sl["trigger"].to_numpy(np.int64), "1", "first sample with |v_x| > v_l")
    if "t_start" in sl:
        ds["slip_t_start"] = var(d, sl["t_start"].to_numpy(), tu, "time of the slip start")
        ds["slip_t_end"] = var(d, sl["t_end"].to_numpy(), tu, "time of the slip end")
    ds["slip_complete"] = var(d, sl["complete"].to_numpy().astype(np.int8), "1", "slip ended before the series did (1) or is open (0)")
    ds["slip_start_clipped"] = var(
        d, sl["start_clipped"].to_numpy().astype(np.int8), "1", "no |v_x| < v_s before the trigger since the previous slip (1)"
    )
    if "displacement" in sl:
        ds["slip_displacement"] = var(d, sl["displacement"].to_numpy(float), "d", "top-wall displacement during the slip",
                                      method="wall_x[end] - wall_x[start]")


_FLAG_MEANINGS = " ".join(c.replace(" ", "_").replace("-", "_") for c in CLASSES)


def _add_events(ds: xr.Dataset, k: str, ev: pd.DataFrame, tu: str, common: Mapping[str, Any]) -> None:
    """Key ``k``'s events at T_e^c (dim ``event_K``)."""
    var = _var
    ev_dim = naming.event_dim(k)
    flag_meanings = _FLAG_MEANINGS
    ed = (ev_dim,)
    ds[naming.event_variable(k, "start")] = var(ed, ev["start"].to_numpy(np.int64), "1", "first sample of the event at T_e^c", **common)
    ds[naming.event_variable(k, "end")] = var(ed, ev["end"].to_numpy(np.int64), "1", "last sample of the event at T_e^c (inclusive)", **common)
    if "t_start" in ev:
        ds[naming.event_variable(k, "t_start")] = var(ed, ev["t_start"].to_numpy(), tu, "time of the event start")
        ds[naming.event_variable(k, "t_end")] = var(ed, ev["t_end"].to_numpy(), tu, "time of the event end")
    ds[naming.event_variable(k, "complete")] = var(ed, ev["complete"].to_numpy().astype(np.int8), "1", "event ended before the series did (1)")
    ds[naming.event_variable(k, "nme_peak")] = var(ed, ev["nme_peak"].to_numpy(float), "1", "largest |NME| during the event")
    ds[naming.event_variable(k, "Te_m")] = var(ed, ev["Te_m"].to_numpy(float), "1", "T_e^m: largest grid T_e at which the event is detected")
    if "displacement" in ev:
        ds[naming.event_variable(k, "displacement")] = var(ed, ev["displacement"].to_numpy(float), "d", "top-wall displacement during the event")
    ds[naming.event_variable(k, "slip")] = var(ed, ev["slip"].to_numpy(np.int64), "1", "index of the first matching offline slip, -1 if none")
    codes = np.array([CLASSES.index(c) for c in ev["class"]], dtype=np.int8)
    ds[naming.event_variable(k, "class")] = var(ed, codes, "1", "event class", flag_values=np.arange(len(CLASSES), dtype=np.int8),
                                 flag_meanings=flag_meanings, method="sec. III.A: slip, micro-slip, local change, other")


def _add_scan(ds: xr.Dataset, k: str, sc: ThresholdScan) -> None:
    """All events of key ``k``'s threshold scan (dim ``event_scan_K``)."""
    var = _var
    te = naming.te_dim(k)
    scan_dim = naming.scan_dim(k)
    sd = (scan_dim,)
    ds[naming.scan_variable(k, "Te_index")] = var(sd, sc.te_index.astype(np.int32), "1", f"index along {te} of the event's threshold")
    ds[naming.scan_variable(k, "start")] = var(sd, sc.start, "1", "first sample of the event")
    ds[naming.scan_variable(k, "end")] = var(sd, sc.end, "1", "last sample of the event (inclusive)")
    ds[naming.scan_variable(k, "complete")] = var(sd, sc.complete.astype(np.int8), "1", "event ended before the series did (1)")


def strip_events(ds: xr.Dataset) -> xr.Dataset:
    """``ds`` without the variables, coordinates and attributes an analysis added
    (so that EVENTS.nc can be analysed again, e.g. with other parameters)."""
    if "events_keys" not in ds.attrs:
        return ds.copy()
    keys = str(ds.attrs["events_keys"]).split()
    dims = {"event_slip"} | {d for k in keys for d in (naming.te_dim(k), naming.event_dim(k), naming.scan_dim(k))}
    drop = [v for v in ds.variables if set(ds[v].dims) & dims]
    drop += [naming.result_variable(k, "Te_c") for k in keys if naming.result_variable(k, "Te_c") in ds]
    out = ds.drop_vars(sorted(set(drop)))
    out.attrs = {a: v for a, v in ds.attrs.items() if not a.startswith("events_")}
    return out
