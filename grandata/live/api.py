"""Live runs from a scene, for the command line and for notebooks.

* :func:`live_config` -- what a scene asks the live analysis to do, from its
  :class:`grandata.config.Config` (the one reader of the scene's tables): ``[measures]``,
  the ``[models.*]`` whose ``paths`` run the discount filter, ``[events]`` (``m``,
  ``burn_in``, ``v_l``), ``[store]`` and the optional ``[live]`` table
  (:class:`grandata.config.LiveTable`: thresholds, calibration window, echo).

  ``T_e = "auto"`` (or a measure left out) learns the threshold on the calibration window:
  its :math:`T_e^c`, the threshold with the most events (paper, sec. III.A). The paper's
  values (0.1, 0.1, 0.4) belong to its discount filter with the IG(2, 1e-3) prior on its
  data's units; carry a threshold from one run to another only with the same models and
  prior.
* :func:`run` -- simulate a scene live; call ``on_warning`` (in your thread) as warnings come.
* :func:`warnings` -- the same as an iterator, for a notebook cell::

      for w in grandata.live.warnings("paper", "run.nc", frames=20_000):
          print(w.line())

* :func:`watch` -- follow the warnings of a live run started elsewhere (``tail -f`` of its
  ``RUN.warnings.jsonl``).
"""
from __future__ import annotations

import json
import math
import os
import queue
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any

from grandata.config import MINIMAL_MEASURES, MODEL_INPUTS, Config, LiveTable, SceneError, load_config
from grandata.live.writer import LiveConfig, live_paths

if TYPE_CHECKING:
    from grandata.live.analysis import LiveWarning

__all__ = ["live_config", "run", "warnings", "watch", "needs_live"]


def needs_live(scene: Any) -> bool:
    """True if the scene's ``[store]`` keeps only some frames (that needs the live analysis);
    ``scene`` is a :class:`~grandata.sim.Scene` or a :class:`~grandata.config.Config`."""
    return (scene.scene if isinstance(scene, Config) else scene).store.frames != "all"


def live_config(config: Config | Any, *, echo: bool | None = None) -> LiveConfig:
    """The :class:`LiveConfig` a scene asks for (see the module docstring).

    Parameters
    ----------
    config
        A :class:`grandata.config.Config`, or anything :func:`grandata.config.load_config`
        reads (a scene file, a shipped scene's name, a :class:`~grandata.sim.Scene`).
    echo
        Print warnings on the terminal; default the ``[live] echo`` of the scene.

    Raises
    ------
    SceneError
        On a model of a measure the scene does not compute, or a ``[live]`` threshold or
        ``[store] trigger`` of an unmodelled measure (:meth:`Config.check_live`); the message
        names the scene file and the table. The tables themselves were checked when the
        scene was read. A ``[live] fused_model`` that is not a valid model file, or whose
        features need a measure or NME the live analysis does not compute
        (:func:`grandata.live.fused.check_fused_model`), is refused here, naming the file.
    """
    config = load_config(config)
    config.check_models_computed()
    config.check_live()
    live = config.live if config.live is not None else LiveTable()
    models = config.live_models
    measures = list(config.computed_measures)
    # the offline slips (the events' reference, and the "slips" trigger) come from v_x
    wants_vx = models or (config.scene.store.frames == "events"
                          and config.scene.store.trigger == "slips")
    if wants_vx and MINIMAL_MEASURES[0] not in measures:
        measures.insert(0, MINIMAL_MEASURES[0])
    ev = config.event_params
    fused = config.fused_model_path
    if fused is not None:
        from grandata.live.fused import check_fused_model

        if not isinstance(ev.window, int):
            raise SceneError(f"{config.where}[live] fused_model: the fused score's slip ends "
                             f"need [events] window as a number of outputs, got {ev.window!r}")
        # the inputs the batch features read besides the measures (MODEL_INPUTS: the slip
        # ends from v_x, the spring force from wall_x) are computed live as well
        measures += [m for m in MODEL_INPUTS if m not in measures]
        try:
            check_fused_model(fused, measures, list(models))
        except ValueError as exc:
            raise SceneError(f"{config.where}[live] fused_model: {exc}") from None
    return LiveConfig(v_l=ev.v_l, v_s=ev.v_s, measures=measures, models=models,
                      thresholds=live.thresholds, m=ev.m, burn_in=ev.burn_in,
                      calibration=live.calibration_samples, store=config.scene.store,
                      echo=live.echo if echo is None else echo,
                      fused_model=None if fused is None else str(fused),
                      fused_threshold=live.fused_threshold, events_window=ev.window)


def _read_new(path: Path, pos: int) -> tuple[list[LiveWarning], int]:
    """Complete warning lines of ``path`` after byte ``pos``; the new position."""
    try:
        with open(path, "rb") as fh:
            fh.seek(pos)
            data = fh.read()
    except FileNotFoundError:
        return [], pos
    from grandata.live.analysis import LiveWarning  # lazy: imports dask

    end = data.rfind(b"\n") + 1  # only whole lines
    out = []
    for line in data[:end].splitlines():
        d = json.loads(line)
        out.append(LiveWarning(**{k: (math.nan if v is None else v) for k, v in d.items()}))
    return out, pos + end


def watch(run_path: str | os.PathLike, *, follow: bool = True, poll: float = 0.2,
          stop: Callable[[], bool] | None = None) -> Iterator[LiveWarning]:
    """Yield the warnings of a live run as they are written (``tail -f``).

    Parameters
    ----------
    run_path
        The run's ``RUN.nc`` (its ``RUN.warnings.jsonl`` is read).
    follow
        Keep waiting for new warnings (until ``stop()`` is true or the run's outputs exist);
        False: yield those written so far and return.
    poll
        Seconds between looks at the file.
    stop
        Called between looks; returning True ends the iteration.
    """
    paths = live_paths(run_path)
    pos = 0
    while True:
        new, pos = _read_new(paths["warnings"], pos)
        yield from new
        if not follow or (stop is not None and stop()):
            new, pos = _read_new(paths["warnings"], pos)
            yield from new
            return
        if Path(run_path).exists() and paths["measures"].exists():
            new, pos = _read_new(paths["warnings"], pos)
            yield from new
            return
        time.sleep(poll)


def run(scene: Any, out: str | os.PathLike, *, on_warning: Callable[[LiveWarning], None] | None = None,
        config: LiveConfig | None = None, **simulate_kw: Any) -> dict[str, Path]:
    """Simulate ``scene`` live into ``out``; call ``on_warning`` in this thread as warnings come.

    The simulation runs in a background thread (LAMMPS and the recorder as in
    :func:`grandata.sim.simulate`), this thread follows the warnings file and calls
    ``on_warning`` for each. ``simulate_kw`` go to :func:`grandata.sim.simulate`
    (``frames``, ``resume``, ``progress``, ...). Returns the paths of the outputs
    (:func:`grandata.live.writer.live_paths` plus ``run``).
    """
    for w in warnings(scene, out, config=config, **simulate_kw):
        if on_warning is not None:
            on_warning(w)
    return {"run": Path(out), **live_paths(out)}


def warnings(scene: Any, out: str | os.PathLike, *, config: LiveConfig | None = None,
             **simulate_kw: Any) -> Iterator[LiveWarning]:
    """Simulate ``scene`` live into ``out`` and yield each :class:`LiveWarning` as it comes.

    Errors of the simulation are raised here, after the warnings emitted before them.
    """
    from grandata.sim import simulate

    conf = load_config(scene)
    sc = conf.scene
    cfg = config if config is not None else live_config(conf, echo=False)
    done = threading.Event()
    errors: queue.Queue[BaseException] = queue.Queue()

    def target() -> None:
        try:
            simulate(sc, out, live=cfg, **simulate_kw)
        except BaseException as exc:  # re-raised in the caller's thread
            errors.put(exc)
        finally:
            done.set()

    if not simulate_kw.get("resume"):
        # a warnings file left by an earlier run of the same name must not be read as ours
        live_paths(out)["warnings"].unlink(missing_ok=True)
    th = threading.Thread(target=target, name="grandata-live", daemon=True)
    th.start()
    yield from watch(out, stop=done.is_set)
    th.join()
    if not errors.empty():
        raise errors.get()
