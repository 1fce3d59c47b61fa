"""From a scene file to the paper's analysis: the graph of exactly what the scene asks for.

A scene (TOML, see :mod:`grandata.sim.scene`) names the simulation and, optionally, what to
compute from it::

    [measures]
    names = ["v_x", "f_plr", "w2b0", "f_bc"]

    [models.v_x]                 # one table per measure to model; keys of ModelSpec
    trend = "level"
    harmonics = 2
    delta = 0.6
    paths = ["dlm", "uc"]        # discount filter / EKF, and statsmodels UnobservedComponents

    [events]                     # offline rule, online detector and the T_e scan
    T_e = "auto"                 # per NME: 200 geometric thresholds over its own scale

    [report]
    figures = true

:func:`plan` turns it into a :class:`Plan` (what is computed, and what each stage needs);
:func:`run` executes the plan stage by stage. Each stage writes its netCDF output in the
output folder (``run.nc``, ``measures.nc``, ``nme.nc``, ``events.nc``, then ``report/``);
every output records the fingerprint of its parameters and of its input in the global
attribute ``grandata_fingerprint`` (and the parameters, in clear, in ``grandata_params``).
Re-running reuses an output whose fingerprint matches and recomputes it otherwise, so
changing a model's delta recomputes the models, events and report, not the simulation or
the measures.

Only what is asked is computed: a scene asking for ``v_x`` alone never builds a force
network (the measures registry reads only the raw variables a measure needs), a scene with
no ``uc`` path never fits statsmodels, and one with no ``[models]`` stops after the measures.
"""
from __future__ import annotations

import hashlib
import json
import os
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Callable, Mapping

import numpy as np
import xarray as xr

__all__ = ["Plan", "StageResult", "plan", "run", "fingerprint"]

#: measures the models need as inputs besides themselves (stick windows come from v_x)
_ALWAYS_WITH_MODELS = ("v_x", "wall_x")


@dataclass
class StageResult:
    """What one stage did: its output, whether it was reused, and how long it took."""

    name: str
    path: Path | None
    reused: bool
    seconds: float
    detail: str = ""


@dataclass
class Plan:
    """What a scene asks for, resolved: the inputs of every stage.

    Attributes
    ----------
    scene_path
        The scene file.
    simulation
        The simulation parameters (everything the run depends on), as a plain dict.
    measures
        Measure names to compute (in the registry's order).
    models
        ``{measure: {"spec": {...ModelSpec keys...}, "paths": [...]}}``.
    events
        Keyword arguments of the events analysis.
    report
        Whether to write the report, and its options.
    """

    scene_path: Path
    simulation: dict[str, Any]
    measures: list[str]
    models: dict[str, dict[str, Any]] = field(default_factory=dict)
    events: dict[str, Any] | None = None
    report: dict[str, Any] | None = None

    def describe(self) -> str:
        lines = [f"scene {self.scene_path}", f"  measures: {', '.join(self.measures)}"]
        for m, cfg in self.models.items():
            lines.append(f"  model {m}: {cfg['spec']} paths={cfg['paths']}")
        lines.append(f"  events: {'yes' if self.events is not None else 'no'}")
        lines.append(f"  report: {'yes' if self.report is not None else 'no'}")
        return "\n".join(lines)


def fingerprint(stage: str, params: Mapping[str, Any], upstream: str = "") -> str:
    """Stable hash of a stage's parameters and of its input's fingerprint."""
    blob = json.dumps({"stage": stage, "params": params, "upstream": upstream},
                      sort_keys=True, default=_json_default)
    return hashlib.sha256(blob.encode()).hexdigest()[:20]


def _json_default(obj: Any) -> Any:
    if isinstance(obj, (np.floating, np.integer)):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, Path):
        return str(obj)
    if hasattr(obj, "__dataclass_fields__"):
        return asdict(obj)
    return str(obj)


# ---------------------------------------------------------------------------- planning
def plan(scene_path: str | os.PathLike) -> Plan:
    """Read a scene file and resolve what it asks for."""
    from grandata.sim.scene import load_scene

    scene = load_scene(scene_path)
    extra = getattr(scene, "extra", {}) or {}
    models_cfg = dict(extra.get("models", {}) or {})
    requested = list((extra.get("measures") or {}).get("names", ["v_x"]))
    models: dict[str, dict[str, Any]] = {}
    for measure, cfg in models_cfg.items():
        cfg = dict(cfg)
        paths = list(cfg.pop("paths", ["dlm", "uc"]))
        bad = set(paths) - {"dlm", "uc"}
        if bad:
            raise ValueError(f"{scene_path}: [models.{measure}] paths {sorted(bad)} unknown; "
                             f"use 'dlm' and/or 'uc'")
        if measure not in requested:
            raise ValueError(f"{scene_path}: [models.{measure}] models a measure that "
                             f"[measures] names does not list ({requested})")
        models[measure] = {"spec": cfg, "paths": paths}
    names = list(requested)
    if models:
        names += [m for m in _ALWAYS_WITH_MODELS if m not in names]
    from grandata.measures import registry as _registry

    try:
        _registry.resolve_names(names)
    except ValueError as exc:
        raise ValueError(f"{scene_path}: [measures] {exc}") from None
    order = [m for m in _registry.REGISTRY if m in names]
    events = extra.get("events")
    if events is None and models:
        events = {}
    report = extra.get("report")
    if report is None and events is not None:
        report = {}
    if report is not None and report.get("enabled", True) is False:
        report = None
    return Plan(scene_path=Path(scene_path), simulation=scene.fingerprint_params(),
                measures=order, models=models, events=events, report=report)


# ---------------------------------------------------------------------------- running
def _stored_fingerprint(path: Path) -> str | None:
    if not path.exists():
        return None
    import netCDF4

    try:
        with netCDF4.Dataset(path) as nc:
            return getattr(nc, "grandata_fingerprint", None)
    except OSError:
        return None


def _say(msg: str, quiet: bool) -> None:
    if not quiet:
        print(msg, file=sys.stderr, flush=True)


def _stage(name: str, out: Path, fp: str, make: Callable[[], str], results: list,
           quiet: bool, force: bool) -> None:
    t0 = time.perf_counter()
    if not force and _stored_fingerprint(out) == fp:
        results.append(StageResult(name, out, True, time.perf_counter() - t0, "reused"))
        _say(f"[{name}] up to date: {out}", quiet)
        return
    if out.exists():
        _say(f"[{name}] inputs or parameters changed: recomputing {out}", quiet)
        out.unlink()
    _say(f"[{name}] computing {out.name} ...", quiet)
    detail = make()
    dt = time.perf_counter() - t0
    results.append(StageResult(name, out, False, dt, detail or ""))
    _say(f"[{name}] done in {dt:.1f} s{': ' + detail if detail else ''}", quiet)


def run(scene_path: str | os.PathLike, out_dir: str | os.PathLike, *, force: bool = False,
        quiet: bool = False, frames: int | None = None) -> list[StageResult]:
    """Execute the plan of a scene in ``out_dir``; return what each stage did.

    Parameters
    ----------
    scene_path
        The scene file (TOML).
    out_dir
        Where the outputs go (created).
    force
        Recompute every stage even if its output is up to date.
    quiet
        No progress messages.
    frames
        Override the scene's number of output frames (quick looks, tests).
    """
    p = plan(scene_path)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    results: list[StageResult] = []

    sim_params = dict(p.simulation)
    if frames is not None:
        sim_params["frames"] = int(frames)
    fp_run = fingerprint("simulate", sim_params)
    run_path = out / "run.nc"
    _stage("simulate", run_path, fp_run,
           lambda: _simulate(p, run_path, fp_run, frames, quiet), results, quiet, force)

    fp_meas = fingerprint("measures", {"names": p.measures}, fp_run)
    meas_path = out / "measures.nc"
    _stage("measures", meas_path, fp_meas,
           lambda: _measures(p, run_path, meas_path, fp_meas, quiet), results, quiet, force)
    last, fp_last = meas_path, fp_meas

    if p.models:
        fp_mod = fingerprint("models", p.models, fp_meas)
        nme_path = out / "nme.nc"
        _stage("models", nme_path, fp_mod,
               lambda: _models(p, meas_path, nme_path, fp_mod, quiet), results, quiet,
               force)
        last, fp_last = nme_path, fp_mod

    if p.events is not None:
        fp_ev = fingerprint("events", p.events, fp_last)
        ev_path = out / "events.nc"
        _stage("events", ev_path, fp_ev,
               lambda: _events(p, last, ev_path, fp_ev), results, quiet, force)
        last, fp_last = ev_path, fp_ev

    if p.report is not None:
        t0 = time.perf_counter()
        from grandata.report.build import build_report

        html = build_report(run_path, last, out / "report", timings=results,
                            options=p.report, scene_path=p.scene_path, progress=not quiet)
        results.append(StageResult("report", html, False, time.perf_counter() - t0))
        _say(f"[report] {html}", quiet)
    _write_manifest(out, p, results)
    return results


def _write_manifest(out: Path, p: Plan, results: list[StageResult]) -> None:
    manifest = {"scene": str(p.scene_path), "plan": {"measures": p.measures,
                                                    "models": p.models,
                                                    "events": p.events, "report": p.report},
                "stages": [{"name": r.name, "path": str(r.path), "reused": r.reused,
                            "seconds": round(r.seconds, 3), "detail": r.detail}
                           for r in results]}
    tmp = out / "pipeline.json.tmp"
    tmp.write_text(json.dumps(manifest, indent=1, default=_json_default))
    os.replace(tmp, out / "pipeline.json")


def _tag(ds: xr.Dataset, fp: str, params: Mapping[str, Any], stage: str) -> xr.Dataset:
    ds = ds.copy()
    ds.attrs["grandata_fingerprint"] = fp
    ds.attrs[f"grandata_params_{stage}"] = json.dumps(params, sort_keys=True,
                                                      default=_json_default)
    hist = ds.attrs.get("history", "")
    ds.attrs["history"] = (hist + "\n" if hist else "") + \
        f"{time.strftime('%Y-%m-%dT%H:%M:%SZ', time.gmtime())}: grandata {stage}"
    return ds


def _simulate(p: Plan, run_path: Path, fp: str, frames: int | None, quiet: bool) -> str:
    from grandata.io import parts_dir
    from grandata.sim import simulate

    # a run killed earlier (pipeline interrupted) left its parts and checkpoints: continue it
    # (simulate refuses if the scene differs from the one the run was started with)
    resume = parts_dir(run_path).exists()
    simulate(p.scene_path, run_path, frames=frames, progress=not quiet, resume=resume,
             extra_attrs={"grandata_fingerprint": fp})
    import netCDF4

    with netCDF4.Dataset(run_path) as nc:
        return f"{len(nc.dimensions['time'])} frames, {len(nc.dimensions['particle'])} particles"


def _measures(p: Plan, run_path: Path, out: Path, fp: str, quiet: bool) -> str:
    from grandata.io import open_run, write_dataset
    from grandata.measures import evaluate

    raw = open_run(run_path)
    # evaluate = compute(), window by window: memory flat in the run's length
    ds = evaluate(raw, names=p.measures, progress=not quiet)
    write_dataset(_tag(ds, fp, {"names": p.measures}, "measures"), out)
    return f"{', '.join(p.measures)} over {raw.sizes['time']} frames"


def _models(p: Plan, meas_path: Path, out: Path, fp: str, quiet: bool) -> str:
    from grandata.progress import tqdm

    from grandata.io import write_dataset
    from grandata.models import run_dataset

    with xr.open_dataset(meas_path) as src:
        ds = src.load()
    jobs = [(m, path) for m, cfg in p.models.items() for path in cfg["paths"]]
    for m, path in tqdm(jobs, desc="models", unit="model", disable=quiet):
        ds = run_dataset(ds, {m: dict(p.models[m]["spec"])}, paths={m: (path,)})
    write_dataset(_tag(ds, fp, p.models, "models"), out)
    return ", ".join(f"{m} ({'+'.join(cfg['paths'])})" for m, cfg in p.models.items())


def _events(p: Plan, in_path: Path, out: Path, fp: str) -> str:
    from grandata.events import analyze
    from grandata.io import write_dataset

    with xr.open_dataset(in_path) as src:
        ds = src.load()
    result = analyze(ds, **(p.events or {}))
    write_dataset(_tag(result.to_dataset(ds), fp, p.events or {}, "events"), out)
    return f"{len(result.slips)} offline slips; NME keys {', '.join(result.keys)}"
