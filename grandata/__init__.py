"""grandata: early warning of slip events in sheared granular matter.

The flow is ``scene -> simulate -> raw run (netCDF) -> measures -> models -> events -> report``;
every stage is a plain function on xarray objects (see README.md).

Top-level names: :func:`open_run`, :func:`open_nme`, :func:`open_events` (NME and events
files as trees: one group ``<path>/<measure>`` per model output), :func:`validate`,
:class:`SchemaError`; the stages are the
sub-packages :mod:`grandata.sim`, :mod:`grandata.measures`, :mod:`grandata.models`,
:mod:`grandata.events`, :mod:`grandata.report` and :mod:`grandata.pipeline` (also
:mod:`grandata.config`, :mod:`grandata.live`, :mod:`grandata.regime`, ...: every name of
:data:`SUBMODULES`), each loaded on first use (``grandata.live`` works after ``import
grandata``).
"""
from __future__ import annotations

__version__ = "0.1.0"
__all__ = ["open_run", "open_nme", "open_events", "validate", "SchemaError", "__version__"]

#: the sub-packages and modules ``grandata.<name>`` loads on first use (PEP 562, SPEC 1):
#: ``import grandata`` itself imports none of them
SUBMODULES = ("cli", "config", "events", "io", "live", "measures", "models", "naming",
              "pipeline", "predict", "progress", "regime", "report", "scheduler", "schema",
              "sim", "skill", "sweep", "table", "units", "limits")


def __getattr__(name: str):
    # lazy (PEP 562): ``import grandata.<stage>`` loads only what that stage needs (the
    # recorder's writer process starts in 0.2 s instead of 0.7 s without xarray and scipy)
    if name in ("SchemaError", "validate"):
        from grandata import schema

        return getattr(schema, name)
    if name in ("open_run", "open_nme", "open_events"):
        from grandata.io import netcdf

        return getattr(netcdf, name)
    import importlib

    if name in SUBMODULES:
        return importlib.import_module(f"grandata.{name}")
    raise AttributeError(f"module 'grandata' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted({*globals(), *__all__, *SUBMODULES})
