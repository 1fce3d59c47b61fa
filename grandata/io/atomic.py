"""Atomic writes: fsync a file and its folder, and rename a finished temporary file.

Every file grandata writes appears under its name only when complete: it is written to a
temporary name, fsync'ed, renamed (:func:`atomic_replace`) and its folder fsync'ed, so a
killed process leaves either the old file or the new one, never half of one.
"""
from __future__ import annotations

import os
from pathlib import Path

__all__ = ["fsync_file", "fsync_dir", "atomic_replace"]


def fsync_file(path: Path) -> None:
    """Flush a file's data to disk."""
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def fsync_dir(path: Path) -> None:
    """Flush a folder's entries (a rename inside it) to disk, where the platform can."""
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:  # pragma: no cover - platforms without directory fds
        return
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def atomic_replace(tmp: Path, final: Path) -> None:
    """fsync ``tmp``, rename it to ``final`` and fsync the folder."""
    fsync_file(tmp)
    os.replace(tmp, final)
    fsync_dir(final.parent)
