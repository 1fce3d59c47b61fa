"""The grid of a sweep: which scene keys vary, over which values, and the scene of each point.

``--vary loading.pressure=0.01,0.02,0.04`` names a key of a scene table (``table.key``;
``models.v_x.delta`` for a nested table) and its values (TOML values: numbers, strings in
quotes or bare, ``true``/``false``). A bare key (``pressure``) is accepted when exactly one
simulation table has it. The grid is the product of the axes, in the order given; each
point's scene is the base scene's TOML document with the point's values set, checked by
:func:`grandata.config.load_config` for every point before anything runs, and written as
``POINT/scene.toml`` (so ``grandata demo --scene POINT/scene.toml`` reproduces the point).
"""
from __future__ import annotations

import itertools
import json
import math
import os
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

from grandata.config import load_config
from grandata.sim.scene import Geometry, Loading, Material, Protocol, Scene, SceneError, Store
from grandata.sim.tables import read_document

__all__ = ["Axis", "GridPoint", "parse_vary", "grid_points", "point_document", "dump_toml",
           "KEY_UNITS"]

_SIM_TABLES = {"geometry": Geometry, "material": Material, "loading": Loading,
               "protocol": Protocol, "store": Store}
#: paper units of the keys a sweep is likely to vary (grandata.units spelling); others "1"
KEY_UNITS: dict[str, str] = {
    "loading.v_spring": "d tau_c-1", "loading.k_spring": "m tau_c-2",
    "material.k_n": "m tau_c-2", "material.k_t": "m tau_c-2",
    "protocol.dt": "tau_c", "protocol.transient": "tau_c", "protocol.max_relax_time": "tau_c",
    "geometry.width": "d", "geometry.wall_spacing": "d",
}


@dataclass(frozen=True)
class Axis:
    """One varied key: ``table`` (``"loading"``, ``"models.v_x"``), ``key``, ``values``.

    ``name`` is the dimension of the sweep's Dataset: the key itself, or ``table_key``
    when two axes share a key.
    """

    table: str
    key: str
    values: tuple[Any, ...]
    name: str = ""

    @property
    def path(self) -> str:
        """``table.key`` as given on the command line."""
        return f"{self.table}.{self.key}"

    def doc(self) -> str:
        """What the key means (the scene dataclass' field doc), for ``long_name``."""
        klass = _SIM_TABLES.get(self.table)
        if klass is not None:
            for f in fields(klass):
                if f.name == self.key:
                    return str(f.metadata.get("doc", ""))
        return ""


@dataclass(frozen=True)
class GridPoint:
    """One point of the grid: its index along every axis, its values, its folder name."""

    index: tuple[int, ...]
    values: tuple[Any, ...]
    name: str


def _value(text: str, where: str) -> Any:
    text = text.strip()
    if not text:
        raise ValueError(f"{where}: empty value")
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text  # a bare word: a string (e.g. pressure_unit=k_n)


def parse_vary(specs: Sequence[str] | Mapping[str, Sequence[Any]], base: Mapping[str, Any]
               ) -> list[Axis]:
    """Axes from ``["KEY=V1,V2", ...]`` (or ``{KEY: [V1, V2]}``) for the scene ``base``.

    Raises
    ------
    ValueError
        On a malformed spec, an unknown or ambiguous bare key, a repeated key, or an axis
        with a repeated value.
    """
    items: list[tuple[str, list[Any]]] = []
    if isinstance(specs, Mapping):
        items = [(str(k), list(v) if isinstance(v, (list, tuple)) else [v])
                 for k, v in specs.items()]
    else:
        for spec in specs:
            key, sep, vals = str(spec).partition("=")
            if not sep or not key.strip():
                raise ValueError(f"--vary {spec!r}: expected KEY=V1,V2,... "
                                 f"(e.g. loading.pressure=0.01,0.02)")
            items.append((key.strip(), [_value(v, f"--vary {key.strip()}")
                                        for v in vals.split(",")]))
    if not items:
        raise ValueError("a sweep needs at least one --vary KEY=V1,V2,...")
    axes: list[Axis] = []
    for key, values in items:
        table, _, name = key.rpartition(".")
        if not table:
            owners = [t for t, k in _SIM_TABLES.items() if name in {f.name for f in fields(k)}]
            if len(owners) != 1:
                raise ValueError(f"--vary {key}: " + (f"no simulation table has a key {key!r}; "
                                 f"write TABLE.KEY" if not owners else f"ambiguous ({owners}); "
                                 f"write TABLE.KEY"))
            table = owners[0]
        if not values:
            raise ValueError(f"--vary {key}: no values")
        if len({json.dumps(v) for v in values}) != len(values):
            raise ValueError(f"--vary {key}: repeated values {values}")
        if any(a.table == table and a.key == name for a in axes):
            raise ValueError(f"--vary {table}.{name}: given twice")
        axes.append(Axis(table, name, tuple(values)))
    names = [a.key for a in axes]
    return [Axis(a.table, a.key, a.values,
                 a.key if names.count(a.key) == 1 else f"{a.table.replace('.', '_')}_{a.key}")
            for a in axes]


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return repr(v)
    return str(v)


def _point_name(axes: Sequence[Axis], values: Sequence[Any]) -> str:
    text = ",".join(f"{a.name}={_fmt(v)}" for a, v in zip(axes, values))
    return "".join(c if c.isalnum() or c in "=,.-+_" else "_" for c in text)


def grid_points(axes: Sequence[Axis]) -> list[GridPoint]:
    """Every point of the grid (the product of the axes, the last axis varying fastest)."""
    out = []
    for index in itertools.product(*[range(len(a.values)) for a in axes]):
        values = tuple(a.values[i] for a, i in zip(axes, index))
        out.append(GridPoint(tuple(index), values, _point_name(axes, values)))
    return out


def point_document(base: Mapping[str, Any], axes: Sequence[Axis], point: GridPoint,
                   extra: Mapping[str, Mapping[str, Any]] | None = None) -> dict[str, Any]:
    """The base document with the point's values (and ``extra`` tables' keys) set."""
    doc = json.loads(json.dumps(base))  # a deep, plain copy
    for a, v in zip(axes, point.values):
        t = doc
        for part in a.table.split("."):
            t = t.setdefault(part, {})
            if not isinstance(t, dict):
                raise ValueError(f"--vary {a.path}: [{a.table}] is not a table in the scene")
        t[a.key] = v
    for table, keys in (extra or {}).items():
        doc.setdefault(table, {}).update(keys)
    return doc


def check_points(base: Mapping[str, Any], axes: Sequence[Axis], points: Sequence[GridPoint],
                 extra: Mapping[str, Mapping[str, Any]] | None = None,
                 where: str = "sweep") -> list[dict[str, Any]]:
    """Every point's document, each checked by :func:`grandata.config.load_config`."""
    docs = []
    for p in points:
        doc = point_document(base, axes, p, extra)
        try:
            load_config(doc)
        except SceneError as exc:
            raise SceneError(f"{where}: point {p.name}: {exc}") from None
        docs.append(doc)
    return docs


def read_base(scene: str | os.PathLike | Mapping[str, Any] | Scene) -> tuple[dict[str, Any], str]:
    """The base scene's TOML document (as written, so ``k_n = "collision"`` stays symbolic)
    and its name."""
    if isinstance(scene, Scene):
        if scene.path:
            scene = scene.path
        else:
            return json.loads(json.dumps(scene.to_dict(), default=str)), scene.name
    doc, path = read_document(scene if not isinstance(scene, Path) else str(scene))
    doc = json.loads(json.dumps(dict(doc)))
    name = str(doc.get("scene", {}).get("name") or (Path(path).stem if path else "scene"))
    return doc, name


# ---------------------------------------------------------------------------- TOML
def _toml_scalar(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)  # a TOML basic string (JSON escapes are TOML escapes)
    if isinstance(v, list):
        return "[" + ", ".join(_toml_scalar(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{_toml_key(k)} = {_toml_scalar(x)}" for k, x in v.items()) + " }"
    raise TypeError(f"cannot write {type(v).__name__} {v!r} as TOML")


def _toml_key(k: str) -> str:
    return k if k.replace("_", "").replace("-", "").isalnum() else json.dumps(k)


def _toml_table(lines: list[str], prefix: str, table: Mapping[str, Any]) -> None:
    scalars = {k: v for k, v in table.items() if not isinstance(v, dict)}
    subs = {k: v for k, v in table.items() if isinstance(v, dict)}
    # a sub-table whose values are all scalars and which sits under [models] or [live] is a
    # table of its own ([models.v_x]); elsewhere dict values are inline tables (T_e = {...})
    if prefix:
        lines.append(f"[{prefix}]")
    for k, v in scalars.items():
        lines.append(f"{_toml_key(k)} = {_toml_scalar(v)}")
    inline = {k: v for k, v in subs.items() if prefix and prefix.split(".")[0] != "models"}
    for k, v in inline.items():
        lines.append(f"{_toml_key(k)} = {_toml_scalar(v)}")
    lines.append("")
    for k, v in subs.items():
        if k not in inline:
            _toml_table(lines, f"{prefix}.{_toml_key(k)}" if prefix else _toml_key(k), v)


def dump_toml(doc: Mapping[str, Any]) -> str:
    """A scene document as TOML (tables, nested ``[models.M]`` tables, inline tables,
    arrays); ``tomllib.loads(dump_toml(doc)) == doc`` (checked when a point is written)."""
    lines: list[str] = []
    _toml_table(lines, "", {k: v for k, v in doc.items() if not isinstance(v, dict)})
    for k, v in doc.items():
        if isinstance(v, dict):
            _toml_table(lines, _toml_key(k), v)
    text = "\n".join(lines).lstrip("\n") + "\n"
    if tomllib.loads(text) != json.loads(json.dumps(doc)):
        raise ValueError("dump_toml: the scene does not round-trip through TOML")
    return text
