"""Reading and writing grandata datasets.

* :func:`open_run` — open a run (or any grandata file) lazily, chunked along ``time``;
* :class:`RunWriter` — stream frames of a run to netCDF, crash-safe (see its module);
* :func:`write_dataset` — atomic write of any Dataset (dask computed chunk by chunk);
* :mod:`grandata.io.lammps_dump` — read LAMMPS text dumps into the raw schema.
"""
from __future__ import annotations

from grandata.io.writer import RunWriter, parts_dir

__all__ = ["RunWriter", "parts_dir", "open_run", "load_dataset", "write_dataset", "default_encoding"]


def __getattr__(name: str):  # lazy: the writer alone needs neither xarray nor dask
    if name in ("open_run", "load_dataset", "write_dataset", "default_encoding"):
        from grandata.io import netcdf

        return getattr(netcdf, name)
    raise AttributeError(f"module 'grandata.io' has no attribute {name!r}")
