"""The one helper that turns a scene table (TOML) into the frozen dataclass of that table.

Every typed table of a scene -- the simulation's ``[geometry]`` ... ``[store]``
(:mod:`grandata.sim.scene`), ``[measures]``, ``[models.<measure>]`` and ``[live]``
(:mod:`grandata.config`), ``[events]`` (:class:`grandata.events.EventParams`) and
``[report]`` (:class:`grandata.report.options.ReportOptions`) -- is built by
:func:`from_table`: unknown keys are refused with the one message
``<where>: unknown key(s) [...]; allowed: [...]``, each value may be coerced to its field's
type, and the dataclass' own checks (``__post_init__``) run, their message prefixed by
``where`` (e.g. ``"[events]"``) unless it already names the table.

This module imports nothing but the standard library, so that reading a scene stays light
(the bottom layer of ``[tool.importlinter]``).
"""
from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping
from dataclasses import Field, fields
from typing import Any

__all__ = ["check_keys", "from_table"]


def check_keys(table: Mapping[str, Any], allowed: Iterable[str], where: str,
               error: type[Exception] = ValueError) -> None:
    """Raise ``error("<where>: unknown key(s) [...]; allowed: [...]")`` on a key not allowed."""
    allowed = set(allowed)
    unknown = sorted(set(table) - allowed)
    if unknown:
        raise error(f"{where}: unknown key(s) {unknown}; allowed: {sorted(allowed)}")


def from_table(cls: type, table: Mapping[str, Any], where: str, *,
               coerce: Callable[[Field, Any], Any] | None = None,
               error: type[Exception] = ValueError, extra: Iterable[str] = (),
               prefix: bool = True) -> Any:
    """The dataclass ``cls`` of a scene table.

    Parameters
    ----------
    cls
        A dataclass; its fields are the table's keys.
    table
        The table as written (keys -> TOML values).
    where
        The table, as the messages name it (``"[events]"``, ``"demo.toml: [live]"``).
    coerce
        ``coerce(field, value)``: the value as the field's type, or an ``error`` naming the
        key (the simulation tables coerce; the pipeline tables check in ``__post_init__``).
    error
        The exception raised (:class:`ValueError`, or :class:`grandata.sim.SceneError`).
    extra
        Keys allowed besides the fields, read by the caller (and not passed to ``cls``).
    prefix
        Prefix the messages of ``cls``' own checks with ``where`` (False: they already name
        the table, as the simulation tables' do).

    Raises
    ------
    error
        On an unknown key, a value ``coerce`` refuses, or a fault ``cls`` finds.
    """
    known = {f.name: f for f in fields(cls)}
    extra = tuple(extra)
    check_keys(table, [*known, *extra], where, error)
    kw = {k: (coerce(known[k], v) if coerce is not None else v)
          for k, v in table.items() if k not in extra}
    try:
        return cls(**kw)
    except (TypeError, ValueError) as exc:
        if not prefix or isinstance(exc, error) and str(exc).startswith(where):
            raise
        raise error(f"{where} {exc}") from None
