"""Reading the tables of a scene file into typed dataclasses, with errors naming table and key.

:func:`build_table` turns a TOML table into the dataclass of that table, refusing unknown
keys and coercing each value to its field's type (:func:`coerce`); :func:`check` raises the
:class:`~grandata.sim.scene.SceneError` of a value out of range.
"""
from __future__ import annotations

import math
import os
import tomllib
from collections.abc import Mapping
from dataclasses import fields
from pathlib import Path
from typing import Any

from grandata.table import from_table

__all__ = ["SceneError", "check", "check_finite", "json_default", "plain", "build_table", "coerce",
           "read_document", "SCENES"]

#: the scenes shipped with grandata (``load_scene("demo")``)
SCENES = Path(__file__).resolve().parent.parent / "scenes"


class SceneError(ValueError):
    """A scene file or dictionary is invalid; the message names the table and the key."""


def check(ok: bool, table: str, key: str, msg: str) -> None:
    """Raise ``SceneError("[table] key: msg")`` unless ``ok``."""
    if not ok:
        raise SceneError(f"[{table}] {key}: {msg}")


def check_finite(obj: Any, table: str, nan_ok: tuple[str, ...] = ()) -> None:
    """Raise SceneError unless every float field of the table ``obj`` is a finite number.

    Every number of the simulation tables enters the physics (a stiffness, a friction
    coefficient, a time, a width): ``inf`` or ``nan`` there would reach LAMMPS, fail
    later, or run to a meaningless result. ``nan_ok`` names the fields whose ``nan``
    means "derive the default" (resolved by the caller).
    """
    for f in fields(obj):
        kind = f.type if isinstance(f.type, str) else getattr(f.type, "__name__", "")
        if kind == "float":
            val = getattr(obj, f.name)
            if f.name in nan_ok and math.isnan(val):
                continue
            check(math.isfinite(val), table, f.name, f"must be a finite number, got {val}")


def json_default(obj: Any) -> Any:
    """JSON fallback for scene values (non-finite floats and the like become strings)."""
    if isinstance(obj, float) and not math.isfinite(obj):
        return str(obj)
    return str(obj)


def plain(obj: Any) -> Any:
    """Deep copy of TOML data into plain dicts/lists (tomllib already gives those)."""
    if isinstance(obj, Mapping):
        return {str(k): plain(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [plain(v) for v in obj]
    return obj


def build_table(klass: type, tname: str, table: Mapping[str, Any]) -> Any:
    """The dataclass ``klass`` of table ``tname`` from its TOML values (unknown keys refused),
    by the one table helper :func:`grandata.table.from_table`, each value coerced to its
    field's type (:func:`coerce`)."""
    def typed(f: Any, val: Any) -> Any:
        kind = f.type if isinstance(f.type, str) else getattr(f.type, "__name__", str(f.type))
        return coerce(tname, f.name, kind, val)

    return from_table(klass, table, f"[{tname}]", coerce=typed, error=SceneError, prefix=False)


def coerce(tname: str, key: str, kind: str, val: Any) -> Any:
    """A TOML value as the field type ``kind`` (bool, int, float, str), or SceneError."""
    if kind == "bool":
        if not isinstance(val, bool):
            raise SceneError(f"[{tname}] {key}: must be true or false, got {val!r}")
        return val
    if kind == "int":
        if isinstance(val, bool) or not isinstance(val, int):
            if isinstance(val, float) and val.is_integer():
                return int(val)
            raise SceneError(f"[{tname}] {key}: must be an integer, got {val!r}")
        return val
    if kind == "float":
        if tname == "material" and key == "k_n" and val == "collision":
            return math.nan
        if isinstance(val, bool) or not isinstance(val, (int, float)):
            hint = ' (or "collision")' if (tname, key) == ("material", "k_n") else ""
            raise SceneError(f"[{tname}] {key}: must be a number{hint}, got {val!r}")
        if not math.isfinite(float(val)):
            raise SceneError(f"[{tname}] {key}: must be a finite number, got {val}")
        return float(val)
    if kind == "str":
        if not isinstance(val, str):
            raise SceneError(f"[{tname}] {key}: must be a string, got {val!r}")
        return val
    return val  # pragma: no cover - every field has one of the kinds above


def read_document(source: str | os.PathLike | Mapping[str, Any]) -> tuple[Mapping[str, Any], str | None]:
    """The tables of a scene document and the file they came from (None for text or a dict).

    ``source`` is a dict of tables, a string holding TOML (it must contain a newline or a
    ``[``), a path, or the name of a shipped scene (``"demo"``, ``"paper"``).
    """
    if isinstance(source, Mapping):
        return source, None
    if isinstance(source, str) and ("\n" in source or source.lstrip().startswith("[")):
        try:
            return tomllib.loads(str(source)), None
        except tomllib.TOMLDecodeError as exc:
            raise SceneError(f"scene text is not valid TOML: {exc}") from None
    p = Path(source)
    if not p.exists() and p.suffix == "" and (SCENES / f"{p.name}.toml").exists():
        p = SCENES / f"{p.name}.toml"
    if not p.exists():
        raise FileNotFoundError(f"{p}: no such scene file (shipped scenes: "
                                f"{sorted(q.stem for q in SCENES.glob('*.toml'))})")
    if p.is_dir():
        raise SceneError(f"{p}: is a folder, not a scene file (TOML)")
    if not p.is_file():  # a FIFO or a device would hang or never end (issue 21, item 10)
        raise SceneError(f"{p}: not a regular file (a FIFO, a device, ...); give a scene file")
    try:
        with open(p, "rb") as fh:
            data = tomllib.load(fh)
    except tomllib.TOMLDecodeError as exc:
        raise SceneError(f"{p}: not valid TOML: {' '.join(str(exc).split())}") from None
    except UnicodeDecodeError as exc:
        raise SceneError(f"{p}: not a scene file: not UTF-8 text (byte "
                         f"{exc.object[exc.start:exc.start + 1]!r} at offset {exc.start})") from None
    if not data:
        raise SceneError(f"{p}: the scene file is empty; write the tables you mean "
                         f"(grandata/scenes/paper.toml lists every key), or use a shipped "
                         f"scene ({', '.join(sorted(q.stem for q in SCENES.glob('*.toml')))})")
    return data, str(p)


def field_doc(doc: str, **kw: Any) -> dict[str, Any]:
    """``dataclasses.field`` keywords carrying a key's documentation (``grandata scene``
    and the error messages read it)."""
    return {"metadata": {"doc": doc, **kw}}
