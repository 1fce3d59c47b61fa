"""The writer of a live run: the frames ``[store]`` keeps, and the live analysis of every frame.

A live recording (``grandata simulate SCENE -o RUN.nc --live``, ``simulate(..., live=...)``)
hands every frame to a :class:`LiveWriter` instead of a bare :class:`grandata.io.RunWriter`;
it runs in the recorder's writer process (or thread), beside LAMMPS:

1. every frame goes through the :class:`~grandata.live.LiveAnalysis` (measures, NME,
   detectors); each warning is written at once as a line of ``RUN.warnings.jsonl`` (flushed:
   ``tail -f`` shows it), printed on the terminal, and counted;
2. the raw run keeps the frames the scene's ``[store]`` asks for (all, every K-th, or windows
   around the events the detectors find) -- positions and contacts are the bulk of a run
   (~160 KB per frame at paper scale), the measures weigh 8 bytes per frame and measure;
3. every ``chunk_frames`` frames (the simulation's checkpoints) the raw parts are flushed,
   the chunk's measure and NME values are written as a part file of ``RUN.nc.live/`` and the
   analysis state (filters, detectors, the last frame) is saved, all atomically; that is
   what ``--resume`` continues from;
4. at the end, the live measures, NME and events are written beside the run in the formats
   of the batch verbs (``RUN.measures.nc``, ``RUN.nme.nc``, ``RUN.events.nc``): the measures
   as streamed, the NME and events by the batch functions with the live path's resolved
   models and thresholds (equal to the streamed ones to 1e-12; the tests check it).

A raw run that keeps only some frames has gaps in ``time``; its global attribute
``grandata_frames_stored`` says which rule kept them, and the batch measures leave pair
measures NaN across a gap.
"""
from __future__ import annotations

import dataclasses
import json
import os
import sys
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from grandata.events.params import DEFAULT_BURN_IN, DEFAULT_M
from grandata.regime.defaults import DEFAULT_V_L, DEFAULT_V_S, DEFAULT_WINDOW
from grandata.sim.scene import Store
from grandata.live.state import check_same_live, dump_state, find_state, load_state
from grandata.live.state import state_file as state_path

__all__ = ["LiveConfig", "LiveWriter", "live_paths", "open_live", "write_outputs"]


@dataclass
class LiveConfig:
    """Everything the writer process needs to run the live analysis (picklable).

    Attributes
    ----------
    measures, models, thresholds, m, burn_in, calibration
        As :class:`~grandata.live.LiveAnalysis` (models: ModelSpec objects, preset names or
        mappings of ModelSpec keys); the defaults are the events stage's
        (:mod:`grandata.events.params`). :func:`grandata.live.live_config` builds one from a
        scene's :class:`~grandata.config.Config`.
    store
        The scene's :class:`grandata.sim.scene.Store` (its ``frames``, ``every``,
        ``before``, ``after``, ``trigger`` decide which frames the raw run keeps).
    v_l
        Offline slip threshold (d/tau_c): with ``trigger = "slips"`` a window opens while
        ``|v_x| > v_l``.
    v_s
        The offline rule's stick threshold (``[events] v_s``); with ``v_l`` and
        ``events_window``, the rule of the live NME's stick windows and events file.
    echo
        Print warnings on the terminal (stderr).
    fused_model, fused_threshold, events_window
        The fused warning (:mod:`grandata.live.fused`): the model file (None: none) and
        the threshold of its warnings; the ``[events] window`` of the slip ends its ``age``
        feature reads (with ``v_l``).
    """

    measures: list[str]
    models: dict[str, Any]
    thresholds: dict[str, Any] = field(default_factory=dict)
    m: int = DEFAULT_M
    burn_in: int = DEFAULT_BURN_IN
    calibration: int | None = None
    store: Store = field(default_factory=Store)
    echo: bool = True
    v_l: float = DEFAULT_V_L
    v_s: float = DEFAULT_V_S
    fused_model: str | None = None
    fused_threshold: float | None = None
    events_window: int | str = DEFAULT_WINDOW

    @property
    def fused_threshold_used(self) -> float:
        """``fused_threshold``, or :data:`grandata.config.DEFAULT_FUSED_THRESHOLD` when not given."""
        from grandata.config import DEFAULT_FUSED_THRESHOLD

        return DEFAULT_FUSED_THRESHOLD if self.fused_threshold is None else float(self.fused_threshold)

    def open_writer(self, spec: dict[str, Any]) -> LiveWriter:
        """The writer of a live run (called by the recorder with its writer spec)."""
        return LiveWriter.open({**spec, "live": self})

    def frames_done(self, run: str | os.PathLike) -> int:
        """Frames a killed live run of ``run`` has safely analysed (0: none yet)."""
        state = find_state(live_paths(run)["state"])
        if state is None:
            return 0
        return int(load_state(state)["frames_done"])


def live_paths(run: str | os.PathLike) -> dict[str, Path]:
    """Where a live run of ``RUN.nc`` writes: warnings, state folder, measures, NME, events,
    fused score (``RUN.fused.nc``, with ``[live] fused_model``)."""
    p = Path(run)
    stem = p.name[:-3] if p.name.endswith(".nc") else p.name
    d = p.parent
    return {"warnings": d / f"{stem}.warnings.jsonl", "state": d / f"{p.name}.live",
            "measures": d / f"{stem}.measures.nc", "nme": d / f"{stem}.nme.nc",
            "events": d / f"{stem}.events.nc", "fused": d / f"{stem}.fused.nc"}


def _atomic_bytes(path: Path, data: bytes) -> None:
    from grandata.io.atomic import atomic_output

    # lock=False: the recording process holds the run's lock, which covers RUN.nc.live/
    with atomic_output(path, overwrite=True, lock=False) as tmp:
        tmp.write_bytes(data)


class LiveWriter:
    """A :class:`grandata.io.RunWriter` stand-in that analyses every frame (see module doc).

    Create with :meth:`open` (new or resumed run), from the recorder's writer spec.
    """

    def __init__(self, raw: Any, analysis: Any, config: LiveConfig, paths: dict[str, Path],
                 chunk_frames: int, raw_attrs: dict[str, Any], raw_units: dict[str, str],
                 frames_done: int = 0, last_raw_time: float = -np.inf) -> None:
        self.raw, self.analysis, self.config, self.paths = raw, analysis, config, paths
        self.chunk_frames = int(chunk_frames)
        self.raw_attrs, self.raw_units = raw_attrs, raw_units
        self._frames_done = int(frames_done)  # frames whose results are on disk
        self._last_raw_time = float(last_raw_time)  # raw frames up to here are on disk
        self.policy = config.store
        self._ring: deque[dict[str, Any]] = deque(maxlen=max(self.policy.before, 1))
        self._keep_until = -1
        # O_NOFOLLOW: a planted link in place of the warnings file is refused, not appended to
        fd = os.open(paths["warnings"], os.O_WRONLY | os.O_APPEND | os.O_CREAT
                     | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_CLOEXEC", 0), 0o644)
        self._warn_fh = os.fdopen(fd, "a", encoding="utf-8", buffering=1)
        self.n_warnings = len(analysis.warnings)
        self._saved: dict[str, int] = {}  # per series: samples in the part files
        self._slipping = False

    # ------------------------------------------------------------------ creation
    @classmethod
    def open(cls, spec: dict[str, Any]) -> LiveWriter:
        """A new live writer, or the one of the interrupted run, from a writer spec."""
        from grandata.io import RunWriter  # lazy: imports netCDF4
        from grandata.live.analysis import LiveAnalysis

        cfg: LiveConfig = spec["live"]
        paths = live_paths(spec["path"])
        paths["state"].mkdir(parents=True, exist_ok=True)
        state_file = find_state(paths["state"])
        if spec.get("resume") and state_file is not None:
            st = load_state(state_file)
            analysis = st["analysis"]
            check_same_live(spec["path"], analysis, cfg)
            analysis.values = {k: np.full(analysis.n_frames, np.nan) for k in analysis.values}
            analysis.nme = {k: np.full(analysis.n_frames, np.nan) for k in analysis.nme}
            analysis.times = np.full(analysis.n_frames, np.nan)
            targets = {"times": analysis.times,
                       **{f"values_{k}": v for k, v in analysis.values.items()},
                       **{f"nme_{k}": v for k, v in analysis.nme.items()}}
            if getattr(analysis, "fused", None) is not None:
                analysis.fused.score = targets["fused_score"] = np.full(analysis.n_frames, np.nan)
            _load_parts(paths["state"], st["frames_done"], targets)
            raw = RunWriter.resume(spec["path"], lock=False)  # simulate holds the lock
            _truncate_warnings(paths["warnings"], st["frames_done"])
            # raw parts flushed after the state was saved hold frames the resumed run makes
            # again: they are skipped by time
            w = cls(raw, analysis, cfg, paths, st["chunk_frames"], st["raw_attrs"],
                    st["raw_units"], frames_done=st["frames_done"], last_raw_time=raw.last_time)
            w._saved = dict(st["saved"])
            return w
        if spec.get("resume"):
            # killed before the first checkpoint: nothing analysed is kept, start again
            import shutil

            from grandata.io import parts_dir

            shutil.rmtree(parts_dir(spec["path"]), ignore_errors=True)
        kw = dict(spec["kwargs"])
        attrs = dict(kw.get("attrs") or {})
        attrs["grandata_frames_stored"] = json.dumps(
            {k: getattr(cfg.store, k) for k in ("frames", "every", "before", "after")})
        kw["attrs"] = attrs
        raw = RunWriter(**kw)
        _atomic_bytes(paths["warnings"], b"")  # a new file (a link there is replaced)
        analysis = LiveAnalysis(cfg.measures, cfg.models, radius=kw["radius"], role=kw["role"],
                                box_width=float(attrs["box_width"]),
                                periodic=bool(attrs.get("periodic_x", 1)),
                                n_frames=int(spec["n_frames"]), thresholds=cfg.thresholds,
                                m=cfg.m, burn_in=cfg.burn_in, calibration=cfg.calibration,
                                fused=_fused(cfg, attrs, int(spec["n_frames"])))
        units = {"fn": "m d tau_c-2", "wall_vx": "d tau_c-1", "wall_x": "d"}
        return cls(raw, analysis, cfg, paths, kw.get("chunk_frames", Store.chunk_frames), attrs, units)

    # ------------------------------------------------------------------ RunWriter interface
    @property
    def frames_done(self) -> int:
        """Frames whose results (raw frames kept, measures, NME, detector state) are on disk."""
        return self._frames_done

    @property
    def parts(self) -> Path:
        return self.raw.parts

    @property
    def max_contacts(self) -> int:
        return self.raw.max_contacts

    @property
    def optional(self) -> tuple[str, ...]:
        return self.raw.optional

    #: ask the recorder for each frame's extraction time (``extracted``), for the latency
    timed = True

    def append(self, **frame: Any) -> None:
        """Analyse one frame (in order), keep it if the policy says so, checkpoint."""
        import time as _time

        extracted = frame.pop("extracted", float("nan"))
        t = self.analysis.frames_seen
        warnings = self.analysis.push(frame)
        if warnings:
            lat = 1e3 * (_time.time() - extracted)
            warnings = [dataclasses.replace(w, latency_ms=lat) for w in warnings]
            self.analysis.warnings[-len(warnings):] = warnings
        for w in warnings:
            self._warn_fh.write(w.to_json() + "\n")
            if self.config.echo:
                print(w.line(), file=sys.stderr, flush=True)
        self.n_warnings += len(warnings)
        self._store(t, frame, warnings)
        if (t + 1) % self.chunk_frames == 0 or t + 1 == self.analysis.n_frames:
            self.checkpoint()

    def _store(self, t: int, frame: dict[str, Any], warnings: list[Any]) -> None:
        pol = self.policy
        if pol.frames == "all":
            self._raw_append(frame)
            return
        if pol.frames == "every":
            if t % pol.every == 0:
                self._raw_append(frame)
            return
        # events: frame 0, and windows around the slips (or a detector's events)
        a = self.analysis
        if pol.trigger == "slips":
            vx = a.values["v_x"][t] if "v_x" in a.values else np.nan
            busy = bool(abs(vx) > self.config.v_l)
            warnings = [_Start(t)] if busy and not self._slipping else []
            self._slipping = busy
        else:
            det = a.detectors.get(pol.trigger)
            busy = bool(det is not None and det.in_event)
            warnings = [w for w in warnings if w.measure == pol.trigger]
        if warnings:
            first = min(w.frame for w in warnings)
            # the frames from `before` before the event's start that the ring still holds
            for fr in list(self._ring):
                if fr["_t"] >= first - pol.before:
                    self._raw_append(fr)
            self._ring.clear()
        if t == 0 or warnings or (busy and pol.span == "event"):
            self._keep_until = max(self._keep_until, t + pol.after)
        if t <= self._keep_until:
            self._raw_append(frame)
        elif pol.before:
            self._ring.append({**{k: (v.copy() if isinstance(v, np.ndarray) else v)
                                  for k, v in frame.items()}, "_t": t})

    def _raw_append(self, frame: dict[str, Any]) -> None:
        if float(frame["time"]) <= self._last_raw_time:
            return  # on disk already (a resumed run re-simulates from its checkpoint)
        fr = {k: v for k, v in frame.items() if k != "_t"}
        self.raw.append(**fr)
        self._last_raw_time = float(fr["time"])

    def checkpoint(self) -> None:
        """Flush the raw parts, write this chunk's values and the analysis state."""
        a = self.analysis
        self.raw.flush()
        start, stop = self._frames_done, a.frames_seen
        fz = getattr(a, "fused", None)
        if stop > start:
            # each series is saved up to what is known of it: pair measures lag one frame,
            # an NME starts only once its calibration window is full
            known = {"times": stop}
            known.update({f"values_{k}": a.known(k) for k in a.values})
            known.update({f"nme_{k}": a.fed(k) for k in a.nme})
            series = {"times": a.times, **{f"values_{k}": v for k, v in a.values.items()},
                      **{f"nme_{k}": v for k, v in a.nme.items()}}
            if fz is not None:
                known["fused_score"], series["fused_score"] = fz.done, fz.score
            arrays: dict[str, Any] = {"start": np.int64(start), "stop": np.int64(stop)}
            for key, arr in series.items():
                lo, hi = self._saved.get(key, 0), known[key]
                arrays[key] = arr[lo:hi]
                arrays[f"from_{key}"] = np.int64(lo)
                self._saved[key] = hi
            import io

            buf = io.BytesIO()
            np.savez(buf, **arrays)
            _atomic_bytes(self.paths["state"] / f"part-{start:09d}.npz", buf.getvalue())
        big = (a.values, a.nme, a.times)  # in the part files, not in the state
        a.values, a.nme, a.times = {k: None for k in a.values}, {k: None for k in a.nme}, None
        score = None if fz is None else fz.score
        if fz is not None:
            fz.score = None
        try:
            blob = dump_state({"analysis": a, "frames_done": stop, "chunk_frames": self.chunk_frames,
                                 "raw_attrs": self.raw_attrs, "raw_units": self.raw_units,
                                 "last_raw_time": self._last_raw_time, "saved": self._saved})
        finally:
            a.values, a.nme, a.times = big
            if fz is not None:
                fz.score = score
        _atomic_bytes(state_path(self.paths["state"]), blob)
        self._frames_done = stop

    def flush(self) -> None:
        """Checkpoint what has been analysed (an interrupted run keeps it)."""
        self.checkpoint()
        self._warn_fh.flush()

    def close(self, history: str | None = None) -> Path:
        """Finish: the raw run, then the measures, NME and events files beside it."""
        self.checkpoint()
        self._warn_fh.close()
        out = self.raw.close(history) if history is not None else self.raw.close()
        write_outputs(self.analysis, self.paths, self.raw_attrs, self.raw_units, self.config)
        return out


def _load_parts(folder: Path, frames_done: int, targets: dict[str, np.ndarray]) -> None:
    """Fill ``targets`` (series name -> array) from the part files of a live state."""
    for part in sorted(folder.glob("part-*.npz")):
        with np.load(part) as z:
            if int(z["stop"]) > frames_done:
                continue  # written after the state was saved: the resumed run redoes it
            for key, arr in targets.items():
                if key in z.files:
                    lo = int(z[f"from_{key}"])
                    arr[lo:lo + z[key].shape[0]] = z[key]


@dataclass(frozen=True)
class _Start:
    """A window opening at ``frame`` (the start of a slip, for the events store)."""

    frame: int


def _truncate_warnings(path: Path, frames_done: int) -> None:
    """Drop the warnings a resumed run will emit again (those emitted after the checkpoint)."""
    if not path.exists():
        return
    keep = []
    for line in path.read_text(encoding="utf-8").splitlines():
        try:
            if int(json.loads(line)["emitted_at_frame"]) < frames_done:
                keep.append(line)
        except (ValueError, KeyError):
            continue
    _atomic_bytes(path, ("\n".join(keep) + ("\n" if keep else "")).encode())


def write_outputs(analysis: Any, paths: dict[str, Path], raw_attrs: dict[str, Any],
                  raw_units: dict[str, str], config: LiveConfig | None = None) -> None:
    """The live run's measures, NME and events files, in the batch verbs' formats.

    The NME's stick windows and the events file use the scene's offline rule
    (``config``'s ``v_l``, ``v_s``, ``events_window``; the paper's without a config), as the
    batch models and events stages do: one run, one rule."""
    import xarray as xr

    from grandata.events import EventParams, analyze
    from grandata.regime import StickWindows
    from grandata.io import write_dataset
    from grandata.measures.core import measure_attrs, measures_attrs, time_attrs
    from grandata.models import run_dataset
    from grandata.models.paths import DLM

    a = analysis
    n = a.frames_seen
    time = a.times[:n]
    names = list(a.stream.names)
    ds = xr.Dataset(
        {k: ("time", a.values[k][:n], measure_attrs(k, raw_units)) for k in names},
        coords={"time": ("time", time, time_attrs(raw_attrs))},
        attrs=measures_attrs(raw_attrs, names, "grandata live analysis (grandata.live)"))
    ds.attrs["grandata_live"] = json.dumps(a.summary(), default=str)
    write_dataset(ds, paths["measures"], overwrite=True)
    if getattr(a, "fused", None) is not None:
        _write_fused(a.fused, ds, paths["fused"])
    if not a.specs or n < a.calibration:
        return
    specs = {k: v for k, v in a.resolved_specs().items()}
    p = EventParams(m=a.m, burn_in=a.burn_in)
    if config is not None:
        p = p.replace(v_l=config.v_l, v_s=config.v_s, window=config.events_window)
    stick = None
    if "v_x" in ds:
        p = p.resolve(ds["v_x"].values) if p.needs_period else p
        stick = StickWindows.from_v_x(ds["v_x"].values, **p.offline_rule)
    nme = run_dataset(ds, specs, paths={k: (DLM.name,) for k in specs}, stick=stick)
    write_dataset(nme, paths["nme"], overwrite=True)  # schema 2.0, as grandata models writes
    if "v_x" in nme.ds:
        res = analyze(nme, params=p, Te_c={k: float(v) for k, v in a.thresholds.items()})
        write_dataset(res.to_datatree(nme), paths["events"], overwrite=True)


def _fused(cfg: LiveConfig, attrs: dict[str, Any], n_frames: int) -> Any:
    """The fused warning of a new live run (:class:`grandata.live.fused.LiveFused`), or None."""
    if cfg.fused_model is None:
        return None
    from grandata.io.atomic import file_sha256
    from grandata.live.fused import SPRING_ATTRS, LiveFused, check_fused_model

    sha = file_sha256(cfg.fused_model)  # before loading: a file changed after it is refused below
    model = check_fused_model(cfg.fused_model, cfg.measures, list(cfg.models))
    if file_sha256(cfg.fused_model) != sha:
        raise ValueError(f"{cfg.fused_model}: the model file changed while it was read")
    spring = ({k: float(attrs[k]) for k in SPRING_ATTRS}
              if all(k in attrs for k in SPRING_ATTRS) else None)
    if spring is None and "spring_force" in model.model.features:
        raise ValueError(f"{cfg.fused_model}: the model's feature spring_force needs the run "
                         f"attributes {list(SPRING_ATTRS)}, which this run lacks")
    return LiveFused(model, threshold=cfg.fused_threshold_used, n_frames=n_frames, v_l=cfg.v_l,
                     window=cfg.events_window, spring=spring, source=str(cfg.fused_model),
                     sha256=sha)


def _write_fused(fz: Any, measures: Any, path: Path) -> None:
    """``RUN.fused.nc``: the streamed ``fused_score`` per output, in the layout of
    ``grandata predict score``'s file."""
    import xarray as xr

    from grandata.io import write_dataset

    n = measures.sizes["time"]
    ds = xr.Dataset({"fused_score": ("time", fz.score[:n], fz.attrs())},
                    coords={"time": measures["time"]})
    ds.attrs.update({"Conventions": "CF-1.11", "grandata_predict_horizon": fz.horizon,
                     "grandata_predict_features": " ".join(fz.stream.model.model.features),
                     "source": "grandata live analysis (grandata.live.fused)"})
    write_dataset(ds, path, overwrite=True)


def open_live(run: str | os.PathLike) -> Any:
    """The streamed measures and NME of a live run, finished or not (up to its last checkpoint).

    Returns an :class:`xarray.Dataset` with dim ``time`` (the frames analysed and saved):
    every measure as streamed and ``nme_<measure>`` for every modelled one, as the stream
    computed them (and ``fused_score`` with ``[live] fused_model``); its attribute ``grandata_live`` holds the set-up and the thresholds.
    Raises FileNotFoundError if ``run`` has no live state.
    """
    import xarray as xr

    paths = live_paths(run)
    state = find_state(paths["state"])
    if state is None:
        raise FileNotFoundError(f"{paths['state']}: no live analysis of {run} (was it run with --live?)")
    st = load_state(state)
    a = st["analysis"]
    n = int(st["frames_done"])
    targets = {"times": np.full(n, np.nan)}
    targets.update({f"values_{k}": np.full(n, np.nan) for k in a.values})
    targets.update({f"nme_{k}": np.full(n, np.nan) for k in a.nme})
    if getattr(a, "fused", None) is not None:
        targets["fused_score"] = np.full(n, np.nan)
    _load_parts(paths["state"], n, targets)
    times = targets.pop("times")
    data = {(k[len("values_"):] if k.startswith("values_") else k): ("time", v)
            for k, v in targets.items()}
    ds = xr.Dataset(data, coords={"time": ("time", times)})
    ds.attrs["grandata_live"] = json.dumps({**a.summary(), "frames": n}, default=str)
    return ds
