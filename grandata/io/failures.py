"""Plain sentences for failed writes: a full disk, a folder that cannot be written, a busy
output (:class:`OutputError`, :func:`write_errors`), and the free-space check of a run
(:func:`check_free_space`), the refusal of an output that is one of its inputs
(:func:`refuse_inputs`). Re-exported by :mod:`grandata.io.atomic`, which uses them."""
from __future__ import annotations

import errno
import os
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

__all__ = ["LOW_SPACE", "OutputError", "OutputBusy", "human_bytes", "disk_free",
           "plain_write_error", "write_errors", "check_free_space", "existing_folder",
           "unstage_error", "same_file", "refuse_inputs"]

#: a netCDF/HDF5 write error on a disk with less free space than this is a full disk
LOW_SPACE = 16 * 2**20


class OutputError(OSError):
    """An output cannot be written (full disk, permission, read-only file system, busy).

    ``errno`` is the system's (``ENOSPC``, ``EACCES``, ``EROFS``, ``EBUSY``); the message is
    a plain sentence naming the output, the folder and what to do.
    """

    def __str__(self) -> str:
        return str(self.strerror) if self.strerror else super().__str__()


class OutputBusy(OutputError):
    """Another process holds the lock on the output."""


def human_bytes(n: float) -> str:
    """``1234567`` -> ``"1.2 MB"`` (decimal units, as ``df -H``)."""
    n = float(n)
    for unit in ("B", "kB", "MB", "GB", "TB", "PB", "EB"):
        if abs(n) < 1000 or unit == "EB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1000
    return f"{n:.1f} EB"  # pragma: no cover


def existing_folder(path: Path) -> Path:
    p = path.parent if not path.is_dir() else path
    while not p.exists() and p != p.parent:
        p = p.parent
    return p


def disk_free(path: str | os.PathLike) -> int | None:
    """Bytes available to this user on the file system holding ``path`` (None if unknown)."""
    try:
        st = os.statvfs(existing_folder(Path(path).absolute()))
    except (OSError, AttributeError):  # pragma: no cover - no statvfs
        return None
    return int(st.f_bavail) * int(st.f_frsize)


# ---------------------------------------------------------------------------- errors
def _netcdf_error(exc: BaseException) -> bool:
    text = str(exc)
    return ("NetCDF" in text or "HDF" in text) and (
        isinstance(exc, RuntimeError) or (isinstance(exc, OSError) and (exc.errno or 0) < 0))


def plain_write_error(exc: BaseException, path: str | os.PathLike) -> OutputError | None:
    """The plain sentence of a failed write of ``path``, or None if ``exc`` is another fault.

    Recognized: a full disk or quota (``ENOSPC``, ``EDQUOT``, ``EFBIG``), permission denied
    (``EACCES``, ``EPERM``), a read-only file system (``EROFS``), and the errors netCDF and
    HDF5 raise without an ``errno`` ("NetCDF: HDF error"): when the disk then has less than
    :data:`LOW_SPACE` free, it is full; otherwise the sentence says what netCDF said.
    """
    if isinstance(exc, OutputError):
        return exc
    p = Path(path)
    folder = existing_folder(p.absolute())
    free = disk_free(folder)
    free_s = "unknown space" if free is None else human_bytes(free)
    code = getattr(exc, "errno", None) if isinstance(exc, OSError) else None
    netcdf = _netcdf_error(exc)
    full = code in (errno.ENOSPC, getattr(errno, "EDQUOT", -1), errno.EFBIG) or (
        netcdf and free is not None and free < LOW_SPACE)
    if full:
        return OutputError(errno.ENOSPC,
                           f"{p}: cannot be written: the disk holding {folder} is full "
                           f"({free_s} free); the partial output was removed: free some "
                           f"space or write elsewhere (-o)")
    if code in (errno.EACCES, errno.EPERM) and free is not None and free < LOW_SPACE \
            and os.access(folder, os.W_OK):  # netCDF says "permission denied" on a full disk
        return plain_write_error(OSError(errno.ENOSPC, "No space left on device"), p)
    if code in (errno.EACCES, errno.EPERM):
        return OutputError(code, f"{p}: cannot be written: permission denied in {folder}; "
                                 f"write to a folder you may write to (-o), or change its "
                                 f"permissions")
    if code == errno.EROFS:
        return OutputError(code, f"{p}: cannot be written: {folder} is on a read-only file "
                                 f"system; write elsewhere (-o)")
    if netcdf:
        # a bare "HDF error" may still be the disk; another netCDF error says what it is
        disk = f"; the disk holding {folder} has {free_s} free" if "HDF error" in str(exc) else ""
        return OutputError(errno.EIO, f"{p}: netCDF could not write it ({_one_line(exc)})"
                                      f"{disk}; the partial output was removed")
    return None


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split())


@contextmanager
def write_errors(path: str | os.PathLike) -> Iterator[None]:
    """Turn a failed write of ``path`` into an :class:`OutputError` (:func:`plain_write_error`)."""
    try:
        yield
    except (OSError, RuntimeError) as exc:
        new = plain_write_error(exc, path)
        if new is None or new is exc:
            raise
        raise new from exc


def check_free_space(path: str | os.PathLike, need: float, what: str) -> None:
    """Raise :class:`OutputError` (``ENOSPC``) if ``need`` bytes do not fit beside ``path``.

    ``what`` says where the estimate comes from (e.g. "3,000 frames of 220 particles").
    """
    free = disk_free(path)
    if free is not None and need > free:
        folder = existing_folder(Path(path).absolute())
        raise OutputError(errno.ENOSPC,
                          f"{path}: needs about {human_bytes(need)} ({what}) but the disk "
                          f"holding {folder} has {human_bytes(free)} free; record fewer "
                          f"frames ([protocol] frames or --frames), store fewer variables "
                          f"([store]) or write elsewhere (-o)")


def unstage_error(exc: BaseException, stage: Path, parent: Path) -> None:
    """Rewrite ``STAGE/NAME`` as ``PARENT/NAME`` in an error raised inside a stage (its
    message, and the ``file`` / ``fault`` / ``filename`` a CLI error line is made of)."""
    def fix(text: Any) -> Any:
        return text.replace(str(stage) + os.sep, str(parent) + os.sep) if isinstance(text, str) else text

    exc.args = tuple(fix(a) for a in exc.args)
    for attr in ("file", "fault", "filename"):
        value = getattr(exc, attr, None)
        if isinstance(value, str):
            try:
                setattr(exc, attr, fix(value))
            except AttributeError:
                pass


def same_file(a: str | os.PathLike, b: str | os.PathLike) -> bool:
    """Whether ``a`` and ``b`` are one file: the same path once links are resolved
    (:func:`os.path.realpath`), or the same inode (a hard link, :func:`os.path.samefile`)."""
    if os.path.realpath(a) == os.path.realpath(b):
        return True
    try:
        return os.path.samefile(a, b)
    except OSError:  # one of them does not exist
        return False


def refuse_inputs(outputs: Iterable[str | os.PathLike | None],
                  inputs: Iterable[str | os.PathLike | None]) -> None:
    """Raise :class:`OutputError` if an output is one of the inputs (:func:`same_file`).

    Called before anything is written: grandata never writes over an input, even with
    ``--force`` (``grandata models S.nc -o S.toml --scene S.toml``).
    """
    ins = [i for i in inputs if i is not None and str(i) != ""]
    for out in outputs:
        if out is None or str(out) == "":
            continue
        for src in ins:
            if same_file(out, src):
                raise OutputError(errno.EINVAL,
                                  f"{out}: is an input of this step ({src}); grandata never "
                                  f"writes over an input, even with --force: write elsewhere "
                                  f"(-o)")
