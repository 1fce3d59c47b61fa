"""One configuration model: a scene file, read once, every table typed and checked at load.

A scene (TOML) configures every stage of the flow. :func:`load_config` reads it and returns
a :class:`Config` whose tables are the types the stages take:

================== ================================================ ======================
table              type                                             read by
================== ================================================ ======================
simulation tables  :class:`grandata.sim.Scene` (geometry, material,  ``simulate``, pipeline
                   loading, protocol, store)
``[measures]``     :class:`MeasuresTable` (names, checked against    ``measures``, pipeline
                   the measure registry)
``[models.M]``     :class:`ModelTable` = :class:`~grandata.models.   ``models``, pipeline
                   ModelSpec` + ``paths``
``[events]``       :class:`grandata.events.EventParams`              ``models`` (stick
                                                                     windows), ``events``,
                                                                     pipeline
``[report]``       :class:`grandata.report.options.ReportOptions`    ``report``, pipeline
``[live]``         :class:`grandata.live.LiveConfig`                 ``simulate --live``
================== ================================================ ======================

Every verb and :func:`grandata.pipeline.plan` read only this. An unknown table or key, a
wrong type or a value out of range raises :class:`~grandata.sim.SceneError` naming the file,
the table and the key (``demo.toml: [models.v_x]: unknown key(s) ['dleta']``), before
anything runs.

The simulation tables are the simulation stage's own (:mod:`grandata.sim.scene`, which also
reads the TOML document and keeps the pipeline tables as written, for the record of a run);
this module types the pipeline tables on top of it, so that the simulation needs nothing
from the analysis stages.
"""
from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from grandata.events.params import EventParams
from grandata.live.api import live_config
from grandata.live.writer import LiveConfig
from grandata.measures.registry import REGISTRY, resolve_names
from grandata.models.spec import ModelSpec
from grandata.naming import PATHS
from grandata.report.options import ReportOptions
from grandata.sim.scene import Scene, SceneError, load_scene

__all__ = ["Config", "MeasuresTable", "ModelTable", "load_config", "SceneError",
           "MODEL_INPUTS", "MINIMAL_MEASURES"]

#: what a scene without ``[measures]`` computes: the wall velocity only
MINIMAL_MEASURES: tuple[str, ...] = ("v_x",)
#: measures the models and the events need besides the modelled ones (the offline slips
#: come from v_x, the displacements from wall_x)
MODEL_INPUTS: tuple[str, ...] = ("v_x", "wall_x")


@dataclass(frozen=True)
class MeasuresTable:
    """``[measures]``: the measures to compute, checked against the registry."""

    names: tuple[str, ...]

    @classmethod
    def from_mapping(cls, table: Mapping[str, Any], *, where: str = "[measures]") -> MeasuresTable:
        unknown = sorted(set(table) - {"names"})
        if unknown:
            raise ValueError(f"{where}: unknown key(s) {unknown}; allowed: ['names']")
        names = table.get("names", list(MINIMAL_MEASURES))
        if not isinstance(names, list) or not all(isinstance(n, str) for n in names):
            raise ValueError(f"{where} names: must be a list of measure names, got {names!r}")
        try:
            resolve_names(names)
        except ValueError as exc:
            raise ValueError(f"{where} names: {exc}") from None
        return cls(tuple(names))


@dataclass(frozen=True)
class ModelTable:
    """``[models.<measure>]``: the model of one measure and the paths that run it."""

    spec: ModelSpec
    paths: tuple[str, ...] = PATHS

    @classmethod
    def from_mapping(cls, table: Mapping[str, Any], *, where: str) -> ModelTable:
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
        from dataclasses import asdict

        return {"spec": asdict(self.spec), "paths": list(self.paths)}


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
        The live analysis (:func:`grandata.live.live_config`) when the scene has a
        ``[live]`` table or keeps only some frames (``[store] frames``), else None.
    """

    scene: Scene
    measures: MeasuresTable | None = None
    models: dict[str, ModelTable] = field(default_factory=dict)
    events: EventParams | None = None
    report: ReportOptions | None = None
    live: LiveConfig | None = None

    @property
    def path(self) -> str | None:
        """The scene file, if it was read from one."""
        return self.scene.path

    @property
    def event_params(self) -> EventParams:
        """``[events]``, or the paper's parameters when the scene has no such table."""
        return self.events if self.events is not None else EventParams()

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
        except ValueError as exc:
            raise SceneError(f"{where}{exc}") from None
        for m in models:
            # without [measures], a verb models what its input holds; the pipeline, which
            # computes [measures] only (default MINIMAL_MEASURES), checks that case itself
            if measures is not None and m not in measures.names:
                raise SceneError(f"{where}[models.{m}] models a measure that [measures] names "
                                 f"does not list ({list(measures.names)})")
            if m not in REGISTRY:
                raise SceneError(f"{where}[models.{m}]: {m!r} is not a measure "
                                 f"(known: {sorted(REGISTRY)})")
        live = None
        if scene.live is not None or scene.store.frames != "all":
            try:
                live = live_config(scene)
            except ValueError as exc:
                raise SceneError(str(exc)) from None
        return cls(scene, measures, models, events, report, live)


def load_config(source: str | os.PathLike | Mapping[str, Any] | Scene) -> Config:
    """Read a scene (a TOML file, a TOML string, a dict of tables, a shipped scene name such
    as ``"demo"``, or a loaded :class:`~grandata.sim.Scene`) and check every table.

    Raises
    ------
    SceneError
        Naming the file, the table and the key at fault.
    FileNotFoundError
        If a path does not exist.
    """
    scene = source if isinstance(source, Scene) else load_scene(
        source if isinstance(source, Mapping) else (str(source) if isinstance(source, Path) else source))
    return Config.from_scene(scene)
