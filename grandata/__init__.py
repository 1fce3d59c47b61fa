"""grandata: early warning of slip events in sheared granular matter.

The flow is ``scene -> simulate -> raw run (netCDF) -> measures -> models -> events -> report``;
every stage is a plain function on xarray objects (see README.md).

Top-level names: :func:`open_run`, :func:`validate`, :class:`SchemaError`; the stages are the
sub-packages :mod:`grandata.sim`, :mod:`grandata.measures`, :mod:`grandata.models`,
:mod:`grandata.events`, :mod:`grandata.report` and :mod:`grandata.pipeline`.
"""
from __future__ import annotations

__version__ = "0.1.0"
__all__ = ["open_run", "validate", "SchemaError", "__version__"]


def __getattr__(name: str):
    # lazy (PEP 562): ``import grandata.<stage>`` loads only what that stage needs (the
    # recorder's writer process starts in 0.2 s instead of 0.7 s without xarray and scipy)
    if name in ("SchemaError", "validate"):
        from grandata import schema

        return getattr(schema, name)
    if name == "open_run":
        from grandata.io.netcdf import open_run

        return open_run
    import importlib

    if name in ("io", "sim", "measures", "models", "events", "report", "pipeline", "schema"):
        return importlib.import_module(f"grandata.{name}")
    raise AttributeError(f"module 'grandata' has no attribute {name!r}")
