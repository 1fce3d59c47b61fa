"""grandata: early warning of slip events in sheared granular matter.

The flow is ``scene -> simulate -> raw run (netCDF) -> measures -> models -> events -> report``;
every stage is a plain function on xarray objects (see README.md).

Top-level names: :func:`open_run`, :func:`validate`, :class:`SchemaError`; the stages are the
sub-packages :mod:`grandata.sim`, :mod:`grandata.measures`, :mod:`grandata.models`,
:mod:`grandata.events`, :mod:`grandata.report` and :mod:`grandata.pipeline`.
"""
from __future__ import annotations

from grandata.schema import SchemaError, validate
from grandata.io import open_run

__version__ = "0.1.0"
__all__ = ["open_run", "validate", "SchemaError", "__version__"]
