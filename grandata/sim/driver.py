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
tests/test_sim_run.py and benchmarks/bench_sim.py). The price is one set-up phase per
``chunk_frames`` frames (a few ms).

Failure modes: a LAMMPS error (e.g. lost atoms), a non-finite position, velocity or force,
or a particle moving more than ``MAX_STEP_DISPLACEMENT`` d per time step (exploding kinetic
energy) stops the run with :class:`SimulationError` naming the step; every frame appended
before it is kept in the part files (``grandata.io.open_run`` opens them).
"""
from __future__ import annotations

import datetime as _dt
import json
import math
import os
import shutil
import time as _time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np

from grandata.sim.engine import lammps_version
from grandata.schema import max_contacts
from grandata.sim.layer import Layer
from grandata.sim.recorder import MAX_STEP_DISPLACEMENT, SimulationError, open_sink
from grandata.sim.scene import Scene, load_scene
from grandata.sim.setup import initial_packing

__all__ = ["SimulationError", "PreparedState", "prepare_state", "simulate", "state_cache_dir",
           "checkpoint_dir", "MAX_STEP_DISPLACEMENT", "RELAX_CHECK_TIME"]

#: preparation checks the energy ratio (and the stability) every this many tau_c
RELAX_CHECK_TIME = 10.0


@dataclass(frozen=True)
class PreparedState:
    """A prepared (compressed, relaxed, pre-sheared) state on disk.

    Attributes
    ----------
    restart
        LAMMPS restart file of the state.
    meta
        What :func:`simulate` needs to continue from it (``anchor0``: spring anchor at
        time 0, ``step``: time step of the state) and how it was made (timings, energies).
    cached
        True if it was found in the cache rather than computed now.
    """

    restart: Path
    meta: dict[str, Any]
    cached: bool


def state_cache_dir(cache_dir: str | os.PathLike | None = None) -> Path:
    """Folder of the prepared-state cache.

    ``cache_dir`` if given, else ``$GRANDATA_CACHE``, else ``$XDG_CACHE_HOME/grandata``, else
    ``~/.cache/grandata``; states live in its ``states/`` subfolder as
    ``<scene>-<key>.restart`` + ``.json``. Deleting the folder is always safe.
    """
    if cache_dir is None:
        env = os.environ.get("GRANDATA_CACHE")
        if env:
            base = Path(env)
        else:
            xdg = os.environ.get("XDG_CACHE_HOME")
            base = Path(xdg) / "grandata" if xdg else Path.home() / ".cache" / "grandata"
    else:
        base = Path(cache_dir)
    return base / "states"


def checkpoint_dir(out: str | os.PathLike) -> Path:
    """Folder beside ``RUN.nc`` holding the LAMMPS checkpoints of an unfinished run."""
    p = Path(out)
    return p.with_name(p.name + ".lammps")


def _bar(progress: bool, **kw: Any) -> Any:
    from grandata.progress import tqdm  # noqa: PLC0415

    return tqdm(disable=not progress, dynamic_ncols=True, smoothing=0.05, mininterval=0.5, **kw)


def _check_state(layer: Layer, what: str) -> None:
    """Raise SimulationError if velocities are not finite or too large (explosion)."""
    dt = layer.scene.protocol.dt
    vmax = layer.max_speed()
    if not math.isfinite(vmax):
        raise SimulationError(f"{what}: non-finite velocity at step {layer.step} "
                              f"(t = {layer.step * dt:g} tau_c): the integration diverged")
    if vmax * dt > MAX_STEP_DISPLACEMENT:
        raise SimulationError(
            f"{what}: exploding kinetic energy at step {layer.step} (t = {layer.step * dt:g} "
            f"tau_c): a particle moves {vmax * dt:.3g} d per step (speed {vmax:.3g} d/tau_c, "
            f"limit {MAX_STEP_DISPLACEMENT} d per step); lower dt or check the scene")


def _run_checked(layer: Layer, steps: int, what: str, *, setup_: bool = False) -> None:
    try:
        layer.run(steps, setup_=setup_)
    except Exception as exc:  # LAMMPS raises plain Exception("ERROR: ...")
        if isinstance(exc, (SimulationError, KeyboardInterrupt)):
            raise
        msg = str(exc).strip().splitlines()[0] if str(exc).strip() else repr(exc)
        hint = ""
        if "lost" in msg.lower():
            hint = " (atoms left the box: the layer blew apart or the top wall escaped)"
        raise SimulationError(f"{what}: LAMMPS stopped near step {layer.step}: {msg}{hint}") from exc


# ---------------------------------------------------------------------- preparation
def _relax(layer: Layer, ratio: float, max_time: float, what: str,
           report: Callable[[str], None]) -> dict[str, float]:
    """Run until kinetic / elastic energy < ratio; return the energies reached."""
    dt = layer.scene.protocol.dt
    chunk = max(1, int(round(RELAX_CHECK_TIME / dt)))
    max_steps = int(math.ceil(max_time / dt))
    done = 0
    ke = pe = math.nan
    while True:
        _run_checked(layer, chunk, what, setup_=(done == 0))
        done += chunk
        _check_state(layer, what)
        ke, pe = layer.kinetic_energy(), layer.elastic_energy()
        report(f"{what}: t = {done * dt:.0f} tau_c, KE/PE = {ke / pe if pe > 0 else math.inf:.2e}")
        if pe > 0 and ke < ratio * pe:
            return {"time": done * dt, "kinetic": ke, "elastic": pe}
        if done >= max_steps:
            raise SimulationError(
                f"{what}: not relaxed after {done * dt:g} tau_c (max_relax_time): kinetic / "
                f"elastic energy = {ke:.3g} / {pe:.3g}, wanted < relax_ratio = {ratio:g}; "
                f"raise [protocol] max_relax_time or relax_ratio")


def _prepare(scene: Scene, restart: Path, *, progress: bool, log: str | None) -> dict[str, Any]:
    pr, ld = scene.protocol, scene.loading
    if ld.preload > 0 and ld.k_spring <= 0:
        raise SimulationError("[loading] preload > 0 needs k_spring > 0")
    timings: dict[str, float] = {}
    t0 = _time.perf_counter()
    bar = _bar(progress, total=None, desc=f"prepare {scene.name}", unit="phase",
               bar_format="{desc}: {postfix} [{elapsed}]")
    # refresh on every report (one per RELAX_CHECK_TIME of simulated time): the elapsed time
    # and the phase's state (KE/PE, transient time) stay live during a long preparation
    report = (lambda s: bar.set_postfix_str(s, refresh=True)) if progress else (lambda s: None)
    with bar, Layer.from_packing(scene, initial_packing(scene), log=log) as layer:
        if pr.compress_drag > 0:
            layer.set_drag(pr.compress_drag)
        comp = _relax(layer, pr.relax_ratio, pr.max_relax_time, "compression", report)
        if pr.compress_drag > 0:
            layer.set_drag(0.0)
        relax = _relax(layer, pr.relax_ratio, pr.max_relax_time, "relaxation", report)
        timings["compress_relax_s"] = _time.perf_counter() - t0
        wall_x, wall_y = layer.wall_position()
        anchor0 = wall_x + (ld.preload * scene.normal_load / ld.k_spring if ld.preload > 0 else 0.0)
        layer.start_spring(anchor0)
        n_tr = int(round(pr.transient / pr.dt))
        t1 = _time.perf_counter()
        chunk = max(1, int(round(100.0 / pr.dt)))
        done = 0
        while done < n_tr:
            k = min(chunk, n_tr - done)
            _run_checked(layer, k, "transient", setup_=(done == 0))
            done += k
            _check_state(layer, "transient")
            report(f"transient: t = {done * pr.dt:.0f} / {n_tr * pr.dt:.0f} tau_c")
        timings["transient_s"] = _time.perf_counter() - t1
        if n_tr == 0:
            layer.lmp.command("run 0 post no")
        layer.write_restart(restart)
        end_x, end_y = layer.wall_position()
        step = layer.step
    return {
        "scene": scene.name, "anchor0": anchor0, "step": step, "transient_steps": n_tr,
        "compression": comp, "relaxation": relax, "wall_y_relaxed": wall_y,
        "wall_x_end": end_x, "wall_y_end": end_y, "timings": timings,
        "created": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        "engine": lammps_version(),
    }


def prepare_state(scene: Scene | str | os.PathLike, *, cache_dir: str | os.PathLike | None = None,
                  use_cache: bool = True, progress: bool = False,
                  log: str | None = None) -> PreparedState:
    """The prepared (compressed, relaxed, pre-sheared) state of a scene, cached.

    Parameters
    ----------
    scene
        Scene or path of a scene file.
    cache_dir
        Cache root (see :func:`state_cache_dir`).
    use_cache
        If False, prepare from scratch and overwrite any cached state of the same key.
    progress
        Show a progress line.
    log
        LAMMPS log file of the preparation (None: no log).

    Returns
    -------
    PreparedState
    """
    if not isinstance(scene, Scene):
        scene = load_scene(scene)
    folder = state_cache_dir(cache_dir)
    key = scene.preparation_key(lammps_version())
    stem = "".join(c if c.isalnum() or c in "-_" else "_" for c in scene.name)
    restart = folder / f"{stem}-{key}.restart"
    meta_path = restart.with_suffix(".json")
    if use_cache and restart.exists() and meta_path.exists():
        try:
            meta = json.loads(meta_path.read_text())
            return PreparedState(restart=restart, meta=meta, cached=True)
        except (OSError, ValueError):
            pass  # unreadable metadata: prepare again
    folder.mkdir(parents=True, exist_ok=True)
    meta = _prepare(scene, restart, progress=progress, log=log)
    meta["key"] = key
    meta["preparation"] = json.loads(json.dumps(scene.sim_dict(), default=str))
    tmp = meta_path.with_name(meta_path.name + ".tmp")
    tmp.write_text(json.dumps(meta, indent=1, default=str))
    os.replace(tmp, meta_path)
    return PreparedState(restart=restart, meta=meta, cached=False)


# ---------------------------------------------------------------------- recording
def _ckpt_name(frame: int) -> str:
    return f"checkpoint-{frame:09d}.restart"


def _checkpoints(ck: Path) -> list[int]:
    out = []
    for p in ck.glob("checkpoint-*.restart"):
        try:
            out.append(int(p.stem.split("-")[1]))
        except ValueError:
            continue
    return sorted(out)


def _prune(ck: Path, frames_done: int) -> None:
    """Delete checkpoints older than the newest one at or before ``frames_done``."""
    cks = _checkpoints(ck)
    safe = [c for c in cks if c <= frames_done]
    if not safe:
        return
    for c in cks:
        if c < safe[-1]:
            (ck / _ckpt_name(c)).unlink(missing_ok=True)


def _same_simulation(a: dict[str, Any], b: dict[str, Any]) -> list[str]:
    """Keys (table.key) whose values differ between two scene dicts, ignoring frames."""
    diff = []
    for table in ("geometry", "material", "loading", "protocol", "store"):
        ta, tb = a.get(table, {}), b.get(table, {})
        for key in sorted(set(ta) | set(tb)):
            if table == "protocol" and key == "frames":
                continue
            if json.dumps(ta.get(key), default=str) != json.dumps(tb.get(key), default=str):
                diff.append(f"[{table}] {key}: {ta.get(key)!r} != {tb.get(key)!r}")
    return diff


def simulate(scene: Scene | str | os.PathLike, out: str | os.PathLike, *,
             frames: int | None = None, resume: bool = False,
             cache_dir: str | os.PathLike | None = None, use_cache: bool = True,
             progress: bool = True, log: str | None = None,
             extra_attrs: dict[str, Any] | None = None,
             timings: dict[str, float] | None = None, recorder: str = "process",
             live: Any = None) -> Path:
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
    progress
        Show progress bars.
    log
        LAMMPS log file of the recording (None: no log).
    extra_attrs
        More global attributes for the run (e.g. the pipeline's fingerprint).
    timings
        If given, filled with wall-clock seconds: ``prepare`` (prepared state, 0 if
        cached), ``record`` (running LAMMPS, extracting and streaming the frames),
        ``record_cpu`` (CPU seconds of the recording, writer process included, the final
        merge excluded) and
        ``finalize`` (the writer's merge of its parts into RUN.nc).
    recorder
        Where frames are assembled, checked and written while LAMMPS runs: ``"process"``
        (a writer process fed through shared memory, the default) or ``"thread"`` (a
        thread of this process); see :mod:`grandata.sim.recorder`. The files are
        identical.
    live
        A :class:`grandata.live.writer.LiveConfig`: analyse every frame while recording
        (measures, NME, warnings; see :mod:`grandata.live.writer`) and keep the frames its
        store policy asks for. The outputs appear beside ``out``
        (:func:`grandata.live.writer.live_paths`). A scene whose ``[store] frames`` is not
        ``"all"`` needs one (``grandata.live.live_config(scene)``).

    Returns
    -------
    Path
        The finished file.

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
    from grandata.io import RunWriter, parts_dir  # noqa: PLC0415 - lazy: imports netCDF4
    import grandata  # noqa: PLC0415

    if not isinstance(scene, Scene):
        scene = load_scene(scene)
    out = Path(out)
    ck = checkpoint_dir(out)
    n_frames = int(frames if frames is not None else scene.protocol.frames)
    if n_frames < 1:
        raise ValueError(f"frames: must be >= 1, got {n_frames}")
    pr, st = scene.protocol, scene.store
    oe, cf = pr.output_every, st.chunk_frames
    if st.frames != "all" and live is None:
        raise ValueError(f"scene {scene.name!r}: [store] frames = {st.frames!r} keeps only some "
                         f"frames, which needs the live analysis (the measures of the frames "
                         f"not kept are computed while they exist): pass live="
                         f"grandata.live.live_config(scene), or --live on the command line")

    def new_writer_spec(layer: Layer, meta: dict[str, Any]) -> dict[str, Any]:
        attrs = scene.attrs()
        attrs.update({
            "source": f"grandata {grandata.__version__} grandata.sim on {lammps_version()} "
                      f"(pair_style granular, Python module, numpy extraction)",
            "history": f"{_dt.datetime.now(_dt.timezone.utc):%Y-%m-%dT%H:%M:%SZ}: grandata "
                       f"simulate {scene.path or scene.name} -o {out.name}",
            "spring_anchor0": meta["anchor0"], "first_frame_step": meta["step0"] + oe,
            "prepared_state_key": str(meta.get("preparation_key")),
        })
        attrs.update(extra_attrs or {})
        kwargs = dict(path=out, radius=layer.radius, mass=layer.mass, role=_roles(layer),
                      attrs=attrs, max_contacts=_max_contacts(scene), optional=st.optional,
                      chunk_frames=cf)
        return {"path": out, "max_contacts": kwargs["max_contacts"],
                "optional": tuple(st.optional), "kwargs": kwargs, "live": live,
                "n_frames": n_frames}

    if resume:
        meta_path = ck / "meta.json"
        if not meta_path.exists():
            if out.exists():
                raise FileExistsError(f"{out}: the run is already complete; nothing to resume")
            raise FileNotFoundError(f"{ck}: no LAMMPS checkpoints of an unfinished run of "
                                    f"{out} to resume")
        meta = json.loads(meta_path.read_text())
        diff = _same_simulation(meta["scene"], scene.sim_dict())
        if diff:
            raise ValueError(f"{out}: --resume with a scene that differs from the one the run "
                             f"was started with: " + "; ".join(diff))
        anchor0 = float(meta["anchor0"])
        step0 = int(meta["step0"])
        spec = None
        if live is not None:
            # a live run is safe up to its last analysis checkpoint (raw frames included)
            done = int(live.frames_done(out))
            spec = {"resume": True, "live": live, "n_frames": n_frames}
        elif parts_dir(out).exists():
            w = RunWriter.resume(out)  # how many frames are safe; the sink reopens it
            done = int(w.frames_done)
            spec = {"path": out, "max_contacts": w.max_contacts, "optional": w.optional,
                    "resume": True}
        else:
            done = 0  # killed before the writer started: begin at frame 0
        cks = [c for c in _checkpoints(ck) if c <= done]
        if not cks:
            raise SimulationError(f"{ck}: no checkpoint at or before frame {done}; cannot resume")
        start = cks[-1]
        layer = Layer.from_restart(scene, ck / _ckpt_name(start), anchor0=anchor0, log=log)
        if spec is None:
            spec = new_writer_spec(layer, meta)
        elif live is not None:
            spec = {**new_writer_spec(layer, meta), "resume": True}
    else:
        if out.exists():
            raise FileExistsError(f"{out}: exists; grandata never overwrites a file")
        if ck.exists():
            raise FileExistsError(f"{ck}: an unfinished run of {out} is there; continue it with "
                                  f"--resume (resume=True) or remove {ck} and {out}.parts")
        t_prep = _time.perf_counter()
        state = prepare_state(scene, cache_dir=cache_dir, use_cache=use_cache,
                              progress=progress, log=None)
        if timings is not None:
            timings["prepare"] = _time.perf_counter() - t_prep
            timings["prepare_cached"] = float(state.cached)
        anchor0 = float(state.meta["anchor0"])
        step0 = int(state.meta["step"])
        ck.mkdir(parents=True)
        shutil.copyfile(state.restart, ck / _ckpt_name(0))
        meta = {"scene": json.loads(json.dumps(scene.sim_dict(), default=str)),
                "anchor0": anchor0, "step0": step0, "output_every": oe, "chunk_frames": cf,
                "preparation_key": state.meta.get("key"), "engine": lammps_version()}
        tmp = ck / "meta.json.tmp"
        tmp.write_text(json.dumps(meta, indent=1))
        os.replace(tmp, ck / "meta.json")
        layer = Layer.from_restart(scene, ck / _ckpt_name(0), anchor0=anchor0, log=log)
        start = done = 0
        try:
            spec = new_writer_spec(layer, meta)
        except Exception:
            layer.close()
            raise

    bar = _bar(progress, total=n_frames, initial=done, unit="frame", desc=f"simulate {scene.name}")
    what = f"scene {scene.name!r}"
    sink = None
    try:
        with layer, bar:
            t_rec, c_rec = _time.perf_counter(), _time.process_time()
            sink = open_sink(recorder, layer, spec, start, done, pr.dt, what, bar,
                             maxsize=2 * cf)
            try:
                for f in range(start, n_frames):
                    if f % cf == 0 and f != start:
                        layer.write_restart(ck / _ckpt_name(f))
                        _prune(ck, sink.frames_done)
                    _run_checked(layer, oe, what, setup_=(f % cf == 0))
                    if layer.nlocal != layer.n:
                        raise SimulationError(f"{what}: lost atoms at step {layer.step}: LAMMPS "
                                              f"owns {layer.nlocal} of {layer.n} particles")
                    expected = step0 + (f + 1) * oe
                    if layer.step != expected:  # pragma: no cover - guards the bookkeeping
                        raise SimulationError(f"{what}: frame {f} at step {layer.step}, "
                                              f"expected {expected}")
                    sink.put(f)
            except BaseException as main_exc:
                # append every frame already copied out (up to a bad one), so that an error
                # or Ctrl-C loses nothing; the parts are kept for --resume
                try:
                    sink.abort()
                except BaseException as sink_exc:  # noqa: BLE001
                    if sink_exc is not main_exc:
                        raise sink_exc from main_exc  # the earlier failure, seen by the sink
                raise
            t_fin = _time.perf_counter()
            layer.close()  # free LAMMPS while the sink appends its last frames
            from grandata.progress import ticker  # noqa: PLC0415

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
        raise SimulationError(f"{exc}; the {kept} frames written before are kept in "
                              f"{parts_dir(out)} (open them with grandata.io.open_run; "
                              f"continue with --resume once fixed)") from exc.__cause__
    if timings is not None:
        timings.setdefault("prepare", 0.0)
    shutil.rmtree(ck, ignore_errors=True)
    return out


def _roles(layer: Layer) -> np.ndarray:
    from grandata.sim.setup import roles  # noqa: PLC0415

    return roles(layer.atom_type)


def _max_contacts(scene: Scene) -> int:
    """Contact slots per frame (:func:`grandata.schema.max_contacts`)."""
    return max_contacts(scene.n_total)
