"""Build the report of an analysed run: the paper's figures, its headline numbers beside
ours, the model diagnostics and the timings of each stage.

Everything in the tables is computed from the run's files; the paper's own numbers come
from :mod:`grandata.report.paper` and are labelled as the paper's. Where our numbers differ
from the paper's, a note says so plainly (with the reason when it is known, e.g. the size
of the system).
"""
from __future__ import annotations

import os
from pathlib import Path
from typing import Any
from collections.abc import Mapping, Sequence

import numpy as np
import pandas as pd
import xarray as xr

from grandata import naming
from grandata.models.paths import get_path, model_paths, paper_path
from grandata.naming import PAPER_MEASURES, Key
from grandata.report import paper
from grandata.report.html import Section, write_report
from grandata.report.options import ReportOptions

__all__ = ["build_report", "open_inputs", "headline_table", "diagnostics_table", "differences"]

MEASURES = PAPER_MEASURES
#: the path of the paper's figures and thresholds (the discount filter)
PAPER_PATH = paper_path()
#: the EKF of W2B0 (its re-initializations are counted against the paper's)
_EKF_W2B0 = ("w2b0", PAPER_PATH)
LABEL = {"v_x": "v_x", "f_plr": "f_plr", "w2b0": "W2B0"}


def _pct(x: float) -> str:
    return "—" if x is None or not np.isfinite(x) else f"{100 * x:.0f} %"


def _float(x: Any) -> float | None:
    """A finite number from an attribute, or None (a file may hold anything there)."""
    try:
        v = float(np.asarray(x).item())
    except (TypeError, ValueError):
        return None
    return v if np.isfinite(v) else None


def _num(x: Any, fmt: str = "{:.3g}") -> str:
    if x is None:
        return "—"
    try:
        xf = float(x)
    except (TypeError, ValueError):
        return str(x)
    return "—" if not np.isfinite(xf) else fmt.format(xf)


def headline_table(an: Any, ds: xr.Dataset, skill: xr.Dataset | None = None) -> pd.DataFrame:
    """The paper's headline numbers side by side with ours (both model paths).

    Rows: quantities; columns: ``paper`` and, per measure and path, ``ours``. Every "ours"
    cell is computed from the analysis; "—" where a quantity does not apply or could not be
    computed (e.g. no slip was detected). With ``skill`` (:func:`grandata.skill.skill_dataset`)
    the advance notice is also given at the matched operating points, each slip credited
    to the first event matching it only (leader), with the follower share at T_e^c and the
    area skill at H = 50.
    """
    summ = an.summary().set_index(["measure", "path"], drop=False)
    rows: list[dict[str, Any]] = []

    def add(quantity: str, paper_value: str, values: Mapping[str, str]) -> None:
        row = {"quantity": quantity, "paper (DLM)": paper_value}
        row.update(values)
        rows.append(row)

    keys = [k for k in summ.index]
    cols = {k: f"{LABEL.get(summ.loc[k, 'measure'], summ.loc[k, 'measure'])} "
               f"({'DLM' if summ.loc[k, 'path'] == 'dlm' else 'UC'})" for k in keys}
    add("offline slip events", paper.OFFLINE_SLIPS,
        {cols[k]: str(int(summ.loc[k, "n_slips"])) for k in keys})
    for q, col, fmt in (("T_e^c (peak of the event count)", "Te_c", "{:.3g}"),
                        ("events at T_e^c", "n_events", "{:.0f}")):
        pv = ", ".join(f"{LABEL[m]} {v}" for m, v in paper.TE_C.items()) if col == "Te_c" else "—"
        add(q, pv, {cols[k]: _num(summ.loc[k, col], fmt) for k in keys})
    add("r_tp at T_e^c (slips detected)", "1 over a range of T_e",
        {cols[k]: _pct(summ.loc[k, "r_tp"]) for k in keys})
    add("r_fp at T_e^c (events matching no slip)", "large (micro-slips, local changes)",
        {cols[k]: _pct(summ.loc[k, "r_fp"]) for k in keys})
    add("median advance notice at T_e^c (outputs)",
        ", ".join(f"{LABEL[m]} {v}" for m, v in paper.MEDIAN_ADVANCE.items()),
        {cols[k]: _num(summ.loc[k, "ta_median"], "{:.1f}") for k in keys})
    add("r_a at T_e^c (slips detected in advance)", "W2B0 close to 1",
        {cols[k]: _pct(summ.loc[k, "r_a"]) for k in keys})
    if skill is not None:
        _matched_rows(add, skill, cols, keys)
    # cross detection, per path (tables indexed by measure name)
    cross = {}
    for path in model_paths():
        try:
            cross[path] = an.cross_detection(path)
        except KeyError:
            continue

    def shares(a: str, b: str, complement: bool = False) -> dict[str, str]:
        vals = {}
        for path, cd in cross.items():
            if a in cd.index and b in cd.columns:
                v = float(cd.loc[a, b])
                vals[cols[an.key(a, path)]] = _pct(1 - v if complement else v)
        return vals

    for (a, b), pv in paper.CROSS_DETECTION.items():
        add(f"share of {LABEL[a]} events also detected by {LABEL[b]}", _pct(pv), shares(a, b))
    for other, pv in paper.W2B0_ONLY.items():
        add(f"share of W2B0 events not detected by {LABEL[other]}", _pct(pv),
            shares("w2b0", other, complement=True))
    # model facts
    vals = {}
    for m in MEASURES:
        om = _model_attr(ds, (m, PAPER_PATH), "omega")
        if om is not None and _key_of(an, m, PAPER_PATH) in cols:
            vals[cols[_key_of(an, m, PAPER_PATH)]] = _num(om, "{:.4f}")
    add("dominant frequency omega (rad / output)",
        ", ".join(f"{LABEL[m]} {v}" for m, v in paper.OMEGA.items()), vals)
    n_re = _n_reinit(ds)
    if n_re is not None:
        k = an.key(*_EKF_W2B0)
        add("EKF re-initializations (W2B0)", str(paper.EKF_REINITS), {cols[k]: str(n_re)})
    df = pd.DataFrame(rows).set_index("quantity")
    return df.fillna("—")


def _matched_rows(add: Any, sk: xr.Dataset, cols: Mapping[Key, str], keys: Sequence[Key]) -> None:
    """Headline rows at the matched operating points (leader attribution, paper end rule)."""
    s = sk.sel(attribution="leader", end_rule="paper")

    def cell(k: Key, var: str, op: str, fmt: str) -> str:
        m, p = k
        if m not in sk["measure"].values or p not in sk["path"].values:
            return "—"
        q = s.sel(measure=m, path=p, operating_point=op)
        return "not reached" if int(q["point_te_index"]) < 0 else _num(q[var], fmt)

    add("follower share at T_e^c (slips credited to an event begun at an earlier slip)", "—",
        {cols[k]: _pct(float(cell(k, "point_follower_share", "Te_c", "{:.6f}").replace("—", "nan")))
         for k in keys})
    for op, what in (("Te_c", "T_e^c"), ("r_fp_0.5", "r_fp = 0.5"), ("r_tp_0.95", "r_tp = 0.95"),
                     ("tau", f"alarm fraction {sk.attrs.get('skill_tau_target', 0.1):g}")):
        add(f"median advance notice at {what}, leader-credited (outputs)", "—",
            {cols[k]: cell(k, "point_ta_median", op, "{:.1f}") for k in keys})
    h = 50 if 50 in sk["horizon"].values else int(sk["horizon"].values[0])
    vals = {}
    for k in keys:
        m, p = k
        if m in sk["measure"].values and p in sk["path"].values:
            q = sk.sel(measure=m, path=p, horizon=h)
            vals[cols[k]] = (f"{_num(q['area_skill'], '{:.2f}')} [{_num(q['area_skill_low'], '{:.2f}')}, "
                             f"{_num(q['area_skill_high'], '{:.2f}')}]")
    r = sk.sel(score="renewal", horizon=h)
    add(f"area skill of |NME| at H = {h} [90 % CI] (renewal null: {_num(r['null_area_skill'], '{:.2f}')})",
        "—", vals)


def _model_attr(tree: Any, k: Key, name: str) -> Any:
    """An attribute of the model of ``(measure, path)`` (its group's), or None."""
    tree = naming.as_tree(tree)
    if k not in naming.outputs(tree):
        return None
    g = naming.node(tree, k)
    return g.attrs.get(name, g["nme"].attrs.get(name))


def _n_reinit(tree: Any) -> int | None:
    """The re-initializations of the EKF of W2B0 (None if that model did not run)."""
    tree = naming.as_tree(tree)
    if _EKF_W2B0 not in naming.outputs(tree) or "reinit" not in naming.node(tree, _EKF_W2B0).ds:
        return None
    return int(np.asarray(naming.node(tree, _EKF_W2B0)["reinit"]).astype(bool).sum())


def _key_of(an: Any, measure: str, path: str) -> Key | None:
    """The analysis key of a measure on a path, or None if it was not analysed."""
    try:
        return an.key(measure, path)
    except KeyError:
        return None


def differences(an: Any, ds: xr.Dataset) -> list[str]:
    """Plain sentences where our numbers differ from the paper's."""
    notes: list[str] = []
    summ = an.summary()
    root = naming.root(naming.as_tree(ds))
    n_frames = root.sizes.get("time", 0)
    notes.append(
        f"Scale: this run has {n_frames} outputs and {int(summ['n_slips'].iloc[0])} offline "
        f"slip events; the paper's has 5e5 outputs of a 2,500-particle layer and hundreds of "
        f"slips. Counts, rates and medians below come from far fewer events than the "
        f"paper's, and slip statistics depend on system size (see docs/benchmarks/index.md).")
    if "v_x" not in root:
        notes.append("This run has no v_x (no top wall), so no offline slips: what needs them "
                     "(r_tp, advance notice, r_a, |v_x| at detection, the slip samples) is left "
                     "out; the online events, T_e scans and local changes are computed.")
    notes += _threshold_notes(summ)
    for (a, b), pv in paper.CROSS_DETECTION.items():
        try:
            cd = an.cross_detection(PAPER_PATH)
        except KeyError:
            break
        if a in cd.index and b in cd.columns and np.isfinite(cd.loc[a, b]):
            ours = float(cd.loc[a, b])
            if abs(ours - pv) > 0.10:
                notes.append(f"{_pct(ours)} of the {LABEL[a]} events are also detected by "
                             f"{LABEL[b]} (DLM), against {_pct(pv)} in the paper.")
    for m, pw in paper.OMEGA.items():
        om = _float(_model_attr(ds, (m, PAPER_PATH), "omega"))
        if om is not None and om > 0 and not (0.5 * pw <= om <= 2 * pw):
            notes.append(f"{LABEL[m]}: dominant frequency {float(om):.4f} rad/output against "
                         f"the paper's {pw} (period {2 * np.pi / float(om):.0f} against "
                         f"{2 * np.pi / pw:.0f} outputs); the harmonics of this run's models "
                         f"follow its own spectrum (see each model group's omega_method).")
    n_re = _n_reinit(ds)
    if n_re is not None:
        if n_re > 5 * paper.EKF_REINITS:
            notes.append(f"The EKF of W2B0 re-initialized {n_re} times (the paper: "
                         f"{paper.EKF_REINITS} in its whole data set): the exponential level "
                         f"collapses often on this run's W2B0; the log-linear model "
                         f"(preset 'w2b0_loglinear') cannot diverge.")
    med = {summ.loc[k, "measure"]: float(summ.loc[k, "ta_median"]) for k in summ.index
           if summ.loc[k, "path"] == PAPER_PATH}
    if all(m in med and np.isfinite(med[m]) for m in MEASURES):
        if not (med["w2b0"] >= med["f_plr"] >= med["v_x"]):
            notes.append("The paper finds the advance notice ordered W2B0 > f_plr > v_x; this "
                         f"run gives W2B0 {med['w2b0']:.1f}, f_plr {med['f_plr']:.1f}, "
                         f"v_x {med['v_x']:.1f} outputs (DLM, at each T_e^c).")
    return notes


def _threshold_notes(summ: pd.DataFrame) -> list[str]:
    """Where a key's T_e^c is far from the paper's, or on a scale of its own (another path)."""
    out: list[str] = []
    for k in summ.index:
        m, path = summ.loc[k, "measure"], summ.loc[k, "path"]
        tec = float(summ.loc[k, "Te_c"])
        mp = get_path(path)
        if mp.paper_thresholds and m in paper.TE_C:
            pt = paper.TE_C[m]
            if not (0.5 * pt <= tec <= 2 * pt):
                out.append(f"{LABEL[m]} (DLM): T_e^c = {tec:.3g}, the paper's is {pt}; "
                       f"the NME scale of the discount filter depends on the data's "
                       f"units through the IG(2, 1e-3) prior, and this layer is not "
                       f"the paper's.")
        if not mp.paper_thresholds:
            out.append(f"{LABEL.get(m, m)} ({path.upper()}): T_e^c = {tec:.3g}; "
                       f"{mp.scale_note or 'its NME has its own scale'}, so their T_e^c is not "
                       f"comparable with the paper's DLM thresholds (never carry one to the other).")
    return out


def diagnostics_table(ds: Any, stick: np.ndarray | None, burn_in: int
                      ) -> pd.DataFrame:
    """Ljung-Box and Shapiro-Wilk of every NME (group ``path/measure`` of the NME or events
    tree; a 1.x Dataset is read as one) over the stick windows (``burn_in`` samples dropped
    at the start of each window: the analysis' own burn-in)."""
    from grandata.models import diagnostics

    tree = naming.as_tree(ds)
    rows = []
    for k in sorted(naming.outputs(tree), key=lambda k: naming.group(*k)):
        d = diagnostics(naming.node(tree, k)["nme"].values, stick, burn_in=burn_in)
        d = {x: v for x, v in d.items() if np.isscalar(v)}
        rows.append({"NME": f"{naming.group(*k)}/nme", **d})
    return pd.DataFrame(rows).set_index("NME") if rows else pd.DataFrame()


def build_report(events: Any, out_dir: str | os.PathLike, *, run: xr.Dataset | None = None,
                 timings: Sequence[Any] = (),
                 options: ReportOptions | Mapping[str, Any] | None = None,
                 scene_path: str | os.PathLike | None = None, progress: bool = False,
                 overwrite: bool = False) -> Path:
    """Write ``out_dir/report.html`` for an analysed run.

    Parameters
    ----------
    events
        The event analysis: an :class:`grandata.events.EventAnalysis` holding the dataset
        it analysed (what :func:`grandata.events.analyze` returns), or the content of
        EVENTS.nc as read by :func:`grandata.io.load_dataset` (measures + models + event
        analysis). ``grandata report`` opens the files and passes these.
    out_dir
        Report folder.
    run
        The raw run (:func:`grandata.io.open_run`), for fig. 1a; None to skip that figure.
    timings
        :class:`grandata.pipeline.StageResult` of each stage, shown as a table.
    progress
        Show a progress bar while the figures are saved.
    overwrite
        Replace an existing report (``--force``); else an existing ``report.html`` raises
        ``FileExistsError``.
    options
        The scene's ``[report]`` table (:class:`grandata.report.options.ReportOptions`, or
        a mapping of its keys; ``frame``: snapshot frame for fig. 1a; ``fused_model``: a
        ``grandata predict train`` file, whose score of the run and its skill beside the
        |NME|s make a section, :mod:`grandata.report.fused`; a file that is not a model, or
        a model that needs a series the events file lacks, is refused before anything is
        written).

    The stick windows of the diagnostics are those the models stage stored in the file
    (:class:`grandata.regime.StickWindows`, found with the run's own offline rule), and their
    burn-in is the events analysis' own: the report recomputes neither. The files the objects
    were read from (their ``encoding["source"]``) are never written over.
    """
    from grandata.events import EventAnalysis

    if not isinstance(options, ReportOptions):
        options = ReportOptions.from_mapping(options or {})
    html = Path(out_dir) / "report.html"
    if html.exists() and not overwrite:  # before any work
        raise FileExistsError(f"{html}: exists (use --force to replace it)")
    an = events if isinstance(events, EventAnalysis) else EventAnalysis.from_dataset(events)
    ds = an.source
    if ds is None:
        raise ValueError("events: the analysis holds no dataset (measures and NME); pass the "
                         "EventAnalysis that analyze returned, or the events file's content")
    from grandata.report.fused import report_section

    fused = report_section(an, options.fused_model)  # first: a bad model file writes nothing
    sk, sk_error = _skill(an)
    sections = [_headline_section(an, ds, sk), _figures_section(an, run, options.frame)]
    sections += [_path_section(an, p) for p in model_paths()
                 if p != PAPER_PATH and any(kp == p for _, kp in an.keys)]
    sections += [_skill_section(sk, sk_error), *fused, _diagnostics_section(an, ds)]
    if timings:
        sections.append(_timings_section(timings))
    title = "grandata report"
    sub = f"Scene {scene_path}." if scene_path else ""
    inputs = [x.encoding.get("source") for x in (run, ds) if x is not None] + [scene_path,
                                                                                 options.fused_model]
    return write_report(out_dir, title, sections, subtitle=sub, progress=progress,
                        overwrite=overwrite, inputs=[f for f in inputs if f])


def open_inputs(events_path: str | os.PathLike, run_path: str | os.PathLike | None
                ) -> tuple[Any, xr.Dataset | None]:
    """The event analysis of ``events_path`` (validated in full: an events file) and the raw
    run of ``run_path`` (opened lazily; None when not given or not there), for
    :func:`build_report` (what ``grandata report`` and the pipeline pass it)."""
    from grandata.events import EventAnalysis
    from grandata.io import load_dataset

    an = EventAnalysis.from_dataset(load_dataset(events_path, stage="events"))
    run = None
    if run_path is not None and Path(run_path).exists():
        from grandata.io import open_run

        run = open_run(run_path, stage="raw")
    return an, run


def _skill(an: Any) -> tuple[xr.Dataset | None, str]:
    """The forecast skill of the analysis, or None and why not (said in its section)."""
    from grandata.skill import skill_dataset

    try:
        return skill_dataset(an), ""
    except ValueError as exc:  # no slip, an NME without a finite value: said in the section
        return None, str(exc)


def _headline_section(an: Any, ds: xr.Dataset, sk: xr.Dataset | None) -> Section:
    """The paper's headline numbers beside this run's, and where they differ."""
    head = headline_table(an, ds, sk)
    return Section(
        "Headline numbers: the paper and this run",
        text=["Each 'ours' column is computed from this run by the model path named in its "
              "header (DLM: discount-factor dynamic linear model / EKF; UC: statsmodels "
              "UnobservedComponents). The paper's column is its discount-filter path."],
        tables={"Paper vs this run": head}, notes=differences(an, ds))


def _figures_section(an: Any, raw: Any, frame: int) -> Section:
    """Figures 1-13 of the paper, on the paper's path."""
    from grandata.report import figures

    figs, skipped = figures.all_figures(an, run=raw, path=PAPER_PATH, frame=frame)
    caps = {stem: _caption(stem) for stem in figs}
    return Section(
        "The paper's figures (discount-filter path)",
        text=["Figures 1–13 of the paper, drawn from this run. Time in outputs (delta t)."],
        figures=figs, captions=caps,
        notes=[f"{stem} not drawn: {why}" for stem, why in skipped.items()])


def _diagnostics_section(an: Any, ds: xr.Dataset) -> Section:
    """Ljung-Box and Shapiro-Wilk of every NME over the run's stick windows."""
    from grandata.models import plot_diagnostics
    from grandata.regime import StickWindows

    burn_in = int(an.params["burn_in"])
    tree = naming.as_tree(ds)
    root = naming.root(tree)
    windows = StickWindows.from_dataset(root)
    if windows is None and "v_x" in root:  # an NME file from before the windows were stored
        windows = StickWindows.from_v_x(root["v_x"], **{k: an.params[k] for k in ("v_l", "v_s", "window")})
    # a run without a top wall has no v_x, so no offline slips and no stick windows: the
    # diagnostics then cover the whole series (after the burn-in), and the report says so
    stick = None if windows is None else windows.mask
    where = ("the stick windows (outside offline slips" if stick is not None else
             "the whole run (it has no v_x, so no offline slips and no stick windows")
    diag = diagnostics_table(ds, stick, burn_in)
    dfigs = {}
    for k in sorted(naming.outputs(tree), key=lambda k: naming.group(*k)):
        dfigs[f"diag_{naming.nme_variable(*k)}"] = plot_diagnostics(
            naming.node(tree, k)["nme"].values, stick, burn_in=burn_in,
            title=f"{naming.group(*k)}/nme")
    return Section(
        "Model diagnostics (stick windows)" if stick is not None else
        "Model diagnostics (whole run)",
        text=["Ljung-Box (no autocorrelation) and Shapiro-Wilk (normality) of the NME over "
              f"{where}, after a burn-in of {burn_in} outputs)."],
        tables={"Diagnostics": diag} if len(diag) else {}, figures=dfigs)


def _timings_section(timings: Sequence[Any]) -> Section:
    """The wall time of each stage (:class:`grandata.pipeline.StageResult`)."""
    tt = pd.DataFrame([{"stage": r.name, "seconds": r.seconds,
                        "reused": "yes" if r.reused else "no", "detail": r.detail}
                       for r in timings]).set_index("stage")
    return Section("Timings", tables={"Wall time of each stage": tt})


def _path_section(an: Any, path: str) -> Section:
    """Figures 7, 9 and 12 of the analysis on another path than the paper's."""
    from grandata.report import figures

    mp = get_path(path)
    figs, skip = {}, {}
    for stem, make in ((f"{path}_fig07_detection_counts", figures.fig7_detection_counts),
                       (f"{path}_fig09_rates", figures.fig9_rates),
                       (f"{path}_fig12_advance_notice", figures.fig12_advance_notice)):
        try:
            figs[stem] = make(an, path)
        except (ValueError, KeyError) as exc:
            skip[stem] = str(exc)
    title = f"The {mp.label} path" + (f" ({mp.long_label})" if mp.long_label else "")
    return Section(
        title, text=[f"The same analysis with the NME of {mp.about or 'the ' + mp.label + ' path'}."],
        figures=figs, captions={s: _caption(s[len(path) + 1:]) + f" ({path.upper()} path)" for s in figs},
        notes=[f"{s} not drawn: {w}" for s, w in skip.items()])


def _skill_section(sk: xr.Dataset | None, error: str = "") -> Section:
    """Forecast skill (issue 23): Molchan diagram, area skill against H, operating curves
    and the matched-point table, from :func:`grandata.skill.skill_dataset`."""
    from grandata.report import figures_skill as fs
    from grandata.skill import area_table, minus_null_table, points_table

    title = "Forecast skill: Molchan diagrams, null models, matched operating points"
    if sk is None:
        return Section(title, notes=[f"not computed: {error}"])
    figs = {"skill_molchan_H50": fs.molchan_figure(sk, 50), "skill_area_vs_horizon": fs.area_vs_horizon_figure(sk)}
    # one figure per path the analysis holds (a file of the statsmodels path alone has no
    # discount path: its section shows what it has)
    present = [p for p in model_paths() if p in sk["path"].values]
    for p in present:
        figs[f"skill_operating_curves_{p}"] = fs.operating_curves_figure(sk, p)
    others = [p for p in present if p != PAPER_PATH]
    text = [
        "Score of a measure = |NME| of that measure and path. An alarm raised at t' (score >= T) covers the next H "
        "outputs; tau = fraction of stick outputs in alarm, nu = fraction of slips missed, over every threshold; area "
        "skill = 1 - area under nu(tau) (random alarms 0.5). CIs: 90 % block bootstrap over slip cycles.",
        "References: renewal = the in-sample empirical hazard of a slip start within H given the outputs since the "
        "previous slip's end (it sees the gaps it forecasts); renewal_loo = the same forecasting each gap from the "
        "others; abs_v_x = |v_x|; random = iid alarms.",
        "Matched points: an event credits only its first slip (leader); Te_c = count peak, r_fp_0.5 = smallest T_e "
        "with r_fp <= 0.5, r_tp_0.95 = largest T_e with r_tp >= 0.95, tau = smallest T_e with an alarm fraction "
        "<= 0.1 at H = 50. The advance notice at T_e^c alone says little: read it at the matched points.",
    ]
    tables = {"Area skill [90 % CI]": area_table(sk, list(sk["horizon"].values)),
              "Area skill minus the renewal nulls [paired 90 % CI]": minus_null_table(sk),
              "Matched operating points (leader attribution, paper end rule)": points_table(sk, "leader", "paper"),
              "The same points, paper's attribution (every overlapped slip)": points_table(sk, "paper", "paper")}
    return Section(title, text=text, figures=figs, tables=tables,
                   captions={"skill_molchan_H50": "Molchan diagram at H = 50 (legend: area skill).",
                             "skill_area_vs_horizon": "Area skill against the horizon, per score, with CIs.",
                             **({f"skill_operating_curves_{PAPER_PATH}": "Operating curves, discount path."}
                                if PAPER_PATH in present else {}),
                             **{f"skill_operating_curves_{p}": f"Operating curves, {get_path(p).label} path."
                                for p in others}})


_CAPTIONS = {
    "fig01a_snapshot": "Fig. 1a: particles coloured by the sum of their contacts' normal "
                       "forces (log colour scale); black lines: contacts, width ~ force.",
    "fig01b_wall_position": "Fig. 1b: top-wall x position over the first 10,000 outputs (as in "
                            "the paper); red dots: offline slip starts.",
    "fig02_measures": "Fig. 2: v_x, f_plr and W2B0 over the first 10,000 outputs (as in the "
                      "paper), with offline slip starts.",
    "fig03_vx_samples": "Fig. 3: three slip events in |v_x|; red/green: offline start/end.",
    "fig04_fplr_samples": "Fig. 4: f_plr over the same windows.",
    "fig05_w2b0_samples": "Fig. 5: W2B0 over the same windows.",
    "fig06_detection_examples": "Fig. 6: a slip and a micro-slip with each model's NME and "
                                "detection times.",
    "fig07_detection_counts": "Fig. 7: events against T_e (a) and aftershock-adjusted (b).",
    "fig08_local_change": "Fig. 8: a W2B0-only event (local change) with f_bc.",
    "fig09_rates": "Fig. 9: true and false positive rates against T_e.",
    "fig10_Te_m_scatter": "Fig. 10: T_e^m of events detected by two measures.",
    "fig11_displacement": "Fig. 11: wall displacement during an event against T_e^m.",
    "fig12_advance_notice": "Fig. 12: median advance notice and r_a against T_e.",
    "fig13_velocity_at_detection": "Fig. 13: median |v_x| at detection against T_e.",
}


def _caption(stem: str) -> str:
    return _CAPTIONS.get(stem, stem)
