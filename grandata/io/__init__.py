"""Reading and writing grandata datasets.

* :func:`open_run` — open a run (or any grandata file) lazily, chunked along ``time``;
* :class:`RunWriter` — stream frames of a run to netCDF, crash-safe (see its module);
* :func:`open_nme`, :func:`open_events` — an NME / events file as its tree (schema 2.0);
* :func:`write_dataset` — atomic write of any Dataset or DataTree (dask computed chunk by chunk);
* :mod:`grandata.io.lammps_dump` — read LAMMPS text dumps into the raw schema.
"""
from __future__ import annotations

from grandata.io.writer import RunWriter, parts_dir

__all__ = ["RunWriter", "parts_dir", "open_run", "open_nme", "open_events", "load_dataset",
           "write_dataset", "default_encoding"]


def __getattr__(name: str):  # lazy: the writer alone needs neither xarray nor dask
    if name in ("open_run", "open_nme", "open_events", "load_dataset", "write_dataset",
                "default_encoding"):
        from grandata.io import netcdf

        return getattr(netcdf, name)
    raise AttributeError(f"module 'grandata.io' has no attribute {name!r}")
