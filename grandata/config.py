"""One configuration model: a scene file, read once, every table typed and checked at load.

A scene (TOML) configures every stage of the flow. :func:`load_config` reads it and returns
a :class:`Config` whose tables are the types the stages take:

================== ================================================ ======================
table              type                                             read by
================== ================================================ ======================
simulation tables  :class:`grandata.sim.Scene` (geometry, material,  ``simulate``, pipeline
                   loading, protocol, store)
``[measures]``     :class:`MeasuresTable` (names, checked against    ``measures``, pipeline,
                   the measure registry)                             live
``[models.M]``     :class:`ModelTable` = :class:`~grandata.models.   ``models``, pipeline,
                   ModelSpec` + ``paths``                            live (``dlm`` paths)
``[events]``       :class:`grandata.events.EventParams`              ``models`` (stick
                                                                     windows), ``events``,
                                                                     pipeline, live
``[report]``       :class:`grandata.report.options.ReportOptions`    ``report``, pipeline
``[live]``         :class:`LiveTable`                                ``simulate --live``
                                                                     (:func:`grandata.live.
                                                                     live_config`)
================== ================================================ ======================

This module is the only reader of the pipeline tables: every verb, :func:`grandata.pipeline.
plan` and :func:`grandata.live.live_config` take a :class:`Config`. Every table is built by
the one helper :func:`grandata.table.from_table`; an unknown table or key, a wrong type or a
value out of range raises :class:`~grandata.sim.SceneError` naming the file, the table and
the key (``demo.toml: [models.v_x]: unknown key(s) ['dleta']``), before anything runs. The
checks that join two tables (a model of a measure the scene does not compute, a ``[live]``
threshold or a ``[store] trigger`` of an unmodelled measure) are made here, once.

The simulation tables are the simulation stage's own (:mod:`grandata.sim.scene`, which also
reads the TOML document and keeps the pipeline tables as written, for the record of a run);
this module types the pipeline tables on top of it, so that the simulation needs nothing
from the analysis stages. Reading a scene imports neither numba, xarray nor scipy (the
stages' packages load their modules on first use).
"""
from __future__ import annotations

import math
import os
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

from grandata.events.params import EventParams
from grandata.measures.registry import REGISTRY, resolve_names
from grandata.models.spec import ModelSpec
from grandata.naming import PATHS
from grandata.report.options import ReportOptions
from grandata.sim.scene import Scene, SceneError, load_scene
from grandata.table import from_table

__all__ = ["Config", "MeasuresTable", "ModelTable", "LiveTable", "load_config", "SceneError",
           "MODEL_INPUTS", "MINIMAL_MEASURES", "LIVE_PATH", "DEFAULT_FUSED_THRESHOLD"]

#: what a scene without ``[measures]`` computes: the wall velocity only
MINIMAL_MEASURES: tuple[str, ...] = ("v_x",)
#: measures the models and the events need besides the modelled ones (the offline slips
#: come from v_x, the displacements from wall_x)
MODEL_INPUTS: tuple[str, ...] = ("v_x", "wall_x")
#: the model path that runs live (statsmodels' UC path fits on stick windows of the whole run)
LIVE_PATH = "dlm"
#: ``[live] T_e`` / ``calibration``: learn the threshold / use the batch path's window
AUTO = "auto"
#: ``[live] fused_threshold``: warn when the fused score, the model's P(a slip starts within
#: H outputs), reaches 1/2 -- a slip is then more likely than not (the decision of equal
#: costs for a missed slip and a false alarm; the model file stores no operating point)
DEFAULT_FUSED_THRESHOLD = 0.5


@dataclass(frozen=True)
class MeasuresTable:
    """``[measures]``: the measures to compute, checked against the registry."""

    names: tuple[str, ...] = MINIMAL_MEASURES

    def __post_init__(self) -> None:
        names = self.names
        if isinstance(names, str) or not isinstance(names, (list, tuple)) or not all(
                isinstance(n, str) for n in names):
            raise ValueError(f"names: must be a list of measure names, got {names!r}")
        try:
            resolve_names(names)
        except ValueError as exc:
            raise ValueError(f"names: {exc}") from None
        object.__setattr__(self, "names", tuple(names))

    @classmethod
    def from_mapping(cls, table: Mapping[str, Any], *, where: str = "[measures]") -> MeasuresTable:
        """Build from a scene's ``[measures]`` table; errors name ``where`` and the key."""
        return from_table(cls, table, where)


@dataclass(frozen=True)
class ModelTable:
    """``[models.<measure>]``: the model of one measure and the paths that run it.

    ``paths`` is read here and nowhere else: the spec gets the other keys.
    """

    spec: ModelSpec
    paths: tuple[str, ...] = PATHS

    @classmethod
    def from_mapping(cls, table: Mapping[str, Any], *, where: str) -> ModelTable:
        """Build from ``[models.<measure>]`` (``where = "models.<measure>"``)."""
        cfg = dict(table)
        paths = cfg.pop("paths", list(PATHS))
        if isinstance(paths, str) or not isinstance(paths, list) or not paths:
            raise ValueError(f"[{where}] paths: must be a non-empty list of {list(PATHS)}, got {paths!r}")
        bad = sorted(set(paths) - set(PATHS))
        if bad:
            raise ValueError(f"[{where}] paths {bad} unknown; use {' and/or '.join(map(repr, PATHS))}")
        try:
            spec = ModelSpec.from_mapping(cfg, where=where)
        except (TypeError, ValueError) as exc:
            msg = str(exc)
            raise ValueError(msg if msg.startswith(f"[{where}]") else f"[{where}] {msg}") from None
        return cls(spec, tuple(paths))

    def to_dict(self) -> dict[str, Any]:
        """Plain values (JSON-ready), for fingerprints and manifests."""
        return {"spec": asdict(self.spec), "paths": list(self.paths)}


def _auto_or(value: Any, ok: bool, key: str, what: str) -> None:
    if value != AUTO and not ok:
        raise ValueError(f"{key}: {what} or \"{AUTO}\", got {value!r}")


def _positive(v: Any) -> bool:
    return not isinstance(v, bool) and isinstance(v, (int, float)) and math.isfinite(v) and v > 0


@dataclass(frozen=True)
class LiveTable:
    """``[live]``: the live analysis' thresholds, calibration window and terminal echo::

        [live]
        T_e = { v_x = 0.1, f_plr = 0.1, w2b0 = 0.4 }   # or "auto" (the default)
        calibration = 2000     # samples before the filters start (default: 10 % of the run)
        echo = true            # print each warning on the terminal
        fused_model = "fused.json"   # a `grandata predict train` file (relative to the scene)
        fused_threshold = 0.5        # warn when the fused score reaches it (default 0.5)

    ``T_e = "auto"`` (or a measure left out) learns the threshold on the calibration window
    (:class:`grandata.live.LiveAnalysis`). Which measures a threshold may name (the
    modelled ones) is checked by :class:`Config`, which knows ``[models]``. ``fused_model``
    scores every output with the fused warning (:mod:`grandata.live.fused`); the file itself
    is read and checked against the live measures by :func:`grandata.live.live_config`
    (:attr:`Config.fused_model_path` resolves it). ``fused_threshold`` defaults to
    :data:`DEFAULT_FUSED_THRESHOLD`.
    """

    T_e: Any = AUTO
    calibration: Any = AUTO
    echo: bool = True
    fused_model: str | None = None
    fused_threshold: float = DEFAULT_FUSED_THRESHOLD

    def __post_init__(self) -> None:
        what = "a table of thresholds per measure"
        if isinstance(self.T_e, Mapping):
            for k, v in self.T_e.items():
                _auto_or(v, _positive(v), f"T_e.{k}", "must be a number > 0")
            object.__setattr__(self, "T_e", dict(self.T_e))
        elif self.T_e != AUTO:
            raise ValueError(f"T_e: {what} or \"{AUTO}\", got {self.T_e!r}")
        cal = self.calibration
        _auto_or(cal, not isinstance(cal, bool) and isinstance(cal, int) and cal >= 1,
                 "calibration", "a number of samples >= 1")
        if not isinstance(self.echo, bool):
            raise ValueError(f"echo: must be true or false, got {self.echo!r}")
        if self.fused_model is not None and not (isinstance(self.fused_model, str)
                                                 and self.fused_model.strip()):
            raise ValueError(f"fused_model: the path of a model file (a string), got "
                             f"{self.fused_model!r}")
        th = self.fused_threshold
        if isinstance(th, bool) or not isinstance(th, (int, float)) or not 0 < th < 1:
            raise ValueError(f"fused_threshold: a probability in (0, 1), got {th!r}")

    @property
    def thresholds(self) -> dict[str, Any]:
        """``{measure: T_e}`` as given (``"auto"`` or a number; a measure left out: auto)."""
        return dict(self.T_e) if isinstance(self.T_e, Mapping) else {}

    @property
    def calibration_samples(self) -> int | None:
        """The calibration window in samples, None for the batch path's (``"auto"``)."""
        return None if self.calibration == AUTO else int(self.calibration)

    @classmethod
    def from_mapping(cls, table: Mapping[str, Any], *, where: str = "[live]") -> LiveTable:
        """Build from a scene's ``[live]`` table; errors name ``where`` and the key."""
        return from_table(cls, table, where)


def _beside(scene: Scene, path: str) -> Path:
    """A path of a scene's table, relative to the scene file's folder (``~`` expanded)."""
    p = Path(path).expanduser()
    if not p.is_absolute() and scene.path:
        p = Path(scene.path).parent / p
    return p


@dataclass(frozen=True)
class Config:
    """A scene with every table typed: what each stage of the flow is asked to do.

    Attributes
    ----------
    scene
        The simulation (:class:`grandata.sim.Scene`: its tables validated, defaults filled in).
    measures
        ``[measures]``, or None when the scene has no such table.
    models
        ``{measure: ModelTable}`` of the ``[models.<measure>]`` tables (empty: no models).
    events
        ``[events]``, or None when the scene has none (the pipeline then uses the paper's
        parameters if it runs the events at all).
    report
        ``[report]``, or None.
    live
        ``[live]``, or its defaults when the scene keeps only some frames (``[store]
        frames``: that needs the live analysis), else None. The live analysis itself is
        :func:`grandata.live.live_config` of this Config.
    """

    scene: Scene
    measures: MeasuresTable | None = None
    models: dict[str, ModelTable] = field(default_factory=dict)
    events: EventParams | None = None
    report: ReportOptions | None = None
    live: LiveTable | None = None

    @property
    def path(self) -> str | None:
        """The scene file, if it was read from one."""
        return self.scene.path

    @property
    def where(self) -> str:
        """The prefix of this scene's messages (``"FILE: "``, or empty)."""
        return f"{self.scene.path}: " if self.scene.path else ""

    @property
    def event_params(self) -> EventParams:
        """``[events]``, or the paper's parameters when the scene has no such table."""
        return self.events if self.events is not None else EventParams()

    @property
    def computed_measures(self) -> tuple[str, ...]:
        """What the flow computes: ``[measures] names``, else :data:`MINIMAL_MEASURES`."""
        return self.measures.names if self.measures is not None else MINIMAL_MEASURES

    @property
    def fused_model_path(self) -> Path | None:
        """``[live] fused_model``, relative to the scene file's folder (None: not given)."""
        if self.live is None or self.live.fused_model is None:
            return None
        return _beside(self.scene, self.live.fused_model)

    @property
    def needs_live(self) -> bool:
        """True if the scene's ``[store]`` keeps only some frames (that needs the live analysis)."""
        return self.scene.store.frames != "all"

    @property
    def live_models(self) -> dict[str, ModelSpec]:
        """``{measure: spec}`` of the models whose ``paths`` run the discount filter
        (:data:`LIVE_PATH`), the ones the live analysis runs."""
        return {m: t.spec for m, t in self.models.items() if LIVE_PATH in t.paths}

    def check_models_computed(self) -> None:
        """Raise SceneError if a ``[models.M]`` models a measure the flow does not compute
        (:attr:`computed_measures`). :meth:`from_scene` checks it when the scene has a
        ``[measures]`` table; the pipeline and the live analysis, which compute the
        minimal measures without one, check it always."""
        names = list(self.computed_measures)
        for m in self.models:
            if m not in names:
                raise SceneError(f"{self.where}[models.{m}] models a measure that [measures] "
                                 f"names does not list ({names})")

    def check_live(self) -> None:
        """Raise SceneError on a ``[live] T_e`` or a ``[store] trigger`` naming a measure the
        live analysis does not model (:attr:`live_models`)."""
        live = self.live if self.live is not None else LiveTable()
        models = sorted(self.live_models)
        for k in live.thresholds:
            if k not in models:
                raise SceneError(f"{self.where}[live] T_e: {k!r} is not a modelled measure "
                                 f"({models})")
        trig = self.scene.store.trigger
        if self.scene.store.frames == "events" and trig != "slips" and trig not in models:
            raise SceneError(f"{self.where}[store] trigger: \"slips\" or a modelled measure "
                             f"({models}), got {trig!r}")

    @classmethod
    def from_scene(cls, scene: Scene) -> Config:
        """Type and check the pipeline tables of a loaded scene."""
        where = f"{scene.path}: " if scene.path else ""
        try:
            measures = (MeasuresTable.from_mapping(scene.measures)
                        if scene.measures is not None else None)
            models = {m: ModelTable.from_mapping(t, where=f"models.{m}")
                      for m, t in (scene.models or {}).items()}
            events = EventParams.from_mapping(scene.events) if scene.events is not None else None
            report = ReportOptions.from_mapping(scene.report) if scene.report is not None else None
            if report is not None and report.fused_model is not None:
                report = replace(report, fused_model=str(_beside(scene, report.fused_model)))
            live = (LiveTable.from_mapping(scene.live) if scene.live is not None
                    else LiveTable() if scene.store.frames != "all" else None)
        except ValueError as exc:
            raise SceneError(f"{where}{exc}") from None
        for m in models:
            if m not in REGISTRY:
                raise SceneError(f"{where}[models.{m}]: {m!r} is not a measure "
                                 f"(known: {sorted(REGISTRY)})")
        config = cls(scene, measures, models, events, report, live)
        # without [measures], a verb models what its input holds; the pipeline and the
        # live analysis, which compute MINIMAL_MEASURES then, check that case themselves
        if measures is not None:
            config.check_models_computed()
        if live is not None:
            config.check_models_computed()
            config.check_live()
        return config

    def replace(self, **changes: Any) -> Config:
        """A copy with some typed tables replaced."""
        return replace(self, **changes)


def load_config(source: str | os.PathLike | Mapping[str, Any] | Scene | Config) -> Config:
    """Read a scene (a TOML file, a TOML string, a dict of tables, a shipped scene name such
    as ``"demo"``, or a loaded :class:`~grandata.sim.Scene`) and check every table. A
    :class:`Config` is returned as it is.

    Raises
    ------
    SceneError
        Naming the file, the table and the key at fault.
    FileNotFoundError
        If a path does not exist.
    """
    if isinstance(source, Config):
        return source
    scene = source if isinstance(source, Scene) else load_scene(
        source if isinstance(source, Mapping) else (str(source) if isinstance(source, Path) else source))
    return Config.from_scene(scene)
