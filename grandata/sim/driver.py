"""Running a scene: preparation (cached), recording, streaming to netCDF, resuming.

:func:`simulate` is ``grandata simulate SCENE.toml -o RUN.nc`` as a function:

1. **Prepared state** (:func:`prepare_state`): place the particles, compress under the
   pressure (with a viscous drag), relax without drag until kinetic / elastic energy
   < ``relax_ratio``, start the spring (time 0), simulate and drop ``transient`` tau_c.
   The resulting LAMMPS state is saved as a restart file in the state cache (see
   :func:`state_cache_dir`) under a key that hashes everything it depends on
   (:meth:`Scene.preparation_key`: geometry, material, loading, dt, seed, preparation
   protocol, LAMMPS version). Any later run of a scene with the same key starts from it
   at once; that is how the demo shows many slips in a short run.
2. **Recording**: a fresh LAMMPS instance reads the prepared state (always, even right
   after preparing it, so that a cached and a fresh preparation give the same run), runs
   ``output_every`` steps at a time and copies each frame out through numpy; a writer
   process (:mod:`grandata.sim.recorder`, fed through shared memory) assembles and checks
   the frames and appends them to a :class:`grandata.io.RunWriter` while LAMMPS runs the
   next ones. A tqdm bar shows frames done, frames/s and the time left.
3. **Checkpoints**: every ``chunk_frames`` frames (one time chunk of the file), the state is
   written to ``RUN.nc.lammps/checkpoint-<frame>.restart`` beside the output, and the next
   segment starts with LAMMPS' set-up phase (``run N pre yes``). ``resume=True`` reopens
   the writer's part files (``RUN.nc.parts/``), reads the newest checkpoint at or before
   the last frame safely written, re-simulates up to it (dropping the frames already on
   disk) and continues. On success the output file is finalized and ``RUN.nc.lammps/`` is
   removed.

Why resumed runs are bitwise equal to uninterrupted ones
--------------------------------------------------------
LAMMPS restarts of granular pair styles are not exact in general (read_restart docs):
the contact damping uses the *half-step* velocity during a run, but the set-up phase after
``read_restart`` evaluates forces with the *full-step* velocity, so the first force after a
restart differs in the last bits and the chaotic dynamics amplifies the difference. grandata
makes the uninterrupted run do the same: at every checkpoint it runs the set-up phase too
(``pre yes``: neighbour lists rebuilt, forces recomputed from the full-step velocities), and
a resumed run restarts only at checkpoints. Both runs then execute the same floating-point
operations in the same order, and the frames are equal bit for bit (measured in
tests/sim/test_simulate.py and benchmarks/bench_sim.py). The price is one set-up phase per
``chunk_frames`` frames (a few ms).

Under an MPI launcher with several ranks (``grandata simulate --ranks N``, ``mpiexec -n N
...``) every rank calls :func:`simulate`: LAMMPS decomposes the layer, the frames are
gathered to rank 0, which alone records them, and rank 0 returns the path (see
:mod:`grandata.sim.parallel`). The file is the same as a 1-rank run's.

Failure modes: a LAMMPS error (e.g. lost atoms), a non-finite position, velocity or force,
or a particle moving more than ``MAX_STEP_DISPLACEMENT`` d per time step (exploding kinetic
energy) stops the run with :class:`SimulationError` naming the step; every frame appended
before it is kept in the part files (``grandata.io.open_run`` opens them).
"""
from __future__ import annotations

import datetime as _dt
import json
import os
import shutil
import time as _time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from grandata.sim.checkpoints import (
    checkpoint_dir,
    checkpoint_frames,
    checkpoint_name,
    prune_checkpoints,
    same_simulation,
)
from grandata.sim.engine import lammps_version
from grandata.schema import max_contacts, parts_dir
from grandata.sim.estimate import OutputEstimate, estimate_output
from grandata.sim.layer import Layer
from grandata.sim.parallel import FollowerSink, Ranks, layer_class, world
from grandata.sim.recorder import MAX_STEP_DISPLACEMENT, SimulationError, open_sink
from grandata.sim.scene import Scene, SceneError, load_scene
from grandata.sim.tables import SCENES
from grandata.sim.prepare import (
    RELAX_CHECK_TIME,
    PreparedState,
    prepare_state,
    progress_bar,
    run_checked,
    state_cache_dir,
)

__all__ = ["SimulationError", "PreparedState", "prepare_state", "simulate", "state_cache_dir",
           "checkpoint_dir", "MAX_STEP_DISPLACEMENT", "RELAX_CHECK_TIME", "estimate_output",
           "OutputEstimate"]

def simulate(scene: Scene | str | os.PathLike, out: str | os.PathLike, *,
             frames: int | None = None, resume: bool = False,
             cache_dir: str | os.PathLike | None = None, use_cache: bool = True,
             progress: bool = True, log: str | None = None,
             extra_attrs: dict[str, Any] | None = None,
             timings: dict[str, float] | None = None, recorder: str = "process",
             live: Any = None, overwrite: bool = False) -> Path:
    """Simulate a scene on LAMMPS and stream its frames into a raw netCDF run.

    Parameters
    ----------
    scene
        Scene, or path of a scene TOML file (or ``"demo"`` / ``"paper"``).
    out
        Output file ``RUN.nc``; it appears only when complete. It must not exist.
    frames
        Number of frames to record (default: the scene's ``[protocol] frames``).
    resume
        Continue the interrupted run of ``out`` (its ``RUN.nc.parts/`` and
        ``RUN.nc.lammps/`` folders) instead of starting a new one.
    cache_dir, use_cache
        Prepared-state cache (see :func:`prepare_state`).
    progress, log
        Show progress bars; the LAMMPS log file of the recording (None: no log).
    extra_attrs
        More global attributes for the run (e.g. the pipeline's fingerprint).
    timings
        If given, filled with wall-clock seconds: ``prepare`` (prepared state, 0 if
        cached), ``record`` (running LAMMPS, extracting and streaming the frames),
        ``record_cpu`` (CPU seconds of the recording, writer process included, the final
        merge excluded) and ``finalize`` (the writer's merge of its parts into RUN.nc).
    recorder
        Where frames are assembled, checked and written while LAMMPS runs: ``"process"``
        (a writer process fed through shared memory, the default) or ``"thread"`` (a
        thread of this process); see :mod:`grandata.sim.recorder`. Identical files.
    live
        A :class:`grandata.live.writer.LiveConfig`: analyse every frame while recording
        (measures, NME, warnings; see :mod:`grandata.live.writer`) and keep the frames its
        store policy asks for. The outputs appear beside ``out``
        (:func:`grandata.live.writer.live_paths`). A scene whose ``[store] frames`` is not
        ``"all"`` needs one (``grandata.live.live_config(scene)``).
    overwrite
        Replace an existing ``out`` or unfinished run (``--force``): the new run is built
        beside it (:func:`grandata.io.atomic.staged_output`) and replaces it when complete;
        refused, failed or interrupted, it is discarded and the old output kept.

    Returns
    -------
    Path
        The finished file (under MPI: on rank 0; module docstring).

    Raises
    ------
    SimulationError
        If the run stops (LAMMPS error, lost atoms, NaN, exploding kinetic energy); the
        frames written before are kept and ``resume=True`` can continue after a fix.
    FileExistsError
        If ``out`` exists, or an unfinished run is there and ``resume`` is False.
    grandata.sim.SceneError
        If the scene is invalid (e.g. dt above the stability limit).
    """
    scene, out, n_frames = _checked(scene, out, frames, log, live)
    ranks = world()
    if overwrite and not resume and any(p.exists() for p in (out, parts_dir(out),
                                                              checkpoint_dir(out))):
        return _replace(scene, out, ranks, dict(
            frames=n_frames, cache_dir=cache_dir, use_cache=use_cache, progress=progress,
            log=log, extra_attrs=extra_attrs, timings=timings, recorder=recorder, live=live))
    if ranks.size == 1:
        return _simulate(scene, out, n_frames, resume, cache_dir, use_cache, progress, log,
                         extra_attrs, timings, recorder, live, ranks)
    lammps_version()  # a collective call (a LAMMPS instance): every rank, here, first
    try:
        return _simulate(scene, out, n_frames, resume, cache_dir, use_cache,
                         progress and ranks.root, log,
                         {**(extra_attrs or {}), "mpi_ranks": ranks.size}, timings, recorder,
                         live, ranks)
    except BaseException as exc:
        _abort_ranks(exc, ranks)
        raise


def _checked(scene: Scene | str | os.PathLike, out: str | os.PathLike, frames: int | None,
             log: str | None, live: Any) -> tuple[Scene, Path, int]:
    """The scene loaded, the output path and the number of frames, checked."""
    if not isinstance(scene, Scene):
        scene = load_scene(scene)
    if scene.path is not None and not scene.written:
        raise SceneError(
            f"{scene.path}: sets no simulation table ([geometry], [material], [loading], "
            f"[protocol] or [store]), so it would simulate grandata's defaults without "
            f"saying so; write the tables you mean (grandata/scenes/paper.toml lists every "
            f"key), or simulate a shipped scene (demo, paper)")
    out = Path(out)
    from grandata.io.atomic import refuse_inputs

    refuse_inputs([out, log], [scene.path] if scene.path else [])
    n_frames = int(frames if frames is not None else scene.protocol.frames)
    if n_frames < 1:
        raise ValueError(f"frames: must be >= 1, got {n_frames}")
    if scene.store.frames != "all" and live is None:
        raise ValueError(f"scene {scene.name!r}: [store] frames = {scene.store.frames!r} keeps only "
                         f"some frames, which needs the live analysis (the measures of the frames "
                         f"not kept are computed while they exist): add --live")
    return scene, out, n_frames


def _replace(scene: Scene, out: Path, ranks: Ranks, options: dict[str, Any]) -> Path:
    """``overwrite``: the new run built beside the old one, which it replaces when complete."""
    from contextlib import ExitStack
    from grandata.io.atomic import staged_output
    try:
        with ExitStack() as stack:  # the new run beside the old one; rank 0 holds the lock
            new = ranks.decide(lambda: stack.enter_context(staged_output(out, overwrite=True)))
            simulate(scene, new, **options)
    except SimulationError as exc:
        raise SimulationError(f"{getattr(exc, 'fault', exc)}; the new run was discarded: "
                              f"{out} is as it was") from exc
    return out


def _abort_ranks(exc: BaseException, ranks: Ranks) -> None:
    """An error of some ranks only (rank 0's writer, a LAMMPS error on one rank, Ctrl-C):
    the others wait in a collective call, so the job is aborted (rank 0 has kept every
    frame written); an error raised on every rank alike returns (each stops by itself)."""
    if getattr(exc, "grandata_collective", False):
        return
    import sys

    print(f"grandata simulate (rank {ranks.rank} of {ranks.size}): "
          f"{type(exc).__name__}: {exc}", file=sys.__stderr__, flush=True)
    ranks.abort(130 if isinstance(exc, KeyboardInterrupt) else 1)


def _simulate(scene: Scene, out: Path, n_frames: int, resume: bool, cache_dir: Any,
              use_cache: bool, progress: bool, log: str | None,
              extra_attrs: dict[str, Any] | None, timings: dict[str, float] | None,
              recorder: str, live: Any, ranks: Ranks) -> Path:
    """:func:`simulate` once its arguments are checked (on every rank of an MPI run).

    Rank 0 holds the output's lock for the whole run (one run per output: a second one is
    refused at once) and checks the free space and memory first; the other ranks learn its
    verdict (:meth:`Ranks.decide`).
    """
    from contextlib import ExitStack

    from grandata.io.atomic import check_free_space, output_lock

    est = estimate_output(scene, n_frames, live=live)

    def preflight(stack: ExitStack) -> None:
        stack.enter_context(output_lock(out))
        if not resume:
            check_free_space(out, est.recording, est.what)
        est.check_memory()

    with ExitStack() as stack:
        ranks.decide(preflight, stack)
        writer = _WriterSpec(scene, out, extra_attrs, live, n_frames)
        if resume:
            begin = _resume_point(scene, out, writer, log, ranks)
        else:
            begin = _fresh_start(scene, out, writer, log, cache_dir=cache_dir,
                                 use_cache=use_cache, progress=progress, timings=timings,
                                 ranks=ranks)
        _record(scene, out, begin, n_frames, recorder=recorder, progress=progress,
                timings=timings, ranks=ranks)
        if timings is not None:
            timings.setdefault("prepare", 0.0)
        ranks.barrier()
        if ranks.root:
            shutil.rmtree(checkpoint_dir(out), ignore_errors=True)
    return out


def _scene_label(scene: Scene) -> str:
    """How the run's history names its scene: a scene shipped with grandata by its name
    (as ``grandata simulate demo`` does; its path is this installation's), any other by the
    path it was read from (the user's own record), else by its name."""
    if scene.path is None:
        return scene.name
    p = Path(scene.path)
    return p.stem if p.resolve().parent == SCENES else str(scene.path)


@dataclass
class _Begin:
    """Where a recording starts: the LAMMPS layer at frame ``start``, the writer to feed
    (``spec``), the frames already on disk (``done``) and the step of frame 0's state."""

    layer: Layer
    spec: dict[str, Any]
    start: int
    done: int
    step0: int


@dataclass
class _WriterSpec:
    """How the sink creates the run's writer (:class:`grandata.io.RunWriter`, or the live
    configuration's own): every scene parameter and the run's provenance as attributes."""

    scene: Scene
    out: Path
    extra_attrs: dict[str, Any] | None
    live: Any
    n_frames: int

    def __call__(self, layer: Layer, meta: dict[str, Any]) -> dict[str, Any]:
        import grandata

        scene, st = self.scene, self.scene.store
        attrs = scene.attrs()
        attrs.update({
            "source": f"grandata {grandata.__version__} grandata.sim on {lammps_version()} "
                      f"(pair_style granular, Python module, numpy extraction)",
            "history": f"{_dt.datetime.now(_dt.UTC):%Y-%m-%dT%H:%M:%SZ}: grandata "
                       f"simulate {_scene_label(scene)} -o {self.out.name}",
            "spring_anchor0": meta["anchor0"],
            "first_frame_step": meta["step0"] + scene.protocol.output_every,
            "prepared_state_key": str(meta.get("preparation_key")),
        })
        attrs.update(self.extra_attrs or {})
        # lock=False: the recording process holds the run's lock (simulate)
        kwargs = dict(path=self.out, radius=layer.radius, mass=layer.mass, role=_roles(layer),
                      attrs=attrs, max_contacts=_max_contacts(scene), optional=st.optional,
                      chunk_frames=st.chunk_frames, lock=False)
        return {"path": self.out, "max_contacts": kwargs["max_contacts"],
                "optional": tuple(st.optional), "kwargs": kwargs, "live": self.live,
                "n_frames": self.n_frames}


def _resume_point(scene: Scene, out: Path, writer: _WriterSpec, log: str | None,
                  ranks: Ranks) -> _Begin:
    """Step 1 of a resumed run: the last checkpoint at or before the frames on disk."""
    meta, spec, done, start = ranks.decide(_resume_files, scene, out, writer)
    ck = checkpoint_dir(out)
    layer = layer_class().from_restart(scene, ck / checkpoint_name(start),
                                       anchor0=float(meta["anchor0"]), log=log)
    if spec is None:
        spec = writer(layer, meta)
    elif writer.live is not None:
        spec = {**writer(layer, meta), "resume": True}
    return _Begin(layer, spec, start, done, int(meta["step0"]))


def _resume_files(scene: Scene, out: Path, writer: _WriterSpec
                  ) -> tuple[dict[str, Any], dict[str, Any] | None, int, int]:
    """What the files of an unfinished run say: its metadata, the writer to reopen, the
    frames safe on disk and the checkpoint to restart from (rank 0's decision)."""
    from grandata.io import RunWriter

    ck = checkpoint_dir(out)
    meta_path = ck / "meta.json"
    if not meta_path.exists():
        if out.exists():
            raise FileExistsError(f"{out}: the run is already complete; nothing to resume")
        raise FileNotFoundError(f"{ck}: no LAMMPS checkpoints of an unfinished run of "
                                f"{out} to resume")
    meta = json.loads(meta_path.read_text())
    diff = same_simulation(meta["scene"], scene.sim_dict())
    if diff:
        raise ValueError(f"{out}: --resume with a scene that differs from the one the run "
                         f"was started with: " + "; ".join(diff))
    spec = None
    if writer.live is not None:
        # a live run is safe up to its last analysis checkpoint (raw frames included)
        done = int(writer.live.frames_done(out))
        spec = {"resume": True, "live": writer.live, "n_frames": writer.n_frames}
    elif parts_dir(out).exists():
        w = RunWriter.resume(out, lock=False)  # how many frames are safe; the sink reopens it
        done = int(w.frames_done)
        spec = {"path": out, "max_contacts": w.max_contacts, "optional": w.optional,
                "resume": True}
    else:
        done = 0  # killed before the writer started: begin at frame 0
    cks = [c for c in checkpoint_frames(ck) if c <= done]
    if not cks:
        raise SimulationError(f"{ck}: no checkpoint at or before frame {done}; cannot resume")
    return meta, spec, done, cks[-1]


def _fresh_start(scene: Scene, out: Path, writer: _WriterSpec, log: str | None,
                 *, cache_dir: str | os.PathLike | None, use_cache: bool, progress: bool,
                 timings: dict[str, float] | None, ranks: Ranks) -> _Begin:
    """Step 1 of a new run: the prepared state (cached), saved as checkpoint 0."""
    ck = checkpoint_dir(out)
    ranks.decide(_check_fresh, out, ck)
    t_prep = _time.perf_counter()
    state = prepare_state(scene, cache_dir=cache_dir, use_cache=use_cache,
                          progress=progress, log=None)
    if timings is not None:
        timings["prepare"] = _time.perf_counter() - t_prep
        timings["prepare_cached"] = float(state.cached)
    anchor0 = float(state.meta["anchor0"])
    step0 = int(state.meta["step"])
    meta = {"scene": json.loads(json.dumps(scene.sim_dict(), default=str)),
            "anchor0": anchor0, "step0": step0, "output_every": scene.protocol.output_every,
            "chunk_frames": scene.store.chunk_frames,
            "preparation_key": state.meta.get("key"), "engine": lammps_version()}
    try:
        ranks.decide(_save_meta, ck, state.restart, meta)
        layer = layer_class().from_restart(scene, ck / checkpoint_name(0), anchor0=anchor0, log=log)
    except BaseException:
        # nothing was recorded: leave no checkpoint folder that would ask for --resume
        if ranks.root:
            shutil.rmtree(ck, ignore_errors=True)
        raise
    try:
        spec = writer(layer, meta)
    except BaseException:
        layer.close()
        if ranks.root:
            shutil.rmtree(ck, ignore_errors=True)
        raise
    return _Begin(layer, spec, 0, 0, step0)


def _check_fresh(out: Path, ck: Path) -> None:
    if out.exists():
        raise FileExistsError(f"{out}: exists; grandata never overwrites a file")
    if ck.exists():
        raise FileExistsError(f"{ck}: an unfinished run of {out} is there; continue it with "
                              f"--resume, or start it again with --force")


def _save_meta(ck: Path, restart: Path, meta: dict[str, Any]) -> None:
    """Checkpoint 0 (the prepared state) and the run's metadata, in ``RUN.nc.lammps/``."""
    from grandata.io.atomic import atomic_output, write_errors

    with write_errors(ck):
        ck.mkdir(parents=True)
        shutil.copyfile(restart, ck / checkpoint_name(0))
    with atomic_output(ck / "meta.json", overwrite=True, lock=False) as tmp:
        tmp.write_text(json.dumps(meta, indent=1))


def _record(scene: Scene, out: Path, begin: _Begin, n_frames: int, *, recorder: str,
            progress: bool, timings: dict[str, float] | None, ranks: Ranks) -> None:
    """Step 2: run LAMMPS frame by frame into the sink, checkpointing every chunk."""

    pr, cf = scene.protocol, scene.store.chunk_frames
    layer, start, done = begin.layer, begin.start, begin.done
    bar = progress_bar(progress, total=n_frames, initial=done, unit="frame", desc=f"simulate {scene.name}")
    what = f"scene {scene.name!r}"
    sink = None
    try:
        with layer, bar:
            t_rec, c_rec = _time.perf_counter(), _time.process_time()
            if ranks.root:
                sink = open_sink(recorder, layer, begin.spec, start, done, pr.dt, what, bar,
                                 maxsize=2 * cf)
            else:
                sink = FollowerSink(layer, omega="omega" in scene.store.optional)
            try:
                _record_frames(layer, sink, checkpoint_dir(out), start, n_frames,
                               pr.output_every, cf, begin.step0, what)
            except BaseException as main_exc:
                # append every frame already copied out (up to a bad one), so that an error
                # or Ctrl-C loses nothing; the parts are kept for --resume
                try:
                    sink.abort()
                except BaseException as sink_exc:
                    if sink_exc is not main_exc:
                        raise sink_exc from main_exc  # the earlier failure, seen by the sink
                raise
            t_fin = _time.perf_counter()
            layer.close()  # free LAMMPS while the sink appends its last frames
            from grandata.progress import ticker

            with ticker(f"simulate {scene.name}: writing the last frames and merging the parts "
                        f"into {out.name}", enabled=progress):
                sink.close()
            if timings is not None:
                timings["record"] = t_fin - t_rec
                timings["record_cpu"] = (_time.process_time() - c_rec - sink.finalize_cpu
                                         + sink.child_cpu)
                timings["finalize"] = sink.finalize_s
    except SimulationError as exc:
        kept = sink.frames_done if sink is not None else done
        err = SimulationError(f"{exc}; the {kept} frames written before are kept in "
                              f"{parts_dir(out)} (read them with --partial; continue with "
                              f"--resume once fixed)")
        err.fault = str(exc)  # what a replacing run (overwrite) says instead of "kept"
        raise err from exc.__cause__


def _record_frames(layer: Layer, sink: Any, ck: Path, start: int, n_frames: int, oe: int,
                   cf: int, step0: int, what: str) -> None:
    """The recording loop: ``oe`` steps per frame, each frame handed to the sink."""
    for f in range(start, n_frames):
        if f % cf == 0 and f != start:
            layer.write_restart(ck / checkpoint_name(f))
            prune_checkpoints(ck, sink.frames_done)
        run_checked(layer, oe, what, setup_=(f % cf == 0))
        if layer.nlocal != layer.n:
            raise SimulationError(f"{what}: lost atoms at step {layer.step}: LAMMPS "
                                  f"owns {layer.nlocal} of {layer.n} particles")
        expected = step0 + (f + 1) * oe
        if layer.step != expected:  # pragma: no cover - guards the bookkeeping
            raise SimulationError(f"{what}: frame {f} at step {layer.step}, "
                                  f"expected {expected}")
        sink.put(f)


def _roles(layer: Layer) -> np.ndarray:
    from grandata.sim.setup import roles

    return roles(layer.atom_type)


def _max_contacts(scene: Scene) -> int:
    """Contact slots per frame (:func:`grandata.schema.max_contacts`)."""
    return max_contacts(scene.n_total)
