"""grandata: early warning of slip events in sheared granular matter.

The flow is ``scene -> simulate -> raw run (netCDF) -> measures -> models -> events -> report``;
every stage is a plain function on xarray objects (see README.md).
"""
from __future__ import annotations

__version__ = "0.1.0"
