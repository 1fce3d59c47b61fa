"""What a verb may allocate, bounded before anything is read or started (issue 21, items 6, 10).

* :func:`available_memory`: the memory this machine can give now (``MemAvailable`` of
  ``/proc/meminfo``, else the free physical pages); the budget of one allocation is
  :data:`MEMORY_FRACTION` of it.
* :func:`declared_bytes` and :func:`implausible_size`: what a netCDF file *declares* (its
  dimensions times its variables' dtypes), read from the header alone. A file grandata
  reads is written with deflate (zlib), which cannot compress beyond 1032:1; a file that
  declares more than :data:`MAX_RATIO` times its own size holds data that is not in it
  (unwritten chunks read back as fill values: a crafted file of 100 KB declaring gigabytes)
  and is refused before it is read.
* :func:`frames_per_block`: how many frames a check may read at once within the budget.
"""
from __future__ import annotations

import os
from typing import Any
from collections.abc import Mapping

import numpy as np

__all__ = ["MEMORY_FRACTION", "MAX_RATIO", "available_memory", "memory_budget",
           "declared_bytes", "implausible_size", "frames_per_block", "human_bytes"]

#: the share of the available memory one verb may allocate for one step
MEMORY_FRACTION = 0.5
#: declared bytes per byte of file beyond which the data cannot be in the file: deflate's
#: largest ratio is 1032:1 (RFC 1951: 258-byte matches in 2-bit codes), plus headroom
MAX_RATIO = 1100
#: a file this small may declare anything up to this (metadata, empty variables)
_SLACK = 16 * 2**20


def human_bytes(n: float) -> str:
    """``n`` bytes as ``"1.2 GB"`` (decimal units)."""
    for unit in ("B", "kB", "MB", "GB", "TB", "PB"):
        if abs(n) < 1000 or unit == "PB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1000.0
    return f"{n:.1f} PB"  # pragma: no cover


def available_memory() -> int | None:
    """Bytes of memory available now (``MemAvailable``), or None where it is unknown."""
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return int(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_AVPHYS_PAGES"))
    except (ValueError, OSError, AttributeError):  # pragma: no cover - not POSIX
        return None


def memory_budget() -> float:
    """Bytes one step may allocate: :data:`MEMORY_FRACTION` of the available memory
    (``GRANDATA_MEMORY_BUDGET`` in bytes overrides it; unknown: 4 GB)."""
    env = os.environ.get("GRANDATA_MEMORY_BUDGET")
    if env:
        return float(env)
    avail = available_memory()
    return MEMORY_FRACTION * avail if avail else 4e9


Declared = Mapping[str, tuple[Any, tuple[str, ...], tuple[int, ...]]]


def declared_bytes(variables: Declared) -> tuple[float, str | None, float]:
    """Bytes declared by ``{name: (dtype, dims, shape)}`` (a file's header), and the
    variable that holds most in one step (its name and bytes): a whole variable, or one
    frame of a variable along ``time`` (those are read frame block by frame block)."""
    total, big, big_bytes = 0.0, None, 0.0
    for name, (dtype, dims, shape) in variables.items():
        nbytes = 8.0 if dtype is str else float(np.dtype(dtype).itemsize)  # str: vlen
        step = nbytes
        for dim, size in zip(dims, shape):
            nbytes *= float(size)
            step *= 1.0 if dim == "time" else float(size)
        total += nbytes
        if step > big_bytes:
            big, big_bytes = str(name), step
    return total, big, big_bytes


def implausible_size(variables: Declared, sizes: Mapping[str, int],
                     file_size: int | None) -> str | None:
    """Why a file's declared size cannot be real (one sentence), or None.

    ``variables`` maps each variable to its ``(dtype, dims, shape)`` and ``sizes`` each
    dimension to its length, as the file's header declares them (nothing is read).
    Refused: declaring more than :data:`MAX_RATIO` times the file's size (data not in the
    file), or a variable (one frame of it, along ``time``) larger than
    :func:`memory_budget` (reading it would not fit).
    """
    total, big, big_bytes = declared_bytes(variables)
    dims = ", ".join(f"{k} = {v}" for k, v in sizes.items())
    if file_size is not None and total > MAX_RATIO * file_size + _SLACK:
        return (f"declares {human_bytes(total)} of data ({dims}) in a file of "
                f"{human_bytes(file_size)}: more than deflate's 1032:1 can hold, so the data "
                f"is not in the file (unwritten chunks, a damaged or crafted header); not read")
    budget = memory_budget()
    if big_bytes > budget:
        return (f"variable '{big}' declares {human_bytes(big_bytes)} per read ({dims}), more "
                f"than the {human_bytes(budget)} of memory this machine can give one step now; not read")
    return None


def frames_per_block(frame_bytes: float, chunk: int) -> int:
    """Frames a check reads at once: the file's chunk, fewer if a block would exceed the
    memory budget (a check holds about 4 times its block in temporaries)."""
    fit = int(memory_budget() // max(4.0 * frame_bytes, 1.0))
    return max(1, min(int(chunk), fit))
