"""The prepared state of a scene: compressed, relaxed and pre-sheared, cached by scene hash.

:func:`prepare_state` builds the layer from a loose packing, compresses it under the
pressure with a viscous drag, lets it relax, starts the spring and drops the transient
(scene ``[protocol]``); the state is a LAMMPS restart file kept in the user cache
(:func:`state_cache_dir`) under a key of everything it depends on
(:meth:`grandata.sim.Scene.preparation_key`), so any later run of the same scene starts from it.
"""
from __future__ import annotations

import datetime as _dt
import json
import math
import os
import time as _time
from dataclasses import dataclass
from pathlib import Path
from typing import Any
from collections.abc import Callable

from grandata.io.atomic import file_sha256
from grandata.sim.engine import lammps_version
from grandata.sim.layer import Layer
from grandata.sim.parallel import layer_class, world
from grandata.sim.checks import MAX_STEP_DISPLACEMENT, SimulationError
from grandata.sim.scene import Scene, load_scene
from grandata.sim.setup import initial_packing

__all__ = ["PreparedState", "prepare_state", "state_cache_dir", "progress_bar", "check_state",
           "run_checked", "relax_layer", "RELAX_CHECK_TIME"]

#: preparation checks the energy ratio (and the stability) every this many tau_c
RELAX_CHECK_TIME = 10.0


# duplicates: kept: frozen dataclasses with numpydoc Attributes (as sim.contact.Collision)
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



def progress_bar(progress: bool, **kw: Any) -> Any:
    from grandata.progress import tqdm

    return tqdm(disable=not progress, dynamic_ncols=True, smoothing=0.05, mininterval=0.5, **kw)


def check_state(layer: Layer, what: str) -> None:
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


def run_checked(layer: Layer, steps: int, what: str, *, setup_: bool = False) -> None:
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
def relax_layer(layer: Layer, ratio: float, max_time: float, what: str,
           report: Callable[[str], None]) -> dict[str, float]:
    """Run until kinetic / elastic energy < ratio; return the energies reached."""
    dt = layer.scene.protocol.dt
    chunk = max(1, int(round(RELAX_CHECK_TIME / dt)))
    max_steps = int(math.ceil(max_time / dt))
    done = 0
    ke = pe = math.nan
    while True:
        run_checked(layer, chunk, what, setup_=(done == 0))
        done += chunk
        check_state(layer, what)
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
    bar = progress_bar(progress, total=None, desc=f"prepare {scene.name}", unit="phase",
               bar_format="{desc}: {postfix} [{elapsed}]")
    # refresh on every report (one per RELAX_CHECK_TIME of simulated time): the elapsed time
    # and the phase's state (KE/PE, transient time) stay live during a long preparation
    report = (lambda s: bar.set_postfix_str(s, refresh=True)) if progress else (lambda s: None)
    with bar, layer_class().from_packing(scene, initial_packing(scene), log=log) as layer:
        if pr.compress_drag > 0:
            layer.set_drag(pr.compress_drag)
        comp = relax_layer(layer, pr.relax_ratio, pr.max_relax_time, "compression", report)
        if pr.compress_drag > 0:
            layer.set_drag(0.0)
        relax = relax_layer(layer, pr.relax_ratio, pr.max_relax_time, "relaxation", report)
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
            run_checked(layer, k, "transient", setup_=(done == 0))
            done += k
            check_state(layer, "transient")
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
        "created": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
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
    ranks = world()  # on several MPI ranks, rank 0 reads and writes the cache
    meta = ranks.decide(_cached_meta, restart, meta_path) if use_cache else None
    if meta is not None:
        return PreparedState(restart=restart, meta=meta, cached=True)
    ranks.decide(_make_folder, folder)
    meta = _prepare(scene, restart, progress=progress and ranks.root, log=log)
    meta["key"] = key
    meta["restart_sha256"] = ranks.decide(file_sha256, restart)  # checked before LAMMPS reads it
    meta["preparation"] = json.loads(json.dumps(scene.sim_dict(), default=str))
    if ranks.size > 1:
        meta["mpi_ranks"] = ranks.size
    ranks.decide(_write_meta, meta_path, meta)
    return PreparedState(restart=restart, meta=meta, cached=False)


def _cached_meta(restart: Path, meta_path: Path) -> dict[str, Any] | None:
    """The metadata of a cached state, or None (absent, unreadable or damaged: prepare again).

    A damaged LAMMPS restart file can crash LAMMPS itself (a segmentation fault, on every
    later run: issue 21, item 8), so the file's SHA-256, stored beside it when it was written
    (``restart_sha256``), is checked before LAMMPS reads it; a state that fails the check, or
    that has no hash (an older grandata's), is prepared again, with a note.
    """
    if not (restart.exists() and meta_path.exists()):
        return None
    try:
        meta = json.loads(meta_path.read_text())
        ok = isinstance(meta, dict) and meta.get("restart_sha256") == file_sha256(restart)
    except (OSError, ValueError):
        meta, ok = None, False
    if not ok:
        import warnings

        why = ("has no hash to check it by (written by an older grandata)"
               if isinstance(meta, dict) and "restart_sha256" not in meta else
               "is damaged (its SHA-256 differs from the one stored when it was written)")
        warnings.warn(f"the cached prepared state {restart} {why}; preparing it again",
                      UserWarning, stacklevel=2)
        return None
    return meta


def _make_folder(folder: Path) -> None:
    """The cache folder, a full disk or a read-only place said in a sentence."""
    from grandata.io.atomic import write_errors

    with write_errors(folder):
        folder.mkdir(parents=True, exist_ok=True)


def _write_meta(meta_path: Path, meta: dict[str, Any]) -> None:
    """The cached state's metadata, written atomically."""
    from grandata.io.atomic import atomic_output

    # lock=False: two runs preparing the same state both write it whole; the last one stays
    with atomic_output(meta_path, overwrite=True, lock=False) as tmp:
        tmp.write_text(json.dumps(meta, indent=1, default=str))


# ---------------------------------------------------------------------- recording
