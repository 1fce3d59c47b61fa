"""The report section of the fused warning (issue 24): a ``grandata predict`` model's score
of the reported run, judged as the |NME|s are, beside them.

Given a model file (``grandata report EVENTS.nc --fused-model MODEL.json``, or a scene's
``[report] fused_model``), the section scores every output of the run with
:func:`grandata.predict.modelfile.score_dataset` (the same numbers as ``grandata predict
score`` and the live ``RUN.fused.nc``) and tabulates the area skill of the Molchan diagram
(:mod:`grandata.skill.molchan`) at the model's horizon and at H = 50 and 100, with 90 %
block-bootstrap intervals over slip cycles, of: the fused score, every |NME| of the file,
and the two renewal nulls (in-sample and leave-one-out, :func:`grandata.skill.renewal_score`).
All scores share the slips and the bootstrap's seed, so their resamples are paired: the
section also gives fused - best |NME| and fused - renewal (leave-one-out) with paired
intervals.

Whether the numbers are held out is said, not assumed: the model file lists the run folders
it was trained on; a report of one of them is marked *in-sample* (judged by path: a copy of
a training run elsewhere is not recognised, so the text names the training runs).
"""
from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from grandata import naming
from grandata.report.figure_common import COLOR
from grandata.report.figures_skill import molchan_axes
from grandata.report.html import Section

__all__ = ["FusedSkill", "fused_skill", "fused_section", "load_for_report", "report_section",
           "REPORT_HORIZONS"]

#: horizons of the section beside the model's own
REPORT_HORIZONS = (50, 100)
FUSED = "fused warning"
RENEWAL, RENEWAL_LOO = "renewal (in-sample)", "renewal (leave-one-out)"


@dataclass
class FusedSkill:
    """The fused score of a run and the skill table of the section.

    Attributes
    ----------
    score
        The fused score of every output (``fused_score``, from ``score_dataset``).
    slips
        (n, 2) closed [start, end] of the offline slips.
    table
        Area skill per score (rows) and horizon: columns ``(H, "area" | "low" | "high")``.
    paired
        Rows ``"fused - best |NME|"`` and ``"fused - renewal (leave-one-out)"``:
        ``(H, "delta" | "low" | "high" | "best")``.
    curves
        ``{H: {row: (tau, nu)}}`` Molchan curves of the fused score, the best |NME| and
        the leave-one-out renewal null at each horizon.
    """

    score: np.ndarray
    slips: np.ndarray
    table: pd.DataFrame
    paired: pd.DataFrame
    curves: dict[int, dict[str, tuple[np.ndarray, np.ndarray]]]


def _scores(an: Any, fused: np.ndarray) -> dict[str, np.ndarray]:
    """The scores of the table: the fused one, then |NME| of every key of the analysis."""
    tree = naming.as_tree(an.source)
    out = {FUSED: fused}
    for k in an.keys:
        out[f"|NME| {naming.group(*k)}"] = np.abs(np.asarray(naming.node(tree, k)["nme"].values, float))
    return out


def fused_skill(an: Any, model: Any, *, horizons: Sequence[int] | None = None,
                n_boot: int = 1000, level: float = 0.9, seed: int = 0) -> FusedSkill:
    """Score the analysed run with ``model`` and judge it beside the run's |NME|s.

    Parameters
    ----------
    an
        An :class:`grandata.events.EventAnalysis` holding its events tree (``an.source``).
    model
        A :class:`grandata.predict.modelfile.FusedModel` (``load_model``).
    horizons
        Alarm horizons; default the model's own and :data:`REPORT_HORIZONS`.
    n_boot, level, seed
        The block bootstrap over slip cycles (:func:`grandata.skill.bootstrap_area`).

    Raises
    ------
    ValueError
        The run has no slip (nothing to forecast), or the model needs a series the file
        does not hold (named).
    """
    from grandata.predict.evaluate import paired_difference
    from grandata.predict.modelfile import score_dataset
    from grandata.skill import alarm_windows, bootstrap_area, renewal_score
    from grandata.skill.molchan import molchan_of

    if an.source is None:
        raise ValueError("events: the analysis holds no dataset; pass EVENTS.nc")
    slips = an.slips[["start", "end"]].to_numpy(np.int64)
    if len(slips) == 0:
        raise ValueError("events: the run has no offline slip; the fused warning's skill is undefined")
    fused = score_dataset(model, an.source)["fused_score"].values.astype(float)
    n = fused.size
    hs = sorted({int(model.horizon), *(int(h) for h in (horizons or REPORT_HORIZONS))})
    hs = [h for h in hs if h < n]
    rows: dict[str, dict[tuple[int, str], float]] = {}
    paired: dict[str, dict[tuple[int, str], Any]] = {"fused - best |NME|": {},
                                                    "fused - renewal (leave-one-out)": {}}
    curves: dict[int, dict[str, tuple[np.ndarray, np.ndarray]]] = {}
    judged = _scores(an, fused)  # read once: only the renewal nulls depend on H
    for h in hs:
        scores = {**judged, RENEWAL: renewal_score(n, slips, h),
                  RENEWAL_LOO: renewal_score(n, slips, h, leave_one_out=True)}
        samples, windows = {}, {}
        for name, s in scores.items():
            try:
                w = alarm_windows(s, slips, h)
            except ValueError:  # no finite value, or no slip after H: not judged
                rows.setdefault(name, {}).update({(h, c): np.nan for c in ("area", "low", "high")})
                continue
            a, lo, hi, smp = bootstrap_area(w, n_boot=n_boot, level=level, seed=seed,
                                            return_samples=True)
            rows.setdefault(name, {}).update({(h, "area"): a, (h, "low"): lo, (h, "high"): hi})
            samples[name], windows[name] = smp, w
        nmes = [k for k in samples if k.startswith("|NME|")]
        best = max(nmes, key=lambda k: rows[k][(h, "area")]) if nmes else None
        for label, ref in (("fused - best |NME|", best), ("fused - renewal (leave-one-out)", RENEWAL_LOO)):
            if ref is None or FUSED not in samples or ref not in samples:
                paired[label].update({(h, "delta"): np.nan, (h, "low"): np.nan, (h, "high"): np.nan,
                                      (h, "best"): ref or ""})
                continue
            lo, hi = paired_difference(samples[FUSED], samples[ref], level)
            paired[label].update({(h, "delta"): rows[FUSED][(h, "area")] - rows[ref][(h, "area")],
                                  (h, "low"): lo, (h, "high"): hi, (h, "best"): ref})
        curves[h] = {}
        for name in (FUSED, best, RENEWAL_LOO):
            if name in windows:
                m = molchan_of(windows[name])
                curves[h][name] = (m["tau"].values, m["nu"].values)
    table = pd.DataFrame.from_dict(rows, orient="index")
    table.columns = pd.MultiIndex.from_tuples(table.columns)
    pt = pd.DataFrame.from_dict(paired, orient="index")
    pt.columns = pd.MultiIndex.from_tuples(pt.columns)
    return FusedSkill(fused, slips, table, pt, curves)


def _in_sample(an: Any, model: Any) -> tuple[bool, list[str]]:
    """(the reported run is one the model was trained on, by path; the training runs)."""
    runs = [str(r) for r in model.train_info.get("runs", [])]
    src = an.source.encoding.get("source") if an.source is not None else None
    if not src:
        return False, runs
    here = {os.path.realpath(src), os.path.realpath(Path(src).parent)}
    mine = set()
    for r in runs:
        p = Path(r)
        mine |= {os.path.realpath(p), os.path.realpath(p / "events.nc")}
    return bool(here & mine), runs


def _fmt(a: float, lo: float, hi: float, signed: bool = False) -> str:
    if not np.isfinite(a):
        return "-"
    f = "{:+.2f}" if signed else "{:.2f}"
    return f"{f.format(a)} [{f.format(lo)}, {f.format(hi)}]"


def _tables(sk: FusedSkill) -> dict[str, pd.DataFrame]:
    hs = sorted({h for h, _ in sk.table.columns})
    area = pd.DataFrame({f"H = {h}": [_fmt(*(r[(h, c)] for c in ("area", "low", "high")))
                                      for _, r in sk.table.iterrows()] for h in hs},
                        index=sk.table.index)
    diff = pd.DataFrame({f"H = {h}": [(_fmt(*(r[(h, c)] for c in ("delta", "low", "high")), signed=True)
                                       + (f" ({r[(h, 'best')]})" if i == 0 and r[(h, "best")] else ""))
                                      for i, (_, r) in enumerate(sk.paired.iterrows())] for h in hs},
                        index=sk.paired.index)
    return {"Area skill [90 % CI] of the fused score beside the |NME|s and the renewal nulls": area,
            "Paired differences of area skill [90 % CI]": diff}


def _score_figure(sk: FusedSkill, n_show: int = 10_000) -> Figure:
    fig = Figure(figsize=(9.0, 2.8))
    ax = fig.add_subplot()
    s = sk.score[:n_show]
    ax.plot(np.arange(s.size), s, lw=0.6, color="tab:purple")
    starts = sk.slips[sk.slips[:, 0] < s.size, 0]
    ax.plot(starts, np.ones(starts.size), "v", ms=4, color="tab:red", label="offline slip start")
    ax.set_ylim(0, 1.05)
    ax.set_xlabel("output")
    ax.set_ylabel("fused score")
    ax.legend(fontsize=7, loc="upper right")
    fig.tight_layout()
    return fig


def _molchan_figure(sk: FusedSkill, h: int) -> Figure:
    fig = Figure(figsize=(4.8, 4.4))
    ax = fig.add_subplot()
    styles = {FUSED: ("tab:purple", "-"), RENEWAL_LOO: ("dimgray", "--")}
    for name, (tau, nu) in sk.curves[h].items():
        c, ls = styles.get(name, (COLOR.get(name.split("/")[-1], "tab:blue"), ":"))
        a = sk.table.loc[name, (h, "area")]
        ax.step(tau, nu, where="post", color=c, ls=ls, label=f"{name} {a:.2f}")
    molchan_axes(ax, h)
    fig.tight_layout()
    return fig


def fused_section(an: Any, model: Any, model_path: str | os.PathLike, *, sha256: str = "",
                  **kw: Any) -> Section:
    """The report section (see the module docstring). ``kw`` go to :func:`fused_skill`."""
    sk = fused_skill(an, model, **kw)
    inside, runs = _in_sample(an, model)
    h = int(model.horizon)
    name = Path(model_path).name
    text = [
        f"Model {name}{f' (SHA-256 {sha256[:12]})' if sha256 else ''}: logistic on "
        f"{len(model.model.features)} causal features, P(a slip starts within H = {h} outputs); "
        f"scored on every output of this run (the numbers of `grandata predict score` and of a live "
        f"run's RUN.fused.nc).",
        "Area skill = 1 - area under nu(tau) (random alarms 0.5), at H = the model's horizon and the "
        "report's 50 and 100; 90 % block bootstrap over slip cycles, the same resamples for every "
        "score (paired differences).",
    ]
    notes = []
    if inside:
        notes.append("In-sample: this run is one the model was trained on; its skill here says "
                     "nothing about runs it has not seen (score a held-out seed).")
    else:
        notes.append("This run's file is not among the model's training runs (by path: "
                     + (", ".join(runs) if runs else "none recorded") + "); held out only if it "
                     "is also another seed.")
    hm = h if h in sk.curves else min(sk.curves)  # the model's horizon, if the run is longer
    figs = {"fused_score": _score_figure(sk), f"fused_molchan_H{hm}": _molchan_figure(sk, hm)}
    captions = {"fused_score": "The fused score over the first 10,000 outputs; red: offline slip starts.",
                **{k: "Molchan diagram of the fused score, the best |NME| and the leave-one-out "
                      "renewal null (legend: area skill)." for k in figs if k.startswith("fused_molchan")}}
    return Section(f"Fused warning ({name})", text=text, figures=figs, tables=_tables(sk),
                   notes=notes, captions=captions)


def load_for_report(path: str | os.PathLike) -> tuple[Any, str]:
    """The model file and its SHA-256 (a file that is not a model: one-line error)."""
    from grandata.io.atomic import file_sha256
    from grandata.predict.modelfile import load_model

    sha = file_sha256(path) if Path(path).is_file() else ""
    return load_model(path), sha


def report_section(an: Any, model_file: str | os.PathLike | None) -> list[Section]:
    """The section of ``model_file`` for :func:`grandata.report.build.build_report` (none
    without a model file). A file that is not a model is refused (:class:`ModelFileError`,
    one line); a run without slips gets a section saying so, and the report is written."""
    if model_file is None:
        return []
    model, sha = load_for_report(model_file)
    if len(an.slips) == 0:
        return [Section(f"Fused warning ({Path(model_file).name})",
                        notes=["not computed: the run has no offline slip; there is nothing "
                               "to forecast (forecast skill undefined)"])]
    return [fused_section(an, model, model_file, sha256=sha)]
