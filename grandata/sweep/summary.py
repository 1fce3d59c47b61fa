"""What one sweep point did, in numbers; and the sweep's tidy Dataset of them all.

:func:`summarize_point` reads a point's outputs (``events.nc`` when the scene has models,
else ``measures.nc``) and returns plain numbers:

* the offline slips (:func:`grandata.regime.offline_slips`, the scene's ``[events]`` rule,
  the ones the events stage stored): their count and rate, and the mean and spread
  (standard deviation) of their size (top-wall displacement,
  :func:`grandata.regime.slip_displacement`) and duration, over the complete slips;
* the stick regime (:class:`grandata.regime.StickWindows`, the windows the models stage
  stored): the share of the run it covers and, per measure, the dominant angular frequency
  of its stick-window spectrum (:func:`grandata.regime.stick_frequency`; whether it sits at
  the lowest frequency searched) and the spectrum's most prominent line with its height
  over the local background (where a red spectrum shows an oscillation);
* per measure and model path, the critical threshold T_e^c and the median advance notice
  at T_e^c (:meth:`grandata.events.EventAnalysis.summary`);
* the regime: ``no_slip`` (no complete slip), ``sliding`` (stick windows cover less than
  :data:`SLIDING_BELOW` of the run: the wall mostly moves above v_l) or ``stick_slip``.

:func:`sweep_dataset` turns the summaries of a grid into one Dataset with a dimension per
varied key (coordinates = the values), plus ``measure`` and ``path`` where a variable has
one; every variable carries ``long_name`` and CF ``units`` (``grandata_unit`` for the
paper's scales, :mod:`grandata.units`).
"""
from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from grandata import naming
from grandata.events.params import EventParams
from grandata.events.results import EventAnalysis
from grandata.io import load_dataset
from grandata.regime import StickWindows, offline_slips, slip_displacement, stick_frequency
from grandata.units import var_attrs

from .grid import KEY_UNITS, Axis, GridPoint

__all__ = ["summarize_point", "sweep_dataset", "REGIMES", "SLIDING_BELOW", "STICK_SEGMENT",
           "SUMMARY_VERSION"]

#: bump when :func:`summarize_point` changes: the points' summaries are then computed again
#: (from their outputs, which are reused)
SUMMARY_VERSION = 3

#: the regimes of a point, in the order of their flag values
REGIMES: tuple[str, ...] = ("no_slip", "stick_slip", "sliding")
#: a run whose stick windows cover less than this share of it is sliding, not stick-slip
SLIDING_BELOW = 0.5
#: segment (outputs) of the stick-window spectra: frequency resolution 2 pi / 512
STICK_SEGMENT = 512
#: measures whose stick frequency is reported, when the point computed them
_SPECTRA: tuple[str, ...] = (*naming.PAPER_MEASURES, "f_bc")


def _nan_stats(x: np.ndarray) -> tuple[float, float]:
    x = np.asarray(x, dtype=float)
    if x.size == 0:
        return math.nan, math.nan
    return float(x.mean()), float(x.std(ddof=1)) if x.size > 1 else math.nan


def summarize_point(point_dir: str | Path, rule: Mapping[str, Any] | None = None, *,
                    measures_only: bool = False) -> dict[str, Any]:
    """The numbers of one finished point (see the module docstring).

    Parameters
    ----------
    point_dir
        The point's folder (``measures.nc``, and ``nme.nc`` / ``events.nc`` if the scene
        has models).
    rule
        The offline rule (``v_l``, ``v_s``, ``window``) when there is no events file
        (default: the paper's).
    measures_only
        Read ``measures.nc`` even if an events file is there (a point whose later stages
        failed: a sliding layer, see :func:`grandata.sweep.run.run_point`).

    Returns
    -------
    dict
        JSON-ready: ``frames``, ``duration``, ``n_slips``, ``slip_rate``,
        ``slip_size_mean``/``_std``, ``slip_duration_mean``/``_std``, ``stick_fraction``,
        ``regime``, ``stick_omega`` {measure: rad/output}, ``Te_c`` and ``ta_median``
        {measure: {path: value}} (``ta_median`` in tau_c).
    """
    events = Path(point_dir) / "events.nc"
    use_events = events.exists() and not measures_only
    read = load_dataset(events if use_events else events.with_name("measures.nc"))
    ds = naming.root(naming.as_tree(read)) if use_events else read  # the measures, the slips
    dt_out = float(ds.attrs["dt"]) * float(ds.attrs["output_every"])
    n = int(ds.sizes["time"])
    Te_c: dict[str, dict[str, float]] = {}
    ta: dict[str, dict[str, float]] = {}
    if use_events:
        an = EventAnalysis.from_datatree(read)
        slips = an.slips
        for _, row in an.summary().iterrows():
            measure, path = str(row["measure"]), str(row["path"])
            Te_c.setdefault(measure, {})[path] = float(row["Te_c"])
            ta.setdefault(measure, {})[path] = float(row["ta_median"]) * dt_out
        windows = StickWindows.from_dataset(ds)
        rule = dict(v_l=an.params["v_l"], v_s=an.params["v_s"], window=an.params["window"])
    else:
        rule = dict(rule or EventParams().offline_rule)
        slips = offline_slips(ds["v_x"], **rule)
        windows = None
    if windows is None:
        windows = StickWindows.from_v_x(ds["v_x"], **rule)
    done = slips[slips["complete"].astype(bool)]
    size = slip_displacement(done, ds["wall_x"]) if len(done) else np.empty(0)
    duration = (np.asarray(done["end"]) - np.asarray(done["start"]) + 1) * dt_out
    stick_fraction = float(windows.mask.mean()) if n else math.nan
    if len(done) == 0:
        regime = "no_slip"
    elif stick_fraction < SLIDING_BELOW:
        regime = "sliding"
    else:
        regime = "stick_slip"
    omega, floor, line, ratio = {}, {}, {}, {}
    for m in [m for m in _SPECTRA if m in ds]:
        y = ds[m].values.astype(float)
        last = n
        while last and not np.isfinite(y[last - 1]):  # pair measures: NaN at the last frame
            last -= 1
        w = np.clip(windows.windows, 0, last)
        try:
            sf = stick_frequency(y, w[w[:, 1] > w[:, 0]], segment=STICK_SEGMENT)
            omega[m], floor[m] = sf.omega, bool(sf.at_floor)
            line[m], ratio[m] = sf.line_omega, sf.line_ratio
        except ValueError:  # NaN inside a stick segment (e.g. f_plr not percolating)
            omega[m], floor[m], line[m], ratio[m] = math.nan, False, math.nan, math.nan
    s_mean, s_std = _nan_stats(size)
    d_mean, d_std = _nan_stats(duration)
    return {"frames": n, "duration": n * dt_out, "output_interval": dt_out,
            "n_slips": int(len(done)), "slip_rate": len(done) / (n * dt_out),
            "slip_size_mean": s_mean, "slip_size_std": s_std,
            "slip_duration_mean": d_mean, "slip_duration_std": d_std,
            "stick_fraction": stick_fraction, "regime": regime, "stick_omega": omega,
            "stick_omega_at_floor": floor, "stick_line_omega": line,
            "stick_line_ratio": ratio,
            "Te_c": Te_c, "ta_median": ta, "rule": rule}


def _var(dims: tuple[str, ...], data: Any, long_name: str, unit: str, **attrs: Any) -> xr.Variable:
    return xr.Variable(dims, data, attrs={"long_name": long_name, **var_attrs(unit), **attrs})


def _coord(axis: Axis, base: Mapping[str, Any]) -> xr.Variable:
    unit = KEY_UNITS.get(axis.path, "1")
    if axis.path == "loading.pressure":
        reading = base.get("loading", {}).get("pressure_unit", "m d/tau_c^2")
        unit = "m tau_c-2" if reading != "k_n" else "1"
    values = list(axis.values)
    doc = axis.doc()
    long_name = f"[{axis.table}] {axis.key}" + (f": {doc}" if doc else "")
    return xr.Variable((axis.name,), np.asarray(values), attrs={
        "long_name": long_name, **var_attrs(unit), "grandata_scene_key": axis.path})


def sweep_dataset(axes: Sequence[Axis], points: Sequence[GridPoint],
                  summaries: Sequence[Mapping[str, Any]], base: Mapping[str, Any],
                  attrs: Mapping[str, Any] | None = None) -> xr.Dataset:
    """The tidy Dataset of a sweep: one dimension per varied key (see the module docstring)."""
    dims = tuple(a.name for a in axes)
    shape = tuple(len(a.values) for a in axes)
    measures = [m for m in _SPECTRA if any(m in s["stick_omega"] for s in summaries)]
    keyed = sorted({m for s in summaries for m in s["Te_c"]},
                   key=lambda m: naming.PAPER_MEASURES.index(m) if m in naming.PAPER_MEASURES else 99)
    paths = [p for p in naming.PATHS if any(p in s["Te_c"].get(m, {}) for s in summaries
                                             for m in keyed)]

    def grid(key: str, dtype: Any = float) -> np.ndarray:
        out = np.full(shape, np.nan if dtype is float else 0, dtype=dtype)
        for p, s in zip(points, summaries):
            out[p.index] = s[key]
        return out

    data: dict[str, xr.Variable] = {
        "n_slips": _var(dims, grid("n_slips", np.int64), "number of complete offline slips", "1"),
        "slip_rate": _var(dims, grid("slip_rate"), "offline slips per unit time", "tau_c-1"),
        "slip_size_mean": _var(dims, grid("slip_size_mean"),
                               "mean top-wall displacement during a slip", "d"),
        "slip_size_std": _var(dims, grid("slip_size_std"),
                              "standard deviation of the top-wall displacement during a slip",
                              "d"),
        "slip_duration_mean": _var(dims, grid("slip_duration_mean"), "mean duration of a slip",
                                   "tau_c"),
        "slip_duration_std": _var(dims, grid("slip_duration_std"),
                                  "standard deviation of the duration of a slip", "tau_c"),
        "stick_fraction": _var(dims, grid("stick_fraction"),
                               "share of the run inside stick windows", "1"),
    }
    data["regime"] = _regime_var(dims, shape, points, summaries)
    if measures:
        data.update(_stick_vars(dims, shape, points, summaries, measures))
    if keyed and paths:
        data.update(_nme_vars(dims, shape, points, summaries, keyed, paths))
    coords: dict[str, Any] = {a.name: _coord(a, base) for a in axes}
    if measures:
        coords["measure"] = xr.Variable(("measure",), np.asarray(measures, dtype=object),
                                        attrs={"long_name": "measure"})
    if keyed and paths:
        coords["nme_measure"] = xr.Variable(("nme_measure",), np.asarray(keyed, dtype=object),
                                            attrs={"long_name": "modelled measure"})
        coords["path"] = xr.Variable(("path",), np.asarray(paths, dtype=object),
                                     attrs={"long_name": "model path (dlm: discount filter / "
                                                         "EKF; uc: statsmodels)"})
    ds = xr.Dataset(data, coords=coords)
    ds.attrs.update({"Conventions": "CF-1.11", "title": "grandata sweep",
                     "grandata_schema": "grandata-sweep 1.0", **(attrs or {})})
    from grandata.units import global_attrs

    ds.attrs.update(global_attrs())
    return ds


def _regime_var(dims: tuple[str, ...], shape: tuple[int, ...], points: Sequence[GridPoint],
                summaries: Sequence[Mapping[str, Any]]) -> xr.Variable:
    """The regime of each point, as CF flags."""
    reg = np.zeros(shape, dtype=np.int8)
    for p, s in zip(points, summaries):
        reg[p.index] = REGIMES.index(s["regime"])
    return xr.Variable(dims, reg, attrs={
        "long_name": "regime of the layer", "units": "1",
        "flag_values": np.arange(len(REGIMES), dtype=np.int8), "flag_meanings": " ".join(REGIMES),
        "comment": f"no_slip: no complete offline slip; sliding: stick windows cover less than "
                   f"{SLIDING_BELOW:g} of the run; stick_slip: otherwise"})


def _stick_vars(dims: tuple[str, ...], shape: tuple[int, ...], points: Sequence[GridPoint],
                summaries: Sequence[Mapping[str, Any]],
                measures: list[str]) -> dict[str, xr.Variable]:
    """The stick regime's frequencies per point and measure."""
    data: dict[str, xr.Variable] = {}
    om = np.full(shape + (len(measures),), np.nan)
    for p, s in zip(points, summaries):
        for j, m in enumerate(measures):
            om[p.index + (j,)] = s["stick_omega"].get(m, np.nan)
    data["stick_omega"] = _var(dims + ("measure",), om,
                               "dominant angular frequency in the stick windows (per output "
                               "interval)", "rad", method=f"grandata.regime.stick_frequency, "
                               f"Welch segments of {STICK_SEGMENT} outputs")
    fl = np.zeros(shape + (len(measures),), dtype=np.int8)
    for p, s in zip(points, summaries):
        for j, m in enumerate(measures):
            fl[p.index + (j,)] = bool(s.get("stick_omega_at_floor", {}).get(m, False))
    data["stick_omega_at_floor"] = xr.Variable(dims + ("measure",), fl, attrs={
        "long_name": "stick_omega is the lowest frequency searched (the spectrum rises "
                     "towards low frequencies: no oscillation resolved above it)",
        "units": "1", "flag_values": np.array([0, 1], dtype=np.int8),
        "flag_meanings": "resolved at_floor",
        "comment": f"lowest frequency searched: 3 x 2 pi / {STICK_SEGMENT} rad per output"})
    for key, long_name, unit in (
            ("stick_line_omega", "most prominent line of the stick-window spectrum (per "
                                 "output interval)", "rad"),
            ("stick_line_ratio", "power of that line over the local background of the "
                                 "spectrum (a few: a clear line; ~1: none)", "1")):
        v = np.full(shape + (len(measures),), np.nan)
        for p, s in zip(points, summaries):
            for j, m in enumerate(measures):
                v[p.index + (j,)] = s.get(key, {}).get(m, np.nan)
        data[key] = _var(dims + ("measure",), v, long_name, unit,
                         method="grandata.regime.stick_frequency (line_omega, line_ratio)")
    return data


def _nme_vars(dims: tuple[str, ...], shape: tuple[int, ...], points: Sequence[GridPoint],
              summaries: Sequence[Mapping[str, Any]], keyed: list[str],
              paths: list[str]) -> dict[str, xr.Variable]:
    """T_e^c and the median advance notice per point, measure and model path."""
    data: dict[str, xr.Variable] = {}
    te = np.full(shape + (len(keyed), len(paths)), np.nan)
    tan = np.full_like(te, np.nan)
    for p, s in zip(points, summaries):
        for j, m in enumerate(keyed):
            for k, path in enumerate(paths):
                te[p.index + (j, k)] = s["Te_c"].get(m, {}).get(path, np.nan)
                tan[p.index + (j, k)] = s["ta_median"].get(m, {}).get(path, np.nan)
    data["Te_c"] = _var(dims + ("nme_measure", "path"), te,
                        "critical threshold T_e^c of the NME", "1")
    data["ta_median"] = _var(dims + ("nme_measure", "path"), tan,
                             "median advance notice at T_e^c", "tau_c",
                             comment="NaN where no slip was detected in advance")
    return data
