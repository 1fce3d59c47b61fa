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
    frame = 0                    # the snapshot of fig. 1a

Every table is typed and checked when the scene is loaded (:mod:`grandata.config`), so a
misspelt key fails before the simulation starts.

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
from typing import Any
from collections.abc import Callable, Mapping

import numpy as np
import xarray as xr

from grandata.config import MODEL_INPUTS, Config, ModelTable, SceneError, load_config
from grandata.events.params import EventParams
from grandata.report.options import ReportOptions
from grandata.schema import parts_dir

__all__ = ["Plan", "StageResult", "plan", "run", "fingerprint"]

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
    config
        The scene, every table typed and checked (:func:`grandata.config.load_config`).
    measures
        Measure names to compute (in the registry's order).
    models
        ``{measure: ModelTable}`` (empty: the flow stops after the measures).
    events
        Parameters of the events analysis (None: no events stage). Their offline rule
        also finds the stick windows of the models stage.
    report
        Options of the report (None: no report).
    """

    config: Config
    measures: list[str]
    models: dict[str, ModelTable] = field(default_factory=dict)
    events: EventParams | None = None
    report: ReportOptions | None = None

    @property
    def scene_path(self) -> Path:
        """The scene file."""
        return Path(self.config.path) if self.config.path else Path(self.config.scene.name)

    @property
    def simulation(self) -> dict[str, Any]:
        """The simulation parameters (everything the run depends on), as a plain dict."""
        return self.config.scene.fingerprint_params()

    def params(self, stage: str) -> Any:
        """The parameters of a stage as plain values (fingerprints, manifest)."""
        if stage == "measures":
            return {"names": self.measures}
        if stage == "models":
            rule = (self.events or EventParams()).offline_rule
            return {**{m: t.to_dict() for m, t in self.models.items()}, "stick_windows": rule}
        if stage == "events":
            return self.events.to_dict() if self.events is not None else None
        return asdict(self.report) if self.report is not None else None

    def describe(self) -> str:
        lines = [f"scene {self.scene_path}", f"  measures: {', '.join(self.measures)}"]
        for m, t in self.models.items():
            lines.append(f"  model {m}: {t.spec} paths={list(t.paths)}")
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
    """Read a scene file, check every table (:func:`grandata.config.load_config`) and resolve
    what it asks for. A bad table or key fails here, before anything runs."""
    from grandata.measures import registry as _registry

    config = load_config(scene_path)
    config.check_models_computed()
    names = list(config.computed_measures)
    if config.models:
        names += [m for m in MODEL_INPUTS if m not in names]
    order = [m for m in _registry.REGISTRY if m in names]
    events = config.events
    if events is None and config.models:
        events = EventParams()
    report = config.report
    if report is None and events is not None:
        report = ReportOptions()
    if report is not None and not report.enabled:
        report = None
    if report is not None and report.fused_model is not None:
        from grandata.predict.modelfile import load_model  # before any stage runs

        try:
            load_model(report.fused_model)
        except ValueError as exc:
            raise SceneError(f"{config.where}[report] fused_model: {exc}") from None
    return Plan(config=config, measures=order, models=dict(config.models), events=events,
                report=report)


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
        # the old output stays in place until the new one replaces it, complete
        _say(f"[{name}] inputs or parameters changed: recomputing {out}", quiet)
    _say(f"[{name}] computing {out.name} ...", quiet)
    detail = make()
    dt = time.perf_counter() - t0
    results.append(StageResult(name, out, False, dt, detail or ""))
    _say(f"[{name}] done in {dt:.1f} s{': ' + detail if detail else ''}", quiet)


def run(scene_path: str | os.PathLike, out_dir: str | os.PathLike, *, force: bool = False,
        quiet: bool = False, frames: int | None = None, scheduler: Any = None,
        workers: int | None = None, chunk_cache_mb: float | None = None) -> list[StageResult]:
    """Execute the plan of a scene in ``out_dir``; return what each stage did.

    Parameters
    ----------
    scene_path
        The scene file (TOML).
    out_dir
        Where the outputs go (created). The folder is locked while the pipeline runs: a
        second pipeline into it is refused (:class:`grandata.io.atomic.OutputBusy`).
    force
        Recompute every stage even if its output is up to date.
    quiet
        No progress messages.
    frames
        Override the scene's number of output frames (quick looks, tests).
    scheduler, workers
        Where the measures (time chunks) and the models (one task per measure and path)
        run (:func:`grandata.scheduler.use_scheduler`): None keeps each stage's default
        (threads for the measures, one fit after the other for the models); else
        ``"threads"``, ``"synchronous"``, ``"processes"``, ``"local"``, an address
        ``"tcp://HOST:PORT"``, a :class:`dask.distributed.Client`, or a
        :class:`~grandata.scheduler.Scheduler` in use. One scheduler serves both stages
        (a LocalCluster is started once). The simulation runs here (``grandata simulate``
        under MPI for large layers); the events and the report are quick.
    chunk_cache_mb
        HDF5 chunk cache per variable read by the measures (default
        :data:`grandata.scheduler.DEFAULT_CHUNK_CACHE_MB`), here and in every worker.
    """
    from contextlib import nullcontext

    from grandata.scheduler import DEFAULT_CHUNK_CACHE_MB, WorkerSettings, use_scheduler

    settings = WorkerSettings(chunk_cache_mb=chunk_cache_mb or DEFAULT_CHUNK_CACHE_MB)
    p = plan(scene_path)  # the scene checked before a cluster is started
    out = Path(out_dir)
    from grandata.io.atomic import output_lock, refuse_inputs, write_errors

    refuse_inputs([out / n for n in ("run.nc", "measures.nc", "nme.nc", "events.nc",
                                     "pipeline.json")], [p.scene_path])

    with write_errors(out):
        out.mkdir(parents=True, exist_ok=True)
    ctx = (nullcontext(None) if scheduler is None and workers is None
           else use_scheduler(scheduler, workers, settings=settings))
    with output_lock(out, folder=True), ctx as sch:  # one pipeline per folder
        return _run(p, out, force=force, quiet=quiet, frames=frames, sch=sch,
                    settings=settings)


#: outputs per offline slip of the shipped scenes, measured (docs/guide/demo.md, "How long a run must be"):
#: demo 18 slips in 50,000 outputs; paper 15.5 per 1e4 outputs (benchmarks/results)
OUTPUTS_PER_SLIP: dict[str, int] = {"demo": 2800, "paper": 650}
#: slips below which the slip-based results (r_tp, advance notice, ...) say little
MIN_SLIPS = 3


def _check_length(p: Plan, frames: int | None) -> None:
    """Warn before simulating when the run is too short for the slips the analysis needs."""
    import warnings

    name = p.config.scene.name
    n = int(frames or p.config.scene.protocol.frames)
    per = OUTPUTS_PER_SLIP.get(name)
    if per is None or p.events is None or n >= MIN_SLIPS * per:
        return
    warnings.warn(f"{n} outputs of the {name} scene: it slips about once per {per} outputs, "
                  f"so expect {n / per:.1f} offline slip(s) -- too few for the slip-based "
                  f"results (r_tp, advance notice, r_a, figs. 3-6, 9, 12, 13); record at least "
                  f"{MIN_SLIPS * per} frames (--frames) for {MIN_SLIPS}", UserWarning,
                  stacklevel=4)


def _run(p: Plan, out: Path, *, force: bool, quiet: bool, frames: int | None, sch: Any,
         settings: Any) -> list[StageResult]:
    results: list[StageResult] = []
    _check_length(p, frames)

    sim_params = dict(p.simulation)
    if frames is not None:
        sim_params["frames"] = int(frames)
    fp_run = fingerprint("simulate", sim_params)
    run_path = out / "run.nc"
    _stage("simulate", run_path, fp_run,
           lambda: _simulate(p, run_path, fp_run, frames, quiet), results, quiet, force)

    fp_meas = fingerprint("measures", p.params("measures"), fp_run)
    meas_path = out / "measures.nc"
    _stage("measures", meas_path, fp_meas,
           lambda: _measures(p, run_path, meas_path, fp_meas, quiet, sch, settings), results,
           quiet, force)
    last, fp_last = meas_path, fp_meas

    if p.events is not None and p.events.needs_period:
        # m = "period" / window = "periods": one and two periods of v_x's stick oscillation,
        # known now that the measures are (every later stage uses the same numbers)
        from grandata.io import load_dataset as _load

        p.events = p.events.resolve(_load(meas_path)["v_x"].values)
        _say(f"[events] m = {p.events.m}, window = {p.events.window} (one and two periods of "
             f"the stick oscillation of v_x)", quiet)

    if p.models:
        fp_mod = fingerprint("models", p.params("models"), fp_meas)
        nme_path = out / "nme.nc"
        _stage("models", nme_path, fp_mod,
               lambda: _models(p, meas_path, nme_path, fp_mod, quiet, sch), results, quiet,
               force)
        last, fp_last = nme_path, fp_mod

    if p.events is not None:
        fp_ev = fingerprint("events", p.params("events"), fp_last)
        ev_path = out / "events.nc"
        _stage("events", ev_path, fp_ev,
               lambda: _events(p, last, ev_path, fp_ev), results, quiet, force)
        last, fp_last = ev_path, fp_ev
        import xarray as _xr

        with _xr.open_dataset(ev_path, decode_times=False) as _e:
            if "v_x" in _e and _e.sizes.get("event_slip", 0) == 0:
                import warnings

                warnings.warn(f"no offline slip in the {_e.sizes['time']} outputs of this run: "
                              f"the slip-based results are empty (see docs/guide/demo.md, "
                              f"'How long a run must be')", UserWarning, stacklevel=3)

    if p.report is not None:
        t0 = time.perf_counter()
        from grandata.report.build import build_report, open_inputs

        events, run = open_inputs(last, run_path)
        html = build_report(events, out / "report", run=run, timings=results,
                            options=p.report, scene_path=p.scene_path, progress=not quiet,
                            overwrite=True)  # the pipeline's own report, redone every run
        results.append(StageResult("report", html, False, time.perf_counter() - t0))
        _say(f"[report] {html}", quiet)
    _write_manifest(out, p, results)
    return results


def _write_manifest(out: Path, p: Plan, results: list[StageResult]) -> None:
    manifest = {"scene": str(p.scene_path),
                "plan": {stage: p.params(stage) for stage in ("measures", "models", "events", "report")},
                "stages": [{"name": r.name, "path": str(r.path), "reused": r.reused,
                            "seconds": round(r.seconds, 3), "detail": r.detail}
                           for r in results]}
    from grandata.io.atomic import atomic_output

    with atomic_output(out / "pipeline.json", overwrite=True) as tmp:
        tmp.write_text(json.dumps(manifest, indent=1, default=_json_default))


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
    import netCDF4

    from grandata.sim import simulate
    from grandata.sim.driver import checkpoint_dir
    from grandata.sim.estimate import estimate_output

    _say(f"[simulate] {estimate_output(p.config.scene, frames or p.config.scene.protocol.frames).line()}",
         quiet)
    # a run killed earlier (pipeline interrupted) left its parts and checkpoints (or only its
    # checkpoints, if killed before the first frame): continue it (simulate refuses if the
    # scene differs from the one the run was started with)
    scene = p.config.scene
    live = None
    if scene.store.frames != "all":
        # a scene that keeps only some frames runs the live analysis: the measures of every
        # frame are computed while it exists (grandata.live), the measures stage reuses them
        from grandata.live import live_config

        live = live_config(p.config, echo=False)
        live.measures = list(p.measures)  # every measure the later stages read
        resume = live.frames_done(run_path) > 0
    else:
        resume = parts_dir(run_path).exists() or checkpoint_dir(run_path).exists()
    if run_path.exists():
        resume = False  # a finished run of other parameters: replaced once the new one is
    # complete (overwrite: built beside it; refused, failed or interrupted: the old one kept)
    simulate(scene, run_path, frames=frames, progress=not quiet, resume=resume,
             extra_attrs={"grandata_fingerprint": fp}, live=live, overwrite=True)
    with netCDF4.Dataset(run_path) as nc:
        return f"{len(nc.dimensions['time'])} frames, {len(nc.dimensions['particle'])} particles"


def _measures(p: Plan, run_path: Path, out: Path, fp: str, quiet: bool, sch: Any,
              settings: Any) -> str:
    from grandata.measures.stage import measure_file

    if p.config.scene.store.frames != "all":
        return _live_measures(p, run_path, out, fp)

    ds = measure_file(run_path, out, p.measures, progress=not quiet, scheduler=sch,
                      chunk_cache_mb=settings.chunk_cache_mb, overwrite=True,
                      tag=lambda m: _tag(m, fp, p.params("measures"), "measures"))
    return f"{', '.join(p.measures)} over {ds.sizes['time']} frames"


def _live_measures(p: Plan, run_path: Path, out: Path, fp: str) -> str:
    """The measures of a live run (computed while it ran), as the measures stage's output."""
    from grandata.io import load_dataset, write_dataset
    from grandata.live import live_paths

    src = live_paths(run_path)["measures"]
    if not src.exists():
        raise FileNotFoundError(f"{src}: the live measures of {run_path} are missing (the run "
                                f"keeps only some frames, so they cannot be recomputed from it)")
    m = load_dataset(src)  # time as stored (tau_c), not its CF reading
    missing = [n for n in p.measures if n not in m]
    if missing:
        raise ValueError(f"{src}: the live run did not compute {missing}; its scene's "
                         f"[measures] must list them")
    ds = m[list(p.measures)]
    write_dataset(_tag(ds, fp, p.params("measures"), "measures"), out, overwrite=True)
    return f"{', '.join(p.measures)} over {ds.sizes['time']} frames (computed live)"


def _models(p: Plan, meas_path: Path, out: Path, fp: str, quiet: bool, sch: Any) -> str:
    from grandata.models import model_file

    rule = (p.events or EventParams()).offline_rule
    model_file(meas_path, out, models=p.models, rule=rule, progress=not quiet, scheduler=sch,
               overwrite=True, tag=lambda ds: _tag(ds, fp, p.params("models"), "models"))
    return ", ".join(f"{m} ({'+'.join(t.paths)})" for m, t in p.models.items())


def _events(p: Plan, in_path: Path, out: Path, fp: str) -> str:
    from grandata.events.analysis import analyze_file

    result = analyze_file(in_path, out, p.events, overwrite=True,
                          tag=lambda ds: _tag(ds, fp, p.params("events"), "events"))
    from grandata import naming

    return f"{len(result.slips)} offline slips; NME keys {', '.join(map(naming.label, result.keys))}"
