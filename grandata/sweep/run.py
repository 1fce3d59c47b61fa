"""Running a sweep: one task per grid point on a scheduler, resumable point by point.

Each task (:func:`run_point`) simulates and analyses one point with
:func:`grandata.pipeline.run` in the point's folder ``OUT/points/<name>/`` (the scene's
stages, without the report), on one core of its worker (the sweep's parallelism is across
points), and writes the point's numbers (:func:`grandata.sweep.summary.summarize_point`) to
``summary.json`` -- atomically, last. Resuming is therefore point by point:

* a point whose ``summary.json`` matches its scene (fingerprint of the scene document and
  the frame count) is not redone;
* a point killed half-way is continued by the pipeline: the simulation from its last
  checkpoint (``run.nc.parts/``, ``run.nc.lammps/``), every later stage whose output is not
  complete from the start (the outputs are written atomically);
* a point is locked while it runs (``fcntl.flock`` of ``POINT/.lock``): a task that finds
  it locked -- e.g. an orphan of a killed sweep still running on a remote cluster -- waits
  for it instead of writing beside it.

On a ``local`` cluster the workers die with the process that started them (Linux
``PR_SET_PDEATHSIG``, see :mod:`grandata.scheduler`), so a killed sweep leaves nothing
running.
"""
from __future__ import annotations

import contextlib
import hashlib
import json
import os
import socket
import time
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import xarray as xr

from .grid import check_points, dump_toml, grid_points, parse_vary, read_base
from .summary import SUMMARY_VERSION, summarize_point, sweep_dataset

__all__ = ["sweep", "run_point", "PointTask", "SWEEP_FILES"]

#: the files a sweep writes in its folder
SWEEP_FILES = {"dataset": "sweep.nc", "figure": "sweep.png", "manifest": "sweep.json",
               "points": "points"}


@dataclass(frozen=True)
class PointTask:
    """What a worker needs to run one point (plain, picklable values)."""

    name: str
    folder: str
    document: dict[str, Any]
    frames: int | None
    force: bool = False
    chunk_cache_mb: float | None = None

    @property
    def fingerprint(self) -> str:
        blob = json.dumps({"scene": self.document, "frames": self.frames}, sort_keys=True)
        return hashlib.sha256(blob.encode()).hexdigest()[:20]


@contextlib.contextmanager
def _locked(folder: Path) -> Iterator[None]:
    """Hold ``folder/.lock`` (an exclusive ``flock``; released when the process dies)."""
    import fcntl

    # O_NOFOLLOW: a planted link is refused, never opened (nor locked) in place of the lock
    fd = os.open(folder / ".lock", os.O_RDWR | os.O_CREAT | getattr(os, "O_NOFOLLOW", 0)
                 | getattr(os, "O_CLOEXEC", 0), 0o644)
    fh = os.fdopen(fd, "a+")
    try:
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            fcntl.flock(fh, fcntl.LOCK_EX)  # another task runs this point: wait for it
        yield
    finally:
        fh.close()


def _write_atomic(path: Path, text: str) -> None:
    from grandata.io.atomic import atomic_output

    # a unique temporary name (never a link someone planted); the point's lock is held
    with atomic_output(path, overwrite=True, lock=False) as tmp:
        tmp.write_text(text, encoding="utf-8")


def _check_same_sweep(path: Path, base: Mapping[str, Any], vary_text: str,
                      frames: int | None, force: bool) -> None:
    """Refuse (before anything runs) to replace the ``sweep.nc`` of another sweep (another
    grid, base scene or frame count) without ``force``."""
    if force or not path.exists():
        return
    import netCDF4

    try:
        with netCDF4.Dataset(path) as nc:
            old = {k: nc.getncattr(k) for k in ("sweep_vary", "scene_document",
                                               "frames_per_point") if k in nc.ncattrs()}
    except OSError:
        old = {}
    new = {"sweep_vary": vary_text, "scene_document": json.dumps(base, sort_keys=True),
           "frames_per_point": -1 if frames is None else int(frames)}
    diff = [k for k in new if str(old.get(k)) != str(new[k])]
    if diff:
        what = (f"another grid ({old.get('sweep_vary')})" if "sweep_vary" in diff
                else "another " + " and ".join({"scene_document": "base scene",
                                                "frames_per_point": "frame count"}[k]
                                               for k in diff))
        raise FileExistsError(f"{path}: holds a sweep of {what}; it is kept: use --force to "
                              f"replace it (every point is then redone), or write this sweep "
                              f"elsewhere (-o)")


def point_status(folder: str | os.PathLike) -> str | None:
    """What a running point is doing, read from its folder (the sweep's bar shows it):
    ``"simulate: N frames"`` while its run is recorded (the completed chunks), then the
    stage whose output is missing; None for a point not started or done."""
    folder = Path(folder)
    if (folder / "summary.json").exists() or not (folder / "scene.toml").exists():
        return None
    if not (folder / "run.nc").exists():
        parts = sorted((folder / "run.nc.parts").glob("part-*.nc"))
        if not parts:
            return "simulate: preparing"
        try:
            import netCDF4

            frames = 0
            for part in parts:
                with netCDF4.Dataset(part) as nc:
                    frames += len(nc.dimensions["time"])
        except (OSError, KeyError):  # a part being renamed into place
            return f"simulate: {len(parts)} chunks"
        return f"simulate: {frames:,} frames"
    for stage, name in (("measures", "measures.nc"), ("models", "nme.nc"),
                        ("events", "events.nc")):
        if not (folder / name).exists():
            return stage
    return "summary"


def _watch(bar: Any, tasks: Sequence[PointTask], stop: Any, every: float = 2.0) -> None:
    """Show, on the sweep's bar, what the running points are doing, until ``stop``."""
    while not stop.wait(every):
        running = [(t.name, st) for t in tasks if (st := point_status(t.folder))]
        if running:
            text = "; ".join(f"{n}: {st}" for n, st in running[:3])
            bar.set_description_str(f"{bar.desc.split(' [')[0]} [{text}]", refresh=True)


def run_point(task: PointTask) -> dict[str, Any]:
    """Simulate and analyse one point, or read it back if it is done (a sweep's task).

    Returns
    -------
    dict
        The point's summary (:func:`~grandata.sweep.summary.summarize_point`) with
        ``point``, ``fingerprint``, ``seconds`` (0 when reused), ``reused``, ``host`` and
        ``stages`` (what the pipeline did: each stage reused or computed).
    """
    from grandata import pipeline

    folder = Path(task.folder)
    folder.mkdir(parents=True, exist_ok=True)
    with _locked(folder):
        done = folder / "summary.json"
        if done.exists() and not task.force:
            try:
                old = json.loads(done.read_text())
            except ValueError:
                old = {}
            if (old.get("fingerprint") == task.fingerprint
                    and old.get("summary_version") == SUMMARY_VERSION):
                return {**old, "reused": True, "seconds": 0.0}
            # a summary of another version: the pipeline below reuses every stage whose
            # output is up to date, so only the summary is computed again
        done.unlink(missing_ok=True)
        scene = folder / "scene.toml"
        _write_atomic(scene, dump_toml(task.document))
        t0 = time.perf_counter()
        try:
            stages = pipeline.run(scene, folder, frames=task.frames, quiet=True,
                                  force=task.force, scheduler="synchronous",
                                  chunk_cache_mb=task.chunk_cache_mb)
            summary = summarize_point(folder)
        except ValueError as exc:  # a layer that slides throughout: no stick window to fit
            summary, stages = _sliding_point(folder, task, exc), []
        summary.update(point=task.name, fingerprint=task.fingerprint,
                       summary_version=SUMMARY_VERSION,
                       seconds=time.perf_counter() - t0, host=socket.gethostname(),
                       stages=[{"name": s.name, "reused": s.reused, "seconds": round(s.seconds, 2)}
                               for s in stages])
        _write_atomic(done, json.dumps(summary, indent=1, default=float))
    return {**summary, "reused": False}


def _sliding_point(folder: Path, task: PointTask, exc: ValueError) -> dict[str, Any]:
    """The summary of a point whose models or events stage failed because its layer slides:
    its stick windows (the scene's offline rule on its measures) cover less than
    :data:`~grandata.sweep.summary.SLIDING_BELOW` of the run, e.g. none, so no stick
    sample is there to fit. Recorded as ``sliding`` from its measures (the sweep goes on);
    any other failure is raised."""
    from grandata.events.params import EventParams

    from .summary import SLIDING_BELOW

    if not (folder / "measures.nc").exists():
        raise exc
    ev = EventParams().replace(**{k: v for k, v in (task.document.get("events") or {}).items()
                                  if k in ("v_l", "v_s", "window")})
    rule = ev.offline_rule
    if isinstance(rule.get("window"), str):  # "periods": the paper's window for the check
        rule["window"] = EventParams().offline_rule["window"]
    summary = summarize_point(folder, rule=rule, measures_only=True)
    if not summary["stick_fraction"] < SLIDING_BELOW:
        raise exc
    summary.update(regime="sliding", note=f"{' '.join(str(exc).split())} (a sliding layer: "
                                          f"stick windows cover "
                                          f"{summary['stick_fraction']:.0%} of the run)")
    return summary


def sweep(scene: Any, out_dir: str | os.PathLike, vary: Sequence[str] | Mapping[str, Sequence[Any]],
          *, frames: int | None = None, scheduler: Any = "local", workers: int | None = None,
          force: bool = False, progress: bool = True, figure: bool = True,
          chunk_cache_mb: float | None = None) -> xr.Dataset:
    """Simulate and analyse every point of a grid of scenes; one tidy Dataset of the results.

    Parameters
    ----------
    scene
        The base scene (a TOML file, a shipped scene name, a dict of tables or a Scene).
    out_dir
        The sweep's folder: ``sweep.nc`` (the Dataset), ``sweep.png`` (the stick-slip
        map, :func:`grandata.sweep.plot_sweep`), ``sweep.json`` (what each point did) and
        ``points/<name>/`` (each point's scene and pipeline outputs).
    vary
        ``["loading.pressure=0.01,0.02", "v_spring=1e-3,2e-3"]`` or ``{key: values}``
        (:func:`grandata.sweep.grid.parse_vary`).
    frames
        Frames per point (default: the scene's ``[protocol] frames``).
    scheduler, workers
        Where the points run (:func:`grandata.scheduler.use_scheduler`): ``"local"``
        (default: a LocalCluster of ``workers`` processes, one per core), an address
        ``"tcp://HOST:PORT"``, a :class:`dask.distributed.Client`, ``"processes"``,
        ``"threads"`` or ``"synchronous"``. One task per point.
    force
        Redo every point (and every stage of it).
    progress
        A bar over the points.
    figure
        Draw ``sweep.png``.
    chunk_cache_mb
        HDF5 chunk cache per variable read by each point's measures (default
        :data:`grandata.scheduler.DEFAULT_CHUNK_CACHE_MB`), applied in the worker that runs
        the point (each point computes its measures there, one chunk window at a time).

    Returns
    -------
    xarray.Dataset
        See :func:`grandata.sweep.summary.sweep_dataset`.

    Raises
    ------
    grandata.sim.SceneError
        If a point's scene is invalid (checked for every point before anything runs).
    ValueError
        On a malformed ``vary``.
    """
    import grandata
    from grandata.io import write_dataset

    base, name = read_base(scene)
    axes = parse_vary(vary, base)
    points = grid_points(axes)
    docs = check_points(base, axes, points, extra={"report": {"enabled": False}}, where=name)
    out = Path(out_dir)
    vary_text = "; ".join(f"{a.path} = {list(a.values)}" for a in axes)
    _check_same_sweep(out / SWEEP_FILES["dataset"], base, vary_text, frames, force)
    folder = out / SWEEP_FILES["points"]
    folder.mkdir(parents=True, exist_ok=True)
    tasks = [PointTask(p.name, str(folder / p.name), d, frames, force, chunk_cache_mb)
             for p, d in zip(points, docs)]
    summaries, where, seconds = _run_points(tasks, name, scheduler, workers, chunk_cache_mb,
                                            progress)
    ds = sweep_dataset(axes, points, summaries, base, attrs={
        "scene": name, "scene_document": json.dumps(base, sort_keys=True),
        "sweep_vary": vary_text, "frames_per_point": -1 if frames is None else int(frames),
        "source": f"grandata {grandata.__version__} grandata.sweep",
        "history": f"{time.strftime('%Y-%m-%dT%H:%M:%SZ', time.gmtime())}: grandata sweep "
                   f"{name} ({vary_text}) on {where}"})
    write_dataset(ds, out / SWEEP_FILES["dataset"], overwrite=True)
    manifest = {"scene": name, "vary": {a.path: list(a.values) for a in axes},
                "frames": frames, "scheduler": where, "seconds": round(seconds, 2),
                "points": [{"point": t.name, "reused": bool(s["reused"]),
                            "seconds": round(float(s["seconds"]), 2), "regime": s["regime"],
                            "n_slips": s["n_slips"], "stages": s.get("stages", [])}
                           for t, s in zip(tasks, summaries)]}
    _write_atomic(out / SWEEP_FILES["manifest"], json.dumps(manifest, indent=1))
    if figure:
        _draw(ds, out / SWEEP_FILES["figure"])
    return ds


def _run_points(tasks: list[PointTask], name: str, scheduler: Any, workers: int | None,
                chunk_cache_mb: float | None, progress: bool
                ) -> tuple[list[dict[str, Any]], str, float]:
    """Run every point on the scheduler, one task each, with a bar over the points (and
    the progress inside them, read from their folders); (summaries, where, seconds)."""
    import threading

    from grandata.progress import tqdm
    from grandata.scheduler import WorkerSettings, use_scheduler

    bar = tqdm(total=len(tasks), desc=f"sweep {name}", unit="point", disable=not progress)
    reused = [0]

    def on_done(i: int, s: dict[str, Any]) -> None:
        reused[0] += bool(s.get("reused"))
        bar.set_postfix_str(f"{reused[0]} reused", refresh=False)
        bar.update(1)

    t0 = time.perf_counter()
    settings = WorkerSettings() if chunk_cache_mb is None else WorkerSettings(chunk_cache_mb)
    stop = threading.Event()
    watcher = threading.Thread(target=_watch, args=(bar, tasks, stop), daemon=True)
    with bar, use_scheduler(scheduler, workers, default="local", settings=settings) as sch:
        where = sch.describe()
        if progress and not bar.disable:  # progress inside the points, from their folders
            watcher.start()
        try:
            summaries = sch.map(run_point, tasks, on_done=on_done)
        finally:
            stop.set()
            if watcher.is_alive():
                watcher.join()
    return summaries, where, time.perf_counter() - t0


def _draw(ds: xr.Dataset, path: Path) -> None:
    """``sweep.png``: the stick-slip map, written atomically."""
    from grandata.io.atomic import atomic_output

    from .figure import plot_sweep

    fig = plot_sweep(ds)
    try:
        with atomic_output(path, overwrite=True) as tmp:
            fig.savefig(tmp, dpi=110, format="png")
    finally:
        import matplotlib.pyplot as plt

        plt.close(fig)
