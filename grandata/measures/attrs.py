"""CF attributes of the measures: of each measure's variable, of ``time``, of the dataset.

The units and long names come from their one home (``data_schema/measures.json`` through
the registry, and :mod:`grandata.units` for the paper's scales); :mod:`grandata.measures.core`
and the live analysis both write them through these functions.
"""
from __future__ import annotations

import datetime as _dt
from collections.abc import Iterable, Mapping
from typing import Any

import xarray as xr

from grandata import units
from grandata.measures.registry import Measure, get

__all__ = ["MEASURES_SCHEMA", "time_attrs", "variable_attrs", "measure_attrs", "measures_attrs"]


def _schema_tag() -> str:
    from grandata.schema import load_schema

    sc = load_schema("measures")
    return f"{sc['name']} {sc['version']}"


MEASURES_SCHEMA = _schema_tag()


def time_attrs(scales: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """CF attributes of a measures dataset's ``time`` (``data_schema/measures.json``), its
    packing to seconds from the run's scales (:func:`grandata.units.time_attrs`)."""
    from grandata.io.writer import cf_attrs
    from grandata.schema import load_schema

    return {**cf_attrs(load_schema("measures")["variables"]["time"]), **units.time_attrs(scales)}


def variable_attrs(ds: xr.Dataset, m: Measure) -> dict[str, Any]:
    """CF attributes of measure ``m`` computed from the run ``ds`` (units of its inputs)."""
    raw_units = {v: units.unit_of(ds[v]) for v in ([m.units_from] if m.units_from else [])
                 if v in ds.variables and ({"units", "grandata_unit"} & set(ds[v].attrs))}
    return measure_attrs(m.name, raw_units)


def measure_attrs(name: str, raw_units: Mapping[str, str] | None = None) -> dict[str, Any]:
    """CF attributes of measure ``name``'s output variable.

    ``raw_units`` maps raw variable names to their unit in the paper's scales (a force
    measure takes the unit of ``fn``; :func:`grandata.units.unit_of` reads it from a
    variable); without it the schema's unit (``data_schema/measures.json``) is used. Paper
    units become ``units = "1"`` plus ``grandata_unit`` (:mod:`grandata.units`).
    """
    m = get(name)
    unit = m.unit
    if m.units_from and raw_units and m.units_from in raw_units:
        unit = units.unit_of({"units": str(raw_units[m.units_from])})
    cf = units.attrs_for(unit)  # a run stating its own UDUNITS unit ("N") keeps it
    return {
        **cf,
        "long_name": m.long_name,
        "method": m.method,
        "references": m.reference,
        "grandata_pair_measure": int(m.pair),
    }


def measures_attrs(run_attrs: Mapping[str, Any], names: Iterable[str], how: str) -> dict[str, Any]:
    """Global attributes of a measures dataset made from a run's attributes.

    The run's attributes, plus ``grandata_schema``, ``grandata_measures`` and a
    ``history`` line saying ``how`` the measures were computed.
    """
    attrs = dict(run_attrs)
    attrs.pop("grandata_partial", None)
    stamp = _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%dT%H:%M:%SZ")
    line = f"{stamp}: {how}"
    attrs["history"] = (str(attrs["history"]).rstrip("\n") + "\n" + line) if attrs.get("history") else line
    attrs["Conventions"] = attrs.get("Conventions", "CF-1.11")
    attrs["grandata_schema"] = MEASURES_SCHEMA
    attrs["grandata_measures"] = ",".join(names)
    attrs["title"] = f"grandata analysis of {run_attrs.get('title') or 'a raw run'}"
    for k, v in units.global_attrs(run_attrs).items():  # the scales of the paper's units
        attrs.setdefault(k, v)
    return attrs
