"""Live runs from a scene, for the command line and for notebooks.

* :func:`live_config` -- what a scene asks the live analysis to do: its ``[measures]``,
  ``[models.*]`` (the discount-filter path), ``[events] m`` and ``burn_in``, ``[store]``
  and the optional ``[live]`` table::

      [live]
      T_e = { v_x = 0.1, f_plr = 0.1, w2b0 = 0.4 }   # or "auto" (the default)
      calibration = 2000     # samples before the filters start (default: 10 % of the run)
      echo = true            # print each warning on the terminal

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

from grandata.live.writer import LiveConfig, live_paths

if TYPE_CHECKING:
    from grandata.live.analysis import LiveWarning

__all__ = ["live_config", "run", "warnings", "watch", "needs_live"]

_LIVE_KEYS = ("T_e", "calibration", "echo")


def needs_live(scene: Any) -> bool:
    """True if the scene's ``[store]`` keeps only some frames (that needs the live analysis)."""
    return scene.store.frames != "all"


def live_config(scene: Any, *, echo: bool | None = None) -> LiveConfig:
    """The :class:`LiveConfig` a scene asks for (see the module docstring).

    Raises
    ------
    ValueError
        On an unknown ``[live]`` key, a bad threshold, or a model of a measure the scene does
        not compute; the message names the scene file and the table.
    """
    where = f"{scene.path}: " if scene.path else ""
    live = dict(scene.live or {})
    unknown = sorted(set(live) - set(_LIVE_KEYS))
    if unknown:
        raise ValueError(f"{where}[live]: unknown key(s) {unknown}; allowed: {list(_LIVE_KEYS)}")
    measures = list((scene.measures or {}).get("names", ["v_x"]))
    models = {}
    for name, table in (scene.models or {}).items():
        t = dict(table)
        paths = t.pop("paths", ["dlm", "uc"])
        if "dlm" in paths:
            models[name] = t
    for name in models:
        if name not in measures:
            raise ValueError(f"{where}[models.{name}] models a measure that [measures] names "
                             f"does not list ({measures})")
    if models and "v_x" not in measures:
        measures.insert(0, "v_x")
    T = live.get("T_e", "auto")
    if isinstance(T, str):
        if T != "auto":
            raise ValueError(f"{where}[live] T_e: a table of thresholds per measure or "
                             f"\"auto\", got {T!r}")
        thresholds: dict[str, Any] = {}
    elif isinstance(T, dict):
        thresholds = {}
        for k, v in T.items():
            if k not in models:
                raise ValueError(f"{where}[live] T_e: {k!r} is not a modelled measure "
                                 f"({sorted(models)})")
            if v != "auto" and (isinstance(v, bool) or not isinstance(v, (int, float))
                                or not math.isfinite(v) or v <= 0):
                raise ValueError(f"{where}[live] T_e.{k}: must be a number > 0 or \"auto\", "
                                 f"got {v!r}")
            thresholds[k] = v
    else:
        raise ValueError(f"{where}[live] T_e: a table of thresholds per measure or \"auto\", "
                         f"got {T!r}")
    cal = live.get("calibration", "auto")
    if cal != "auto" and (isinstance(cal, bool) or not isinstance(cal, int) or cal < 1):
        raise ValueError(f"{where}[live] calibration: a number of samples >= 1 or \"auto\", "
                         f"got {cal!r}")
    from grandata.events import EventParams  # noqa: PLC0415

    ev = EventParams.from_mapping(scene.events or {}, where=f"{where}[events]")

    trig = scene.store.trigger
    if scene.store.frames == "events":
        if trig == "slips" and "v_x" not in measures:
            measures.insert(0, "v_x")
        elif trig != "slips" and trig not in models:
            raise ValueError(f"{where}[store] trigger: \"slips\" or a modelled measure "
                             f"({sorted(models)}), got {trig!r}")
    return LiveConfig(v_l=ev.v_l, measures=measures, models=models,
                      thresholds=thresholds, m=ev.m, burn_in=ev.burn_in,
                      calibration=None if cal == "auto" else int(cal), store=scene.store,
                      echo=bool(live.get("echo", True)) if echo is None else echo)


def _read_new(path: Path, pos: int) -> tuple[list[LiveWarning], int]:
    """Complete warning lines of ``path`` after byte ``pos``; the new position."""
    try:
        with open(path, "rb") as fh:
            fh.seek(pos)
            data = fh.read()
    except FileNotFoundError:
        return [], pos
    from grandata.live.analysis import LiveWarning  # noqa: PLC0415 - lazy: imports dask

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
    from grandata.sim import load_scene, simulate  # noqa: PLC0415

    sc = scene if hasattr(scene, "store") else load_scene(scene)
    cfg = config if config is not None else live_config(sc, echo=False)
    done = threading.Event()
    errors: queue.Queue[BaseException] = queue.Queue()

    def target() -> None:
        try:
            simulate(sc, out, live=cfg, **simulate_kw)
        except BaseException as exc:  # noqa: BLE001 - re-raised in the caller's thread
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
